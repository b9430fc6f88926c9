// The 10 s sine case of run_ehss_simulation, assembled from the same library pieces
// (backstep/scenarios/ehss_closed_loop.hpp), for benchmarks and the peer test that call the closed
// loop's rhs directly. test_casadi_peer checks that it reproduces run_ehss_simulation's trace.
#pragma once

#include "backstep/ehss/fast_controller.hpp"
#include "backstep/scenarios/ehss_closed_loop.hpp"

namespace backstep::bench {

using ehss::ControllerModel;
using ehss::FastController;
using GenericEhssController = scenarios::EhssGenericController;
using SineClosedLoop = scenarios::EhssClosedLoop<FastController>;

struct EhssSineCase {
  scenarios::EhssScenario scenario = scenarios::EhssScenario::defaults(scenarios::EhssCase::sine);
  ControllerModel model{scenario.controller_nominal, ehss::Scaling{}};
  ControllerModel::Parameters nominal = model.nominal_parameters();
  AnyReference reference = scenarios::model_reference(scenario, model.scaling().length_m);
  FastController::Gains gains = scenarios::normalized_gains(scenario.c, scenario.gamma, nominal);
  FastController fast{model, reference, gains};
  GenericEhssController generic{model, reference, gains};
  SineClosedLoop loop = scenarios::make_closed_loop(fast, scenarios::make_plant(scenario), model);

  /// At rest with the nominal estimates and Q = 0, as run_ehss_simulation starts.
  SineClosedLoop::Vector initial_state() const { return scenarios::initial_state(loop, model); }
};

}  // namespace backstep::bench
