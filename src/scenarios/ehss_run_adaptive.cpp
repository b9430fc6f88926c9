// The runs of the adaptive controller, both paths (the generated closed form, the generic
// dual-number core): continuous, with the controller inside the ODE (the thesis' setting) and the
// mode analysis along it, and sampled as on a DSP, each design's controller at the sample rate.
// One translation unit: the generic controller's instantiation, the long one to compile, is
// shared by all four.
#include "ehss_runner.hpp"

#include <utility>

#include "backstep/sim/closed_loop.hpp"
#include "backstep/sim/simulate.hpp"
#include "ehss_sampled_stack.hpp"

namespace backstep::scenarios::runner {

namespace {

// A drive reads its sensors in SI and converts the readings to the law's per-unit coordinates;
// the loop measures per unit. The round trip makes this controller read, to the bit, what the
// controller unit (ehss_units.hpp, the controller FMU) reads from the plant unit's SI outputs.
template <class Dsp>
class ReadsInSi {
 public:
  ReadsInSi(Dsp dsp, const ControllerModel& model) : dsp_(std::move(dsp)), model_(model) {}
  double sample(double t, const ControllerModel::State& measured) {
    return dsp_.sample(t, model_.to_model(model_.to_physical(measured)));
  }
  template <class D = Dsp, class = decltype(std::declval<D&>().sample(0.0, std::declval<const ControllerModel::State&>(),
                                                                      std::declval<const ControllerModel::State&>()))>
  double sample(double t, const ControllerModel::State& measured, const ControllerModel::State& second_reading) {
    return dsp_.sample(t, model_.to_model(model_.to_physical(measured)),
                       model_.to_model(model_.to_physical(second_reading)));
  }
  double dissipation_rate(double t, const ControllerModel::State& x) const { return dsp_.dissipation_rate(t, x); }
  const Dsp& dsp() const { return dsp_; }

 private:
  Dsp dsp_;
  ControllerModel model_;
};

template <class Controller, class Dsp>
EhssRunResult run_sampled_dsp(const RunParts& parts, const Controller& controller, Dsp dsp,
                              const GenericController& generic, sim::TraceSink& sink) {
  const ControllerModel& model = parts.model;
  const SampledParts& sampled = *parts.sampled;
  auto loop = sim::make_sampled_loop(ReadsInSi<Dsp>(std::move(dsp), model), EhssPlantField{parts.rig.plant, model},
                                     sampled.measurement, sampled.options, sampled.state_limit);
  EhssRunResult result;
  RunMetrics metrics(parts.trace);
  AdaptiveRowWriter<Controller> writer(parts, controller, generic, sink, result, metrics);
  double next_modes_time = 0.0;
  using Loop = decltype(loop);
  auto write_row = [&](const typename Loop::Snapshot& snapshot, const ReadsInSi<Dsp>& reader) {
    const Dsp& held = reader.dsp();
    const double u_m = model.spool_command_m(snapshot.applied_command);
    const std::size_t k = writer.write(snapshot.t, snapshot.x, held.theta_hat(), held.rho_hat(),
                                       snapshot.dissipation_integral, u_m);
    const std::size_t next = write_sampled_columns(writer.row(), k, model.spool_command_m(snapshot.computed_command),
                                                   model.to_physical(snapshot.measured), sampled.sensors());
    write_identification(held, writer.row().begin() + static_cast<std::ptrdiff_t>(next));
    if (sampled.options.second_reading)
      write_measured_states(writer.row(), next + ehss_modular_columns().size(),
                            model.to_physical(snapshot.second_measured), sampled.sensors());
    writer.finish(snapshot.t, u_m);
    // The modular design's law with the estimates of this moment held: its modes and the
    // largest sample period at which it stays stable (the identifier is stable at any period).
    if (parts.trace.modes_interval_s > 0.0 && snapshot.t >= next_modes_time) {
      const auto frozen = make_closed_loop(controller, parts.rig.plant, model);
      const auto y = frozen.pack(snapshot.x, held.theta_hat(), held.rho_hat());
      EhssModeSample sample = mode_sample(snapshot.t, sim::linearized_modes(frozen, snapshot.t, y));
      sample.sampled_max_stable_period_s =
          sim::SampledLinearization(controller, frozen.plant_field(), snapshot.x, held.theta_hat(), held.rho_hat(),
                                    snapshot.t)
              .largest_stable_period(1e-9, 1e-2, 73);
      result.modes.push_back(sample);
      next_modes_time += parts.trace.modes_interval_s;
    }
  };
  const ControllerModel::State x0 = model.to_model(ehss::PhysicalState::Zero());
  run_into(result, metrics, [&] { return loop.run(x0, parts.simulation, write_row, [&sink] { sink.poll(); }); });
  result.estimates = estimate_summaries(loop.controller().dsp(), parts.rig);
  return result;
}

}  // namespace

template <class Controller>
EhssRunResult run_continuous(const RunParts& parts, const Controller& controller, const GenericController& generic,
                             sim::TraceSink& sink) {
  const ControllerModel& model = parts.model;
  const double limit = parts.controller.continuous_command_limit;
  const auto loop = make_closed_loop(controller, parts.rig.plant, model, limit);
  const auto y0 = initial_state(loop, model);
  EhssRunResult result;
  RunMetrics metrics(parts.trace);
  AdaptiveRowWriter<Controller> writer(parts, controller, generic, sink, result, metrics);
  typename Controller::Output out;
  double next_modes_time = 0.0;
  auto write_row = [&](double t, const auto& y) {
    const auto state = loop.unpack(y);
    controller.evaluate(state.x, state.theta_hat, state.rho_hat, t, out);
    const double u_m = model.spool_command_m(std::clamp(out.u, -limit, limit));
    writer.write(t, state.x, state.theta_hat, state.rho_hat, state.dissipation_integral, u_m);
    writer.finish(t, u_m);
    if (parts.trace.modes_interval_s > 0.0 && t >= next_modes_time) {
      EhssModeSample sample = mode_sample(t, sim::linearized_modes(loop, t, y));
      sample.sampled_max_stable_period_s =
          sim::SampledLinearization(controller, loop.plant_field(), state.x, state.theta_hat, state.rho_hat, t)
              .largest_stable_period(1e-9, 1e-2, 73);
      result.modes.push_back(sample);
      next_modes_time += parts.trace.modes_interval_s;
    }
  };
  run_into(result, metrics, [&] { return simulate(loop, y0, parts.simulation, write_row); });
  return result;
}

template <class Controller>
EhssRunResult run_sampled(const RunParts& parts, const Controller& controller, const GenericController& generic,
                          sim::TraceSink& sink) {
  return with_sampled_stack(parts, controller, [&](auto dsp) {
    return run_sampled_dsp(parts, controller, std::move(dsp), generic, sink);
  });
}

// The two laws, the generic dual-number core and the generated closed form.
template EhssRunResult run_continuous(const RunParts&, const GenericController&, const GenericController&,
                                      sim::TraceSink&);
template EhssRunResult run_continuous(const RunParts&, const ehss::FastController&, const GenericController&,
                                      sim::TraceSink&);
template EhssRunResult run_sampled(const RunParts&, const GenericController&, const GenericController&,
                                   sim::TraceSink&);
template EhssRunResult run_sampled(const RunParts&, const ehss::FastController&, const GenericController&,
                                   sim::TraceSink&);

}  // namespace backstep::scenarios::runner
