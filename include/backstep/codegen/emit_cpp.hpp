// Writes a derived law (LawExpressions on a Graph) as a self-contained C++17 header: one struct
// with sizes and options, a static noexcept evaluate() of fixed-size arrays (passed by pointer)
// that uses only <cmath>, its guards, and the probe values GeneratedController checks a plant
// against.
// Every node reachable from an output is one `const double` in topological order; constants
// are written as literals where they are used.
#pragma once

#include <cmath>
#include <cstdio>
#include <ostream>
#include <sstream>
#include <string>
#include <vector>

#include "backstep/codegen/expression.hpp"
#include "backstep/codegen/tuning_law.hpp"

namespace backstep::codegen {

/// β_i and φ_i of the plant at a few states, evaluated in double by the generator: a generated
/// law is the law of one plant instance (its constants are folded in), and GeneratedController
/// refuses a plant whose values differ there.
struct PlantProbes {
  std::vector<std::vector<double>> states;  ///< each of size n
  std::vector<std::vector<double>> values;  ///< per state: β_0..β_{n-1}, then φ_0 (p), ..., φ_{n-1}
};

struct HeaderSpec {
  std::string namespace_name;  ///< e.g. "my_project::generated"
  std::string struct_name;     ///< e.g. "MyPlantLaw"
  std::string plant_name;      ///< for the comment
};

namespace detail {
inline std::string literal(double value) {
  if (std::isnan(value)) return "std::numeric_limits<double>::quiet_NaN()";
  if (std::isinf(value))
    return value > 0 ? "std::numeric_limits<double>::infinity()" : "(-std::numeric_limits<double>::infinity())";
  char buffer[40];
  std::snprintf(buffer, sizeof buffer, "%.17g", value);
  std::string text(buffer);
  if (text.find_first_of(".eE") == std::string::npos) text += ".0";
  return value < 0 || std::signbit(value) ? "(" + text + ")" : text;
}
inline const char* function_name(Op op) {
  switch (op) {
    case Op::pow: return "std::pow";
    case Op::atan2: return "std::atan2";
    case Op::hypot: return "std::hypot";
    case Op::copysign: return "std::copysign";
    case Op::sqrt: return "std::sqrt";
    case Op::cbrt: return "std::cbrt";
    case Op::exp: return "std::exp";
    case Op::expm1: return "std::expm1";
    case Op::log: return "std::log";
    case Op::log1p: return "std::log1p";
    case Op::log2: return "std::log2";
    case Op::log10: return "std::log10";
    case Op::sin: return "std::sin";
    case Op::cos: return "std::cos";
    case Op::tan: return "std::tan";
    case Op::asin: return "std::asin";
    case Op::acos: return "std::acos";
    case Op::atan: return "std::atan";
    case Op::sinh: return "std::sinh";
    case Op::cosh: return "std::cosh";
    case Op::tanh: return "std::tanh";
    case Op::erf: return "std::erf";
    case Op::abs: return "std::fabs";
    default: return nullptr;
  }
}
inline std::string escape(const std::string& text) {
  std::string out;
  for (char ch : text) {
    if (ch == '"' || ch == '\\') out += '\\';
    out += ch;
  }
  return out;
}
template <class T>
void write_array(std::ostream& os, const char* type, const char* name, const std::vector<T>& values) {
  // One extra element: an array of size 0 is ill-formed.
  os << "  static constexpr " << type << " " << name << "[" << values.size() + 1 << "] = {";
  for (std::size_t k = 0; k < values.size(); ++k) os << (k % 4 == 0 ? "\n      " : " ") << values[k] << ",";
  os << (values.empty() ? "0" : "\n      0") << "};\n";
}

// Which nodes an output or a guard needs (the rest of the graph is not written).
inline std::vector<char> needed_nodes(const Graph& graph, const LawExpressions& law) {
  std::vector<int> stack{law.u};
  for (const auto* outputs : {&law.theta_hat_dot, &law.rho_hat_dot, &law.z})
    stack.insert(stack.end(), outputs->begin(), outputs->end());
  for (const Guard& guard : graph.guards()) stack.push_back(guard.node);
  std::vector<char> needed(graph.size(), 0);
  while (!stack.empty()) {
    const int id = stack.back();
    stack.pop_back();
    if (needed[id]) continue;
    needed[id] = 1;
    const Node& node = graph.node(id);
    if (node.a >= 0) stack.push_back(node.a);
    if (node.b >= 0) stack.push_back(node.b);
  }
  return needed;
}

// The right-hand side of node's statement, its operands named by `names`.
inline void write_operation(std::ostream& body, const Node& node, const std::vector<std::string>& names) {
  const std::string& a = names[node.a];  // every operation has a first operand
  switch (node.op) {
    case Op::add: body << a << " + " << names[node.b]; break;
    case Op::sub: body << a << " - " << names[node.b]; break;
    case Op::mul: body << a << " * " << names[node.b]; break;
    case Op::div: body << a << " / " << names[node.b]; break;
    case Op::neg: body << "-" << a; break;
    case Op::unit_sign: body << "std::copysign(1.0, " << a << ")"; break;
    case Op::outward: body << "(" << a << " >= 0.0 && " << names[node.b] << " > 0.0 ? 1.0 : 0.0)"; break;
    default:
      if (is_binary(node.op)) {
        body << function_name(node.op) << "(" << a << ", " << names[node.b] << ")";
      } else {
        body << function_name(node.op) << "(" << a << ")";
      }
  }
}

inline void write_guard(std::ostream& out, const std::string& name, const Guard& guard, std::size_t k) {
  out << "    if (!(" << name << (guard.strict ? " > " : " >= ") << "0.0)) return " << k + 1 << ";\n";
}

// The statements of evaluate(): one per needed operation, each guard right after its node
// (a guard on a constant or an input first of all). `names` receives every needed node's name.
struct Statements {
  std::string early, body;
  std::vector<std::string> names;
  std::size_t operations = 0;
};

inline Statements write_statements(const Graph& graph, const std::vector<char>& needed) {
  Statements out;
  out.names.resize(graph.size());
  std::vector<std::vector<int>> guards_at(graph.size());
  for (std::size_t k = 0; k < graph.guards().size(); ++k) guards_at[graph.guards()[k].node].push_back(static_cast<int>(k));
  std::ostringstream body;
  for (std::size_t id = 0; id < graph.size(); ++id) {
    if (!needed[id]) continue;
    const Node& node = graph.node(static_cast<int>(id));
    if (node.op == Op::constant || node.op == Op::input) {
      out.names[id] = node.op == Op::constant ? literal(node.constant)
                                              : graph.input_names()[static_cast<std::size_t>(node.constant)];
      continue;
    }
    out.names[id] = "t" + std::to_string(out.operations++);
    body << "    const double " << out.names[id] << " = ";
    write_operation(body, node, out.names);
    body << ";\n";
    for (int k : guards_at[id]) write_guard(body, out.names[id], graph.guards()[static_cast<std::size_t>(k)], k);
  }
  out.body = body.str();
  std::ostringstream early;
  for (std::size_t k = 0; k < graph.guards().size(); ++k) {
    const Guard& guard = graph.guards()[k];
    const Op op = graph.node(guard.node).op;
    if (op == Op::constant || op == Op::input) write_guard(early, out.names[guard.node], guard, k);
  }
  out.early = early.str();
  return out;
}

// The struct's constants: sizes, options, the probes and the guards' descriptions.
inline void write_struct_head(std::ostream& os, const Graph& graph, const LawExpressions& law, const PlantProbes& probes,
                              const HeaderSpec& spec, std::size_t operations) {
  std::vector<std::string> probe_states, probe_values;
  for (const auto& s : probes.states)
    for (double v : s) probe_states.push_back(literal(v));
  for (const auto& values : probes.values)
    for (double v : values) probe_values.push_back(literal(v));
  auto flag = [](bool value) { return value ? "true" : "false"; };
  const char* options = law.damping && law.projection ? " with nonlinear damping and projection"
                        : law.damping                 ? " with nonlinear damping"
                        : law.projection              ? " with projection"
                                                      : "";
  os << "// Generated by backstep_codegen from the plant description " << spec.plant_name << ": the\n"
     << "// tuning-function law of backstep::TuningFunctionController in closed form"
     << (law.adaptation ? "" : ", without adaptation (Gamma = 0, gamma = 0: the modular design's law)") << options
     << ". Do not edit;\n// regenerate it. " << operations << " operations.\n"
     << "#pragma once\n\n#include <cmath>\n#include <limits>\n\n"
     << "namespace " << spec.namespace_name << " {\n\n"
     << "struct " << spec.struct_name << " {\n"
     << "  static constexpr int n = " << law.n << ";\n"
     << "  static constexpr int p = " << law.p << ";\n"
     << "  static constexpr int q = " << law.q << ";\n"
     << "  static constexpr int r = " << law.r << ";\n"
     << "  /// Gamma is the full symmetric q x q matrix (Gamma[j*q+l]) or its diagonal (Gamma[j]).\n"
     << "  static constexpr bool kFullGamma = " << flag(law.full_gamma) << ";\n"
     << "  static constexpr int kGammaInputs = " << (law.full_gamma ? law.q * law.q : law.q) << ";\n"
     << "  /// false: Gamma = 0 and gamma = 0 are built in (the inputs Gamma, gamma are not read).\n"
     << "  static constexpr bool kAdaptation = " << flag(law.adaptation) << ";\n"
     << "  /// Nonlinear damping (kappa_w, kappa_theta, kappa_x are read).\n"
     << "  static constexpr bool kDamping = " << flag(law.damping) << ";\n"
     << "  /// Projection onto box bounds (theta_min, theta_max, rho_min, rho_max are read).\n"
     << "  static constexpr bool kProjection = " << flag(law.projection) << ";\n"
     << "  static constexpr long kOperations = " << operations << ";\n"
     << "  static constexpr int kGuards = " << graph.guards().size() << ";\n"
     << "  /// beta_i, phi_i of the plant this law was generated for, at kProbes states.\n"
     << "  static constexpr int kProbes = " << probes.states.size() << ";\n";
  write_array(os, "double", "kProbeStates", probe_states);
  write_array(os, "double", "kProbeValues", probe_values);
  os << "\n  /// What guard k (1-based, as evaluate returns it) asserts.\n"
     << "  static const char* guard_description(int k) noexcept {\n"
     << "    switch (k) {\n";
  for (std::size_t k = 0; k < graph.guards().size(); ++k)
    os << "      case " << k + 1 << ": return \"" << escape(graph.guards()[k].description) << "\";\n";
  os << "      default: return \"no guard\";\n    }\n  }\n\n";
}

// evaluate(): the short form for a law without options' inputs, then the full one.
inline void write_evaluate(std::ostream& os, const LawExpressions& law, const Statements& statements,
                           const HeaderSpec& spec) {
  if (!law.damping && !law.projection)
    os << "  /// evaluate() without the options' inputs, which this law does not read.\n"
       << "  static int evaluate(const double* x, const double* theta_hat, const double* rho_hat,\n"
       << "                      const double* yr, const double* c, const double* Gamma,\n"
       << "                      const double* gamma, double* u, double* theta_hat_dot,\n"
       << "                      double* rho_hat_dot, double* z) noexcept {\n"
       << "    return evaluate(x, theta_hat, rho_hat, yr, c, Gamma, gamma, nullptr, nullptr, nullptr, nullptr,\n"
       << "                    nullptr, nullptr, nullptr, u, theta_hat_dot, rho_hat_dot, z);\n"
       << "  }\n\n";
  os << "  /// u, dTheta_hat/dt, drho_hat/dt and z at x[n], theta_hat[q], rho_hat[r], the reference's\n"
     << "  /// derivatives yr[n+1] = y_r..y_r^(n), the gains c[n], Gamma[kGammaInputs], gamma[r], the\n"
     << "  /// damping gains kappa_w[n], kappa_theta[n], kappa_x[n] and the estimates' box\n"
     << "  /// theta_min[q], theta_max[q], rho_min[r], rho_max[r] (+-infinity: none). Inputs a flag\n"
     << "  /// above says are not read may be null. Returns 0, or k >= 1 when guard k fails (the\n"
     << "  /// plant left the branch it was traced on; the outputs are then not written). No heap,\n"
     << "  /// no exceptions.\n"
     << "  static int evaluate(const double* x, const double* theta_hat, const double* rho_hat,\n"
     << "                      const double* yr, const double* c, const double* Gamma,\n"
     << "                      const double* gamma, const double* kappa_w, const double* kappa_theta,\n"
     << "                      const double* kappa_x, const double* theta_min, const double* theta_max,\n"
     << "                      const double* rho_min, const double* rho_max, double* u,\n"
     << "                      double* theta_hat_dot, double* rho_hat_dot, double* z) noexcept {\n"
     << "    (void)x; (void)theta_hat; (void)rho_hat; (void)yr; (void)c; (void)Gamma; (void)gamma;\n"
     << "    (void)kappa_w; (void)kappa_theta; (void)kappa_x; (void)theta_min; (void)theta_max;\n"
     << "    (void)rho_min; (void)rho_max; (void)theta_hat_dot; (void)rho_hat_dot;\n"
     << statements.early << statements.body;
  const auto& names = statements.names;
  os << "    *u = " << names[law.u] << ";\n";
  for (int j = 0; j < law.q; ++j) os << "    theta_hat_dot[" << j << "] = " << names[law.theta_hat_dot[j]] << ";\n";
  for (int k = 0; k < law.r; ++k) os << "    rho_hat_dot[" << k << "] = " << names[law.rho_hat_dot[k]] << ";\n";
  for (int i = 0; i < law.n; ++i) os << "    z[" << i << "] = " << names[law.z[i]] << ";\n";
  os << "    return 0;\n  }\n};\n\n}  // namespace " << spec.namespace_name << "\n";
}
}  // namespace detail

/// Counts of what emit_header wrote.
struct EmitStatistics {
  std::size_t operations = 0;  ///< nodes written as statements
  std::size_t graph_nodes = 0; ///< nodes in the graph (including those no output needs)
};

/// Writes the header for `law` derived in `graph`.
inline EmitStatistics emit_header(std::ostream& os, const Graph& graph, const LawExpressions& law,
                                  const PlantProbes& probes, const HeaderSpec& spec) {
  const detail::Statements statements = detail::write_statements(graph, detail::needed_nodes(graph, law));
  detail::write_struct_head(os, graph, law, probes, spec, statements.operations);
  detail::write_evaluate(os, law, statements, spec);
  return EmitStatistics{statements.operations, graph.size()};
}

}  // namespace backstep::codegen
