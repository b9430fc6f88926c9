// The modular design: the least-squares identifier (ParameterIdentifier) and the sampled
// controller that runs it beside a non-adapting backstepping law (SampledModularController),
// on a plant in the class with unknown virtual-control coefficients (EhssShaped), integrated
// with RK4 between samples under a zero-order hold.
#include "backstep/parameter_identifier.hpp"

#include "backstep/sim/sampled_modular_controller.hpp"
#include "backstep/strict_feedback.hpp"
#include "backstep/tuning_controller.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>
#include <string>

#include "test_plants.hpp"
#include "test_support.hpp"

namespace {

using backstep::ParameterIdentifier;
using backstep::StrictFeedbackParameters;
using backstep::test::EhssShaped;
using Plant = EhssShaped;
using Identifier = ParameterIdentifier<Plant>;
using Parameters = StrictFeedbackParameters<Plant>;

// Two incommensurate sines: enough excitation for the eight parameters.
struct TwoSines {
  template <class S>
  S operator()(const S& t) const {
    using std::sin;
    return 0.2 * sin(1.3 * t) + 0.1 * sin(3.7 * t);
  }
};
using Law = backstep::TuningFunctionController<Plant, TwoSines>;
using Modular = backstep::sim::SampledModularController<Law>;

Parameters truth() {
  Parameters p;
  p.theta << -0.5, -0.2, -1.0, -0.8, -4.0, -2.5;
  p.b << 1.5, 2.0;
  return p;
}
// What the controller starts from: every parameter 15-20 % off.
Parameters nominal() {
  const Parameters t = truth();
  Parameters p;
  p.theta = t.theta.cwiseProduct((Eigen::Matrix<double, 6, 1>() << 1.2, 0.8, 1.15, 0.85, 1.2, 0.8).finished());
  p.b = t.b.cwiseProduct(Eigen::Vector2d(0.8, 1.2));
  return p;
}
Identifier::ParameterVector stacked(const Parameters& p) {
  Identifier::ParameterVector v;
  v << p.theta, p.b;
  return v;
}

Law::Gains law_gains() {
  Law::Gains gains;
  gains.c = Law::StateVector::Constant(3.0);
  gains.Gamma.setZero();
  gains.gamma.setZero();
  return gains;
}

Identifier::Options identifier_options(double box = 3.0) {
  Identifier::Options options;
  options.filter_rate = 20.0;
  options.prior_sd = 0.3 * stacked(nominal()).cwiseAbs();
  options.drift_intensity.setZero();
  options.equation_sd = Identifier::StateVector::Constant(1e-3);
  const Identifier::ParameterVector centre = stacked(truth());
  for (int j = 0; j < Identifier::m; ++j) {
    const double a = centre(j) / box, b = centre(j) * box;
    options.lower(j) = std::min(a, b);
    options.upper(j) = std::max(a, b);
  }
  return options;
}

backstep::sim::SampledDataOptions sampling(double h, int delay = 0) {
  backstep::sim::SampledDataOptions options;
  options.sample_period_s = h;
  options.delay_samples = delay;
  return options;
}

// Runs the sampled loop for `duration` s on the true plant: u held over each period (as the
// command computed d samples before), 8 RK4 substeps per period, measurement = state + noise.
// `each_sample` sees the controller after every sample.
template <class EachSample>
void run_loop(Modular& dsp, double h, int delay, double duration, double noise_sd, EachSample each_sample) {
  const Plant plant;
  const Parameters p = truth();
  using X = Eigen::Matrix<double, 5, 1>;
  X x = X::Zero();
  std::vector<double> pending(static_cast<std::size_t>(delay) + 1, 0.0);
  std::mt19937_64 rng(7);
  std::normal_distribution<double> normal(0.0, 1.0);
  const long samples = std::lround(duration / h);
  for (long k = 0; k < samples; ++k) {
    const double t = static_cast<double>(k) * h;
    X measured = x;
    for (int i = 0; i < 5; ++i) measured(i) += noise_sd * normal(rng);
    const std::size_t slot = static_cast<std::size_t>(k) % pending.size();
    pending[slot] = dsp.sample(t, measured);
    const double u = pending[(slot + 1) % pending.size()];
    auto field = [&](double, const X& y) { return backstep::strict_feedback_vector_field(plant, p, y, u); };
    for (int s = 0; s < 8; ++s) x = backstep::test::rk4_step(field, t + s * h / 8, x, h / 8);
    ASSERT_TRUE(x.allFinite()) << "the loop diverged at t = " << t << " u = " << u;
    each_sample(dsp);
  }
}

Modular make_modular(double h, int delay = 0, const Identifier::Options& options = identifier_options()) {
  return Modular(Law(Plant{}, TwoSines{}, law_gains()), Identifier(Plant{}, options, nominal()), sampling(h, delay));
}

double worst_relative_error(const Identifier& identifier) {
  const Identifier::ParameterVector t = stacked(truth());
  return ((identifier.estimate() - t).cwiseQuotient(t)).cwiseAbs().maxCoeff();
}

TEST(ParameterIdentifier, RecoversThePlantsParametersToSecondOrderInTheSamplePeriod) {
  double error[2];
  const double periods[2] = {4e-3, 2e-3};
  for (int i = 0; i < 2; ++i) {
    Modular dsp = make_modular(periods[i]);
    run_loop(dsp, periods[i], 0, 40.0, 0.0, [](const Modular&) {});
    error[i] = worst_relative_error(dsp.identifier());
  }
  EXPECT_LT(error[1], 1e-3) << "h = 2 ms";
  // The filters are trapezoidal on the samples: halving h divides the bias by about four.
  EXPECT_GT(error[0] / error[1], 2.5) << error[0] << " vs " << error[1];
  EXPECT_LT(error[0] / error[1], 6.0) << error[0] << " vs " << error[1];
}

TEST(ParameterIdentifier, LeastSquaresLyapunovFunctionGrowsAtMostByTheEquationError) {
  // V = ϑ̃ᵀP⁻¹ϑ̃. Each step's update minimizes J(ϑ) = (ϑ − ϑ̂)ᵀP⁻¹(ϑ − ϑ̂) + (y − ψᵀϑ)²/R, and
  // J(ϑ) = J_min + (ϑ − ϑ̂⁺)ᵀP⁺⁻¹(ϑ − ϑ̂⁺); at the true ϑ: V⁺ = V + e²/R − J_min ≤ V + e²/R,
  // e = y − ψᵀϑ the equation error (O(h²) here). So per sample V⁺ ≤ V + Σ_i e_i²/R_i.
  Modular dsp = make_modular(1e-3);
  const Identifier::ParameterVector t = stacked(truth());
  const Identifier::StateVector variance = identifier_options().equation_sd.cwiseAbs2();
  auto lyapunov = [&](const Identifier& id) {
    const Identifier::ParameterVector e = id.estimate() - t;
    return e.dot(id.covariance().ldlt().solve(e));
  };
  const double first = lyapunov(dsp.identifier());
  double previous = first, worst_excess = -1.0, largest_bound = 0.0;
  run_loop(dsp, 1e-3, 0, 10.0, 0.0, [&](const Modular& m) {
    const auto& regression = m.identifier().last_regression();
    const Identifier::StateVector error = regression.y - regression.regressor.transpose() * t;
    double bound = 0.0;
    for (int i = 0; i < 5; ++i)
      if (!regression.regressor.col(i).isZero(0.0)) bound += error(i) * error(i) / variance(i);
    const double v = lyapunov(m.identifier());
    worst_excess = std::max(worst_excess, (v - previous - bound) / std::max(1.0, v));
    largest_bound = std::max(largest_bound, bound);
    previous = v;
  });
  EXPECT_LT(worst_excess, 1e-9);
  EXPECT_LT(previous, 0.2 * first);  // and the estimates did converge
  EXPECT_GT(largest_bound, 0.0);     // the bound is not vacuous: the regressions are only O(h²)
}

TEST(ParameterIdentifier, EstimatesNeverLeaveTheirBoxUnderNoise) {
  // The tightest box that holds the truth and the initial estimates (2 % margin), and noise that
  // drives the estimates of an unconstrained run out of it.
  const Identifier::ParameterVector t = stacked(truth()), start = stacked(nominal());
  Identifier::Options tight = identifier_options();
  for (int j = 0; j < Identifier::m; ++j) {
    tight.lower(j) = std::min(t(j), start(j)) - 0.02 * std::abs(t(j));
    tight.upper(j) = std::max(t(j), start(j)) + 0.02 * std::abs(t(j));
  }
  auto count_outside = [&](Identifier::Options options) {
    options.equation_sd.setConstant(options.filter_rate * 5e-4);  // the noise through the high pass
    Modular dsp = make_modular(1e-3, 0, options);
    long outside = 0;
    run_loop(dsp, 1e-3, 0, 2.0, 5e-4, [&](const Modular& m) {
      const Identifier::ParameterVector& v = m.identifier().estimate();
      for (int j = 0; j < Identifier::m; ++j)
        if (v(j) < tight.lower(j) || v(j) > tight.upper(j)) ++outside;
    });
    return outside;
  };
  EXPECT_EQ(count_outside(tight), 0);
  EXPECT_GT(count_outside(identifier_options(100.0)), 0)
      << "unconstrained, the estimates stay in the box: the test shows nothing";
}

TEST(SampledModularController, RegressesOnTheDelayedCommandThePlantReceived) {
  Modular dsp = make_modular(2e-3, 3);
  run_loop(dsp, 2e-3, 3, 40.0, 0.0, [](const Modular&) {});
  EXPECT_LT(worst_relative_error(dsp.identifier()), 2e-3);
}

TEST(SampledModularController, TracksBetterThanTheSameLawWithFrozenEstimates) {
  auto tail_error = [](Modular dsp) {
    double worst = 0.0;
    double t = 0.0;
    run_loop(dsp, 2e-3, 0, 30.0, 0.0, [&](const Modular& m) {
      t += 2e-3;
      if (t > 20.0) worst = std::max(worst, std::abs(m.last_output().z(0)));
    });
    return worst;
  };
  Identifier::Options frozen = identifier_options();
  frozen.prior_sd.setZero();  // γ = 0: the estimates stay nominal
  const double adaptive = tail_error(make_modular(2e-3));
  const double fixed = tail_error(make_modular(2e-3, 0, frozen));
  EXPECT_LT(adaptive, 0.01 * fixed) << adaptive << " vs " << fixed;
}

// The modular law with the estimates at the true values: V = ½|z|² along the plant in the class
// has dV/dt = −Σ c_i z_i² − Σ d_i z_i² (d_i ≥ 0 the damping), so = −Σ c_i z_i² without damping and
// ≤ with it. dz/dt by a central difference along the true vector field (error ~1e-9 relative).
TEST(SampledModularController, LawWithExactEstimatesDissipatesVAtTheDesignedRate) {
  const Plant plant;
  const Parameters p = truth();
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> uniform(-0.5, 0.5);
  for (const double kappa : {0.0, 0.1}) {
    Law::Gains gains = law_gains();
    gains.kappa_x.setConstant(kappa);
    const Law law(plant, TwoSines{}, gains);
    double worst = 0.0, largest_damping = 0.0;
    for (int trial = 0; trial < 50; ++trial) {
      Law::StateVector x;
      for (int i = 0; i < 5; ++i) x(i) = uniform(rng);
      const double t = 4.0 * (uniform(rng) + 0.5);
      const auto out = law.evaluate(x, p.extended_theta(), p.rho(), t);
      const Law::StateVector xdot = backstep::strict_feedback_vector_field(plant, p, x, out.u);
      const double delta = 1e-6;
      const auto plus = law.evaluate(x + delta * xdot, p.extended_theta(), p.rho(), t + delta);
      const auto minus = law.evaluate(x - delta * xdot, p.extended_theta(), p.rho(), t - delta);
      const double v_dot = out.z.dot((plus.z - minus.z) / (2.0 * delta));
      const double designed = -(gains.c.array() * out.z.array().square()).sum();
      const double scale = std::max(1.0, (gains.c.array() * out.z.array().square()).sum());
      worst = std::max(worst, (v_dot - designed) / scale);
      largest_damping = std::max(largest_damping, (designed - v_dot) / scale);
      if (kappa == 0.0) {
        EXPECT_NEAR(v_dot, designed, 1e-6 * scale) << "trial " << trial;
      }
    }
    EXPECT_LT(worst, 1e-6) << "kappa_x = " << kappa;
    if (kappa > 0.0) {
      EXPECT_GT(largest_damping, 1e-3) << "the damping term never acted";
    }
  }
}

// With a second reading the identifier regresses on it and the law reads the first: the
// identifier's estimates are those of one fed the second reading and the commands applied, and
// the command is the law's at the first reading with those estimates.
TEST(SampledModularController, TheIdentifierRegressesOnTheSecondReadingAndTheLawOnTheFirst) {
  const double h = 2e-3;
  Modular dsp = make_modular(h);
  Identifier on_second(Plant{}, identifier_options(), nominal()), on_first(Plant{}, identifier_options(), nominal());
  const Law law(Plant{}, TwoSines{}, law_gains());
  std::mt19937_64 rng(3);
  std::normal_distribution<double> normal(0.0, 1e-3);
  using X = Eigen::Matrix<double, 5, 1>;
  double applied = 0.0;  // the command held over the period that ends at this sample
  for (long k = 0; k < 500; ++k) {
    const double t = static_cast<double>(k) * h;
    X first, second;
    for (int i = 0; i < 5; ++i) {
      const double state = 0.1 * std::sin(0.7 * (i + 1) * t + i);
      first(i) = state + normal(rng);
      second(i) = state + normal(rng);
    }
    on_second.update(second, applied, h);
    on_first.update(first, applied, h);
    const double u = dsp.sample(t, first, second);
    ASSERT_EQ(dsp.identifier().estimate(), on_second.estimate()) << "sample " << k;
    const double expected = law.evaluate(first, dsp.theta_hat(), dsp.rho_hat(), t).u;
    ASSERT_NEAR(u, expected, 1e-12 * std::max(1.0, std::abs(expected))) << "sample " << k;
    applied = u;
  }
  EXPECT_NE(dsp.identifier().estimate(), on_first.estimate());
}

TEST(SampledModularController, RefusesALawThatAdapts) {
  Law::Gains gains = law_gains();
  gains.Gamma = Law::ThetaMatrix::Identity();
  EXPECT_THROW(Modular(Law(Plant{}, TwoSines{}, gains), Identifier(Plant{}, identifier_options(), nominal()), sampling(1e-3)),
               std::invalid_argument);
  EXPECT_THROW(Modular(Law(Plant{}, TwoSines{}, law_gains()), Identifier(Plant{}, identifier_options(), nominal()), sampling(-1.0)),
               std::invalid_argument);
}

TEST(ParameterIdentifier, InvalidOptionsAreRefusedByName) {
  auto message = [](Identifier::Options options, const Parameters& initial = nominal()) -> std::string {
    try {
      Identifier identifier(Plant{}, options, initial);
    } catch (const std::invalid_argument& error) {
      return error.what();
    }
    return "accepted";
  };
  Identifier::Options o = identifier_options();
  o.filter_rate = 0.0;
  EXPECT_NE(message(o).find("filter_rate"), std::string::npos);
  o = identifier_options();
  o.prior_sd(2) = -1.0;
  EXPECT_NE(message(o).find("prior_sd entry 3"), std::string::npos);
  o = identifier_options();
  o.drift_intensity(7) = std::nan("");
  EXPECT_NE(message(o).find("drift_intensity entry 8"), std::string::npos);
  o = identifier_options();
  o.equation_sd(1) = 0.0;
  EXPECT_NE(message(o).find("equation_sd entry 2"), std::string::npos);
  o = identifier_options();
  o.lower(6) = -1.0;  // b_3 is positive: a bounded box must exclude 0
  EXPECT_NE(message(o).find("the bounds of b_3 must exclude 0"), std::string::npos) << message(o);
  o = identifier_options();
  o.upper(6) = -1.0;  // on the wrong side of 0
  o.lower(6) = -2.0;
  EXPECT_NE(message(o).find("b_3"), std::string::npos) << message(o);
  // The documented defaults, no bounds at all, are the controller's rule too: accepted.
  o = identifier_options();
  o.lower = Identifier::ParameterVector::Constant(-std::numeric_limits<double>::infinity());
  o.upper = Identifier::ParameterVector::Constant(std::numeric_limits<double>::infinity());
  EXPECT_EQ(message(o), "accepted");
  o = identifier_options();
  o.lower(0) = 1.0;
  o.upper(0) = 0.0;
  EXPECT_NE(message(o).find("lower/upper entry 1"), std::string::npos);
  Parameters outside = nominal();
  outside.theta(0) = 100.0;
  EXPECT_NE(message(identifier_options(), outside).find("outside its bounds"), std::string::npos);
  Identifier::Options unset;
  EXPECT_NE(message(unset).find("filter_rate"), std::string::npos);
}

}  // namespace
