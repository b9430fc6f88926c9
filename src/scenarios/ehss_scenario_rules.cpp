// The rules of an EHSS scenario: its defaults, what makes it invalid (one rule per field, named
// as a scenario file names it), the limits of a run's rows and samples, the trace's columns.
#include <algorithm>
#include <cfloat>
#include <cmath>
#include <cstdio>
#include <limits>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <string>

#include "backstep/ehss/model.hpp"
#include "backstep/scenarios/ehss_closed_loop.hpp"
#include "backstep/scenarios/ehss_scenario_schema.hpp"
#include "backstep/scenarios/ehss_simulation.hpp"
#include "backstep/sim/cvode_integrator.hpp"
#include "ehss_scenario_queries.hpp"

namespace backstep::scenarios {
namespace {

using ehss::ControllerModel;
using runner::every_sensor;

EhssScenario make_defaults(EhssCase reference_case) {
  EhssScenario s;
  s.reference_case = reference_case;
  s.simulation.duration_s = reference_case == EhssCase::step ? 2.0 : 10.0;
  s.simulation.output_step_s = 1e-3;
  s.simulation.cvode.relative_tolerance = 1e-8;
  s.simulation.cvode.absolute_tolerance = 1e-10;
  s.simulation.cvode.use_exact_jacobian = false;  // difference quotients (docs/performance.md)
  return s;
}

std::string format_number(double value) {
  std::ostringstream text;
  text << value;
  return text.str();
}

// γ > 0 must keep every entry of Γ = γ·diag(Θ_nom²) and γ_k = γ·ϱ_k,nom² a normal finite number:
// beyond that the controller refuses Γ (overflow) or adaptation silently vanishes (underflow).
std::optional<std::string> gamma_range_problem(const EhssScenario& s) {
  if (s.gamma == 0.0) return std::nullopt;
  const ControllerModel model(s.controller_nominal, ehss::Scaling{});
  const auto nominal = model.nominal_parameters();
  double lowest = 0.0, highest = DBL_MAX;
  bool zero = false;
  for (const auto& squares : {Eigen::VectorXd(nominal.extended_theta().cwiseAbs2()),
                              Eigen::VectorXd(nominal.rho().cwiseAbs2())})
    for (Eigen::Index i = 0; i < squares.size(); ++i) {
      if (!(squares(i) > 0.0)) {
        zero = true;
        continue;
      }
      lowest = std::max(lowest, DBL_MIN / squares(i));
      highest = std::min(highest, DBL_MAX / squares(i));
    }
  if (zero)
    return std::string("gamma must be 0 when a nominal parameter of Θ or ϱ is 0 (Γ = γ·Θ_nom² would not be "
                       "positive definite)");
  const auto gains = normalized_gains(s.c, s.gamma, nominal);
  bool normal = gains.Gamma.allFinite() && gains.gamma.allFinite();
  for (Eigen::Index i = 0; normal && i < gains.gamma.size(); ++i) normal = gains.gamma(i) >= DBL_MIN;
  for (Eigen::Index i = 0; normal && i < gains.Gamma.rows(); ++i) normal = gains.Gamma(i, i) >= DBL_MIN;
  if (normal) return std::nullopt;
  char text[200];
  std::snprintf(text, sizeof text,
                "gamma must be 0 or from %.3g to %.3g (Γ = γ·Θ_nom² must stay a finite normal number), got %g",
                lowest, highest, s.gamma);
  return std::string(text);
}

// What the design needs of the sensors of a sampled run (continuous runs read the exact state).
std::optional<std::string> sensors_problem(const EhssScenario& s) {
  if (!s.sampling.sampled() || every_sensor(s.sampling.sensors)) return std::nullopt;
  const auto& sensors = s.sampling.sensors;
  if (!sensors[0]) return std::string("the load position x_L must be measured (it is the tracked output)");
  if (s.controller_kind == EhssControllerKind::pid || s.design != EhssDesign::modular) return std::nullopt;
  if (!sensors[2] || !sensors[3])
    return std::string("the modular design's identifier needs P_L and x_v measured (v_L and v_v may be missing: "
                       "it reconstructs them from x_L and x_v)");
  if (!s.modular.state_filter)
    return std::string("with a sensor missing the modular design needs its state filter "
                       "(controller.modular.state_filter = true) to estimate that state");
  return std::nullopt;
}

// Each field's own rule (its sign, range, an integer's bounds), from the schema.
std::optional<EhssScenarioProblem> field_rule_problem(const EhssScenario& s) {
  EhssScenario copy = s;
  for (const EhssField& field : ehss_scenario_fields(copy))
    if (auto why = field.rule_problem()) return EhssScenarioProblem{field.key, std::move(*why)};
  return std::nullopt;
}

// The rules that join fields; the field is named as in a scenario file (ehss_scenario_file.hpp).
std::optional<EhssScenarioProblem> first_problem(const EhssScenario& s) {
  auto problem = [](std::string field, std::string message) {
    return std::optional<EhssScenarioProblem>(EhssScenarioProblem{std::move(field), std::move(message)});
  };
  if (auto field = field_rule_problem(s)) return field;
  if (s.reference_case == EhssCase::step && s.sine_amplitude_m != kSineAmplitude_m)
    return problem("reference.sine_amplitude_m", "sets the sine case's amplitude: set reference.case = \"sine\"");
  if (s.reference_case == EhssCase::step && s.sine_frequency_rad_s != kSineFrequency_rad_s)
    return problem("reference.sine_frequency_rad_s", "sets the sine case's frequency: set reference.case = \"sine\"");
  if (!(s.gamma == 0.0 || (s.gamma >= kMinGamma && s.gamma <= kMaxGamma)))
    return problem("controller.gamma", "must be 0 or from " + format_number(kMinGamma) + " to " +
                                           format_number(kMaxGamma) + ", got " + format_number(s.gamma));
  for (const auto* set : {&s.plant_parameters, &s.controller_nominal})
    if (const auto invalid = set->first_invalid())
      return problem((set == &s.plant_parameters ? "plant." : "controller_nominal.") + std::string(invalid->name),
                     std::string("EHSS parameter ") + invalid->name + " " + invalid->requirement + ", got " +
                         format_number(invalid->value));
  if (const auto range = gamma_range_problem(s)) return problem("controller.gamma", *range);
  const EhssSampling& sampling = s.sampling;
  const bool modular = s.design == EhssDesign::modular && s.controller_kind == EhssControllerKind::tuning_functions;
  if (modular && !sampling.sampled())
    return problem("controller.design",
                   "the modular design runs sampled (its identifier updates once per sample): set a sample rate");
  if (!sampling.sampled() && sampling.delay_samples > 0)
    return problem("sampling.delay_samples", "a delay needs a sample rate");
  if (!sampling.sampled() && sampling.noise)
    return problem("sampling.noise",
                   "measurement noise needs a sample rate (the continuous controller reads the exact state)");
  if (!(s.modes_interval_s >= 0.0) || !std::isfinite(s.modes_interval_s))
    return problem("modes_interval_s", "modes interval must be >= 0 and finite");
  if (s.modes_interval_s > 0.0 && ((sampling.sampled() && !modular) || s.controller_kind == EhssControllerKind::pid))
    return problem("modes_interval_s",
                   "the mode analysis linearizes the continuous adaptive loop: it needs no sample rate and the "
                   "tuning-function controller (or the modular design, whose sampled law it linearizes)");
  if (const auto sensors = sensors_problem(s)) return problem("sampling.sensors", *sensors);
  if (s.estimates == EhssEstimates::truth && !modular)
    return problem("controller.estimates",
                   "the oracle (estimates = true) is a baseline of the modular design: set design = modular");
  if (s.simulation.output_step_s > s.simulation.duration_s)
    return problem("simulation.output_step_s", "output step must not exceed the duration");
  if (!(s.simulation.interval_count() <= sim::SimulationOptions::kMaxIntervals))
    return problem("simulation.output_step_s", "duration / output step must not exceed 1e15 output intervals");
  if (sampling.sampled() && 1.0 / sampling.sample_rate_hz > s.simulation.duration_s)
    return problem("sampling.sample_rate_hz", "the sample period must not exceed the duration");
  return std::nullopt;
}

}  // namespace

PidGains PidGains::tuned_for(const ehss::PhysicalParameters& nominal) {
  const double velocity_gain = nominal.flow_gain_m2_per_s_sqrt_pa *
                               std::sqrt(nominal.supply_pressure_pa) / nominal.ram_area_m2;
  const double crossover_rad_s = 60.0;
  PidGains gains;
  gains.kp_m_per_m = crossover_rad_s / velocity_gain;
  gains.ki_m_per_m_s = gains.kp_m_per_m * crossover_rad_s / 10.0;
  gains.kd_m_s_per_m = 0.0;
  gains.spool_limit_m = 5e-3;
  return gains;
}

const std::array<const char*, 5>& ehss_sensor_names() {
  static const std::array<const char*, 5> names{"x_L", "v_L", "P_L", "x_v", "v_v"};
  return names;
}

namespace {
// The measured states' columns: each sensor's name with `suffix`, appended to `columns`.
std::vector<std::string> measured_state_columns(std::vector<std::string> columns, const std::array<bool, 5>& sensors,
                                                const char* suffix) {
  for (int i = 0; i < 5; ++i)
    if (sensors[i]) columns.push_back(std::string(ehss_sensor_names()[i]) + suffix);
  return columns;
}
}  // namespace

std::vector<std::string> ehss_sampled_columns(const std::array<bool, 5>& sensors) {
  return measured_state_columns({"u_computed"}, sensors, "_meas");
}

std::vector<std::string> ehss_second_reading_columns(const std::array<bool, 5>& sensors) {
  return measured_state_columns({}, sensors, "_meas2");
}

std::vector<std::string> ehss_modular_columns() {
  return {"theta1_sd", "theta2_sd", "theta3_sd", "theta4_sd", "theta5_sd", "theta6_sd",
          "b2_sd", "b3_sd", "b5_sd", "b5_hat"};
}

ehss::PhysicalState default_sensor_noise(const ehss::PhysicalParameters& nominal) {
  return ehss::PhysicalState(1e-6, 1e-3, 1e-3 * nominal.supply_pressure_pa, 1e-6, 1e-3);
}

std::vector<std::string> ehss_pid_trace_columns() {
  return {"t", "y_r", "x_L", "v_L", "P_L", "x_v", "v_v", "u", "e", "e_integral"};
}

EhssScenario EhssScenario::defaults(EhssCase reference_case) { return make_defaults(reference_case); }

void set_up_to_identify(EhssScenario& scenario) {
  scenario.modular.identifier_reading = EhssIdentifierReading::separate;
  scenario.robust.process_noise[2] = 0.01;
}

std::optional<EhssScenarioProblem> find_ehss_scenario_problem(const EhssScenario& scenario) {
  return first_problem(scenario);
}

std::optional<std::string> find_sample_limit_problem(const EhssScenario& scenario, long long max_samples) {
  const double duration_s = scenario.simulation.duration_s, rate_hz = scenario.sampling.sample_rate_hz;
  if (!scenario.sampling.sampled() || !(duration_s > 0.0) || !std::isfinite(duration_s) || !std::isfinite(rate_hz))
    return std::nullopt;
  // t = 0 and every sample until the end, computed in double: the count may not fit an integer.
  const double samples = std::floor(duration_s * rate_hz) + 1.0;
  if (samples <= static_cast<double>(max_samples)) return std::nullopt;
  char text[300];
  std::snprintf(text, sizeof text,
                "a duration of %g s at a sample rate of %g Hz would take %.4g samples, more than the limit of %lld: "
                "lower the sample rate, shorten the duration or raise the limit",
                duration_s, rate_hz, samples, max_samples);
  return std::string(text);
}

std::optional<std::string> find_row_limit_problem(const EhssScenario& scenario, long long max_rows) {
  const sim::SimulationOptions& simulation = scenario.simulation;
  const auto positive_finite = [](double value) { return value > 0.0 && std::isfinite(value); };
  if (!positive_finite(simulation.duration_s) || !positive_finite(simulation.output_step_s)) return std::nullopt;
  // Rows = intervals + 1, computed in double: the count itself may not fit an integer.
  const double rows = simulation.interval_count() + 1.0;
  if (rows <= static_cast<double>(max_rows)) return std::nullopt;
  char text[300];
  std::snprintf(text, sizeof text,
                "a duration of %g s at an output step of %g s would write %.4g rows, more than the limit of %lld: "
                "lengthen the output step, shorten the duration or raise the limit",
                simulation.duration_s, simulation.output_step_s, rows, max_rows);
  return std::string(text);
}

std::vector<std::string> ehss_trace_columns() {
  return {"t",  "y_r", "x_L", "v_L", "P_L", "x_v", "v_v", "u", "e", "z1", "z2", "z3", "z4", "z5",
          "V",  "Q",   "theta1_hat", "theta2_hat", "theta3_hat", "theta4_hat", "theta5_hat",
          "theta6_hat", "b2_hat", "b3_hat", "rho2_hat", "rho3_hat", "rho5_hat"};
}

}  // namespace backstep::scenarios
