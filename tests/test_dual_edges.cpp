// Dual numbers at the edges: every compound operator against its non-compound form when the
// argument aliases the target or a part of it; the two-argument functions (hypot, atan2, pow)
// at zeros, signs, huge and tiny magnitudes and branch cuts, against closed forms and finite
// differences, to second order through nesting; the one-argument functions likewise; mixed
// double/Dual calls and Eigen expressions mixing Dual and double.
#include <cmath>
#include <functional>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include <Eigen/Core>

#include <gtest/gtest.h>

#include "backstep/dual.hpp"

namespace backstep {
namespace {

constexpr double kEps = std::numeric_limits<double>::epsilon();
constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

using D1 = Dual<double, 1>;
using D2 = Dual<double, 2>;
using D3 = Dual<double, 3>;
using N2 = Dual<D3, 3>;                          // sparse outer layer over a dense one
using N3 = Dual<Dual<Dual<double, 2>, 2>, 2>;    // three layers
using J1 = Dual<double, 1>;
using J2 = Dual<J1, 1>;                          // f, f', f'' in one variable
using P1 = Dual<double, 2>;
using P2 = Dual<P1, 2>;                          // gradient and Hessian in two variables

// |actual - expected| ≤ tolerance |expected|; exact when expected is infinite, and below the
// normal range when it is 0 (an underflowed closed form).
void expect_relative(double actual, double expected, double tolerance, const std::string& what) {
  if (std::isnan(expected)) {
    EXPECT_TRUE(std::isnan(actual)) << what << ": " << actual << ", expected NaN";
  } else if (std::isinf(expected)) {
    EXPECT_EQ(actual, expected) << what;
  } else if (expected == 0.0) {
    EXPECT_LT(std::abs(actual), std::numeric_limits<double>::min()) << what;
  } else {
    EXPECT_NEAR(actual, expected, tolerance * std::abs(expected)) << what;
  }
}

// Bitwise the same number (NaN matches NaN), every held component, and the same held sets.
template <class T>
void expect_identical(const T& a, const T& b, const std::string& where) {
  if constexpr (is_dual<T>::value) {
    EXPECT_EQ(a.held_directions(), b.held_directions()) << where;
    expect_identical(a.v, b.v, where + ".v");
    for (int k = 0; k < T::kDirections; ++k)
      if (a.has_derivative(k) && b.has_derivative(k))
        expect_identical(a.d[k], b.d[k], where + ".d[" + std::to_string(k) + "]");
  } else {
    if (std::isnan(a) && std::isnan(b)) return;
    EXPECT_EQ(a, b) << where;
  }
}

// ---- aliasing of the compound operators ---------------------------------------------------

// GCC cannot see that a sparse layer's copy writes every held component the test then reads.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif

// x OP= part(x) must equal x OP copy-of-part(x), for every operator: `part` returns a reference
// to x itself or to one of its components.
template <class D, class Part>
void expect_compound_operators_tolerate_aliasing(const D& x0, Part part, const std::string& name) {
  {
    D x = x0;
    const auto arg = part(x);
    const D expected = x0 + arg;
    x += part(x);
    expect_identical(x, expected, name + " +=");
  }
  {
    D x = x0;
    const auto arg = part(x);
    const D expected = x0 - arg;
    x -= part(x);
    expect_identical(x, expected, name + " -=");
  }
  {
    D x = x0;
    const auto arg = part(x);
    const D expected = x0 * arg;
    x *= part(x);
    expect_identical(x, expected, name + " *=");
  }
  {
    D x = x0;
    const auto arg = part(x);
    const D expected = x0 / arg;
    x /= part(x);
    expect_identical(x, expected, name + " /=");
  }
}

// A value whose every layer holds every direction, all components distinct and nonzero.
template <class D>
D generic_value() {
  using T = typename D::Scalar;
  D x(0.0);
  for (int k = 0; k < D::kDirections; ++k) {
    T inner;
    if constexpr (is_dual<T>::value) {
      inner = generic_value<T>() * (0.3 + 0.1 * k);
    } else {
      inner = 0.3 + 0.1 * k;
    }
    D seed = D::variable(inner, k);
    x += seed * seed * (1.0 + 0.5 * k);
  }
  return x + 1.7;
}

TEST(DualAliasing, DenseLayerCompoundOperatorsMatchTheirNonCompoundForms) {
  const D3 x = generic_value<D3>();
  ASSERT_NE(x.d[2], 0.0);
  expect_compound_operators_tolerate_aliasing(x, [](D3& y) -> D3& { return y; }, "x");
  expect_compound_operators_tolerate_aliasing(x, [](D3& y) -> double& { return y.v; }, "x.v");
  expect_compound_operators_tolerate_aliasing(x, [](D3& y) -> double& { return y.d[0]; }, "x.d[0]");
  expect_compound_operators_tolerate_aliasing(x, [](D3& y) -> double& { return y.d[2]; }, "x.d[2]");
}

TEST(DualAliasing, NestedLayerCompoundOperatorsMatchTheirNonCompoundForms) {
  const N2 x = generic_value<N2>();
  ASSERT_EQ(x.held_directions(), 7u);
  expect_compound_operators_tolerate_aliasing(x, [](N2& y) -> N2& { return y; }, "x");
  expect_compound_operators_tolerate_aliasing(x, [](N2& y) -> D3& { return y.v; }, "x.v");
  expect_compound_operators_tolerate_aliasing(x, [](N2& y) -> D3& { return y.d[0]; }, "x.d[0]");
  expect_compound_operators_tolerate_aliasing(x, [](N2& y) -> D3& { return y.d[2]; }, "x.d[2]");
  expect_compound_operators_tolerate_aliasing(x, [](N2& y) -> double& { return y.v.v; }, "x.v.v");
  expect_compound_operators_tolerate_aliasing(x, [](N2& y) -> double& { return y.v.d[1]; }, "x.v.d[1]");
  expect_compound_operators_tolerate_aliasing(x, [](N2& y) -> double& { return y.d[1].v; }, "x.d[1].v");
  expect_compound_operators_tolerate_aliasing(x, [](N2& y) -> double& { return y.d[1].d[2]; },
                                              "x.d[1].d[2]");
}

TEST(DualAliasing, ThreeLayerCompoundOperatorsMatchTheirNonCompoundForms) {
  using M = N3::Scalar;
  using I = M::Scalar;
  const N3 x = generic_value<N3>();
  expect_compound_operators_tolerate_aliasing(x, [](N3& y) -> N3& { return y; }, "x");
  expect_compound_operators_tolerate_aliasing(x, [](N3& y) -> M& { return y.v; }, "x.v");
  expect_compound_operators_tolerate_aliasing(x, [](N3& y) -> M& { return y.d[1]; }, "x.d[1]");
  expect_compound_operators_tolerate_aliasing(x, [](N3& y) -> I& { return y.v.v; }, "x.v.v");
  expect_compound_operators_tolerate_aliasing(x, [](N3& y) -> I& { return y.d[0].v; }, "x.d[0].v");
  expect_compound_operators_tolerate_aliasing(x, [](N3& y) -> I& { return y.v.d[1]; }, "x.v.d[1]");
  expect_compound_operators_tolerate_aliasing(x, [](N3& y) -> I& { return y.d[1].d[0]; },
                                              "x.d[1].d[0]");
  expect_compound_operators_tolerate_aliasing(x, [](N3& y) -> double& { return y.v.v.v; }, "x.v.v.v");
  expect_compound_operators_tolerate_aliasing(x, [](N3& y) -> double& { return y.d[1].d[0].d[1]; },
                                              "x.d[1].d[0].d[1]");
}

TEST(DualAliasing, SelfQuotientIsOneWithVanishingDerivatives) {
  N2 x = generic_value<N2>();
  x /= x;
  EXPECT_NEAR(x.v.v, 1.0, kEps);
  for (int k = 0; k < 3; ++k) {
    EXPECT_NEAR(x.v.d[k], 0.0, 4 * kEps) << k;
    EXPECT_NEAR(x.derivative(k).v, 0.0, 4 * kEps) << k;
    for (int j = 0; j < 3; ++j) EXPECT_NEAR(x.derivative(k).d[j], 0.0, 16 * kEps) << k << j;
  }
}

TEST(DualAliasing, ScalingByOwnValueSquaresTheValueOnly) {
  // x *= x.v is x · x.v: value v², derivatives v d_k (not v² d_k).
  D3 x = D3::variable(3.0, 1);
  x *= x.v;
  EXPECT_EQ(x.v, 9.0);
  EXPECT_EQ(x.d[1], 3.0);
  EXPECT_EQ(x.d[0], 0.0);
}

// ---- second-order checks ------------------------------------------------------------------

// f(x, y) on P2 at (x, y): value, gradient and Hessian (both mixed partials).
struct Jet2 {
  double f, fx, fy, fxx, fxy, fyx, fyy;
};
template <class F>
Jet2 jet_of(F f, double x, double y) {
  const P2 X = P2::variable(P1::variable(x, 0), 0);
  const P2 Y = P2::variable(P1::variable(y, 1), 1);
  const P2 r = f(X, Y);
  return {r.v.v,           r.derivative(0).v,    r.derivative(1).v,   r.derivative(0).d[0],
          r.derivative(0).d[1], r.derivative(1).d[0], r.derivative(1).d[1]};
}

// The gradient (first layer) and Hessian (second) against central differences of f and of the
// dual gradient, at points where f is smooth.
template <class F>
void expect_matches_finite_differences(F f, double x, double y, const std::string& what) {
  const Jet2 j = jet_of(f, x, y);
  const double hx = 1e-6 * std::max(1.0, std::abs(x)), hy = 1e-6 * std::max(1.0, std::abs(y));
  auto value = [&](double a, double b) { return static_cast<double>(f(a, b)); };
  auto grad = [&](double a, double b) {
    const Jet2 g = jet_of(f, a, b);
    return std::array<double, 2>{g.fx, g.fy};
  };
  const double fx = (value(x + hx, y) - value(x - hx, y)) / (2 * hx);
  const double fy = (value(x, y + hy) - value(x, y - hy)) / (2 * hy);
  const auto gxp = grad(x + hx, y), gxm = grad(x - hx, y);
  const auto gyp = grad(x, y + hy), gym = grad(x, y - hy);
  const double scale = std::max({1.0, std::abs(j.fx), std::abs(j.fy)});
  const double hscale = std::max({1.0, std::abs(j.fxx), std::abs(j.fxy), std::abs(j.fyy)});
  EXPECT_NEAR(j.fx, fx, 1e-7 * scale) << what;
  EXPECT_NEAR(j.fy, fy, 1e-7 * scale) << what;
  EXPECT_NEAR(j.fxx, (gxp[0] - gxm[0]) / (2 * hx), 1e-6 * hscale) << what;
  EXPECT_NEAR(j.fxy, (gyp[0] - gym[0]) / (2 * hy), 1e-6 * hscale) << what;
  EXPECT_NEAR(j.fyx, (gxp[1] - gxm[1]) / (2 * hx), 1e-6 * hscale) << what;
  EXPECT_NEAR(j.fyy, (gyp[1] - gym[1]) / (2 * hy), 1e-6 * hscale) << what;
  EXPECT_DOUBLE_EQ(j.fxy, j.fyx) << what;
}

// ---- hypot --------------------------------------------------------------------------------

const auto kHypot = [](const auto& x, const auto& y) {
  using std::hypot;
  return hypot(x, y);
};

TEST(DualHypot, ClosedFormsAtOrdinaryPointsAndEveryMagnitude) {
  // h = hypot(x, y): h_x = x/h, h_xx = y²/h³, h_xy = -xy/h³, h_yy = x²/h³.
  const double points[][2] = {{3.0, 4.0},      {-3.0, 4.0},       {0.5, -2.0},
                              {1e200, 3e199},  {3e-200, 4e-200},  {-1e300, 1e300},
                              {1e-300, -1e-300}, {2.0, 0.0},      {0.0, -7.0}};
  for (const auto& p : points) {
    const double x = p[0], y = p[1], h = std::hypot(x, y);
    const std::string what = "hypot(" + std::to_string(x) + ", " + std::to_string(y) + ")";
    const Jet2 j = jet_of(kHypot, x, y);
    EXPECT_EQ(j.f, h) << what;
    expect_relative(j.fx, x / h, 2 * kEps, what + " h_x");
    expect_relative(j.fy, y / h, 2 * kEps, what + " h_y");
    const double cx = x / h, cy = y / h;  // second derivatives as (c_y² / h) etc.
    expect_relative(j.fxx, cy * cy / h, 16 * kEps, what + " h_xx");
    expect_relative(j.fxy, -cx * cy / h, 16 * kEps, what + " h_xy");
    expect_relative(j.fyy, cx * cx / h, 16 * kEps, what + " h_yy");
    EXPECT_TRUE(std::isfinite(j.fxx) && std::isfinite(j.fxy) && std::isfinite(j.fyy)) << what;
  }
  expect_matches_finite_differences(kHypot, 0.7, -1.3, "hypot");
}

TEST(DualHypot, DerivativeAtTheOriginIsZero) {
  // Not differentiable at (0, 0): the zero subgradient is taken (see dual.hpp).
  const Jet2 j = jet_of(kHypot, 0.0, 0.0);
  EXPECT_EQ(j.f, 0.0);
  for (double d : {j.fx, j.fy, j.fxx, j.fxy, j.fyx, j.fyy}) EXPECT_EQ(d, 0.0);
  const D3 x = D3::variable(0.0, 0), y = D3::variable(-0.0, 1);
  const D3 h = hypot(x, y);
  EXPECT_EQ(h.v, 0.0);
  EXPECT_EQ(h.d[0], 0.0);
  EXPECT_EQ(h.d[1], 0.0);
}

// ---- atan2 --------------------------------------------------------------------------------

const auto kAtan2 = [](const auto& y, const auto& x) {
  using std::atan2;
  return atan2(y, x);
};

TEST(DualAtan2, ClosedFormsInEveryQuadrantAtEveryMagnitude) {
  // a = atan2(y, x): a_y = x/r², a_x = -y/r², a_yy = -2xy/r⁴, a_yx = (y² - x²)/r⁴,
  // a_xx = 2xy/r⁴, with r = hypot(x, y).
  // Second derivatives are ~1/r²: representable for r in [1e-150, 1e150]; beyond that only the
  // first derivatives (~1/r) are checked.
  const double points[][2] = {{1.0, 2.0},        {1.0, -2.0},       {-1.0, -2.0},
                              {-1.0, 2.0},       {3e-150, 4e-150},  {3e150, -4e150},
                              {0.0, 5.0},        {3e-200, 4e-200},  {3e200, -4e200},
                              {1e-300, 1e-300},  {1e300, 1e-300},   {-1e-300, -1e300}};
  for (const auto& p : points) {
    const double y = p[0], x = p[1], r = std::hypot(x, y), cx = x / r, cy = y / r;
    const std::string what = "atan2(" + std::to_string(y) + ", " + std::to_string(x) + ")";
    const Jet2 j = jet_of(kAtan2, y, x);  // variable 0 is y, variable 1 is x
    EXPECT_EQ(j.f, std::atan2(y, x)) << what;
    expect_relative(j.fx, cx / r, 4 * kEps, what + " a_y");
    expect_relative(j.fy, -cy / r, 4 * kEps, what + " a_x");
    if (!(r >= 1e-150 && r <= 1e150)) continue;
    expect_relative(j.fxx, -2 * cx * cy / r / r, 64 * kEps, what + " a_yy");
    expect_relative(j.fxy, (cy - cx) * (cy + cx) / r / r, 64 * kEps, what + " a_yx");
    expect_relative(j.fyy, 2 * cx * cy / r / r, 64 * kEps, what + " a_xx");
  }
  expect_matches_finite_differences(kAtan2, 0.4, -1.1, "atan2");
}

TEST(DualAtan2, BranchCutOnTheNegativeXAxis) {
  // atan2 jumps from π to -π across y = 0, x < 0; its derivatives are continuous there.
  for (double y : {0.0, -0.0}) {
    const Jet2 j = jet_of(kAtan2, y, -2.0);
    EXPECT_EQ(j.f, std::atan2(y, -2.0));
    EXPECT_EQ(std::signbit(j.f), std::signbit(y));
    EXPECT_DOUBLE_EQ(j.fx, -0.5);  // a_y = x / r²
    EXPECT_EQ(j.fy, 0.0);          // a_x = -y / r²
    EXPECT_DOUBLE_EQ(j.fxy, -0.25);  // a_yx = (y² - x²)/r⁴
  }
}

// ---- pow ----------------------------------------------------------------------------------

// pow(a, b) against std::pow and the closed-form partials, where a^b is differentiable.
TEST(DualPow, ValueIsStdPowAndPartialsAreClosedForms) {
  const double cases[][2] = {{2.0, 3.0}, {0.5, -1.5}, {3.0, 0.0}, {1.0, 7.5}, {7.0, 1.0}};
  for (const auto& c : cases) {
    const double a = c[0], b = c[1], p = std::pow(a, b);
    const D3 r = pow(D3::variable(a, 0), D3::variable(b, 1));
    EXPECT_EQ(r.v, p) << a << "^" << b;
    expect_relative(r.d[0], b * std::pow(a, b - 1), 4 * kEps, "d/da");
    expect_relative(r.d[1], p * std::log(a), 4 * kEps, "d/db");
  }
  expect_matches_finite_differences(
      [](const auto& a, const auto& b) {
        using std::pow;
        return pow(a, b);
      },
      1.3, 0.7, "pow");
}

TEST(DualPow, ZeroAndNegativeBasesGiveStdPowValues) {
  // Where std::pow is defined, so is the dual's value; the a-partial b·a^(b-1) is exact.
  struct Case {
    double a, b, da;
  };
  const Case cases[] = {{0.0, 0.0, 0.0},   {0.0, 1.0, 1.0},  {0.0, 2.0, 0.0},  {0.0, 0.5, kInf},
                        {-2.0, 3.0, 12.0}, {-2.0, 2.0, -4.0}, {-2.0, 0.0, 0.0}, {-0.5, -1.0, -4.0}};
  for (const Case& c : cases) {
    const std::string what = std::to_string(c.a) + "^" + std::to_string(c.b);
    const D3 a = D3::variable(c.a, 0);
    // b constant: pow(Dual, Dual), pow(Dual, double) agree and the b-term does not enter.
    const D3 r = pow(a, D3(c.b));
    const D3 s = pow(a, c.b);
    EXPECT_EQ(r.v, std::pow(c.a, c.b)) << what;
    EXPECT_EQ(s.v, std::pow(c.a, c.b)) << what;
    EXPECT_EQ(r.d[0], c.da) << what;
    EXPECT_EQ(s.d[0], c.da) << what;
    EXPECT_EQ(r.d[1], 0.0) << what;
    EXPECT_EQ(s.d[1], 0.0) << what;
  }
}

TEST(DualPow, ExponentPartialAtAZeroBaseIsZeroWhereThePowerIsZero) {
  // d/db 0^b = 0^b log 0 = 0 · (-inf), taken as 0 for b > 0 (0^b ≡ 0 there).
  for (double b : {0.5, 1.0, 2.0, 3.5}) {
    const D3 r = pow(D3::variable(0.0, 0), D3::variable(b, 1));
    EXPECT_EQ(r.v, 0.0) << b;
    EXPECT_EQ(r.d[1], 0.0) << b;
    const D3 s = pow(0.0, D3::variable(b, 1));
    EXPECT_EQ(s.v, 0.0) << b;
    EXPECT_EQ(s.d[1], 0.0) << b;
    EXPECT_EQ(s.d[0], 0.0) << b;
  }
  // 0^0 = 1 and a constant base: the value is std::pow's.
  const D3 one = pow(0.0, D3::variable(0.0, 1));
  EXPECT_EQ(one.v, 1.0);
  // A negative base with a varying exponent: a^b is real only at integer b, so d/db is NaN,
  // while the value is std::pow's.
  const D3 neg = pow(-2.0, D3::variable(3.0, 1));
  EXPECT_EQ(neg.v, -8.0);
  EXPECT_TRUE(std::isnan(neg.d[1]));
  EXPECT_EQ(neg.d[0], 0.0);
}

TEST(DualPow, NestedSecondDerivativesOfAZeroBaseWithConstantExponent) {
  // a^3 at a = 0 through pow(Dual, Dual) with b constant: 0, 0, 0; a^2: 0, 0, 2.
  for (double b : {2.0, 3.0}) {
    const J2 a = J2::variable(J1::variable(0.0, 0), 0);
    const J2 r = pow(a, J2(b));
    EXPECT_EQ(r.v.v, 0.0);
    EXPECT_EQ(r.derivative(0).v, 0.0);
    EXPECT_EQ(r.derivative(0).d[0], b == 2.0 ? 2.0 : 0.0) << b;
  }
}

// ---- one-argument functions ---------------------------------------------------------------

struct Unary {
  const char* name;
  std::function<J2(const J2&)> dual;
  std::function<double(double)> f, df, d2f;
  std::vector<double> points;  // where f is smooth
};

#define BACKSTEP_DUAL_UNARY(NAME) \
  [](const J2& x) {               \
    using std::NAME;              \
    return NAME(x);               \
  }

std::vector<Unary> unary_functions() {
  const double pi = std::acos(-1.0), ln2 = std::log(2.0), ln10 = std::log(10.0);
  return {
      {"sqrt", BACKSTEP_DUAL_UNARY(sqrt), [](double x) { return std::sqrt(x); },
       [](double x) { return 0.5 / std::sqrt(x); },
       [](double x) { return -0.25 / (x * std::sqrt(x)); }, {0.3, 2.0, 1e-200, 1e200}},
      {"cbrt", BACKSTEP_DUAL_UNARY(cbrt), [](double x) { return std::cbrt(x); },
       [](double x) { return 1.0 / (3.0 * std::cbrt(x) * std::cbrt(x)); },
       [](double x) { return -2.0 / (9.0 * x * std::cbrt(x) * std::cbrt(x)); }, {-8.0, 0.7, 5.0}},
      {"exp", BACKSTEP_DUAL_UNARY(exp), [](double x) { return std::exp(x); },
       [](double x) { return std::exp(x); }, [](double x) { return std::exp(x); }, {-3.0, 0.4, 700.0}},
      {"expm1", BACKSTEP_DUAL_UNARY(expm1), [](double x) { return std::expm1(x); },
       [](double x) { return std::exp(x); }, [](double x) { return std::exp(x); }, {-1e-20, 0.4, 3.0}},
      {"log", BACKSTEP_DUAL_UNARY(log), [](double x) { return std::log(x); },
       [](double x) { return 1.0 / x; }, [](double x) { return -1.0 / (x * x); }, {1e-150, 0.5, 3.0, 1e150}},
      {"log1p", BACKSTEP_DUAL_UNARY(log1p), [](double x) { return std::log1p(x); },
       [](double x) { return 1.0 / (1.0 + x); },
       [](double x) { return -1.0 / ((1.0 + x) * (1.0 + x)); }, {-0.5, 1e-20, 2.0}},
      {"log2", BACKSTEP_DUAL_UNARY(log2), [](double x) { return std::log2(x); },
       [=](double x) { return 1.0 / (x * ln2); }, [=](double x) { return -1.0 / (x * x * ln2); },
       {0.25, 3.0, 1e100}},
      {"log10", BACKSTEP_DUAL_UNARY(log10), [](double x) { return std::log10(x); },
       [=](double x) { return 1.0 / (x * ln10); }, [=](double x) { return -1.0 / (x * x * ln10); },
       {0.25, 3.0, 1e-100}},
      {"sin", BACKSTEP_DUAL_UNARY(sin), [](double x) { return std::sin(x); },
       [](double x) { return std::cos(x); }, [](double x) { return -std::sin(x); }, {-2.0, 0.0, 0.7}},
      {"cos", BACKSTEP_DUAL_UNARY(cos), [](double x) { return std::cos(x); },
       [](double x) { return -std::sin(x); }, [](double x) { return -std::cos(x); }, {-2.0, 0.0, 0.7}},
      {"tan", BACKSTEP_DUAL_UNARY(tan), [](double x) { return std::tan(x); },
       [](double x) { return 1.0 + std::tan(x) * std::tan(x); },
       [](double x) { return 2.0 * std::tan(x) * (1.0 + std::tan(x) * std::tan(x)); }, {-1.2, 0.0, 0.7}},
      {"asin", BACKSTEP_DUAL_UNARY(asin), [](double x) { return std::asin(x); },
       [](double x) { return 1.0 / std::sqrt(1.0 - x * x); },
       [](double x) { return x / ((1.0 - x * x) * std::sqrt(1.0 - x * x)); }, {-0.9, 0.0, 0.3, 1e-200}},
      {"acos", BACKSTEP_DUAL_UNARY(acos), [](double x) { return std::acos(x); },
       [](double x) { return -1.0 / std::sqrt(1.0 - x * x); },
       [](double x) { return -x / ((1.0 - x * x) * std::sqrt(1.0 - x * x)); }, {-0.9, 0.0, 0.3}},
      {"atan", BACKSTEP_DUAL_UNARY(atan), [](double x) { return std::atan(x); },
       [](double x) { return 1.0 / (1.0 + x * x); },
       [](double x) { return -2.0 * x / ((1.0 + x * x) * (1.0 + x * x)); }, {-3.0, 0.0, 0.5, 1e-200}},
      {"sinh", BACKSTEP_DUAL_UNARY(sinh), [](double x) { return std::sinh(x); },
       [](double x) { return std::cosh(x); }, [](double x) { return std::sinh(x); }, {-2.0, 0.0, 0.7}},
      {"cosh", BACKSTEP_DUAL_UNARY(cosh), [](double x) { return std::cosh(x); },
       [](double x) { return std::sinh(x); }, [](double x) { return std::cosh(x); }, {-2.0, 0.0, 0.7}},
      {"tanh", BACKSTEP_DUAL_UNARY(tanh), [](double x) { return std::tanh(x); },
       [](double x) { return 1.0 - std::tanh(x) * std::tanh(x); },
       [](double x) { return -2.0 * std::tanh(x) * (1.0 - std::tanh(x) * std::tanh(x)); },
       {-2.0, 0.0, 0.7, 30.0}},
      {"erf", BACKSTEP_DUAL_UNARY(erf), [](double x) { return std::erf(x); },
       [=](double x) { return 2.0 / std::sqrt(pi) * std::exp(-x * x); },
       [=](double x) { return -4.0 * x / std::sqrt(pi) * std::exp(-x * x); }, {-1.5, 0.0, 0.4, 30.0}},
      {"abs", BACKSTEP_DUAL_UNARY(abs), [](double x) { return std::abs(x); },
       [](double x) { return x < 0 ? -1.0 : 1.0; }, [](double) { return 0.0; }, {-2.5, 1e-300, 3.0}},
      {"fabs", BACKSTEP_DUAL_UNARY(fabs), [](double x) { return std::fabs(x); },
       [](double x) { return x < 0 ? -1.0 : 1.0; }, [](double) { return 0.0; }, {-2.5, 3.0}},
  };
}
#undef BACKSTEP_DUAL_UNARY

TEST(DualUnary, ValuesFirstAndSecondDerivativesMatchClosedFormsAndFiniteDifferences) {
  for (const Unary& u : unary_functions()) {
    for (double x : u.points) {
      const std::string what = std::string(u.name) + "(" + std::to_string(x) + ")";
      const J2 r = u.dual(J2::variable(J1::variable(x, 0), 0));
      EXPECT_EQ(r.v.v, u.f(x)) << what;
      expect_relative(r.derivative(0).v, u.df(x), 4 * kEps, what + " f'");
      EXPECT_EQ(r.v.d[0], r.derivative(0).v) << what;  // both paths to f'
      expect_relative(r.derivative(0).d[0], u.d2f(x), 32 * kEps, what + " f''");
      if (std::abs(x) > 1e3 || (x != 0.0 && std::abs(x) < 1e-3)) continue;  // FD's range
      const double h = 1e-5;
      const double fd1 = (u.f(x + h) - u.f(x - h)) / (2 * h);
      const double fd2 = (u.dual(J2::variable(J1::variable(x + h, 0), 0)).derivative(0).v -
                          u.dual(J2::variable(J1::variable(x - h, 0), 0)).derivative(0).v) /
                         (2 * h);
      EXPECT_NEAR(r.derivative(0).v, fd1, 1e-8 * std::max(1.0, std::abs(fd1))) << what;
      EXPECT_NEAR(r.derivative(0).d[0], fd2, 1e-8 * std::max(1.0, std::abs(fd2))) << what;
    }
  }
}

TEST(DualUnary, EdgesOfTheDomains) {
  struct Edge {
    const char* name;
    D1 value;
    double f, df;
  };
  const auto x = [](double v) { return D1::variable(v, 0); };
  const Edge edges[] = {
      {"sqrt(0)", sqrt(x(0.0)), 0.0, kInf},
      {"sqrt(-1)", sqrt(x(-1.0)), kNaN, kNaN},
      {"cbrt(0)", cbrt(x(0.0)), 0.0, kInf},
      {"log(0)", log(x(0.0)), -kInf, kInf},
      {"log(-1)", log(x(-1.0)), kNaN, -1.0},  // outside the domain: NaN value, 1/x as formula
      {"log1p(-1)", log1p(x(-1.0)), -kInf, kInf},
      {"log2(0)", log2(x(0.0)), -kInf, kInf},
      {"log10(0)", log10(x(0.0)), -kInf, kInf},
      {"exp(-800)", exp(x(-800.0)), 0.0, 0.0},
      {"exp(800)", exp(x(800.0)), kInf, kInf},
      {"asin(1)", asin(x(1.0)), std::asin(1.0), kInf},
      {"asin(-1)", asin(x(-1.0)), std::asin(-1.0), kInf},
      {"asin(1.5)", asin(x(1.5)), kNaN, kNaN},
      {"acos(1)", acos(x(1.0)), 0.0, -kInf},
      {"acos(-1)", acos(x(-1.0)), std::acos(-1.0), -kInf},
      {"acos(-1.5)", acos(x(-1.5)), kNaN, kNaN},
      {"atan(1e200)", atan(x(1e200)), std::atan(1e200), 0.0},
      {"tanh(800)", tanh(x(800.0)), 1.0, 0.0},
      {"erf(30)", erf(x(30.0)), 1.0, 0.0},
      {"erf(-30)", erf(x(-30.0)), -1.0, 0.0},
      // d|a| = copysign(1, a), the sign bit deciding (Ceres' Jet, and the generated path).
      {"abs(0)", abs(x(0.0)), 0.0, 1.0},
      {"abs(-0)", abs(x(-0.0)), 0.0, -1.0},  // the value is +0, as std::abs gives
      {"fabs(-0)", fabs(x(-0.0)), 0.0, -1.0},
      {"abs(nan)", abs(x(kNaN)), kNaN, 1.0},
      {"abs(-nan)", abs(x(-kNaN)), kNaN, -1.0},
  };
  for (const Edge& e : edges) {
    SCOPED_TRACE(e.name);
    expect_relative(e.value.v, e.f, 0.0, "value");
    expect_relative(e.value.d[0], e.df, 0.0, "derivative");
  }
  EXPECT_FALSE(std::signbit(abs(x(-0.0)).v));
}

// ---- copysign, fmin, fmax -----------------------------------------------------------------

TEST(DualPiecewise, CopysignTakesTheSignOfTheSecondArgumentOnly) {
  const D2 a = D2::variable(2.0, 0), b = D2::variable(-1.0, 1);
  const D2 r = copysign(a, b);
  EXPECT_EQ(r.v, -2.0);
  EXPECT_EQ(r.d[0], -1.0);
  EXPECT_EQ(r.d[1], 0.0);
  const D2 s = copysign(-a, b);  // same sign: unchanged
  EXPECT_EQ(s.v, -2.0);
  EXPECT_EQ(s.d[0], -1.0);
  // b's sign bit counts, as for std::copysign: -0 is negative.
  const D2 t = copysign(a, D2(-0.0));
  EXPECT_EQ(t.v, -2.0);
  EXPECT_EQ(t.d[0], -1.0);
  // a = ±0: the value is std::copysign's, the derivative that of |a| (its sign bit) times sgn b.
  for (double zero : {0.0, -0.0}) {
    for (double sign : {1.0, -1.0}) {
      const D2 z = copysign(D2::variable(zero, 0), D2(sign));
      EXPECT_EQ(std::signbit(z.v), std::signbit(std::copysign(zero, sign)));
      EXPECT_EQ(z.d[0], std::copysign(1.0, zero) * sign);
    }
  }
  // b = ±0 moving: b enters only through its sign, so its derivative stays 0 where the value
  // jumps (Ceres gives |a|·δ(b)·db there, ∞ or NaN; the generated path gives 0 as here).
  for (double zero : {0.0, -0.0}) {
    const D2 jump = copysign(D2::variable(2.0, 0), D2::variable(zero, 1));
    EXPECT_EQ(jump.v, std::copysign(2.0, zero));
    EXPECT_EQ(jump.d[0], std::copysign(1.0, zero));
    EXPECT_EQ(jump.d[1], 0.0);
  }
  // Nested: second derivatives of copysign(x, -1) = -|x| are those of -x.
  const J2 n = copysign(J2::variable(J1::variable(1.5, 0), 0), J2(-3.0));
  EXPECT_EQ(n.v.v, -1.5);
  EXPECT_EQ(n.derivative(0).v, -1.0);
  EXPECT_EQ(n.derivative(0).d[0], 0.0);
}

// isfinite looks at every part, as Ceres' Jet does: a finite value with a NaN or infinite
// derivative, in any layer, is not finite.
TEST(DualClassification, IsFiniteOnlyWhenTheValueAndEveryDerivativeAre) {
  D2 a = D2::variable(1.0, 0);
  EXPECT_TRUE(isfinite(a));
  a.d[1] = kNaN;
  EXPECT_FALSE(isfinite(a));
  a.d[1] = -kInf;
  EXPECT_FALSE(isfinite(a));
  EXPECT_FALSE(isfinite(D2(kInf)));
  N2 nested = N2::variable(D3::variable(1.0, 0), 1);
  EXPECT_TRUE(isfinite(nested));
  nested.v.d[2] = kNaN;  // the inner layer's derivative
  EXPECT_FALSE(isfinite(nested));
  N2 outer = N2::variable(D3::variable(1.0, 0), 1);
  outer.d[1].d[0] = kInf;  // a second derivative
  EXPECT_FALSE(isfinite(outer));
}

TEST(DualPiecewise, FminAndFmaxPickAnArgumentWithItsDerivatives) {
  const D2 a = D2::variable(1.0, 0), b = D2::variable(2.0, 1);
  EXPECT_EQ(fmin(a, b).v, 1.0);
  EXPECT_EQ(fmin(a, b).d[0], 1.0);
  EXPECT_EQ(fmin(a, b).d[1], 0.0);
  EXPECT_EQ(fmin(b, a).d[0], 1.0);
  EXPECT_EQ(fmax(a, b).v, 2.0);
  EXPECT_EQ(fmax(a, b).d[1], 1.0);
  EXPECT_EQ(fmax(b, a).d[0], 0.0);
  // A NaN argument is ignored, as by std::fmin / std::fmax.
  const D2 nan = D2::variable(kNaN, 0);
  EXPECT_EQ(fmin(nan, b).v, 2.0);
  EXPECT_EQ(fmin(nan, b).d[1], 1.0);
  EXPECT_EQ(fmin(b, nan).v, 2.0);
  EXPECT_EQ(fmax(nan, a).v, 1.0);
  EXPECT_EQ(fmax(a, nan).d[0], 1.0);
  EXPECT_TRUE(std::isnan(fmin(nan, nan).v));
  // A tie takes the first argument's derivatives.
  const D2 c = D2::variable(1.0, 1);
  EXPECT_EQ(fmin(a, c).d[0], 1.0);
  EXPECT_EQ(fmax(c, a).d[1], 1.0);
}

// ---- mixed double / Dual calls ------------------------------------------------------------

TEST(DualMixed, NumberArgumentsAreConstantDuals) {
  // Written as plant code is: with the std:: names in scope too.
  using std::atan2;
  using std::copysign;
  using std::fmax;
  using std::fmin;
  using std::hypot;
  using std::pow;
  const D2 x = D2::variable(0.6, 0);
  const D2 two(2.0);
  const auto same = [](const D2& a, const D2& b, const char* what) {
    expect_identical(a, b, what);
  };
  same(atan2(2.0, x), atan2(two, x), "atan2(2, x)");
  same(atan2(x, 2.0), atan2(x, two), "atan2(x, 2)");
  same(atan2(x, 2), atan2(x, two), "atan2(x, int)");
  same(hypot(x, 2.0), hypot(x, two), "hypot(x, 2)");
  same(hypot(2.0, x), hypot(two, x), "hypot(2, x)");
  same(pow(x, 2.0), pow(x, two), "pow(x, 2.0)");
  same(pow(x, 2), pow(x, two), "pow(x, int)");
  same(pow(2.0, x), pow(two, x), "pow(2, x)");
  same(pow(2, x), pow(two, x), "pow(int, x)");
  same(fmin(x, 2.0), fmin(x, two), "fmin(x, 2)");
  same(fmin(2.0, x), fmin(two, x), "fmin(2, x)");
  same(fmax(x, 2.0), fmax(x, two), "fmax(x, 2)");
  same(fmax(2.0, x), fmax(two, x), "fmax(2, x)");
  same(copysign(x, -2.0), copysign(x, -two), "copysign(x, -2)");
  same(copysign(2.0, x), copysign(two, x), "copysign(2, x)");
  EXPECT_DOUBLE_EQ(atan2(2.0, x).d[0], -2.0 / (4.0 + 0.36));
  EXPECT_DOUBLE_EQ(hypot(2.0, x).d[0], 0.6 / std::hypot(2.0, 0.6));
  EXPECT_DOUBLE_EQ(pow(2.0, x).d[0], std::pow(2.0, 0.6) * std::log(2.0));
  EXPECT_EQ(copysign(2.0, x).d[0], 0.0);

  // A scalar nested inside the dual mixes the same way.
  const N2 y = N2::variable(D3::variable(0.6, 0), 0);
  const D3 c = D3::variable(1.5, 1);
  expect_identical(atan2(c, y), atan2(N2(c), y), "atan2(inner, y)");
  expect_identical(pow(y, c), pow(y, N2(c)), "pow(y, inner)");
  expect_identical(hypot(y, c), hypot(y, N2(c)), "hypot(y, inner)");
}

TEST(DualMixed, ArithmeticWithNumbersAndNestedScalarsMatchesConstantDuals) {
  // Every operator with a double, an int or the layer's scalar on either side equals the same
  // operator with that operand as a constant dual (to rounding: x / s multiplies by 1/s).
  const N2 x = generic_value<N2>();
  const D3 c = generic_value<D3>() * 0.25;
  const auto close = [](const N2& a, const N2& b, const std::string& what) {
    EXPECT_EQ(a.held_directions(), b.held_directions()) << what;
    const auto near = [&](double u, double w, const std::string& where) {
      EXPECT_NEAR(u, w, 4 * kEps * std::max(1.0, std::abs(w))) << what << where;
    };
    near(a.v.v, b.v.v, ".v.v");
    for (int j = 0; j < 3; ++j) near(a.v.d[j], b.v.d[j], ".v.d");
    for (int k = 0; k < 3; ++k) {
      if (!b.has_derivative(k)) continue;
      near(a.d[k].v, b.d[k].v, ".d.v");
      for (int j = 0; j < 3; ++j) near(a.d[k].d[j], b.d[k].d[j], ".d.d");
    }
  };
  const N2 s(-1.75), i(3), cc(c);
  close(x + -1.75, x + s, "x + s");
  close(-1.75 + x, s + x, "s + x");
  close(x - -1.75, x - s, "x - s");
  close(-1.75 - x, s - x, "s - x");
  close(x * -1.75, x * s, "x * s");
  close(-1.75 * x, s * x, "s * x");
  close(x / -1.75, x / s, "x / s");
  close(-1.75 / x, s / x, "s / x");
  close(x + 3, x + i, "x + 3");
  close(3 - x, i - x, "3 - x");
  close(x * 3, x * i, "x * 3");
  close(3 / x, i / x, "3 / x");
  close(x + c, x + cc, "x + c");
  close(c - x, cc - x, "c - x");
  close(x * c, x * cc, "x * c");
  close(c * x, cc * x, "c * x");
  close(x / c, x / cc, "x / c");
  close(c / x, cc / x, "c / x");
  EXPECT_TRUE(x > c && c < x && x != 3 && 3 != x);
}

// ---- Eigen --------------------------------------------------------------------------------

TEST(DualEigen, MatricesOfDualsMixWithMatricesOfDoubles) {
  Eigen::Matrix<D2, 2, 2> m;
  m << D2::variable(1.0, 0), D2(2.0), D2::variable(3.0, 1), D2(4.0) * D2::variable(1.0, 0);
  const Eigen::Vector2d v(0.5, -1.5);
  const Eigen::Matrix<D2, 2, 1> mv = m * v;
  const Eigen::Matrix<D2, 1, 2> vm = v.transpose() * m;
  const Eigen::Matrix<D2, 2, 2> scaled = 2.0 * m, scaled_right = m * 2.0;
  for (int i = 0; i < 2; ++i) {
    const D2 expected = m(i, 0) * v(0) + m(i, 1) * v(1);
    EXPECT_DOUBLE_EQ(mv(i).v, expected.v);
    EXPECT_DOUBLE_EQ(mv(i).d[0], expected.d[0]);
    EXPECT_DOUBLE_EQ(mv(i).d[1], expected.d[1]);
    const D2 expected_t = v(0) * m(0, i) + v(1) * m(1, i);
    EXPECT_DOUBLE_EQ(vm(i).v, expected_t.v);
    EXPECT_DOUBLE_EQ(vm(i).d[0], expected_t.d[0]);
    EXPECT_DOUBLE_EQ(scaled(1, i).d[0], 2.0 * m(1, i).d[0]);
    EXPECT_DOUBLE_EQ(scaled_right(1, i).v, 2.0 * m(1, i).v);
  }
  // Dynamic sizes (Eigen's matrix-vector kernel), the double operand cast or not.
  const Eigen::Matrix<D2, Eigen::Dynamic, Eigen::Dynamic> dyn = m;
  const Eigen::Matrix<D2, Eigen::Dynamic, 1> dv = dyn * Eigen::VectorXd(v).cast<D2>();
  EXPECT_DOUBLE_EQ(dv(1).d[0], mv(1).d[0]);
  EXPECT_DOUBLE_EQ(dv(1).d[1], mv(1).d[1]);
  const Eigen::Matrix<D2, Eigen::Dynamic, 1> mixed = dyn * Eigen::VectorXd(v);
  EXPECT_DOUBLE_EQ(mixed(1).d[0], mv(1).d[0]);
  EXPECT_DOUBLE_EQ(mixed(1).d[1], mv(1).d[1]);

  // Nested duals mix with double and with their own scalar.
  Eigen::Matrix<N2, 2, 2> n;
  n << N2::variable(D3::variable(1.0, 0), 0), N2(2.0), N2(3.0), N2::variable(D3::variable(4.0, 1), 1);
  const Eigen::Matrix<N2, 2, 1> nv = n * v;
  EXPECT_DOUBLE_EQ(nv(1).v.v, 3.0 * 0.5 - 4.0 * 1.5);
  EXPECT_DOUBLE_EQ(nv(1).derivative(1).v, -1.5);
  const Eigen::Matrix<D3, 2, 1> w(D3::variable(2.0, 2), D3(1.0));
  const Eigen::Matrix<N2, 2, 1> nw = n * w;
  EXPECT_DOUBLE_EQ(nw(0).v.v, 1.0 * 2.0 + 2.0 * 1.0);
  EXPECT_DOUBLE_EQ(nw(0).v.d[2], 1.0);
  EXPECT_DOUBLE_EQ(nw(0).derivative(0).v, 2.0);
}

// From n = 8 on (and for dynamic sizes) Eigen evaluates a matrix-vector product with its GEMV
// kernel, which did not compile for Matrix<Dual> * Vector<double>; it now gives what the
// coefficient-wise product gives, and refuses a scalar factor whose derivatives it would drop.
template <int Size>
void expect_gemv_equals_the_lazy_product() {
  Eigen::Matrix<D2, Size, Size> a(Size, Size);
  Eigen::Matrix<double, Size, 1> x(Size);
  for (int i = 0; i < a.rows(); ++i) {
    x(i) = 0.5 * i - 1.0;
    for (int j = 0; j < a.cols(); ++j) a(i, j) = D2::variable(1.0 + i - 0.3 * j, (i + j) % 2) * (0.1 * j + 1.0);
  }
  const Eigen::Matrix<D2, Size, 1> product = a * x, lazy = a.lazyProduct(x);
  const Eigen::Matrix<D2, 1, Size> left = x.transpose() * a, left_lazy = x.transpose().lazyProduct(a);
  const Eigen::Matrix<D2, Size, 1> negated = (-a) * x, halved = (0.5 * a) * x;
  // The kernels sum in another order: equal to rounding, relative to the sum of |terms|.
  const double scale = 1e-14 * a.rows() * (1.0 + x.cwiseAbs().maxCoeff()) * 10.0;
  for (int i = 0; i < a.rows(); ++i)
    for (int k = 0; k < 2; ++k) {
      EXPECT_NEAR(product(i).v, lazy(i).v, scale);
      EXPECT_NEAR(product(i).d[k], lazy(i).d[k], scale);
      EXPECT_NEAR(left(i).d[k], left_lazy(i).d[k], scale);
      EXPECT_NEAR(negated(i).d[k], -lazy(i).d[k], scale);
      EXPECT_NEAR(halved(i).d[k], 0.5 * lazy(i).d[k], scale);
    }
  const D2 s = D2::variable(2.0, 0);
  using Vector = Eigen::Matrix<D2, Size, 1>;
  EXPECT_THROW((void)Vector((s * a) * x), std::logic_error);
  const D2 constant(2.0);
  const Eigen::Matrix<D2, Size, 1> scaled = (constant * a) * x;
  EXPECT_NEAR(scaled(1).d[1], 2.0 * lazy(1).d[1], 2.0 * scale);
}

TEST(DualEigen, MixedMatrixVectorProductsOfEveryFixedAndDynamicSizeAgreeWithTheLazyProduct) {
  expect_gemv_equals_the_lazy_product<8>();
  expect_gemv_equals_the_lazy_product<12>();
  const int n = 9;
  Eigen::Matrix<D2, Eigen::Dynamic, Eigen::Dynamic> a(n, n);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) a(i, j) = D2::variable(i - j, (i * j) % 2);
  const Eigen::VectorXd x = Eigen::VectorXd::LinSpaced(n, -1.0, 2.0);
  const Eigen::Matrix<D2, Eigen::Dynamic, 1> product = a * x, lazy = a.lazyProduct(x);
  for (int i = 0; i < n; ++i) EXPECT_NEAR(product(i).d[1], lazy(i).d[1], 1e-12);
  // Nested duals over double.
  Eigen::Matrix<N2, 8, 8> nested;
  for (int i = 0; i < 8; ++i)
    for (int j = 0; j < 8; ++j) nested(i, j) = N2::variable(D3::variable(i + 0.5 * j, j % 3), i % 3);
  const Eigen::Matrix<double, 8, 1> y = Eigen::Matrix<double, 8, 1>::LinSpaced(8, 1.0, 8.0);
  const Eigen::Matrix<N2, 8, 1> nested_product = nested * y, nested_lazy = nested.lazyProduct(y);
  for (int i = 0; i < 8; ++i) {
    EXPECT_NEAR(nested_product(i).v.v, nested_lazy(i).v.v, 1e-12 * std::abs(nested_lazy(i).v.v));
    EXPECT_NEAR(nested_product(i).derivative(i % 3).v, nested_lazy(i).derivative(i % 3).v, 1e-12 * 64.0);
  }
}

}  // namespace
}  // namespace backstep
