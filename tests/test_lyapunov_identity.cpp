// The central test: along the closed loop of a plant in the class, with the true parameters,
// dV/dt = -Σ c_i z_i². dV/dt is obtained by differentiating V (dual numbers through the error
// map z(x, Θ̂, ϱ̂, t)) along the plant's own vector field, so a wrong α_i shows up here.
#include <cmath>
#include <cstdio>
#include <random>
#include <string>

#include <gtest/gtest.h>

#include "backstep/lyapunov.hpp"
#include "backstep/reference.hpp"
#include "backstep/tuning_controller.hpp"
#include "test_plants.hpp"
#include "test_support.hpp"

namespace backstep {
namespace {

constexpr int kStates = 200;
constexpr double kRelativeTolerance = 1e-12;

using test::Scenario;

using test::random_spd;

std::string scientific(double x) {
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "%.3e", x);
  return buffer;
}

struct Residual {
  double worst_relative = 0.0;
  double worst_absolute = 0.0;
};

// Evaluates dV/dt + Σ c z² at random states; returns the worst residual relative to Σ|terms|.
template <class Plant, class Reference, class Sampler>
Residual lyapunov_residual(const Scenario<Plant, Reference>& s, Sampler&& sample_state,
                           std::mt19937_64& rng, const Plant& true_plant) {
  using Controller = TuningFunctionController<Plant, Reference>;
  const Controller controller(s.plant, s.reference, s.gains);
  const LyapunovFunction<Plant, Reference> V(controller, s.truth);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::uniform_real_distribution<double> time(0.0, 5.0);
  Residual worst;
  for (int sample = 0; sample < kStates; ++sample) {
    const typename Controller::StateVector x = sample_state(rng);
    typename Controller::ThetaVector theta_hat = s.truth.extended_theta();
    for (int j = 0; j < Controller::q; ++j) theta_hat(j) += 0.5 * u(rng) * (1.0 + std::abs(theta_hat(j)));
    typename Controller::RhoVector rho_hat = s.truth.rho();
    for (int k = 0; k < Controller::r; ++k) rho_hat(k) *= 1.0 + 0.4 * u(rng);
    const double t = time(rng);

    const auto out = controller.evaluate(x, theta_hat, rho_hat, t);
    const auto x_dot = strict_feedback_vector_field(true_plant, s.truth, x, out.u);
    const auto rate = V.rate(x, theta_hat, rho_hat, t, x_dot, out.theta_hat_dot, out.rho_hat_dot);
    double dissipation = 0.0;
    for (int i = 0; i < Controller::n; ++i) dissipation += s.gains.c(i) * out.z(i) * out.z(i);
    const double residual = std::abs(rate.value + dissipation);
    EXPECT_TRUE(std::isfinite(residual)) << "sample " << sample;
    worst.worst_absolute = std::max(worst.worst_absolute, residual);
    worst.worst_relative = std::max(worst.worst_relative, residual / rate.magnitude);
  }
  return worst;
}

Scenario<test::ThesisExample, SineReference> thesis_example(std::mt19937_64& rng) {
  Scenario<test::ThesisExample, SineReference> s{{}, SineReference{1.0, 2.0, 0.0, 0.0}, {}, {}};
  s.gains.c << 1.0, 1.0;
  s.gains.Gamma = random_spd<2>(rng);
  s.truth.theta << 1.0, 2.0;
  return s;
}

Scenario<test::EhssShaped, FilteredStepReference> ehss_shaped(std::mt19937_64& rng) {
  Scenario<test::EhssShaped, FilteredStepReference> s{
      {}, FilteredStepReference(1.0, 3.0, 6), {}, {}};
  s.gains.c << 2.0, 1.5, 1.0, 3.0, 2.5;
  s.gains.Gamma = random_spd<7>(rng);
  s.gains.gamma << 0.7, 1.9;
  s.truth.theta << -0.3, -0.1, -2.0, -0.05, -4.0, -1.2;
  s.truth.b << 1.8, 3.5;
  return s;
}

Scenario<test::FourthOrderUnknown, SineReference> fourth_order(std::mt19937_64& rng) {
  Scenario<test::FourthOrderUnknown, SineReference> s{
      {}, SineReference{0.8, 1.3, 0.2, 0.1}, {}, {}};
  s.gains.c << 1.0, 2.0, 1.5, 0.8;
  s.gains.Gamma = random_spd<5>(rng);
  s.gains.gamma << 1.1, 0.6, 2.0;
  s.truth.theta << 0.4, -0.7, 0.25;
  s.truth.b << 1.3, -0.8, 2.1;
  return s;
}

template <int n>
auto uniform_state(double scale) {
  return [scale](std::mt19937_64& rng) {
    std::uniform_real_distribution<double> u(-scale, scale);
    Eigen::Matrix<double, n, 1> x;
    for (int i = 0; i < n; ++i) x(i) = u(rng);
    return x;
  };
}

TEST(LyapunovIdentity, ThesisExample266WithSineReference) {
  std::mt19937_64 rng(266);
  const auto s = thesis_example(rng);
  const Residual r = lyapunov_residual(s, uniform_state<2>(2.0), rng, s.plant);
  EXPECT_LE(r.worst_relative, kRelativeTolerance);
  RecordProperty("worst_relative_residual", scientific(r.worst_relative));
}

TEST(LyapunovIdentity, EhssShapedPlantWithUnknownB3B5AndFullGamma) {
  std::mt19937_64 rng(35);
  const auto s = ehss_shaped(rng);
  const Residual r = lyapunov_residual(s, uniform_state<5>(1.0), rng, s.plant);
  EXPECT_LE(r.worst_relative, kRelativeTolerance);
  RecordProperty("worst_relative_residual", scientific(r.worst_relative));
}

TEST(LyapunovIdentity, FourthOrderPlantWithUnknownB1NegativeB2AndB4) {
  std::mt19937_64 rng(124);
  const auto s = fourth_order(rng);
  const Residual r = lyapunov_residual(s, uniform_state<4>(1.0), rng, s.plant);
  EXPECT_LE(r.worst_relative, kRelativeTolerance);
  RecordProperty("worst_relative_residual", scientific(r.worst_relative));
}

TEST(LyapunovIdentity, HoldsWithDiagonalGammaOnAParametricChain) {
  std::mt19937_64 rng(6);
  Scenario<test::ParametricChain<4>, SineReference> s{{}, SineReference{0.5, 1.0, 0.0, 0.0}, {}, {}};
  s.gains.c << 1.0, 2.0, 3.0, 4.0;
  s.gains.Gamma = Eigen::Vector4d(0.5, 1.0, 2.0, 4.0).asDiagonal();
  s.truth.theta << 0.3, -0.2, 0.7, -1.1;
  const Residual r = lyapunov_residual(s, uniform_state<4>(1.5), rng, s.plant);
  EXPECT_LE(r.worst_relative, kRelativeTolerance);
}

// The identity has teeth: a plant outside the controller's model (β3 differs) breaks it.
struct EhssShapedWrongBeta : test::EhssShaped {
  template <class S>
  S beta(int i, const std::array<S, n>& x) const {
    using std::sqrt;
    return i == 2 ? 1.01 * sqrt(supply - k * x[2]) : S(1.0);
  }
};

TEST(LyapunovIdentity, IsViolatedWhenThePlantLeavesTheModelClass) {
  std::mt19937_64 rng(35);
  const auto s = ehss_shaped(rng);
  using Controller = TuningFunctionController<test::EhssShaped, FilteredStepReference>;
  const Controller controller(s.plant, s.reference, s.gains);
  const LyapunovFunction<test::EhssShaped, FilteredStepReference> V(controller, s.truth);
  const EhssShapedWrongBeta wrong;
  StrictFeedbackParameters<EhssShapedWrongBeta> truth{s.truth.theta, s.truth.b};
  const Controller::StateVector x(0.3, -0.2, 0.5, 0.1, -0.4);
  const Controller::ThetaVector theta_hat = s.truth.extended_theta() * 0.9;
  const Controller::RhoVector rho_hat = s.truth.rho() * 1.1;
  const auto out = controller.evaluate(x, theta_hat, rho_hat, 0.4);
  const auto x_dot = strict_feedback_vector_field(wrong, truth, x, out.u);
  const auto rate = V.rate(x, theta_hat, rho_hat, 0.4, x_dot, out.theta_hat_dot, out.rho_hat_dot);
  double dissipation = 0.0;
  for (int i = 0; i < 5; ++i) dissipation += s.gains.c(i) * out.z(i) * out.z(i);
  EXPECT_GT(std::abs(rate.value + dissipation), 1e-6 * rate.magnitude);
}

TEST(LyapunovFunction, IsZeroAtPerfectTrackingWithTrueEstimates) {
  std::mt19937_64 rng(1);
  const auto s = thesis_example(rng);
  using Controller = TuningFunctionController<test::ThesisExample, SineReference>;
  const Controller controller(s.plant, s.reference, s.gains);
  const LyapunovFunction<test::ThesisExample, SineReference> V(controller, s.truth);
  // z = 0: x1 = y_r, x2 = α1 + ... obtained by solving z2 = 0 for x2 (z2 is affine in x2).
  const double t = 0.7;
  Controller::StateVector x(std::sin(2 * t), 0.0);
  const double z2_at_0 = controller.evaluate(x, s.truth.theta, {}, t).z(1);
  x(1) = -z2_at_0;
  EXPECT_NEAR(V.value(x, s.truth.theta, {}, t), 0.0, 1e-28);
  EXPECT_GT(V.value(x, s.truth.theta * 1.1, {}, t), 0.0);
}

TEST(TuningFunctionController, RejectsInvalidGains) {
  using Controller = TuningFunctionController<test::EhssShaped, ConstantReference>;
  Controller::Gains g;
  g.c << 1, 1, 1, 1, 1;
  g.Gamma = Controller::ThetaMatrix::Identity();
  g.gamma << 1, 1;
  EXPECT_NO_THROW(Controller({}, {}, g));
  auto bad = g;
  bad.c(2) = 0.0;
  EXPECT_THROW(Controller({}, {}, bad), std::invalid_argument);
  bad = g;
  bad.Gamma(0, 1) = 0.5;  // not symmetric
  EXPECT_THROW(Controller({}, {}, bad), std::invalid_argument);
  bad = g;
  bad.Gamma(3, 3) = -1.0;  // not positive definite
  EXPECT_THROW(Controller({}, {}, bad), std::invalid_argument);
  bad = g;
  bad.gamma(1) = std::nan("");
  EXPECT_THROW(Controller({}, {}, bad), std::invalid_argument);
  bad = g;
  bad.Gamma.setZero();
  bad.gamma.setZero();
  EXPECT_NO_THROW(Controller({}, {}, bad));  // non-adaptive backstepping
}

}  // namespace
}  // namespace backstep
