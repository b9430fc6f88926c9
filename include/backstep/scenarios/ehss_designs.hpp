// The EHSS controllers a scenario can run and their tunings: the tuning-function law and the
// PID baseline; the adaptive designs (thesis, robust, modular), their tunings in the per-unit
// model, and which implementation of the law runs.
#pragma once

#include <array>

#include "backstep/ehss/parameters.hpp"

namespace backstep::scenarios {

/// The adaptive tuning-function controller (γ = 0: non-adaptive backstepping on the nominal
/// model) or the PID baseline.
enum class EhssControllerKind { tuning_functions, pid };
/// Which implementation of the same law runs the loop.
enum class ControllerPath { closed_form, dual_numbers };

/// A PID position loop on the spool command, u = sat(Kp e + Ki ∫e + Kd ė), e = y_r - x_L,
/// with the command limited to ±spool_limit_m as a real valve driver would.
struct PidGains {
  double kp_m_per_m = 0.0;    ///< Kp, m of spool per m of error
  double ki_m_per_m_s = 0.0;  ///< Ki, m of spool per m·s of error
  double kd_m_s_per_m = 0.0;  ///< Kd, m of spool per m/s of error
  double spool_limit_m = 0.0; ///< the command limit
  /// Tuned from the nominal valve-to-velocity gain K_v = C* √P_s / S* (m/s per m of spool):
  /// crossover ω_c = Kp K_v = 60 rad/s (a quarter of the valve's 255 rad/s, far below the
  /// ≈1840 rad/s hydraulic mode), integral corner at ω_c/10, no derivative action (the
  /// hydraulic mode would amplify it), spool limited to ±5 mm.
  static PidGains tuned_for(const ehss::PhysicalParameters& nominal);
};

/// The robust design's tuning, in the per-unit model. The adaptation rates are the thesis
/// normalization scaled down until the sampled-data linearization of the loop along the default
/// step (SampledLinearization::largest_stable_period) allows well over the 5 kHz period; θ3 and
/// b3, whose normalized gains are ~1e3 times the others', get 1e-3 of the common factor. With
/// the damping below, the damping rather than the rates sets the loop's largest stable sample
/// period (docs/sampled-data.md).
struct EhssRobustTuning {
  /// Γ_jj = γ·rate_j·Θ_nom,j² (θ1..θ6, b2, b3), γ_k = γ·rate_k·ϱ_k,nom² (ϱ2, ϱ3, ϱ5).
  std::array<double, 8> theta_rate{1e-3, 1e-3, 1e-6, 1e-3, 1e-3, 1e-3, 1e-3, 1e-6};
  std::array<double, 3> rho_rate{1e-3, 1e-6, 1e-3};
  /// Nonlinear damping. κ_x Σ(∂α_{i−1}/∂x_k)² does not scale with Γ, so it is what makes the
  /// slowly adapting loop robust to the parameter errors it starts with; a larger gain shortens
  /// the largest stable sample period (0.3 and what larger gains do: docs/sampled-data.md).
  /// κ_w z_i w_iᵀΓw_i acts with Γ and is small at these rates.
  std::array<double, 5> kappa_w{0.3, 0.3, 0.3, 0.3, 0.3};
  std::array<double, 5> kappa_theta{0, 0, 0, 0, 0};
  std::array<double, 5> kappa_x{0, 0.3, 0.3, 0.3, 0.3};
  /// Each estimate stays within [1/box, box] × its nominal value (same sign): wide enough for
  /// every ±20 % plant of the robustness study, narrow enough that no b̂ approaches 0.
  double box = 3.0;
  /// Kalman filter: model-error intensity per state (per-unit² per second). Position and spool
  /// position follow exact kinematics (ẋ0 = ω0 x1, ẋ3 = ω0 x4); the pressure's is the size of
  /// a 20 % error in θ3 at the sine's velocity: trusting the model more trades robustness for
  /// the nominal error (docs/sampled-data.md).
  std::array<double, 5> process_noise{1e-12, 1e-5, 1.0, 1e-10, 1e-2};
};

/// What the modular design's identifier regresses on: the reading the law reads (`shared`, one
/// conversion of each sensor per sample) or a second conversion within the sample period whose
/// noise is its own (`separate`). The loop answers the noise of what the law reads, and an
/// identifier that regresses on that same noise is biased by the answer (docs/identification.md).
enum class EhssIdentifierReading { shared, separate };

/// The modular design's tuning (`modular`, sampled runs): a backstepping law with the estimates
/// as inputs and nonlinear damping, a least-squares identifier of the plant's parameters
/// (ParameterIdentifier) at the sample rate, and optionally the robust design's Kalman filter on
/// the law's state. Gains in the per-unit model, rates in 1/s.
struct EhssModularTuning {
  /// Nonlinear damping κ_x Σ(∂α_{i−1}/∂x_k)² of steps 1..5. It sets the law's fastest modes:
  /// the robust design's 0.3 makes the sampled loop unstable on ±20 % plants whose parameters
  /// the identifier has found (docs/sampled-data.md).
  std::array<double, 5> kappa_x{0, 0.1, 0.1, 0.1, 0.1};
  /// λ of the identifier's filters λ/(s + λ) (rad/s): fast enough to find a ±20 % plant within a
  /// few milliseconds on the drive's sensors, where the nominal law may be unstable; above
  /// about 1000 rad/s the filtered noise biases b̂2 (docs/identification.md).
  double filter_rate_rad_s = 800.0;
  /// The prior's standard deviation, a fraction of each nominal parameter (γ² scales the
  /// covariance: γ = 0 freezes the estimates).
  double prior_sd = 0.3;
  /// Random-walk intensity of each parameter, (fraction of nominal)² per second.
  double drift_per_s = 0.0;
  /// Equation error of y_i: this factor × λ × the sensor's σ (the default noise's when a run has
  /// none, so that the identifier does not depend on the scenario's noise).
  double equation_sd_factor = 10.0;
  /// Each estimate stays within [1/box, box] × its nominal value (same sign).
  double box = 3.0;
  /// Smooth the law's state with the robust design's Kalman filter (EhssRobustTuning::process_noise).
  /// Required when a sensor is missing (the filter estimates that state).
  bool state_filter = true;
  /// A sample whose measured spool position is within this fraction of the stroke limit (or
  /// whose command was at its limit) is not used for identification (0..1).
  double saturation_margin = 0.02;
  /// The identifier's reading of the sensors (EhssIdentifierReading).
  EhssIdentifierReading identifier_reading = EhssIdentifierReading::shared;
};

/// What the modular design's law reads as the parameters: the identifier's estimates, or the
/// simulated rig's true values (the oracle baseline: nothing adapts).
enum class EhssEstimates { identified, truth };

/// The adaptive design: `thesis` (Γ = γ diag(Θ_nom²), γ_k = γ ϱ_k,nom², no projection or
/// damping: the reproduction of the thesis, which works only as an ODE) or `robust` (see
/// robust_design_gains: adaptation rates chosen by the sampled-data mode analysis, projection,
/// nonlinear damping, and, when sampled, a Kalman filter on the measurements).
enum class EhssDesign { thesis, robust, modular };

}  // namespace backstep::scenarios
