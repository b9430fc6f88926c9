// One EHSS run as data: the reference, the rig (plant kind and parameters), what the controller
// believes, the design and its tuning, the sampling and the simulation settings; its defaults,
// its rules (find_ehss_scenario_problem) and the front ends' limits.
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <string>

#include "backstep/ehss/parameters.hpp"
#include "backstep/scenarios/ehss_designs.hpp"
#include "backstep/scenarios/ehss_sampling.hpp"
#include "backstep/sim/simulate.hpp"

namespace backstep::scenarios {

/// The references: the thesis' prefiltered 0.1 m step, or a sine A sin(ωt) (the thesis':
/// 0.1 sin(t) m).
enum class EhssCase { step, sine };

constexpr double kStepHeight_m = 0.1;
constexpr double kStepPrefilterBandwidth_rad_s = 52.3;
constexpr int kStepPrefilterOrder = 6;
constexpr double kSineAmplitude_m = 0.1;
constexpr double kSineFrequency_rad_s = 1.0;

/// The thesis plant (orifice by the sign of x_v, optional extra effects) or exactly the
/// controller's model class with the true parameters.
enum class EhssPlantKind { real, matched };
/// One EHSS run: reference, controller and design, plant, sampling, simulation settings.
/// Scenario files (ehss_scenario_file.hpp) hold every member but modes_interval_s.
struct EhssScenario {
  EhssCase reference_case = EhssCase::step;  ///< the reference
  /// The sine case's A and ω (the step case refuses other values than these defaults): a
  /// faster sine excites the load's inertia, which identification needs (docs/identification.md).
  double sine_amplitude_m = kSineAmplitude_m;
  double sine_frequency_rad_s = kSineFrequency_rad_s;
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
  sim::SimulationOptions simulation;  ///< duration, output step, CVODE tolerances

  /// The thesis cases: 0.1 m step (6th-order prefilter, ω = 52.3 rad/s) over 2 s, or
  /// 0.1 sin(t) m over 10 s; rtol 1e-8, atol 1e-10, 1 ms output grid.
  static EhssScenario defaults(EhssCase reference_case);
};

/// Sets the modular design up to identify the rig while it tracks: the identifier regresses on a
/// second conversion of each sensor (EhssIdentifierReading::separate), and the Kalman filter's
/// model-error intensity for P_L is 0.01 per-unit² per s instead of 1, so that the law answers
/// less of the pressure sensor's noise (docs/identification.md, "Identifying and tracking").
/// Needs a drive that converts each sensor twice per control period; leaves every other field.
/// scenarios/modular-identify-5khz.toml is this on the defaults, modular at 5 kHz with noise.
void set_up_to_identify(EhssScenario& scenario);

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

}  // namespace backstep::scenarios
