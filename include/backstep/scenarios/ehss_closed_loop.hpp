// The pieces of the EHSS adaptive closed loop, shared by the scenario runner
// (src/scenarios/ehss_simulation.cpp) and the benchmarks: the plant seen in the controller's per-unit
// coordinates, the normalized adaptation gains, the per-unit references, the loop itself.
#pragma once

#include <algorithm>
#include <array>
#include <limits>

#include "backstep/ehss/model.hpp"
#include "backstep/ehss/plant.hpp"
#include "backstep/reference.hpp"
#include "backstep/sim/closed_loop.hpp"
#include "backstep/scenarios/ehss_simulation.hpp"
#include "backstep/tuning_controller.hpp"

namespace backstep::scenarios {

using EhssGenericController = TuningFunctionController<ehss::ControllerModel, AnyReference>;
using EhssGains = EhssGenericController::Gains;

/// ẋ̄ = f(x̄, ū): the physical plant behind the (linear) change to per-unit coordinates, the
/// command saturated at ±command_limit (model units) as a valve driver's.
struct EhssPlantField {
  ehss::Plant plant;
  ehss::ControllerModel model;
  double command_limit = std::numeric_limits<double>::infinity();
  ehss::ControllerModel::State operator()(const ehss::ControllerModel::State& x, double u_model) const {
    const double u = std::clamp(u_model, -command_limit, command_limit);
    return model.to_model(plant.derivative(model.to_physical(x), model.spool_command_m(u)));
  }
};

template <class Controller>
using EhssClosedLoop = sim::ClosedLoop<Controller, EhssPlantField>;

/// Γ = γ diag(Θ_nom²), γ_k = γ ϱ_k,nom²: each estimate adapts relative to its own magnitude.
inline EhssGains normalized_gains(const std::array<double, 5>& c, double gamma,
                                  const ehss::ControllerModel::Parameters& nominal) {
  EhssGains gains;
  for (int i = 0; i < 5; ++i) gains.c(i) = c[i];
  gains.Gamma = (gamma * nominal.extended_theta().cwiseAbs2()).asDiagonal();
  gains.gamma = gamma * nominal.rho().cwiseAbs2();
  return gains;
}

/// The robust design's gains: c as given, rates and damping from `tuning` scaled by γ, box bounds.
inline EhssGains robust_design_gains(const std::array<double, 5>& c, double gamma,
                                     const ehss::ControllerModel::Parameters& nominal,
                                     const EhssRobustTuning& tuning = {}) {
  EhssGains gains = normalized_gains(c, gamma, nominal);
  const auto theta = nominal.extended_theta();
  const auto rho = nominal.rho();
  for (int j = 0; j < 8; ++j) {
    gains.Gamma(j, j) *= tuning.theta_rate[j];
    const double a = theta(j) / tuning.box, b = theta(j) * tuning.box;
    gains.bounds.theta_min(j) = std::min(a, b);
    gains.bounds.theta_max(j) = std::max(a, b);
  }
  for (int k = 0; k < 3; ++k) {
    gains.gamma(k) *= tuning.rho_rate[k];
    const double a = rho(k) / tuning.box, b = rho(k) * tuning.box;
    gains.bounds.rho_min(k) = std::min(a, b);
    gains.bounds.rho_max(k) = std::max(a, b);
  }
  for (int i = 0; i < 5; ++i) {
    gains.kappa_w(i) = tuning.kappa_w[i];
    gains.kappa_theta(i) = tuning.kappa_theta[i];
    gains.kappa_x(i) = tuning.kappa_x[i];
  }
  return gains;
}

/// The modular design's law: c as given, no adaptation (the identifier estimates), damping.
inline EhssGains modular_design_gains(const std::array<double, 5>& c, const EhssModularTuning& tuning = {}) {
  EhssGains gains;
  for (int i = 0; i < 5; ++i) {
    gains.c(i) = c[i];
    gains.kappa_x(i) = tuning.kappa_x[i];
  }
  gains.Gamma.setZero();
  gains.gamma.setZero();
  return gains;
}

/// The scenario's reference in the model's units (positions divided by L).
inline AnyReference model_reference(const EhssScenario& s, double length_m) {
  if (s.reference_case == EhssCase::step)
    return FilteredStepReference(kStepHeight_m / length_m, kStepPrefilterBandwidth_rad_s,
                                 kStepPrefilterOrder);
  return SineReference{s.sine_amplitude_m / length_m, s.sine_frequency_rad_s, 0.0, 0.0};
}

/// The scenario's plant: real (with its optional effects) or matched.
inline ehss::Plant make_plant(const EhssScenario& s) {
  ehss::PlantOptions options = s.plant == EhssPlantKind::matched ? ehss::PlantOptions::matched()
                                                                 : ehss::PlantOptions::real();
  if (s.plant == EhssPlantKind::real) {
    options.spool_stroke_limit_m = s.spool_stroke_limit_m;
    options.viscous_friction_n_s_per_m = s.viscous_friction_n_s_per_m;
    options.coulomb_friction_n = s.coulomb_friction_n;
  }
  return ehss::Plant(s.plant_parameters, options);
}

/// Controller and plant as one ODE, estimates normalized by their nominal magnitudes.
template <class Controller>
EhssClosedLoop<Controller> make_closed_loop(
    const Controller& controller, const ehss::Plant& plant, const ehss::ControllerModel& model,
    double command_limit = std::numeric_limits<double>::infinity()) {
  const ehss::ControllerModel::Parameters nominal = model.nominal_parameters();
  return EhssClosedLoop<Controller>(controller, EhssPlantField{plant, model, command_limit},
                                    nominal.extended_theta().cwiseAbs(), nominal.rho().cwiseAbs());
}

/// At rest, nominal estimates, Q = 0.
template <class Controller>
typename EhssClosedLoop<Controller>::Vector initial_state(const EhssClosedLoop<Controller>& loop,
                                                          const ehss::ControllerModel& model) {
  const ehss::ControllerModel::Parameters nominal = model.nominal_parameters();
  return loop.pack(model.to_model(ehss::PhysicalState::Zero()), nominal.extended_theta(), nominal.rho());
}

}  // namespace backstep::scenarios
