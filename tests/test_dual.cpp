// Dual numbers against analytic derivatives: first derivatives of every function, and nested
// (second and third) derivatives, to rounding.
#include "backstep/dual.hpp"

#include <array>
#include <cmath>
#include <limits>

#include <gtest/gtest.h>

namespace backstep {
namespace {

using D1 = Dual<double, 1>;
using D2 = Dual<double, 2>;

constexpr double kTight = 4 * std::numeric_limits<double>::epsilon();

void expect_relative(double actual, double expected, double tolerance = kTight) {
  EXPECT_NEAR(actual, expected, tolerance * std::max(1.0, std::abs(expected)));
}

TEST(Dual, ArithmeticFollowsTheProductAndQuotientRules) {
  const D2 x = D2::variable(1.7, 0);
  const D2 y = D2::variable(-0.6, 1);
  const D2 f = (x * y + 3.0) / (x - y) - 2.0 * x + y / 4.0 - 1.0 / y;
  // f = (xy+3)/(x-y) - 2x + y/4 - 1/y
  const double xv = 1.7, yv = -0.6, den = xv - yv;
  const double dfdx = (yv * den - (xv * yv + 3.0)) / (den * den) - 2.0;
  const double dfdy = (xv * den + (xv * yv + 3.0)) / (den * den) + 0.25 + 1.0 / (yv * yv);
  expect_relative(f.v, (xv * yv + 3.0) / den - 2.0 * xv + yv / 4.0 - 1.0 / yv);
  expect_relative(f.d[0], dfdx);
  expect_relative(f.d[1], dfdy);
}

TEST(Dual, ElementaryFunctionsMatchAnalyticDerivatives) {
  const double a = 0.37;
  const D1 x = D1::variable(a, 0);
  struct Case {
    const char* name;
    D1 value;
    double f, df;
  };
  const Case cases[] = {
      {"sqrt", sqrt(x), std::sqrt(a), 0.5 / std::sqrt(a)},
      {"cbrt", cbrt(x), std::cbrt(a), 1.0 / (3.0 * std::cbrt(a) * std::cbrt(a))},
      {"exp", exp(x), std::exp(a), std::exp(a)},
      {"expm1", expm1(x), std::expm1(a), std::exp(a)},
      {"log", log(x), std::log(a), 1.0 / a},
      {"log1p", log1p(x), std::log1p(a), 1.0 / (1.0 + a)},
      {"sin", sin(x), std::sin(a), std::cos(a)},
      {"cos", cos(x), std::cos(a), -std::sin(a)},
      {"tan", tan(x), std::tan(a), 1.0 / (std::cos(a) * std::cos(a))},
      {"atan", atan(x), std::atan(a), 1.0 / (1.0 + a * a)},
      {"sinh", sinh(x), std::sinh(a), std::cosh(a)},
      {"cosh", cosh(x), std::cosh(a), std::sinh(a)},
      {"tanh", tanh(x), std::tanh(a), 1.0 / (std::cosh(a) * std::cosh(a))},
      {"abs(-x)", abs(-x), a, 1.0},  // d|-x|/dx = sign(x)
      {"pow(x,2.5)", pow(x, 2.5), std::pow(a, 2.5), 2.5 * std::pow(a, 1.5)},
      {"pow(x,-3)", pow(x, -3), std::pow(a, -3), -3.0 * std::pow(a, -4)},
      {"pow(x,x)", pow(x, x), std::pow(a, a), std::pow(a, a) * (std::log(a) + 1.0)},
      {"pow(2,x)", pow(2.0, x), std::pow(2.0, a), std::pow(2.0, a) * std::log(2.0)},
      {"atan2(x,1-x)", atan2(x, 1.0 - x), std::atan2(a, 1.0 - a),
       1.0 / (a * a + (1 - a) * (1 - a))},
      {"hypot(x,2x)", hypot(x, 2.0 * x), std::sqrt(5.0) * a, std::sqrt(5.0)},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.name);
    expect_relative(c.value.v, c.f);
    expect_relative(c.value.d[0], c.df, 8 * kTight);
  }
}

TEST(Dual, NestedDualsGiveSecondAndThirdDerivatives) {
  // f(t) = exp(sin t) · t³ ; derivatives by hand.
  using J1 = Dual<double, 1>;
  using J2 = Dual<J1, 1>;
  using J3 = Dual<J2, 1>;
  const double t = 0.8;
  const J3 x = J3::variable(J2::variable(J1::variable(t, 0), 0), 0);
  const J3 f = exp(sin(x)) * x * x * x;
  const double s = std::sin(t), c = std::cos(t), e = std::exp(s);
  const double g = e, g1 = e * c, g2 = e * (c * c - s), g3 = e * (c * c * c - 3 * s * c - c);
  const double h = t * t * t, h1 = 3 * t * t, h2 = 6 * t, h3 = 6;
  expect_relative(f.v.v.v, g * h);
  expect_relative(f.derivative(0).v.v, g1 * h + g * h1);
  expect_relative(f.derivative(0).derivative(0).v, g2 * h + 2 * g1 * h1 + g * h2, 16 * kTight);
  expect_relative(f.derivative(0).derivative(0).d[0], g3 * h + 3 * g2 * h1 + 3 * g1 * h2 + g * h3, 32 * kTight);
  // Symmetric paths through the nest agree.
  EXPECT_DOUBLE_EQ(f.derivative(0).v.v, f.v.derivative(0).v);
  EXPECT_DOUBLE_EQ(f.derivative(0).v.v, f.v.v.d[0]);
}

TEST(Dual, NestedMixedPartialsOfTwoVariables) {
  // f(x, y) = x² y + sqrt(x y); Hessian by nesting Dual<Dual<double,2>,2>.
  using Inner = Dual<double, 2>;
  using Outer = Dual<Inner, 2>;
  const double xv = 1.3, yv = 0.7;
  const Outer x = Outer::variable(Inner::variable(xv, 0), 0);
  const Outer y = Outer::variable(Inner::variable(yv, 1), 1);
  const Outer f = x * x * y + sqrt(x * y);
  const double r = std::sqrt(xv * yv);
  expect_relative(f.derivative(0).v, 2 * xv * yv + 0.5 * yv / r);
  expect_relative(f.derivative(1).v, xv * xv + 0.5 * xv / r);
  expect_relative(f.derivative(0).d[0], 2 * yv - 0.25 * yv * yv / (r * r * r), 8 * kTight);
  expect_relative(f.derivative(1).d[1], -0.25 * xv * xv / (r * r * r), 8 * kTight);
  expect_relative(f.derivative(0).d[1], 2 * xv + 0.25 / r, 8 * kTight);
  EXPECT_DOUBLE_EQ(f.derivative(0).d[1], f.derivative(1).d[0]);
}

TEST(Dual, SparseNestedLayersHoldOnlyNonzeroComponents) {
  // f(x, y; c) = c x + y² + x/y with c constant, on Dual<Dual<double, 3>, 3>: direction 2 is
  // never seeded, so no layer may hold it, and every held component must be exact.
  using Inner = Dual<double, 3>;
  using Outer = Dual<Inner, 3>;
  const double xv = 0.9, yv = -1.6, cv = 2.2;
  const Outer x = Outer::variable(Inner::variable(xv, 0), 0);
  const Outer y = Outer::variable(Inner::variable(yv, 1), 1);
  const Outer c(cv);
  EXPECT_FALSE(c.has_derivative(0));
  const Outer f = c * x + y * y + x / y;
  EXPECT_TRUE(f.has_derivative(0));
  EXPECT_TRUE(f.has_derivative(1));
  EXPECT_FALSE(f.has_derivative(2));
  EXPECT_EQ(f.derivative(2).v, 0.0);
  expect_relative(f.v.v, cv * xv + yv * yv + xv / yv);
  expect_relative(f.derivative(0).v, cv + 1.0 / yv);
  expect_relative(f.derivative(1).v, 2.0 * yv - xv / (yv * yv));
  expect_relative(f.derivative(0).d[0], 0.0);
  expect_relative(f.derivative(0).d[1], -1.0 / (yv * yv));
  expect_relative(f.derivative(1).d[1], 2.0 + 2.0 * xv / (yv * yv * yv));
  EXPECT_EQ(f.derivative(1).d[2], 0.0);

  // The same function with c seeded too: the x, y components must not change.
  const Outer c_seeded = Outer::variable(Inner::variable(cv, 2), 2);
  const Outer g = c_seeded * x + y * y + x / y;
  for (int i = 0; i < 2; ++i)
    for (int j = 0; j < 2; ++j) EXPECT_DOUBLE_EQ(g.derivative(i).d[j], f.derivative(i).d[j]);
  expect_relative(g.derivative(2).d[0], 1.0);  // ∂²g/∂c∂x

  // Copies, in-place sums over disjoint held sets and negation keep exactly the held set.
  Outer h = c;  // constant
  h += y;
  h -= x;
  const Outer k = -h;
  EXPECT_FALSE(k.has_derivative(2));
  EXPECT_EQ(k.derivative(0).v, 1.0);
  EXPECT_EQ(k.derivative(1).v, -1.0);
  expect_relative(k.v.v, -(cv + yv - xv));
}

TEST(Dual, QuotientsOfNestedDualsGiveThirdDerivatives) {
  // f(t) = 1/(2 - t) and g(t) = t/(2 - t) = 2f - 1, through the quotient of two duals and
  // through a number over a dual: f^(k) = k!/(2 - t)^(k+1).
  using J1 = Dual<double, 1>;
  using J2 = Dual<J1, 1>;
  using J3 = Dual<J2, 1>;
  const double t = 0.7, r = 1.0 / (2.0 - t);
  const J3 x = J3::variable(J2::variable(J1::variable(t, 0), 0), 0);
  const J3 f_scalar = 1.0 / (2.0 - x);
  const J3 f_dual = J3(1.0) / (2.0 - x);
  const J3 g = x / (2.0 - x);
  const double expected[4] = {r, r * r, 2 * r * r * r, 6 * r * r * r * r};
  for (const J3* f : {&f_scalar, &f_dual}) {
    expect_relative(f->v.v.v, expected[0]);
    expect_relative(f->derivative(0).v.v, expected[1]);
    expect_relative(f->derivative(0).derivative(0).v, expected[2], 8 * kTight);
    expect_relative(f->derivative(0).derivative(0).d[0], expected[3], 16 * kTight);
  }
  expect_relative(g.v.v.v, 2 * expected[0] - 1.0);
  expect_relative(g.derivative(0).derivative(0).d[0], 2 * expected[3], 16 * kTight);
}

TEST(Dual, InPlaceSeedingMatchesTheConstructors) {
  using Inner = Dual<double, 3>;
  using Middle = Dual<Inner, 3>;
  using Outer = Dual<Middle, 3>;
  const double xv = -0.4;
  const Outer built = Outer::variable(Middle::variable(Inner::variable(xv, 1), 1), 1);
  const Outer y = Outer::variable(Middle::variable(Inner::variable(0.3, 0), 0), 0);
  const Outer z = Outer::variable(Middle::variable(Inner::variable(1.1, 2), 2), 2);
  Outer seeded = y * z * y;  // holds directions 0 and 2 at every layer before the reset
  ASSERT_TRUE(seeded.has_derivative(0) && seeded.v.has_derivative(2));
  seeded.set_variable(xv, 1);
  for (int k = 0; k < 3; ++k) {
    EXPECT_EQ(seeded.has_derivative(k), built.has_derivative(k)) << k;
    EXPECT_EQ(seeded.v.has_derivative(k), built.v.has_derivative(k)) << k;
    EXPECT_EQ(seeded.derivative(k).derivative(k).d[k], built.derivative(k).derivative(k).d[k]);
    EXPECT_EQ(seeded.v.v.d[k], built.v.v.d[k]) << k;
  }
  EXPECT_EQ(seeded.v.v.v, xv);
  EXPECT_EQ(seeded.derivative(1).v.v, 1.0);

  seeded.set_constant(2.5);  // every layer drops its derivatives
  EXPECT_EQ(seeded.v.v.v, 2.5);
  for (int k = 0; k < 3; ++k) {
    EXPECT_FALSE(seeded.has_derivative(k)) << k;
    EXPECT_FALSE(seeded.v.has_derivative(k)) << k;
    EXPECT_EQ(seeded.v.v.d[k], 0.0) << k;
  }
}

TEST(Dual, ComparisonsUseValuesAndValueOfStripsNesting) {
  using Outer = Dual<Dual<double, 1>, 2>;
  const Outer a = Outer::variable(Dual<double, 1>::variable(2.5, 0), 1);
  EXPECT_TRUE(a > 2.0);
  EXPECT_TRUE(a < Outer(3.0));
  EXPECT_FALSE(a == 2.4);
  EXPECT_EQ(value_of(a), 2.5);
  EXPECT_TRUE(isfinite(a));
  EXPECT_FALSE(isfinite(sqrt(Outer(-1.0))));
}

// A symmetric nest (set_symmetric_variable) stores each mixed partial once, in non-increasing
// order of the layers' directions. Against the general nest of the same function at depth 4:
// every component the symmetric nest keeps is the same, it keeps fewer, and symmetric_partial
// gives each first partial with all of its derivatives.
using Sym1 = Dual<double, 3>;
using Sym4 = Dual<Dual<Dual<Sym1, 3>, 3>, 3>;
using Sym3 = Sym4::Scalar;

template <class S>
S mixed_function(const std::array<S, 3>& x) {
  using std::exp;
  using std::sin;
  using std::sqrt;
  S sum{};  // zero-initialized: it must allow every direction
  sum += x[0] * x[1] * x[1] * x[2] + sin(x[0] * x[2]) + sqrt(x[1] + 3.0) / x[0];
  sum -= exp(x[2] * x[1]) * x[2] * x[2] * 0.25;
  return sum;
}
// Component `path` of a depth-3 nest (-1: the value part of that layer).
double component(const Sym3& x, const std::array<int, 3>& path) {
  const Sym3::Scalar y = path[0] < 0 ? x.v : x.derivative(path[0]);
  const Sym1 z = path[1] < 0 ? y.v : y.derivative(path[1]);
  return path[2] < 0 ? z.v : z.d[path[2]];
}
bool non_increasing(const std::array<int, 3>& path) {
  int last = 3;
  for (int k : path) {
    if (k < 0) continue;
    if (k > last) return false;
    last = k;
  }
  return true;
}
template <class T>
long held_components(const T& x) {
  if constexpr (!is_dual<T>::value) {
    return 1;
  } else {
    long count = held_components(x.v);
    for (int k = 0; k < T::kDirections; ++k)
      if (x.has_derivative(k)) count += held_components(x.d[k]);
    return count;
  }
}

TEST(Dual, SymmetricNestKeepsEachMixedPartialOnceAndGivesCompletePartials) {
  const std::array<double, 3> point{0.7, -0.4, 1.3};
  std::array<Sym4, 3> general, symmetric;
  for (int m = 0; m < 3; ++m) {
    general[m].set_variable(point[m], m);
    symmetric[m].set_symmetric_variable(point[m], m);
  }
  const Sym4 f = mixed_function(general), g = mixed_function(symmetric);
  EXPECT_LT(held_components(g), held_components(f) * 2 / 3);
  int compared = 0;
  for (int j = 0; j < 3; ++j) {
    Sym3 partial;
    symmetric_partial(g, j, partial);
    const Sym3& expected = f.d[j];  // the general nest's ∂f/∂x_j, complete
    for (int a = -1; a < 3; ++a)
      for (int b = -1; b < 3; ++b)
        for (int c = -1; c < 3; ++c) {
          const std::array<int, 3> path{a, b, c};
          if (!non_increasing(path)) continue;
          expect_relative(component(partial, path), component(expected, path), 1e-14);
          ++compared;
        }
  }
  EXPECT_EQ(compared, 3 * 38);
}

}  // namespace
}  // namespace backstep
