// The Lyapunov function of the tuning-function design, given the true parameters:
//     V = ½ Σ z_i² + ½ Θ̃ᵀ Γ⁻¹ Θ̃ + Σ_{k∈U} |b_k| / (2 γ_k) ϱ̃_k²,   Θ̃ = Θ - Θ̂,  ϱ̃ = ϱ - ϱ̂,
// and its rate along any vector field, obtained by differentiating V itself (forward-mode duals
// through the controller's error map z(x, Θ̂, ϱ̂, t)), independently of the control law's formulas.
// Along the closed loop of a plant in the class, dV/dt = -Σ (c_i + d_i) z_i² (d_i = 0 without
// nonlinear damping) while no projection acts; with projection, dV/dt gains the terms of
// docs/projection-and-damping.md.
#pragma once

#include <cmath>
#include <stdexcept>
#include <string>

#include <Eigen/Cholesky>
#include <Eigen/Core>

#include "backstep/controller_types.hpp"
#include "backstep/dual.hpp"
#include "backstep/strict_feedback.hpp"
#include "backstep/tuning_controller.hpp"

namespace backstep {

template <class Plant, class Reference>
class LyapunovFunction {
 public:
  using Controller = TuningFunctionController<Plant, Reference>;
  using Structure = StrictFeedbackStructure<Plant>;
  BACKSTEP_CONTROLLER_TYPES(Controller);
  static constexpr int kVariables = Structure::kVariables;
  template <class S>
  using Variables = typename Controller::template Variables<S>;

  /// dV/dt and Σ|terms| of it (the scale against which to judge its rounding error).
  struct Rate {
    double value = 0.0;
    double magnitude = 0.0;
  };

  /// Requires Γ positive definite, every γ_k > 0, finite true parameters and every true b_k of
  /// its known sign (V is undefined otherwise).
  LyapunovFunction(const Controller& controller, const StrictFeedbackParameters<Plant>& truth)
      : controller_(controller),
        Theta_(truth.extended_theta()),
        rho_(truth.rho()),
        b_abs_(truth.b.cwiseAbs()) {
    if (!truth.theta.allFinite() || !truth.b.allFinite())
      throw std::invalid_argument("LyapunovFunction: the true parameters must be finite");
    if (const int i = first_step_without_its_sign<Plant>(truth.b); i >= 0)
      throw std::invalid_argument("LyapunovFunction: the true b_" + std::to_string(i + 1) + " = " +
                                  detail::number_text(truth.b(Structure::kRhoIndex[i])) + " must have its known sign " +
                                  (Plant::coefficient_sign[i] > 0 ? "+" : "-") + " (1/b_k enters V)");
    Eigen::LLT<typename Controller::ThetaMatrix> llt(controller.gains().Gamma);
    if (llt.info() != Eigen::Success)
      throw std::invalid_argument("LyapunovFunction: Gamma must be positive definite");
    Gamma_inverse_ = llt.solve(Controller::ThetaMatrix::Identity());
    for (int k = 0; k < r; ++k)
      if (!(controller.gains().gamma(k) > 0.0))
        throw std::invalid_argument("LyapunovFunction: every gamma_k must be positive");
  }

  /// V at v = [x | Θ̂ | ϱ̂ | t], at any scalar type.
  template <class S>
  S value(const Variables<S>& v) const {
    const std::array<S, n> z = controller_.errors(v);
    S V(0.0);
    for (int i = 0; i < n; ++i) V += 0.5 * z[i] * z[i];
    V += parameter_part(v);
    return V;
  }
  double value(const StateVector& x, const ThetaVector& theta_hat, const RhoVector& rho_hat,
               double t) const {
    return value(Controller::pack(x, theta_hat, rho_hat, t));
  }
  /// V from error coordinates already computed (e.g. by the controller at the same point).
  double value_from_errors(const StateVector& z, const ThetaVector& theta_hat,
                           const RhoVector& rho_hat) const {
    return 0.5 * z.squaredNorm() +
           parameter_part(Controller::pack(StateVector::Zero(), theta_hat, rho_hat, 0.0));
  }

  /// dV/dt along (ẋ, dΘ̂/dt, dϱ̂/dt) at (x, Θ̂, ϱ̂, t).
  Rate rate(const StateVector& x, const ThetaVector& theta_hat, const RhoVector& rho_hat,
            double t, const StateVector& x_dot, const ThetaVector& theta_hat_dot,
            const RhoVector& rho_hat_dot) const {
    using D = Dual<double, kVariables>;
    const Variables<double> v = Controller::pack(x, theta_hat, rho_hat, t);
    const Variables<double> v_dot = Controller::pack(x_dot, theta_hat_dot, rho_hat_dot, 1.0);
    Variables<D> vd;
    for (int m = 0; m < kVariables; ++m) vd[m] = D::variable(v[m], m);
    const std::array<D, n> z = controller_.errors(vd);
    const D parameters = parameter_part(vd);

    // Terms z_i (∂z_i/∂v_m) v̇_m and (∂V_Θ,ϱ/∂v_m) v̇_m, summed and in absolute value.
    Rate rate;
    for (int m = 0; m < kVariables; ++m) {
      for (int i = 0; i < n; ++i) {
        const double term = z[i].v * z[i].d[m] * v_dot[m];
        rate.value += term;
        rate.magnitude += std::abs(term);
      }
      const double term = parameters.d[m] * v_dot[m];
      rate.value += term;
      rate.magnitude += std::abs(term);
    }
    return rate;
  }

 private:
  template <class S>
  S parameter_part(const Variables<S>& v) const {
    std::array<S, q> Theta_tilde{};
    for (int j = 0; j < q; ++j) Theta_tilde[j] = Theta_(j) - v[Structure::theta_offset + j];
    S part(0.0);
    for (int j = 0; j < q; ++j)
      for (int l = 0; l < q; ++l) part += 0.5 * Gamma_inverse_(j, l) * Theta_tilde[j] * Theta_tilde[l];
    for (int k = 0; k < r; ++k) {
      const S rho_tilde = rho_(k) - v[Structure::rho_offset + k];
      part += b_abs_(k) / (2.0 * controller_.gains().gamma(k)) * rho_tilde * rho_tilde;
    }
    return part;
  }

  Controller controller_;  // a copy: small, and no lifetime coupling
  ThetaVector Theta_;
  RhoVector rho_;
  RhoVector b_abs_;
  typename Controller::ThetaMatrix Gamma_inverse_;
};

}  // namespace backstep
