// A motor positions a load with unknown friction θ and unknown torque gain b > 0:
// ẋ1 = x2, ẋ2 = b u − θ x2. The controller tracks y_r = sin t knowing neither, and learns both
// (exit status 0 when it does: a ctest test; README.md shows the middle of this file).
#include <backstep/backstep.hpp>
#include <cmath>
#include <cstdio>

struct Motor {
  static constexpr int n = 2, p = 1;                            // states, parameters θ
  static constexpr std::array<int, n> coefficient_sign{0, +1};  // b of step 2: unknown, > 0
  template <class S> S beta(int, const std::array<S, n>&) const { return S(1.0); }
  template <class S> std::array<S, p> phi(int i, const std::array<S, n>& x) const {
    return {i == 0 ? S(0.0) : -x[1]};
  }
};

int main() {
  using Controller = backstep::TuningFunctionController<Motor, backstep::SineReference>;
  Controller::Gains gains;
  gains.c << 5.0, 5.0;  // c_i > 0
  gains.Gamma << 10.0;  // adaptation of θ̂
  gains.gamma << 10.0;  // adaptation of ϱ̂, the estimate of 1/b
  const Controller controller(Motor{}, backstep::SineReference{1.0, 1.0}, gains);
  Controller::StateVector x = Controller::StateVector::Zero();
  Controller::ThetaVector theta_hat = Controller::ThetaVector::Zero();
  Controller::RhoVector rho_hat = Controller::RhoVector::Ones();
  const double theta = 0.5, b = 2.0, h = 1e-4;  // the truth, and an Euler step (s)
  double worst_late_error = 0.0;
  for (double t = 0.0; t < 20.0; t += h) {
    const Controller::Output out = controller.evaluate(x, theta_hat, rho_hat, t);
    const Controller::StateVector dx(x(1), b * out.u - theta * x(1));
    x += h * dx;
    theta_hat += h * out.theta_hat_dot;
    rho_hat += h * out.rho_hat_dot;
    if (t > 15.0) worst_late_error = std::fmax(worst_late_error, std::abs(x(0) - std::sin(t + h)));
  }
  std::printf("max |e| over t > 15 s: %.2e; theta_hat = %.3f, 1/rho_hat = %.3f\n", worst_late_error,
              theta_hat(0), 1.0 / rho_hat(0));
  const bool learned = std::abs(theta_hat(0) - theta) < 0.01 && std::abs(1.0 / rho_hat(0) - b) < 0.02;
  return worst_late_error < 1e-3 && learned ? 0 : 1;
}
