// Scenario files: what write_ehss_scenario writes reads back to the same scenario; a file
// changes the run exactly as the same change made in C++; every bad file is refused with
// file:line:column and the key.
#include <cstdio>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "backstep/scenarios/ehss_scenario_file.hpp"
#include "backstep/scenarios/ehss_simulation.hpp"
#include "backstep/sim/trace.hpp"

namespace backstep::scenarios {
using namespace backstep::sim;
namespace {

void expect_same_parameters(const ehss::PhysicalParameters& a, const ehss::PhysicalParameters& b,
                            const std::string& set) {
  EXPECT_EQ(a.ram_area_m2, b.ram_area_m2) << set;
  EXPECT_EQ(a.total_volume_m3, b.total_volume_m3) << set;
  EXPECT_EQ(a.bulk_modulus_pa, b.bulk_modulus_pa) << set;
  EXPECT_EQ(a.leakage_m3_per_s_pa, b.leakage_m3_per_s_pa) << set;
  EXPECT_EQ(a.flow_gain_m2_per_s_sqrt_pa, b.flow_gain_m2_per_s_sqrt_pa) << set;
  EXPECT_EQ(a.supply_pressure_pa, b.supply_pressure_pa) << set;
  EXPECT_EQ(a.mass_kg, b.mass_kg) << set;
  EXPECT_EQ(a.valve_frequency_rad_s, b.valve_frequency_rad_s) << set;
  EXPECT_EQ(a.valve_damping, b.valve_damping) << set;
  EXPECT_EQ(a.friction_position_n_per_m2, b.friction_position_n_per_m2) << set;
  EXPECT_EQ(a.friction_velocity_n_s2_per_m2, b.friction_velocity_n_s2_per_m2) << set;
}

// Every member a scenario file holds, compared exactly.
void expect_same_scenario(const EhssScenario& a, const EhssScenario& b) {
  EXPECT_EQ(a.reference_case, b.reference_case);
  EXPECT_EQ(a.controller_kind, b.controller_kind);
  EXPECT_EQ(a.controller_path, b.controller_path);
  EXPECT_EQ(a.design, b.design);
  EXPECT_EQ(a.plant, b.plant);
  EXPECT_EQ(a.c, b.c);
  EXPECT_EQ(a.gamma, b.gamma);
  EXPECT_EQ(a.pid.kp_m_per_m, b.pid.kp_m_per_m);
  EXPECT_EQ(a.pid.ki_m_per_m_s, b.pid.ki_m_per_m_s);
  EXPECT_EQ(a.pid.kd_m_s_per_m, b.pid.kd_m_s_per_m);
  EXPECT_EQ(a.pid.spool_limit_m, b.pid.spool_limit_m);
  EXPECT_EQ(a.robust.theta_rate, b.robust.theta_rate);
  EXPECT_EQ(a.robust.rho_rate, b.robust.rho_rate);
  EXPECT_EQ(a.robust.kappa_w, b.robust.kappa_w);
  EXPECT_EQ(a.robust.kappa_theta, b.robust.kappa_theta);
  EXPECT_EQ(a.robust.kappa_x, b.robust.kappa_x);
  EXPECT_EQ(a.robust.box, b.robust.box);
  EXPECT_EQ(a.robust.process_noise, b.robust.process_noise);
  expect_same_parameters(a.plant_parameters, b.plant_parameters, "plant");
  expect_same_parameters(a.controller_nominal, b.controller_nominal, "controller_nominal");
  EXPECT_EQ(a.spool_stroke_limit_m, b.spool_stroke_limit_m);
  EXPECT_EQ(a.viscous_friction_n_s_per_m, b.viscous_friction_n_s_per_m);
  EXPECT_EQ(a.coulomb_friction_n, b.coulomb_friction_n);
  EXPECT_EQ(a.spool_command_limit_m, b.spool_command_limit_m);
  EXPECT_EQ(a.sampling.sample_rate_hz, b.sampling.sample_rate_hz);
  EXPECT_EQ(a.sampling.delay_samples, b.sampling.delay_samples);
  EXPECT_EQ(a.sampling.noise, b.sampling.noise);
  EXPECT_EQ(a.sampling.noise_scale, b.sampling.noise_scale);
  EXPECT_EQ(a.sampling.noise_channel_scale, b.sampling.noise_channel_scale);
  EXPECT_EQ(a.sampling.seed, b.sampling.seed);
  EXPECT_EQ(a.modes_interval_s, b.modes_interval_s);
  EXPECT_EQ(a.simulation.duration_s, b.simulation.duration_s);
  EXPECT_EQ(a.simulation.output_step_s, b.simulation.output_step_s);
  const CvodeOptions &x = a.simulation.cvode, &y = b.simulation.cvode;
  EXPECT_EQ(x.relative_tolerance, y.relative_tolerance);
  EXPECT_EQ(x.absolute_tolerance, y.absolute_tolerance);
  EXPECT_EQ(x.absolute_tolerances, y.absolute_tolerances);
  EXPECT_EQ(x.max_steps_per_output, y.max_steps_per_output);
  EXPECT_EQ(x.max_step_size, y.max_step_size);
  EXPECT_EQ(x.initial_step_size, y.initial_step_size);
  EXPECT_EQ(x.max_order, y.max_order);
  EXPECT_EQ(x.use_exact_jacobian, y.use_exact_jacobian);
}

std::string written(const EhssScenario& scenario) {
  std::ostringstream text;
  write_ehss_scenario(text, scenario);
  return text.str();
}

TEST(EhssScenarioFile, TheWrittenDefaultsReadBackToTheDefaults) {
  for (EhssCase reference_case : {EhssCase::step, EhssCase::sine}) {
    const EhssScenario defaults = EhssScenario::defaults(reference_case);
    const std::string text = written(defaults);
    const EhssScenarioFile file = parse_ehss_scenario(text, "defaults.toml");
    expect_same_scenario(file.scenario, defaults);
    EXPECT_EQ(written(file.scenario), text);
  }
}

TEST(EhssScenarioFile, EveryWrittenValueReadsBackExactly) {
  // Away from every default, with values no short decimal holds.
  EhssScenario s = EhssScenario::defaults(EhssCase::sine);
  s.controller_kind = EhssControllerKind::pid;
  s.controller_path = ControllerPath::dual_numbers;
  s.design = EhssDesign::robust;
  s.plant = EhssPlantKind::matched;
  s.c = {1.0 / 3.0, 2.0, 3.5, 4e-7, 5e9};
  s.gamma = 0.1 + 0.2;
  s.pid = {0.7, 0.0, 1e-3, 0.004};
  s.robust.theta_rate[2] = 2.0 / 7.0;
  s.robust.rho_rate = {0.5, 0.25, 0.125};
  s.robust.kappa_w[4] = 0.0;
  s.robust.kappa_theta = {1, 2, 3, 4, 5};
  s.robust.kappa_x[0] = 1e-300;
  s.robust.box = 1.5;
  s.robust.process_noise[3] = 3e-3;
  s.plant_parameters.mass_kg = 6.6;
  s.plant_parameters.bulk_modulus_pa = 1.2345678901234567e9;
  s.controller_nominal.leakage_m3_per_s_pa = 1e-12;
  s.controller_nominal.valve_frequency_rad_s = 100.0 / 3.0;
  s.spool_stroke_limit_m = 0.002;
  s.viscous_friction_n_s_per_m = 150.0;
  s.coulomb_friction_n = 20.0;
  s.spool_command_limit_m = 0.003;
  s.sampling.sample_rate_hz = 5000.0;
  s.sampling.delay_samples = 2;
  s.sampling.noise = true;
  s.sampling.noise_scale = 0.5;
  s.sampling.noise_channel_scale = {1.0, 0.0, 0.25, 2.0, 1.0 / 3.0};
  s.sampling.seed = 9223372036854775807ULL;
  s.simulation.duration_s = 0.75;
  s.simulation.output_step_s = 1.0 / 1024.0;
  s.simulation.cvode.relative_tolerance = 3e-9;
  s.simulation.cvode.absolute_tolerance = 1e-11;
  s.simulation.cvode.max_steps_per_output = 1234;
  s.simulation.cvode.max_step_size = 1e-4;
  s.simulation.cvode.initial_step_size = 1e-7;
  s.simulation.cvode.max_order = 3;
  s.simulation.cvode.use_exact_jacobian = true;
  ASSERT_FALSE(find_ehss_scenario_problem(s).has_value()) << find_ehss_scenario_problem(s)->message;
  const EhssScenarioFile file = parse_ehss_scenario(written(s), "every.toml");
  expect_same_scenario(file.scenario, s);
}

TEST(EhssScenarioFile, MissingKeysKeepTheDefaultsOfTheFilesReferenceCase) {
  const EhssScenarioFile file =
      parse_ehss_scenario("[reference]\ncase = \"sine\"\n[controller]\ngamma = 0\n", "partial.toml");
  EhssScenario expected = EhssScenario::defaults(EhssCase::sine);
  expected.gamma = 0.0;  // an integer where a number is expected is that number
  expect_same_scenario(file.scenario, expected);
  EXPECT_EQ(file.where("controller.gamma"), "partial.toml:4:9: controller.gamma");
  EXPECT_EQ(file.where("plant.mass_kg"), "partial.toml: plant.mass_kg");
  // A command line's --case replaces the file's, defaults included.
  const EhssScenarioFile step = parse_ehss_scenario("[reference]\ncase = \"sine\"\n", "partial.toml", EhssCase::step);
  expect_same_scenario(step.scenario, EhssScenario::defaults(EhssCase::step));
  expect_same_scenario(parse_ehss_scenario("", "empty.toml").scenario, EhssScenario::defaults(EhssCase::step));
}

std::vector<std::vector<double>> trace_of(const EhssScenario& scenario) {
  MemoryTrace trace;
  const EhssRunResult result = run_ehss_simulation(scenario, trace);
  EXPECT_TRUE(result.outcome.completed) << result.outcome.failure;
  return trace.rows();
}

TEST(EhssScenarioFile, AHeavierRigInTheFileChangesTheRunAsTheSameChangeInCpp) {
  const EhssScenarioFile file = parse_ehss_scenario(
      "[plant]\nmass_kg = 6.6  # twice Table 4.2's\n[simulation]\nduration_s = 0.2\n", "heavy.toml");
  EhssScenario in_cpp = EhssScenario::defaults(EhssCase::step);
  in_cpp.plant_parameters.mass_kg *= 2.0;
  in_cpp.simulation.duration_s = 0.2;
  const auto from_file = trace_of(file.scenario);
  EXPECT_EQ(from_file, trace_of(in_cpp));
  EhssScenario thesis_rig = in_cpp;
  thesis_rig.plant_parameters.mass_kg = EhssScenario::defaults(EhssCase::step).plant_parameters.mass_kg;
  const auto thesis = trace_of(thesis_rig);
  ASSERT_EQ(thesis.size(), from_file.size());
  EXPECT_NE(thesis.back(), from_file.back());
}

std::string error_of(const std::string& text) {
  try {
    parse_ehss_scenario(text, "rig.toml");
  } catch (const EhssScenarioFileError& e) {
    return e.what();
  }
  return "(accepted)";
}

struct BadFile {
  const char* name;
  const char* text;
  const char* message;  // what the error must contain
};

void PrintTo(const BadFile& bad, std::ostream* os) { *os << bad.name; }

class EhssScenarioFileRefusal : public ::testing::TestWithParam<BadFile> {};

TEST_P(EhssScenarioFileRefusal, NamesTheFileLineColumnAndKey) {
  const std::string error = error_of(GetParam().text);
  EXPECT_NE(error.find(GetParam().message), std::string::npos) << error;
  EXPECT_EQ(error.find('\n'), std::string::npos) << error;
}

INSTANTIATE_TEST_SUITE_P(
    BadFiles, EhssScenarioFileRefusal,
    ::testing::Values(
        BadFile{"mass_negative", "[plant]\nmass_kg = -3.3\n",
                "rig.toml:2:11: plant.mass_kg: EHSS parameter mass_kg must be positive and finite, got -3.3"},
        BadFile{"area_zero", "[plant]\nram_area_m2 = 0.0\n", "rig.toml:2:15: plant.ram_area_m2: "},
        BadFile{"supply_pressure_zero", "[plant]\nsupply_pressure_pa = 0\n", "rig.toml:2:22: plant.supply_pressure_pa: "},
        BadFile{"supply_pressure_negative", "[plant]\nsupply_pressure_pa = -21e6\n", "rig.toml:2:22: plant.supply_pressure_pa"},
        BadFile{"bulk_modulus_zero", "[plant]\nbulk_modulus_pa = 0.0\n", "rig.toml:2:19: plant.bulk_modulus_pa"},
        BadFile{"valve_bandwidth_negative", "[plant]\nvalve_frequency_rad_s = -255\n",
                "rig.toml:2:25: plant.valve_frequency_rad_s"},
        BadFile{"volume_zero", "[plant]\ntotal_volume_m3 = 0\n", "rig.toml:2:19: plant.total_volume_m3"},
        BadFile{"flow_gain_zero", "[plant]\nflow_gain_m2_per_s_sqrt_pa = 0\n", "plant.flow_gain_m2_per_s_sqrt_pa"},
        BadFile{"leakage_negative", "[plant]\nleakage_m3_per_s_pa = -1e-11\n",
                "plant.leakage_m3_per_s_pa: EHSS parameter leakage_m3_per_s_pa must be non-negative"},
        BadFile{"nominal_mass_zero", "[controller_nominal]\nmass_kg = 0\n", "rig.toml:2:11: controller_nominal.mass_kg"},
        BadFile{"friction_negative", "[plant]\ncoulomb_friction_n = -1\n", "rig.toml:2:22: plant.coulomb_friction_n"},
        BadFile{"unknown_key_with_suggestion", "[plant]\nmas_kg = 3.3\n",
                "rig.toml:2:1: plant.mas_kg: unknown key (did you mean plant.mass_kg?)"},
        BadFile{"key_in_the_wrong_table", "[plant]\ngamma = 1\n",
                "rig.toml:2:1: plant.gamma: unknown key (did you mean controller.gamma?)"},
        BadFile{"unknown_key_far_from_any", "[plant]\ncolour = \"red\"\n", "rig.toml:2:1: plant.colour: unknown key"},
        BadFile{"unknown_table", "[plantt]\nmass_kg = 1\n", "rig.toml:1:2: plantt: unknown table (did you mean plant?)"},
        BadFile{"unknown_top_level_key", "mass_kg = 1\n", "rig.toml:1:1: mass_kg: unknown key"},
        BadFile{"syntax_error", "[plant\nmass_kg = 3.3\n", "rig.toml:1:7: "},
        BadFile{"duplicate_key", "[plant]\nmass_kg = 1\nmass_kg = 2\n", "rig.toml:3:"},
        BadFile{"string_for_a_number", "[plant]\nmass_kg = \"heavy\"\n",
                "rig.toml:2:11: plant.mass_kg: expected a number, got a string"},
        BadFile{"not_a_number", "[controller]\ngamma = nan\n", "rig.toml:2:9: controller.gamma: must be a finite number"},
        BadFile{"infinite", "[simulation]\nduration_s = inf\n", "rig.toml:2:14: simulation.duration_s: must be a finite number"},
        BadFile{"gains_too_few", "[controller]\nc = [1, 2, 3]\n",
                "rig.toml:2:5: controller.c: expected an array of 5 numbers, got an array of 3"},
        BadFile{"gain_zero", "[controller]\nc = [100, 100, 0, 50, 50]\n",
                "rig.toml:2:5: controller.c: entry 3 must be positive and finite, got 0"},
        BadFile{"gamma_negative", "[controller]\ngamma = -1\n", "rig.toml:2:9: controller.gamma: must be 0 or from 1e-100 to 1e+100, got -1"},
        BadFile{"gamma_underflows", "[controller]\ngamma = 1e-303\n", "rig.toml:2:9: controller.gamma: must be 0 or from 1e-100 to 1e+100, got 1e-303"},
        // C_tm* = 0 leaves its Γ entry 0: adaptation would need a positive definite Γ.
        BadFile{"adapting_a_zero_nominal_parameter", "[controller_nominal]\nleakage_m3_per_s_pa = 0\n",
                "rig.toml: controller.gamma: gamma must be 0 when a nominal parameter"},
        BadFile{"design_misspelt", "[controller]\ndesign = \"robus\"\n",
                "rig.toml:2:10: controller.design: expected \"thesis\" or \"robust\" or \"modular\", got \"robus\""},
        BadFile{"case_unknown", "[reference]\ncase = \"ramp\"\n", "rig.toml:2:8: reference.case: expected \"step\" or \"sine\""},
        BadFile{"robust_box_below_one", "[controller]\ndesign = \"robust\"\n[controller.robust]\nbox = 0.5\n",
                "rig.toml:4:7: controller.robust.box"},
        BadFile{"pid_limit_zero", "[controller]\nkind = \"pid\"\n[controller.pid]\nspool_limit_m = 0\n",
                "rig.toml:4:17: controller.pid.spool_limit_m"},
        BadFile{"noise_without_sample_rate", "[sampling]\nnoise = true\n",
                "rig.toml:2:9: sampling.noise: measurement noise needs a sample rate"},
        BadFile{"delay_not_an_integer", "[sampling]\nsample_rate_hz = 5000\ndelay_samples = 1.5\n",
                "rig.toml:3:17: sampling.delay_samples: expected an integer, got a number"},
        BadFile{"seed_negative", "[sampling]\nseed = -1\n", "rig.toml:2:8: sampling.seed: must be an integer from 0 to"},
        BadFile{"noise_flag_not_boolean", "[sampling]\nnoise = 1\n", "rig.toml:2:9: sampling.noise: expected true or false"},
        BadFile{"output_step_beyond_duration", "[simulation]\nduration_s = 0.01\noutput_step_s = 0.5\n",
                "rig.toml:3:17: simulation.output_step_s: output step must not exceed the duration"},
        // The file sets only the duration: the default output step is named without a position.
        BadFile{"duration_below_the_default_output_step", "[simulation]\nduration_s = 1e-4\n",
                "rig.toml: simulation.output_step_s: output step must not exceed the duration"},
        BadFile{"cvode_order_beyond_five", "[simulation.cvode]\nmax_order = 7\n",
                "rig.toml:2:13: simulation.cvode.max_order: must be an integer from 1 to 5, got 7"},
        BadFile{"tolerance_zero", "[simulation.cvode]\nrelative_tolerance = 0.0\n",
                "rig.toml:2:22: simulation.cvode.relative_tolerance"},
        BadFile{"table_where_a_value_belongs", "[controller.gamma]\nx = 1\n", "controller.gamma: unknown table"}),
    [](const ::testing::TestParamInfo<BadFile>& info) { return std::string(info.param.name); });

TEST(EhssScenarioFile, AFileThatCannotBeReadIsNamed) {
  const std::string missing = ::testing::TempDir() + "no_such_scenario.toml";
  try {
    read_ehss_scenario_file(missing);
    ADD_FAILURE() << "accepted a missing file";
  } catch (const EhssScenarioFileError& e) {
    EXPECT_EQ(std::string(e.what()).rfind(missing + ": cannot open", 0), 0u) << e.what();
  }
  try {
    read_ehss_scenario_file(::testing::TempDir());
    ADD_FAILURE() << "accepted a folder";
  } catch (const EhssScenarioFileError& e) {
    EXPECT_NE(std::string(e.what()).find("is a folder"), std::string::npos) << e.what();
  }
}

std::string contents_of(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream text;
  text << in.rdbuf();
  return text.str();
}

TEST(EhssScenarioFile, TheShippedScenariosAndTheDocsAreWhatTheWriterWrites) {
  const std::string root = BACKSTEP_SOURCE_DIR;
  const std::string defaults = written(EhssScenario::defaults(EhssCase::step));
  // scenarios/thesis-rig.toml and the key list of docs/scenario-files.md are its output.
  EXPECT_EQ(contents_of(root + "/scenarios/thesis-rig.toml"), defaults);
  EXPECT_NE(contents_of(root + "/docs/scenario-files.md").find("```toml\n" + defaults + "```"), std::string::npos)
      << "docs/scenario-files.md: paste the output of ehss_sim --print-scenario";
  for (const char* name : {"heavy-load.toml", "robust-5khz.toml", "modular-5khz.toml", "modular-identify-5khz.toml"})
    EXPECT_NO_THROW(read_ehss_scenario_file(root + "/scenarios/" + name)) << name;
  const EhssScenarioFile heavy = read_ehss_scenario_file(root + "/scenarios/heavy-load.toml");
  EXPECT_EQ(heavy.scenario.plant_parameters.mass_kg, 6.6);
  EXPECT_EQ(heavy.scenario.controller_nominal.mass_kg, 5.28);
}

// The shipped file is set_up_to_identify on the defaults of the modular design at 5 kHz with
// the default noise: the setting has one source, and the file cannot drift from it.
TEST(EhssScenarioFile, TheIdentifyingScenarioIsTheModularDesignSetUpToIdentify) {
  const EhssScenarioFile file =
      read_ehss_scenario_file(std::string(BACKSTEP_SOURCE_DIR) + "/scenarios/modular-identify-5khz.toml");
  EhssScenario expected = EhssScenario::defaults(EhssCase::step);
  expected.design = EhssDesign::modular;
  expected.sampling.sample_rate_hz = 5000.0;
  expected.sampling.noise = true;
  set_up_to_identify(expected);
  expect_same_scenario(file.scenario, expected);
  EXPECT_EQ(file.scenario.modular.identifier_reading, expected.modular.identifier_reading);
}

}  // namespace
}  // namespace backstep::scenarios
