// What a run of an EHSS scenario gives: its outcome and metrics, the modes and the estimates
// when asked for, the trace's columns, and when a run counts as diverged.
#pragma once

#include <array>
#include <string>
#include <vector>

#include "backstep/scenarios/ehss_sampling.hpp"
#include "backstep/sim/simulate.hpp"

namespace backstep::scenarios {

/// A run is stopped as diverged when |e| exceeds this (half the references' amplitude)...
constexpr double kDivergedTrackingError_m = 0.05;
/// ...or |P_L| reaches this fraction of the plant's supply pressure.
constexpr double kDivergedLoadPressureFraction = 0.95;

/// The linearized continuous closed loop at one time of a run (sim/linearization.hpp).
struct EhssModeSample {
  double t = 0.0;                  ///< time of the linearization (s)
  double fastest_rad_s = 0.0;       ///< |λ| of the fastest decaying mode
  double fastest_damping = 0.0;     ///< its damping ratio
  double max_stable_period_s = 0.0; ///< min over decaying modes of 2|Re λ|/|λ|² (Euler bound)
  /// The largest period at which the sampled-data loop linearized here (zero-order hold,
  /// Euler estimates) gains no growing mode (SampledLinearization::largest_stable_period).
  double sampled_max_stable_period_s = 0.0;
  double limiting_real = 0.0, limiting_imag = 0.0;  ///< the mode that sets it (rad/s)
  int growing_modes = 0;  ///< modes of the continuous loop with Re λ > 0
};

/// One identified parameter at the end of a run, per unit (docs/ehss-model.md).
struct EhssEstimateSummary {
  std::string name;      ///< "theta1" ... "theta6", "b2", "b3", "b5"
  double value = 0.0;    ///< the final estimate
  double sd = 0.0;       ///< its standard deviation from the identifier's covariance
  double truth = 0.0;    ///< the value the model defines for the simulated rig
  bool at_bound = false; ///< the estimate ended on its box's bound
};

/// What a run did: how it ended and its metrics over the rows written.
struct EhssRunResult {
  sim::SimulationOutcome outcome;  ///< completed, or the failure and when
  long rows = 0;              ///< rows written (t = 0 included)
  /// The adaptive law ran on generated closed-form code (else the dual-number core, or PID).
  bool generated_law = false;
  double wall_time_s = 0.0;   ///< of the whole run
  double max_abs_error_m = 0.0;            ///< max |e|
  double rms_error_m = 0.0;                ///< RMS e
  double final_abs_error_m = 0.0;          ///< |e| of the last row
  double peak_abs_u_m = 0.0;               ///< max |u|
  double peak_abs_load_pressure_pa = 0.0;  ///< max |P_L|
  double settling_time_s = 0.0;  ///< last time |e| > 2 % of the step; NaN for the sine
  double rms_error_after_2s_m = 0.0;  ///< RMS e over t ≥ 2 s (NaN when the run is shorter)
  std::vector<EhssModeSample> modes;  ///< when the scenario asked for them
  /// The modular design's parameters ϑ = [θ1..θ6, b2, b3, b5] (per unit) at the end of the run.
  std::vector<EhssEstimateSummary> estimates;
};

/// The trace's columns (SI units; z in the controller's per-unit coordinates). A sampled run
/// adds ehss_sampled_columns().
std::vector<std::string> ehss_trace_columns();
/// The PID baseline's trace columns: t, y_r, x_L, v_L, P_L, x_v, v_v, u, e, e_integral.
std::vector<std::string> ehss_pid_trace_columns();
/// What a sampled run adds: u_computed (the last sample's command, before delay and
/// saturation; u is the applied one) and the last sample's measurements of the measured states
/// (x_L_meas, ... v_v_meas).
std::vector<std::string> ehss_sampled_columns(const std::array<bool, 5>& sensors = kEveryEhssSensor);
/// What the modular design adds: the σ of each identified parameter (theta1_sd ... b5_sd) and
/// b5_hat (1/rho5_hat).
std::vector<std::string> ehss_modular_columns();
/// What it adds after those with controller.modular.identifier_reading = "separate": the
/// identifier's own reading of the measured states (x_L_meas2, ... v_v_meas2).
std::vector<std::string> ehss_second_reading_columns(const std::array<bool, 5>& sensors = kEveryEhssSensor);

}  // namespace backstep::scenarios
