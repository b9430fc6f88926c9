// The EHSS closed loop as a scenario to run: thesis plant (or the matched plant), the adaptive
// tuning-function controller on the per-unit model, a reference case, CVODE settings. Compiled
// once in src/ (library backstep::ehss_simulation) so front ends stay light.
#pragma once

#include <array>
#include <string>
#include <vector>

#include "backstep/ehss/parameters.hpp"
#include "backstep/ehss/plant.hpp"
#include "backstep/sim/simulate.hpp"
#include "backstep/sim/trace.hpp"

namespace backstep::sim {

enum class EhssCase { step, sine };
enum class EhssPlantKind { real, matched };
/// Which implementation of the same law runs the loop.
enum class ControllerPath { closed_form, dual_numbers };

struct EhssScenario {
  EhssCase reference_case = EhssCase::step;
  std::array<double, 5> c{100.0, 100.0, 50.0, 50.0, 50.0};
  /// Adaptation rate: Γ = γ diag(Θ_nom²), γ_k = γ ϱ_k,nom². γ = 0: no adaptation.
  double gamma = 1.0;
  EhssPlantKind plant = EhssPlantKind::real;
  ControllerPath controller = ControllerPath::closed_form;
  /// The simulated plant's parameters.
  ehss::PhysicalParameters plant_parameters = ehss::PhysicalParameters::thesis_table_4_2();
  /// What the controller believes (its β, x3 and initial estimates): the thesis' "*" set.
  ehss::PhysicalParameters controller_nominal =
      ehss::PhysicalParameters::thesis_table_4_2().nominal();
  /// Extra plant effects for the real plant (ignored by the matched plant).
  double spool_stroke_limit_m = 0.0;
  double viscous_friction_n_s_per_m = 0.0;
  double coulomb_friction_n = 0.0;
  SimulationOptions simulation;  // duration, output step, CVODE tolerances

  /// The thesis cases: 0.1 m step (6th-order prefilter, ω = 52.3 rad/s) over 2 s, or
  /// 0.1 sin(t) m over 10 s; rtol 1e-8, atol 1e-10, 1 ms output grid.
  static EhssScenario defaults(EhssCase reference_case);
};

constexpr double kStepHeight_m = 0.1;
constexpr double kStepPrefilterBandwidth_rad_s = 52.3;
constexpr int kStepPrefilterOrder = 6;
constexpr double kSineAmplitude_m = 0.1;
constexpr double kSineFrequency_rad_s = 1.0;

struct EhssRunResult {
  SimulationOutcome outcome;
  long rows = 0;
  double wall_time_s = 0.0;
  // Over the rows written:
  double max_abs_error_m = 0.0;
  double rms_error_m = 0.0;
  double final_abs_error_m = 0.0;
  double peak_abs_u_m = 0.0;
  double peak_abs_load_pressure_pa = 0.0;
};

/// The trace's columns (SI units; z in the controller's per-unit coordinates).
std::vector<std::string> ehss_trace_columns();

/// Runs the scenario, writing the header and one row per output time to `sink`. Throws
/// std::invalid_argument for a bad scenario (before writing anything); a failing simulation
/// returns with outcome.completed = false, the rows until then written.
EhssRunResult run_ehss_simulation(const EhssScenario& scenario, TraceSink& sink);

}  // namespace backstep::sim
