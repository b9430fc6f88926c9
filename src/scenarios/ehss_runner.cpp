// What the EHSS runners share: the loop a scenario describes, the trace's columns, and the
// modular design's identifier as a scenario configures it.
#include "ehss_runner.hpp"

#include <cstdio>

#include "backstep/parameter_identifier.hpp"

namespace backstep::scenarios::runner {

double command_limit_model(const EhssScenario& s, const ControllerModel& model) {
  return s.spool_command_limit_m > 0.0 ? s.spool_command_limit_m / model.scaling().spool_m
                                       : std::numeric_limits<double>::infinity();
}

double loop_command_limit_m(const EhssScenario& s) {
  double limit = s.spool_command_limit_m > 0.0 ? s.spool_command_limit_m : std::numeric_limits<double>::infinity();
  if (runs_modular(s) && s.sampling.sampled() && s.plant == EhssPlantKind::real && s.spool_stroke_limit_m > 0.0)
    limit = std::min(limit, s.spool_stroke_limit_m);
  return limit;
}

double applied_command_limit_m(const EhssScenario& s) {
  const double limit = loop_command_limit_m(s);
  return s.controller_kind == EhssControllerKind::pid ? std::min(limit, s.pid.spool_limit_m) : limit;
}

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

ControllerModel::State sensor_quanta(const EhssScenario& s, const ControllerModel& model) {
  ehss::PhysicalState resolution = ehss::PhysicalState::Zero();
  resolution(0) = s.sampling.position_resolution_m;
  resolution(2) = s.sampling.pressure_resolution_pa;
  return model.to_model(resolution).cwiseAbs();
}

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

sim::SampledDataOptions make_sampled_options(const EhssScenario& s, const ControllerModel& model) {
  sim::SampledDataOptions options;
  options.sample_period_s = 1.0 / s.sampling.sample_rate_hz;
  options.delay_samples = s.sampling.delay_samples;
  options.integrator = s.sampling.integrator;
  options.command_limit = loop_command_limit_m(s) / model.scaling().spool_m;
  options.state_names = {"the load position x_L (model units)", "the load velocity v_L (model units)",
                         "the load pressure P_L (model units; the limit is 95 % of P_s)",
                         "the spool position x_v (model units)", "the spool velocity v_v (model units)"};
  return options;
}

ControllerModel::State sampled_state_limit(const EhssScenario& s, const ControllerModel& model) {
  ControllerModel::State limit = ControllerModel::State::Constant(std::numeric_limits<double>::infinity());
  ehss::PhysicalState pressure = ehss::PhysicalState::Zero();
  pressure(2) = kDivergedLoadPressureFraction * s.plant_parameters.supply_pressure_pa;
  limit(2) = std::abs(model.to_model(pressure)(2));
  return limit;
}

void check_finite(const std::vector<double>& row, const std::vector<std::string>& columns, double t) {
  for (std::size_t i = 0; i < row.size(); ++i) {
    if (!std::isfinite(row[i])) {
      std::ostringstream message;
      message << "non-finite " << columns[i] << " at t = " << t << " s";
      throw std::runtime_error(message.str());
    }
  }
}

std::vector<std::string> trace_columns(const EhssScenario& s, std::vector<std::string> columns) {
  if (!s.sampling.sampled()) return columns;
  for (const std::string& column : ehss_sampled_columns(s.sampling.sensors)) columns.push_back(column);
  if (runs_modular(s))
    for (const std::string& column : ehss_modular_columns()) columns.push_back(column);
  return columns;
}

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

std::size_t write_sampled_columns(std::vector<double>& row, std::size_t k, double u_computed_m,
                                  const ehss::PhysicalState& measured, const std::array<bool, 5>& sensors) {
  row[k++] = u_computed_m;
  for (int i = 0; i < 5; ++i)
    if (sensors[i]) row[k++] = measured(i);
  return k;
}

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

sim::StrictFeedbackKalmanFilter<ControllerModel> make_filter(const EhssScenario& s, const ControllerModel& model) {
  sim::StrictFeedbackKalmanFilter<ControllerModel>::Options options;
  const ehss::PhysicalState sigma = default_sensor_noise(model.nominal()) *
                                    (s.sampling.noise && s.sampling.noise_scale > 0.0 ? s.sampling.noise_scale : 1.0);
  options.measurement_sd = model.to_model(sigma).cwiseAbs();
  options.initial_sd = options.measurement_sd;
  options.measured = s.sampling.sensors;
  options.quantum = sensor_quanta(s, model);
  const EhssRobustTuning& tuning = s.robust;
  for (int i = 0; i < 5; ++i) options.process_noise_intensity(i) = tuning.process_noise[i];
  // The model's β is real below P_s: keep the pressure estimate within ±95 % of the nominal P_s.
  ehss::PhysicalState pressure = ehss::PhysicalState::Zero();
  pressure(2) = kDivergedLoadPressureFraction * model.nominal().supply_pressure_pa;
  options.upper(2) = std::abs(model.to_model(pressure)(2));
  options.lower(2) = -options.upper(2);
  return sim::StrictFeedbackKalmanFilter<ControllerModel>(model, options, model.to_model(ehss::PhysicalState::Zero()));
}

}  // namespace backstep::scenarios::runner

namespace backstep::scenarios::detail {

using ehss::ControllerModel;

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
  ControllerModel::State limit = ControllerModel::State::Constant(std::numeric_limits<double>::infinity());
  if (s.plant == EhssPlantKind::real && s.spool_stroke_limit_m > 0.0)
    limit(3) = (1.0 - s.modular.saturation_margin) * s.spool_stroke_limit_m / model.scaling().spool_m;
  return limit;
}

}  // namespace backstep::scenarios::detail
