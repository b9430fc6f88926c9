// A validated scenario turned into the parts of its run, each built once (ehss_run_parts.cpp):
// rig → plant, sensors → measurement model, design → controller stack, sampling → loop, and
// what the trace writes. The runners take the parts and never read the scenario (a private
// header of backstep::ehss_simulation).
#pragma once

#include <array>
#include <optional>
#include <string>
#include <vector>

#include "backstep/ehss/model.hpp"
#include "backstep/ehss/plant.hpp"
#include "backstep/parameter_identifier.hpp"
#include "backstep/reference.hpp"
#include "backstep/scenarios/ehss_closed_loop.hpp"
#include "backstep/scenarios/ehss_scenario.hpp"
#include "backstep/sim/kalman_filter.hpp"
#include "backstep/sim/measurement_model.hpp"
#include "backstep/sim/sampled_loop.hpp"
#include "backstep/sim/simulate.hpp"

namespace backstep::scenarios::runner {

using ehss::ControllerModel;

/// The rig the run simulates, and what the checks and the estimates' truth know of it.
struct RigParts {
  ehss::Plant plant;
  ControllerModel::Parameters true_parameters;  ///< the rig's ϑ in the controller's coordinates
  double supply_pressure_pa;                    ///< P_s: the divergence verdict's scale
};

/// The controller stack of the design: the law's gains, and what runs beside the law.
struct ControllerParts {
  EhssControllerKind kind;
  ControllerPath path;
  EhssGains gains;             ///< of the tuning-function law (any design)
  PidGains pid;                ///< of the PID baseline
  bool lyapunov_trace;         ///< V in the trace is the adaptive one (Γ > 0, a tuning-function design)
  double continuous_command_limit;  ///< the command limit inside the ODE (model units; +∞: none)
  /// The Kalman filter, where the design or a missing sensor needs one.
  std::optional<sim::StrictFeedbackKalmanFilter<ControllerModel>> filter;
  /// The modular design's identifier, and the measured levels beyond which a sample teaches it
  /// nothing (the stroke).
  std::optional<ParameterIdentifier<ControllerModel>> identifier;
  ControllerModel::State model_limit;
};

/// The sampled loop: the sensors and the loop's options.
struct SampledParts {
  sim::MeasurementModel<5> measurement;
  sim::SampledDataOptions options;
  ControllerModel::State state_limit;  ///< |x̄| bounds of the divergence verdict
  /// The states with a sensor (the measured columns of the trace).
  const std::array<bool, 5>& sensors() const { return measurement.options().measured; }
};

/// What the trace writes and how its rows are judged.
struct TraceParts {
  std::vector<std::string> columns;
  double settle_band_m;          ///< |e| of "settled" (NaN: the case does not settle)
  double applied_command_limit_m;  ///< the limit of the command the plant receives (+∞: none)
  double modes_interval_s;       ///< 0: no mode analysis
};

struct RunParts {
  ControllerModel model;
  AnyReference reference;
  RigParts rig;
  ControllerParts controller;
  std::optional<SampledParts> sampled;  ///< empty for a continuous run
  TraceParts trace;
  sim::SimulationOptions simulation;
};

/// The parts of a scenario find_ehss_scenario_problem accepts.
RunParts assemble_run(const EhssScenario& s);

/// The sensors of a sampled scenario, in the controller's per-unit coordinates (shared with
/// identification from a log).
sim::MeasurementModel<5> make_measurement(const EhssScenario& s, const ControllerModel& model);

}  // namespace backstep::scenarios::runner
