// The sampled-data closed loop against a plant whose discrete-time solution is known: a double
// integrator under a linear state feedback sampled with a zero-order hold. Also the measurement
// model (seeded noise, quantization), the computation delay and the command limit.
#include "backstep/sim/command_hold.hpp"
#include "backstep/sim/sampled_loop.hpp"

#include "backstep/examples/thesis_example_266.hpp"
#include "backstep/reference.hpp"
#include "backstep/sim/closed_loop.hpp"
#include "backstep/sim/sampled_controller.hpp"
#include "backstep/sim/simulate.hpp"
#include "backstep/strict_feedback.hpp"
#include "backstep/tuning_controller.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

namespace {

using backstep::sim::ArkodeMethod;
using backstep::sim::PieceIntegrator;
using backstep::sim::MeasurementModel;
using backstep::sim::SampledDataOptions;
using backstep::sim::SimulationOptions;
using backstep::sim::make_sampled_loop;

using Vector2 = Eigen::Matrix<double, 2, 1>;
using Matrix2 = Eigen::Matrix2d;

// ẋ1 = x2, ẋ2 = u.
struct DoubleIntegrator {
  Vector2 operator()(const Vector2& x, double u) const { return Vector2(x(1), u); }
};

// u_k = -k1 x1 - k2 x2 on the measured state; records what it computed.
struct LinearFeedback {
  double k1 = 4.0, k2 = 3.0;
  std::vector<double> times, commands;
  std::vector<Vector2> measured;
  double sample(double t, const Vector2& x) {
    const double u = -k1 * x(0) - k2 * x(1);
    times.push_back(t);
    commands.push_back(u);
    measured.push_back(x);
    return u;
  }
};

struct Row {
  double t;
  Vector2 x;
  double applied, computed;
  Vector2 measured;
};

SimulationOptions tight_options(double duration, double output_step) {
  SimulationOptions options;
  options.duration_s = duration;
  options.output_step_s = output_step;
  options.cvode.relative_tolerance = 1e-12;
  options.cvode.absolute_tolerance = 1e-14;
  return options;
}

template <class Loop>
std::vector<Row> run_loop(Loop& loop, const Vector2& x0, const SimulationOptions& options) {
  std::vector<Row> rows;
  const auto outcome = loop.run(x0, options, [&](const auto& s, const auto&) {
    rows.push_back({s.t, s.x, s.applied_command, s.computed_command, s.measured});
  });
  EXPECT_TRUE(outcome.completed) << outcome.failure;
  return rows;
}

// Exact ZOH discretization of the double integrator: x+ = A x + B u.
Matrix2 zoh_a(double h) { return (Matrix2() << 1.0, h, 0.0, 1.0).finished(); }
Vector2 zoh_b(double h) { return Vector2(0.5 * h * h, h); }

// Every integrator of the pieces: ARKODE's explicit and implicit Runge–Kutta methods, CVODE.
struct Pieces {
  const char* name;
  PieceIntegrator integrator;
  ArkodeMethod method;
};
class EveryPieceIntegrator : public ::testing::TestWithParam<Pieces> {
 protected:
  SampledDataOptions sampling(double h) const {
    SampledDataOptions options;
    options.sample_period_s = h;
    options.integrator = GetParam().integrator;
    options.arkode_method = GetParam().method;
    return options;
  }
};
INSTANTIATE_TEST_SUITE_P(
    SampledDataLoop, EveryPieceIntegrator,
    ::testing::Values(Pieces{"ArkodeExplicit", PieceIntegrator::arkode, ArkodeMethod::explicit_runge_kutta},
                      Pieces{"ArkodeImplicit", PieceIntegrator::arkode, ArkodeMethod::implicit_runge_kutta},
                      Pieces{"Cvode", PieceIntegrator::cvode, ArkodeMethod::explicit_runge_kutta}),
    [](const ::testing::TestParamInfo<Pieces>& info) { return std::string(info.param.name); });

TEST_P(EveryPieceIntegrator, DoubleIntegratorMatchesTheExactZeroOrderHoldDiscretization) {
  const double h = 0.05;
  const SampledDataOptions sampling = this->sampling(h);
  auto loop = make_sampled_loop(LinearFeedback{}, DoubleIntegrator{}, MeasurementModel<2>(), sampling);
  const Vector2 x0(1.0, -0.5);
  const std::vector<Row> rows = run_loop(loop, x0, tight_options(2.0, h));
  ASSERT_EQ(rows.size(), 41u);
  Vector2 x = x0;
  for (std::size_t k = 0; k < rows.size(); ++k) {
    EXPECT_NEAR(rows[k].t, static_cast<double>(k) * h, 1e-12);
    EXPECT_LE((rows[k].x - x).lpNorm<Eigen::Infinity>(), 1e-9) << "sample " << k;
    const double u = -4.0 * x(0) - 3.0 * x(1);
    EXPECT_NEAR(rows[k].applied, u, 1e-9);
    x = zoh_a(h) * x + zoh_b(h) * u;
  }
}

TEST_P(EveryPieceIntegrator, OutputsBetweenSamplesFollowTheHeldCommand) {
  const double h = 0.1;
  const SampledDataOptions sampling = this->sampling(h);
  auto loop = make_sampled_loop(LinearFeedback{}, DoubleIntegrator{}, MeasurementModel<2>(), sampling);
  const Vector2 x0(1.0, 0.0);
  const std::vector<Row> rows = run_loop(loop, x0, tight_options(1.0, 0.025));
  ASSERT_EQ(rows.size(), 41u);
  Vector2 x_sample = x0;
  double u = 0.0;
  for (std::size_t j = 0; j < rows.size(); ++j) {
    const double t = rows[j].t;
    const long k = std::lround(std::floor(t / h + 1e-9));
    const double tau = t - static_cast<double>(k) * h;
    if (j % 4 == 0) {  // a sample time: the new command is applied from here
      if (j > 0) x_sample = zoh_a(h) * x_sample + zoh_b(h) * u;
      u = -4.0 * x_sample(0) - 3.0 * x_sample(1);
    }
    const Vector2 expected = zoh_a(tau) * x_sample + zoh_b(tau) * u;
    EXPECT_LE((rows[j].x - expected).lpNorm<Eigen::Infinity>(), 1e-9) << "t = " << t;
    EXPECT_NEAR(rows[j].applied, u, 1e-9) << "t = " << t;
  }
}

TEST(SampledDataLoop, DelayOfOneSampleAppliesEachCommandOneSampleLate) {
  const double h = 0.05;
  SampledDataOptions sampling;
  sampling.sample_period_s = h;
  sampling.delay_samples = 1;
  sampling.initial_command = 0.25;
  auto loop = make_sampled_loop(LinearFeedback{}, DoubleIntegrator{}, MeasurementModel<2>(), sampling);
  const Vector2 x0(1.0, 0.0);
  const std::vector<Row> rows = run_loop(loop, x0, tight_options(1.0, h));
  ASSERT_EQ(rows.size(), 21u);
  EXPECT_EQ(rows[0].applied, 0.25);
  Vector2 x = x0;
  double previous = 0.25;
  for (std::size_t k = 0; k < rows.size(); ++k) {
    if (k > 0) {
      EXPECT_EQ(rows[k].applied, rows[k - 1].computed) << "sample " << k;
    }
    EXPECT_LE((rows[k].x - x).lpNorm<Eigen::Infinity>(), 1e-9) << "sample " << k;
    const double computed = -4.0 * x(0) - 3.0 * x(1);
    x = zoh_a(h) * x + zoh_b(h) * previous;  // the delayed command acts over [t_k, t_k+1)
    previous = computed;
  }
}

// LinearFeedback that also takes a second reading of the sensors, and records it.
struct TwoReadingFeedback : LinearFeedback {
  std::vector<Vector2> second;
  using LinearFeedback::sample;
  double sample(double t, const Vector2& x, const Vector2& second_reading) {
    second.push_back(second_reading);
    return LinearFeedback::sample(t, x);
  }
};

TEST(SampledDataLoop, ASecondReadingIsIndependentAndLeavesTheFirstAsItWas) {
  SampledDataOptions sampling;
  sampling.sample_period_s = 0.01;
  MeasurementModel<2>::Options noise;
  noise.noise_sd = Vector2(1e-3, 1e-2);
  noise.seed = 7;
  auto run = [&](bool second_reading) {
    sampling.second_reading = second_reading;
    auto loop = make_sampled_loop(TwoReadingFeedback{}, DoubleIntegrator{}, MeasurementModel<2>(noise), sampling);
    run_loop(loop, Vector2(1.0, 0.0), tight_options(2.0, 0.01));
    return loop.controller();
  };
  const TwoReadingFeedback one = run(false), two = run(true);
  EXPECT_TRUE(one.second.empty());  // without the option the loop calls sample(t, reading)
  ASSERT_EQ(two.second.size(), two.measured.size());
  ASSERT_EQ(one.measured.size(), two.measured.size());
  // The law's reading, and so the run, is the one a single reading gives.
  for (std::size_t k = 0; k < one.measured.size(); ++k) EXPECT_EQ(one.measured[k], two.measured[k]) << "sample " << k;
  // The second reading is of the same state with noise of its own: never equal to the first,
  // and the two readings' difference has √2 times the sensor's σ.
  Vector2 sum_squares = Vector2::Zero();
  for (std::size_t k = 0; k < two.second.size(); ++k) {
    EXPECT_NE(two.second[k], two.measured[k]) << "sample " << k;
    sum_squares += (two.second[k] - two.measured[k]).cwiseAbs2();
  }
  const double samples = static_cast<double>(two.second.size());
  for (int i = 0; i < 2; ++i)
    EXPECT_NEAR(std::sqrt(sum_squares(i) / samples / 2.0) / noise.noise_sd(i), 1.0, 0.25) << "channel " << i;
}

TEST(SampledDataLoop, ASecondReadingNeedsAControllerThatTakesIt) {
  SampledDataOptions sampling;
  sampling.sample_period_s = 0.01;
  sampling.second_reading = true;
  try {
    auto loop = make_sampled_loop(LinearFeedback{}, DoubleIntegrator{}, MeasurementModel<2>(), sampling);
    FAIL() << "a controller without sample(t, reading, second_reading) was accepted";
  } catch (const std::invalid_argument& error) {
    EXPECT_NE(std::string(error.what()).find("second_reading"), std::string::npos) << error.what();
  }
}

TEST(SampledDataLoop, CommandLimitIsNeverExceeded) {
  SampledDataOptions sampling;
  sampling.sample_period_s = 0.01;
  sampling.command_limit = 0.5;
  auto loop = make_sampled_loop(LinearFeedback{}, DoubleIntegrator{}, MeasurementModel<2>(), sampling);
  const std::vector<Row> rows = run_loop(loop, Vector2(3.0, 0.0), tight_options(2.0, 0.01));
  bool saturated = false;
  for (const Row& row : rows) {
    EXPECT_LE(std::abs(row.applied), 0.5);
    saturated = saturated || (std::abs(row.computed) > 0.5 && std::abs(row.applied) == 0.5);
  }
  EXPECT_TRUE(saturated);  // the limit was active
}

TEST(SampledDataLoop, DivergenceEndsTheRunWithTheStateLimitAsReason) {
  SampledDataOptions sampling;
  sampling.sample_period_s = 1.0;  // far too slow for these gains: the loop is unstable
  auto loop = make_sampled_loop(LinearFeedback{}, DoubleIntegrator{}, MeasurementModel<2>(), sampling,
                                Vector2(100.0, 100.0));
  std::size_t rows = 0;
  const auto outcome = loop.run(Vector2(1.0, 0.0), tight_options(100.0, 1.0),
                                [&](const auto&, const auto&) { ++rows; });
  EXPECT_FALSE(outcome.completed);
  EXPECT_NE(outcome.failure.find("diverged"), std::string::npos) << outcome.failure;
  EXPECT_NE(outcome.failure.find("t = "), std::string::npos) << outcome.failure;
  EXPECT_LT(rows, 100u);
  EXPECT_EQ(outcome.failure.rfind("diverged: x", 0), 0u) << outcome.failure;  // unnamed: x1..xn

  // The states named by the caller: the message uses the names, the generic loop knows none.
  sampling.state_names = {"the position", "the velocity"};
  auto named = make_sampled_loop(LinearFeedback{}, DoubleIntegrator{}, MeasurementModel<2>(), sampling,
                                 Vector2(100.0, 100.0));
  const auto named_outcome = named.run(Vector2(1.0, 0.0), tight_options(100.0, 1.0), [](const auto&, const auto&) {});
  EXPECT_TRUE(named_outcome.failure.rfind("diverged: the position reached", 0) == 0 ||
              named_outcome.failure.rfind("diverged: the velocity reached", 0) == 0)
      << named_outcome.failure;
  sampling.state_names = {"one name for two states"};
  EXPECT_THROW(make_sampled_loop(LinearFeedback{}, DoubleIntegrator{}, MeasurementModel<2>(), sampling),
               std::invalid_argument);
}

// Q = ∫ rate dt by the trapezoidal rule per sample interval: for a rate that does not depend on
// the controller's held state (x1²), it must agree with a fine quadrature of the trajectory.
struct FeedbackWithRate : LinearFeedback {
  double dissipation_rate(double /*t*/, const Vector2& x) const { return x(0) * x(0); }
};

TEST(SampledDataLoop, DissipationIntegralIsTheIntegralOfTheControllersRate) {
  SampledDataOptions sampling;
  sampling.sample_period_s = 0.01;
  auto loop = make_sampled_loop(FeedbackWithRate{}, DoubleIntegrator{}, MeasurementModel<2>(), sampling);
  std::vector<double> t, x1, q;
  const auto outcome = loop.run(Vector2(1.0, 0.0), tight_options(2.0, 0.0005), [&](const auto& s, const auto&) {
    t.push_back(s.t);
    x1.push_back(s.x(0));
    q.push_back(s.dissipation_integral);
  });
  ASSERT_TRUE(outcome.completed) << outcome.failure;
  double fine = 0.0;
  EXPECT_EQ(q.front(), 0.0);
  for (std::size_t i = 1; i < t.size(); ++i) {
    fine += 0.5 * (t[i] - t[i - 1]) * (x1[i] * x1[i] + x1[i - 1] * x1[i - 1]);
    EXPECT_GE(q[i], q[i - 1]);
  }
  EXPECT_NEAR(q.back(), fine, 2e-4 * fine);
}

TEST(SampledDataLoop, InvalidOptionsAreRefusedByName) {
  SampledDataOptions sampling;
  EXPECT_THROW(sampling.validate(), std::invalid_argument);  // no period
  sampling.sample_period_s = 0.1;
  sampling.delay_samples = -1;
  EXPECT_THROW(sampling.validate(), std::invalid_argument);
  sampling.delay_samples = 0;
  sampling.command_limit = 0.0;
  EXPECT_THROW(sampling.validate(), std::invalid_argument);
  sampling.command_limit = 1.0;
  sampling.initial_command = 2.0;
  EXPECT_THROW(sampling.validate(), std::invalid_argument);
  sampling.initial_command = 0.0;
  sampling.arkode_order = 6;
  try {
    sampling.validate();
    ADD_FAILURE() << "ARKODE order 6 was accepted";
  } catch (const std::invalid_argument& error) {
    EXPECT_NE(std::string(error.what()).find("ARKODE order"), std::string::npos) << error.what();
  }
}

// The command computed at sample k reaches the plant at sample k + d, limited; the initial
// command before that; a non-finite command never reaches it.
TEST(CommandHold, AppliesEachCommandDSamplesLateWithinTheLimit) {
  backstep::sim::CommandHold hold(/*delay_samples=*/2, /*limit=*/1.0, /*initial_command=*/0.25);
  EXPECT_EQ(hold.applied(), 0.25);
  const double computed[] = {0.5, -3.0, 0.75, 0.1};
  const double applied_after_push[] = {0.25, 0.25, 0.5, -1.0};  // k - 2, limited to ±1
  for (int k = 0; k < 4; ++k) {
    hold.push(0.1 * k, computed[k]);
    EXPECT_EQ(hold.applied(), applied_after_push[k]) << "sample " << k;
  }
  try {
    hold.push(0.4, std::numeric_limits<double>::quiet_NaN());
    ADD_FAILURE() << "a NaN command was held";
  } catch (const std::runtime_error& error) {
    EXPECT_NE(std::string(error.what()).find("non-finite command at t = 0.4"), std::string::npos) << error.what();
  }
  EXPECT_EQ(hold.applied(), -1.0);  // unchanged by the refused command
  backstep::sim::CommandHold immediate(0, std::numeric_limits<double>::infinity(), 0.0);
  immediate.push(0.0, 42.0);
  EXPECT_EQ(immediate.applied(), 42.0);
  EXPECT_THROW(backstep::sim::CommandHold(-1, 1.0, 0.0), std::invalid_argument);
  EXPECT_THROW(backstep::sim::CommandHold(0, 0.0, 0.0), std::invalid_argument);
  EXPECT_THROW(backstep::sim::CommandHold(0, 1.0, 2.0), std::invalid_argument);
}

TEST(MeasurementModel, SameSeedSameNoiseOtherSeedOtherNoiseAndSigmaAsSpecified) {
  MeasurementModel<2>::Options options;
  options.noise_sd = Vector2(1e-6, 2.0);
  options.seed = 42;
  MeasurementModel<2> a(options), b(options);
  options.seed = 43;
  MeasurementModel<2> c(options);
  const Vector2 x(0.5, -1.0);
  const int samples = 20000;
  Vector2 sum = Vector2::Zero(), sum_squares = Vector2::Zero();
  bool differs = false;
  for (int i = 0; i < samples; ++i) {
    const Vector2 ma = a.measure(x), mb = b.measure(x), mc = c.measure(x);
    EXPECT_EQ(ma, mb);
    differs = differs || ma != mc;
    const Vector2 noise = ma - x;
    sum += noise;
    sum_squares += noise.cwiseAbs2();
  }
  EXPECT_TRUE(differs);
  for (int i = 0; i < 2; ++i) {
    const double mean = sum(i) / samples;
    const double sd = std::sqrt(sum_squares(i) / samples - mean * mean);
    EXPECT_NEAR(sd / options.noise_sd(i), 1.0, 0.03) << "channel " << i;
    EXPECT_LT(std::abs(mean), 4.0 * options.noise_sd(i) / std::sqrt(double(samples)));
  }
}

TEST(MeasurementModel, ASecondConversionHasTheSameSigmaAndNoiseOfItsOwn) {
  MeasurementModel<2>::Options options;
  options.noise_sd = Vector2(1e-6, 2.0);
  options.seed = 42;
  MeasurementModel<2> first(options);
  MeasurementModel<2> second = first.second_conversion();
  MeasurementModel<2> again = MeasurementModel<2>(options).second_conversion();
  EXPECT_NE(second.options().seed, options.seed);
  EXPECT_EQ(second.options().noise_sd, options.noise_sd);
  const Vector2 x(0.5, -1.0);
  const int samples = 20000;
  Vector2 sum_squares = Vector2::Zero(), cross = Vector2::Zero();
  for (int i = 0; i < samples; ++i) {
    const Vector2 a = first.measure(x) - x, b = second.measure(x) - x;
    EXPECT_EQ(again.measure(x) - x, b);  // reproducible from the first model's seed
    sum_squares += b.cwiseAbs2();
    cross += a.cwiseProduct(b);
  }
  for (int i = 0; i < 2; ++i) {
    const double variance = options.noise_sd(i) * options.noise_sd(i);
    EXPECT_NEAR(std::sqrt(sum_squares(i) / samples) / options.noise_sd(i), 1.0, 0.03) << "channel " << i;
    // Uncorrelated with the first reading: |r| within 4 standard errors of 0.
    EXPECT_LT(std::abs(cross(i) / samples / variance), 4.0 / std::sqrt(double(samples))) << "channel " << i;
  }
}

TEST(MeasurementModel, QuantizesToMultiplesOfTheResolution) {
  MeasurementModel<2>::Options options;
  options.quantum = Vector2(0.25, 0.0);
  MeasurementModel<2> m(options);
  const Vector2 measured = m.measure(Vector2(1.1, 1.1));
  EXPECT_EQ(measured(0), 1.0);
  EXPECT_EQ(measured(1), 1.1);  // no quantum: exact
  options.quantum(0) = -1.0;
  EXPECT_THROW(MeasurementModel<2>{options}, std::invalid_argument);
  options.quantum(0) = 0.0;
  options.noise_sd(1) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(MeasurementModel<2>{options}, std::invalid_argument);
}

// The portable generator's first deviates are fixed by the algorithm (mt19937_64 + Box–Muller),
// whatever the standard library: a seed means the same noise on every platform.
TEST(MeasurementModel, PortableNormalIsStandardNormalAndReproducible) {
  backstep::sim::PortableNormal first(7), second(7);
  double sum = 0.0, sum_squares = 0.0;
  const int samples = 100000;
  for (int i = 0; i < samples; ++i) {
    const double value = first();
    EXPECT_EQ(value, second());
    sum += value;
    sum_squares += value * value;
  }
  EXPECT_NEAR(sum / samples, 0.0, 0.015);
  EXPECT_NEAR(sum_squares / samples, 1.0, 0.015);
}

// The DSP's estimate update: forward Euler with the previous sample's rate, the command and the
// new rate computed with the updated estimates.
TEST(SampledTuningController, EstimatesAdvanceByForwardEulerBetweenSamples) {
  using Plant = backstep::examples::ThesisExample266;
  using Controller = backstep::TuningFunctionController<Plant, backstep::SineReference>;
  Controller::Gains gains;
  gains.c << 1.0, 1.0;
  gains.Gamma.setIdentity();
  const Controller controller(Plant{}, backstep::SineReference{1.0, 2.0, 0.0, 0.0}, gains);
  const double h = 1e-3;
  backstep::sim::SampledTuningController<Controller> dsp(controller, Controller::ThetaVector(0.5, 1.5),
                                                         Controller::RhoVector{}, h);
  const Vector2 x0(0.2, -0.1), x1(0.21, -0.12);
  const double u0 = dsp.sample(0.0, x0);
  const Controller::Output out0 = controller.evaluate(x0, Controller::ThetaVector(0.5, 1.5), Controller::RhoVector{}, 0.0);
  EXPECT_EQ(u0, out0.u);
  EXPECT_EQ(dsp.theta_hat(), Controller::ThetaVector(0.5, 1.5));  // not moved before its rate is known
  const double u1 = dsp.sample(h, x1);
  const Controller::ThetaVector expected = Controller::ThetaVector(0.5, 1.5) + h * out0.theta_hat_dot;
  EXPECT_EQ(dsp.theta_hat(), expected);
  EXPECT_EQ(u1, controller.evaluate(x1, expected, Controller::RhoVector{}, h).u);
  // Q's integrand at the true state with the held estimates.
  const Controller::Output at_true = controller.evaluate(x0, expected, Controller::RhoVector{}, h);
  EXPECT_DOUBLE_EQ(dsp.dissipation_rate(h, x0), at_true.z.squaredNorm());
  EXPECT_THROW(backstep::sim::SampledTuningController<Controller>(controller, Controller::ThetaVector::Zero(),
                                                                 Controller::RhoVector{}, 0.0),
               std::invalid_argument);
}

// Example (2.66) sampled converges to the continuous closed loop: the deviation of x1 over 20 s
// halves with h (the hold's O(h) error; its constant is large, 0.12 at 1 kHz, because the
// adaptation transient near t = 7 s amplifies any perturbation), the late tracking error stays
// close to the continuous loop's, and the estimates still converge to the truth.
using Example266 = backstep::examples::ThesisExample266;
using Example266Controller = backstep::TuningFunctionController<Example266, backstep::SineReference>;

Example266Controller example_266_controller() {
  Example266Controller::Gains gains;
  gains.c << 1.0, 1.0;
  gains.Gamma.setIdentity();
  return Example266Controller(Example266{}, backstep::SineReference{1.0, 2.0, 0.0, 0.0}, gains);
}
auto example_266_field() {
  backstep::StrictFeedbackParameters<Example266> truth;
  truth.theta << 1.0, 2.0;
  return [truth](const Vector2& x, double u) {
    return backstep::strict_feedback_vector_field(Example266{}, truth, x, u);
  };
}
SimulationOptions example_266_options() {
  SimulationOptions options = tight_options(20.0, 0.01);
  options.cvode.relative_tolerance = 1e-10;
  options.cvode.absolute_tolerance = 1e-12;
  return options;
}

struct Example266Run {
  std::vector<double> x1;  // on the 0.01 s grid
  Eigen::Vector2d theta_end;
};
Example266Run run_continuous_example_266() {
  const auto controller = example_266_controller();
  const backstep::sim::ClosedLoop loop(controller, example_266_field(), Example266Controller::ThetaVector::Ones(),
                                       Example266Controller::RhoVector{});
  Example266Run run;
  const auto y0 = loop.pack(Vector2::Zero(), Example266Controller::ThetaVector::Zero(), Example266Controller::RhoVector{});
  const auto outcome = backstep::sim::simulate(loop, y0, example_266_options(), [&](double, const auto& y) {
    run.x1.push_back(y(0));
    run.theta_end = loop.unpack(y).theta_hat;
  });
  EXPECT_TRUE(outcome.completed) << outcome.failure;
  return run;
}
Example266Run run_sampled_example_266(double h) {
  SampledDataOptions sampling;
  sampling.sample_period_s = h;
  auto loop = make_sampled_loop(backstep::sim::SampledTuningController<Example266Controller>(
                                    example_266_controller(), Example266Controller::ThetaVector::Zero(),
                                    Example266Controller::RhoVector{}, h),
                                example_266_field(), MeasurementModel<2>(), sampling);
  Example266Run run;
  const auto outcome = loop.run(Vector2::Zero(), example_266_options(), [&](const auto& s, const auto& dsp) {
    run.x1.push_back(s.x(0));
    run.theta_end = dsp.theta_hat();
    EXPECT_GE(s.dissipation_integral, 0.0);
  });
  EXPECT_TRUE(outcome.completed) << outcome.failure;
  return run;
}
double max_deviation(const std::vector<double>& a, const std::vector<double>& b) {
  EXPECT_EQ(a.size(), b.size());
  double worst = 0.0;
  for (std::size_t i = 0; i < std::min(a.size(), b.size()); ++i) worst = std::max(worst, std::abs(a[i] - b[i]));
  return worst;
}

TEST(SampledTuningController, ExampleTwoSixtySixConvergesToTheContinuousLoopAsHShrinks) {
  const Example266Run continuous = run_continuous_example_266();
  const Example266Run fine = run_sampled_example_266(1e-3);
  const Example266Run coarse = run_sampled_example_266(2e-3);
  const double fine_deviation = max_deviation(fine.x1, continuous.x1);
  const double coarse_deviation = max_deviation(coarse.x1, continuous.x1);
  auto late_error = [](const std::vector<double>& x1) {
    double worst = 0.0;
    for (std::size_t i = 1500; i < x1.size(); ++i)
      worst = std::max(worst, std::abs(x1[i] - std::sin(2.0 * 0.01 * static_cast<double>(i))));
    return worst;
  };
  EXPECT_LT(late_error(fine.x1), 1.25 * late_error(continuous.x1));
  EXPECT_GT(coarse_deviation / fine_deviation, 1.6) << coarse_deviation << " vs " << fine_deviation;
  EXPECT_LT(coarse_deviation / fine_deviation, 2.5) << coarse_deviation << " vs " << fine_deviation;
  EXPECT_NEAR(fine.theta_end(0), 1.0, 0.05);
  EXPECT_NEAR(fine.theta_end(1), 2.0, 0.05);
}

}  // namespace
