#include "backstep/scenarios/example_266.hpp"

#include "backstep/examples/thesis_example_266.hpp"
#include "backstep/lyapunov.hpp"
#include "backstep/reference.hpp"
#include "backstep/sim/closed_loop.hpp"
#include "backstep/strict_feedback.hpp"
#include "backstep/tuning_controller.hpp"

namespace backstep::scenarios {

sim::SimulationOutcome run_example_266(double duration_s, sim::TraceSink& sink) {
  using Plant = examples::ThesisExample266;
  using Controller = TuningFunctionController<Plant, SineReference>;
  Controller::Gains gains;
  gains.c << 1.0, 1.0;
  gains.Gamma.setIdentity();
  const Controller controller(Plant{}, SineReference{1.0, 2.0, 0.0, 0.0}, gains);
  StrictFeedbackParameters<Plant> truth;
  truth.theta << 1.0, 2.0;
  const LyapunovFunction<Plant, SineReference> lyapunov(controller, truth);
  auto plant_field = [truth](const Controller::StateVector& x, double u) {
    return strict_feedback_vector_field(Plant{}, truth, x, u);
  };
  const sim::ClosedLoop loop(controller, plant_field, Controller::ThetaVector::Ones(), Controller::RhoVector{});
  sim::SimulationOptions options;
  options.duration_s = duration_s;
  options.output_step_s = 0.01;
  sink.header({"t", "y_r", "x1", "x2", "u", "e", "z1", "z2", "V", "Q", "theta1_hat", "theta2_hat"});
  Controller::Output out;
  auto write_row = [&](double t, const auto& y) {
    const auto s = loop.unpack(y);
    controller.evaluate(s.x, s.theta_hat, s.rho_hat, t, out);
    const double reference = controller.reference()(t);
    sink.row({t, reference, s.x(0), s.x(1), out.u, s.x(0) - reference, out.z(0), out.z(1),
              lyapunov.value_from_errors(out.z, s.theta_hat, s.rho_hat), s.dissipation_integral,
              s.theta_hat(0), s.theta_hat(1)});
  };
  return simulate(loop, loop.pack(Controller::StateVector::Zero(), Controller::ThetaVector::Zero(),
                                  Controller::RhoVector{}), options, write_row);
}

}  // namespace backstep::scenarios
