// The physical single-rod EHSS (thesis eqs. 4.1-4.4), in SI units:
//     ẋ_L = v_L
//     m v̇_L = S P_L - f_f,           f_f = ξ1 x_L² + ξ2 v_L² [+ B v_L + F_c tanh(v_L/v_c)]
//     (V_t/4β_e) Ṗ_L = Q_L - S v_L - C_tm P_L
//     Q_L = C x_v √(P_s - sgn(x_v) P_L)                 (both spool signs)
//     ẍ_v = ω_e² (u - x_v) - 2 ξ_e ω_e ẋ_v              (second-order servo valve)
// State [x_L (m), v_L (m/s), P_L (Pa), x_v (m), v_v (m/s)], input u = spool command (m).
#pragma once

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "backstep/ehss/model.hpp"
#include "backstep/ehss/parameters.hpp"

namespace backstep::ehss {

struct PlantOptions {
  /// The orifice sees P_s - P_L for x_v > 0 and P_s + P_L for x_v < 0 (the real valve). Off:
  /// P_s - P_L for both signs, the controller's model class ("matched" plant).
  bool orifice_sign_switch = true;
  /// Spool stroke limit |x_v| ≤ limit for the flow (m); 0 = none.
  double spool_stroke_limit_m = 0.0;
  /// Extra friction beyond the thesis' ξ1 x_L² + ξ2 v_L²: viscous B v_L and Coulomb
  /// F_c tanh(v_L / v_c) (smooth, so the ODE stays differentiable).
  double viscous_friction_n_s_per_m = 0.0;
  double coulomb_friction_n = 0.0;
  double coulomb_velocity_m_s = 1e-3;

  static PlantOptions real() { return {}; }
  static PlantOptions matched() {
    PlantOptions options;
    options.orifice_sign_switch = false;
    return options;
  }
};

class Plant {
 public:
  Plant(const PhysicalParameters& parameters, const PlantOptions& options)
      : parameters_(parameters), options_(options) {
    parameters_.validate();
    if (!(options_.spool_stroke_limit_m >= 0.0) || !(options_.viscous_friction_n_s_per_m >= 0.0) ||
        !(options_.coulomb_friction_n >= 0.0) || !(options_.coulomb_velocity_m_s > 0.0))
      throw std::invalid_argument("EHSS plant options: limits and friction must be >= 0");
    // Below this pressure drop the orifice law √Δp is continued by a C¹ odd cubic, so the
    // vector field and its Jacobian stay finite when P_L approaches ±P_s.
    laminar_pressure_drop_pa_ = 1e-4 * parameters_.supply_pressure_pa;
  }

  /// ẋ for spool command u (m).
  PhysicalState derivative(const PhysicalState& x, double u_m) const {
    const PhysicalParameters& p = parameters_;
    const double position = x(0), velocity = x(1), pressure = x(2), spool = x(3),
                 spool_velocity = x(4);
    PhysicalState dx;
    dx(0) = velocity;
    dx(1) = (p.ram_area_m2 * pressure - friction_force_n(position, velocity)) / p.mass_kg;
    dx(2) = 4.0 * p.bulk_modulus_pa / p.total_volume_m3 *
            (load_flow_m3_s(spool, pressure) - p.ram_area_m2 * velocity -
             p.leakage_m3_per_s_pa * pressure);
    dx(3) = spool_velocity;
    const double we = p.valve_frequency_rad_s;
    dx(4) = we * we * (u_m - spool) - 2.0 * p.valve_damping * we * spool_velocity;
    return dx;
  }

  /// Q_L (m³/s) through the valve at spool position x_v (m) and load pressure P_L (Pa).
  double load_flow_m3_s(double spool_m, double load_pressure_pa) const {
    double opening = spool_m;
    if (options_.spool_stroke_limit_m > 0.0)
      opening = std::clamp(opening, -options_.spool_stroke_limit_m, options_.spool_stroke_limit_m);
    const double sign = (options_.orifice_sign_switch && opening < 0.0) ? -1.0 : 1.0;
    const double drop = parameters_.supply_pressure_pa - sign * load_pressure_pa;
    return parameters_.flow_gain_m2_per_s_sqrt_pa * opening * orifice_root(drop);
  }

  double friction_force_n(double position_m, double velocity_m_s) const {
    const PhysicalParameters& p = parameters_;
    return p.friction_position_n_per_m2 * position_m * position_m +
           p.friction_velocity_n_s2_per_m2 * velocity_m_s * velocity_m_s +
           options_.viscous_friction_n_s_per_m * velocity_m_s +
           options_.coulomb_friction_n * std::tanh(velocity_m_s / options_.coulomb_velocity_m_s);
  }

  const PhysicalParameters& parameters() const { return parameters_; }
  const PlantOptions& options() const { return options_; }

 private:
  // sgn(Δp) √|Δp|, exact for |Δp| ≥ δ, the C¹ odd cubic (5Δp/4 - Δp³/(4δ²))/√δ inside.
  double orifice_root(double drop_pa) const {
    const double delta = laminar_pressure_drop_pa_;
    if (drop_pa >= delta) return std::sqrt(drop_pa);
    if (drop_pa <= -delta) return -std::sqrt(-drop_pa);
    const double s = drop_pa / delta;
    return std::sqrt(delta) * (1.25 * s - 0.25 * s * s * s);
  }

  PhysicalParameters parameters_;
  PlantOptions options_;
  double laminar_pressure_drop_pa_ = 0.0;
};

}  // namespace backstep::ehss
