// The EHSS closed loop as a scenario to run: thesis plant (or the matched plant), the adaptive
// tuning-function controller on the per-unit model, a reference case, CVODE settings. Compiled
// once in src/ (library backstep::ehss_simulation) so front ends stay light.
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "backstep/ehss/parameters.hpp"
#include "backstep/ehss/plant.hpp"
#include "backstep/sim/sampled_loop.hpp"
#include "backstep/sim/simulate.hpp"
#include "backstep/sim/trace.hpp"

namespace backstep::sim {

/// The thesis' references: the prefiltered 0.1 m step or 0.1 sin(t) m.
enum class EhssCase { step, sine };
/// The adaptive tuning-function controller (γ = 0: non-adaptive backstepping on the nominal
/// model) or the PID baseline.
enum class EhssControllerKind { tuning_functions, pid };
/// The thesis plant (orifice by the sign of x_v, optional extra effects) or exactly the
/// controller's model class with the true parameters.
enum class EhssPlantKind { real, matched };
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

/// The controller as an ODE (sample_rate_hz = 0, the thesis' setting) or as it runs on a DSP:
/// sampled at sample_rate_hz on noisy measurements, estimates updated by forward Euler at the
/// samples, the command held between samples and applied delay_samples samples late.
struct EhssSampling {
  double sample_rate_hz = 0.0;  ///< 0: continuous
  int delay_samples = 0;       ///< u computed at t_k is applied from t_{k+D}
  bool noise = false;           ///< the default sensor noise (default_sensor_noise) × noise_scale
  double noise_scale = 1.0;     ///< factor on the default noise's σ
  /// Per measured state (x_L, v_L, P_L, x_v, v_v), a factor on that sensor's σ (0: that sensor
  /// is exact). Which sensor's noise the tracking error comes from is the sensor specification;
  /// the Kalman filter is designed for the full default σ × noise_scale whatever these are.
  std::array<double, 5> noise_channel_scale{1.0, 1.0, 1.0, 1.0, 1.0};
  std::uint64_t seed = 0;       ///< of the noise
  /// Which states a sampled controller reads (x_L, v_L, P_L, x_v, v_v): by default what a servo
  /// drive has, the position, the load pressure and the spool position; the designs with a
  /// Kalman filter estimate the rest (the thesis design reads every state: it needs all five).
  std::array<bool, 5> sensors{true, false, true, true, false};
  /// Resolution of the position sensor (m; an encoder's count), 0 = none. Applied with or
  /// without noise.
  double position_resolution_m = 1e-6;
  /// What integrates the rig between samples: ARKODE's explicit Runge–Kutta method, or CVODE's
  /// BDF (continuous runs always use CVODE). The tolerances are simulation.cvode's either way.
  sim::PieceIntegrator integrator = sim::PieceIntegrator::arkode;
  bool sampled() const { return sample_rate_hz > 0.0; }  ///< a sample rate is set
};

/// The default sensor noise, σ of one sample: x_L 1 µm, v_L 1 mm/s, P_L 0.1 % of the (nominal)
/// supply pressure, x_v 1 µm, v_v 1 mm/s.
ehss::PhysicalState default_sensor_noise(const ehss::PhysicalParameters& nominal);

/// A run is stopped as diverged when |e| exceeds this (half the references' amplitude)...
constexpr double kDivergedTrackingError_m = 0.05;
/// ...or |P_L| reaches this fraction of the plant's supply pressure.
constexpr double kDivergedLoadPressureFraction = 0.95;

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

/// The modular design's tuning (`modular`, sampled runs): a backstepping law with the estimates
/// as inputs and nonlinear damping, a least-squares identifier of the plant's parameters
/// (ParameterIdentifier) at the sample rate, and optionally the robust design's Kalman filter on
/// the law's state. Gains in the per-unit model, rates in 1/s.
struct EhssModularTuning {
  /// Nonlinear damping κ_x Σ(∂α_{i−1}/∂x_k)² of steps 1..5. It sets the law's fastest modes:
  /// the robust design's 0.3 makes the sampled loop unstable on ±20 % plants whose parameters
  /// the identifier has found (docs/sampled-data.md).
  std::array<double, 5> kappa_x{0, 0.1, 0.1, 0.1, 0.1};
  /// λ of the identifier's filters λ/(s + λ) (rad/s).
  double filter_rate_rad_s = 300.0;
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
};

/// What the modular design's law reads as the parameters: the identifier's estimates, or the
/// simulated rig's true values (the oracle baseline: nothing adapts).
enum class EhssEstimates { identified, truth };

/// The adaptive design: `thesis` (Γ = γ diag(Θ_nom²), γ_k = γ ϱ_k,nom², no projection or
/// damping: the reproduction of the thesis, which works only as an ODE) or `robust` (see
/// robust_design_gains: adaptation rates chosen by the sampled-data mode analysis, projection,
/// nonlinear damping, and, when sampled, a Kalman filter on the measurements).
enum class EhssDesign { thesis, robust, modular };

/// One EHSS run: reference, controller and design, plant, sampling, simulation settings.
/// Scenario files (ehss_scenario_file.hpp) hold every member but modes_interval_s.
struct EhssScenario {
  EhssCase reference_case = EhssCase::step;  ///< the reference
  EhssControllerKind controller_kind = EhssControllerKind::tuning_functions;  ///< the law
  /// The PID baseline's gains (used when controller_kind = pid).
  PidGains pid = PidGains::tuned_for(ehss::PhysicalParameters::thesis_table_4_2().nominal());
  EhssDesign design = EhssDesign::thesis;  ///< the adaptive design
  EhssRobustTuning robust;  ///< the robust design's tuning (used when design = robust)
  EhssModularTuning modular;  ///< the modular design's tuning (used when design = modular)
  EhssEstimates estimates = EhssEstimates::identified;  ///< the modular design's parameters
  std::array<double, 5> c{100.0, 100.0, 50.0, 50.0, 50.0};  ///< gains c1..c5 (1/s)
  /// Scales the design's adaptation rates (thesis: Γ = γ diag(Θ_nom²), γ_k = γ ϱ_k,nom²).
  /// γ = 0: no adaptation.
  double gamma = 1.0;
  EhssPlantKind plant = EhssPlantKind::real;  ///< the simulated plant's equations
  /// Which implementation runs the design's law: its generated closed form (the dual-number
  /// core where the controller's model is not the default one the laws were generated for), or
  /// the dual-number core.
  ControllerPath controller_path = ControllerPath::closed_form;
  /// The simulated plant's parameters.
  ehss::PhysicalParameters plant_parameters = ehss::PhysicalParameters::thesis_table_4_2();
  /// What the controller believes (its β, x3 and initial estimates): the thesis' "*" set.
  ehss::PhysicalParameters controller_nominal =
      ehss::PhysicalParameters::thesis_table_4_2().nominal();
  /// Extra plant effects for the real plant (ignored by the matched plant).
  double spool_stroke_limit_m = 0.0;        ///< 0 = none
  double viscous_friction_n_s_per_m = 0.0;  ///< B of B v_L
  double coulomb_friction_n = 0.0;          ///< F_c of F_c tanh(v_L / v_c)
  /// Saturation of the spool command, |u| ≤ limit (m), as a valve driver's; 0 = none.
  double spool_command_limit_m = 0.0;
  EhssSampling sampling;         ///< continuous by default
  /// > 0: linearize the continuous closed loop every this many seconds of the run and report
  /// its modes (EhssRunResult::modes); continuous runs of the adaptive controller only.
  double modes_interval_s = 0.0;
  SimulationOptions simulation;  ///< duration, output step, CVODE tolerances

  /// The thesis cases: 0.1 m step (6th-order prefilter, ω = 52.3 rad/s) over 2 s, or
  /// 0.1 sin(t) m over 10 s; rtol 1e-8, atol 1e-10, 1 ms output grid.
  static EhssScenario defaults(EhssCase reference_case);
};

constexpr double kStepHeight_m = 0.1;
constexpr double kStepPrefilterBandwidth_rad_s = 52.3;
constexpr int kStepPrefilterOrder = 6;
constexpr double kSineAmplitude_m = 0.1;
constexpr double kSineFrequency_rad_s = 1.0;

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

/// The sensors' names, in the state's order: x_L, v_L, P_L, x_v, v_v.
const std::array<const char*, 5>& ehss_sensor_names();
/// Every sensor.
constexpr std::array<bool, 5> kEveryEhssSensor{true, true, true, true, true};

/// What a run did: how it ended and its metrics over the rows written.
struct EhssRunResult {
  SimulationOutcome outcome;  ///< completed, or the failure and when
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

/// What is wrong with a scenario: the field, named as in a scenario file ("plant.mass_kg",
/// "controller.c", "sampling.noise", "simulation.cvode.max_order"), and why.
struct EhssScenarioProblem {
  std::string field;    ///< dotted, as a scenario file's key (the schema's id of the field)
  std::string message;  ///< why, without the field's name; run_ehss_simulation throws "field: message"
};

/// The first reason run_ehss_simulation would refuse the scenario, or std::nullopt.
std::optional<EhssScenarioProblem> find_ehss_scenario_problem(const EhssScenario& scenario);

/// The front ends' limit on a run's rows (t = 0 and every output time): the default, and the
/// largest a caller may set (SimulationOptions::kMaxIntervals).
constexpr long long kDefaultMaxRows = 10'000'000;
constexpr long long kMaxRowsLimit = 1'000'000'000'000'000;

/// The front ends' limit on a sampled run's samples: the default (a 1000 s run at 100 kHz), and
/// the largest a caller may set. Checked before the run, like the rows: a sample rate of 1e12 Hz
/// is refused at once instead of running for weeks.
constexpr long long kDefaultMaxSamples = 100'000'000;
constexpr long long kMaxSamplesLimit = 1'000'000'000'000'000;

/// Limits of single fields, the same from every front end (find_ehss_scenario_problem): γ > 0
/// beyond these leaves Γ = γ·diag(Θ_nom²), or the 1/Γ of the Lyapunov function, outside what a
/// double holds for the thesis' parameters; the delay ring holds kMaxDelaySamples + 1 commands;
/// a seed is a TOML integer (signed 64 bits), so that every scenario can be written to a file.
constexpr long long kMaxDelaySamples = 1'000'000;
constexpr double kMinGamma = 1e-100;
constexpr double kMaxGamma = 1e100;
constexpr std::uint64_t kMaxSeed = 9'223'372'036'854'775'807ULL;  // 2^63 - 1

/// Why the scenario's sampled run would take more than `max_samples` samples, or std::nullopt
/// (also for a continuous run, and for a duration or rate find_ehss_scenario_problem refuses).
std::optional<std::string> find_sample_limit_problem(const EhssScenario& scenario, long long max_samples);

/// Why the scenario's run would give more than `max_rows` rows ("a duration of 2 s at an output
/// step of 1e-12 s would write 2e+12 rows, more than the limit of 10000000: ..."), or
/// std::nullopt. A duration or output step that is not positive and finite is left to
/// find_ehss_scenario_problem.
std::optional<std::string> find_row_limit_problem(const EhssScenario& scenario, long long max_rows);

/// Runs the scenario, writing the header and one row per output time to `sink`. Throws
/// std::invalid_argument "field: why" for a bad scenario (before writing anything); a failing simulation
/// returns with outcome.completed = false, the rows until then written.
EhssRunResult run_ehss_simulation(const EhssScenario& scenario, TraceSink& sink);

}  // namespace backstep::sim
