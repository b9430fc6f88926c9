// The 10 s sine case of src/ehss_simulation.cpp, rebuilt from the same pieces
// (EhssScenario::defaults(sine), FastController on the per-unit model, the real plant behind the
// coordinate change, estimates normalized by their nominal magnitudes), because
// run_ehss_simulation keeps its ClosedLoop private and the benchmark and the peer test need to
// call ClosedLoop::rhs directly. test_casadi_peer checks that this rebuild reproduces
// run_ehss_simulation's trace.
#pragma once

#include "backstep/ehss/fast_controller.hpp"
#include "backstep/ehss/model.hpp"
#include "backstep/ehss/plant.hpp"
#include "backstep/reference.hpp"
#include "backstep/sim/closed_loop.hpp"
#include "backstep/sim/ehss_simulation.hpp"
#include "backstep/tuning_controller.hpp"

namespace backstep::bench {

using ehss::ControllerModel;
using ehss::FastController;
using GenericEhssController = TuningFunctionController<ControllerModel, AnyReference>;

/// ẋ̄ = f(x̄, ū) in the controller's per-unit coordinates: the physical plant seen through the
/// (linear) coordinate change, as run_ehss_simulation's plant_field.
struct PerUnitPlantField {
  ehss::Plant plant;
  ControllerModel model;
  ControllerModel::State operator()(const ControllerModel::State& x, double u_model) const {
    return model.to_model(plant.derivative(model.to_physical(x), model.spool_command_m(u_model)));
  }
};

using SineClosedLoop = sim::ClosedLoop<FastController, PerUnitPlantField>;

struct EhssSineCase {
  sim::EhssScenario scenario = sim::EhssScenario::defaults(sim::EhssCase::sine);
  ControllerModel model{scenario.controller_nominal, ehss::Scaling{}};
  ControllerModel::Parameters nominal = model.nominal_parameters();
  /// The per-unit reference the controller tracks: y_r = (0.1 m / L) sin(t).
  AnyReference reference = SineReference{sim::kSineAmplitude_m / model.scaling().length_m,
                                         sim::kSineFrequency_rad_s, 0.0, 0.0};
  FastController::Gains gains = normalized_gains(scenario, nominal);
  FastController fast{model, reference, gains};
  GenericEhssController generic{model, reference, gains};
  SineClosedLoop loop{fast,
                      PerUnitPlantField{ehss::Plant(scenario.plant_parameters,
                                                    ehss::PlantOptions::real()),
                                        model},
                      nominal.extended_theta().cwiseAbs(), nominal.rho().cwiseAbs()};

  /// At rest with the nominal estimates and Q = 0, as run_ehss_simulation starts.
  SineClosedLoop::Vector initial_state() const {
    return loop.pack(model.to_model(ehss::PhysicalState::Zero()), nominal.extended_theta(),
                     nominal.rho());
  }

  /// Γ = γ diag(Θ_nom²), γ_k = γ ϱ_nom,k²: each estimate adapts relative to its own magnitude.
  static FastController::Gains normalized_gains(const sim::EhssScenario& s,
                                                const ControllerModel::Parameters& nominal) {
    FastController::Gains g;
    for (int i = 0; i < 5; ++i) g.c(i) = s.c[i];
    g.Gamma = (s.gamma * nominal.extended_theta().cwiseAbs2()).asDiagonal();
    g.gamma = s.gamma * nominal.rho().cwiseAbs2();
    return g;
  }
};

}  // namespace backstep::bench
