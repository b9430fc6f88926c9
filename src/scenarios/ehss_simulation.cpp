// The EHSS scenario runner: a validated scenario → its parts, assembled once (ehss_run_parts.hpp)
// → the run of its kind (continuous, sampled, PID; ehss_runner.hpp) → trace rows.
#include "backstep/scenarios/ehss_simulation.hpp"

#include <stdexcept>

#include "backstep/ehss/fast_controller.hpp"
#include "backstep/scenarios/ehss_closed_loop.hpp"
#include "ehss_runner.hpp"

namespace backstep::scenarios {

EhssRunResult run_ehss_simulation(const EhssScenario& s, sim::TraceSink& sink) {
  if (const auto problem = find_ehss_scenario_problem(s))
    throw std::invalid_argument(problem->field + ": " + problem->message);
  const runner::RunParts parts = runner::assemble_run(s);
  if (parts.controller.kind == EhssControllerKind::pid) return runner::run_pid(parts, sink);
  const EhssGenericController generic(parts.model, parts.reference, parts.controller.gains);
  auto run = [&](const auto& controller) {
    return parts.sampled ? runner::run_sampled(parts, controller, generic, sink)
                         : runner::run_continuous(parts, controller, generic, sink);
  };
  if (parts.controller.path == ControllerPath::dual_numbers) return run(generic);
  const ehss::FastController fast(parts.model, parts.reference, parts.controller.gains);
  EhssRunResult result = run(fast);
  result.generated_law = fast.uses_generated_law();
  return result;
}

}  // namespace backstep::scenarios
