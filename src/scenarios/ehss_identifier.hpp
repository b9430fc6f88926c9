// The modular design's identifier as a scenario configures it: shared by the closed-loop runner
// and by identification from a log (a private header of backstep::ehss_simulation).
#pragma once

#include <vector>

#include <Eigen/Core>

#include "backstep/ehss/model.hpp"
#include "backstep/parameter_identifier.hpp"
#include "backstep/scenarios/ehss_simulation.hpp"

namespace backstep::scenarios::detail {

/// ϑ = [θ; b2, b3, b5] around the nominal values (or, for the oracle, the rig's true values
/// held), the scenario's sensors with their σ, equation errors from the sensors' σ.
ParameterIdentifier<ehss::ControllerModel> make_ehss_identifier(const EhssScenario& s,
                                                                const ehss::ControllerModel& model);

/// |x̄| (per unit) beyond which the real plant no longer follows the model: the spool's stroke
/// less the modular design's saturation margin; +∞ elsewhere.
ehss::ControllerModel::State ehss_model_limit(const EhssScenario& s, const ehss::ControllerModel& model);

/// Each estimate of ϑ with its name, σ, the rig's true value (`truth`; NaN where unknown) and
/// whether it ended on its box's bound.
std::vector<EhssEstimateSummary> ehss_estimate_summaries(const ParameterIdentifier<ehss::ControllerModel>& identifier,
                                                         const Eigen::Matrix<double, 9, 1>& truth);

}  // namespace backstep::scenarios::detail
