// The sampled controller stack a scenario's parts describe, built in one place for the runner
// (ehss_run_adaptive.cpp) and the controller unit (ehss_units.cpp), so that both run the same
// one (a private header of backstep::ehss_simulation).
#pragma once

#include <utility>

#include "backstep/sim/observed_controller.hpp"
#include "backstep/sim/sampled_controller.hpp"
#include "backstep/sim/sampled_modular_controller.hpp"
#include "ehss_run_parts.hpp"

namespace backstep::scenarios::runner {

/// Calls `use(dsp)` with the law `controller` at the sample rate and what the design runs
/// beside it: the identifier (modular), the Kalman filter (where the parts have one). Returns
/// what `use` returns, which must be one type for the three stacks.
template <class Controller, class Use>
decltype(auto) with_sampled_stack(const RunParts& parts, const Controller& controller, Use&& use) {
  const ControllerParts& stack = parts.controller;
  const sim::SampledDataOptions& sampling = parts.sampled->options;
  if (stack.identifier)
    return use(sim::SampledModularController<Controller>(controller, *stack.identifier, sampling, stack.filter,
                                                         stack.model_limit));
  const ControllerModel::Parameters nominal = parts.model.nominal_parameters();
  sim::SampledTuningController<Controller> dsp(controller, nominal.extended_theta(), nominal.rho(),
                                               sampling.sample_period_s);
  if (stack.filter) return use(sim::ObservedSampledController<Controller>(std::move(dsp), *stack.filter));
  return use(std::move(dsp));
}

}  // namespace backstep::scenarios::runner
