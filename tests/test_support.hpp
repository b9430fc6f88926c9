// What several tests share: a scenario of the Lyapunov tests, a random adaptation-gain matrix,
// and a fixed-step RK4 closed loop of a plant in the class with its estimates (no ϱ̂) as states.
#pragma once

#include <random>

#include <Eigen/Core>

#include "backstep/strict_feedback.hpp"
#include "backstep/tuning_controller.hpp"

namespace backstep::test {

/// A random symmetric positive definite q×q matrix with condition number ~10, exactly symmetric.
template <int q>
Eigen::Matrix<double, q, q> random_spd(std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Eigen::Matrix<double, q, q> A;
  for (int i = 0; i < q; ++i)
    for (int j = 0; j < q; ++j) A(i, j) = u(rng);
  const Eigen::Matrix<double, q, q> spd = A * A.transpose() / q + 0.3 * Eigen::Matrix<double, q, q>::Identity();
  return (spd + spd.transpose()) / 2.0;
}

/// A plant, a reference, the controller's gains and the true parameters.
template <class Plant, class Reference>
struct Scenario {
  using Controller = TuningFunctionController<Plant, Reference>;
  Plant plant;
  Reference reference;
  typename Controller::Gains gains;
  StrictFeedbackParameters<Plant> truth;
};

/// ẏ for y = [x; Θ̂]: the plant with the true parameters under the controller's u and dΘ̂/dt.
template <class Controller, class Plant>
auto state_and_estimate_field(const Controller& controller, const Plant& plant,
                              const StrictFeedbackParameters<Plant>& truth) {
  constexpr int n = Controller::n, q = Controller::q;
  static_assert(Controller::r == 0, "the estimates of ϱ are not states of this loop");
  using Y = Eigen::Matrix<double, n + q, 1>;
  return [&controller, plant, truth](double t, const Y& y) {
    const auto out = controller.evaluate(y.template head<n>(), y.template tail<q>(), {}, t);
    Y dy;
    dy.template head<n>() = strict_feedback_vector_field(
        plant, truth, Eigen::Matrix<double, n, 1>(y.template head<n>()), out.u);
    dy.template tail<q>() = out.theta_hat_dot;
    return dy;
  };
}

/// One classical RK4 step of ẏ = f(t, y).
template <class F, class Y>
Y rk4_step(const F& f, double t, const Y& y, double h) {
  const Y k1 = f(t, y), k2 = f(t + h / 2, y + h / 2 * k1), k3 = f(t + h / 2, y + h / 2 * k2),
          k4 = f(t + h, y + h * k3);
  return y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4);
}

}  // namespace backstep::test
