// The controller's model of the EHSS: thesis eq. (4.6) as corrected in the spec, in per-unit
// coordinates, as a plant description for the generic core (0-based steps):
//
//   step 0:  ẋ0 = ω0 x1
//   step 1:  ẋ1 = b2 ω0 x2 + θ1 x0² + θ2 x1²            b2 = (S/m)(m*/S*)   unknown, > 0
//   step 2:  ẋ2 = b3 β(x2) x3 + θ3 x1 + θ4 x2           β = √(1 - P_L/P_s)  unknown b3 > 0
//   step 3:  ẋ3 = ω0 x4
//   step 4:  ẋ4 = b5 ū + θ5 x3 + θ6 x4                  b5 = ω_e²/ω0        unknown, > 0
//
// x2 is formed from the measured load pressure with the nominal ratio, x3 = (S*/m*) P_L, so the
// true S/m enters as the unknown coefficient b2 (the spec's extension covers it), and β is the
// exact √(1 - P_L/P_s) of the x_v > 0 orifice branch. The parameters (per unit):
//   θ1 = -ξ1 L/(m ω0), θ2 = -ξ2 L ω0/m, θ3 = -(S*/m*) 4β_e S/(V_t ω0), θ4 = -4β_e C_tm/V_t,
//   θ5 = -ω_e²/ω0, θ6 = -2ξ_e ω_e,   b3 = (S*/m*) 4β_e C √P_s X/(V_t L ω0²).
#pragma once

#include <array>
#include <cmath>
#include <sstream>
#include <stdexcept>

#include <Eigen/Core>

#include "backstep/dual.hpp"
#include "backstep/ehss/parameters.hpp"
#include "backstep/strict_feedback.hpp"

namespace backstep::ehss {

/// Thrown when a state leaves the region where the model's β is real (P_L ≥ P_s).
class ModelDomainError : public std::domain_error {
 public:
  using std::domain_error::domain_error;
};

/// Physical (SI) state: [x_L (m), ẋ_L (m/s), P_L (Pa), x_v (m), ẋ_v (m/s)].
using PhysicalState = Eigen::Matrix<double, 5, 1>;

class ControllerModel {
 public:
  static constexpr int n = 5;
  static constexpr int p = 6;
  static constexpr std::array<int, n> coefficient_sign{0, +1, +1, 0, +1};
  static constexpr std::array<int, p> theta_first_step{1, 1, 2, 2, 4, 4};
  using State = Eigen::Matrix<double, n, 1>;
  using Parameters = StrictFeedbackParameters<ControllerModel>;

  ControllerModel() : ControllerModel(PhysicalParameters{}.nominal(), Scaling{}) {}
  /// `nominal`: the parameters the controller believes (its β and x3 use S*, m*, P_s).
  ControllerModel(const PhysicalParameters& nominal, const Scaling& scaling)
      : nominal_(nominal), scaling_(scaling) {
    nominal_.validate();
    pressure_to_x2_ = (nominal_.ram_area_m2 / nominal_.mass_kg) /
                      (scaling_.length_m * scaling_.rate_rad_s * scaling_.rate_rad_s);
  }

  template <class S>
  S beta(int i, const std::array<S, n>& x) const {
    using std::sqrt;
    switch (i) {
      case 2: {
        const S margin = 1.0 - load_pressure(x[2]) / nominal_.supply_pressure_pa;
        if (!(margin > 0.0)) throw_domain_error(value_of(x[2]));
        return sqrt(margin);
      }
      case 4:
        return S(1.0);
      default:  // steps 0, 1, 3: the per-unit chain coefficient ω0
        return S(scaling_.rate_rad_s);
    }
  }

  template <class S>
  std::array<S, p> phi(int i, const std::array<S, n>& x) const {
    const S o(0.0);
    switch (i) {
      case 1: return {x[0] * x[0], x[1] * x[1], o, o, o, o};
      case 2: return {o, o, x[1], x[2], o, o};
      case 4: return {o, o, o, o, x[3], x[4]};
      default: return {o, o, o, o, o, o};
    }
  }

  /// θ and (b2, b3, b5) of a plant with physical parameters `plant`, in these coordinates.
  Parameters parameters_of(const PhysicalParameters& plant) const {
    const double L = scaling_.length_m, X = scaling_.spool_m, w0 = scaling_.rate_rad_s;
    const double S = plant.ram_area_m2, m = plant.mass_kg, Vt = plant.total_volume_m3;
    const double be = plant.bulk_modulus_pa, we = plant.valve_frequency_rad_s;
    const double ratio_nominal = nominal_.ram_area_m2 / nominal_.mass_kg;  // S*/m*
    Parameters out;
    out.theta << -plant.friction_position_n_per_m2 * L / (m * w0),
        -plant.friction_velocity_n_s2_per_m2 * L * w0 / m,
        -ratio_nominal * 4.0 * be * S / (Vt * w0),
        -4.0 * be * plant.leakage_m3_per_s_pa / Vt,
        -we * we / w0,
        -2.0 * plant.valve_damping * we;
    out.b << (S / m) / ratio_nominal,
        ratio_nominal * 4.0 * be * plant.flow_gain_m2_per_s_sqrt_pa *
            std::sqrt(plant.supply_pressure_pa) * X / (Vt * L * w0 * w0),
        we * we / w0;
    return out;
  }
  /// The controller's own belief: the parameters of its nominal plant.
  Parameters nominal_parameters() const { return parameters_of(nominal_); }

  // ---- coordinates ----
  State to_model(const PhysicalState& x) const {
    const double L = scaling_.length_m, X = scaling_.spool_m, w0 = scaling_.rate_rad_s;
    return State(x(0) / L, x(1) / (L * w0), x(2) * pressure_to_x2_, x(3) / X, x(4) / (X * w0));
  }
  PhysicalState to_physical(const State& x) const {
    const double L = scaling_.length_m, X = scaling_.spool_m, w0 = scaling_.rate_rad_s;
    return PhysicalState(x(0) * L, x(1) * L * w0, x(2) / pressure_to_x2_, x(3) * X, x(4) * X * w0);
  }
  /// Spool command in metres from the model's input ū.
  double spool_command_m(double u_model) const { return scaling_.spool_m * u_model; }
  /// Reference position in model units from metres.
  double position_to_model(double x_m) const { return x_m / scaling_.length_m; }

  /// k in β = √(1 - k x2): (m*/S*) L ω0² / P_s.
  double beta_coefficient() const { return 1.0 / (pressure_to_x2_ * nominal_.supply_pressure_pa); }
  /// Throws ModelDomainError unless β is real at x (P_L < P_s).
  void check_domain(const State& x) const {
    if (!(1.0 - beta_coefficient() * x(2) > 0.0)) throw_domain_error(x(2));
  }

  const PhysicalParameters& nominal() const { return nominal_; }
  const Scaling& scaling() const { return scaling_; }

 private:
  template <class S>
  S load_pressure(const S& x2) const {
    return x2 / pressure_to_x2_;
  }
  [[noreturn]] void throw_domain_error(double x2) const {
    std::ostringstream message;
    message << "EHSS controller model: load pressure P_L = " << x2 / pressure_to_x2_
            << " Pa reached the supply pressure P_s = " << nominal_.supply_pressure_pa
            << " Pa, where beta = sqrt(1 - P_L/P_s) is not real";
    throw ModelDomainError(message.str());
  }

  PhysicalParameters nominal_;
  Scaling scaling_;
  double pressure_to_x2_ = 1.0;  // (S*/m*)/(L ω0²), Pa → per-unit x2
};

}  // namespace backstep::ehss
