// C++ access to the CasADi-generated peer (bench/peer/generate_casadi_peer.py): the EHSS law with
// FastController's interface, and the sine case's closed-loop vector field and exact Jacobian.
// Work arrays live on the stack, sized by the generated <f>_SZ_* macros: no call allocates.
#pragma once

#include <array>
#include <stdexcept>
#include <string>
#include <utility>

#include "backstep/ehss/fast_controller.hpp"
#include "backstep/reference.hpp"
#include "ehss_casadi_peer.h"

namespace backstep::bench::casadi_peer {

inline constexpr int kClosedLoopStates = 17;

// Sizes of arrays that may be empty (C++ has no zero-length arrays).
constexpr long long at_least_one(long long size) { return size > 0 ? size : 1; }

/// The generated law. Arguments: those of the C++ fast path's law (ehss::detail::TuningLaw::
/// evaluate: x, Θ̂, ϱ̂, y_r.., c, diagonal of Γ, γ), plus ω0 and kb, which the C++ law folds in.
inline void tuning_law(const double* x, const double* theta_hat, const double* rho_hat,
                       const double* yr, const double* c, const double* Gamma,
                       const double* gamma, double w0, double kb, double* u,
                       double* theta_hat_dot, double* rho_hat_dot, double* z) {
  const double* arg[at_least_one(ehss_law_casadi_SZ_ARG)] = {x, theta_hat, rho_hat, yr, c,
                                                             Gamma, gamma, &w0, &kb};
  double* res[at_least_one(ehss_law_casadi_SZ_RES)] = {u, theta_hat_dot, rho_hat_dot, z};
  casadi_int iw[at_least_one(ehss_law_casadi_SZ_IW)];
  double w[at_least_one(ehss_law_casadi_SZ_W)];
  if (ehss_law_casadi(arg, res, iw, w, 0) != 0)
    throw std::runtime_error("ehss_law_casadi failed");
}

/// ydot = f(t, y) of the sine case's closed loop (layout of sim::ClosedLoop).
inline void closed_loop_rhs(double t, const double* y, double* ydot) {
  const double* arg[at_least_one(ehss_closed_loop_rhs_SZ_ARG)] = {&t, y};
  double* res[at_least_one(ehss_closed_loop_rhs_SZ_RES)] = {ydot};
  casadi_int iw[at_least_one(ehss_closed_loop_rhs_SZ_IW)];
  double w[at_least_one(ehss_closed_loop_rhs_SZ_W)];
  if (ehss_closed_loop_rhs(arg, res, iw, w, 0) != 0)
    throw std::runtime_error("ehss_closed_loop_rhs failed");
}

/// J = ∂f/∂y (17 × 17), dense column-major: the layout of Eigen and of SUNDIALS' dense matrix.
inline void closed_loop_jacobian(double t, const double* y, double* jacobian) {
  const double* arg[at_least_one(ehss_closed_loop_jacobian_SZ_ARG)] = {&t, y};
  double* res[at_least_one(ehss_closed_loop_jacobian_SZ_RES)] = {jacobian};
  casadi_int iw[at_least_one(ehss_closed_loop_jacobian_SZ_IW)];
  double w[at_least_one(ehss_closed_loop_jacobian_SZ_W)];
  if (ehss_closed_loop_jacobian(arg, res, iw, w, 0) != 0)
    throw std::runtime_error("ehss_closed_loop_jacobian failed");
}

/// The peer law behind ehss::FastController's interface: the same domain check, the same
/// reference derivatives (reference_derivatives<5>), the same diagonal Γ.
class Controller {
 public:
  using Output = ehss::FastController::Output;
  using StateVector = ehss::FastController::StateVector;
  using ThetaVector = ehss::FastController::ThetaVector;
  using RhoVector = ehss::FastController::RhoVector;
  using Gains = ehss::FastController::Gains;

  Controller(ehss::ControllerModel model, AnyReference reference, const Gains& gains)
      : model_(std::move(model)),
        reference_(std::move(reference)),
        gains_(gains),
        gamma_diagonal_(gains.Gamma.diagonal()),
        beta_coefficient_(model_.beta_coefficient()) {
    if (!gains_.Gamma.isDiagonal(0.0))
      throw std::invalid_argument("casadi_peer::Controller: Gamma must be diagonal");
  }

  void evaluate(const StateVector& x, const ThetaVector& theta_hat, const RhoVector& rho_hat,
                double t, Output& out) const {
    model_.check_domain(x);
    const std::array<double, 6> yr = reference_derivatives<5>(reference_, t);
    tuning_law(x.data(), theta_hat.data(), rho_hat.data(), yr.data(), gains_.c.data(),
               gamma_diagonal_.data(), gains_.gamma.data(), model_.scaling().rate_rad_s,
               beta_coefficient_, &out.u, out.theta_hat_dot.data(), out.rho_hat_dot.data(),
               out.z.data());
  }
  Output evaluate(const StateVector& x, const ThetaVector& theta_hat, const RhoVector& rho_hat,
                  double t) const {
    Output out;
    evaluate(x, theta_hat, rho_hat, t, out);
    return out;
  }

 private:
  ehss::ControllerModel model_;
  AnyReference reference_;
  Gains gains_;
  ThetaVector gamma_diagonal_;
  double beta_coefficient_ = 0.0;
};

}  // namespace backstep::bench::casadi_peer
