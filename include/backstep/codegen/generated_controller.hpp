// GeneratedController<Law, Plant, Reference>: the controller over a generated law (a struct
// written by the generator, generator.hpp), with the interface of TuningFunctionController
// (n, q, r, StateVector..., Gains, Output, evaluate, gains, plant, reference), so ClosedLoop,
// SampledTuningController and the benchmarks take either.
//
// It takes the gains the law was generated for: nonlinear damping only if Law::kDamping, finite
// estimate bounds only if Law::kProjection, nonzero Γ, γ only if Law::kAdaptation, a
// non-diagonal Γ only if Law::kFullGamma (TuningFunctionController implements them all). The
// law folds in the constants of the plant instance it was generated from; the constructor
// compares β_i, φ_i of the given plant with the values the generator recorded (Law::kProbe*)
// and refuses a different plant.
#pragma once

#include <array>
#include <cmath>
#include <sstream>
#include <stdexcept>
#include <string>
#include <utility>

#include "backstep/reference.hpp"
#include "backstep/strict_feedback.hpp"
#include "backstep/tuning_controller.hpp"

namespace backstep::codegen {

/// Does `plant` have the β_i and φ_i the law was generated from (to 1e-13 relative)? Returns
/// an empty string if so, else what differs.
template <class Law, class Plant>
std::string plant_mismatch(const Plant& plant) {
  constexpr int n = Plant::n, p = Plant::p;
  constexpr int kValues = n + n * p;
  for (int k = 0; k < Law::kProbes; ++k) {
    std::array<double, n> x{};
    for (int i = 0; i < n; ++i) x[i] = Law::kProbeStates[k * n + i];
    std::array<double, kValues> values{};
    try {
      for (int i = 0; i < n; ++i) values[i] = plant.template beta<double>(i, x);
      for (int i = 0; i < n; ++i) {
        const std::array<double, p> phi = plant.template phi<double>(i, x);
        for (int j = 0; j < p; ++j) values[n + i * p + j] = phi[j];
      }
    } catch (const std::exception& e) {
      return std::string("the plant throws at probe state ") + std::to_string(k) + ": " + e.what();
    }
    for (int m = 0; m < kValues; ++m) {
      const double expected = Law::kProbeValues[k * kValues + m];
      if (!(std::abs(values[m] - expected) <= 1e-13 * std::max(1.0, std::abs(expected)))) {
        std::ostringstream text;
        text.precision(17);
        text << (m < n ? "beta_" : "phi_") << (m < n ? m : (m - n) / p)
             << (m < n ? std::string() : "[" + std::to_string((m - n) % p) + "]") << " at probe state " << k
             << " is " << values[m] << "; the law was generated for " << expected;
        return text.str();
      }
    }
  }
  return {};
}

template <class Law, class Plant, class Reference>
class GeneratedController {
 public:
  using Generic = TuningFunctionController<Plant, Reference>;
  using Structure = typename Generic::Structure;
  using PlantDescription = Plant;
  static constexpr int n = Generic::n;
  static constexpr int p = Generic::p;
  static constexpr int q = Generic::q;
  static constexpr int r = Generic::r;
  static_assert(Law::n == n && Law::p == p && Law::q == q && Law::r == r,
                "GeneratedController: the law was generated for a plant of other sizes");
  using StateVector = typename Generic::StateVector;
  using ThetaVector = typename Generic::ThetaVector;
  using ThetaMatrix = typename Generic::ThetaMatrix;
  using RhoVector = typename Generic::RhoVector;
  using Bounds = typename Generic::Bounds;
  using Gains = typename Generic::Gains;
  using Output = typename Generic::Output;

  /// Throws std::invalid_argument for gains TuningFunctionController refuses, for gains the law
  /// was not generated for (see above), and for a plant other than the law's.
  GeneratedController(Plant plant, Reference reference, const Gains& gains)
      : plant_(std::move(plant)), reference_(std::move(reference)), gains_(gains) {
    (void)Generic(plant_, reference_, gains_);  // validates the gains
    if (const std::string problem = unsupported_gains(gains_); !problem.empty())
      throw std::invalid_argument("GeneratedController: " + problem);
    if (const std::string problem = plant_mismatch<Law>(plant_); !problem.empty())
      throw std::invalid_argument("GeneratedController: not the plant the law was generated from: " + problem);
    for (int i = 0; i < n; ++i) {
      c_[i] = gains_.c(i);
      kappa_w_[i] = gains_.kappa_w(i);
      kappa_theta_[i] = gains_.kappa_theta(i);
      kappa_x_[i] = gains_.kappa_x(i);
    }
    for (int j = 0; j < q; ++j) {
      if constexpr (Law::kFullGamma) {
        for (int l = 0; l < q; ++l) gamma_matrix_[j * q + l] = gains_.Gamma(j, l);
      } else {
        gamma_matrix_[j] = gains_.Gamma(j, j);
      }
      theta_min_[j] = gains_.bounds.theta_min(j);
      theta_max_[j] = gains_.bounds.theta_max(j);
    }
    for (int k = 0; k < r; ++k) {
      gamma_[k] = gains_.gamma(k);
      rho_min_[k] = gains_.bounds.rho_min(k);
      rho_max_[k] = gains_.bounds.rho_max(k);
    }
  }

  /// Why `gains` (valid for TuningFunctionController) need another law than Law, or empty.
  static std::string unsupported_gains(const Gains& gains) {
    if (gains.uses_damping() && !Law::kDamping)
      return "the law was generated without nonlinear damping (generate it with DAMPING, or use "
             "TuningFunctionController)";
    if (gains.uses_projection() && !Law::kProjection)
      return "the law was generated without projection (generate it with PROJECTION, or use "
             "TuningFunctionController)";
    if (!Law::kAdaptation && (!gains.Gamma.isZero(0.0) || !gains.gamma.isZero(0.0)))
      return "the law was generated without adaptation (NO_ADAPTATION): Gamma and gamma must be zero";
    if (!Law::kFullGamma && !gains.Gamma.isDiagonal(0.0))
      return "Gamma must be diagonal (the law was generated with GAMMA diagonal)";
    return {};
  }

  const Plant& plant() const { return plant_; }
  const Reference& reference() const { return reference_; }
  const Gains& gains() const { return gains_; }

  /// u, dΘ̂/dt, dϱ̂/dt and z at state x, estimates (Θ̂, ϱ̂) and time t. Throws std::domain_error
  /// where the state leaves the branch of a comparison the plant made when traced, and as
  /// TuningFunctionController::evaluate does (an estimate of 1/b_k without its sign, a result
  /// that is not finite).
  void evaluate(const StateVector& x, const ThetaVector& theta_hat, const RhoVector& rho_hat,
                double t, Output& out) const {
    Generic::check_estimates(rho_hat, t, "GeneratedController");
    const std::array<double, n + 1> yr = reference_derivatives<n>(reference_, t);
    const int failed = Law::evaluate(x.data(), theta_hat.data(), rho_hat.data(), yr.data(), c_.data(),
                                     gamma_matrix_.data(), gamma_.data(), kappa_w_.data(), kappa_theta_.data(),
                                     kappa_x_.data(), theta_min_.data(), theta_max_.data(), rho_min_.data(),
                                     rho_max_.data(), &out.u, out.theta_hat_dot.data(), out.rho_hat_dot.data(),
                                     out.z.data());
    if (failed != 0) throw_guard(failed, t);
    Generic::check_result(out, t, "GeneratedController");
  }
  Output evaluate(const StateVector& x, const ThetaVector& theta_hat, const RhoVector& rho_hat,
                  double t) const {
    Output out;
    evaluate(x, theta_hat, rho_hat, t, out);
    return out;
  }

 private:
  [[noreturn]] static void throw_guard(int guard, double t) {
    std::ostringstream message;
    message << "GeneratedController: at t = " << t << " the state left the region the law was generated for ("
            << Law::guard_description(guard) << ", guard " << guard << ")";
    throw std::domain_error(message.str());
  }

  Plant plant_;
  Reference reference_;
  Gains gains_;
  std::array<double, n> c_{}, kappa_w_{}, kappa_theta_{}, kappa_x_{};
  std::array<double, Law::kGammaInputs> gamma_matrix_{};
  std::array<double, q> theta_min_{}, theta_max_{};
  std::array<double, r> gamma_{}, rho_min_{}, rho_max_{};
};

}  // namespace backstep::codegen
