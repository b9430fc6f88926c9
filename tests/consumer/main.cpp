// Describes the thesis example (2.66) as a plant and evaluates its controller once; then runs
// the closed loop of its own plant (motor_plant.hpp) on the controller generated for it at build
// time (CMakeLists.txt). Exits 0 when the laws come out finite, the errors vanish where they
// must, the generated law equals the dual path and the loop tracks the reference.
#include <array>
#include <cmath>
#include <cstdio>

#include <backstep/backstep.hpp>
#include <backstep/codegen/generated_controller.hpp>

#include "MotorLaw.hpp"
#include "motor_plant.hpp"

struct Example {
  static constexpr int n = 2, p = 2;
  static constexpr std::array<int, n> coefficient_sign{0, 0};
  template <class S>
  S beta(int, const std::array<S, n>&) const { return S(1.0); }
  template <class S>
  std::array<S, p> phi(int i, const std::array<S, n>& x) const {
    if (i == 0) return {x[0] * x[0], S(0.0)};
    return {S(0.0), x[1]};
  }
};

bool example_266() {
  using Controller = backstep::TuningFunctionController<Example, backstep::SineReference>;
  Controller::Gains gains;
  gains.c << 1.0, 1.0;
  gains.Gamma.setIdentity();
  const Controller controller(Example{}, backstep::SineReference{1.0, 2.0, 0.0, 0.0}, gains);
  const auto out = controller.evaluate(Controller::StateVector(0.0, 2.0), Controller::ThetaVector::Zero(), {}, 0.0);
  std::printf("u = %g, z = (%g, %g)\n", out.u, out.z(0), out.z(1));
  // At t = 0: y_r = 0, ẏ_r = 2, so z1 = 0 and z2 = x2 - ẏ_r = 0.
  return std::isfinite(out.u) && out.z.norm() < 1e-15;
}

// The motor's closed loop (true θ = [-0.5, -0.3, -2], b3 = 3) under the generated controller,
// explicit Euler at 0.1 ms for 10 s: the tracking error of the last second is small.
bool motor_generated() {
  using Plant = consumer::MotorPlant;
  using Reference = backstep::SineReference;
  using Generated = backstep::codegen::GeneratedController<consumer::generated::MotorLaw, Plant, Reference>;
  using Dual = backstep::TuningFunctionController<Plant, Reference>;
  const Reference reference{0.5, 1.0, 0.0, 0.0};
  Generated::Gains gains;
  gains.c << 5.0, 5.0, 5.0;
  gains.Gamma = Generated::ThetaMatrix::Identity();
  gains.gamma << 1.0;
  const Generated controller(Plant{}, reference, gains);
  const Dual dual(Plant{}, reference, gains);
  backstep::StrictFeedbackParameters<Plant> truth;
  truth.theta << -0.5, -0.3, -2.0;
  truth.b << 3.0;
  Generated::StateVector x(0.2, 0.0, 0.0);
  Generated::ThetaVector theta_hat = Generated::ThetaVector::Zero();
  Generated::RhoVector rho_hat(1.0);
  double worst_difference = 0.0, late_error = 0.0;
  const double dt = 1e-4;
  for (int k = 0; k < 100000; ++k) {
    const double t = k * dt;
    const auto out = controller.evaluate(x, theta_hat, rho_hat, t);
    if (k % 1000 == 0) {
      const auto check = dual.evaluate(x, theta_hat, rho_hat, t);
      worst_difference = std::fmax(worst_difference, std::abs(out.u - check.u) / std::fmax(1.0, std::abs(check.u)));
    }
    if (t >= 9.0) late_error = std::fmax(late_error, std::abs(out.z(0)));
    x += dt * backstep::strict_feedback_vector_field(Plant{}, truth, x, out.u);
    theta_hat += dt * out.theta_hat_dot;
    rho_hat += dt * out.rho_hat_dot;
  }
  std::printf("motor (generated, %ld operations): max |u - u_dual|/max(1,|u_dual|) = %.2e, "
              "max |e| over the last second = %.2e\n",
              consumer::generated::MotorLaw::kOperations, worst_difference, late_error);
  return worst_difference <= 1e-12 && late_error < 1e-2 && x.allFinite();
}

int main() {
  const bool ok_example = example_266();
  const bool ok_motor = motor_generated();
  return ok_example && ok_motor ? 0 : 1;
}
