// The modes of a closed loop linearized at a point of its trajectory, and the sample period they
// allow: a tool to tune a continuous-time design for a sampled-data implementation.
//
// A mode λ (Re λ < 0) survives an explicit one-step discretization — the forward-Euler update
// of the estimates, and to first order the hold of the command — only if |1 + hλ| < 1, i.e.
//     h < 2 |Re λ| / |λ|²,
// so a fast or lightly damped mode caps the sample period long before the sampling theorem's
// π/|λ| does. That bound is exact for the estimates' Euler update but pessimistic for the
// plant's own modes, which a zero-order hold discretizes exactly (e^{λh}, stable for every h):
// sampled_spectral_radius() linearizes the sampled-data loop itself instead —
//     δx_{k+1} = e^{Ah} δx_k + (∫₀ʰ e^{As} ds) B δu_k,   δp_{k+1} = δp_k + h δṗ_k,
// with δu_k, δṗ_k the controller's linearization at the sample, p = (Θ̂, ϱ̂) — and
// largest_stable_period() searches the h beyond which sampling makes a mode grow.
#pragma once

#include <algorithm>
#include <cmath>
#include <complex>
#include <limits>
#include <stdexcept>

#include <Eigen/Core>
#include <Eigen/Eigenvalues>
#include <unsupported/Eigen/MatrixFunctions>

#include "backstep/controller_types.hpp"

namespace backstep::sim {

struct ModeAnalysis {
  /// Every eigenvalue of the Jacobian (rad/s), unsorted.
  Eigen::VectorXcd eigenvalues;
  /// The mode of largest |λ| among the decaying ones (Re λ < 0), and its damping ratio.
  std::complex<double> fastest{0.0, 0.0};
  double fastest_damping = 0.0;
  /// min over decaying modes of 2|Re λ|/|λ|²: the largest sample period an explicit update keeps
  /// stable (+inf when no mode decays).
  double max_stable_period_s = std::numeric_limits<double>::infinity();
  /// The decaying mode that sets max_stable_period_s.
  std::complex<double> limiting{0.0, 0.0};
  /// Modes with Re λ > growth_threshold (unstable at this point of the trajectory).
  int growing_modes = 0;
  std::complex<double> most_unstable{0.0, 0.0};
};

/// ∂f/∂y of loop.rhs(t, y, ydot) by central differences, steps relative_step·max(1, |y_j|).
/// Throws std::runtime_error when the right-hand side fails at a perturbed point.
template <class Loop>
Eigen::Matrix<double, Loop::kStates, Loop::kStates> closed_loop_jacobian(
    const Loop& loop, double t, const typename Loop::Vector& y, double relative_step = 1e-6) {
  constexpr int N = Loop::kStates;
  using Vector = typename Loop::Vector;
  Eigen::Matrix<double, N, N> jacobian;
  for (int j = 0; j < N; ++j) {
    const double step = relative_step * std::max(1.0, std::abs(y(j)));
    Vector plus = y, minus = y, f_plus, f_minus;
    plus(j) += step;
    minus(j) -= step;
    if (!loop.rhs(t, plus, f_plus) || !loop.rhs(t, minus, f_minus))
      throw std::runtime_error("closed_loop_jacobian: the right-hand side failed near the point");
    jacobian.col(j) = (f_plus - f_minus) / (2.0 * step);
  }
  return jacobian;
}

/// The modes of `jacobian`. Eigenvalues with |λ| ≤ integrator_threshold (rad/s) are taken as
/// integrators (e.g. Q, or an estimate the trajectory does not excite) and ignored; a mode is
/// growing when Re λ > growth_threshold.
template <int N>
ModeAnalysis analyze_modes(const Eigen::Matrix<double, N, N>& jacobian,
                           double integrator_threshold = 1e-6, double growth_threshold = 1e-6) {
  if (!jacobian.allFinite()) throw std::invalid_argument("analyze_modes: the Jacobian is not finite");
  Eigen::EigenSolver<Eigen::Matrix<double, N, N>> solver(jacobian, /*computeEigenvectors=*/false);
  if (solver.info() != Eigen::Success) throw std::runtime_error("analyze_modes: eigenvalues did not converge");
  ModeAnalysis analysis;
  analysis.eigenvalues = solver.eigenvalues();
  for (Eigen::Index k = 0; k < analysis.eigenvalues.size(); ++k) {
    const std::complex<double> lambda = analysis.eigenvalues(k);
    const double magnitude = std::abs(lambda);
    if (magnitude <= integrator_threshold) continue;
    if (lambda.real() > growth_threshold) {
      if (analysis.growing_modes == 0 || lambda.real() > analysis.most_unstable.real())
        analysis.most_unstable = lambda;
      ++analysis.growing_modes;
      continue;
    }
    if (!(lambda.real() < 0.0)) continue;
    if (magnitude > std::abs(analysis.fastest)) {
      analysis.fastest = lambda;
      analysis.fastest_damping = -lambda.real() / magnitude;
    }
    const double period = 2.0 * -lambda.real() / (magnitude * magnitude);
    if (period < analysis.max_stable_period_s) {
      analysis.max_stable_period_s = period;
      analysis.limiting = lambda;
    }
  }
  return analysis;
}

/// Both steps at once: the modes of the loop linearized at (t, y).
template <class Loop>
ModeAnalysis linearized_modes(const Loop& loop, double t, const typename Loop::Vector& y) {
  return analyze_modes<Loop::kStates>(closed_loop_jacobian(loop, t, y));
}

/// The loop of `controller` and `plant_field` (ẋ = f(x, u)) linearized at (x, Θ̂, ϱ̂, t) as a
/// sampled-data system with period h (no delay). Frozen-time: the point is treated as an
/// operating point, as for the continuous modes.
template <class Controller, class PlantField>
class SampledLinearization {
 public:
  BACKSTEP_CONTROLLER_TYPES(Controller);
  static constexpr int m = n + q + r;  // x | Θ̂ | ϱ̂

  /// Difference-quotient steps: relative_step·max(1, |x_j|) in x, relative_step·|p_j| in the
  /// estimates (their sizes differ by decades).
  SampledLinearization(const Controller& controller, const PlantField& plant_field,
                       const StateVector& x, const ThetaVector& theta_hat, const RhoVector& rho_hat,
                       double t, double relative_step = 1e-6) {
    typename Controller::Output out;
    controller.evaluate(x, theta_hat, rho_hat, t, out);
    const double u = out.u;
    for (int j = 0; j < n; ++j) {
      StateVector plus = x, minus = x;
      const double step = relative_step * std::max(1.0, std::abs(x(j)));
      plus(j) += step;
      minus(j) -= step;
      a_.col(j) = (plant_field(plus, u) - plant_field(minus, u)) / (2.0 * step);
    }
    const double u_step = relative_step * std::max(1.0, std::abs(u));
    b_ = (plant_field(x, u + u_step) - plant_field(x, u - u_step)) / (2.0 * u_step);
    // The controller's outputs (u, Θ̂̇, ϱ̂̇) against every argument.
    auto outputs = [&](const StateVector& xs, const ThetaVector& th, const RhoVector& rh) {
      typename Controller::Output o;
      controller.evaluate(xs, th, rh, t, o);
      Eigen::Matrix<double, 1 + q + r, 1> y;
      y(0) = o.u;
      y.template segment<q>(1) = o.theta_hat_dot;
      y.template segment<r>(1 + q) = o.rho_hat_dot;
      return y;
    };
    for (int j = 0; j < m; ++j) {
      StateVector xp = x, xm = x;
      ThetaVector tp = theta_hat, tm = theta_hat;
      RhoVector rp = rho_hat, rm = rho_hat;
      double step;
      if (j < n) {
        step = relative_step * std::max(1.0, std::abs(x(j)));
        xp(j) += step;
        xm(j) -= step;
      } else if (j < n + q) {
        step = relative_step * std::max(1e-12, std::abs(theta_hat(j - n)));
        tp(j - n) += step;
        tm(j - n) -= step;
      } else {
        step = relative_step * std::max(1e-12, std::abs(rho_hat(j - n - q)));
        rp(j - n - q) += step;
        rm(j - n - q) -= step;
      }
      controller_jacobian_.col(j) = (outputs(xp, tp, rp) - outputs(xm, tm, rm)) / (2.0 * step);
    }
    if (!a_.allFinite() || !b_.allFinite() || !controller_jacobian_.allFinite())
      throw std::runtime_error("SampledLinearization: non-finite derivative at the point");
  }

  /// The one-sample map at period h.
  Eigen::Matrix<double, m, m> map(double h) const {
    // exp([[A, B], [0, 0]] h) = [[e^{Ah}, ∫e^{As}ds B], [0, 1]].
    Eigen::Matrix<double, n + 1, n + 1> augmented = Eigen::Matrix<double, n + 1, n + 1>::Zero();
    augmented.template topLeftCorner<n, n>() = a_ * h;
    augmented.template topRightCorner<n, 1>() = b_ * h;
    const Eigen::Matrix<double, n + 1, n + 1> e = augmented.exp();
    Eigen::Matrix<double, m, m> phi = Eigen::Matrix<double, m, m>::Identity();
    phi.template topLeftCorner<n, n>() = e.template topLeftCorner<n, n>();
    phi.template topRows<n>() += e.template topRightCorner<n, 1>() * controller_jacobian_.template topRows<1>();
    phi.template bottomRows<q + r>() += h * controller_jacobian_.template bottomRows<q + r>();
    return phi;
  }

  /// The fastest growth among the one-sample map's modes, as a continuous rate: max Re log(μ)/h
  /// (rad/s) over the modes that are not integrators (|log μ|/h > integrator_threshold).
  /// < 0: every perturbation decays from sample to sample.
  double growth_rate(double h, double integrator_threshold = 1e-6) const {
    const Eigen::Matrix<double, m, m> phi = map(h);
    if (!phi.allFinite()) return std::numeric_limits<double>::infinity();
    Eigen::EigenSolver<Eigen::Matrix<double, m, m>> solver(phi, false);
    if (solver.info() != Eigen::Success) return std::numeric_limits<double>::infinity();
    double growth = -std::numeric_limits<double>::infinity();
    for (Eigen::Index k = 0; k < solver.eigenvalues().size(); ++k) {
      const std::complex<double> rate = std::log(solver.eigenvalues()(k)) / h;
      if (std::abs(rate) <= integrator_threshold) continue;
      growth = std::max(growth, rate.real());
    }
    return growth;
  }

  /// The largest period on a log grid of `points` in [h_min, h_max] below which sampling adds
  /// no growth: the growth rate stays within `tolerance_rad_s` of its value at h_min (which is
  /// the continuous loop's, and may itself be slightly positive at a frozen time of a
  /// trajectory). h_max when no grid period adds growth, h_min when the first step already does.
  double largest_stable_period(double h_min = 1e-7, double h_max = 1e-2, int points = 100,
                               double tolerance_rad_s = 1.0) const {
    if (!(h_min > 0.0) || !(h_max > h_min) || points < 2)
      throw std::invalid_argument("largest_stable_period: need 0 < h_min < h_max and >= 2 points");
    const double reference = std::max(0.0, growth_rate(h_min));
    double previous = h_min;
    for (int k = 1; k < points; ++k) {
      const double h = h_min * std::pow(h_max / h_min, static_cast<double>(k) / (points - 1));
      if (!(growth_rate(h) <= reference + tolerance_rad_s)) return previous;
      previous = h;
    }
    return h_max;
  }

 private:
  Eigen::Matrix<double, n, n> a_;
  Eigen::Matrix<double, n, 1> b_;
  Eigen::Matrix<double, 1 + q + r, m> controller_jacobian_;
};

}  // namespace backstep::sim
