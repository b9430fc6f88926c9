// The controller and plant units of a sampled scenario, stepped by a master as an FMU host
// steps them, reproduce run_ehss_simulation's sampled loop: the same law, filter, identifier,
// integrator calls and sensor draws.
#include "backstep/scenarios/ehss_units.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>
#include <string>

#include "backstep/scenarios/ehss_simulation.hpp"
#include "backstep/sim/trace.hpp"

namespace backstep::scenarios {
namespace {

EhssScenario modular_at_5khz(bool noise) {
  EhssScenario s = EhssScenario::defaults(EhssCase::step);
  s.design = EhssDesign::modular;
  s.sampling.sample_rate_hz = 5000.0;
  s.sampling.noise = noise;
  s.sampling.seed = 7;
  s.simulation.duration_s = 0.1;
  s.simulation.output_step_s = 1.0 / s.sampling.sample_rate_hz;
  return s;
}

struct Mismatch {
  double worst = 0.0;
  std::string where;
};

// The loop of the two units against the runner's trace, column by column, relative to each
// column's largest |value|.
Mismatch compare_units_with_runner(const EhssScenario& s) {
  sim::MemoryTrace trace;
  const EhssRunResult result = run_ehss_simulation(s, trace);
  EXPECT_TRUE(result.outcome.completed) << result.outcome.failure;
  EhssPlantUnit plant(s);
  EhssControllerUnit controller(s);
  const char* states[5] = {"x_L", "v_L", "P_L", "x_v", "v_v"};
  Mismatch mismatch;
  auto check = [&](const std::string& column, std::size_t row, double got) {
    const std::size_t c = trace.column(column);
    double scale = 1e-300;
    for (const auto& r : trace.rows()) scale = std::max(scale, std::abs(r[c]));
    const double error = std::abs(got - trace.rows()[row][c]) / scale;
    if (error > mismatch.worst) mismatch = {error, column + " at row " + std::to_string(row)};
  };
  for (std::size_t k = 0; k < trace.rows().size(); ++k) {
    const double t = static_cast<double>(k) / s.sampling.sample_rate_hz;
    const EhssControllerReport& report = controller.sample(t, plant.measured());
    for (int i = 0; i < 5; ++i) check(states[i], k, plant.state()(i));
    check("u", k, report.applied_command_m);
    check("b2_hat", k, report.estimates[6]);
    check("b2_sd", k, report.identification[6]);
    if (k + 1 < trace.rows().size()) plant.step(report.applied_command_m);
  }
  return mismatch;
}

TEST(EhssUnits, TheControllerAndPlantUnitsReproduceTheSampledLoopWithoutNoise) {
  const Mismatch m = compare_units_with_runner(modular_at_5khz(false));
  EXPECT_LE(m.worst, 1e-12) << m.where;
}

TEST(EhssUnits, TheControllerAndPlantUnitsReproduceTheSampledLoopWithNoise) {
  const Mismatch m = compare_units_with_runner(modular_at_5khz(true));
  EXPECT_LE(m.worst, 1e-12) << m.where;
}

// The controller unit reads one measurement per sample: a second conversion for the identifier
// is refused, naming the field, rather than silently fed the first.
TEST(EhssUnits, TheControllerUnitRefusesASeparateIdentifierReading) {
  EhssScenario s = modular_at_5khz(true);
  s.modular.identifier_reading = EhssIdentifierReading::separate;
  try {
    EhssControllerUnit controller(s);
    FAIL() << "a separate identifier reading was accepted";
  } catch (const std::invalid_argument& error) {
    EXPECT_EQ(std::string(error.what()).rfind("controller.modular.identifier_reading", 0), 0u) << error.what();
  }
  s.modular.identifier_reading = EhssIdentifierReading::shared;
  EXPECT_NO_THROW(EhssControllerUnit{s});
}

}  // namespace
}  // namespace backstep::scenarios
