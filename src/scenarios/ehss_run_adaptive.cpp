// The runs of the adaptive controller, both paths (the generated closed form, the generic
// dual-number core): continuous, with the controller inside the ODE (the thesis' setting) and the
// mode analysis along it, and sampled as on a DSP, each design's controller at the sample rate.
// One translation unit: the generic controller's instantiation, the long one to compile, is
// shared by all four.
#include "ehss_runner.hpp"

#include "backstep/sim/closed_loop.hpp"
#include "backstep/sim/observed_controller.hpp"
#include "backstep/sim/sampled_controller.hpp"
#include "backstep/sim/sampled_modular_controller.hpp"
#include "backstep/sim/simulate.hpp"

namespace backstep::scenarios::runner {
namespace {

template <class Controller>
EhssRunResult run_continuous_loop(const EhssScenario& s, const Controller& controller,
                             const ControllerModel& model, const GenericController& generic,
                             sim::TraceSink& sink) {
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

template <class Controller, class Dsp>
EhssRunResult run_sampled_dsp(const EhssScenario& s, const Controller& controller, Dsp dsp,
                              const ControllerModel& model, const GenericController& generic,
                              sim::TraceSink& sink) {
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
  run_into(result, metrics, [&] { return loop.run(x0, s.simulation, write_row, [&sink] { sink.poll(); }); });
  result.estimates = estimate_summaries(loop.controller(), s, model);
  return result;
}

template <class Controller>
EhssRunResult run_sampled_loop(const EhssScenario& s, const Controller& controller,
                          const ControllerModel& model, const GenericController& generic,
                          sim::TraceSink& sink) {
  if (s.design == EhssDesign::modular) {
    std::optional<sim::StrictFeedbackKalmanFilter<ControllerModel>> filter;
    if (s.modular.state_filter) filter.emplace(make_filter(s, model));
    return run_sampled_dsp(s, controller,
                           sim::SampledModularController<Controller>(controller, detail::make_ehss_identifier(s, model),
                                                                     make_sampled_options(s, model), std::move(filter),
                                                                     detail::ehss_model_limit(s, model)),
                           model, generic, sink);
  }
  const ehss::ControllerModel::Parameters nominal = model.nominal_parameters();
  sim::SampledTuningController<Controller> dsp(controller, nominal.extended_theta(), nominal.rho(),
                                               1.0 / s.sampling.sample_rate_hz);
  // The filter estimates what the sensors do not read (the robust design always filters).
  if (s.design == EhssDesign::robust || !every_sensor(s.sampling.sensors))
    return run_sampled_dsp(s, controller, sim::ObservedSampledController<Controller>(std::move(dsp), make_filter(s, model)),
                           model, generic, sink);
  return run_sampled_dsp(s, controller, std::move(dsp), model, generic, sink);
}

}  // namespace

EhssRunResult run_continuous(const EhssScenario& s, const GenericController& controller, const ControllerModel& model,
                             const GenericController& generic, sim::TraceSink& sink) {
  return run_continuous_loop(s, controller, model, generic, sink);
}
EhssRunResult run_continuous(const EhssScenario& s, const ehss::FastController& controller,
                             const ControllerModel& model, const GenericController& generic, sim::TraceSink& sink) {
  return run_continuous_loop(s, controller, model, generic, sink);
}
EhssRunResult run_sampled(const EhssScenario& s, const GenericController& controller, const ControllerModel& model,
                          const GenericController& generic, sim::TraceSink& sink) {
  return run_sampled_loop(s, controller, model, generic, sink);
}
EhssRunResult run_sampled(const EhssScenario& s, const ehss::FastController& controller, const ControllerModel& model,
                          const GenericController& generic, sim::TraceSink& sink) {
  return run_sampled_loop(s, controller, model, generic, sink);
}

}  // namespace backstep::scenarios::runner
