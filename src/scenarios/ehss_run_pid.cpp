// The PID baseline, continuous or sampled.
#include "ehss_runner.hpp"

#include "backstep/sim/simulate.hpp"

namespace backstep::scenarios::runner {
namespace {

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
  PidRowWriter(const RunParts& parts, sim::TraceSink& sink, EhssRunResult& result, RunMetrics& metrics)
      : rows_(parts, sink, result, metrics) {}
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

}  // namespace

EhssRunResult run_pid(const RunParts& parts, sim::TraceSink& sink) {
  const ControllerModel& model = parts.model;
  const AnyReference& reference = parts.reference;
  EhssRunResult result;
  RunMetrics metrics(parts.trace);
  PidRowWriter writer(parts, sink, result, metrics);
  const double length = model.scaling().length_m;
  if (!parts.sampled) {
    const PidLoop loop(parts.rig.plant, model, reference, parts.controller.pid);
    auto write_row = [&](double t, const PidLoop::Vector& y) {
      const ehss::PhysicalState x = model.to_physical(y.head<5>());
      const PidLoop::Command c = loop.command(t, x, y);
      writer.write(t, x(0) + c.error_m, x, c.u_m, y(5) * length);
      writer.finish(t, c.u_m);
    };
    const PidLoop::Vector y0 = PidLoop::Vector::Zero();
    run_into(result, metrics, [&] { return simulate(loop, y0, parts.simulation, write_row); });
    return result;
  }
  const SampledParts& sampled = *parts.sampled;
  SampledPid dsp(model, reference, parts.controller.pid, sampled.options.sample_period_s);
  auto loop = sim::make_sampled_loop(std::move(dsp), EhssPlantField{parts.rig.plant, model}, sampled.measurement,
                                     sampled.options, sampled.state_limit);
  using Loop = decltype(loop);
  auto write_row = [&](const typename Loop::Snapshot& snapshot, const SampledPid& held) {
    const ehss::PhysicalState x = model.to_physical(snapshot.x);
    const double u_m = model.spool_command_m(snapshot.applied_command);
    const std::size_t k = writer.write(snapshot.t, reference(snapshot.t) * length, x, u_m, held.integral_m_s());
    write_sampled_columns(writer.row(), k, model.spool_command_m(snapshot.computed_command),
                          model.to_physical(snapshot.measured), sampled.sensors());
    writer.finish(snapshot.t, u_m);
  };
  const ControllerModel::State x0 = ControllerModel::State::Zero();
  run_into(result, metrics, [&] { return loop.run(x0, parts.simulation, write_row, [&sink] { sink.poll(); }); });
  return result;
}

}  // namespace backstep::scenarios::runner
