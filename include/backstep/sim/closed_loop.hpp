// A plant and a tuning-function controller as one ODE:
//     y = [x (n) | Θ̂ ⊘ s_Θ (q) | ϱ̂ ⊘ s_ϱ (r) | Q],    Q = ∫ Σ c_i z_i² dt.
// x is in the controller's coordinates. The estimates are integrated relative to scales (their
// nominal magnitudes) so that one absolute tolerance suits every component.
#pragma once

#include <stdexcept>
#include <string>
#include <utility>

#include <Eigen/Core>

#include "backstep/controller_types.hpp"

namespace backstep::sim {

/// `Controller`: anything with the interface of TuningFunctionController (evaluate, gains).
/// `PlantField`: callable ẋ = f(x, u) in the controller's coordinates.
template <class Controller, class PlantField>
class ClosedLoop {
 public:
  BACKSTEP_CONTROLLER_TYPES(Controller);
  static constexpr int kStates = n + q + r + 1;
  using Vector = Eigen::Matrix<double, kStates, 1>;

  struct Unpacked {
    StateVector x;
    ThetaVector theta_hat;
    RhoVector rho_hat;
    double dissipation_integral = 0.0;  // Q
  };

  ClosedLoop(Controller controller, PlantField plant_field, const ThetaVector& theta_scale,
             const RhoVector& rho_scale)
      : controller_(std::move(controller)),
        plant_field_(std::move(plant_field)),
        theta_scale_(theta_scale),
        rho_scale_(rho_scale) {
    if (!(theta_scale_.array() > 0.0).all() || !(rho_scale_.array() > 0.0).all())
      throw std::invalid_argument("ClosedLoop: estimate scales must be positive");
  }

  Vector pack(const StateVector& x, const ThetaVector& theta_hat, const RhoVector& rho_hat,
              double dissipation_integral = 0.0) const {
    Vector y;
    y.template head<n>() = x;
    y.template segment<q>(n) = theta_hat.cwiseQuotient(theta_scale_);
    y.template segment<r>(n + q) = rho_hat.cwiseQuotient(rho_scale_);
    y(kStates - 1) = dissipation_integral;
    return y;
  }
  template <class Y>
  Unpacked unpack(const Y& y) const {
    Unpacked u;
    u.x = y.template head<n>();
    u.theta_hat = y.template segment<q>(n).cwiseProduct(theta_scale_);
    u.rho_hat = y.template segment<r>(n + q).cwiseProduct(rho_scale_);
    u.dissipation_integral = y(kStates - 1);
    return u;
  }

  /// The closed-loop vector field. A state outside the model's domain (std::domain_error from
  /// the controller or plant) is reported as a recoverable failure, so the integrator retries
  /// with a smaller step; last_domain_error() keeps the reason.
  template <class Y, class Ydot>
  bool rhs(double t, const Y& y, Ydot& ydot) const {
    const Unpacked s = unpack(y);
    typename Controller::Output out;
    try {
      controller_.evaluate(s.x, s.theta_hat, s.rho_hat, t, out);
      ydot.template head<n>() = plant_field_(s.x, out.u);
    } catch (const std::domain_error& error) {
      last_domain_error_ = error.what();
      return false;
    }
    ydot.template segment<q>(n) = out.theta_hat_dot.cwiseQuotient(theta_scale_);
    ydot.template segment<r>(n + q) = out.rho_hat_dot.cwiseQuotient(rho_scale_);
    ydot(kStates - 1) = (controller_.gains().c.array() * out.z.array().square()).sum();
    return true;
  }

  const Controller& controller() const { return controller_; }
  const PlantField& plant_field() const { return plant_field_; }
  const std::string& last_domain_error() const { return last_domain_error_; }

 private:
  Controller controller_;
  PlantField plant_field_;
  ThetaVector theta_scale_;
  RhoVector rho_scale_;
  mutable std::string last_domain_error_;
};

}  // namespace backstep::sim
