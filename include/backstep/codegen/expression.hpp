// A hash-consed expression DAG of double-valued operations, and Expr, a scalar handle into it
// with the operators and <cmath> functions plant descriptions use, so that a templated plant
// (beta<S>, phi<S>) traced on Expr yields its β_i and φ_i as shared subexpressions.
//
// Every node is created once: an operation on the same operands returns the existing node
// (hash-consing), operands of + and * are ordered so that a+b and b+a are one node, operations
// on constants are evaluated (constant folding), and x+0, x*0, x*1, x-x, x/x and double
// negations are not formed (structural zeros drop out, and so do their derivatives).
//
// Every node also carries its value at a trace point (the value the inputs were given when
// created), used only to decide comparisons a plant makes on traced values: the branch taken
// at the trace point is followed, and the comparison is recorded as a guard that generated code
// re-checks at run time (so a generated function reports leaving the region it was traced in).
//
// Expr operations use the graph made current by a Graph::Scope (one per thread).
#pragma once

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <limits>
#include <stdexcept>
#include <string>
#include <unordered_map>
#include <utility>
#include <vector>

namespace backstep::codegen {

/// Operations of the DAG. Unary operations use operand a; binary ones a and b.
enum class Op : std::uint8_t {
  constant, input,
  add, sub, mul, div, pow, atan2, hypot, copysign, outward,
  neg, sqrt, cbrt, exp, expm1, log, log1p, log2, log10, sin, cos, tan, asin, acos, atan,
  sinh, cosh, tanh, erf, abs, unit_sign  // unit_sign(a) = copysign(1, a)
};
// outward(d, v) = 1 if d >= 0 and v > 0, else 0, with zero derivative: the switch of Yao's
// projection (an estimate d at or past a bound moving further out at rate v), decided at run
// time, not at the trace point.

inline bool is_binary(Op op) { return op >= Op::add && op <= Op::outward; }

/// One node: an operation on earlier nodes (ids are topologically ordered), a constant, or an
/// input (index into Graph::input_names()).
struct Node {
  Op op = Op::constant;
  int a = -1;
  int b = -1;
  double constant = 0.0;  ///< value of a constant; for inputs, the input's index
  double trace = 0.0;     ///< value at the trace point
};

/// A comparison a plant made on traced values: `node > 0` (strict) or `node >= 0` held at the
/// trace point, and generated code checks it again.
struct Guard {
  int node = -1;
  bool strict = true;
  std::string description;
};

class Graph {
 public:
  static constexpr int kZero = 0;
  static constexpr int kOne = 1;

  Graph() {
    constant(0.0);
    constant(1.0);
  }
  Graph(const Graph&) = delete;
  Graph& operator=(const Graph&) = delete;

  /// Makes a graph current for Expr operations on this thread while the scope lives.
  class Scope {
   public:
    explicit Scope(Graph& graph) : previous_(current_slot()) { current_slot() = &graph; }
    ~Scope() { current_slot() = previous_; }
    Scope(const Scope&) = delete;
    Scope& operator=(const Scope&) = delete;

   private:
    Graph* previous_;
  };
  static Graph& current() {
    Graph* graph = current_slot();
    if (graph == nullptr)
      throw std::logic_error("backstep::codegen::Expr used without a current Graph (Graph::Scope)");
    return *graph;
  }

  int constant(double value) {
    Node node;
    node.op = Op::constant;
    node.constant = value;
    node.trace = value;
    return intern(node);
  }
  /// A new input named `name` (the C++ expression generated code reads it from) with value
  /// `trace_value` at the trace point.
  int input(const std::string& name, double trace_value) {
    Node node;
    node.op = Op::input;
    node.constant = static_cast<double>(input_names_.size());
    node.trace = trace_value;
    input_names_.push_back(name);
    nodes_.push_back(node);  // inputs are distinct by construction
    return static_cast<int>(nodes_.size()) - 1;
  }

  int unary(Op op, int a);
  int binary(Op op, int a, int b);

  const Node& node(int id) const { return nodes_[static_cast<std::size_t>(id)]; }
  std::size_t size() const { return nodes_.size(); }
  const std::vector<std::string>& input_names() const { return input_names_; }
  bool is_constant(int id) const { return node(id).op == Op::constant; }
  bool is_constant(int id, double value) const {
    return is_constant(id) && node(id).constant == value;
  }
  const std::vector<Guard>& guards() const { return guards_; }
  void add_guard(int id, bool strict, std::string description) {
    for (const Guard& guard : guards_)
      if (guard.node == id && guard.strict == strict) return;  // the same comparison again
    guards_.push_back(Guard{id, strict, std::move(description)});
  }

  /// ∂node/∂a and ∂node/∂b of operation node `id` (kZero for b of a unary operation).
  std::pair<int, int> local_partials(int id);

  /// ∂root/∂w for each node w in `wrt` (typically inputs), by one reverse sweep over the nodes
  /// root depends on: adjoints are nodes of this graph, shared and folded like the rest.
  std::vector<int> gradient(int root, const std::vector<int>& wrt);

 private:
  struct Key {
    Op op;
    int a, b;
    std::uint64_t bits;
    bool operator==(const Key& o) const {
      return op == o.op && a == o.a && b == o.b && bits == o.bits;
    }
  };
  struct KeyHash {
    std::size_t operator()(const Key& k) const {
      std::uint64_t h = static_cast<std::uint64_t>(k.op) * 0x9E3779B97F4A7C15ull;
      h ^= (static_cast<std::uint64_t>(static_cast<std::uint32_t>(k.a)) + 0x7F4A7C15ull) * 0xBF58476D1CE4E5B9ull;
      h ^= (static_cast<std::uint64_t>(static_cast<std::uint32_t>(k.b)) + (h << 6) + (h >> 2)) * 0x94D049BB133111EBull;
      h ^= k.bits + 0x9E3779B97F4A7C15ull + (h << 6) + (h >> 2);
      return static_cast<std::size_t>(h ^ (h >> 31));
    }
  };
  static Graph*& current_slot() {
    thread_local Graph* graph = nullptr;
    return graph;
  }
  static std::uint64_t bits_of(double value) {
    std::uint64_t bits;
    std::memcpy(&bits, &value, sizeof bits);
    return bits;
  }
  int intern(const Node& node) {
    const Key key{node.op, node.a, node.b, node.op == Op::constant ? bits_of(node.constant) : 0};
    auto [it, inserted] = index_.try_emplace(key, static_cast<int>(nodes_.size()));
    if (inserted) nodes_.push_back(node);
    return it->second;
  }
  int make(Op op, int a, int b);

  std::vector<Node> nodes_;
  std::vector<std::string> input_names_;
  std::vector<Guard> guards_;
  std::unordered_map<Key, int, KeyHash> index_;
};

/// The value of `op` on operands (the same functions generated code calls).
inline double evaluate_op(Op op, double a, double b) {
  switch (op) {
    case Op::add: return a + b;
    case Op::sub: return a - b;
    case Op::mul: return a * b;
    case Op::div: return a / b;
    case Op::pow: return std::pow(a, b);
    case Op::atan2: return std::atan2(a, b);
    case Op::hypot: return std::hypot(a, b);
    case Op::copysign: return std::copysign(a, b);
    case Op::outward: return a >= 0.0 && b > 0.0 ? 1.0 : 0.0;
    case Op::neg: return -a;
    case Op::sqrt: return std::sqrt(a);
    case Op::cbrt: return std::cbrt(a);
    case Op::exp: return std::exp(a);
    case Op::expm1: return std::expm1(a);
    case Op::log: return std::log(a);
    case Op::log1p: return std::log1p(a);
    case Op::log2: return std::log2(a);
    case Op::log10: return std::log10(a);
    case Op::sin: return std::sin(a);
    case Op::cos: return std::cos(a);
    case Op::tan: return std::tan(a);
    case Op::asin: return std::asin(a);
    case Op::acos: return std::acos(a);
    case Op::atan: return std::atan(a);
    case Op::sinh: return std::sinh(a);
    case Op::cosh: return std::cosh(a);
    case Op::tanh: return std::tanh(a);
    case Op::erf: return std::erf(a);
    case Op::abs: return std::fabs(a);
    case Op::unit_sign: return std::copysign(1.0, a);
    case Op::constant:
    case Op::input: break;
  }
  throw std::logic_error("backstep::codegen::evaluate_op: not an operation");
}

inline int Graph::make(Op op, int a, int b) {
  Node node;
  node.op = op;
  node.a = a;
  node.b = b;
  node.trace = evaluate_op(op, nodes_[a].trace, b >= 0 ? nodes_[b].trace : 0.0);
  return intern(node);
}

inline int Graph::unary(Op op, int a) {
  const Node na = node(a);
  if (na.op == Op::constant) return constant(evaluate_op(op, na.constant, 0.0));
  switch (op) {
    case Op::neg:
      if (na.op == Op::neg) return na.a;
      if (na.op == Op::sub) return binary(Op::sub, na.b, na.a);
      break;
    case Op::abs:
      if (na.op == Op::abs || na.op == Op::neg) return unary(Op::abs, na.op == Op::abs ? a : na.a);
      break;
    default: break;
  }
  return make(op, a, -1);
}

inline int Graph::binary(Op op, int a, int b) {
  const Node na = node(a);  // copies: interning may grow nodes_
  const Node nb = node(b);
  if (na.op == Op::constant && nb.op == Op::constant)
    return constant(evaluate_op(op, na.constant, nb.constant));
  switch (op) {
    case Op::add:
      if (is_constant(a, 0.0)) return b;
      if (is_constant(b, 0.0)) return a;
      if (nb.op == Op::neg) return binary(Op::sub, a, nb.a);
      if (na.op == Op::neg) return binary(Op::sub, b, na.a);
      if (a > b) std::swap(a, b);
      break;
    case Op::sub:
      if (is_constant(b, 0.0)) return a;
      if (a == b) return kZero;
      if (is_constant(a, 0.0)) return unary(Op::neg, b);
      if (nb.op == Op::neg) return binary(Op::add, a, nb.a);
      break;
    case Op::mul: {
      if (is_constant(a, 0.0) || is_constant(b, 0.0)) return kZero;
      if (is_constant(a, 1.0)) return b;
      if (is_constant(b, 1.0)) return a;
      if (is_constant(a, -1.0)) return unary(Op::neg, b);
      if (is_constant(b, -1.0)) return unary(Op::neg, a);
      if (na.op == Op::neg) return unary(Op::neg, binary(Op::mul, na.a, b));
      if (nb.op == Op::neg) return unary(Op::neg, binary(Op::mul, a, nb.a));
      if (nb.op == Op::constant) std::swap(a, b);  // constants first
      const Node first = node(a);
      const Node second = node(b);
      // c1 * (c2 * y) = (c1 c2) * y
      if (first.op == Op::constant && second.op == Op::mul && is_constant(second.a))
        return binary(Op::mul, constant(first.constant * node(second.a).constant), second.b);
      if (first.op != Op::constant && a > b) std::swap(a, b);
      break;
    }
    case Op::div:
      if (is_constant(b, 1.0)) return a;
      if (is_constant(b, -1.0)) return unary(Op::neg, a);
      if (is_constant(a, 0.0)) return kZero;
      if (a == b) return kOne;
      if (na.op == Op::neg) return unary(Op::neg, binary(Op::div, na.a, b));
      if (nb.op == Op::neg) return unary(Op::neg, binary(Op::div, a, nb.a));
      // a/b = a·(1/b): one division per divisor, shared by every quotient (and a constant
      // divisor joins the constant factors); within 2 ulp of a/b.
      if (nb.op == Op::constant) return binary(Op::mul, constant(1.0 / nb.constant), a);
      if (a != kOne) return binary(Op::mul, a, binary(Op::div, kOne, b));
      break;
    case Op::pow:
      if (is_constant(b, 0.0)) return kOne;
      if (is_constant(b, 1.0)) return a;
      if (is_constant(b, 2.0)) return binary(Op::mul, a, a);
      break;
    default: break;
  }
  return make(op, a, b);
}

inline std::pair<int, int> Graph::local_partials(int id) {
  const Node node = this->node(id);
  const int a = node.a, b = node.b;
  auto add = [&](int x, int y) { return binary(Op::add, x, y); };
  auto sub = [&](int x, int y) { return binary(Op::sub, x, y); };
  auto mul = [&](int x, int y) { return binary(Op::mul, x, y); };
  auto div = [&](int x, int y) { return binary(Op::div, x, y); };
  auto un = [&](Op op, int x) { return unary(op, x); };
  auto c = [&](double v) { return constant(v); };
  switch (node.op) {
    case Op::add: return {kOne, kOne};
    case Op::sub: return {kOne, c(-1.0)};
    case Op::mul: return {b, a};
    case Op::div: return {div(kOne, b), un(Op::neg, div(id, b))};
    case Op::neg: return {c(-1.0), kZero};
    case Op::sqrt: return {div(c(0.5), id), kZero};
    case Op::cbrt: return {div(kOne, mul(c(3.0), mul(id, id))), kZero};
    case Op::exp: return {id, kZero};
    case Op::expm1: return {add(id, kOne), kZero};
    case Op::log: return {div(kOne, a), kZero};
    case Op::log1p: return {div(kOne, add(a, kOne)), kZero};
    case Op::log2: return {div(kOne, mul(a, c(0.69314718055994530942))), kZero};
    case Op::log10: return {div(kOne, mul(a, c(2.30258509299404568402))), kZero};
    case Op::sin: return {un(Op::cos, a), kZero};
    case Op::cos: return {un(Op::neg, un(Op::sin, a)), kZero};
    case Op::tan: return {add(kOne, mul(id, id)), kZero};
    case Op::asin: return {div(kOne, un(Op::sqrt, sub(kOne, mul(a, a)))), kZero};
    case Op::acos: return {un(Op::neg, div(kOne, un(Op::sqrt, sub(kOne, mul(a, a))))), kZero};
    case Op::atan: return {div(kOne, add(kOne, mul(a, a))), kZero};
    case Op::sinh: return {un(Op::cosh, a), kZero};
    case Op::cosh: return {un(Op::sinh, a), kZero};
    case Op::tanh: return {sub(kOne, mul(id, id)), kZero};
    case Op::erf: return {mul(c(1.12837916709551257390), un(Op::exp, un(Op::neg, mul(a, a)))), kZero};
    case Op::abs: return {un(Op::unit_sign, a), kZero};
    case Op::unit_sign: return {kZero, kZero};
    case Op::outward: return {kZero, kZero};  // piecewise constant
    case Op::copysign:  // |a| sgn(b): b enters only through its sign
      return {mul(un(Op::unit_sign, a), un(Op::unit_sign, b)), kZero};
    case Op::pow:  // a^b: b a^(b-1), a^b log a (not formed for a constant exponent)
      return {mul(b, binary(Op::pow, a, sub(b, kOne))), is_constant(b) ? kZero : mul(id, un(Op::log, a))};
    case Op::atan2: {  // atan2(y = a, x = b)
      const int r2 = add(mul(a, a), mul(b, b));
      return {div(b, r2), un(Op::neg, div(a, r2))};
    }
    case Op::hypot: return {div(a, id), div(b, id)};
    case Op::constant:
    case Op::input: break;
  }
  throw std::logic_error("backstep::codegen: no derivative rule");
}

inline std::vector<int> Graph::gradient(int root, const std::vector<int>& wrt) {
  const auto top = static_cast<std::size_t>(root) + 1;
  std::vector<int> adjoint(top, -1);  // -1: no path to root (yet)
  adjoint[root] = kOne;
  auto accumulate = [&](int child, int contribution) {
    if (contribution == kZero) return;
    int& slot = adjoint[static_cast<std::size_t>(child)];
    slot = slot < 0 ? contribution : binary(Op::add, slot, contribution);
  };
  // Nodes created during the sweep have ids above root: the loop never visits them.
  for (int id = root; id >= 0; --id) {
    const int g = adjoint[static_cast<std::size_t>(id)];
    if (g < 0 || g == kZero) continue;
    const Node node = this->node(id);
    if (node.op == Op::constant || node.op == Op::input) continue;
    const auto [pa, pb] = local_partials(id);
    accumulate(node.a, binary(Op::mul, g, pa));
    if (node.b >= 0) accumulate(node.b, binary(Op::mul, g, pb));
  }
  std::vector<int> out;
  out.reserve(wrt.size());
  for (int w : wrt) {
    const int value = static_cast<std::size_t>(w) < top ? adjoint[static_cast<std::size_t>(w)] : -1;
    out.push_back(value < 0 ? kZero : value);
  }
  return out;
}

/// A traced scalar: a node of the current Graph. Default and double construction make
/// constants, so plant code written for double (S(0.0), 2.0 * x, std::array<S, p>{}) traces.
struct Expr {
  int id = Graph::kZero;

  Expr() = default;
  Expr(double value) : id(Graph::current().constant(value)) {}  // NOLINT(runtime/explicit)
  Expr(int value) : Expr(static_cast<double>(value)) {}         // NOLINT(runtime/explicit)
  static Expr node(int id) {
    Expr e;
    e.id = id;
    return e;
  }
  /// The value at the trace point.
  double trace_value() const { return Graph::current().node(id).trace; }

  Expr& operator+=(const Expr& b) { return *this = node(Graph::current().binary(Op::add, id, b.id)); }
  Expr& operator-=(const Expr& b) { return *this = node(Graph::current().binary(Op::sub, id, b.id)); }
  Expr& operator*=(const Expr& b) { return *this = node(Graph::current().binary(Op::mul, id, b.id)); }
  Expr& operator/=(const Expr& b) { return *this = node(Graph::current().binary(Op::div, id, b.id)); }
};

namespace detail {
inline Expr apply(Op op, const Expr& a) { return Expr::node(Graph::current().unary(op, a.id)); }
inline Expr apply(Op op, const Expr& a, const Expr& b) {
  return Expr::node(Graph::current().binary(op, a.id, b.id));
}
// a - b held (or not) at the trace point: recorded as a guard on the side that held.
inline bool compare(const Expr& a, const Expr& b, bool strict, bool greater, const char* what) {
  Graph& g = Graph::current();
  const double ta = g.node(a.id).trace, tb = g.node(b.id).trace;
  const int difference = greater ? g.binary(Op::sub, a.id, b.id) : g.binary(Op::sub, b.id, a.id);
  // difference > 0 (strict) or >= 0 is what the comparison asserts.
  const bool holds = greater ? (strict ? ta > tb : ta >= tb) : (strict ? ta < tb : ta <= tb);
  if (g.is_constant(difference)) return holds;  // decided for every input
  if (holds) {
    g.add_guard(difference, strict, std::string(what) + " held at the trace point");
  } else {  // the negation holds: difference <= 0 (strict) or < 0, i.e. -difference >= 0 or > 0
    g.add_guard(g.unary(Op::neg, difference), !strict,
                std::string("the negation of ") + what + " held at the trace point");
  }
  return holds;
}
}  // namespace detail

inline Expr operator+(const Expr& a, const Expr& b) { return detail::apply(Op::add, a, b); }
inline Expr operator-(const Expr& a, const Expr& b) { return detail::apply(Op::sub, a, b); }
inline Expr operator*(const Expr& a, const Expr& b) { return detail::apply(Op::mul, a, b); }
inline Expr operator/(const Expr& a, const Expr& b) { return detail::apply(Op::div, a, b); }
inline Expr operator-(const Expr& a) { return detail::apply(Op::neg, a); }
inline Expr operator+(const Expr& a) { return a; }

/// Comparisons on traced values follow the branch taken at the trace point and record a guard.
inline bool operator>(const Expr& a, const Expr& b) { return detail::compare(a, b, true, true, "a comparison >"); }
inline bool operator>=(const Expr& a, const Expr& b) { return detail::compare(a, b, false, true, "a comparison >="); }
inline bool operator<(const Expr& a, const Expr& b) { return detail::compare(a, b, true, false, "a comparison <"); }
inline bool operator<=(const Expr& a, const Expr& b) { return detail::compare(a, b, false, false, "a comparison <="); }
// Equality is exact only for expressions that fold to the same node; plants should not branch on it.
inline bool operator==(const Expr& a, const Expr& b) {
  if (a.id == b.id) return true;
  const Graph& g = Graph::current();
  if (g.is_constant(a.id) && g.is_constant(b.id)) return g.node(a.id).constant == g.node(b.id).constant;
  throw std::logic_error("backstep::codegen: a plant compared traced values with ==, which tracing cannot decide");
}
inline bool operator!=(const Expr& a, const Expr& b) { return !(a == b); }

#define BACKSTEP_CODEGEN_UNARY(name, op) \
  inline Expr name(const Expr& a) { return detail::apply(Op::op, a); }
BACKSTEP_CODEGEN_UNARY(sqrt, sqrt)
BACKSTEP_CODEGEN_UNARY(cbrt, cbrt)
BACKSTEP_CODEGEN_UNARY(exp, exp)
BACKSTEP_CODEGEN_UNARY(expm1, expm1)
BACKSTEP_CODEGEN_UNARY(log, log)
BACKSTEP_CODEGEN_UNARY(log1p, log1p)
BACKSTEP_CODEGEN_UNARY(log2, log2)
BACKSTEP_CODEGEN_UNARY(log10, log10)
BACKSTEP_CODEGEN_UNARY(sin, sin)
BACKSTEP_CODEGEN_UNARY(cos, cos)
BACKSTEP_CODEGEN_UNARY(tan, tan)
BACKSTEP_CODEGEN_UNARY(asin, asin)
BACKSTEP_CODEGEN_UNARY(acos, acos)
BACKSTEP_CODEGEN_UNARY(atan, atan)
BACKSTEP_CODEGEN_UNARY(sinh, sinh)
BACKSTEP_CODEGEN_UNARY(cosh, cosh)
BACKSTEP_CODEGEN_UNARY(tanh, tanh)
BACKSTEP_CODEGEN_UNARY(erf, erf)
BACKSTEP_CODEGEN_UNARY(abs, abs)
BACKSTEP_CODEGEN_UNARY(fabs, abs)
#undef BACKSTEP_CODEGEN_UNARY

inline Expr pow(const Expr& a, const Expr& b) { return detail::apply(Op::pow, a, b); }
inline Expr atan2(const Expr& y, const Expr& x) { return detail::apply(Op::atan2, y, x); }
inline Expr hypot(const Expr& x, const Expr& y) { return detail::apply(Op::hypot, x, y); }
inline Expr copysign(const Expr& a, const Expr& b) { return detail::apply(Op::copysign, a, b); }
/// 1 where `distance` ≥ 0 and `rate` > 0, else 0, decided at run time (derivative 0).
inline Expr outward(const Expr& distance, const Expr& rate) { return detail::apply(Op::outward, distance, rate); }
/// fmin/fmax select an argument: the choice at the trace point, guarded.
inline Expr fmin(const Expr& a, const Expr& b) { return b < a ? b : a; }
inline Expr fmax(const Expr& a, const Expr& b) { return b > a ? b : a; }
#define BACKSTEP_CODEGEN_MIXED(name)                                                   \
  inline Expr name(const Expr& a, double b) { return name(a, Expr(b)); }               \
  inline Expr name(double a, const Expr& b) { return name(Expr(a), b); }
BACKSTEP_CODEGEN_MIXED(pow)
BACKSTEP_CODEGEN_MIXED(atan2)
BACKSTEP_CODEGEN_MIXED(hypot)
BACKSTEP_CODEGEN_MIXED(copysign)
BACKSTEP_CODEGEN_MIXED(fmin)
BACKSTEP_CODEGEN_MIXED(fmax)
#undef BACKSTEP_CODEGEN_MIXED

/// The trace-point value of a traced scalar (value_of of doubles and duals, found by ADL); only
/// diagnostics in plant code (an error message on a guarded branch) should need it.
inline double value_of(const Expr& x) { return x.trace_value(); }

}  // namespace backstep::codegen

