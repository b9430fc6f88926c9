// What the EHSS runners share (a private header of backstep::ehss_simulation): the runners of
// each kind of run, which take a scenario's parts (ehss_run_parts.hpp), the trace's rows and the
// run's metrics.
#pragma once

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <limits>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "backstep/ehss/fast_controller.hpp"
#include "backstep/ehss/model.hpp"
#include "backstep/lyapunov.hpp"
#include "backstep/scenarios/ehss_closed_loop.hpp"
#include "backstep/scenarios/ehss_simulation.hpp"
#include "backstep/sim/kalman_filter.hpp"
#include "backstep/sim/linearization.hpp"
#include "backstep/sim/measurement_model.hpp"
#include "backstep/sim/metrics.hpp"
#include "backstep/sim/sampled_loop.hpp"
#include "ehss_identifier.hpp"
#include "ehss_run_parts.hpp"

namespace backstep::scenarios::runner {

using ehss::ControllerModel;
using GenericController = EhssGenericController;

// ---- The runners (ehss_run_adaptive.cpp, ehss_run_pid.cpp), of a scenario's parts ----

/// `Controller`: GenericController or ehss::FastController (instantiated in ehss_run_adaptive.cpp).
template <class Controller>
EhssRunResult run_continuous(const RunParts& parts, const Controller& controller, const GenericController& generic,
                             sim::TraceSink& sink);
template <class Controller>
EhssRunResult run_sampled(const RunParts& parts, const Controller& controller, const GenericController& generic,
                          sim::TraceSink& sink);
EhssRunResult run_pid(const RunParts& parts, sim::TraceSink& sink);

/// Stops a run whose loop has gone unstable, with the reason (docs/cli.md, "Trace columns").
void check_divergence(double t, double error_m, double load_pressure_pa, double supply_pressure_pa);
EhssModeSample mode_sample(double t, const sim::ModeAnalysis& analysis);

// ---- The trace ----

/// Throws naming the first non-finite value of a row: no NaN reaches a trace.
void check_finite(const std::vector<double>& row, const std::vector<std::string>& columns, double t);
/// Columns every EHSS row starts with: t, y_r, the plant state (SI), u, e. Returns the next one.
std::size_t write_plant_columns(std::vector<double>& row, double t, double reference_m,
                                const ehss::PhysicalState& x, double u_m);
/// The sampled columns: u_computed, then the measured states in SI. Returns the next column.
std::size_t write_sampled_columns(std::vector<double>& row, std::size_t k, double u_computed_m,
                                  const ehss::PhysicalState& measured, const std::array<bool, 5>& sensors);
/// A reading of the measured states in SI from column k (the identifier's second reading).
/// Returns the next column.
std::size_t write_measured_states(std::vector<double>& row, std::size_t k, const ehss::PhysicalState& reading,
                                  const std::array<bool, 5>& sensors);

template <class Dsp, class = void>
struct has_identifier : std::false_type {};
template <class Dsp>
struct has_identifier<Dsp, std::void_t<decltype(std::declval<const Dsp&>().identifier())>> : std::true_type {};

// The modular design's identification (its trace columns, the controller unit's report): σ of
// each identified parameter, then b̂5, written from `out` on; nothing for the other designs.
template <class Dsp, class Iterator>
void write_identification(const Dsp& dsp, Iterator out) {
  if constexpr (has_identifier<Dsp>::value) {
    const auto sd = dsp.identifier().standard_deviation();
    for (Eigen::Index j = 0; j < sd.size(); ++j) *out++ = sd(j);
    *out = dsp.identifier().estimate()(sd.size() - 1);
  } else {
    (void)dsp, (void)out;
  }
}

// ϑ's final values with σ and the rig's true values.
template <class Dsp>
std::vector<EhssEstimateSummary> estimate_summaries(const Dsp& dsp, const RigParts& rig) {
  if constexpr (has_identifier<Dsp>::value) {
    const ControllerModel::Parameters& truth = rig.true_parameters;
    Eigen::Matrix<double, 9, 1> true_values;
    true_values << truth.theta, truth.b;
    return detail::ehss_estimate_summaries(dsp.identifier(), true_values);
  } else {
    (void)dsp, (void)rig;
    return {};
  }
}

class RunMetrics {
 public:
  explicit RunMetrics(const TraceParts& trace) : all_(trace.settle_band_m) {}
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
  sim::TrackingMetrics all_;
  sim::TrackingMetrics after_2s_;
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

// The trace of a run: its header, each row checked and handed over, the metrics and peaks
// kept, a diverging run stopped. The columns every EHSS row starts with are written here.
class RowWriter {
 public:
  RowWriter(const RunParts& parts, sim::TraceSink& sink, EhssRunResult& result, RunMetrics& metrics)
      : sink_(sink), result_(result), metrics_(metrics), columns_(parts.trace.columns), row_(columns_.size()),
        command_limit_m_(parts.trace.applied_command_limit_m), supply_pressure_pa_(parts.rig.supply_pressure_pa) {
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
        std::abs(last_load_pressure_pa_) < kDivergedLoadPressureFraction * supply_pressure_pa_) {
      std::ostringstream message;
      message << "saturated: |e| = " << std::abs(last_error_m_) << " m exceeds " << kDivergedTrackingError_m
              << " m at t = " << t << " s with the spool command at its limit (" << command_limit_m_
              << " m) since t = " << saturated_since_s_
              << " s: the actuator cannot follow the reference (the states stay bounded, |P_L| = "
              << std::abs(last_load_pressure_pa_) << " Pa)";
      throw std::runtime_error(message.str());
    }
    check_divergence(t, last_error_m_, last_load_pressure_pa_, supply_pressure_pa_);
  }
  std::vector<double>& row() { return row_; }

 private:
  sim::TraceSink& sink_;
  EhssRunResult& result_;
  RunMetrics& metrics_;
  std::vector<std::string> columns_;
  std::vector<double> row_;
  double last_error_m_ = 0.0;
  double last_load_pressure_pa_ = 0.0;
  double command_limit_m_;
  double supply_pressure_pa_;
  double saturated_since_s_ = std::numeric_limits<double>::quiet_NaN();
};

// The adaptive controller's rows: z, V, Q and the estimates after the plant's columns; `x` is the
// true state, the estimates those in use.
template <class Controller>
class AdaptiveRowWriter {
 public:
  AdaptiveRowWriter(const RunParts& parts, const Controller& controller, const GenericController& generic,
                    sim::TraceSink& sink, EhssRunResult& result, RunMetrics& metrics)
      : controller_(controller), model_(parts.model), supply_pressure_pa_(parts.rig.supply_pressure_pa),
        rows_(parts, sink, result, metrics) {
    // V needs the true parameters (in the model's coordinates) and Γ positive definite.
    if (parts.controller.lyapunov_trace) lyapunov_.emplace(generic, parts.rig.true_parameters);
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

}  // namespace backstep::scenarios::runner
