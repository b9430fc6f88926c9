// ehss_scenario_from_options: ehss_sim's defaults and rules as a library function (the Python
// package's simulate() uses it; python/tests compares both front ends).
#include <cfloat>
#include <cmath>
#include <limits>
#include <optional>
#include <string>
#include <utility>

#include <gtest/gtest.h>

#include "backstep/scenarios/ehss_options.hpp"
#include "backstep/scenarios/ehss_scenario_schema.hpp"

namespace {

using backstep::scenarios::EhssFieldInput;
using backstep::scenarios::EhssOptionError;
using backstep::scenarios::EhssRunOptions;
using backstep::scenarios::EhssScenario;
using backstep::scenarios::ehss_flag_of_field;
using backstep::scenarios::ehss_scenario_from_options;
using backstep::scenarios::find_ehss_scenario_problem;
using backstep::scenarios::find_row_limit_problem;

// The options' refusal, or std::nullopt when they are accepted.
std::optional<EhssOptionError> refusal_of(const EhssRunOptions& o) {
  try {
    (void)ehss_scenario_from_options(o);
    return std::nullopt;
  } catch (const EhssOptionError& e) {
    return e;
  }
}

void give(EhssRunOptions& o, const char* keyword, EhssFieldInput value) { o.fields.emplace_back(keyword, std::move(value)); }

TEST(EhssOptions, TheDefaultsAreTheThesisStepAsEhssSimRunsIt) {
  const auto s = ehss_scenario_from_options(EhssRunOptions{});
  const auto defaults = backstep::scenarios::EhssScenario::defaults(backstep::scenarios::EhssCase::step);
  EXPECT_EQ(s.reference_case, backstep::scenarios::EhssCase::step);
  EXPECT_EQ(s.c, defaults.c);
  EXPECT_EQ(s.gamma, 1.0);
  EXPECT_EQ(s.simulation.duration_s, 2.0);
  EXPECT_EQ(s.simulation.output_step_s, 1e-3);
  EXPECT_EQ(s.simulation.cvode.relative_tolerance, 1e-8);
  EXPECT_EQ(s.simulation.cvode.absolute_tolerance, 1e-10);
  EXPECT_EQ(s.simulation.cvode.max_steps_per_output, 500000);
  EXPECT_EQ(s.simulation.cvode.use_exact_jacobian, defaults.simulation.cvode.use_exact_jacobian);
  EXPECT_FALSE(s.sampling.sampled());
  EXPECT_EQ(s.spool_command_limit_m, 0.0);
  EXPECT_EQ(s.modes_interval_s, 0.0);
  EXPECT_EQ(s.design, backstep::scenarios::EhssDesign::thesis);
  EXPECT_EQ(s.plant, backstep::scenarios::EhssPlantKind::real);
  EXPECT_EQ(s.controller_path, backstep::scenarios::ControllerPath::closed_form);
}

TEST(EhssOptions, EveryOptionReachesTheScenario) {
  EhssRunOptions o;
  give(o, "gains", std::vector<double>{1, 2, 3, 4, 5});
  give(o, "gamma", 0.5);
  give(o, "plant", std::string("matched"));
  give(o, "controller", std::string("dual"));
  give(o, "rtol", 1e-6);
  give(o, "atol", 1e-9);
  give(o, "output_step", 2e-3);
  give(o, "max_steps", 1000LL);
  give(o, "sample_rate", 5000LL);  // an integer for a real field
  give(o, "noise", true);
  give(o, "noise_scale", 0.5);
  give(o, "seed", 42LL);
  give(o, "delay_samples", 1LL);
  give(o, "spool_limit", 4e-3);
  give(o, "design", std::string("robust"));
  give(o, "sine_amplitude", 0.02);
  give(o, "sine_frequency", 10.0);
  give(o, "case", std::string("sine"));  // the case chooses the defaults wherever it stands
  const auto s = ehss_scenario_from_options(o);
  EXPECT_EQ(s.sine_amplitude_m, 0.02);
  EXPECT_EQ(s.sine_frequency_rad_s, 10.0);
  EXPECT_EQ(s.reference_case, backstep::scenarios::EhssCase::sine);
  EXPECT_EQ(s.simulation.duration_s, 10.0);  // the sine's default
  EXPECT_EQ(s.c, (std::array<double, 5>{1, 2, 3, 4, 5}));
  EXPECT_EQ(s.gamma, 0.5);
  EXPECT_EQ(s.plant, backstep::scenarios::EhssPlantKind::matched);
  EXPECT_EQ(s.controller_path, backstep::scenarios::ControllerPath::dual_numbers);
  EXPECT_EQ(s.simulation.cvode.relative_tolerance, 1e-6);
  EXPECT_EQ(s.simulation.cvode.absolute_tolerance, 1e-9);
  EXPECT_EQ(s.simulation.output_step_s, 2e-3);
  EXPECT_EQ(s.simulation.cvode.max_steps_per_output, 1000);
  EXPECT_EQ(s.sampling.sample_rate_hz, 5000.0);
  EXPECT_TRUE(s.sampling.noise);
  EXPECT_EQ(s.sampling.noise_scale, 0.5);
  EXPECT_EQ(s.sampling.seed, 42u);
  EXPECT_EQ(s.sampling.delay_samples, 1);
  EXPECT_EQ(s.spool_command_limit_m, 4e-3);
  EXPECT_EQ(s.design, backstep::scenarios::EhssDesign::robust);

  EhssRunOptions modes;
  modes.modes = true;
  give(modes, "duration", 0.5);
  const auto m = ehss_scenario_from_options(modes);
  EXPECT_EQ(m.modes_interval_s, backstep::scenarios::kModesInterval_s);
  EXPECT_EQ(m.simulation.duration_s, 0.5);
}

// A rule about how options combine (same_in_scenario set: the same change made to the
// scenario) is find_ehss_scenario_problem's: its message, named by the option that sets the
// field it names.
struct Refusal {
  const char* what;
  void (*change)(EhssRunOptions&);
  const char* option;
  const char* message_part;
  void (*same_in_scenario)(EhssScenario&) = nullptr;
};
void PrintTo(const Refusal& refusal, std::ostream* os) { *os << refusal.what; }

class EhssOptionsRefusal : public ::testing::TestWithParam<Refusal> {};

TEST_P(EhssOptionsRefusal, ThrowsNamingTheOption) {
  EhssRunOptions o;
  give(o, "duration", 0.01);
  EhssScenario scenario = ehss_scenario_from_options(o);
  GetParam().change(o);
  const auto refusal = refusal_of(o);
  ASSERT_TRUE(refusal.has_value()) << "accepted";
  EXPECT_EQ(refusal->option(), GetParam().option);
  const std::string message = refusal->what();
  EXPECT_EQ(message.rfind(std::string(GetParam().option) + ": ", 0), 0u) << message;
  EXPECT_NE(message.find(GetParam().message_part), std::string::npos) << message;
  if (GetParam().same_in_scenario == nullptr) return;
  GetParam().same_in_scenario(scenario);
  const auto problem = find_ehss_scenario_problem(scenario);
  ASSERT_TRUE(problem.has_value());
  ASSERT_NE(ehss_flag_of_field(problem->field), nullptr) << problem->field;
  EXPECT_STREQ(ehss_flag_of_field(problem->field), GetParam().option) << problem->field;
  EXPECT_EQ(message, std::string(GetParam().option) + ": " + problem->message);
}

constexpr double kNan = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

INSTANTIATE_TEST_SUITE_P(
    BadOptions, EhssOptionsRefusal,
    ::testing::Values(
        Refusal{"case", [](EhssRunOptions& o) { give(o, "case", std::string("ramp")); }, "case",
                "must be one of step, sine"},
        Refusal{"caseNotText", [](EhssRunOptions& o) { give(o, "case", 1LL); }, "case", "expected a text"},
        Refusal{"unknown", [](EhssRunOptions& o) { give(o, "mass", 1.0); }, "mass", "is not an option"},
        Refusal{"duration0", [](EhssRunOptions& o) { give(o, "duration", 0.0); }, "duration", "must be positive"},
        Refusal{"durationInf", [](EhssRunOptions& o) { give(o, "duration", kInf); }, "duration", "finite"},
        Refusal{"durationText", [](EhssRunOptions& o) { give(o, "duration", std::string("2")); }, "duration",
                "expected a number"},
        Refusal{"fourGains", [](EhssRunOptions& o) { give(o, "gains", std::vector<double>{1, 2, 3, 4}); }, "gains",
                "exactly 5"},
        Refusal{"fourGainsText", [](EhssRunOptions& o) { give(o, "gains", std::string("1,2,3,4")); }, "gains",
                "exactly 5"},
        Refusal{"zeroGain", [](EhssRunOptions& o) { give(o, "gains", std::vector<double>{1, 2, 0, 4, 5}); }, "gains",
                "entry 3 must be positive"},
        Refusal{"nanGain", [](EhssRunOptions& o) { give(o, "gains", std::vector<double>{1, 2, kNan, 4, 5}); },
                "gains", "finite"},
        Refusal{"gammaNegative", [](EhssRunOptions& o) { give(o, "gamma", -1.0); }, "gamma", "must be 0 or from"},
        Refusal{"gammaHuge", [](EhssRunOptions& o) { give(o, "gamma", 1e300); }, "gamma", "must be 0 or from"},
        Refusal{"gammaTiny", [](EhssRunOptions& o) { give(o, "gamma", 1e-300); }, "gamma", "must be 0 or from"},
        Refusal{"plant", [](EhssRunOptions& o) { give(o, "plant", std::string("toy")); }, "plant", "real, matched"},
        Refusal{"controller", [](EhssRunOptions& o) { give(o, "controller", std::string("x")); }, "controller",
                "closed-form, dual"},
        Refusal{"rtol0", [](EhssRunOptions& o) { give(o, "rtol", 0.0); }, "rtol", "must be positive and finite, got 0"},
        Refusal{"atolSubnormal", [](EhssRunOptions& o) { give(o, "atol", 1e-320); }, "atol", "out of range"},
        Refusal{"outputStepLong", [](EhssRunOptions& o) { give(o, "output_step", 0.5); }, "output-step", "duration",
                [](EhssScenario& s) { s.simulation.output_step_s = 0.5; }},
        Refusal{"maxSteps0", [](EhssRunOptions& o) { give(o, "max_steps", 0LL); }, "max-steps", "must be a positive integer, got 0"},
        Refusal{"maxStepsReal", [](EhssRunOptions& o) { give(o, "max_steps", 1.5); }, "max-steps",
                "expected an integer"},
        Refusal{"maxRows0", [](EhssRunOptions& o) { o.max_rows = 0; }, "max-rows", "from 1 to"},
        Refusal{"tooManyRows", [](EhssRunOptions& o) { give(o, "output_step", 1e-12); }, "max-rows", "rows"},
        Refusal{"sampleRateNegative", [](EhssRunOptions& o) { give(o, "sample_rate", -5.0); }, "sample-rate", ">= 0"},
        Refusal{"samplePeriodLong", [](EhssRunOptions& o) { give(o, "sample_rate", 10.0); }, "sample-rate", "period",
                [](EhssScenario& s) { s.sampling.sample_rate_hz = 10; }},
        Refusal{"noiseContinuous", [](EhssRunOptions& o) { give(o, "noise", true); }, "noise", "sample rate",
                [](EhssScenario& s) { s.sampling.noise = true; }},
        Refusal{"noiseWord", [](EhssRunOptions& o) { give(o, "noise", std::string("loud")); }, "noise",
                "one of off, on"},
        Refusal{"noiseScale", [](EhssRunOptions& o) { give(o, "noise_scale", -1.0); }, "noise-scale", ">= 0"},
        Refusal{"delayNegative", [](EhssRunOptions& o) { give(o, "delay_samples", -1LL); }, "delay-samples",
                "from 0 to"},
        Refusal{"delayContinuous", [](EhssRunOptions& o) { give(o, "delay_samples", 2LL); }, "delay-samples",
                "sample rate", [](EhssScenario& s) { s.sampling.delay_samples = 2; }},
        Refusal{"spoolLimitNegative", [](EhssRunOptions& o) { give(o, "spool_limit", -1e-3); }, "spool-limit", ">= 0"},
        Refusal{"sensorsTwice", [](EhssRunOptions& o) { give(o, "sensors", std::vector<std::string>{"x_L", "x_L"}); },
                "sensors", "named twice"},
        Refusal{"modesSampled", [](EhssRunOptions& o) { o.modes = true; give(o, "sample_rate", 5000.0); }, "modes",
                "continuous",
                [](EhssScenario& s) {
                  s.modes_interval_s = backstep::scenarios::kModesInterval_s;
                  s.sampling.sample_rate_hz = 5000;
                }},
        Refusal{"design", [](EhssRunOptions& o) { give(o, "design", std::string("bold")); }, "design",
                "thesis, robust"},
        Refusal{"sineFrequency0", [](EhssRunOptions& o) { give(o, "case", std::string("sine")); give(o, "sine_frequency", 0.0); },
                "sine-frequency", "must be positive"},
        Refusal{"sineAmplitudeNan", [](EhssRunOptions& o) { give(o, "case", std::string("sine")); give(o, "sine_amplitude", kNan); },
                "sine-amplitude", "finite"},
        Refusal{"sineFrequencyOfStep", [](EhssRunOptions& o) { give(o, "sine_frequency", 10.0); }, "sine-frequency",
                "set reference.case = \"sine\"", [](EhssScenario& s) { s.sine_frequency_rad_s = 10.0; }},
        Refusal{"sineAmplitudeOfStep", [](EhssRunOptions& o) { give(o, "sine_amplitude", 0.02); }, "sine-amplitude",
                "set reference.case = \"sine\"", [](EhssScenario& s) { s.sine_amplitude_m = 0.02; }}));

TEST(EhssRowLimit, CountsTheRowAtZeroAndEveryOutputTime) {
  EhssScenario s = EhssScenario::defaults(backstep::scenarios::EhssCase::step);
  s.simulation.duration_s = 0.02;  // t = 0, 0.001, ..., 0.02: 21 rows
  EXPECT_FALSE(find_row_limit_problem(s, 21).has_value());
  const auto refused = find_row_limit_problem(s, 20);
  ASSERT_TRUE(refused.has_value());
  EXPECT_NE(refused->find("would write 21 rows, more than the limit of 20"), std::string::npos) << *refused;
  // Beyond what a long counts: the count is a double, refused rather than wrapped.
  s.simulation.duration_s = 1e300;
  s.simulation.output_step_s = 1e-300;
  EXPECT_TRUE(find_row_limit_problem(s, backstep::scenarios::kMaxRowsLimit).has_value());
  // A duration or step that is no number of rows at all is find_ehss_scenario_problem's.
  for (const double step : {0.0, -1.0, kNan, kInf}) {
    s.simulation.duration_s = 1.0;
    s.simulation.output_step_s = step;
    EXPECT_FALSE(find_row_limit_problem(s, 1).has_value()) << step;
    ASSERT_TRUE(find_ehss_scenario_problem(s).has_value()) << step;
    EXPECT_EQ(find_ehss_scenario_problem(s)->field, "simulation.output_step_s");
  }
}

TEST(EhssOptions, TheRowLimitIsTheLibrarysOneRule) {
  EhssRunOptions o;
  give(o, "duration", 0.02);
  o.max_rows = 20;
  EhssRunOptions accepted = o;
  accepted.max_rows = 21;
  const EhssScenario s = ehss_scenario_from_options(accepted);
  const auto refusal = refusal_of(o);
  ASSERT_TRUE(refusal.has_value());
  EXPECT_EQ(refusal->option(), "max-rows");
  EXPECT_EQ(std::string(refusal->what()), "max-rows: " + find_row_limit_problem(s, 20).value());
}

TEST(EhssOptions, AFieldNoOptionSetsHasNoOption) {
  EXPECT_EQ(ehss_flag_of_field("plant.mass_kg"), nullptr);
  EXPECT_EQ(ehss_flag_of_field("sampling.noise_channel_scale"), nullptr);
  EXPECT_STREQ(ehss_flag_of_field("controller.gamma"), "gamma");
  EXPECT_STREQ(ehss_flag_of_field("modes_interval_s"), "modes");
}

TEST(EhssOptions, ASpoolLimitOfZeroMeansNoneAsInAScenarioFile) {
  EhssRunOptions o;
  give(o, "spool_limit", 0.0);
  EXPECT_EQ(ehss_scenario_from_options(o).spool_command_limit_m, 0.0);
}

}  // namespace
