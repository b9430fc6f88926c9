// The expression DAG of the generator (codegen/expression.hpp): one node per distinct
// operation, folding of constants and structural zeros, guards on comparisons, and the reverse
// sweep's partials of every function against the dual numbers' (the generic path's rules).
#include <cmath>
#include <functional>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "backstep/codegen/expression.hpp"
#include "backstep/dual.hpp"

namespace backstep::codegen {
namespace {

TEST(CodegenExpression, BuildsEachDistinctOperationOnce) {
  Graph g;
  const Graph::Scope scope(g);
  const Expr x = Expr::node(g.input("x", 0.3)), y = Expr::node(g.input("y", -0.2));
  const std::size_t before = g.size();
  const Expr a = x * y + sin(x);
  const std::size_t after = g.size();
  const Expr b = sin(x) + y * x;  // the same sum, operands swapped
  EXPECT_EQ(a.id, b.id);
  EXPECT_EQ(g.size(), after);
  EXPECT_EQ(after - before, 3u);  // x*y, sin x, the sum
}

TEST(CodegenExpression, FoldsConstantsAndStructuralZeros) {
  Graph g;
  const Graph::Scope scope(g);
  const Expr x = Expr::node(g.input("x", 0.3));
  EXPECT_EQ((x * 0.0).id, Graph::kZero);
  EXPECT_EQ((x - x).id, Graph::kZero);
  EXPECT_EQ((x + 0.0).id, x.id);
  EXPECT_EQ((x * 1.0).id, x.id);
  EXPECT_EQ((x / x).id, Graph::kOne);
  EXPECT_EQ((-(-x)).id, x.id);
  const Expr folded = sqrt(Expr(4.0)) * 3.0;
  ASSERT_TRUE(g.is_constant(folded.id));
  EXPECT_EQ(g.node(folded.id).constant, 6.0);
  EXPECT_EQ((2.0 * (3.0 * x)).id, (6.0 * x).id);  // constants gathered
}

TEST(CodegenExpression, RecordsTheComparisonsTakenAsGuards) {
  Graph g;
  const Graph::Scope scope(g);
  const Expr x = Expr::node(g.input("x", 0.3));
  EXPECT_TRUE(x > 0.0);
  EXPECT_FALSE(x < 0.0);
  EXPECT_TRUE(x > 0.0);  // the same comparison again: one guard
  ASSERT_EQ(g.guards().size(), 2u);
  EXPECT_TRUE(g.guards()[0].strict);   // x > 0
  EXPECT_FALSE(g.guards()[1].strict);  // not (x < 0): x >= 0
  EXPECT_TRUE(Expr(1.0) > 0.0);        // decided for every input: no guard
  EXPECT_EQ(g.guards().size(), 2u);
}

// Every function's partials by the reverse sweep, evaluated at the trace point, against the
// dual numbers' at the same point.
TEST(CodegenExpression, GradientsMatchTheDualNumbersForEveryFunction) {
  using D = Dual<double, 2>;
  struct Case {
    std::string name;
    std::function<Expr(const Expr&, const Expr&)> symbolic;
    std::function<D(const D&, const D&)> dual;
  };
  const std::vector<Case> cases = {
      {"a*b+a/b", [](const Expr& a, const Expr& b) { return a * b + a / b; },
       [](const D& a, const D& b) { return a * b + a / b; }},
      {"a-b", [](const Expr& a, const Expr& b) { return a - b; }, [](const D& a, const D& b) { return a - b; }},
      {"sqrt", [](const Expr& a, const Expr&) { return sqrt(a); }, [](const D& a, const D&) { return sqrt(a); }},
      {"cbrt", [](const Expr& a, const Expr&) { return cbrt(a); }, [](const D& a, const D&) { return cbrt(a); }},
      {"exp", [](const Expr& a, const Expr&) { return exp(a); }, [](const D& a, const D&) { return exp(a); }},
      {"expm1", [](const Expr& a, const Expr&) { return expm1(a); }, [](const D& a, const D&) { return expm1(a); }},
      {"log", [](const Expr& a, const Expr&) { return log(a); }, [](const D& a, const D&) { return log(a); }},
      {"log1p", [](const Expr& a, const Expr&) { return log1p(a); }, [](const D& a, const D&) { return log1p(a); }},
      {"log2", [](const Expr& a, const Expr&) { return log2(a); }, [](const D& a, const D&) { return log2(a); }},
      {"log10", [](const Expr& a, const Expr&) { return log10(a); }, [](const D& a, const D&) { return log10(a); }},
      {"sin", [](const Expr& a, const Expr&) { return sin(a); }, [](const D& a, const D&) { return sin(a); }},
      {"cos", [](const Expr& a, const Expr&) { return cos(a); }, [](const D& a, const D&) { return cos(a); }},
      {"tan", [](const Expr& a, const Expr&) { return tan(a); }, [](const D& a, const D&) { return tan(a); }},
      {"asin", [](const Expr& a, const Expr&) { return asin(a); }, [](const D& a, const D&) { return asin(a); }},
      {"acos", [](const Expr& a, const Expr&) { return acos(a); }, [](const D& a, const D&) { return acos(a); }},
      {"atan", [](const Expr& a, const Expr&) { return atan(a); }, [](const D& a, const D&) { return atan(a); }},
      {"sinh", [](const Expr& a, const Expr&) { return sinh(a); }, [](const D& a, const D&) { return sinh(a); }},
      {"cosh", [](const Expr& a, const Expr&) { return cosh(a); }, [](const D& a, const D&) { return cosh(a); }},
      {"tanh", [](const Expr& a, const Expr&) { return tanh(a); }, [](const D& a, const D&) { return tanh(a); }},
      {"erf", [](const Expr& a, const Expr&) { return erf(a); }, [](const D& a, const D&) { return erf(a); }},
      {"abs(b)", [](const Expr&, const Expr& b) { return abs(b); }, [](const D&, const D& b) { return abs(b); }},
      {"copysign", [](const Expr& a, const Expr& b) { return copysign(a, b); },
       [](const D& a, const D& b) { return copysign(a, b); }},
      {"pow", [](const Expr& a, const Expr& b) { return pow(a, b); }, [](const D& a, const D& b) { return pow(a, b); }},
      {"pow(a,3)", [](const Expr& a, const Expr&) { return pow(a, 3.0); },
       [](const D& a, const D&) { return pow(a, D(3.0)); }},
      {"atan2", [](const Expr& a, const Expr& b) { return atan2(a, b); },
       [](const D& a, const D& b) { return atan2(a, b); }},
      {"hypot", [](const Expr& a, const Expr& b) { return hypot(a, b); },
       [](const D& a, const D& b) { return hypot(a, b); }},
  };
  const double a0 = 0.3, b0 = -0.7;
  for (const Case& c : cases) {
    Graph g;
    const Graph::Scope scope(g);
    const Expr a = Expr::node(g.input("a", a0)), b = Expr::node(g.input("b", b0));
    const Expr f = c.symbolic(a, b);
    const std::vector<int> gradient = g.gradient(f.id, {a.id, b.id});
    const D expected = c.dual(D::variable(a0, 0), D::variable(b0, 1));
    EXPECT_NEAR(g.node(f.id).trace, expected.v, 1e-15 * std::max(1.0, std::abs(expected.v))) << c.name;
    for (int k = 0; k < 2; ++k)
      EXPECT_NEAR(g.node(gradient[k]).trace, expected.d[k], 1e-14 * std::max(1.0, std::abs(expected.d[k])))
          << c.name << " d/d" << (k == 0 ? "a" : "b");
  }
}

}  // namespace
}  // namespace backstep::codegen
