// The one place a scenario's fields become the parts of its run (ehss_run_parts.hpp), and the
// modular design's identifier as a scenario configures it (ehss_identifier.hpp).
#include "ehss_run_parts.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "ehss_identifier.hpp"
#include "ehss_scenario_queries.hpp"

namespace backstep::scenarios {
namespace runner {
namespace {

constexpr double kNone = std::numeric_limits<double>::infinity();

// The limit (m) a sampled loop puts on every command: the scenario's and, for the modular
// design on a real rig with a stroke, the stroke (its anti-windup).
double loop_command_limit_m(const EhssScenario& s) {
  double limit = s.spool_command_limit_m > 0.0 ? s.spool_command_limit_m : kNone;
  if (runs_modular(s) && s.sampling.sampled() && s.plant == EhssPlantKind::real && s.spool_stroke_limit_m > 0.0)
    limit = std::min(limit, s.spool_stroke_limit_m);
  return limit;
}

// The resolution of each sensor (0: none), in the controller's per-unit coordinates.
ControllerModel::State sensor_quanta(const EhssScenario& s, const ControllerModel& model) {
  ehss::PhysicalState resolution = ehss::PhysicalState::Zero();
  resolution(0) = s.sampling.position_resolution_m;
  resolution(2) = s.sampling.pressure_resolution_pa;
  return model.to_model(resolution).cwiseAbs();
}

// |x̄| limits of a sampled run: the load pressure's divergence bound.
ControllerModel::State sampled_state_limit(const EhssScenario& s, const ControllerModel& model) {
  ControllerModel::State limit = ControllerModel::State::Constant(kNone);
  ehss::PhysicalState pressure = ehss::PhysicalState::Zero();
  pressure(2) = kDivergedLoadPressureFraction * s.plant_parameters.supply_pressure_pa;
  limit(2) = std::abs(model.to_model(pressure)(2));
  return limit;
}

sim::SampledDataOptions make_sampled_options(const EhssScenario& s, const ControllerModel& model) {
  sim::SampledDataOptions options;
  options.sample_period_s = 1.0 / s.sampling.sample_rate_hz;
  options.delay_samples = s.sampling.delay_samples;
  options.integrator = s.sampling.integrator;
  options.command_limit = loop_command_limit_m(s) / model.scaling().spool_m;
  options.state_names = {"the load position x_L (model units)", "the load velocity v_L (model units)",
                         "the load pressure P_L (model units; the limit is 95 % of P_s)",
                         "the spool position x_v (model units)", "the spool velocity v_v (model units)"};
  // Only the identifier reads the second conversion; the law always reads the first.
  options.second_reading = identifier_reads_separately(s);
  return options;
}

// The Kalman filter of the robust and modular designs and of a run with a sensor missing: the
// controller's own model, the sensors' σ (the default noise's when the run has none, so that
// the filter's gains do not depend on the scenario).
sim::StrictFeedbackKalmanFilter<ControllerModel> make_filter(const EhssScenario& s, const ControllerModel& model) {
  sim::StrictFeedbackKalmanFilter<ControllerModel>::Options options;
  const ehss::PhysicalState sigma = default_sensor_noise(model.nominal()) *
                                    (s.sampling.noise && s.sampling.noise_scale > 0.0 ? s.sampling.noise_scale : 1.0);
  options.measurement_sd = model.to_model(sigma).cwiseAbs();
  options.initial_sd = options.measurement_sd;
  options.measured = s.sampling.sensors;
  options.quantum = sensor_quanta(s, model);
  for (int i = 0; i < 5; ++i) options.process_noise_intensity(i) = s.robust.process_noise[i];
  // One RK4 step per sample up to 200 µs: its error stays below 1 % of the filter's own σ at
  // 1–5 kHz (docs/sampled-data.md).
  options.max_substep_s = 2e-4;
  // The model's β is real below P_s: keep the pressure estimate within ±95 % of the nominal P_s.
  ehss::PhysicalState pressure = ehss::PhysicalState::Zero();
  pressure(2) = kDivergedLoadPressureFraction * model.nominal().supply_pressure_pa;
  options.upper(2) = std::abs(model.to_model(pressure)(2));
  options.lower(2) = -options.upper(2);
  options.state_names = {"x_L", "v_L", "P_L", "x_v", "v_v"};
  return sim::StrictFeedbackKalmanFilter<ControllerModel>(model, options, model.to_model(ehss::PhysicalState::Zero()));
}

// Does the design, on these sensors, run a Kalman filter? The robust design always filters,
// the modular one when asked, any design when a sensor is missing.
bool filters(const EhssScenario& s) {
  if (!s.sampling.sampled() || s.controller_kind != EhssControllerKind::tuning_functions) return false;
  if (s.design == EhssDesign::modular) return s.modular.state_filter;
  return s.design == EhssDesign::robust || !every_sensor(s.sampling.sensors);
}

EhssGains design_gains(const EhssScenario& s, const ControllerModel& model) {
  switch (s.design) {
    case EhssDesign::robust: return robust_design_gains(s.c, s.gamma, model.nominal_parameters(), s.robust);
    case EhssDesign::modular: return modular_design_gains(s.c, s.modular);
    case EhssDesign::thesis: break;
  }
  return normalized_gains(s.c, s.gamma, model.nominal_parameters());
}

ControllerParts controller_parts(const EhssScenario& s, const ControllerModel& model) {
  const bool modular = runs_modular(s) && s.sampling.sampled();
  std::optional<sim::StrictFeedbackKalmanFilter<ControllerModel>> filter;
  if (filters(s)) filter.emplace(make_filter(s, model));
  std::optional<ParameterIdentifier<ControllerModel>> identifier;
  if (modular) identifier.emplace(detail::make_ehss_identifier(s, model));
  return ControllerParts{s.controller_kind,
                         s.controller_path,
                         design_gains(s, model),
                         s.pid,
                         s.gamma > 0.0 && s.design != EhssDesign::modular,
                         s.spool_command_limit_m > 0.0 ? s.spool_command_limit_m / model.scaling().spool_m : kNone,
                         std::move(filter),
                         std::move(identifier),
                         detail::ehss_model_limit(s, model)};
}

TraceParts trace_parts(const EhssScenario& s) {
  std::vector<std::string> columns =
      s.controller_kind == EhssControllerKind::pid ? ehss_pid_trace_columns() : ehss_trace_columns();
  if (s.sampling.sampled()) {
    for (const std::string& column : ehss_sampled_columns(s.sampling.sensors)) columns.push_back(column);
    if (runs_modular(s))
      for (const std::string& column : ehss_modular_columns()) columns.push_back(column);
    if (identifier_reads_separately(s))
      for (const std::string& column : ehss_second_reading_columns(s.sampling.sensors)) columns.push_back(column);
  }
  const double loop_limit_m = loop_command_limit_m(s);
  return TraceParts{std::move(columns),
                    s.reference_case == EhssCase::step ? 0.02 * kStepHeight_m : std::numeric_limits<double>::quiet_NaN(),
                    s.controller_kind == EhssControllerKind::pid ? std::min(loop_limit_m, s.pid.spool_limit_m)
                                                                 : loop_limit_m,
                    s.modes_interval_s};
}

}  // namespace

sim::MeasurementModel<5> make_measurement(const EhssScenario& s, const ControllerModel& model) {
  sim::MeasurementModel<5>::Options options;
  if (s.sampling.noise)
    options.noise_sd = model.to_model(s.sampling.noise_scale * default_sensor_noise(model.nominal())).cwiseAbs();
  for (int i = 0; i < 5; ++i) options.noise_sd(i) *= s.sampling.noise_channel_scale[i];
  options.measured = s.sampling.sensors;
  options.quantum = sensor_quanta(s, model);
  options.seed = s.sampling.seed;
  return sim::MeasurementModel<5>(options);
}

RunParts assemble_run(const EhssScenario& s) {
  const ControllerModel model(s.controller_nominal, ehss::Scaling{});
  std::optional<SampledParts> sampled;
  if (s.sampling.sampled())
    sampled.emplace(SampledParts{make_measurement(s, model), make_sampled_options(s, model),
                                 sampled_state_limit(s, model)});
  return RunParts{model,
                  model_reference(s, model.scaling().length_m),
                  RigParts{make_plant(s), model.parameters_of(s.plant_parameters), s.plant_parameters.supply_pressure_pa},
                  controller_parts(s, model),
                  std::move(sampled),
                  trace_parts(s),
                  s.simulation};
}

}  // namespace runner

namespace detail {

using ehss::ControllerModel;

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
  const sim::MeasurementModel<5>::Options sensors = runner::make_measurement(s, model).options();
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
  ControllerModel::State limit = ControllerModel::State::Constant(runner::kNone);
  if (s.plant == EhssPlantKind::real && s.spool_stroke_limit_m > 0.0)
    limit(3) = (1.0 - s.modular.saturation_margin) * s.spool_stroke_limit_m / model.scaling().spool_m;
  return limit;
}

}  // namespace detail
}  // namespace backstep::scenarios
