// The EHSS scenario runner: scenario → (plant, model, gains, reference) → closed loop → CVODE
// → trace rows.
#include "backstep/scenarios/ehss_simulation.hpp"

#include "ehss_identifier.hpp"

#include <algorithm>
#include <cfloat>
#include <cstdio>
#include <chrono>
#include <cmath>
#include <limits>
#include <optional>
#include <sstream>
#include <stdexcept>

#include "backstep/ehss/fast_controller.hpp"
#include "backstep/ehss/model.hpp"
#include "backstep/ehss/plant.hpp"
#include "backstep/lyapunov.hpp"
#include "backstep/parameter_identifier.hpp"
#include "backstep/reference.hpp"
#include "backstep/sim/closed_loop.hpp"
#include "backstep/scenarios/ehss_closed_loop.hpp"
#include "backstep/sim/linearization.hpp"
#include "backstep/sim/measurement_model.hpp"
#include "backstep/sim/observed_controller.hpp"
#include "backstep/sim/metrics.hpp"
#include "backstep/sim/sampled_controller.hpp"
#include "backstep/sim/sampled_modular_controller.hpp"
#include "backstep/sim/sampled_loop.hpp"
#include "backstep/tuning_controller.hpp"

namespace backstep::sim {
namespace {

template <class Dsp, class = void>
struct has_identifier : std::false_type {};
template <class Dsp>
struct has_identifier<Dsp, std::void_t<decltype(std::declval<const Dsp&>().identifier())>> : std::true_type {};

bool runs_modular(const EhssScenario& s) {
  return s.design == EhssDesign::modular && s.controller_kind == EhssControllerKind::tuning_functions;
}

using ehss::ControllerModel;
using GenericController = EhssGenericController;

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

bool every_sensor(const std::array<bool, 5>& sensors) {
  return std::all_of(sensors.begin(), sensors.end(), [](bool measured) { return measured; });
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

// One rule per field; the field is named as in a scenario file (ehss_scenario_file.hpp).
std::optional<EhssScenarioProblem> first_problem(const EhssScenario& s) {
  auto problem = [](std::string field, std::string message) {
    return std::optional<EhssScenarioProblem>(EhssScenarioProblem{std::move(field), std::move(message)});
  };
  for (std::size_t i = 0; i < s.c.size(); ++i)
    if (!(s.c[i] > 0.0) || !std::isfinite(s.c[i]))
      return problem("controller.c", "gain c" + std::to_string(i + 1) + " must be positive and finite");
  if (!(s.gamma == 0.0 || (s.gamma >= kMinGamma && s.gamma <= kMaxGamma)))
    return problem("controller.gamma", "must be 0 or from " + format_number(kMinGamma) + " to " +
                                           format_number(kMaxGamma) + ", got " + format_number(s.gamma));
  for (const auto* set : {&s.plant_parameters, &s.controller_nominal})
    if (const auto invalid = set->first_invalid())
      return problem((set == &s.plant_parameters ? "plant." : "controller_nominal.") + std::string(invalid->name),
                     std::string("EHSS parameter ") + invalid->name + " " + invalid->requirement + ", got " +
                         format_number(invalid->value));
  if (const auto range = gamma_range_problem(s)) return problem("controller.gamma", *range);
  if (s.controller_kind == EhssControllerKind::pid) {
    const PidGains& g = s.pid;
    const std::pair<double, const char*> gains[] = {
        {g.kp_m_per_m, "kp_m_per_m"}, {g.ki_m_per_m_s, "ki_m_per_m_s"}, {g.kd_m_s_per_m, "kd_m_s_per_m"}};
    for (const auto& [value, name] : gains)
      if (!(value >= 0.0) || !std::isfinite(value))
        return problem(std::string("controller.pid.") + name, "PID gains must be >= 0 and finite");
    if (!(g.spool_limit_m > 0.0) || !std::isfinite(g.spool_limit_m))
      return problem("controller.pid.spool_limit_m", "PID spool limit must be positive and finite");
  }
  if (s.design == EhssDesign::robust && s.controller_kind == EhssControllerKind::tuning_functions) {
    const EhssRobustTuning& r = s.robust;
    auto all_of = [](const auto& values, auto in_range) {
      return std::all_of(values.begin(), values.end(), [&](double v) { return std::isfinite(v) && in_range(v); });
    };
    auto positive = [](double v) { return v > 0.0; };
    auto non_negative = [](double v) { return v >= 0.0; };
    if (!all_of(r.theta_rate, positive))
      return problem("controller.robust.theta_rate", "robust adaptation rates must be positive and finite");
    if (!all_of(r.rho_rate, positive))
      return problem("controller.robust.rho_rate", "robust adaptation rates must be positive and finite");
    const std::pair<const std::array<double, 5>*, const char*> damping[] = {
        {&r.kappa_w, "kappa_w"}, {&r.kappa_theta, "kappa_theta"}, {&r.kappa_x, "kappa_x"}};
    for (const auto& [values, name] : damping)
      if (!all_of(*values, non_negative))
        return problem(std::string("controller.robust.") + name, "nonlinear damping must be >= 0 and finite");
    if (!(r.box >= 1.0) || !std::isfinite(r.box))
      return problem("controller.robust.box", "the projection box factor must be >= 1 and finite");
    if (!all_of(r.process_noise, non_negative))
      return problem("controller.robust.process_noise", "Kalman process noise must be >= 0 and finite");
  }
  if (s.design == EhssDesign::modular && s.controller_kind == EhssControllerKind::tuning_functions) {
    const EhssModularTuning& m = s.modular;
    if (!std::all_of(m.kappa_x.begin(), m.kappa_x.end(), [](double v) { return v >= 0.0 && std::isfinite(v); }))
      return problem("controller.modular.kappa_x", "nonlinear damping must be >= 0 and finite");
    if (!(m.filter_rate_rad_s > 0.0) || !std::isfinite(m.filter_rate_rad_s))
      return problem("controller.modular.filter_rate_rad_s", "the identifier's filter rate must be positive and finite");
    if (!(m.prior_sd >= 0.0) || !std::isfinite(m.prior_sd))
      return problem("controller.modular.prior_sd", "the prior's standard deviation must be >= 0 and finite");
    if (!(m.drift_per_s >= 0.0) || !std::isfinite(m.drift_per_s))
      return problem("controller.modular.drift_per_s", "the parameters' drift intensity must be >= 0 and finite");
    if (!(m.equation_sd_factor > 0.0) || !std::isfinite(m.equation_sd_factor))
      return problem("controller.modular.equation_sd_factor", "the equation error factor must be positive and finite");
    if (!(m.box >= 1.0) || !std::isfinite(m.box))
      return problem("controller.modular.box", "the estimates' box factor must be >= 1 and finite");
    if (m.state_filter && !std::all_of(s.robust.process_noise.begin(), s.robust.process_noise.end(),
                                       [](double v) { return v >= 0.0 && std::isfinite(v); }))
      return problem("controller.robust.process_noise", "Kalman process noise must be >= 0 and finite");
    if (!(m.saturation_margin >= 0.0) || !(m.saturation_margin < 1.0))
      return problem("controller.modular.saturation_margin", "the saturation margin must be from 0 to below 1");
    if (!s.sampling.sampled())
      return problem("controller.design",
                     "the modular design runs sampled (its identifier updates once per sample): set a sample rate");
  }
  if (!(s.spool_command_limit_m >= 0.0) || !std::isfinite(s.spool_command_limit_m))
    return problem("controller.spool_command_limit_m", "spool command limit must be >= 0 and finite (0 = none)");
  const std::pair<double, const char*> plant_effects[] = {
      {s.spool_stroke_limit_m, "spool_stroke_limit_m"},
      {s.viscous_friction_n_s_per_m, "viscous_friction_n_s_per_m"},
      {s.coulomb_friction_n, "coulomb_friction_n"}};
  for (const auto& [value, name] : plant_effects)
    if (!(value >= 0.0) || !std::isfinite(value))
      return problem(std::string("plant.") + name, std::string(name) + " must be >= 0 and finite (0 = none)");
  const EhssSampling& sampling = s.sampling;
  if (!(sampling.sample_rate_hz >= 0.0) || !std::isfinite(sampling.sample_rate_hz))
    return problem("sampling.sample_rate_hz", "sample rate must be >= 0 and finite (0 = continuous)");
  if (sampling.delay_samples < 0 || sampling.delay_samples > kMaxDelaySamples)
    return problem("sampling.delay_samples", "must be an integer from 0 to " + std::to_string(kMaxDelaySamples) +
                                                 " (samples), got " + std::to_string(sampling.delay_samples));
  if (sampling.seed > kMaxSeed)
    return problem("sampling.seed", "must be an integer from 0 to " + std::to_string(kMaxSeed) + " (2^63 - 1), got " +
                                        std::to_string(sampling.seed));
  if (!sampling.sampled() && sampling.delay_samples > 0)
    return problem("sampling.delay_samples", "a delay needs a sample rate");
  if (!sampling.sampled() && sampling.noise)
    return problem("sampling.noise",
                   "measurement noise needs a sample rate (the continuous controller reads the exact state)");
  const bool modular = s.design == EhssDesign::modular && s.controller_kind == EhssControllerKind::tuning_functions;
  if (!(s.modes_interval_s >= 0.0) || !std::isfinite(s.modes_interval_s))
    return problem("modes_interval_s", "modes interval must be >= 0 and finite");
  if (s.modes_interval_s > 0.0 && ((sampling.sampled() && !modular) || s.controller_kind == EhssControllerKind::pid))
    return problem("modes_interval_s",
                   "the mode analysis linearizes the continuous adaptive loop: it needs no sample rate and the "
                   "tuning-function controller (or the modular design, whose sampled law it linearizes)");
  if (!(sampling.noise_scale >= 0.0) || !std::isfinite(sampling.noise_scale))
    return problem("sampling.noise_scale", "noise scale must be >= 0 and finite");
  for (double channel : sampling.noise_channel_scale)
    if (!(channel >= 0.0) || !std::isfinite(channel))
      return problem("sampling.noise_channel_scale", "noise channel scales must be >= 0 and finite");
  if (const auto sensors = sensors_problem(s)) return problem("sampling.sensors", *sensors);
  if (!(sampling.position_resolution_m >= 0.0) || !std::isfinite(sampling.position_resolution_m))
    return problem("sampling.position_resolution_m", "the position sensor's resolution must be >= 0 and finite (0 = none)");
  if (s.estimates == EhssEstimates::truth && !modular)
    return problem("controller.estimates",
                   "the oracle (estimates = true) is a baseline of the modular design: set design = modular");
  try {
    s.simulation.validate();
  } catch (const std::invalid_argument& e) {
    // SimulationOptions names the duration only when the duration alone is wrong.
    const std::string message = e.what();
    return problem(message.rfind("duration must be", 0) == 0 ? "simulation.duration_s" : "simulation.output_step_s",
                   message);
  }
  if (sampling.sampled() && 1.0 / sampling.sample_rate_hz > s.simulation.duration_s)
    return problem("sampling.sample_rate_hz", "the sample period must not exceed the duration");
  try {
    detail::validate(s.simulation.cvode, 0.0);
  } catch (const std::invalid_argument& e) {
    // "CvodeOptions::<member> must be ...": the member is the file's key.
    const std::string message = e.what();
    const std::size_t begin = message.find("::"), end = message.find(' ');
    const std::string member = begin != std::string::npos && end > begin + 2
                                   ? message.substr(begin + 2, end - begin - 2)
                                   : std::string("cvode");
    return problem("simulation.cvode." + member, message);
  }
  return std::nullopt;
}

void validate(const EhssScenario& s) {
  if (const auto problem = first_problem(s)) throw std::invalid_argument(problem->message);
}

double command_limit_model(const EhssScenario& s, const ControllerModel& model) {
  return s.spool_command_limit_m > 0.0 ? s.spool_command_limit_m / model.scaling().spool_m
                                       : std::numeric_limits<double>::infinity();
}

// The limit (m; +∞ = none) the loop puts on every command: the scenario's and, for the modular
// design, the stroke. That is its anti-windup: past the stroke a command passes no more flow
// and only drives the spool beyond its stop.
double loop_command_limit_m(const EhssScenario& s) {
  double limit = s.spool_command_limit_m > 0.0 ? s.spool_command_limit_m : std::numeric_limits<double>::infinity();
  if (runs_modular(s) && s.sampling.sampled() && s.plant == EhssPlantKind::real && s.spool_stroke_limit_m > 0.0)
    limit = std::min(limit, s.spool_stroke_limit_m);
  return limit;
}

// The limit of the spool command the plant receives (m; +∞ = none): the loop's, and PID's own.
double applied_command_limit_m(const EhssScenario& s) {
  const double limit = loop_command_limit_m(s);
  return s.controller_kind == EhssControllerKind::pid ? std::min(limit, s.pid.spool_limit_m) : limit;
}

// Stops a run whose loop has gone unstable, with the reason (docs/cli.md, "Trace columns").
void check_divergence(double t, double error_m, double load_pressure_pa, double supply_pressure_pa) {
  std::ostringstream message;
  if (std::abs(error_m) > kDivergedTrackingError_m) {
    message << "diverged: |e| = " << std::abs(error_m) << " m exceeds " << kDivergedTrackingError_m
            << " m at t = " << t << " s";
  } else if (std::abs(load_pressure_pa) >= kDivergedLoadPressureFraction * supply_pressure_pa) {
    message << "diverged: |P_L| = " << std::abs(load_pressure_pa) << " Pa reached "
            << kDivergedLoadPressureFraction * 100 << " % of P_s at t = " << t << " s";
  } else {
    return;
  }
  throw std::runtime_error(message.str());
}

// The sampled loop names the per-unit state it stopped on; x3 is the load pressure.
SimulationOutcome name_load_pressure(SimulationOutcome outcome) {
  const std::string generic = "|x3|";
  if (const auto at = outcome.failure.find(generic); at != std::string::npos)
    outcome.failure.replace(at, generic.size(), "the load pressure's |x3| (per unit, 95 % of P_s at the limit)");
  return outcome;
}

// Measurement model of a sampled run, in the controller's per-unit coordinates.
sim::MeasurementModel<5> make_measurement(const EhssScenario& s, const ControllerModel& model) {
  sim::MeasurementModel<5>::Options options;
  if (s.sampling.noise)
    options.noise_sd = model.to_model(s.sampling.noise_scale * default_sensor_noise(model.nominal())).cwiseAbs();
  for (int i = 0; i < 5; ++i) options.noise_sd(i) *= s.sampling.noise_channel_scale[i];
  options.measured = s.sampling.sensors;
  options.quantum(0) = model.position_to_model(s.sampling.position_resolution_m);
  options.seed = s.sampling.seed;
  return sim::MeasurementModel<5>(options);
}

sim::SampledDataOptions make_sampled_options(const EhssScenario& s, const ControllerModel& model) {
  sim::SampledDataOptions options;
  options.sample_period_s = 1.0 / s.sampling.sample_rate_hz;
  options.delay_samples = s.sampling.delay_samples;
  options.command_limit = loop_command_limit_m(s) / model.scaling().spool_m;
  return options;
}

// |x̄2| limit of a sampled run: the load pressure's divergence bound.
ControllerModel::State sampled_state_limit(const EhssScenario& s, const ControllerModel& model) {
  ControllerModel::State limit = ControllerModel::State::Constant(std::numeric_limits<double>::infinity());
  ehss::PhysicalState pressure = ehss::PhysicalState::Zero();
  pressure(2) = kDivergedLoadPressureFraction * s.plant_parameters.supply_pressure_pa;
  limit(2) = std::abs(model.to_model(pressure)(2));
  return limit;
}

// The metrics of a run: max |e|, RMS, |e(end)|, settling over the whole run, and the RMS over
// t ≥ 2 s (past the start-up transient of the sine).
class RunMetrics {
 public:
  explicit RunMetrics(const EhssScenario& s)
      : all_(s.reference_case == EhssCase::step ? 0.02 * kStepHeight_m
                                                : std::numeric_limits<double>::quiet_NaN()) {}
  void add(double t, double e) {
    all_.add(t, e);
    if (t >= 2.0) after_2s_.add(t, e);
  }
  void complete(EhssRunResult& result) const {
    result.max_abs_error_m = all_.max_abs();
    result.rms_error_m = all_.rms();
    result.final_abs_error_m = all_.final_abs();
    result.settling_time_s = all_.settling_time();
    result.rms_error_after_2s_m =
        after_2s_.samples() ? after_2s_.rms() : std::numeric_limits<double>::quiet_NaN();
  }

 private:
  TrackingMetrics all_;
  TrackingMetrics after_2s_;
};

// Times `run()` (which returns the SimulationOutcome) and completes `result` from `metrics`.
template <class Run>
void run_into(EhssRunResult& result, const RunMetrics& metrics, Run&& run) {
  const auto started = std::chrono::steady_clock::now();
  result.outcome = run();
  result.wall_time_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
  metrics.complete(result);
}

// Throws naming the first non-finite value of a row: no NaN reaches a trace.
void check_finite(const std::vector<double>& row, const std::vector<std::string>& columns, double t) {
  for (std::size_t i = 0; i < row.size(); ++i) {
    if (!std::isfinite(row[i])) {
      std::ostringstream message;
      message << "non-finite " << columns[i] << " at t = " << t << " s";
      throw std::runtime_error(message.str());
    }
  }
}

// A run's columns: `columns`, and when sampled the measurements its sensors take (and, for the
// modular design, the identified parameters' σ).
std::vector<std::string> trace_columns(const EhssScenario& s, std::vector<std::string> columns) {
  if (!s.sampling.sampled()) return columns;
  for (const std::string& column : ehss_sampled_columns(s.sampling.sensors)) columns.push_back(column);
  if (runs_modular(s))
    for (const std::string& column : ehss_modular_columns()) columns.push_back(column);
  return columns;
}

// Columns every EHSS row starts with: t, y_r, the plant state (SI), u, e.
std::size_t write_plant_columns(std::vector<double>& row, double t, double reference_m,
                                const ehss::PhysicalState& x, double u_m) {
  std::size_t k = 0;
  row[k++] = t;
  row[k++] = reference_m;
  for (int i = 0; i < 5; ++i) row[k++] = x(i);
  row[k++] = u_m;
  row[k++] = x(0) - reference_m;
  return k;
}

// The sampled columns: u_computed, then the measured states in SI. Returns the next column.
std::size_t write_sampled_columns(std::vector<double>& row, std::size_t k, double u_computed_m,
                                  const ehss::PhysicalState& measured, const std::array<bool, 5>& sensors) {
  row[k++] = u_computed_m;
  for (int i = 0; i < 5; ++i)
    if (sensors[i]) row[k++] = measured(i);
  return k;
}

// The modular design's columns: σ of each identified parameter, then b̂5.
template <class Dsp>
void write_identifier_columns(std::vector<double>& row, std::size_t k, const Dsp& dsp) {
  if constexpr (has_identifier<Dsp>::value) {
    const auto sd = dsp.identifier().standard_deviation();
    for (Eigen::Index j = 0; j < sd.size(); ++j) row[k++] = sd(j);
    row[k++] = dsp.identifier().estimate()(sd.size() - 1);
  } else {
    (void)row, (void)k, (void)dsp;
  }
}

// ϑ's final values with σ and the rig's true values.
template <class Dsp>
std::vector<EhssEstimateSummary> estimate_summaries(const Dsp& dsp, const EhssScenario& s, const ControllerModel& model) {
  if constexpr (has_identifier<Dsp>::value) {
    const ControllerModel::Parameters truth = model.parameters_of(s.plant_parameters);
    Eigen::Matrix<double, 9, 1> true_values;
    true_values << truth.theta, truth.b;
    return detail::ehss_estimate_summaries(dsp.identifier(), true_values);
  } else {
    (void)dsp, (void)s, (void)model;
    return {};
  }
}

// The trace of a run: its header, each row checked and handed over, the metrics and peaks
// kept, a diverging run stopped. The columns every EHSS row starts with are written here.
class RowWriter {
 public:
  RowWriter(const EhssScenario& s, std::vector<std::string> columns, TraceSink& sink,
            EhssRunResult& result, RunMetrics& metrics)
      : s_(s), sink_(sink), result_(result), metrics_(metrics), columns_(std::move(columns)),
        row_(columns_.size()), command_limit_m_(applied_command_limit_m(s)) {
    sink_.header(columns_);
  }
  /// t, y_r, the plant state (SI), u, e; returns the index of the next column.
  std::size_t write_plant(double t, double reference_m, const ehss::PhysicalState& x, double u_m) {
    last_error_m_ = x(0) - reference_m;
    last_load_pressure_pa_ = x(2);
    return write_plant_columns(row_, t, reference_m, x, u_m);
  }
  /// Checks and hands over the row written last.
  void finish(double t, double u_m) {
    check_finite(row_, columns_, t);
    sink_.row(row_);
    ++result_.rows;
    metrics_.add(t, last_error_m_);
    result_.peak_abs_u_m = std::max(result_.peak_abs_u_m, std::abs(u_m));
    result_.peak_abs_load_pressure_pa = std::max(result_.peak_abs_load_pressure_pa, std::abs(last_load_pressure_pa_));
    const bool at_limit = std::abs(u_m) >= (1.0 - 1e-9) * command_limit_m_;
    if (!at_limit) saturated_since_s_ = std::numeric_limits<double>::quiet_NaN();
    else if (std::isnan(saturated_since_s_)) saturated_since_s_ = t;
    if (at_limit && std::abs(last_error_m_) > kDivergedTrackingError_m &&
        std::abs(last_load_pressure_pa_) < kDivergedLoadPressureFraction * s_.plant_parameters.supply_pressure_pa) {
      std::ostringstream message;
      message << "saturated: |e| = " << std::abs(last_error_m_) << " m exceeds " << kDivergedTrackingError_m
              << " m at t = " << t << " s with the spool command at its limit (" << command_limit_m_
              << " m) since t = " << saturated_since_s_
              << " s: the actuator cannot follow the reference (the states stay bounded, |P_L| = "
              << std::abs(last_load_pressure_pa_) << " Pa)";
      throw std::runtime_error(message.str());
    }
    check_divergence(t, last_error_m_, last_load_pressure_pa_, s_.plant_parameters.supply_pressure_pa);
  }
  std::vector<double>& row() { return row_; }

 private:
  const EhssScenario& s_;
  TraceSink& sink_;
  EhssRunResult& result_;
  RunMetrics& metrics_;
  std::vector<std::string> columns_;
  std::vector<double> row_;
  double last_error_m_ = 0.0;
  double last_load_pressure_pa_ = 0.0;
  double command_limit_m_;
  double saturated_since_s_ = std::numeric_limits<double>::quiet_NaN();
};

// The adaptive controller's rows: z, V, Q and the estimates after the plant's columns; `x` is the
// true state, the estimates those in use.
template <class Controller>
class AdaptiveRowWriter {
 public:
  AdaptiveRowWriter(const EhssScenario& s, const Controller& controller, const ControllerModel& model,
                    const GenericController& generic, TraceSink& sink, EhssRunResult& result,
                    RunMetrics& metrics)
      : controller_(controller), model_(model), supply_pressure_pa_(s.plant_parameters.supply_pressure_pa),
        rows_(s, trace_columns(s, ehss_trace_columns()), sink, result, metrics) {
    // V needs the true parameters (in the model's coordinates) and Γ positive definite.
    if (s.gamma > 0.0 && s.design != EhssDesign::modular) lyapunov_.emplace(generic, model.parameters_of(s.plant_parameters));
  }

  /// One row; u_m is the applied spool command. Returns the index of the next column.
  std::size_t write(double t, const ControllerModel::State& x_model,
                    const typename Controller::ThetaVector& theta_hat,
                    const typename Controller::RhoVector& rho_hat, double dissipation_integral,
                    double u_m) {
    const double reference_m = controller_.reference()(t) * model_.scaling().length_m;
    // A state past the divergence bounds may lie outside the law's domain: judge it first.
    const ehss::PhysicalState x_physical = model_.to_physical(x_model);
    check_divergence(t, 0.0, x_physical(2), supply_pressure_pa_);  // the tracking error: in finish()
    controller_.evaluate(x_model, theta_hat, rho_hat, t, out_);
    const double V = lyapunov_ ? lyapunov_->value_from_errors(out_.z, theta_hat, rho_hat)
                               : 0.5 * out_.z.squaredNorm();
    std::vector<double>& row = rows_.row();
    std::size_t k = rows_.write_plant(t, reference_m, model_.to_physical(x_model), u_m);
    for (int i = 0; i < 5; ++i) row[k++] = out_.z(i);
    row[k++] = V;
    row[k++] = dissipation_integral;
    for (int j = 0; j < Controller::q; ++j) row[k++] = theta_hat(j);
    for (int j = 0; j < Controller::r; ++j) row[k++] = rho_hat(j);
    return k;
  }
  void finish(double t, double u_m) { rows_.finish(t, u_m); }
  std::vector<double>& row() { return rows_.row(); }

 private:
  const Controller& controller_;
  const ControllerModel& model_;
  double supply_pressure_pa_;
  RowWriter rows_;
  std::optional<LyapunovFunction<ControllerModel, AnyReference>> lyapunov_;
  typename Controller::Output out_;
};

EhssModeSample mode_sample(double t, const sim::ModeAnalysis& analysis) {
  EhssModeSample sample;
  sample.t = t;
  sample.fastest_rad_s = std::abs(analysis.fastest);
  sample.fastest_damping = analysis.fastest_damping;
  sample.max_stable_period_s = analysis.max_stable_period_s;
  sample.limiting_real = analysis.limiting.real();
  sample.limiting_imag = analysis.limiting.imag();
  sample.growing_modes = analysis.growing_modes;
  return sample;
}

template <class Controller>
EhssRunResult run_continuous(const EhssScenario& s, const Controller& controller,
                             const ControllerModel& model, const GenericController& generic,
                             TraceSink& sink) {
  const double limit = command_limit_model(s, model);
  const auto loop = make_closed_loop(controller, make_plant(s), model, limit);
  const auto y0 = initial_state(loop, model);
  EhssRunResult result;
  RunMetrics metrics(s);
  AdaptiveRowWriter<Controller> writer(s, controller, model, generic, sink, result, metrics);
  typename Controller::Output out;
  double next_modes_time = 0.0;
  auto write_row = [&](double t, const auto& y) {
    const auto state = loop.unpack(y);
    controller.evaluate(state.x, state.theta_hat, state.rho_hat, t, out);
    const double u_m = model.spool_command_m(std::clamp(out.u, -limit, limit));
    writer.write(t, state.x, state.theta_hat, state.rho_hat, state.dissipation_integral, u_m);
    writer.finish(t, u_m);
    if (s.modes_interval_s > 0.0 && t >= next_modes_time) {
      EhssModeSample sample = mode_sample(t, sim::linearized_modes(loop, t, y));
      sample.sampled_max_stable_period_s =
          sim::SampledLinearization(controller, loop.plant_field(), state.x, state.theta_hat, state.rho_hat, t)
              .largest_stable_period(1e-9, 1e-2, 73);
      result.modes.push_back(sample);
      next_modes_time += s.modes_interval_s;
    }
  };
  run_into(result, metrics, [&] { return simulate(loop, y0, s.simulation, write_row); });
  return result;
}

// The robust design's filter: the controller's own model, the sensors' σ (or the default
// noise's when the run has none, so that the filter's gains do not depend on the scenario).
sim::StrictFeedbackKalmanFilter<ControllerModel> make_filter(const EhssScenario& s, const ControllerModel& model) {
  sim::StrictFeedbackKalmanFilter<ControllerModel>::Options options;
  const ehss::PhysicalState sigma = default_sensor_noise(model.nominal()) *
                                    (s.sampling.noise && s.sampling.noise_scale > 0.0 ? s.sampling.noise_scale : 1.0);
  options.measurement_sd = model.to_model(sigma).cwiseAbs();
  options.initial_sd = options.measurement_sd;
  options.measured = s.sampling.sensors;
  options.quantum(0) = model.position_to_model(s.sampling.position_resolution_m);
  const EhssRobustTuning& tuning = s.robust;
  for (int i = 0; i < 5; ++i) options.process_noise_intensity(i) = tuning.process_noise[i];
  // The model's β is real below P_s: keep the pressure estimate within ±95 % of the nominal P_s.
  ehss::PhysicalState pressure = ehss::PhysicalState::Zero();
  pressure(2) = kDivergedLoadPressureFraction * model.nominal().supply_pressure_pa;
  options.upper(2) = std::abs(model.to_model(pressure)(2));
  options.lower(2) = -options.upper(2);
  return sim::StrictFeedbackKalmanFilter<ControllerModel>(model, options, model.to_model(ehss::PhysicalState::Zero()));
}

template <class Controller, class Dsp>
EhssRunResult run_sampled_dsp(const EhssScenario& s, const Controller& controller, Dsp dsp,
                              const ControllerModel& model, const GenericController& generic,
                              TraceSink& sink) {
  auto loop = sim::make_sampled_loop(std::move(dsp), EhssPlantField{make_plant(s), model},
                                     make_measurement(s, model), make_sampled_options(s, model),
                                     sampled_state_limit(s, model));
  EhssRunResult result;
  RunMetrics metrics(s);
  AdaptiveRowWriter<Controller> writer(s, controller, model, generic, sink, result, metrics);
  double next_modes_time = 0.0;
  using Loop = decltype(loop);
  auto write_row = [&](const typename Loop::Snapshot& snapshot, const Dsp& held) {
    const double u_m = model.spool_command_m(snapshot.applied_command);
    const std::size_t k = writer.write(snapshot.t, snapshot.x, held.theta_hat(), held.rho_hat(),
                                       snapshot.dissipation_integral, u_m);
    const std::size_t next = write_sampled_columns(writer.row(), k, model.spool_command_m(snapshot.computed_command),
                                                   model.to_physical(snapshot.measured), s.sampling.sensors);
    write_identifier_columns(writer.row(), next, held);
    writer.finish(snapshot.t, u_m);
    // The modular design's law with the estimates of this moment held: its modes and the
    // largest sample period at which it stays stable (the identifier is stable at any period).
    if (s.modes_interval_s > 0.0 && snapshot.t >= next_modes_time) {
      const auto frozen = make_closed_loop(controller, make_plant(s), model);
      const auto y = frozen.pack(snapshot.x, held.theta_hat(), held.rho_hat());
      EhssModeSample sample = mode_sample(snapshot.t, sim::linearized_modes(frozen, snapshot.t, y));
      sample.sampled_max_stable_period_s =
          sim::SampledLinearization(controller, frozen.plant_field(), snapshot.x, held.theta_hat(), held.rho_hat(),
                                    snapshot.t)
              .largest_stable_period(1e-9, 1e-2, 73);
      result.modes.push_back(sample);
      next_modes_time += s.modes_interval_s;
    }
  };
  const ControllerModel::State x0 = model.to_model(ehss::PhysicalState::Zero());
  run_into(result, metrics, [&] { return name_load_pressure(loop.run(x0, s.simulation, write_row, [&sink] { sink.poll(); })); });
  result.estimates = estimate_summaries(loop.controller(), s, model);
  return result;
}

template <class Controller>
EhssRunResult run_sampled(const EhssScenario& s, const Controller& controller,
                          const ControllerModel& model, const GenericController& generic,
                          TraceSink& sink) {
  const ehss::ControllerModel::Parameters nominal = model.nominal_parameters();
  sim::SampledTuningController<Controller> dsp(controller, nominal.extended_theta(), nominal.rho(),
                                               1.0 / s.sampling.sample_rate_hz);
  if constexpr (std::is_same_v<Controller, GenericController>) {
    if (s.design == EhssDesign::modular) {
      std::optional<sim::StrictFeedbackKalmanFilter<ControllerModel>> filter;
      if (s.modular.state_filter) filter.emplace(make_filter(s, model));
      return run_sampled_dsp(s, controller,
                             sim::SampledModularController<Controller>(controller, detail::make_ehss_identifier(s, model),
                                                                       make_sampled_options(s, model), std::move(filter),
                                                                       detail::ehss_model_limit(s, model)),
                             model, generic, sink);
    }
  }
  // The filter estimates what the sensors do not read (the robust design always filters).
  if (s.design == EhssDesign::robust || !every_sensor(s.sampling.sensors))
    return run_sampled_dsp(s, controller, sim::ObservedSampledController<Controller>(std::move(dsp), make_filter(s, model)),
                           model, generic, sink);
  return run_sampled_dsp(s, controller, std::move(dsp), model, generic, sink);
}

// u = sat(Kp e + Ki ∫e + Kd ė) in metres from the error terms.
double pid_command(const PidGains& gains, double error_m, double integral_m_s, double error_rate_m_s) {
  const double u = gains.kp_m_per_m * error_m + gains.ki_m_per_m_s * integral_m_s +
                   gains.kd_m_s_per_m * error_rate_m_s;
  return std::clamp(u, -gains.spool_limit_m, gains.spool_limit_m);
}

// The PID baseline's closed loop: y = [x̄ (5, the model's per-unit coordinates) | ∫e dt / L].
class PidLoop {
 public:
  static constexpr int kStates = 6;
  using Vector = Eigen::Matrix<double, kStates, 1>;

  PidLoop(ehss::Plant plant, ControllerModel model, AnyReference reference, PidGains gains)
      : plant_(std::move(plant)), model_(std::move(model)), reference_(std::move(reference)),
        gains_(gains) {}

  /// Spool command (m) and the error terms, at the plant state x (SI).
  struct Command {
    double u_m, error_m, error_rate_m_s;
  };
  template <class Y>
  Command command(double t, const ehss::PhysicalState& x, const Y& y) const {
    const double length = model_.scaling().length_m;
    const auto reference = reference_derivatives<1>(reference_, t);
    const double error = reference[0] * length - x(0);
    const double error_rate = reference[1] * length - x(1);
    return {pid_command(gains_, error, y(5) * length, error_rate), error, error_rate};
  }

  template <class Y, class Ydot>
  bool rhs(double t, const Y& y, Ydot& ydot) const {
    const ehss::PhysicalState x = model_.to_physical(y.template head<5>());
    const Command c = command(t, x, y);
    ydot.template head<5>() = model_.to_model(plant_.derivative(x, c.u_m));
    ydot(5) = c.error_m / model_.scaling().length_m;
    return true;
  }
  const std::string& last_domain_error() const { return no_error_; }
  const ControllerModel& model() const { return model_; }

 private:
  ehss::Plant plant_;
  ControllerModel model_;
  AnyReference reference_;
  PidGains gains_;
  std::string no_error_;
};

// The PID as a DSP runs it: e and ė from the measured state at the sample (ė from the
// backward difference of e when v_L has no sensor), ∫e by forward Euler (advanced at each
// sample by the previous sample's e). Commands in the model's units.
class SampledPid {
 public:
  SampledPid(ControllerModel model, AnyReference reference, PidGains gains, double period_s)
      : model_(std::move(model)), reference_(std::move(reference)), gains_(gains), period_(period_s) {}

  double sample(double t, const ControllerModel::State& measured) {
    const ehss::PhysicalState x = model_.to_physical(measured);
    const double length = model_.scaling().length_m;
    const auto reference = reference_derivatives<1>(reference_, t);
    integral_m_s_ += period_ * last_error_m_;
    const double error = reference[0] * length - x(0);
    const double error_rate = std::isfinite(x(1)) ? reference[1] * length - x(1)
                              : started_              ? (error - last_error_m_) / period_
                                                      : 0.0;
    last_error_m_ = error;
    started_ = true;
    return pid_command(gains_, last_error_m_, integral_m_s_, error_rate) / model_.scaling().spool_m;
  }
  double integral_m_s() const { return integral_m_s_; }

 private:
  ControllerModel model_;
  AnyReference reference_;
  PidGains gains_;
  double period_;
  double integral_m_s_ = 0.0;
  double last_error_m_ = 0.0;  // e of the previous sample, integrated at the next one
  bool started_ = false;
};

// Rows of the PID's trace: t, y_r, x, u, e, ∫e (and the sampled columns).
class PidRowWriter {
 public:
  PidRowWriter(const EhssScenario& s, TraceSink& sink, EhssRunResult& result, RunMetrics& metrics)
      : rows_(s, trace_columns(s, ehss_pid_trace_columns()), sink, result, metrics) {}
  std::size_t write(double t, double reference_m, const ehss::PhysicalState& x, double u_m,
                    double integral_m_s) {
    std::size_t k = rows_.write_plant(t, reference_m, x, u_m);
    rows_.row()[k++] = integral_m_s;
    return k;
  }
  void finish(double t, double u_m) { rows_.finish(t, u_m); }
  std::vector<double>& row() { return rows_.row(); }

 private:
  RowWriter rows_;
};

EhssRunResult run_pid(const EhssScenario& s, const ControllerModel& model,
                      const AnyReference& reference, TraceSink& sink) {
  EhssRunResult result;
  RunMetrics metrics(s);
  PidRowWriter writer(s, sink, result, metrics);
  const double length = model.scaling().length_m;
  if (!s.sampling.sampled()) {
    const PidLoop loop(make_plant(s), model, reference, s.pid);
    auto write_row = [&](double t, const PidLoop::Vector& y) {
      const ehss::PhysicalState x = model.to_physical(y.head<5>());
      const PidLoop::Command c = loop.command(t, x, y);
      writer.write(t, x(0) + c.error_m, x, c.u_m, y(5) * length);
      writer.finish(t, c.u_m);
    };
    const PidLoop::Vector y0 = PidLoop::Vector::Zero();
    run_into(result, metrics, [&] { return simulate(loop, y0, s.simulation, write_row); });
    return result;
  }
  SampledPid dsp(model, reference, s.pid, 1.0 / s.sampling.sample_rate_hz);
  auto loop = sim::make_sampled_loop(std::move(dsp), EhssPlantField{make_plant(s), model},
                                     make_measurement(s, model), make_sampled_options(s, model),
                                     sampled_state_limit(s, model));
  using Loop = decltype(loop);
  auto write_row = [&](const typename Loop::Snapshot& snapshot, const SampledPid& held) {
    const ehss::PhysicalState x = model.to_physical(snapshot.x);
    const double u_m = model.spool_command_m(snapshot.applied_command);
    const std::size_t k = writer.write(snapshot.t, reference(snapshot.t) * length, x, u_m, held.integral_m_s());
    write_sampled_columns(writer.row(), k, model.spool_command_m(snapshot.computed_command),
                          model.to_physical(snapshot.measured), s.sampling.sensors);
    writer.finish(snapshot.t, u_m);
  };
  const ControllerModel::State x0 = ControllerModel::State::Zero();
  run_into(result, metrics, [&] { return name_load_pressure(loop.run(x0, s.simulation, write_row, [&sink] { sink.poll(); })); });
  return result;
}

}  // namespace

namespace detail {

std::vector<EhssEstimateSummary> ehss_estimate_summaries(const ParameterIdentifier<ControllerModel>& identifier,
                                                         const Eigen::Matrix<double, 9, 1>& truth) {
  static constexpr const char* names[9] = {"theta1", "theta2", "theta3", "theta4", "theta5",
                                           "theta6", "b2",     "b3",     "b5"};
  const auto& options = identifier.options();
  std::vector<EhssEstimateSummary> out;
  for (int j = 0; j < 9; ++j) {
    EhssEstimateSummary e;
    e.name = names[j];
    e.value = identifier.estimate()(j);
    e.sd = identifier.standard_deviation()(j);
    e.truth = truth(j);
    e.at_bound = options.prior_sd(j) > 0.0 && (e.value <= options.lower(j) || e.value >= options.upper(j));
    out.push_back(e);
  }
  return out;
}

// The modular design's identifier: ϑ = [θ; b2, b3, b5] around the nominal values, the
// sensors' σ through the filters' high pass as each step's equation error.
ParameterIdentifier<ControllerModel> make_ehss_identifier(const EhssScenario& s, const ControllerModel& model) {
  const EhssModularTuning& tuning = s.modular;
  const ControllerModel::Parameters nominal = model.nominal_parameters();
  ParameterIdentifier<ControllerModel>::ParameterVector magnitude;
  magnitude << nominal.theta.cwiseAbs(), nominal.b.cwiseAbs();
  ParameterIdentifier<ControllerModel>::Options options;
  options.filter_rate = tuning.filter_rate_rad_s;
  options.prior_sd = s.gamma * tuning.prior_sd * magnitude;
  options.drift_intensity = s.gamma * s.gamma * tuning.drift_per_s * magnitude.cwiseAbs2();
  // Never below the default σ's: the factor also covers the model's own errors, which do not
  // shrink with the noise (trusting quieter sensors more let those errors into the estimates).
  const ehss::PhysicalState sigma = default_sensor_noise(model.nominal()) *
                                    (s.sampling.noise ? std::max(1.0, s.sampling.noise_scale) : 1.0);
  options.equation_sd = tuning.equation_sd_factor * tuning.filter_rate_rad_s * model.to_model(sigma).cwiseAbs();
  ParameterIdentifier<ControllerModel>::ParameterVector centre;
  centre << nominal.theta, nominal.b;
  for (int j = 0; j < centre.size(); ++j) {
    const double a = centre(j) / tuning.box, b = centre(j) * tuning.box;
    options.lower(j) = std::min(a, b);
    options.upper(j) = std::max(a, b);
  }
  options.measured = s.sampling.sensors;
  // The sensors' own σ (and the encoder's rounding), for the errors-in-variables compensation.
  const sim::MeasurementModel<5>::Options sensors = make_measurement(s, model).options();
  options.sensor_sd = (sensors.noise_sd.cwiseAbs2() + sensors.quantum.cwiseAbs2() / 12.0).cwiseSqrt();
  if (s.estimates == EhssEstimates::truth) {
    // The oracle: the rig's own parameters, held (its box widened to hold them).
    const ControllerModel::Parameters truth = model.parameters_of(s.plant_parameters);
    ParameterIdentifier<ControllerModel>::ParameterVector stacked;
    stacked << truth.theta, truth.b;
    options.prior_sd.setZero();
    options.lower = options.lower.cwiseMin(stacked);
    options.upper = options.upper.cwiseMax(stacked);
    return ParameterIdentifier<ControllerModel>(model, options, truth);
  }
  return ParameterIdentifier<ControllerModel>(model, options, nominal);
}

// |x̄3| (spool, per unit) beyond which the real plant's flow no longer follows the model: the
// stroke limit less the margin; +∞ elsewhere.
ControllerModel::State ehss_model_limit(const EhssScenario& s, const ControllerModel& model) {
  ControllerModel::State limit = ControllerModel::State::Constant(std::numeric_limits<double>::infinity());
  if (s.plant == EhssPlantKind::real && s.spool_stroke_limit_m > 0.0)
    limit(3) = (1.0 - s.modular.saturation_margin) * s.spool_stroke_limit_m / model.scaling().spool_m;
  return limit;
}

}  // namespace detail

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

std::vector<std::string> ehss_sampled_columns(const std::array<bool, 5>& sensors) {
  std::vector<std::string> columns{"u_computed"};
  for (int i = 0; i < 5; ++i)
    if (sensors[i]) columns.push_back(std::string(ehss_sensor_names()[i]) + "_meas");
  return columns;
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
  const SimulationOptions& simulation = scenario.simulation;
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

EhssRunResult run_ehss_simulation(const EhssScenario& s, TraceSink& sink) {
  validate(s);
  const ControllerModel model(s.controller_nominal, ehss::Scaling{});
  const AnyReference reference = model_reference(s.reference_case, model.scaling().length_m);
  if (s.controller_kind == EhssControllerKind::pid) return run_pid(s, model, reference, sink);
  const EhssGains gains = s.design == EhssDesign::robust    ? robust_design_gains(s.c, s.gamma, model.nominal_parameters(), s.robust)
                          : s.design == EhssDesign::modular ? modular_design_gains(s.c, s.modular)
                                                            : normalized_gains(s.c, s.gamma, model.nominal_parameters());
  const GenericController generic(model, reference, gains);
  auto run = [&](const auto& controller) {
    return s.sampling.sampled() ? run_sampled(s, controller, model, generic, sink)
                                : run_continuous(s, controller, model, generic, sink);
  };
  if (s.controller_path == ControllerPath::dual_numbers || s.design != EhssDesign::thesis) return run(generic);
  return run(ehss::FastController(model, reference, gains));
}

}  // namespace backstep::sim
