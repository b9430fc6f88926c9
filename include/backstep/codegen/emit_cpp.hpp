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
}  // namespace detail

/// Counts of what emit_header wrote.
struct EmitStatistics {
  std::size_t operations = 0;  ///< nodes written as statements
  std::size_t graph_nodes = 0; ///< nodes in the graph (including those no output needs)
};

/// Writes the header for `law` derived in `graph`.
inline EmitStatistics emit_header(std::ostream& os, const Graph& graph, const LawExpressions& law,
                                  const PlantProbes& probes, const HeaderSpec& spec) {
  const std::size_t size = graph.size();
  std::vector<int> roots{law.u};
  for (const auto* outputs : {&law.theta_hat_dot, &law.rho_hat_dot, &law.z})
    roots.insert(roots.end(), outputs->begin(), outputs->end());
  for (const Guard& guard : graph.guards()) roots.push_back(guard.node);
  std::vector<char> needed(size, 0);
  std::vector<int> stack(roots.begin(), roots.end());
  while (!stack.empty()) {
    const int id = stack.back();
    stack.pop_back();
    if (needed[id]) continue;
    needed[id] = 1;
    const Node& node = graph.node(id);
    if (node.a >= 0) stack.push_back(node.a);
    if (node.b >= 0) stack.push_back(node.b);
  }
  std::vector<std::vector<int>> guards_at(size);
  for (std::size_t k = 0; k < graph.guards().size(); ++k) guards_at[graph.guards()[k].node].push_back(static_cast<int>(k));

  std::vector<std::string> names(size);
  EmitStatistics stats;
  stats.graph_nodes = size;
  std::ostringstream body;
  auto ref = [&](int id) -> const std::string& { return names[id]; };
  for (std::size_t id = 0; id < size; ++id) {
    if (!needed[id]) continue;
    const Node& node = graph.node(static_cast<int>(id));
    if (node.op == Op::constant) {
      names[id] = detail::literal(node.constant);
      continue;
    }
    if (node.op == Op::input) {
      names[id] = graph.input_names()[static_cast<std::size_t>(node.constant)];
      continue;
    }
    names[id] = "t" + std::to_string(stats.operations++);
    body << "    const double " << names[id] << " = ";
    switch (node.op) {
      case Op::add: body << ref(node.a) << " + " << ref(node.b); break;
      case Op::sub: body << ref(node.a) << " - " << ref(node.b); break;
      case Op::mul: body << ref(node.a) << " * " << ref(node.b); break;
      case Op::div: body << ref(node.a) << " / " << ref(node.b); break;
      case Op::neg: body << "-" << ref(node.a); break;
      case Op::unit_sign: body << "std::copysign(1.0, " << ref(node.a) << ")"; break;
      case Op::outward: body << "(" << ref(node.a) << " >= 0.0 && " << ref(node.b) << " > 0.0 ? 1.0 : 0.0)"; break;
      default:
        if (is_binary(node.op)) {
          body << detail::function_name(node.op) << "(" << ref(node.a) << ", " << ref(node.b) << ")";
        } else {
          body << detail::function_name(node.op) << "(" << ref(node.a) << ")";
        }
    }
    body << ";\n";
    for (int k : guards_at[id]) {
      const Guard& guard = graph.guards()[static_cast<std::size_t>(k)];
      body << "    if (!(" << names[id] << (guard.strict ? " > " : " >= ") << "0.0)) return " << k + 1 << ";\n";
    }
  }
  // A guard on a constant or an input is checked before anything else.
  std::ostringstream early;
  for (std::size_t k = 0; k < graph.guards().size(); ++k) {
    const Guard& guard = graph.guards()[k];
    const Node& node = graph.node(guard.node);
    if (node.op == Op::constant || node.op == Op::input)
      early << "    if (!(" << names[guard.node] << (guard.strict ? " > " : " >= ") << "0.0)) return " << k + 1 << ";\n";
  }

  std::vector<double> probe_states, probe_values;
  for (const auto& s : probes.states) probe_states.insert(probe_states.end(), s.begin(), s.end());
  for (const auto& v : probes.values) probe_values.insert(probe_values.end(), v.begin(), v.end());
  auto literals = [](const std::vector<double>& values) {
    std::vector<std::string> out;
    for (double v : values) out.push_back(detail::literal(v));
    return out;
  };

  const int gamma_inputs = law.full_gamma ? law.q * law.q : law.q;
  auto flag = [](bool value) { return value ? "true" : "false"; };
  const char* options = law.damping && law.projection ? " with nonlinear damping and projection"
                        : law.damping                 ? " with nonlinear damping"
                        : law.projection              ? " with projection"
                                                      : "";
  os << "// Generated by backstep_codegen from the plant description " << spec.plant_name << ": the\n"
     << "// tuning-function law of backstep::TuningFunctionController in closed form"
     << (law.adaptation ? "" : ", without adaptation (Gamma = 0, gamma = 0: the modular design's law)") << options
     << ". Do not edit;\n// regenerate it. " << stats.operations << " operations.\n"
     << "#pragma once\n\n#include <cmath>\n#include <limits>\n\n"
     << "namespace " << spec.namespace_name << " {\n\n"
     << "struct " << spec.struct_name << " {\n"
     << "  static constexpr int n = " << law.n << ";\n"
     << "  static constexpr int p = " << law.p << ";\n"
     << "  static constexpr int q = " << law.q << ";\n"
     << "  static constexpr int r = " << law.r << ";\n"
     << "  /// Gamma is the full symmetric q x q matrix (Gamma[j*q+l]) or its diagonal (Gamma[j]).\n"
     << "  static constexpr bool kFullGamma = " << flag(law.full_gamma) << ";\n"
     << "  static constexpr int kGammaInputs = " << gamma_inputs << ";\n"
     << "  /// false: Gamma = 0 and gamma = 0 are built in (the inputs Gamma, gamma are not read).\n"
     << "  static constexpr bool kAdaptation = " << flag(law.adaptation) << ";\n"
     << "  /// Nonlinear damping (kappa_w, kappa_theta, kappa_x are read).\n"
     << "  static constexpr bool kDamping = " << flag(law.damping) << ";\n"
     << "  /// Projection onto box bounds (theta_min, theta_max, rho_min, rho_max are read).\n"
     << "  static constexpr bool kProjection = " << flag(law.projection) << ";\n"
     << "  static constexpr long kOperations = " << stats.operations << ";\n"
     << "  static constexpr int kGuards = " << graph.guards().size() << ";\n"
     << "  /// beta_i, phi_i of the plant this law was generated for, at kProbes states.\n"
     << "  static constexpr int kProbes = " << probes.states.size() << ";\n";
  detail::write_array(os, "double", "kProbeStates", literals(probe_states));
  detail::write_array(os, "double", "kProbeValues", literals(probe_values));
  os << "\n  /// What guard k (1-based, as evaluate returns it) asserts.\n"
     << "  static const char* guard_description(int k) noexcept {\n"
     << "    switch (k) {\n";
  for (std::size_t k = 0; k < graph.guards().size(); ++k)
    os << "      case " << k + 1 << ": return \"" << detail::escape(graph.guards()[k].description) << "\";\n";
  os << "      default: return \"no guard\";\n    }\n  }\n\n";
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
     << early.str() << body.str();
  os << "    *u = " << names[law.u] << ";\n";
  for (int j = 0; j < law.q; ++j) os << "    theta_hat_dot[" << j << "] = " << names[law.theta_hat_dot[j]] << ";\n";
  for (int k = 0; k < law.r; ++k) os << "    rho_hat_dot[" << k << "] = " << names[law.rho_hat_dot[k]] << ";\n";
  for (int i = 0; i < law.n; ++i) os << "    z[" << i << "] = " << names[law.z[i]] << ";\n";
  os << "    return 0;\n  }\n};\n\n}  // namespace " << spec.namespace_name << "\n";
  return stats;
}

}  // namespace backstep::codegen
