// Sensors on some states only: the Kalman filter corrected by a measured subset, and the
// identifier's regressions when a state has no sensor (filters of relative degree two on the
// measured states), against independent computations.
#include "backstep/parameter_identifier.hpp"
#include "backstep/sim/kalman_filter.hpp"
#include "backstep/sim/measurement_model.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <limits>
#include <stdexcept>
#include <string>

#include <Eigen/LU>

#include "test_plants.hpp"
#include "test_support.hpp"

namespace {

// ẋ0 = x1, ẋ1 = u: the double integrator, a plant of the class with nothing unknown but a
// placeholder θ whose φ is zero.
struct DoubleIntegrator {
  static constexpr int n = 2;
  static constexpr int p = 1;
  static constexpr std::array<int, n> coefficient_sign{0, 0};
  template <class S>
  S beta(int, const std::array<S, n>&) const {
    return S(1.0);
  }
  template <class S>
  std::array<S, p> phi(int, const std::array<S, n>&) const {
    return {S(0.0)};
  }
};

using Filter = backstep::sim::StrictFeedbackKalmanFilter<DoubleIntegrator>;

Filter::Options position_only(double quantum = 0.0) {
  Filter::Options options;
  options.process_noise_intensity << 0.0, 0.5;
  options.measurement_sd << 1e-2, std::numeric_limits<double>::quiet_NaN();  // v has no sensor
  options.initial_sd << 1.0, 1.0;
  options.measured = {true, false};
  options.quantum << quantum, 0.0;
  options.max_substep_s = 5e-5;
  return options;
}

// The steady-state gain of the same discrete model by the Riccati recursion in batch form:
// P⁻ = A P Aᵀ + Q, K = P⁻Cᵀ(C P⁻Cᵀ + R)⁻¹, P = (I − KC)P⁻, with A the exact transition over h
// (the filter's RK4 is exact on this linear plant) and Q = h·diag(q).
Eigen::Vector2d riccati_gain(double h, double r) {
  Eigen::Matrix2d A;
  A << 1.0, h, 0.0, 1.0;
  const Eigen::Matrix2d Q = (Eigen::Vector2d(0.0, 0.5) * h).asDiagonal();
  const Eigen::RowVector2d C(1.0, 0.0);
  Eigen::Matrix2d P = Eigen::Matrix2d::Identity();
  Eigen::Vector2d K = Eigen::Vector2d::Zero();
  for (int k = 0; k < 20000; ++k) {
    const Eigen::Matrix2d predicted = A * P * A.transpose() + Q;
    K = predicted * C.transpose() / ((C * predicted * C.transpose())(0, 0) + r);
    P = (Eigen::Matrix2d::Identity() - K * C) * predicted;
  }
  return K;
}

// The gain the filter applies: the change of its estimate per unit of innovation.
Eigen::Vector2d applied_gain(Filter filter) {
  const Eigen::Vector2d before = filter.estimate();
  Eigen::Vector2d y(before(0) + 1.0, std::numeric_limits<double>::quiet_NaN());
  return filter.correct(y) - before;
}

Filter converged(const Filter::Options& options, double h) {
  Filter filter(DoubleIntegrator{}, options, Eigen::Vector2d::Zero());
  backstep::StrictFeedbackParameters<DoubleIntegrator> parameters;
  parameters.theta.setZero();
  for (int k = 0; k < 20000; ++k) {
    filter.correct(Eigen::Vector2d(0.0, std::numeric_limits<double>::quiet_NaN()));
    filter.predict(0.0, h, parameters);
  }
  return filter;
}

TEST(KalmanFilterOnASubset, ConvergesToTheSteadyStateGainOfTheRiccatiEquation) {
  const double h = 1e-2;
  const Eigen::Vector2d expected = riccati_gain(h, 1e-4);
  const Eigen::Vector2d gain = applied_gain(converged(position_only(), h));
  EXPECT_NEAR(gain(0), expected(0), 1e-9 * std::abs(expected(0)));
  EXPECT_NEAR(gain(1), expected(1), 1e-9 * std::abs(expected(1)));
  EXPECT_GT(std::abs(gain(1)), 0.1) << "the velocity is estimated from the position";
}

// On a nonlinear plant the prediction's transition is the RK4 map of the model linearized at the
// sample's start, Φ = T(A dt)^N with A = ∂f/∂x at x₀ and T the degree-4 Taylor polynomial of exp,
// so P₁ = Φ P₀ Φᵀ; it is within O(h²) of the true derivative of the filter's own state map.
using NonlinearPlant = backstep::test::FourthOrderUnknown;
using NonlinearFilter = backstep::sim::StrictFeedbackKalmanFilter<NonlinearPlant>;

struct NonlinearPrediction {
  NonlinearFilter::Options options;
  backstep::StrictFeedbackParameters<NonlinearPlant> parameters;
  NonlinearFilter::Vector x0{0.3, -0.2, 0.4, 0.1};
  double u = 0.5;

  explicit NonlinearPrediction(double max_substep_s) {
    options.process_noise_intensity.setZero();
    options.measurement_sd.setOnes();
    options.initial_sd.setOnes();  // P₀ = I
    options.max_substep_s = max_substep_s;
    parameters.theta << 0.4, -0.3, 0.2;
    parameters.b << 1.2, -0.8, 0.9;
  }
  NonlinearFilter::Matrix covariance_after(double h) const {
    NonlinearFilter filter(NonlinearPlant{}, options, x0);
    filter.predict(u, h, parameters);
    return filter.covariance();
  }
  // ∂/∂x₀ of the filter's state after h, by central differences of predict itself.
  NonlinearFilter::Matrix state_map_derivative(double h) const {
    return central_differences([&](const NonlinearFilter::Vector& x) {
      NonlinearFilter filter(NonlinearPlant{}, options, x);
      filter.predict(u, h, parameters);
      return NonlinearFilter::Vector(filter.estimate());
    });
  }
  // ∂f/∂x at x₀ by central differences of the vector field on doubles.
  NonlinearFilter::Matrix jacobian() const {
    return central_differences([&](const NonlinearFilter::Vector& x) {
      const std::array<double, 4> state{x(0), x(1), x(2), x(3)};
      const auto f = backstep::strict_feedback_vector_field(NonlinearPlant{}, parameters, state, u);
      return NonlinearFilter::Vector(f[0], f[1], f[2], f[3]);
    });
  }
  template <class Map>
  NonlinearFilter::Matrix central_differences(const Map& map) const {
    const double step = 1e-6;
    NonlinearFilter::Matrix out;
    for (int j = 0; j < 4; ++j)
      out.col(j) = (map(x0 + step * NonlinearFilter::Vector::Unit(j)) -
                    map(x0 - step * NonlinearFilter::Vector::Unit(j))) / (2.0 * step);
    return out;
  }
};

TEST(KalmanFilterOnASubset, TransitionIsTheRk4MapOfTheModelLinearizedAtTheSampleStart) {
  const double h = 0.05;
  const int substeps = 4;
  const NonlinearPrediction prediction(h / substeps);
  const NonlinearFilter::Matrix m = prediction.jacobian() * (h / substeps);
  NonlinearFilter::Matrix taylor = NonlinearFilter::Matrix::Identity(), term = taylor;
  for (int k = 1; k <= 4; ++k) {
    term = term * m / static_cast<double>(k);
    taylor += term;
  }
  NonlinearFilter::Matrix phi = NonlinearFilter::Matrix::Identity();
  for (int k = 0; k < substeps; ++k) phi = taylor * phi;
  const NonlinearFilter::Matrix expected = phi * phi.transpose();
  const NonlinearFilter::Matrix covariance = prediction.covariance_after(h);
  EXPECT_LT((covariance - expected).norm(), 1e-8 * expected.norm());
}

TEST(KalmanFilterOnASubset, TransitionIsWithinHSquaredOfTheStateMapsDerivative) {
  // The substep fixed at h/4: the difference from the true derivative is the linearization's
  // drift over the sample, O(h²), not the RK4 truncation.
  auto relative_error = [](double h) {
    const NonlinearPrediction prediction(h / 4.0);
    const NonlinearFilter::Matrix d = prediction.state_map_derivative(h);
    const NonlinearFilter::Matrix expected = d * d.transpose();
    return (prediction.covariance_after(h) - expected).norm() / expected.norm();
  };
  const double coarse = relative_error(0.05), fine = relative_error(0.025);
  EXPECT_LT(coarse, 1e-2);
  EXPECT_GT(coarse / fine, 3.0) << "the error falls as h² (4× here): " << coarse << " vs " << fine;
  EXPECT_GT(coarse, 1e-8) << "the plant is nonlinear enough to tell the two apart";
}

TEST(KalmanFilterOnASubset, QuantizationAddsAStepSquaredOverTwelveToTheSensorVariance) {
  const double h = 1e-2, quantum = 0.05;
  const Eigen::Vector2d expected = riccati_gain(h, 1e-4 + quantum * quantum / 12.0);
  const Eigen::Vector2d gain = applied_gain(converged(position_only(quantum), h));
  EXPECT_NEAR(gain(0), expected(0), 1e-9 * std::abs(expected(0)));
  EXPECT_NEAR(gain(1), expected(1), 1e-9 * std::abs(expected(1)));
}

TEST(KalmanFilterOnASubset, RefusesAMissingSigmaOnlyWhereAStateIsMeasured) {
  Filter::Options options = position_only();
  EXPECT_NO_THROW(Filter(DoubleIntegrator{}, options, Eigen::Vector2d::Zero()));
  options.measured = {true, true};
  EXPECT_THROW(Filter(DoubleIntegrator{}, options, Eigen::Vector2d::Zero()), std::invalid_argument);
  Filter filter(DoubleIntegrator{}, position_only(), Eigen::Vector2d::Zero());
  EXPECT_THROW(filter.correct(Eigen::Vector2d(std::nan(""), 0.0)), std::invalid_argument);
  // The RK4 step has no default: what is short depends on the plant.
  options = position_only();
  options.max_substep_s = std::nan("");
  std::string refusal = "accepted";
  try {
    Filter(DoubleIntegrator{}, options, Eigen::Vector2d::Zero());
  } catch (const std::invalid_argument& e) {
    refusal = e.what();
  }
  EXPECT_NE(refusal.find("max_substep_s"), std::string::npos) << refusal;
}

// A prediction that leaves the filter's box is the model saying that no state can follow the
// command: divergence, reported whatever the RK4 step (a single step may never evaluate the model
// where it leaves its domain). A correction that crosses the box is clamped instead.
TEST(KalmanFilterOnASubset, APredictionLeavingItsBoxIsReportedAsDivergence) {
  Filter::Options options = position_only();
  options.lower << -1.0, -std::numeric_limits<double>::infinity();
  options.upper << 1.0, std::numeric_limits<double>::infinity();
  backstep::StrictFeedbackParameters<DoubleIntegrator> parameters;
  parameters.theta.setZero();
  for (double max_substep_s : {1e-3, 1.0}) {
    options.max_substep_s = max_substep_s;
    Filter filter(DoubleIntegrator{}, options, Eigen::Vector2d::Zero());
    EXPECT_NO_THROW(filter.predict(10.0, 0.1, parameters));  // x = u h²/2 = 0.05
    try {
      filter.predict(1e3, 0.1, parameters);  // x reaches about 5
      ADD_FAILURE() << "no divergence reported";
    } catch (const std::runtime_error& e) {
      EXPECT_NE(std::string(e.what()).find("diverged"), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find("state 1"), std::string::npos) << e.what();
    }
  }
  options.state_names = {"position", "velocity"};
  try {
    Filter(DoubleIntegrator{}, options, Eigen::Vector2d::Zero()).predict(1e3, 0.1, parameters);
    ADD_FAILURE() << "no divergence reported";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("(position reached"), std::string::npos) << e.what();
  }
  options.state_names = {"position"};
  EXPECT_THROW(Filter(DoubleIntegrator{}, options, Eigen::Vector2d::Zero()), std::invalid_argument);
  options.state_names.clear();
  Filter filter(DoubleIntegrator{}, options, Eigen::Vector2d::Zero());
  EXPECT_EQ(filter.correct(Eigen::Vector2d(50.0, 0.0))(0), 1.0);
}

TEST(MeasurementModelOnASubset, ReadsNothingWhereThereIsNoSensorAndKeepsTheOtherChannelsNoise) {
  backstep::sim::MeasurementModel<2>::Options options;
  options.noise_sd << 0.1, 0.2;
  options.seed = 5;
  backstep::sim::MeasurementModel<2> every(options);
  options.measured = {true, false};
  backstep::sim::MeasurementModel<2> position(options);
  for (int k = 0; k < 10; ++k) {
    const Eigen::Vector2d all = every.measure(Eigen::Vector2d(1.0, 2.0));
    const Eigen::Vector2d some = position.measure(Eigen::Vector2d(1.0, 2.0));
    EXPECT_EQ(some(0), all(0));
    EXPECT_TRUE(std::isnan(some(1)));
  }
}

// ẋ0 = x1, ẋ1 = θ1 x0 + θ2 x1 + b1 x2, ẋ2 = x3, ẋ3 = θ3 x2 + θ4 x3 + b3 u: linear, with the
// velocities x1 and x3 unmeasured behind known integrators.
struct TwoMassChain {
  static constexpr int n = 4;
  static constexpr int p = 4;
  static constexpr std::array<int, n> coefficient_sign{0, +1, 0, +1};
  template <class S>
  S beta(int, const std::array<S, n>&) const {
    return S(1.0);
  }
  template <class S>
  std::array<S, p> phi(int i, const std::array<S, n>& x) const {
    const S o(0.0);
    switch (i) {
      case 1: return {x[0], x[1], o, o};
      case 3: return {o, o, x[2], x[3]};
      default: return {o, o, o, o};
    }
  }
};
using ChainIdentifier = backstep::ParameterIdentifier<TwoMassChain>;
using ChainParameters = backstep::StrictFeedbackParameters<TwoMassChain>;

ChainParameters chain_truth() {
  ChainParameters p;
  p.theta << -4.0, -0.6, -9.0, -1.5;
  p.b << 2.0, 3.0;
  return p;
}

ChainIdentifier::Options chain_options() {
  ChainIdentifier::Options options;
  options.filter_rate = 20.0;
  options.prior_sd = ChainIdentifier::ParameterVector::Constant(1.0);
  options.drift_intensity.setZero();
  options.equation_sd = ChainIdentifier::StateVector::Constant(1e-3);
  options.lower << -40, -6, -90, -15, 0.2, 0.3;
  options.upper << -0.4, -0.06, -0.9, -0.15, 20, 30;
  options.measured = {true, false, true, false};
  return options;
}

// Worst |y − ψᵀϑ| / max |y| over the run at the true ϑ, exact samples of the plant driven by
// a held two-tone input from rest.
double worst_equation_error(double h, double duration) {
  const ChainParameters truth = chain_truth();
  ChainIdentifier identifier(TwoMassChain{}, chain_options(), truth);
  ChainIdentifier::ParameterVector stacked;
  stacked << truth.theta, truth.b;
  using X = Eigen::Matrix<double, 4, 1>;
  X x = X::Zero();
  double worst = 0.0, largest = 0.0, u = 0.0;
  const long samples = std::lround(duration / h);
  for (long k = 0; k <= samples; ++k) {
    const double t = static_cast<double>(k) * h;
    X measured = x;
    measured(1) = measured(3) = std::numeric_limits<double>::quiet_NaN();
    identifier.update(measured, u, h);
    const auto& regression = identifier.last_regression();
    const X error = regression.y - regression.regressor.transpose() * stacked;
    for (int i : {1, 3}) {
      worst = std::max(worst, std::abs(error(i)));
      largest = std::max(largest, std::abs(regression.y(i)));
    }
    u = std::sin(3.0 * t) + 0.5 * std::sin(7.0 * t);
    auto field = [&](double, const X& y) { return backstep::strict_feedback_vector_field(TwoMassChain{}, truth, y, u); };
    for (int s = 0; s < 4; ++s) x = backstep::test::rk4_step(field, t + s * h / 4, x, h / 4);
  }
  EXPECT_GT(largest, 1e-2) << "the regressions are excited";
  return worst / largest;
}

TEST(IdentifierOnUnmeasuredStates, RegressionsHoldOnExactDataToSecondOrderInThePeriod) {
  const double coarse = worst_equation_error(1e-3, 2.0), fine = worst_equation_error(1e-5, 2.0);
  EXPECT_LT(fine, 1e-9);
  EXPECT_GT(coarse / fine, 1e3) << "the error falls as h²: " << coarse << " vs " << fine;
}

TEST(IdentifierOnUnmeasuredStates, RecoversEveryParameterWithoutTheVelocities) {
  ChainParameters start = chain_truth();
  start.theta *= 1.3;
  start.b *= 0.8;
  ChainIdentifier identifier(TwoMassChain{}, chain_options(), start);
  const ChainParameters truth = chain_truth();
  using X = Eigen::Matrix<double, 4, 1>;
  X x = X::Zero();
  const double h = 1e-3;
  double u = 0.0;
  for (long k = 0; k <= 40000; ++k) {
    const double t = static_cast<double>(k) * h;
    identifier.update(x, u, h);  // the velocities' entries are not read
    u = std::sin(3.0 * t) + 0.5 * std::sin(7.0 * t) + 0.3 * std::sin(0.7 * t);
    auto field = [&](double, const X& y) { return backstep::strict_feedback_vector_field(TwoMassChain{}, truth, y, u); };
    for (int s = 0; s < 4; ++s) x = backstep::test::rk4_step(field, t + s * h / 4, x, h / 4);
  }
  ChainIdentifier::ParameterVector stacked;
  stacked << truth.theta, truth.b;
  EXPECT_LT(((identifier.estimate() - stacked).cwiseQuotient(stacked)).cwiseAbs().maxCoeff(), 1e-3)
      << identifier.estimate().transpose();
  EXPECT_TRUE(identifier.reconstructs_unmeasured_states());
}

TEST(IdentifierOnUnmeasuredStates, SamplesMarkedNotInformativeLeaveTheEstimatesAlone) {
  ChainParameters start = chain_truth();
  start.theta *= 1.3;
  ChainIdentifier identifier(TwoMassChain{}, chain_options(), start);
  using X = Eigen::Matrix<double, 4, 1>;
  const X x(0.1, 0.0, 0.2, 0.0);
  identifier.update(x, 1.0, 1e-3);
  for (int k = 0; k < 50; ++k) identifier.update(x * (1.0 + 0.01 * k), 1.0, 1e-3, false);
  EXPECT_EQ(identifier.estimate().head<4>(), start.theta);
  // After the last excluded sample, the filters' memory of it (6.64/λ = 332 ms here) is skipped too.
  for (int k = 0; k < 331; ++k) identifier.update(x, 1.0, 1e-3);
  EXPECT_EQ(identifier.estimate().head<4>(), start.theta);
  EXPECT_EQ(identifier.skipped_samples(), 50 + 331);
}

TEST(IdentifierOnUnmeasuredStates, RefusesAnUnmeasuredStateThatNoKnownIntegratorReaches) {
  ChainIdentifier::Options options = chain_options();
  options.measured = {false, true, true, true};
  EXPECT_THROW(ChainIdentifier(TwoMassChain{}, options, chain_truth()), std::invalid_argument);
  options.measured = {true, false, false, true};  // x2 follows step 1, whose b is unknown
  try {
    ChainIdentifier(TwoMassChain{}, options, chain_truth());
    FAIL() << "accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("state 3 is not measured"), std::string::npos) << e.what();
  }
}

// The chain with θ1 in units 1000 times smaller: θ1' = 1000 θ1, its regressor x0 / 1000.
struct RescaledChain : TwoMassChain {
  static constexpr double kScale = 1000.0;
  template <class S>
  std::array<S, p> phi(int i, const std::array<S, n>& x) const {
    std::array<S, p> out = TwoMassChain::phi(i, x);
    if (i == 1) out[0] = out[0] / kScale;
    return out;
  }
};

// Sensor noise on the regressor of b1 (x2, the second mass's position): plain least squares
// is biased towards zero, the bias-compensated estimate is not, and its σ is the scatter it has.
struct NoisyChainRun {
  ChainIdentifier::ParameterVector estimate, sd;
};
// `unit`: the factor by which the plant's θ1 is expressed (RescaledChain::kScale for it); the
// identifier's options and start are the chain's, in those units. `noise`: a factor on the
// sensors' σ (the noise added and the σ the identifier is told).
template <class Plant = TwoMassChain>
NoisyChainRun identify_noisy_chain(std::uint64_t seed, bool compensate, double unit = 1.0, double noise = 1.0) {
  using Identifier = backstep::ParameterIdentifier<Plant>;
  backstep::StrictFeedbackParameters<Plant> start, truth;
  truth.theta = chain_truth().theta;
  truth.b = chain_truth().b;
  truth.theta(0) *= unit;
  start.theta = 1.2 * truth.theta;
  start.b = 0.8 * truth.b;
  typename Identifier::Options options;
  const ChainIdentifier::Options chain = chain_options();
  options.filter_rate = 100.0;
  options.prior_sd = chain.prior_sd;
  options.drift_intensity = chain.drift_intensity;
  options.lower = chain.lower;
  options.upper = chain.upper;
  options.measured = chain.measured;
  for (auto* v : {&options.prior_sd, &options.lower, &options.upper}) (*v)(0) *= unit;
  const Eigen::Vector4d sigma = noise * Eigen::Vector4d(1e-3, 0.0, 0.15, 0.0);
  options.equation_sd.setConstant(1.0);
  if (compensate) options.sensor_sd = sigma;
  Identifier identifier(Plant{}, options, start);
  using X = Eigen::Matrix<double, 4, 1>;
  X x = X::Zero();
  backstep::sim::PortableNormal normal(seed);
  const double h = 2e-3;
  double u = 0.0;
  for (long k = 0; k <= 30000; ++k) {
    const double t = static_cast<double>(k) * h;
    X measured = x;
    for (int i = 0; i < 4; ++i) measured(i) += sigma(i) * normal();
    identifier.update(measured, u, h);
    u = std::sin(3.0 * t) + 0.5 * std::sin(7.0 * t) + 0.3 * std::sin(0.7 * t);
    auto field = [&](double, const X& y) { return backstep::strict_feedback_vector_field(Plant{}, truth, y, u); };
    for (int s = 0; s < 4; ++s) x = backstep::test::rk4_step(field, t + s * h / 4, x, h / 4);
  }
  return {identifier.estimate(), identifier.standard_deviation()};
}

TEST(BiasCompensation, RemovesTheNoiseBiasThatPlainLeastSquaresHas) {
  const int seeds = 16;
  const int b1 = 4;  // ϑ = [θ1..θ4, b1, b3]
  const double truth = chain_truth().b(0);
  double plain_sum = 0.0, plain_squares = 0.0, sum = 0.0, squares = 0.0, reported = 0.0;
  for (int seed = 1; seed <= seeds; ++seed) {
    const double plain = identify_noisy_chain(seed, false).estimate(b1);
    const NoisyChainRun compensated = identify_noisy_chain(seed, true);
    plain_sum += plain, plain_squares += plain * plain;
    sum += compensated.estimate(b1), squares += compensated.estimate(b1) * compensated.estimate(b1);
    reported += compensated.sd(b1);
  }
  const auto standard_error = [&](double total, double total_squares) {
    const double mean = total / seeds;
    return std::sqrt(std::max(0.0, total_squares / seeds - mean * mean) / (seeds - 1));
  };
  const double plain_mean = plain_sum / seeds, mean = sum / seeds;
  const double plain_se = standard_error(plain_sum, plain_squares), se = standard_error(sum, squares);
  std::printf("b1: plain %.5f ± %.5f, compensated %.5f ± %.5f (reported σ %.5f), truth %.5f\n", plain_mean, plain_se,
              mean, se, reported / seeds, truth);
  EXPECT_GT(std::abs(plain_mean - truth), 5.0 * plain_se) << "plain least squares is not biased here: " << plain_mean;
  EXPECT_LT(std::abs(mean - truth), 3.0 * se + 1e-3 * truth) << mean << " ± " << se << " vs " << truth;
  // The reported σ against the scatter over the seeds (√seeds · standard error).
  const double scatter = se * std::sqrt(static_cast<double>(seeds));
  EXPECT_GT(reported / seeds, 0.5 * scatter) << reported / seeds << " vs " << scatter;
  EXPECT_LT(reported / seeds, 2.0 * scatter) << reported / seeds << " vs " << scatter;
}

// The prior whitens the normal equations before their small directions are shrunk, so a
// parameter expressed in other units is estimated, with its σ, in those units and nothing else
// changes. (Shrinking along the eigenvectors of the raw information, as before 2026-12-24, mixed
// the units into which directions counted as uninformed.)
TEST(BiasCompensation, EstimatesDoNotDependOnTheParametersUnits) {
  for (std::uint64_t seed : {1, 2}) {
    const NoisyChainRun base = identify_noisy_chain(seed, true);
    const NoisyChainRun rescaled = identify_noisy_chain<RescaledChain>(seed, true, RescaledChain::kScale);
    ChainIdentifier::ParameterVector unit = ChainIdentifier::ParameterVector::Ones();
    unit(0) = RescaledChain::kScale;
    const ChainIdentifier::ParameterVector back = rescaled.estimate.cwiseQuotient(unit);
    EXPECT_LT(((back - base.estimate).cwiseQuotient(base.estimate)).cwiseAbs().maxCoeff(), 1e-9)
        << back.transpose() << "\n" << base.estimate.transpose();
    EXPECT_LT(((rescaled.sd.cwiseQuotient(unit) - base.sd).cwiseQuotient(base.sd)).cwiseAbs().maxCoeff(), 1e-7)
        << rescaled.sd.transpose() << "\n" << base.sd.transpose();
  }
}

// The chain with θ1 in both force equations: its regressor x0 enters step 3 too, so the normal
// equations no longer split into one block per step (the identifier must find the one group).
struct CoupledChain : TwoMassChain {
  template <class S>
  std::array<S, p> phi(int i, const std::array<S, n>& x) const {
    std::array<S, p> out = TwoMassChain::phi(i, x);
    if (i == 3) out[0] = 0.5 * x[0];
    return out;
  }
};

// Exact data through the compensated solve (sensor σ 1e-9 of the chain's, so that the noise
// terms vanish): the estimates converge to the truth whether the groups of ϑ split by step or
// not. After 60 s both are within 4e-3 (the prior's shrink and the filters' O(h²)); a solve that
// ignores one step's couplings (tried) is 20 % and 150 % off.
TEST(BiasCompensation, ConvergesOnExactDataWhetherOrNotTheStepsShareParameters) {
  ChainIdentifier::ParameterVector truth;
  truth << chain_truth().theta, chain_truth().b;
  const auto relative_error = [&](const NoisyChainRun& run) {
    return ((run.estimate - truth).cwiseQuotient(truth)).cwiseAbs().maxCoeff();
  };
  const NoisyChainRun split = identify_noisy_chain<TwoMassChain>(1, true, 1.0, 1e-9);
  const NoisyChainRun coupled = identify_noisy_chain<CoupledChain>(1, true, 1.0, 1e-9);
  EXPECT_LT(relative_error(split), 1e-2) << split.estimate.transpose();
  EXPECT_LT(relative_error(coupled), 1e-2) << coupled.estimate.transpose();
}

TEST(BiasCompensation, NeedsConstantParameters) {
  ChainIdentifier::Options options = chain_options();
  options.sensor_sd << 1e-3, 0.0, 1e-3, 0.0;
  options.drift_intensity.setConstant(1e-6);
  EXPECT_THROW(ChainIdentifier(TwoMassChain{}, options, chain_truth()), std::invalid_argument);
}

}  // namespace
