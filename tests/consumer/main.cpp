// Describes the thesis example (2.66) as a plant and evaluates its controller once; then runs
// the closed loop of its own plant (motor_plant.hpp) on the controller generated for it at build
// time (CMakeLists.txt). Exits 0 when the laws come out finite, the errors vanish where they
// must, the generated law equals the dual path and the loop tracks the reference.
//   consumer --sampled-trace FILE.csv
// also writes the motor's sampled loop on the dual path (1 kHz, the plant by RK4 between
// samples), the trace its controller FMU reproduces in FMPy (fmu_closed_loop.py).
#include <array>
#include <cmath>
#include <cstdio>
#include <cstring>

#include <backstep/backstep.hpp>
#include <backstep/codegen/generated_controller.hpp>
#include <backstep/sim/sampled_controller.hpp>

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

// The motor's sampled loop on the dual path, written as t, u, z[i], Theta_hat[j], rho_hat[1] per
// sample: 1 ms samples, the command held over 10 RK4 steps of 0.1 ms, 10 s.
bool write_sampled_trace(const char* path) {
  using Plant = consumer::MotorPlant;
  using Dual = backstep::TuningFunctionController<Plant, backstep::SineReference>;
  Dual::Gains gains;
  gains.c << 5.0, 5.0, 5.0;
  gains.Gamma.setIdentity();
  gains.gamma << 1.0;
  const double period_s = 1e-3;
  backstep::sim::SampledTuningController<Dual> controller(
      Dual(Plant{}, backstep::SineReference{0.5, 1.0, 0.0, 0.0}, gains), Dual::ThetaVector::Zero(),
      Dual::RhoVector(1.0), period_s);
  backstep::StrictFeedbackParameters<Plant> truth;
  truth.theta << -0.5, -0.3, -2.0;
  truth.b << 3.0;
  auto f = [&](const Dual::StateVector& x, double u) { return backstep::strict_feedback_vector_field(Plant{}, truth, x, u); };
  std::FILE* out = std::fopen(path, "w");
  if (out == nullptr) return false;
  std::fprintf(out, "t,u,z[1],z[2],z[3],Theta_hat[1],Theta_hat[2],Theta_hat[3],rho_hat[1]\n");
  Dual::StateVector x(0.2, 0.0, 0.0);
  const int substeps = 10;
  const double h = period_s / substeps;
  for (long k = 0; k <= 10000; ++k) {
    const double t = k * period_s;
    const double u = controller.sample(t, x);
    const auto& last = controller.last_output();
    std::fprintf(out, "%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g\n", t, u, last.z(0), last.z(1),
                 last.z(2), controller.theta_hat()(0), controller.theta_hat()(1), controller.theta_hat()(2),
                 controller.rho_hat()(0));
    for (int s = 0; s < substeps; ++s) {
      const Dual::StateVector k1 = f(x, u), k2 = f(x + 0.5 * h * k1, u), k3 = f(x + 0.5 * h * k2, u),
                              k4 = f(x + h * k3, u);
      x += h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
    }
  }
  return std::fclose(out) == 0 && x.allFinite();
}

int main(int argc, char** argv) {
  if (argc == 3 && std::strcmp(argv[1], "--sampled-trace") == 0) return write_sampled_trace(argv[2]) ? 0 : 1;
  if (argc != 1) {
    std::fprintf(stderr, "usage: %s [--sampled-trace FILE.csv]\n", argv[0]);
    return 2;
  }
  const bool ok_example = example_266();
  const bool ok_motor = motor_generated();
  return ok_example && ok_motor ? 0 : 1;
}
