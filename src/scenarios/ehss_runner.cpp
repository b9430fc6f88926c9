// What the EHSS runners share: the divergence verdict, the trace's columns and the estimates'
// summary.
#include "ehss_runner.hpp"

#include <cstdio>

#include "backstep/parameter_identifier.hpp"
#include "ehss_identifier.hpp"

namespace backstep::scenarios::runner {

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

void check_finite(const std::vector<double>& row, const std::vector<std::string>& columns, double t) {
  for (std::size_t i = 0; i < row.size(); ++i) {
    if (!std::isfinite(row[i])) {
      std::ostringstream message;
      message << "non-finite " << columns[i] << " at t = " << t << " s";
      throw std::runtime_error(message.str());
    }
  }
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
  return write_measured_states(row, k, measured, sensors);
}

std::size_t write_measured_states(std::vector<double>& row, std::size_t k, const ehss::PhysicalState& reading,
                                  const std::array<bool, 5>& sensors) {
  for (int i = 0; i < 5; ++i)
    if (sensors[i]) row[k++] = reading(i);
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

}  // namespace backstep::scenarios::detail
