// The EHSS closed loop as a scenario to run: run_ehss_simulation. Compiled once in src/
// (library backstep::ehss_simulation) so front ends stay light. The scenario is
// ehss_scenario.hpp, the result ehss_run_result.hpp.
#pragma once

#include "backstep/scenarios/ehss_run_result.hpp"
#include "backstep/scenarios/ehss_scenario.hpp"
#include "backstep/sim/trace.hpp"

namespace backstep::scenarios {

/// Runs the scenario, writing the header and one row per output time to `sink`. Throws
/// std::invalid_argument "field: why" for a bad scenario (before writing anything); a failing simulation
/// returns with outcome.completed = false, the rows until then written.
EhssRunResult run_ehss_simulation(const EhssScenario& scenario, sim::TraceSink& sink);

}  // namespace backstep::scenarios
