// The study's run list, its reproducible robustness draws and its summary table.
#include "backstep/scenarios/ehss_study.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <tuple>

#include <gtest/gtest.h>

#include "backstep/scenarios/ehss_simulation.hpp"
#include "backstep/sim/trace.hpp"
#include "ehss_estimate_checks.hpp"

namespace backstep::scenarios {
using namespace backstep::sim;
namespace {

TEST(EhssStudy, ListsEveryDesignRunOnceWithUniqueNames) {
  const auto runs = design_study_runs();
  EXPECT_EQ(runs.size(), 16u);  // per case: c ∈ {1,10,100}, γ ∈ {0.1,0.5}, thesis, 2 baselines
  std::set<std::string> names;
  for (const auto& run : runs) names.insert(run.name);
  EXPECT_EQ(names.size(), runs.size());
  for (const char* name : {"step_adaptive_c1_gamma1", "step_adaptive_c10_gamma0.1", "sine_adaptive_c100_gamma1",
                           "step_adaptive_cthesis_gamma1", "sine_non-adaptive_cthesis", "step_pid"})
    EXPECT_EQ(names.count(name), 1u) << name;
}

TEST(EhssStudy, RobustnessDrawsAreReproducibleAndWithinTheSpread) {
  const auto a = robustness_runs(5, 7, 0.2);
  const auto b = robustness_runs(5, 7, 0.2);
  const auto c = robustness_runs(5, 8, 0.2);
  ASSERT_EQ(a.size(), 30u);  // 5 draws × 2 cases × 3 controllers
  const auto table = ehss::PhysicalParameters::thesis_table_4_2();
  for (std::size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].scenario.plant_parameters.mass_kg, b[i].scenario.plant_parameters.mass_kg);
    const double ratio = a[i].scenario.plant_parameters.bulk_modulus_pa / table.bulk_modulus_pa;
    EXPECT_GE(ratio, 0.8);
    EXPECT_LE(ratio, 1.2);
    EXPECT_FALSE(a[i].keep_trace);
  }
  EXPECT_NE(a[0].scenario.plant_parameters.mass_kg, c[0].scenario.plant_parameters.mass_kg);
  // The controller's nominal model stays the thesis' "*" set.
  EXPECT_EQ(a[0].scenario.controller_nominal.mass_kg, table.nominal().mass_kg);
}

TEST(EhssStudy, SummaryHasTheDocumentedColumnsAndAFailedRowSaysWhy) {
  namespace fs = std::filesystem;
  const fs::path dir = fs::temp_directory_path() / "ehss_study_test";
  fs::remove_all(dir);
  fs::create_directories(dir);
  std::vector<StudyRun> runs;
  StudyRun good;
  good.name = "short_pid";
  good.controller = "pid";
  good.scenario = EhssScenario::defaults(EhssCase::step);
  good.scenario.controller_kind = EhssControllerKind::pid;
  good.scenario.simulation.duration_s = 0.05;
  runs.push_back(good);
  StudyRun bad = good;
  bad.name = "starved";
  bad.controller = "adaptive";
  bad.scenario.controller_kind = EhssControllerKind::tuning_functions;
  bad.scenario.simulation.cvode.max_steps_per_output = 5;
  runs.push_back(bad);
  int calls = 0;
  const auto results = run_study_runs(runs, dir, 2, [&](int, int, double, const std::string&) { ++calls; });
  EXPECT_EQ(calls, 2);
  write_summary_csv(results, dir / "summary.csv");
  std::ifstream in(dir / "summary.csv");
  std::string header, first, second;
  std::getline(in, header);
  std::getline(in, first);
  std::getline(in, second);
  EXPECT_EQ(header,
            "case,design,controller,c,gamma,sample_rate_hz,noise,max_abs_e,rms_e,rms_e_after_2s,final_abs_e,"
            "settling_time,peak_abs_u,peak_abs_PL,steps,wall_s,group,run,status,diverged_at_s,failure");
  EXPECT_NE(first.find(",ok,,"), std::string::npos) << first;  // completed: no diverged_at_s
  EXPECT_NE(second.find(",failed,"), std::string::npos) << second;
  EXPECT_NE(second.find("t = "), std::string::npos) << second;
  EXPECT_TRUE(fs::exists(dir / "short_pid.csv"));
  EXPECT_TRUE(fs::exists(dir / "starved.partial.csv"));
  fs::remove_all(dir);
}

TEST(EhssStudy, SampledStudyCoversEveryRateNoiseControllerAndCase) {
  const std::vector<StudyRun> runs = sampled_study_runs(/*long_study=*/true);
  // 7 rates x 2 noise settings + continuous, x (thesis: adaptive, gamma 0, PID; robust: adaptive,
  // gamma 0) x 2 cases, and the modular design (adaptive, gamma 0) sampled only; the quick study
  // has 3 of the rates.
  EXPECT_EQ(runs.size(), 2u * (5u * (7u * 2u + 1u) + 2u * 7u * 2u));
  EXPECT_EQ(sampled_study_runs(false).size(), 2u * (5u * (3u * 2u + 1u) + 2u * 3u * 2u));
  std::set<std::string> names;
  for (const StudyRun& run : runs) {
    names.insert(run.name);
    const EhssSampling& s = run.scenario.sampling;
    if (!s.sampled()) {
      EXPECT_FALSE(s.noise) << run.name;
    }
    EXPECT_EQ(run.keep_trace, s.sample_rate_hz == 5e3) << run.name;
    EXPECT_EQ(run.scenario.gamma, run.controller == "adaptive" ? 1.0 : 0.0) << run.name;
    EXPECT_EQ(run.scenario.design == EhssDesign::robust, run.design == "robust") << run.name;
    EXPECT_EQ(run.scenario.design == EhssDesign::modular, run.design == "modular") << run.name;
    if (run.design == "modular") {
      EXPECT_TRUE(s.sampled()) << run.name;
    }
  }
  EXPECT_EQ(names.size(), runs.size());  // unique trace names
}

TEST(EhssStudy, RobustnessRunsSampledDrawsOnTheSamePlants) {
  const std::vector<StudyRun> runs = robustness_runs(4, 7, 0.2, 2);
  // Per draw and case: the thesis design adaptive and gamma = 0 and PID, continuous; and, for the
  // first two draws, the robust design continuous, and the robust design, the modular design and
  // PID at 5 kHz with noise.
  EXPECT_EQ(runs.size(), 4u * 2u * 3u + 2u * 2u * 4u);
  for (const StudyRun& run : runs) {
    if (run.design == "robust" || run.design == "modular") {
      EXPECT_LT(run.draw, 2) << run.name;
    }
    if (run.design == "modular") {
      EXPECT_EQ(run.scenario.sampling.sample_rate_hz, 5e3) << run.name;
      EXPECT_TRUE(run.scenario.sampling.noise) << run.name;
    }
  }
  for (const StudyRun& sampled : runs) {
    if (!sampled.scenario.sampling.sampled()) continue;
    EXPECT_LT(sampled.draw, 2);
    EXPECT_TRUE(sampled.scenario.sampling.noise);
    for (const StudyRun& continuous : runs)
      if (continuous.draw == sampled.draw) {
        EXPECT_EQ(continuous.scenario.plant_parameters.mass_kg, sampled.scenario.plant_parameters.mass_kg);
      }
  }
}

// The rig study runs the modular design set up to identify beside each adapting run, on the same
// plant and sensor seed, adapting and as the oracle with the same filter; the names stay unique.
TEST(EhssRigStudy, RunsTheSetUpToIdentifyBesideEachAdaptingRun) {
  const auto runs = rig_study_runs(3, 20261213, 0.2);
  std::set<std::string> names;
  for (const StudyRun& run : runs) EXPECT_TRUE(names.insert(run.name).second) << run.name;
  int identifying = 0, their_oracles = 0;
  for (const StudyRun& run : runs) {
    if (run.controller != "identifying" && run.controller != "identifying-oracle") continue;
    const bool oracle = run.controller == "identifying-oracle";
    (oracle ? their_oracles : identifying) += 1;
    EhssScenario expected = run.scenario;
    set_up_to_identify(expected);
    EXPECT_EQ(run.scenario.modular.identifier_reading, EhssIdentifierReading::separate) << run.name;
    EXPECT_EQ(run.scenario.robust.process_noise, expected.robust.process_noise) << run.name;
    EXPECT_EQ(run.scenario.estimates, oracle ? EhssEstimates::truth : EhssEstimates::identified) << run.name;
    EXPECT_EQ(run.scenario.gamma, 1.0) << run.name;
    const auto adapting = std::find_if(runs.begin(), runs.end(), [&](const StudyRun& r) {
      return r.controller == "adaptive" && r.draw == run.draw &&
             r.scenario.reference_case == run.scenario.reference_case &&
             r.scenario.sampling.sample_rate_hz == run.scenario.sampling.sample_rate_hz;
    });
    ASSERT_NE(adapting, runs.end()) << run.name;
    EXPECT_EQ(adapting->scenario.modular.identifier_reading, EhssIdentifierReading::shared);
    EXPECT_NE(adapting->scenario.robust.process_noise, run.scenario.robust.process_noise);
    EXPECT_EQ(adapting->scenario.plant_parameters.mass_kg, run.scenario.plant_parameters.mass_kg) << run.name;
    EXPECT_EQ(adapting->scenario.sampling.seed, run.scenario.sampling.seed) << run.name;
  }
  EXPECT_EQ(identifying, 3 * 2 * 2);
  EXPECT_EQ(their_oracles, 3 * 2 * 2);
}

// rig.md has a row for every setting the rig study runs, at each case and rate: a setting run but
// left out of the table would lose its row without an error.
TEST(EhssRigStudy, TheRigTableHasARowForEverySettingItRuns) {
  namespace fs = std::filesystem;
  std::vector<StudyRunResult> results;
  std::set<std::tuple<EhssCase, double, std::string>> cells;
  for (const StudyRun& run : rig_study_runs(2, 20261213, 0.2)) {
    if (run.group != "rig") continue;
    StudyRunResult r;
    r.run = run;
    r.result.outcome.completed = true;
    r.result.max_abs_error_m = 1e-4 * (1 + run.draw);
    r.result.rms_error_after_2s_m = 1e-5 * (1 + run.draw);
    results.push_back(r);
    cells.insert({run.scenario.reference_case, run.scenario.sampling.sample_rate_hz, run.controller});
  }
  EXPECT_EQ(cells.size(), 2u * 2u * 6u);
  const fs::path path = fs::temp_directory_path() / "ehss_rig_table_test.md";
  write_rig_markdown(results, path);
  std::ifstream in(path);
  std::string line;
  std::size_t rows = 0, identifying = 0, their_oracle = 0;
  while (std::getline(in, line)) {
    if (line.rfind("| step |", 0) != 0 && line.rfind("| sine |", 0) != 0) continue;
    ++rows;
    identifying += line.find("| modular, set up to identify |") != std::string::npos;
    their_oracle += line.find("| oracle, that filter |") != std::string::npos;
  }
  fs::remove(path);
  EXPECT_EQ(rows, cells.size());
  EXPECT_EQ(identifying, 4u);
  EXPECT_EQ(their_oracle, 4u);
}

// The run set up to identify on a far plant (draw 27: flow gain 0.8x, mass 0.82x Table 4.2's),
// the 2 kHz sine: b2 is identified within 3σ, and the sine tracks at under half the error of the
// same reading with the default filter, whose law answers the pressure sensor's noise
// (docs/identification.md, "Identifying and tracking").
TEST(EhssRigStudy, TheRunSetUpToIdentifyIdentifiesAFarPlantAndTracksItAt2kHz) {
  const auto runs = rig_study_runs(28, 20261213, 0.2);
  const auto found = std::find_if(runs.begin(), runs.end(), [](const StudyRun& r) {
    return r.draw == 27 && r.controller == "identifying" && r.scenario.sampling.sample_rate_hz == 2000.0 &&
           r.scenario.reference_case == EhssCase::sine;
  });
  ASSERT_NE(found, runs.end());
  const EhssScenario& s = found->scenario;
  ASSERT_EQ(s.modular.identifier_reading, EhssIdentifierReading::separate);
  auto run = [](const EhssScenario& scenario) {
    MemoryTrace trace;
    const EhssRunResult r = run_ehss_simulation(scenario, trace);
    EXPECT_TRUE(r.outcome.completed) << r.outcome.failure;
    return r;
  };
  const EhssRunResult identifying = run(s);
  test::expect_identified_within_3_sigma(identifying.estimates, "b2");
  EhssScenario default_filter = s;
  default_filter.robust.process_noise = EhssScenario::defaults(EhssCase::sine).robust.process_noise;
  ASSERT_NE(default_filter.robust.process_noise, s.robust.process_noise);
  const EhssRunResult answering_the_noise = run(default_filter);
  EXPECT_LT(identifying.max_abs_error_m, 0.5 * answering_the_noise.max_abs_error_m)
      << identifying.max_abs_error_m << " m against " << answering_the_noise.max_abs_error_m << " m";
}

// Draw 99 of the rig study's plants, the 2 kHz step: the compensated information along b2 is
// negative for its first 70 samples (the P_L sensor's noise subtracted exceeds what the step's
// start holds) while the data's pull accumulates noise. A shrink that ignored the pull's own
// noise variance let b̂2 jump from 1.0 to 2.4 (true 1.15) as that information crossed zero, and
// the step's max |e| reached 1.2e-2 m; weighed by its noise the pull moves b̂2 little.
TEST(EhssRigStudy, NoiseInTheDatasPullDoesNotSwingTheEstimatesAsTheirInformationTurnsPositive) {
  const auto runs = rig_study_runs(100, 20261213, 0.2);
  const auto found = std::find_if(runs.begin(), runs.end(), [](const StudyRun& r) {
    return r.draw == 99 && r.controller == "adaptive" && r.scenario.sampling.sample_rate_hz == 2000.0 &&
           r.scenario.reference_case == EhssCase::step && r.scenario.estimates == EhssEstimates::identified &&
           r.scenario.gamma != 0.0;
  });
  ASSERT_NE(found, runs.end());
  MemoryTrace trace;
  const EhssRunResult r = run_ehss_simulation(found->scenario, trace);
  ASSERT_TRUE(r.outcome.completed) << r.outcome.failure;
  const EhssEstimateSummary* b2_estimate = test::find_estimate(r.estimates, "b2");
  ASSERT_NE(b2_estimate, nullptr);
  const double truth = b2_estimate->truth;
  ASSERT_GT(truth, 0.0);
  const std::size_t t = trace.column("t"), b2 = trace.column("b2_hat");
  double farthest = 0.0;  // over the first 0.2 s, relative to the truth
  for (const auto& row : trace.rows())
    if (row[t] <= 0.2) farthest = std::max(farthest, std::abs(row[b2] / truth - 1.0));
  std::printf("b2: farthest %.3f of its truth, max|e| %.3g m\n", farthest, r.max_abs_error_m);
  EXPECT_LT(farthest, 0.6) << "b̂2 swung by " << farthest << " of its true value " << truth;
  EXPECT_LT(r.max_abs_error_m, 3e-3);
}

}  // namespace
}  // namespace backstep::scenarios
