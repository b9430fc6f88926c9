// The EHSS closed loop under CVODE: the thesis' step and sine cases meet their tracking
// targets; on the matched plant V(t) - V(0) + Q(t) = 0 along the whole run.
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <string>

#include <gtest/gtest.h>

#include "backstep/ehss/fast_controller.hpp"
#include "backstep/scenarios/ehss_closed_loop.hpp"
#include "backstep/scenarios/ehss_simulation.hpp"
#include "backstep/sim/trace.hpp"
#include "ehss_estimate_checks.hpp"

namespace backstep::scenarios {
using namespace backstep::sim;
namespace {

struct SimulatedRun {
  EhssRunResult result;
  MemoryTrace trace;
};

SimulatedRun run(EhssCase reference_case, EhssPlantKind plant,
        ControllerPath controller = ControllerPath::closed_form, double duration_s = 0.0) {
  EhssScenario s = EhssScenario::defaults(reference_case);
  s.plant = plant;
  s.controller_path = controller;
  if (duration_s > 0.0) s.simulation.duration_s = duration_s;
  SimulatedRun r;
  r.result = run_ehss_simulation(s, r.trace);
  return r;
}

void expect_all_finite(const MemoryTrace& trace) {
  for (const auto& row : trace.rows())
    for (double value : row) ASSERT_TRUE(std::isfinite(value));
}

TEST(EhssSimulation, DefaultStepTracksWithin5e4AndSettlesBelow1e5) {
  const SimulatedRun r = run(EhssCase::step, EhssPlantKind::real);
  ASSERT_TRUE(r.result.outcome.completed) << r.result.outcome.failure;
  EXPECT_EQ(r.result.rows, 2001);
  expect_all_finite(r.trace);
  const std::size_t e = r.trace.column("e"), t = r.trace.column("t");
  double worst = 0.0;
  for (const auto& row : r.trace.rows()) worst = std::max(worst, std::abs(row[e]));
  EXPECT_LE(worst, 5e-4);
  EXPECT_DOUBLE_EQ(r.trace.rows().back()[t], 2.0);
  EXPECT_LE(std::abs(r.trace.rows().back()[e]), 1e-5);
  RecordProperty("max_abs_e", std::to_string(worst));
}

TEST(EhssSimulation, DefaultSineTracksWithin1e3RmsBelow1p5e4) {
  const SimulatedRun r = run(EhssCase::sine, EhssPlantKind::real);
  ASSERT_TRUE(r.result.outcome.completed) << r.result.outcome.failure;
  EXPECT_EQ(r.result.rows, 10001);
  expect_all_finite(r.trace);
  const std::size_t e = r.trace.column("e");
  double worst = 0.0, sum = 0.0;
  for (const auto& row : r.trace.rows()) {
    worst = std::max(worst, std::abs(row[e]));
    sum += row[e] * row[e];
  }
  EXPECT_LE(worst, 1e-3);
  EXPECT_LE(std::sqrt(sum / r.trace.rows().size()), 1.5e-4);
  EXPECT_LE(std::abs(r.trace.rows().back()[e]), 5e-5);
}

// V(t) - V(0) + Q(t) = 0 (the integrated Lyapunov identity), and Q against a trapezoidal
// integral of Σ c_i z_i² from the trace's own z columns.
void expect_lyapunov_balance(const SimulatedRun& r) {
  ASSERT_TRUE(r.result.outcome.completed) << r.result.outcome.failure;
  expect_all_finite(r.trace);
  const auto& rows = r.trace.rows();
  const std::size_t t = r.trace.column("t"), V = r.trace.column("V"), Q = r.trace.column("Q"),
                    z1 = r.trace.column("z1");
  const double V0 = rows.front()[V];
  ASSERT_GT(V0, 0.0);
  double worst = 0.0;
  for (const auto& row : rows) worst = std::max(worst, std::abs(row[V] - V0 + row[Q]));
  EXPECT_LE(worst, 1e-6 * V0);
  const double c[5] = {100, 100, 50, 50, 50};
  auto dissipation = [&](const std::vector<double>& row) {
    double sum = 0.0;
    for (int i = 0; i < 5; ++i) sum += c[i] * row[z1 + i] * row[z1 + i];
    return sum;
  };
  double trapezoid = 0.0;
  for (std::size_t k = 1; k < rows.size(); ++k)
    trapezoid += 0.5 * (rows[k][t] - rows[k - 1][t]) * (dissipation(rows[k]) + dissipation(rows[k - 1]));
  EXPECT_NEAR(trapezoid, rows.back()[Q], 0.05 * rows.back()[Q]);
  char text[32];
  std::snprintf(text, sizeof text, "%.3e", worst / V0);
  ::testing::Test::RecordProperty("max_abs_V_minus_V0_plus_Q_over_V0", text);
}

TEST(EhssSimulation, MatchedPlantStepKeepsTheLyapunovBalance) {
  expect_lyapunov_balance(run(EhssCase::step, EhssPlantKind::matched));
}

TEST(EhssSimulation, MatchedPlantSineKeepsTheLyapunovBalance) {
  expect_lyapunov_balance(run(EhssCase::sine, EhssPlantKind::matched));
}

TEST(EhssSimulation, DualNumberPathReproducesTheClosedFormRun) {
  // 50 ms of the step on both controller paths: the same law, so the same trajectory.
  const SimulatedRun fast = run(EhssCase::step, EhssPlantKind::real, ControllerPath::closed_form, 0.05);
  const SimulatedRun dual = run(EhssCase::step, EhssPlantKind::real, ControllerPath::dual_numbers, 0.05);
  ASSERT_TRUE(fast.result.outcome.completed && dual.result.outcome.completed);
  const std::size_t x = fast.trace.column("x_L");
  ASSERT_EQ(fast.trace.rows().size(), dual.trace.rows().size());
  const double scale = std::abs(fast.trace.rows().back()[x]);
  for (std::size_t k = 0; k < fast.trace.rows().size(); ++k)
    EXPECT_NEAR(fast.trace.rows()[k][x], dual.trace.rows()[k][x], 1e-6 * scale) << "row " << k;
}

TEST(EhssSimulation, RejectsABadScenarioBeforeWritingAnything) {
  EhssScenario s = EhssScenario::defaults(EhssCase::step);
  s.c[3] = 0.0;
  MemoryTrace trace;
  EXPECT_THROW(run_ehss_simulation(s, trace), std::invalid_argument);
  EXPECT_TRUE(trace.columns().empty());
  s = EhssScenario::defaults(EhssCase::step);
  s.simulation.output_step_s = 3.0;
  EXPECT_THROW(run_ehss_simulation(s, trace), std::invalid_argument);
}

TEST(EhssSimulation, TooFewStepsEndsAsAFailureThatNamesTheTime) {
  EhssScenario s = EhssScenario::defaults(EhssCase::step);
  s.simulation.cvode.max_steps_per_output = 20;
  MemoryTrace trace;
  const EhssRunResult r = run_ehss_simulation(s, trace);
  EXPECT_FALSE(r.outcome.completed);
  EXPECT_NE(r.outcome.failure.find("t = "), std::string::npos) << r.outcome.failure;
  EXPECT_EQ(static_cast<long>(trace.rows().size()), r.rows);
  EXPECT_LT(r.rows, 2001);
}

// ---- sampled data ----

// The idealized rig of the sampled-data studies: every state measured, no quantization.
EhssScenario sampled_step(double rate_hz, double gamma, double duration_s) {
  EhssScenario s = EhssScenario::defaults(EhssCase::step);
  s.gamma = gamma;
  s.simulation.duration_s = duration_s;
  s.sampling.sample_rate_hz = rate_hz;
  s.sampling.sensors = kEveryEhssSensor;
  s.sampling.position_resolution_m = 0.0;
  return s;
}

double max_abs_column(const MemoryTrace& trace, const std::string& name) {
  const std::size_t column = trace.column(name);
  double worst = 0.0;
  for (const auto& row : trace.rows()) worst = std::max(worst, std::abs(row[column]));
  return worst;
}

// As h → 0 the sampled loop (γ = 0, where the continuous design samples at all) converges to the
// continuous one: max |e| of the step's transient within 2 % at 100 kHz, the deviation
// proportional to h over 100, 50 and 20 kHz.
TEST(EhssSampledData, NonAdaptiveStepConvergesToTheContinuousRunAsTheRateGrows) {
  const double duration = 0.15;  // the transient's largest error is at t ≈ 0.07 s
  EhssScenario continuous = sampled_step(0.0, 0.0, duration);
  MemoryTrace reference_trace;
  const EhssRunResult reference = run_ehss_simulation(continuous, reference_trace);
  ASSERT_TRUE(reference.outcome.completed) << reference.outcome.failure;
  std::array<double, 3> deviation{};
  const std::array<double, 3> rates{100e3, 50e3, 20e3};
  for (std::size_t i = 0; i < rates.size(); ++i) {
    MemoryTrace trace;
    const EhssRunResult sampled = run_ehss_simulation(sampled_step(rates[i], 0.0, duration), trace);
    ASSERT_TRUE(sampled.outcome.completed) << sampled.outcome.failure;
    deviation[i] = std::abs(sampled.max_abs_error_m - reference.max_abs_error_m);
  }
  EXPECT_LE(deviation[0], 0.02 * reference.max_abs_error_m);
  EXPECT_GT(deviation[0], 0.0);
  const double ratio_50 = deviation[1] / deviation[0], ratio_20 = deviation[2] / deviation[0];
  EXPECT_GT(ratio_50, 1.5) << ratio_50;
  EXPECT_LT(ratio_50, 2.6) << ratio_50;
  EXPECT_GT(ratio_20, 3.5) << ratio_20;
  EXPECT_LT(ratio_20, 6.5) << ratio_20;
}

// The thesis design (γ = 1, normalized gains) does not survive sampling: the loop diverges and
// the run ends with that reason within a fraction of a second (docs/sampled-data.md).
TEST(EhssSampledData, ThesisDesignDivergesAtFiveKilohertzWithAClearReason) {
  MemoryTrace trace;
  const EhssRunResult r = run_ehss_simulation(sampled_step(5e3, 1.0, 2.0), trace);
  EXPECT_FALSE(r.outcome.completed);
  EXPECT_NE(r.outcome.failure.find("diverged"), std::string::npos) << r.outcome.failure;
  EXPECT_LT(r.outcome.last_output_time, 0.5);
}

TEST(EhssSampledData, DelayOfOneSampleShiftsTheAppliedCommandByOneSample) {
  EhssScenario s = sampled_step(5e3, 0.0, 0.05);
  s.sampling.delay_samples = 1;
  s.simulation.output_step_s = 1.0 / 5e3;  // one row per sample
  MemoryTrace trace;
  const EhssRunResult r = run_ehss_simulation(s, trace);
  ASSERT_TRUE(r.outcome.completed) << r.outcome.failure;
  const std::size_t u = trace.column("u"), computed = trace.column("u_computed");
  const auto& rows = trace.rows();
  ASSERT_EQ(rows.size(), 251u);
  EXPECT_EQ(rows[0][u], 0.0);
  int moving = 0;
  for (std::size_t k = 1; k < rows.size(); ++k) {
    EXPECT_EQ(rows[k][u], rows[k - 1][computed]) << "row " << k;
    moving += rows[k][computed] != rows[k - 1][computed];
  }
  EXPECT_GT(moving, 200);  // the command does change from sample to sample
}

TEST(EhssSampledData, SpoolCommandNeverExceedsItsLimit) {
  for (const double rate : {0.0, 5e3}) {
    EhssScenario s = sampled_step(rate, 0.0, 0.3);
    s.spool_command_limit_m = 1e-3;
    MemoryTrace trace;
    const EhssRunResult r = run_ehss_simulation(s, trace);
    ASSERT_TRUE(r.outcome.completed) << r.outcome.failure;
    EXPECT_LE(max_abs_column(trace, "u"), 1e-3) << "rate " << rate;
    EXPECT_GE(max_abs_column(trace, "u"), 1e-3) << "rate " << rate << ": the limit was never active";
    if (rate > 0.0) {
      EXPECT_GT(max_abs_column(trace, "u_computed"), 1e-3);
    }
  }
}

// The measured columns carry the documented noise: σ of (measured − true) within 10 % of the
// default model over 5000 samples, for every channel.
TEST(EhssSampledData, MeasuredColumnsHaveTheDocumentedNoise) {
  EhssScenario s = sampled_step(5e3, 0.0, 1.0);
  s.sampling.noise = true;
  s.sampling.seed = 11;
  s.simulation.output_step_s = 1.0 / 5e3;
  MemoryTrace trace;
  const EhssRunResult r = run_ehss_simulation(s, trace);
  ASSERT_TRUE(r.outcome.completed) << r.outcome.failure;
  const ehss::PhysicalState sigma = default_sensor_noise(s.controller_nominal);
  const std::array<const char*, 5> names{"x_L", "v_L", "P_L", "x_v", "v_v"};
  for (int i = 0; i < 5; ++i) {
    const std::size_t truth = trace.column(names[i]), measured = trace.column(std::string(names[i]) + "_meas");
    double sum = 0.0, sum_squares = 0.0;
    for (const auto& row : trace.rows()) {
      const double noise = row[measured] - row[truth];
      sum += noise;
      sum_squares += noise * noise;
    }
    const double count = static_cast<double>(trace.rows().size());
    const double sd = std::sqrt(sum_squares / count - (sum / count) * (sum / count));
    EXPECT_NEAR(sd / sigma(i), 1.0, 0.1) << names[i];
  }
}

TEST(EhssSampledData, SameSeedSameTraceOtherSeedOtherTrace) {
  auto trace_of = [](std::uint64_t seed) {
    EhssScenario s = sampled_step(5e3, 0.0, 0.05);
    s.sampling.noise = true;
    s.sampling.seed = seed;
    MemoryTrace trace;
    EXPECT_TRUE(run_ehss_simulation(s, trace).outcome.completed);
    return trace.rows();
  };
  EXPECT_EQ(trace_of(3), trace_of(3));
  EXPECT_NE(trace_of(3), trace_of(4));
}

// One sensor noisy, the others exact: the noisy channel carries the same noise, sample for
// sample, as in the run with every channel noisy (one generator, drawn for every channel).
TEST(EhssSampledData, NoiseOnOneSensorLeavesTheOthersExact) {
  const std::array<const char*, 5> names{"x_L", "v_L", "P_L", "x_v", "v_v"};
  auto noise_of = [&](const std::array<double, 5>& channels) {
    EhssScenario s = sampled_step(5e3, 0.0, 0.002);
    s.sampling.noise = true;
    s.sampling.seed = 5;
    s.sampling.noise_channel_scale = channels;
    s.simulation.output_step_s = 1.0 / 5e3;
    MemoryTrace trace;
    EXPECT_TRUE(run_ehss_simulation(s, trace).outcome.completed);
    // The first sample's measurement noise (before the loops can differ) per channel.
    const auto& row = trace.rows().front();
    std::array<double, 5> noise{};
    for (int i = 0; i < 5; ++i)
      noise[i] = row[trace.column(std::string(names[i]) + "_meas")] - row[trace.column(names[i])];
    return noise;
  };
  const std::array<double, 5> all = noise_of({1, 1, 1, 1, 1});
  const std::array<double, 5> pressure_only = noise_of({0, 0, 1, 0, 0});
  for (int i = 0; i < 5; ++i) {
    EXPECT_NE(all[i], 0.0) << names[i];
    if (i == 2)
      EXPECT_EQ(pressure_only[i], all[i]);
    else
      EXPECT_EQ(pressure_only[i], 0.0) << names[i];
  }
  const std::array<double, 5> halved = noise_of({0.5, 0.5, 0.5, 0.5, 0.5});
  for (int i = 0; i < 5; ++i) EXPECT_NEAR(halved[i], 0.5 * all[i], 1e-12 * std::abs(all[i])) << names[i];
}

TEST(EhssSampledData, RejectsNegativeOrNonFiniteNoiseChannelScales) {
  for (double bad : {-1.0, std::numeric_limits<double>::infinity(), std::numeric_limits<double>::quiet_NaN()}) {
    EhssScenario s = sampled_step(5e3, 0.0, 0.01);
    s.sampling.noise = true;
    s.sampling.noise_channel_scale[3] = bad;
    MemoryTrace trace;
    try {
      run_ehss_simulation(s, trace);
      ADD_FAILURE() << "accepted noise channel scale " << bad;
    } catch (const std::invalid_argument& error) {
      EXPECT_EQ(std::string(error.what()).rfind("sampling.noise_channel_scale: entry 4 ", 0), 0u) << error.what();
    }
    EXPECT_TRUE(trace.columns().empty());
  }
}

TEST(EhssSampledData, RejectsInconsistentSamplingSettings) {
  MemoryTrace trace;
  EhssScenario s = sampled_step(0.0, 0.0, 0.1);
  s.sampling.noise = true;  // noise needs sampling
  EXPECT_THROW(run_ehss_simulation(s, trace), std::invalid_argument);
  s = sampled_step(0.0, 0.0, 0.1);
  s.sampling.delay_samples = 1;
  EXPECT_THROW(run_ehss_simulation(s, trace), std::invalid_argument);
  s = sampled_step(5.0, 0.0, 0.1);  // a period longer than the run
  EXPECT_THROW(run_ehss_simulation(s, trace), std::invalid_argument);
  s = sampled_step(-1.0, 0.0, 0.1);
  EXPECT_THROW(run_ehss_simulation(s, trace), std::invalid_argument);
  EXPECT_TRUE(trace.columns().empty());
}

TEST(EhssSampledData, SampledPidCompletesAndFollowsTheStep) {
  EhssScenario s = sampled_step(5e3, 0.0, 2.0);
  s.controller_kind = EhssControllerKind::pid;
  s.sampling.noise = true;
  MemoryTrace trace;
  const EhssRunResult r = run_ehss_simulation(s, trace);
  ASSERT_TRUE(r.outcome.completed) << r.outcome.failure;
  EXPECT_LT(r.final_abs_error_m, 1e-3);
  EXPECT_NO_THROW(trace.column("x_L_meas"));
}

// ---- the robust design ----

// Every estimate of every row inside the robust design's box.
void expect_estimates_in_box(const MemoryTrace& trace, const EhssScenario& s) {
  const ehss::ControllerModel model(s.controller_nominal, ehss::Scaling{});
  const EhssGains gains = robust_design_gains(s.c, s.gamma, model.nominal_parameters(), s.robust);
  const std::array<const char*, 8> theta{"theta1_hat", "theta2_hat", "theta3_hat", "theta4_hat",
                                         "theta5_hat", "theta6_hat", "b2_hat", "b3_hat"};
  const std::array<const char*, 3> rho{"rho2_hat", "rho3_hat", "rho5_hat"};
  for (const auto& row : trace.rows()) {
    for (int j = 0; j < 8; ++j) {
      const double value = row[trace.column(theta[j])];
      ASSERT_GE(value, gains.bounds.theta_min(j)) << theta[j];
      ASSERT_LE(value, gains.bounds.theta_max(j)) << theta[j];
    }
    for (int k = 0; k < 3; ++k) {
      const double value = row[trace.column(rho[k])];
      ASSERT_GE(value, gains.bounds.rho_min(k)) << rho[k];
      ASSERT_LE(value, gains.bounds.rho_max(k)) << rho[k];
    }
  }
}

// Issue acceptance: the robust design at 5 kHz with the default noise completes both cases, its
// estimates inside their box all along, and meets the step's goal (max |e| ≤ 1 mm).
TEST(EhssRobustDesign, CompletesBothCasesAtFiveKilohertzWithNoiseInsideItsBox) {
  for (const EhssCase c : {EhssCase::step, EhssCase::sine}) {
    EhssScenario s = EhssScenario::defaults(c);
    s.design = EhssDesign::robust;
    s.sampling.sample_rate_hz = 5e3;
    s.sampling.noise = true;
    MemoryTrace trace;
    const EhssRunResult r = run_ehss_simulation(s, trace);
    ASSERT_TRUE(r.outcome.completed) << r.outcome.failure;
    expect_estimates_in_box(trace, s);
    EXPECT_LE(r.max_abs_error_m, c == EhssCase::step ? 1e-3 : 2e-3);
  }
}

// Continuous time: the projection keeps the estimates in the box too, and the tracking is that
// of a working adaptive loop.
TEST(EhssRobustDesign, ContinuousRunKeepsTheEstimatesInsideTheBox) {
  EhssScenario s = EhssScenario::defaults(EhssCase::step);
  s.design = EhssDesign::robust;
  s.simulation.duration_s = 0.5;
  MemoryTrace trace;
  const EhssRunResult r = run_ehss_simulation(s, trace);
  ASSERT_TRUE(r.outcome.completed) << r.outcome.failure;
  expect_estimates_in_box(trace, s);
  EXPECT_LE(r.max_abs_error_m, 1e-3);
}

// The robust (continuous) and modular (5 kHz, noise) designs run on their generated laws by
// default, and the dual path gives the same run: x_L of every row within 1e-9 m (the two laws
// agree to ~1e-13; the integrators' adaptive steps amplify that to ~4e-11 m here). Without
// the position sensor's quantization: a difference of 1e-13 can flip a 1 µm quantum, after
// which the two runs are different noisy runs (2e-6 m apart by 0.3 s).
TEST(EhssGeneratedLaws, RobustAndModularDesignsRunOnGeneratedCodeLikeTheDualPath) {
  EhssScenario robust = EhssScenario::defaults(EhssCase::step);
  robust.design = EhssDesign::robust;
  robust.simulation.duration_s = 0.3;
  EhssScenario modular = EhssScenario::defaults(EhssCase::sine);
  modular.design = EhssDesign::modular;
  modular.sampling.sample_rate_hz = 5000.0;
  modular.sampling.noise = true;
  modular.sampling.position_resolution_m = 0.0;
  modular.simulation.duration_s = 0.3;
  for (EhssScenario s : {robust, modular}) {
    MemoryTrace generated_trace, dual_trace;
    const EhssRunResult generated = run_ehss_simulation(s, generated_trace);
    s.controller_path = ControllerPath::dual_numbers;
    const EhssRunResult dual = run_ehss_simulation(s, dual_trace);
    ASSERT_TRUE(generated.outcome.completed) << generated.outcome.failure;
    ASSERT_TRUE(dual.outcome.completed) << dual.outcome.failure;
    EXPECT_TRUE(generated.generated_law);
    EXPECT_FALSE(dual.generated_law);
    ASSERT_EQ(generated_trace.rows().size(), dual_trace.rows().size());
    const std::size_t x = generated_trace.column("x_L");
    double worst = 0.0;
    for (std::size_t k = 0; k < generated_trace.rows().size(); ++k)
      worst = std::max(worst, std::abs(generated_trace.rows()[k][x] - dual_trace.rows()[k][x]));
    EXPECT_LE(worst, 1e-9) << (s.design == EhssDesign::robust ? "robust" : "modular");
    char text[32];
    std::snprintf(text, sizeof text, "%.3e", worst);
    RecordProperty(s.design == EhssDesign::robust ? "robust_worst_x_L_m" : "modular_worst_x_L_m", text);
  }
}

// ---- the modular design ----

// Every estimate of every row inside the modular design's box: [1/box, box] × its nominal value.
void expect_estimates_in_modular_box(const MemoryTrace& trace, const EhssScenario& s) {
  const ehss::ControllerModel model(s.controller_nominal, ehss::Scaling{});
  const auto nominal = model.nominal_parameters();
  const auto theta = nominal.extended_theta();
  const auto rho = nominal.rho();
  const std::array<const char*, 8> theta_names{"theta1_hat", "theta2_hat", "theta3_hat", "theta4_hat",
                                               "theta5_hat", "theta6_hat", "b2_hat", "b3_hat"};
  const std::array<const char*, 3> rho_names{"rho2_hat", "rho3_hat", "rho5_hat"};
  auto expect_inside = [&](double value, double centre, const char* name) {
    const double a = centre / s.modular.box, b = centre * s.modular.box;
    ASSERT_GE(value, std::min(a, b) * (1 - 1e-12)) << name;
    ASSERT_LE(value, std::max(a, b) * (1 + 1e-12)) << name;
  };
  double moved = 0.0;
  for (const auto& row : trace.rows()) {
    for (int j = 0; j < 8; ++j) {
      expect_inside(row[trace.column(theta_names[j])], theta(j), theta_names[j]);
      moved = std::max(moved, std::abs(row[trace.column(theta_names[j])] / theta(j) - 1.0));
    }
    for (int k = 0; k < 3; ++k) expect_inside(row[trace.column(rho_names[k])], rho(k), rho_names[k]);
  }
  EXPECT_GT(moved, 0.01) << "the estimates never moved: the identifier did nothing";
}

// The modular design on the rig as a drive has it: x_L (1 µm resolution), P_L and x_v.
EhssScenario modular_on_drive_sensors(EhssCase c, double rate_hz, bool noise) {
  EhssScenario s = EhssScenario::defaults(c);
  s.design = EhssDesign::modular;
  s.sampling.sample_rate_hz = rate_hz;
  s.sampling.noise = noise;
  s.sampling.seed = 1;
  return s;
}

// The idealized rig of issue 12's goals: every state measured, no quantization.
EhssScenario modular_scenario(EhssCase c, double rate_hz, bool noise) {
  EhssScenario s = modular_on_drive_sensors(c, rate_hz, noise);
  s.sampling.sensors = kEveryEhssSensor;
  s.sampling.position_resolution_m = 0.0;
  return s;
}

// Issue goals on the nominal rig ("*" model) at 5 kHz with the default noise: both cases
// complete with the estimates in their box, the step's max |e| ≤ 1 mm, and adaptation pays for
// itself on the sine: RMS e over [2, 10] s at most half that of the same design with γ = 0.
TEST(EhssModularDesign, MeetsTheGoalsAtFiveKilohertzWithNoise) {
  MemoryTrace step_trace;
  const EhssScenario step = modular_scenario(EhssCase::step, 5e3, true);
  const EhssRunResult step_result = run_ehss_simulation(step, step_trace);
  ASSERT_TRUE(step_result.outcome.completed) << step_result.outcome.failure;
  expect_estimates_in_modular_box(step_trace, step);
  EXPECT_LE(step_result.max_abs_error_m, 1e-3);

  MemoryTrace sine_trace;
  const EhssScenario sine = modular_scenario(EhssCase::sine, 5e3, true);
  const EhssRunResult adaptive = run_ehss_simulation(sine, sine_trace);
  ASSERT_TRUE(adaptive.outcome.completed) << adaptive.outcome.failure;
  expect_estimates_in_modular_box(sine_trace, sine);
  EhssScenario frozen = sine;
  frozen.gamma = 0.0;
  MemoryTrace frozen_trace;
  const EhssRunResult fixed = run_ehss_simulation(frozen, frozen_trace);
  ASSERT_TRUE(fixed.outcome.completed) << fixed.outcome.failure;
  EXPECT_LE(adaptive.rms_error_after_2s_m, 0.5 * fixed.rms_error_after_2s_m)
      << adaptive.rms_error_after_2s_m << " vs " << fixed.rms_error_after_2s_m;
}

TEST(EhssModularDesign, CompletesBothCasesAtOneKilohertzWithNoise) {
  for (const EhssCase c : {EhssCase::step, EhssCase::sine}) {
    MemoryTrace trace;
    const EhssScenario s = modular_scenario(c, 1e3, true);
    const EhssRunResult r = run_ehss_simulation(s, trace);
    ASSERT_TRUE(r.outcome.completed) << r.outcome.failure;
    expect_estimates_in_modular_box(trace, s);
  }
}

// The mode analysis of a sampled modular run: the law with the estimates of each moment held,
// and the largest sample period that keeps it stable, which must exceed the one it ran at.
TEST(EhssModularDesign, ModesOfTheSampledLawAllowTheSamplePeriodItRanAt) {
  EhssScenario s = modular_scenario(EhssCase::step, 5e3, false);
  s.simulation.duration_s = 0.3;
  s.modes_interval_s = 0.05;
  MemoryTrace trace;
  const EhssRunResult r = run_ehss_simulation(s, trace);
  ASSERT_TRUE(r.outcome.completed) << r.outcome.failure;
  ASSERT_EQ(r.modes.size(), 7u);
  for (const EhssModeSample& m : r.modes) {
    EXPECT_GT(m.sampled_max_stable_period_s, 2e-4) << "t = " << m.t;
    EXPECT_GT(m.fastest_rad_s, 0.0) << "t = " << m.t;
  }
}

TEST(EhssModularDesign, ContinuousRunIsRefusedNamingTheDesign) {
  EhssScenario s = EhssScenario::defaults(EhssCase::step);
  s.design = EhssDesign::modular;
  const auto problem = find_ehss_scenario_problem(s);
  ASSERT_TRUE(problem.has_value());
  EXPECT_EQ(problem->field, "controller.design");
  EXPECT_NE(problem->message.find("sample rate"), std::string::npos) << problem->message;
  s.sampling.sample_rate_hz = 5e3;
  EXPECT_FALSE(find_ehss_scenario_problem(s).has_value());
  s.modular.filter_rate_rad_s = -1.0;
  ASSERT_TRUE(find_ehss_scenario_problem(s).has_value());
  EXPECT_EQ(find_ehss_scenario_problem(s)->field, "controller.modular.filter_rate_rad_s");
}

// ---- the rig as a drive has it: sensors x_L, P_L, x_v ----

TEST(EhssDriveSensors, ThePressureSensorsResolutionQuantizesWhatTheControllerReads) {
  const double resolution_pa = 5e3;
  EhssScenario s = modular_on_drive_sensors(EhssCase::sine, 5e3, true);
  s.simulation.duration_s = 0.2;
  s.sampling.pressure_resolution_pa = resolution_pa;
  MemoryTrace trace;
  const EhssRunResult r = run_ehss_simulation(s, trace);
  ASSERT_TRUE(r.outcome.completed) << r.outcome.failure;
  const std::size_t measured = trace.column("P_L_meas");
  int distinct_levels = 0;
  double last = std::numeric_limits<double>::quiet_NaN();
  for (const auto& row : trace.rows()) {
    const double steps = row[measured] / resolution_pa;
    EXPECT_NEAR(steps, std::round(steps), 1e-6) << row[measured];  // on the ADC's grid
    if (row[measured] != last) ++distinct_levels, last = row[measured];
  }
  EXPECT_GT(distinct_levels, 2);  // the noise moves the reading across several counts
  // Without a resolution the readings are not on that grid.
  s.sampling.pressure_resolution_pa = 0.0;
  MemoryTrace exact;
  ASSERT_TRUE(run_ehss_simulation(s, exact).outcome.completed);
  int off_grid = 0;
  for (const auto& row : exact.rows()) {
    const double steps = row[measured] / resolution_pa;
    off_grid += std::abs(steps - std::round(steps)) > 1e-3 ? 1 : 0;
  }
  EXPECT_GT(off_grid, 10);
}

TEST(EhssDriveSensors, ModularStepMeetsItsGoalWithoutVelocitySensors) {
  MemoryTrace trace;
  const EhssScenario s = modular_on_drive_sensors(EhssCase::step, 5e3, true);
  const EhssRunResult r = run_ehss_simulation(s, trace);
  ASSERT_TRUE(r.outcome.completed) << r.outcome.failure;
  EXPECT_LE(r.max_abs_error_m, 5e-4);
  expect_estimates_in_modular_box(trace, s);
  EXPECT_THROW(trace.column("v_L_meas"), std::exception) << "v_L has no sensor";
  EXPECT_NO_THROW(trace.column("P_L_meas"));
  EXPECT_GT(max_abs_column(trace, "b3_sd"), 0.0);
  ASSERT_EQ(r.estimates.size(), 9u);
  for (const EhssEstimateSummary& e : r.estimates) {
    EXPECT_TRUE(std::isfinite(e.value) && std::isfinite(e.sd) && e.sd > 0.0) << e.name;
    EXPECT_TRUE(std::isfinite(e.truth)) << e.name;
  }
}

TEST(EhssDriveSensors, ModularDesignCompletesBothCasesAtTwoKilohertz) {
  for (const EhssCase c : {EhssCase::step, EhssCase::sine}) {
    MemoryTrace trace;
    const EhssRunResult r = run_ehss_simulation(modular_on_drive_sensors(c, 2e3, true), trace);
    ASSERT_TRUE(r.outcome.completed) << r.outcome.failure;
  }
}

TEST(EhssDriveSensors, OracleHoldsTheRigsTrueParameters) {
  EhssScenario s = modular_on_drive_sensors(EhssCase::step, 5e3, true);
  s.estimates = EhssEstimates::truth;
  s.simulation.duration_s = 0.5;
  MemoryTrace trace;
  const EhssRunResult r = run_ehss_simulation(s, trace);
  ASSERT_TRUE(r.outcome.completed) << r.outcome.failure;
  ASSERT_EQ(r.estimates.size(), 9u);
  for (const EhssEstimateSummary& e : r.estimates) {
    EXPECT_EQ(e.value, e.truth) << e.name;
    EXPECT_EQ(e.sd, 0.0) << e.name;
  }
  s.design = EhssDesign::robust;
  ASSERT_TRUE(find_ehss_scenario_problem(s).has_value());
  EXPECT_EQ(find_ehss_scenario_problem(s)->field, "controller.estimates");
}

TEST(EhssDriveSensors, SensorSetsTheDesignCannotRunOnAreRefusedNamingTheField) {
  EhssScenario s = modular_on_drive_sensors(EhssCase::step, 5e3, true);
  s.sampling.sensors = {true, false, false, true, false};  // no P_L
  ASSERT_TRUE(find_ehss_scenario_problem(s).has_value());
  EXPECT_EQ(find_ehss_scenario_problem(s)->field, "sampling.sensors");
  s.sampling.sensors = {false, true, true, true, true};  // no position
  s.design = EhssDesign::robust;
  ASSERT_TRUE(find_ehss_scenario_problem(s).has_value());
  EXPECT_EQ(find_ehss_scenario_problem(s)->field, "sampling.sensors");
  s.sampling.sensors = {true, false, true, false, false};  // the robust design's filter estimates x_v
  EXPECT_FALSE(find_ehss_scenario_problem(s).has_value());
}

// A spool that reaches its stroke limit: the identifier learns nothing from the saturated
// samples, the command is held within the stroke, and the run completes where PID does.
EhssRunResult with_stroke(EhssScenario s, double stroke_m) {
  s.spool_stroke_limit_m = stroke_m;
  MemoryTrace trace;
  return run_ehss_simulation(s, trace);
}

TEST(EhssSaturation, ModularDesignCompletesTheStepOnAOneMillimetreStrokeAndSettles) {
  const EhssRunResult modular = with_stroke(modular_on_drive_sensors(EhssCase::step, 5e3, true), 1e-3);
  ASSERT_TRUE(modular.outcome.completed) << modular.outcome.failure;
  for (const EhssEstimateSummary& e : modular.estimates) EXPECT_FALSE(e.at_bound) << e.name;
  EXPECT_LE(modular.final_abs_error_m, 1e-4);
  EhssScenario pid = modular_on_drive_sensors(EhssCase::step, 5e3, true);
  pid.controller_kind = EhssControllerKind::pid;
  const EhssRunResult baseline = with_stroke(pid, 1e-3);
  ASSERT_TRUE(baseline.outcome.completed) << baseline.outcome.failure;
  EXPECT_LE(modular.max_abs_error_m, baseline.max_abs_error_m);
}

// A stroke far too short for the step: the run stops, and says the actuator is at its limit
// rather than that the loop diverged.
TEST(EhssSaturation, AnActuatorAtItsLimitIsToldFromADivergingLoop) {
  EhssScenario s = modular_on_drive_sensors(EhssCase::step, 5e3, true);
  s.spool_stroke_limit_m = 3e-4;
  MemoryTrace trace;
  const EhssRunResult r = run_ehss_simulation(s, trace);
  ASSERT_FALSE(r.outcome.completed);
  EXPECT_EQ(r.outcome.failure.rfind("saturated:", 0), 0u) << r.outcome.failure;
  EXPECT_NE(r.outcome.failure.find("cannot follow the reference"), std::string::npos) << r.outcome.failure;
}

TEST(EhssSaturation, ModularDesignCompletesTheSineOnAThirdOfAMillimetreStroke) {
  const EhssRunResult modular = with_stroke(modular_on_drive_sensors(EhssCase::sine, 5e3, true), 3e-4);
  ASSERT_TRUE(modular.outcome.completed) << modular.outcome.failure;
  for (const EhssEstimateSummary& e : modular.estimates) EXPECT_FALSE(e.at_bound) << e.name;
  EhssScenario pid = modular_on_drive_sensors(EhssCase::sine, 5e3, true);
  pid.controller_kind = EhssControllerKind::pid;
  const EhssRunResult baseline = with_stroke(pid, 3e-4);
  ASSERT_TRUE(baseline.outcome.completed) << baseline.outcome.failure;
  EXPECT_LE(modular.max_abs_error_m, baseline.max_abs_error_m);
}

// ---- identification needs the load's inertia excited ----

// The thesis' sine (0.1 m at 1 rad/s) asks for 0.1 m/s² of the load: its pressure is buried in
// the loop's response to the sensor noise, and b̂2 ends 20 % high. A sine of 5 mm at 40 rad/s
// (8 m/s²) makes the mass show: b̂2 lands within 3σ of the truth with a σ of 1 % (the prior's is
// 30 %).
TEST(EhssIdentification, AFasterSineIdentifiesTheLoadsMass) {
  EhssScenario s = modular_on_drive_sensors(EhssCase::sine, 5e3, true);
  s.plant = EhssPlantKind::matched;
  s.sine_amplitude_m = 0.005;
  s.sine_frequency_rad_s = 40.0;
  MemoryTrace trace;
  const EhssRunResult r = run_ehss_simulation(s, trace);
  ASSERT_TRUE(r.outcome.completed) << r.outcome.failure;
  const std::size_t t = trace.column("t"), y_r = trace.column("y_r");
  for (const auto& row : trace.rows()) ASSERT_NEAR(row[y_r], 0.005 * std::sin(40.0 * row[t]), 1e-12) << row[t];
  EXPECT_LE(r.max_abs_error_m, 2e-3);
  test::expect_identified_within_3_sigma(r.estimates, "b2");
  const EhssEstimateSummary* b2 = test::find_estimate(r.estimates, "b2");
  ASSERT_NE(b2, nullptr);
  EXPECT_LE(b2->sd, 0.03 * b2->truth);
}

// The trace of a run with a separate identifier reading holds that reading (x_L_meas2, ...):
// a reading of the same state as *_meas, with noise of its own; a shared run has no such column.
TEST(EhssIdentification, TheTraceHoldsTheIdentifiersOwnReading) {
  EhssScenario s = modular_on_drive_sensors(EhssCase::sine, 5e3, true);
  s.simulation.duration_s = 0.2;
  s.simulation.output_step_s = 2e-4;
  MemoryTrace shared;
  ASSERT_TRUE(run_ehss_simulation(s, shared).outcome.completed);
  EXPECT_THROW(shared.column("P_L_meas2"), std::exception);
  s.modular.identifier_reading = EhssIdentifierReading::separate;
  MemoryTrace separate;
  ASSERT_TRUE(run_ehss_simulation(s, separate).outcome.completed);
  EXPECT_THROW(separate.column("v_L_meas2"), std::exception) << "v_L has no sensor";
  const std::size_t p = separate.column("P_L"), first = separate.column("P_L_meas"),
                    second = separate.column("P_L_meas2");
  const double sigma_pa = 1e-3 * s.controller_nominal.supply_pressure_pa;  // the default noise (docs/cli.md)
  double sum_squares = 0.0;
  std::size_t rows = 0, differing = 0;
  for (const auto& row : separate.rows()) {
    if (row[separate.column("t")] == 0.0) continue;
    sum_squares += (row[second] - row[p]) * (row[second] - row[p]);
    differing += row[second] != row[first] ? 1 : 0;
    ++rows;
  }
  EXPECT_EQ(differing, rows);
  EXPECT_NEAR(std::sqrt(sum_squares / static_cast<double>(rows)) / sigma_pa, 1.0, 0.15);
}

// On the thesis' sine the loop moves the true pressure in answer to the sensor's noise, and an
// identifier that regresses on the reading the law answered finds that motion correlated with
// its regressor's errors: on these seeds b̂2 slides to about half the truth with a σ that does
// not cover it. With a second conversion of each sensor for the identifier (noise of its own)
// the same seeds land within 3σ (docs/identification.md, "Excitation").
TEST(EhssIdentification, ASecondReadingForTheIdentifierMakesTheThesisSinesB2Honest) {
  for (const std::uint64_t seed : {25u, 47u}) {
    EhssScenario s = modular_on_drive_sensors(EhssCase::sine, 5e3, true);
    s.plant = EhssPlantKind::matched;
    s.sampling.seed = seed;
    s.simulation.duration_s = 10.0;
    auto b2_error_in_sigmas = [&](EhssIdentifierReading reading) {
      s.modular.identifier_reading = reading;
      MemoryTrace trace;
      const EhssRunResult r = run_ehss_simulation(s, trace);
      EXPECT_TRUE(r.outcome.completed) << r.outcome.failure;
      const EhssEstimateSummary* b2 = test::find_estimate(r.estimates, "b2");
      if (b2 == nullptr) {
        ADD_FAILURE() << "no b2 estimate";
        return 0.0;
      }
      return (b2->value - b2->truth) / b2->sd;
    };
    const double shared = b2_error_in_sigmas(EhssIdentifierReading::shared);
    const double separate = b2_error_in_sigmas(EhssIdentifierReading::separate);
    EXPECT_LT(shared, -3.0) << "seed " << seed << ": the shared reading's b2 was expected low";
    EXPECT_LE(std::abs(separate), 3.0) << "seed " << seed;
  }
}

}  // namespace
}  // namespace backstep::scenarios
