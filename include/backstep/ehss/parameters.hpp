// Physical parameters of the single-rod electro-hydraulic servo system (EHSS) of the thesis,
// Table 4.2, in SI units, with every ambiguity of the table resolved (docs/ehss-model.md).
#pragma once

#include <cmath>
#include <optional>
#include <stdexcept>
#include <string>

namespace backstep::ehss {

struct PhysicalParameters {
  double ram_area_m2 = 0.002;                   // S
  double total_volume_m3 = 0.001;               // V_t, cylinder and hoses
  double bulk_modulus_pa = 700e6;               // β_e
  // C_tm = 0.1 in the table has no unit; read as (L/min)/bar = 1e-3/60 m³/s per 1e5 Pa.
  double leakage_m3_per_s_pa = 0.1 * 1e-3 / 60.0 / 1e5;  // C_tm ≈ 1.667e-11
  // C = C_d w / √ρ with x_v in metres: 1 mm of spool at 21 MPa passes ≈ 41 L/min.
  double flow_gain_m2_per_s_sqrt_pa = 1.5e-4;   // C
  double supply_pressure_pa = 21e6;             // P_s
  double mass_kg = 3.3;                         // m, actuator and load
  // Table 4.2's "W = 255 rad/sec" is, by its unit, the valve's natural frequency ω_e (Table 4.1
  // calls W the area gradient, which enters only through C here).
  double valve_frequency_rad_s = 255.0;         // ω_e
  double valve_damping = 0.6;                   // ξ_e
  // The thesis' friction bound f_f = ξ1 x_L² + ξ2 ẋ_L², its regressor.
  double friction_position_n_per_m2 = 10.0;     // ξ1
  double friction_velocity_n_s2_per_m2 = 0.3;   // ξ2

  /// Table 4.2 as read in docs/ehss-model.md.
  static PhysicalParameters thesis_table_4_2() { return {}; }

  /// The controller's nominal ("*") parameters, thesis section 4.5: S* = 0.9 S,
  /// V_t* = 0.9 V_t, β_e* = 1.1 β_e, C_tm* = 0.8 C_tm, w* = 0.9 w, m* = 0.8 m, ξ_e* = 1.1 ξ_e.
  /// "w" is read as the spool area gradient of eq. (4.2), Q_L = C_d w x_v √(...), so C* = 0.9 C:
  /// the thesis writes the valve frequency as w_e (eq. 4.3), as it writes ξ_e* for its damping.
  /// P_s, ω_e, ξ1, ξ2 are taken as known.
  PhysicalParameters nominal() const {
    PhysicalParameters p = *this;
    p.ram_area_m2 *= 0.9;
    p.total_volume_m3 *= 0.9;
    p.bulk_modulus_pa *= 1.1;
    p.leakage_m3_per_s_pa *= 0.8;
    p.flow_gain_m2_per_s_sqrt_pa *= 0.9;
    p.mass_kg *= 0.8;
    p.valve_damping *= 1.1;
    return p;
  }

  /// A parameter out of its range: its name (the member's) and what it must be.
  struct Invalid {
    const char* name;         ///< the member's name, e.g. "mass_kg"
    const char* requirement;  ///< "must be positive and finite" or "must be non-negative and finite"
    double value;             ///< what it holds
  };

  /// The first parameter that is not positive and finite (the friction coefficients and the
  /// leakage may be zero), or std::nullopt when every one is in range.
  std::optional<Invalid> first_invalid() const {
    constexpr const char* kPositive = "must be positive and finite";
    constexpr const char* kNonNegative = "must be non-negative and finite";
    const struct {
      double value;
      const char* name;
      bool zero_allowed;
    } checks[] = {{ram_area_m2, "ram_area_m2", false},
                  {total_volume_m3, "total_volume_m3", false},
                  {bulk_modulus_pa, "bulk_modulus_pa", false},
                  {leakage_m3_per_s_pa, "leakage_m3_per_s_pa", true},
                  {flow_gain_m2_per_s_sqrt_pa, "flow_gain_m2_per_s_sqrt_pa", false},
                  {supply_pressure_pa, "supply_pressure_pa", false},
                  {mass_kg, "mass_kg", false},
                  {valve_frequency_rad_s, "valve_frequency_rad_s", false},
                  {valve_damping, "valve_damping", false},
                  {friction_position_n_per_m2, "friction_position_n_per_m2", true},
                  {friction_velocity_n_s2_per_m2, "friction_velocity_n_s2_per_m2", true}};
    for (const auto& check : checks) {
      const bool in_range = check.zero_allowed ? check.value >= 0.0 : check.value > 0.0;
      if (!in_range || !std::isfinite(check.value))
        return Invalid{check.name, check.zero_allowed ? kNonNegative : kPositive, check.value};
    }
    return std::nullopt;
  }

  /// Throws std::invalid_argument naming the first parameter out of range (first_invalid).
  void validate() const {
    if (const auto invalid = first_invalid())
      throw std::invalid_argument(std::string("EHSS parameter ") + invalid->name + " " + invalid->requirement);
  }
};

/// Per-unit scaling of the controller's coordinates (time stays in seconds):
///     x̄ = [x_L/L, ẋ_L/(L ω0), x3/(L ω0²), x_v/X, ẋ_v/(X ω0)],   u = X ū,   x3 = (S*/m*) P_L.
/// In SI units the z3–z4 coupling is ~1e9 s⁻¹ and the regressors span ~20 decades, which
/// defeats any adaptive integration; per unit, every chain coefficient is O(ω0).
struct Scaling {
  double length_m = 0.1;     // L
  double spool_m = 1e-3;     // X
  double rate_rad_s = 100.0; // ω0
};

}  // namespace backstep::ehss
