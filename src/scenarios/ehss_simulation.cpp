// The EHSS scenario runner: scenario → (plant, model, gains, reference) → the run of its kind
// (continuous, sampled, PID; ehss_runner.hpp) → trace rows.
#include "backstep/scenarios/ehss_simulation.hpp"

#include <stdexcept>

#include "backstep/ehss/fast_controller.hpp"
#include "backstep/scenarios/ehss_closed_loop.hpp"
#include "ehss_runner.hpp"

namespace backstep::scenarios {

EhssRunResult run_ehss_simulation(const EhssScenario& s, sim::TraceSink& sink) {
  if (const auto problem = find_ehss_scenario_problem(s))
    throw std::invalid_argument(problem->field + ": " + problem->message);
  const ehss::ControllerModel model(s.controller_nominal, ehss::Scaling{});
  const AnyReference reference = model_reference(s.reference_case, model.scaling().length_m);
  if (s.controller_kind == EhssControllerKind::pid) return runner::run_pid(s, model, reference, sink);
  const EhssGains gains = s.design == EhssDesign::robust    ? robust_design_gains(s.c, s.gamma, model.nominal_parameters(), s.robust)
                          : s.design == EhssDesign::modular ? modular_design_gains(s.c, s.modular)
                                                            : normalized_gains(s.c, s.gamma, model.nominal_parameters());
  const EhssGenericController generic(model, reference, gains);
  auto run = [&](const auto& controller) {
    return s.sampling.sampled() ? runner::run_sampled(s, controller, model, generic, sink)
                                : runner::run_continuous(s, controller, model, generic, sink);
  };
  if (s.controller_path == ControllerPath::dual_numbers) return run(generic);
  const ehss::FastController fast(model, reference, gains);
  EhssRunResult result = run(fast);
  result.generated_law = fast.uses_generated_law();
  return result;
}

}  // namespace backstep::scenarios
