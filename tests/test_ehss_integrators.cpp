// Between samples the EHSS rig is integrated by ARKODE's explicit Runge–Kutta method (the
// default) or by CVODE's BDF: both integrate the same pieces to the same tolerances, so the
// robustness study's sampled rows reach the same verdicts with the same tracking errors.
#include <cmath>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "backstep/scenarios/ehss_simulation.hpp"
#include "backstep/scenarios/ehss_study.hpp"
#include "backstep/sim/trace.hpp"

namespace backstep::scenarios {
using namespace backstep::sim;
namespace {

EhssRunResult run_with(EhssScenario s, PieceIntegrator integrator) {
  s.sampling.integrator = integrator;
  MemoryTrace trace;
  return run_ehss_simulation(s, trace);
}

// Two ±20 % plants, step and sine, the sampled designs (robust, modular, PID at 5 kHz with
// noise), over the first 0.5 s: same completion, max |e| within 5 %. The adaptive loops amplify
// integration errors: on the modular step of draw 1, CVODE alone moves max |e| by 1.7 % from
// rtol 1e-8 to 1e-9 and ARKODE differs from it by 3.4 % at 1e-8, 0.02 % at 1e-9. A wrong held
// command or piece boundary in either path changes the errors by far more.
TEST(EhssPieceIntegrators, ArkodeAndCvodeAgreeOnTheSampledRowsOfTheRobustnessStudy) {
  int compared = 0;
  for (const StudyRun& run : robustness_runs(2, 20261213, 0.2, 2)) {
    if (!run.scenario.sampling.sampled()) continue;
    EhssScenario s = run.scenario;
    s.simulation.duration_s = 0.5;
    const EhssRunResult arkode = run_with(s, PieceIntegrator::arkode);
    const EhssRunResult cvode = run_with(s, PieceIntegrator::cvode);
    ASSERT_EQ(arkode.outcome.completed, cvode.outcome.completed)
        << run.name << ": ARKODE " << arkode.outcome.failure << " / CVODE " << cvode.outcome.failure;
    EXPECT_NEAR(arkode.max_abs_error_m, cvode.max_abs_error_m, 0.05 * cvode.max_abs_error_m) << run.name;
    EXPECT_GT(arkode.outcome.statistics.steps, 0) << run.name;
    EXPECT_EQ(arkode.outcome.statistics.restarts, cvode.outcome.statistics.restarts) << run.name;
    ++compared;
  }
  EXPECT_EQ(compared, 2 * 2 * 3);
}

// The integrator is a sampled run's choice: a continuous run is CVODE's whatever it says.
TEST(EhssPieceIntegrators, AContinuousRunIsTheSameWhicheverIntegratorItNames) {
  EhssScenario s = EhssScenario::defaults(EhssCase::step);
  s.simulation.duration_s = 0.2;
  const EhssRunResult arkode = run_with(s, PieceIntegrator::arkode);
  const EhssRunResult cvode = run_with(s, PieceIntegrator::cvode);
  EXPECT_EQ(arkode.max_abs_error_m, cvode.max_abs_error_m);
  EXPECT_EQ(arkode.outcome.statistics.steps, cvode.outcome.statistics.steps);
}

}  // namespace
}  // namespace backstep::scenarios
