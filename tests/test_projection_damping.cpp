// Parameter projection and nonlinear damping (Gains::bounds, Gains::kappa_*), checked against
// the Lyapunov function V of the design, differentiated by duals (LyapunovFunction::rate).
// Every term of the decomposition
//     dV/dt = −Σ (c_i + d_i) z_i² + P_Θ + P_ϱ + R
//     P_Θ = Θ̃ᵀΓ⁻¹(Γτ_n − dΘ̂/dt),  P_ϱ = Σ_k |b_k|/γ_k ϱ̃_k (ϱ̇_k,raw − dϱ̂_k/dt),
//     R = gᵀ(Γτ_n − dΘ̂/dt),  g = Σ_i z_i (∂α_{i−1}/∂Θ̂)ᵀ
// is rebuilt here from the plant's functions and the derivatives of the error map z(v) — not
// from the controller's internals — and the unprojected rates Γτ_n and ϱ̇_raw with it.
#include <cmath>
#include <cstdio>
#include <random>
#include <string>

#include <gtest/gtest.h>

#include "backstep/lyapunov.hpp"
#include "backstep/projection.hpp"
#include "backstep/reference.hpp"
#include "backstep/tuning_controller.hpp"
#include "test_plants.hpp"
#include "test_support.hpp"

namespace backstep {
namespace {

constexpr int kStates = 200;
constexpr double kRelativeTolerance = 1e-12;

std::string scientific(double x) {
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "%.3e", x);
  return buffer;
}

using test::Scenario;

// The terms of dV/dt at one point, rebuilt independently of the controller.
struct Terms {
  double rate = 0.0;         // dV/dt by differentiating V
  double magnitude = 0.0;    // Σ|terms| of dV/dt and of the decomposition
  double c_part = 0.0;       // Σ c_i z_i²
  double d_part = 0.0;       // Σ d_i z_i²
  double P_theta = 0.0;
  double P_rho = 0.0;
  double R = 0.0;
  double rate_mismatch = 0.0;  // |controller rate − rebuilt unprojected rate| / its scale, inactive entries
  bool theta_active = false;   // some Θ̂ entry projected
  bool rho_active = false;
  bool projected_entries_zero = true;  // every projected entry's output is exactly 0
  double P_theta_worst_entry = -1.0;   // max over entries of the P_Θ / P_ϱ summands
  double P_rho_worst_entry = -1.0;
  double residual() const { return std::abs(rate - (-c_part - d_part + P_theta + P_rho + R)); }
};

template <class Plant, class Reference>
Terms decompose(const Scenario<Plant, Reference>& s,
                const TuningFunctionController<Plant, Reference>& controller,
                const LyapunovFunction<Plant, Reference>& V,
                const typename TuningFunctionController<Plant, Reference>::StateVector& x,
                const typename TuningFunctionController<Plant, Reference>::ThetaVector& theta_hat,
                const typename TuningFunctionController<Plant, Reference>::RhoVector& rho_hat,
                double t) {
  using C = TuningFunctionController<Plant, Reference>;
  using Str = StrictFeedbackStructure<Plant>;
  constexpr int n = C::n, p = C::p, q = C::q, r = C::r, N = C::kVariables;
  const auto& gains = controller.gains();
  const auto& bounds = gains.bounds;
  const auto out = controller.evaluate(x, theta_hat, rho_hat, t);
  const auto x_dot = strict_feedback_vector_field(s.plant, s.truth, x, out.u);
  const auto rate = V.rate(x, theta_hat, rho_hat, t, x_dot, out.theta_hat_dot, out.rho_hat_dot);

  using D = Dual<double, N>;
  const auto v = C::pack(x, theta_hat, rho_hat, t);
  typename C::template Variables<D> vd;
  for (int m = 0; m < N; ++m) vd[m] = D::variable(v[m], m);
  const std::array<D, n> z = controller.errors(vd);
  std::array<double, n> xs{};
  Eigen::Matrix<double, n, 1> zv;
  for (int i = 0; i < n; ++i) xs[i] = x(i), zv(i) = z[i].v;

  // Row i: ∂α_{i−1}/∂Θ̂ = −∂z_i/∂Θ̂, and w_i (spec formulas, 0-based steps).
  Eigen::Matrix<double, n, q> A, W, W_abs;
  A.setZero();
  W.setZero();
  W_abs.setZero();
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < q; ++j) A(i, j) = -z[i].d[Str::theta_offset + j];
    const auto phi_i = s.plant.phi(i, xs);
    for (int j = 0; j < p; ++j) W(i, j) = phi_i[j], W_abs(i, j) = std::abs(phi_i[j]);
    for (int k = 0; k < i; ++k) {
      const double dadx = -z[i].d[Str::x_offset + k];
      const auto phi_k = s.plant.phi(k, xs);
      for (int j = 0; j < p; ++j) W(i, j) -= dadx * phi_k[j], W_abs(i, j) += std::abs(dadx * phi_k[j]);
      if (const int b = Str::kBIndex[k]; b >= 0) {
        const double term = dadx * s.plant.beta(k, xs) * xs[k + 1];
        W(i, b) -= term, W_abs(i, b) += std::abs(term);
      }
    }
    if (i >= 1)
      if (const int b = Str::kBIndex[i - 1]; b >= 0) {
        const double term = s.plant.beta(i - 1, xs) * z[i - 1].v;
        W(i, b) += term, W_abs(i, b) += std::abs(term);
      }
  }
  const Eigen::Matrix<double, q, 1> tau = W.transpose() * zv;
  const Eigen::Matrix<double, q, 1> raw_theta = gains.Gamma * tau;
  const Eigen::Matrix<double, q, 1> raw_theta_scale =
      gains.Gamma.cwiseAbs() * (W_abs.transpose() * zv.cwiseAbs());
  // ϱ̇_k,raw = −γ_k s_k ᾱ_k z_k with ᾱ_k = α_k β_k / ϱ̂_k and α_k = x_{k+1} − z_{k+1} (or u).
  Eigen::Matrix<double, r, 1> raw_rho, raw_rho_scale;
  for (int i = 0; i < n; ++i) {
    if (!Str::is_unknown(i)) continue;
    const int k = Str::kRhoIndex[i];
    const double alpha = i + 1 < n ? xs[i + 1] - z[i + 1].v : out.u;
    const double alpha_bar = alpha * s.plant.beta(i, xs) / rho_hat(k);
    raw_rho(k) = -gains.gamma(k) * Plant::coefficient_sign[i] * alpha_bar * z[i].v;
    // The rounding of α_k = x_{k+1} − z_{k+1} is relative to |x_{k+1}| + |z_{k+1}|.
    const double alpha_scale = i + 1 < n ? std::abs(xs[i + 1]) + std::abs(z[i + 1].v) : std::abs(out.u);
    raw_rho_scale(k) = gains.gamma(k) * alpha_scale * std::abs(s.plant.beta(i, xs) / rho_hat(k) * z[i].v);
  }

  Terms terms;
  // δ = unprojected − projected rate: the raw rate where the projection rule acts, else 0.
  Eigen::Matrix<double, q, 1> delta_theta = Eigen::Matrix<double, q, 1>::Zero();
  for (int j = 0; j < q; ++j) {
    if (project_rate(theta_hat(j), bounds.theta_min(j), bounds.theta_max(j), raw_theta(j)) == 0.0 &&
        raw_theta(j) != 0.0) {
      delta_theta(j) = raw_theta(j);
      terms.theta_active = true;
      terms.projected_entries_zero &= out.theta_hat_dot(j) == 0.0;
    } else {
      terms.rate_mismatch = std::max(terms.rate_mismatch, std::abs(out.theta_hat_dot(j) - raw_theta(j)) /
                                                               raw_theta_scale(j));
    }
  }
  Eigen::Matrix<double, r, 1> delta_rho = Eigen::Matrix<double, r, 1>::Zero();
  for (int k = 0; k < r; ++k) {
    if (project_rate(rho_hat(k), bounds.rho_min(k), bounds.rho_max(k), raw_rho(k)) == 0.0 &&
        raw_rho(k) != 0.0) {
      delta_rho(k) = raw_rho(k);
      terms.rho_active = true;
      terms.projected_entries_zero &= out.rho_hat_dot(k) == 0.0;
    } else {
      terms.rate_mismatch =
          std::max(terms.rate_mismatch, std::abs(out.rho_hat_dot(k) - raw_rho(k)) / raw_rho_scale(k));
    }
  }

  const Eigen::Matrix<double, q, 1> Theta_tilde = s.truth.extended_theta() - theta_hat;
  const Eigen::Matrix<double, r, 1> rho_tilde = s.truth.rho() - rho_hat;
  if (terms.theta_active) {  // only with a diagonal Γ (the controller requires it)
    for (int j = 0; j < q; ++j) {
      const double entry = Theta_tilde(j) * delta_theta(j) / gains.Gamma(j, j);
      terms.P_theta += entry;
      terms.P_theta_worst_entry = std::max(terms.P_theta_worst_entry, entry);
    }
  }
  for (int k = 0; k < r; ++k) {
    const double entry = std::abs(s.truth.b(k)) / gains.gamma(k) * rho_tilde(k) * delta_rho(k);
    terms.P_rho += entry;
    terms.P_rho_worst_entry = std::max(terms.P_rho_worst_entry, entry);
  }
  const Eigen::Matrix<double, q, 1> g = A.transpose() * zv;
  terms.R = g.dot(delta_theta);

  for (int i = 0; i < n; ++i) {
    double dx2 = 0.0;
    for (int k = 0; k < i; ++k) dx2 += z[i].d[Str::x_offset + k] * z[i].d[Str::x_offset + k];
    const double d = gains.kappa_w(i) * W.row(i).dot(gains.Gamma * W.row(i).transpose()) +
                     gains.kappa_theta(i) * A.row(i).dot(gains.Gamma * A.row(i).transpose()) +
                     gains.kappa_x(i) * dx2;
    terms.c_part += gains.c(i) * zv(i) * zv(i);
    terms.d_part += d * zv(i) * zv(i);
  }
  terms.rate = rate.value;
  terms.magnitude = rate.magnitude + terms.c_part + terms.d_part + std::abs(terms.P_theta) +
                    std::abs(terms.P_rho) + std::abs(terms.R);
  return terms;
}

// ---- scenarios ------------------------------------------------------------------------------

using test::random_spd;
template <int q>
Eigen::Matrix<double, q, q> random_diagonal(std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(0.3, 3.0);
  Eigen::Matrix<double, q, 1> d;
  for (int j = 0; j < q; ++j) d(j) = u(rng);
  return d.asDiagonal();
}

Scenario<test::ThesisExample, SineReference> thesis_example() {
  Scenario<test::ThesisExample, SineReference> s{{}, SineReference{1.0, 2.0, 0.0, 0.0}, {}, {}};
  s.gains.c << 1.0, 1.0;
  s.truth.theta << 1.0, 2.0;
  return s;
}
Scenario<test::EhssShaped, FilteredStepReference> ehss_shaped() {
  Scenario<test::EhssShaped, FilteredStepReference> s{{}, FilteredStepReference(1.0, 3.0, 6), {}, {}};
  s.gains.c << 2.0, 1.5, 1.0, 3.0, 2.5;
  s.gains.gamma << 0.7, 1.9;
  s.truth.theta << -0.3, -0.1, -2.0, -0.05, -4.0, -1.2;
  s.truth.b << 1.8, 3.5;
  return s;
}
Scenario<test::FourthOrderUnknown, SineReference> fourth_order() {
  Scenario<test::FourthOrderUnknown, SineReference> s{{}, SineReference{0.8, 1.3, 0.2, 0.1}, {}, {}};
  s.gains.c << 1.0, 2.0, 1.5, 0.8;
  s.gains.gamma << 1.1, 0.6, 2.0;
  s.truth.theta << 0.4, -0.7, 0.25;
  s.truth.b << 1.3, -0.8, 2.1;
  return s;
}

// A box around the true value v: additive for θ, sign-preserving (multiplicative) for b and ϱ.
// With on_truth, one side of the box (at random) is v itself.
void box_around(double v, bool sign_definite, bool on_truth, std::mt19937_64& rng, double& lower,
                double& upper) {
  std::uniform_real_distribution<double> width(0.1, 0.6);
  std::bernoulli_distribution coin(0.5);
  double below, above;
  if (sign_definite) {
    const double a = v / (1.0 + width(rng)), b = v * (1.0 + width(rng));
    below = std::min(a, b), above = std::max(a, b);
  } else {
    below = v - width(rng) * (0.5 + std::abs(v)), above = v + width(rng) * (0.5 + std::abs(v));
  }
  if (on_truth) (coin(rng) ? below : above) = v;
  lower = below, upper = above;
}

enum class Bounded { none, rho_only, all };

// Bounds every estimate (or only ϱ̂) around the truth.
template <class S>
void set_bounds(S& s, Bounded which, bool on_truth, std::mt19937_64& rng) {
  using C = typename S::Controller;
  using Str = StrictFeedbackStructure<decltype(s.plant)>;
  s.gains.bounds = typename C::Bounds{};
  if (which == Bounded::none) return;
  const auto Theta = s.truth.extended_theta();
  const auto rho = s.truth.rho();
  if (which == Bounded::all)
    for (int j = 0; j < C::q; ++j)
      box_around(Theta(j), j >= Str::p, on_truth, rng, s.gains.bounds.theta_min(j),
                 s.gains.bounds.theta_max(j));
  for (int k = 0; k < C::r; ++k)
    box_around(rho(k), true, on_truth, rng, s.gains.bounds.rho_min(k), s.gains.bounds.rho_max(k));
}

// κ with min_{i≥2} κ_θ,i · min_i κ_w,i ≥ n(n−1)/4: the projection residual is dominated.
template <class S>
void set_dominating_damping(S& s, std::mt19937_64& rng) {
  constexpr int n = S::Controller::n;
  std::uniform_real_distribution<double> u(1.0, 2.0);
  const double root = std::sqrt(n * (n - 1) / 4.0);
  for (int i = 0; i < n; ++i) s.gains.kappa_w(i) = root * u(rng), s.gains.kappa_theta(i) = root * u(rng);
}
template <class S>
void set_random_damping(S& s, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(0.0, 1.5);
  for (int i = 0; i < S::Controller::n; ++i) {
    s.gains.kappa_w(i) = u(rng);
    s.gains.kappa_theta(i) = u(rng);
    s.gains.kappa_x(i) = u(rng);
  }
}

// Estimates: each entry on a bound (random side) with probability 0.6 where it has bounds,
// else inside the box (or near the truth where there is none).
template <class S>
void sample_estimates(const S& s, std::mt19937_64& rng, typename S::Controller::ThetaVector& theta_hat,
                      typename S::Controller::RhoVector& rho_hat) {
  using C = typename S::Controller;
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::bernoulli_distribution on_bound(0.6), upper(0.5);
  const auto& b = s.gains.bounds;
  // Unbounded entries: relative spread around the truth, plus an offset for θ (whose true
  // value may be 0); ϱ̂ keeps its sign.
  auto pick = [&](double lower, double hi, double truth, double spread, double offset) {
    if (std::isfinite(lower) && std::isfinite(hi)) {
      if (on_bound(rng)) return upper(rng) ? hi : lower;
      return lower + u(rng) * (hi - lower);
    }
    return truth * (1.0 + spread * (2.0 * u(rng) - 1.0)) + offset * (2.0 * u(rng) - 1.0);
  };
  const auto Theta = s.truth.extended_theta();
  const auto rho = s.truth.rho();
  for (int j = 0; j < C::q; ++j)
    theta_hat(j) = pick(b.theta_min(j), b.theta_max(j), Theta(j), 0.5, j < C::p ? 0.1 : 0.0);
  for (int k = 0; k < C::r; ++k) rho_hat(k) = pick(b.rho_min(k), b.rho_max(k), rho(k), 0.4, 0.0);
}

template <int n>
Eigen::Matrix<double, n, 1> uniform_state(double scale, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(-scale, scale);
  Eigen::Matrix<double, n, 1> x;
  for (int i = 0; i < n; ++i) x(i) = u(rng);
  return x;
}

struct Summary {
  double worst_identity = 0.0;    // |dV/dt − decomposition| / Σ|terms|
  double worst_mismatch = 0.0;    // controller's vs rebuilt unprojected rates (inactive entries)
  double worst_plain = -1e300;    // max (dV/dt + Σ c z²) / Σ|terms|
  double worst_R_excess = -1e300; // max (|R| − Σ d z²) / Σ|terms|
  double worst_P = -1e300;        // max entry of P_Θ, P_ϱ (must be ≤ 0)
  int theta_active = 0, rho_active = 0;
  bool projected_entries_zero = true;
};

template <class S>
Summary run(const S& s, double state_scale, std::mt19937_64& rng) {
  using C = typename S::Controller;
  const C controller(s.plant, s.reference, s.gains);
  const LyapunovFunction<decltype(s.plant), decltype(s.reference)> V(controller, s.truth);
  std::uniform_real_distribution<double> time(0.0, 5.0);
  Summary sum;
  for (int sample = 0; sample < kStates; ++sample) {
    const auto x = uniform_state<C::n>(state_scale, rng);
    typename C::ThetaVector theta_hat;
    typename C::RhoVector rho_hat;
    sample_estimates(s, rng, theta_hat, rho_hat);
    const Terms t = decompose(s, controller, V, x, theta_hat, rho_hat, time(rng));
    EXPECT_TRUE(std::isfinite(t.residual()) && t.magnitude > 0.0) << "sample " << sample;
    sum.worst_identity = std::max(sum.worst_identity, t.residual() / t.magnitude);
    sum.worst_mismatch = std::max(sum.worst_mismatch, t.rate_mismatch);
    sum.worst_plain = std::max(sum.worst_plain, (t.rate + t.c_part) / t.magnitude);
    sum.worst_R_excess = std::max(sum.worst_R_excess, (std::abs(t.R) - t.d_part) / t.magnitude);
    sum.worst_P = std::max({sum.worst_P, t.P_theta_worst_entry, t.P_rho_worst_entry});
    sum.theta_active += t.theta_active;
    sum.rho_active += t.rho_active;
    sum.projected_entries_zero &= t.projected_entries_zero;
  }
  return sum;
}

// The decomposition identity, the sign of the parameter terms, and that the controller's rates
// equal the rebuilt ones away from the bounds.
void expect_decomposition(const Summary& sum, bool expect_theta_active, bool expect_rho_active) {
  EXPECT_LE(sum.worst_identity, kRelativeTolerance);
  EXPECT_LE(sum.worst_mismatch, 1e-12);
  EXPECT_LE(sum.worst_P, 0.0);
  EXPECT_TRUE(sum.projected_entries_zero);
  if (expect_theta_active) {
    EXPECT_GE(sum.theta_active, kStates / 4);
  }
  if (expect_rho_active) {
    EXPECT_GE(sum.rho_active, kStates / 4);
  }
}
void record(const Summary& sum) {
  ::testing::Test::RecordProperty("worst_identity_residual", scientific(sum.worst_identity));
  ::testing::Test::RecordProperty("worst_plain_inequality_excess", scientific(sum.worst_plain));
  ::testing::Test::RecordProperty("samples_theta_projected", std::to_string(sum.theta_active));
  ::testing::Test::RecordProperty("samples_rho_projected", std::to_string(sum.rho_active));
  std::printf("identity %.3e  mismatch %.3e  plain %.3e  |R|-D %.3e  maxP %.3e  active theta %d rho %d\n",
              sum.worst_identity, sum.worst_mismatch, sum.worst_plain, sum.worst_R_excess, sum.worst_P,
              sum.theta_active, sum.rho_active);
}

// ---- (a), (b): the decomposition with projection active, damping off and on ----------------

template <class S>
void projection_decomposition(S s, double state_scale, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  s.gains.Gamma = random_diagonal<S::Controller::q>(rng);
  set_bounds(s, Bounded::all, false, rng);
  const Summary plain = run(s, state_scale, rng);
  expect_decomposition(plain, true, S::Controller::r > 0);
  record(plain);
  set_random_damping(s, rng);
  const Summary damped = run(s, state_scale, rng);
  expect_decomposition(damped, true, S::Controller::r > 0);
  record(damped);
}

TEST(ProjectionDecomposition, ThesisExample266) { projection_decomposition(thesis_example(), 2.0, 266); }
TEST(ProjectionDecomposition, EhssShapedWithUnknownB3B5) { projection_decomposition(ehss_shaped(), 1.0, 35); }
TEST(ProjectionDecomposition, FourthOrderWithUnknownB1NegativeB2B4) {
  projection_decomposition(fourth_order(), 1.0, 124);
}

// Full Γ is allowed when only ϱ̂ is bounded: R = P_Θ = 0 and the ϱ projection leaves only P_ϱ.
template <class S>
void rho_projection_with_full_gamma(S s, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  s.gains.Gamma = random_spd<S::Controller::q>(rng);
  set_bounds(s, Bounded::rho_only, false, rng);
  set_random_damping(s, rng);
  const Summary sum = run(s, 1.0, rng);
  expect_decomposition(sum, false, true);
  EXPECT_EQ(sum.theta_active, 0);
  // No Θ projection: dV/dt ≤ −Σ (c + d) z² exactly (P_ϱ ≤ 0 is the only other term).
  EXPECT_LE(sum.worst_plain, kRelativeTolerance);
  record(sum);
}
TEST(ProjectionDecomposition, RhoBoundsWithFullGammaEhssShaped) { rho_projection_with_full_gamma(ehss_shaped(), 53); }
TEST(ProjectionDecomposition, RhoBoundsWithFullGammaFourthOrder) { rho_projection_with_full_gamma(fourth_order(), 421); }

// ---- (c), damping identity: no projection, dV/dt = −Σ (c_i + d_i) z_i² ------------------

template <class S>
void damping_identity(S s, double state_scale, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  s.gains.Gamma = random_spd<S::Controller::q>(rng);
  set_random_damping(s, rng);
  const Summary sum = run(s, state_scale, rng);
  EXPECT_LE(sum.worst_identity, kRelativeTolerance);
  EXPECT_LE(sum.worst_mismatch, 1e-12);
  EXPECT_EQ(sum.theta_active + sum.rho_active, 0);
  record(sum);
}
TEST(DampingIdentity, ThesisExample266FullGamma) { damping_identity(thesis_example(), 2.0, 7); }
TEST(DampingIdentity, EhssShapedFullGamma) { damping_identity(ehss_shaped(), 1.0, 8); }
TEST(DampingIdentity, FourthOrderFullGamma) { damping_identity(fourth_order(), 1.0, 9); }
TEST(DampingIdentity, ParametricChainEachFamilyAlone) {
  // Each damping family on its own, so that none hides behind another.
  for (int family = 0; family < 3; ++family) {
    std::mt19937_64 rng(60 + family);
    Scenario<test::ParametricChain<4>, SineReference> s{{}, SineReference{0.5, 1.0, 0.0, 0.0}, {}, {}};
    s.gains.c << 1.0, 2.0, 3.0, 4.0;
    s.gains.Gamma = random_spd<4>(rng);
    s.truth.theta << 0.3, -0.2, 0.7, -1.1;
    auto& kappa = family == 0 ? s.gains.kappa_w : family == 1 ? s.gains.kappa_theta : s.gains.kappa_x;
    kappa << 0.5, 1.0, 1.5, 2.0;
    const Summary sum = run(s, 1.5, rng);
    EXPECT_LE(sum.worst_identity, kRelativeTolerance) << "family " << family;
    // Damping really changes the law: dV/dt is more negative than −Σ c z² somewhere.
    EXPECT_LT(sum.worst_plain, 0.0) << "family " << family;
  }
}

// Finite bounds that never act (estimates strictly inside) leave the law bit for bit unchanged,
// and so do zero damping gains.
TEST(ProjectionDecomposition, InactiveBoundsChangeNothing) {
  std::mt19937_64 rng(5);
  auto s = fourth_order();
  s.gains.Gamma = random_diagonal<5>(rng);
  using C = decltype(s)::Controller;
  const C plain(s.plant, s.reference, s.gains);
  set_bounds(s, Bounded::all, false, rng);
  const C bounded(s.plant, s.reference, s.gains);
  std::uniform_real_distribution<double> u(0.01, 0.99);
  for (int sample = 0; sample < kStates; ++sample) {
    C::ThetaVector theta_hat;
    C::RhoVector rho_hat;
    const auto& b = s.gains.bounds;
    for (int j = 0; j < 5; ++j) theta_hat(j) = b.theta_min(j) + u(rng) * (b.theta_max(j) - b.theta_min(j));
    for (int k = 0; k < 3; ++k) rho_hat(k) = b.rho_min(k) + u(rng) * (b.rho_max(k) - b.rho_min(k));
    const auto x = uniform_state<4>(1.0, rng);
    const auto a = plain.evaluate(x, theta_hat, rho_hat, 0.3);
    const auto c = bounded.evaluate(x, theta_hat, rho_hat, 0.3);
    ASSERT_EQ(a.u, c.u);
    ASSERT_EQ(a.theta_hat_dot, c.theta_hat_dot);
    ASSERT_EQ(a.rho_hat_dot, c.rho_hat_dot);
  }
}

// The cost of using the projected dϱ̂/dt inside ζ (docs §7): where ϱ̂_3 reaches its bound with the
// rate pointing outward, α_4 loses the term (∂α_3/∂ϱ̂_3) ϱ̇_3,raw, so z_5 jumps by exactly that,
// while z_1..z_4 do not move.
TEST(ProjectionDecomposition, RhoProjectionShiftsTheLaterErrorCoordinatesByThePredictedJump) {
  auto s = ehss_shaped();
  std::mt19937_64 rng(77);
  s.gains.Gamma = random_diagonal<7>(rng);
  using C = decltype(s)::Controller;
  using Str = StrictFeedbackStructure<test::EhssShaped>;
  const C free(s.plant, s.reference, s.gains);
  int jumps = 0;
  double worst = 0.0;
  for (int sample = 0; sample < kStates; ++sample) {
    const auto x = uniform_state<5>(1.0, rng);
    C::ThetaVector theta_hat = s.truth.extended_theta() * 1.1;
    C::RhoVector rho_hat = s.truth.rho() * 0.9;
    const double t = 0.4;
    const auto raw = free.evaluate(x, theta_hat, rho_hat, t);
    auto g = s.gains;  // put ϱ̂_3 on the bound its raw rate points at
    if (raw.rho_hat_dot(0) > 0) {
      g.bounds.rho_min(0) = 0.5 * rho_hat(0), g.bounds.rho_max(0) = rho_hat(0);
    } else {
      g.bounds.rho_min(0) = rho_hat(0), g.bounds.rho_max(0) = 2.0 * rho_hat(0);
    }
    const C bounded(s.plant, s.reference, g);
    const auto projected = bounded.evaluate(x, theta_hat, rho_hat, t);
    ASSERT_EQ(projected.rho_hat_dot(0), 0.0);
    // ∂α_3/∂ϱ̂_3 = −∂z_4/∂ϱ̂_3 from the error map on duals.
    using D = Dual<double, C::kVariables>;
    const auto v = C::pack(x, theta_hat, rho_hat, t);
    C::Variables<D> vd;
    for (int m = 0; m < C::kVariables; ++m) vd[m] = D::variable(v[m], m);
    const double dalpha3_drho3 = -free.errors(vd)[3].d[Str::rho_offset + 0];
    const double predicted = dalpha3_drho3 * raw.rho_hat_dot(0);
    for (int i = 0; i < 4; ++i) ASSERT_EQ(projected.z(i), raw.z(i));
    const double jump = projected.z(4) - raw.z(4);
    worst = std::max(worst, std::abs(jump - predicted) / (std::abs(predicted) + std::abs(raw.z(4))));
    jumps += std::abs(jump) > 1e-3 * (1.0 + std::abs(raw.z(4)));
  }
  EXPECT_LE(worst, 1e-12);
  EXPECT_GT(jumps, kStates / 2);  // the jump is not negligible
  std::printf("jump vs prediction %.3e, %d of %d jumps > 1e-3\n", worst, jumps, kStates);
}

// ---- (d): with dominating damping, dV/dt ≤ −Σ c_i z_i² although the projection acts ---------

// The true parameters sit on a bound, where P_Θ and P_ϱ vanish for estimates on that bound:
// then nothing but the damping can absorb R.
template <class S>
void dominated_residual(S s, double state_scale, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  s.gains.Gamma = random_diagonal<S::Controller::q>(rng);
  set_bounds(s, Bounded::all, true, rng);
  const Summary undamped = run(s, state_scale, rng);
  expect_decomposition(undamped, true, false);
  // Without damping the plain inequality fails at some states: R is not sign-definite.
  EXPECT_GT(undamped.worst_plain, 1e-6);
  record(undamped);
  set_dominating_damping(s, rng);
  const Summary damped = run(s, state_scale, rng);
  expect_decomposition(damped, true, false);
  EXPECT_LE(damped.worst_R_excess, kRelativeTolerance);  // |R| ≤ Σ d_i z_i²
  EXPECT_LE(damped.worst_plain, kRelativeTolerance);     // dV/dt ≤ −Σ c_i z_i²
  record(damped);
}
TEST(DominatedProjectionResidual, ThesisExample266) { dominated_residual(thesis_example(), 2.0, 2661); }
TEST(DominatedProjectionResidual, EhssShaped) { dominated_residual(ehss_shaped(), 1.0, 351); }
TEST(DominatedProjectionResidual, FourthOrder) { dominated_residual(fourth_order(), 1.0, 1241); }

// ---- closed loop: the estimates stay in the box ----------------------------------------------

// RK4 on example (2.66), θ = [1, 2], θ̂(0) at a corner of a tight box. Without projection the
// estimates leave the box; with it they stay in it up to the step's overshoot O(h·rate).
struct LoopResult {
  double worst_excursion = 0.0;  // max distance outside the box, relative to the box's width
  double final_error = 0.0;
  bool always_contained = true;  // with clamping after each step
};
LoopResult simulate_266(bool project, bool clamp) {
  using Plant = test::ThesisExample;
  using Controller = TuningFunctionController<Plant, SineReference>;
  Controller::Gains gains;
  gains.c << 1.0, 1.0;
  gains.Gamma = Eigen::Vector2d(4.0, 4.0).asDiagonal();
  gains.kappa_w << 0.5, 0.5;
  gains.kappa_theta << 1.0, 1.0;
  Controller::Bounds box;
  box.theta_min << 0.8, 1.7;
  box.theta_max << 1.3, 2.3;
  if (project) gains.bounds = box;
  const SineReference reference{1.0, 2.0, 0.0, 0.0};
  const Controller controller(Plant{}, reference, gains);
  StrictFeedbackParameters<Plant> truth;
  truth.theta << 1.0, 2.0;
  using Y = Eigen::Matrix<double, 4, 1>;
  const auto f = test::state_and_estimate_field(controller, Plant{}, truth);
  const Eigen::Vector2d width = box.theta_max - box.theta_min;
  const double h = 1e-3;
  Y y;
  y << 0.5, 0.0, 0.8, 2.3;
  LoopResult result;
  for (int k = 0; k < 10000; ++k) {
    const double t = k * h;
    y = test::rk4_step(f, t, y, h);
    Eigen::Vector2d theta_hat = y.tail<2>();
    Eigen::Matrix<double, 0, 1> rho_hat;
    if (clamp) {
      box.clamp(theta_hat, rho_hat);
      y.tail<2>() = theta_hat;
    }
    result.always_contained &= box.contains(theta_hat, rho_hat);
    for (int j = 0; j < 2; ++j) {
      const double outside = std::max({0.0, theta_hat(j) - box.theta_max(j), box.theta_min(j) - theta_hat(j)});
      result.worst_excursion = std::max(result.worst_excursion, outside / width(j));
    }
    if (!y.allFinite()) break;
    result.final_error = std::abs(y(0) - reference(t + h));
  }
  return result;
}

TEST(ClosedLoopProjection, Example266EstimatesStayInATightBox) {
  const LoopResult free_run = simulate_266(false, false);
  const LoopResult projected = simulate_266(true, false);
  const LoopResult clamped = simulate_266(true, true);
  EXPECT_GT(free_run.worst_excursion, 0.1);    // the box binds
  EXPECT_LE(projected.worst_excursion, 1e-2);  // overshoot of one step at most
  EXPECT_TRUE(clamped.always_contained);
  EXPECT_LE(projected.final_error, 0.05);
  EXPECT_LE(clamped.final_error, 0.05);
  std::printf("excursion free %.3e projected %.3e; final |e| projected %.3e clamped %.3e\n",
              free_run.worst_excursion, projected.worst_excursion, projected.final_error,
              clamped.final_error);
  RecordProperty("excursion_without_projection", scientific(free_run.worst_excursion));
  RecordProperty("excursion_with_projection", scientific(projected.worst_excursion));
}

// ---- configuration ---------------------------------------------------------------------------

TEST(Gains, UnsetMembersAreRefusedByName) {
  using Controller = TuningFunctionController<test::EhssShaped, ConstantReference>;
  auto message = [](const Controller::Gains& g) -> std::string {
    try {
      (void)Controller({}, {}, g);
    } catch (const std::invalid_argument& e) {
      return e.what();
    }
    return "";
  };
  Controller::Gains g;
  EXPECT_NE(message(g).find("Gains::c was not set"), std::string::npos) << message(g);
  g.c.setOnes();
  EXPECT_NE(message(g).find("Gains::Gamma was not set"), std::string::npos) << message(g);
  g.Gamma.setIdentity();
  EXPECT_NE(message(g).find("Gains::gamma was not set"), std::string::npos) << message(g);
  g.gamma(0) = 1.0;  // half set
  EXPECT_NE(message(g).find("Gains::gamma was not set"), std::string::npos) << message(g);
  g.gamma(1) = 1.0;
  EXPECT_EQ(message(g), "");
  // The options' defaults are off.
  EXPECT_FALSE(g.uses_damping());
  EXPECT_FALSE(g.uses_projection());
  EXPECT_TRUE(g.bounds.contains(Controller::ThetaVector::Constant(1e300), Controller::RhoVector::Constant(-1e300)));
}

TEST(Gains, RefusesInconsistentOptions) {
  using Controller = TuningFunctionController<test::FourthOrderUnknown, ConstantReference>;
  Controller::Gains g;
  g.c.setOnes();
  g.Gamma.setIdentity();
  g.gamma.setOnes();
  auto refused = [](const Controller::Gains& gains) {
    try {
      (void)Controller({}, {}, gains);
    } catch (const std::invalid_argument&) {
      return true;
    }
    return false;
  };
  ASSERT_FALSE(refused(g));
  auto bad = g;
  bad.kappa_x(1) = -0.1;
  EXPECT_TRUE(refused(bad));
  bad = g;
  bad.kappa_w(0) = std::nan("");
  EXPECT_TRUE(refused(bad));
  bad = g;
  bad.bounds.theta_min(0) = 1.0, bad.bounds.theta_max(0) = 0.5;  // min > max
  EXPECT_TRUE(refused(bad));
  // A finite Θ bound needs a diagonal Γ; ϱ bounds do not.
  bad = g;
  bad.Gamma(0, 1) = bad.Gamma(1, 0) = 0.2;
  EXPECT_FALSE(refused(bad));
  bad.bounds.theta_max(0) = 1.0;
  EXPECT_TRUE(refused(bad));
  bad.bounds.theta_max(0) = std::numeric_limits<double>::infinity();
  bad.bounds.rho_min(0) = 0.1;
  EXPECT_FALSE(refused(bad));
  // Signs: b1 > 0 (Θ entry 3, ϱ 0), b2 < 0 (Θ entry 4, ϱ 1), b4 > 0 (ϱ 2).
  auto with = [&](auto edit) {
    auto gains = g;
    edit(gains.bounds);
    return refused(gains);
  };
  using B = Controller::Bounds;
  EXPECT_FALSE(with([](B& b) { b.rho_min(0) = 0.1; }));                    // one-sided, right side
  EXPECT_TRUE(with([](B& b) { b.rho_max(0) = 5.0; }));                     // box contains 0
  EXPECT_TRUE(with([](B& b) { b.rho_min(0) = -1.0, b.rho_max(0) = 1.0; })); // contains 0
  EXPECT_TRUE(with([](B& b) { b.rho_min(1) = 0.5, b.rho_max(1) = 2.0; }));  // wrong sign
  EXPECT_FALSE(with([](B& b) { b.rho_min(1) = -2.0, b.rho_max(1) = -0.5; }));
  EXPECT_TRUE(with([](B& b) { b.rho_min(2) = 0.0; }));                      // 0 itself
  EXPECT_TRUE(with([](B& b) { b.theta_min(4) = 0.1, b.theta_max(4) = 1.0; })); // b2 < 0
  EXPECT_FALSE(with([](B& b) { b.theta_max(4) = -0.1; }));
  EXPECT_TRUE(with([](B& b) { b.theta_max(3) = 2.0; }));                    // b1 > 0, contains 0
  EXPECT_FALSE(with([](B& b) { b.theta_min(3) = 0.2, b.theta_max(3) = 2.0; }));
  EXPECT_FALSE(with([](B& b) { b.theta_min(0) = -5.0; }));                  // θ: any sign
}

TEST(EstimateBounds, ProjectionRuleClampAndContains) {
  EXPECT_EQ(project_rate(1.0, 0.0, 1.0, 2.0), 0.0);    // at max, outward
  EXPECT_EQ(project_rate(1.0, 0.0, 1.0, -2.0), -2.0);  // at max, inward
  EXPECT_EQ(project_rate(1.5, 0.0, 1.0, 2.0), 0.0);    // past max, outward
  EXPECT_EQ(project_rate(0.0, 0.0, 1.0, -2.0), 0.0);   // at min, outward
  EXPECT_EQ(project_rate(0.0, 0.0, 1.0, 3.0), 3.0);
  EXPECT_EQ(project_rate(0.5, 0.0, 1.0, 3.0), 3.0);    // inside
  EstimateBounds<2, 1> b;
  b.theta_min << -1.0, 0.0;
  b.theta_max << 1.0, 0.0;  // a frozen entry
  b.rho_min << 0.5;
  Eigen::Vector2d theta(3.0, -2.0);
  Eigen::Matrix<double, 1, 1> rho(0.1);
  EXPECT_FALSE(b.contains(theta, rho));
  b.clamp(theta, rho);
  EXPECT_EQ(theta, Eigen::Vector2d(1.0, 0.0));
  EXPECT_EQ(rho(0), 0.5);
  EXPECT_TRUE(b.contains(theta, rho));
  EXPECT_TRUE(b.bounds_theta());
  EXPECT_TRUE(b.bounds_rho());
  Eigen::Vector2d rate(1.0, -1.0);
  b.project_theta(theta, rate);
  EXPECT_EQ(rate, Eigen::Vector2d(0.0, 0.0));
  b.rho_min(0) = std::nan("");
  EXPECT_THROW(b.validate(), std::invalid_argument);
}

}  // namespace
}  // namespace backstep
