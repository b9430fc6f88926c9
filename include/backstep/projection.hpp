// Box bounds on the parameter estimates and Yao's discontinuous projection of their rates
// (Yao & Tomizuka 1997; Yao, Bu, Reedy & Chiu 2000), component by component:
//     Proj(•)_j = 0   if (θ̂_j ≥ max_j and •_j > 0) or (θ̂_j ≤ min_j and •_j < 0),   else •_j.
// For a true value inside [min_j, max_j], (θ_j − θ̂_j)(•_j − Proj(•)_j) ≤ 0 for every j: this is
// the term the projection adds to dV/dt, weighted by the inverse of a *diagonal* adaptation gain
// (with a full Γ, Γ⁻¹ mixes components and the sign is lost). The theory keeps the estimates in
// the box in continuous time; a discrete update (Euler, RK) can step past a bound by O(h·rate),
// which clamp() removes. See docs/projection-and-damping.md.
#pragma once

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include <Eigen/Core>

#include "backstep/argument_checks.hpp"

namespace backstep {

/// The projected rate of one estimate: zero where it sits at (or past) a bound and the rate
/// points outward, the rate itself otherwise.
inline double project_rate(double estimate, double lower, double upper, double rate) {
  if ((estimate >= upper && rate > 0.0) || (estimate <= lower && rate < 0.0)) return 0.0;
  return rate;
}

/// The bounds [lower, upper] of an estimate whose true value has the known sign `sign` (+1 or
/// −1): none (both infinite), or strictly on that side of 0, so that a bounded estimate never
/// reaches 0. The controller's bounds and the identifier's obey the same rule.
inline bool bounds_keep_known_sign(int sign, double lower, double upper) {
  if (!std::isfinite(lower) && !std::isfinite(upper)) return true;
  return sign > 0 ? lower > 0.0 : upper < 0.0;
}

/// Box bounds on Θ̂ (size q) and ϱ̂ (size r). The defaults, ∓∞, mean "no bound": an estimate
/// whose two bounds are infinite is never projected.
template <int q, int r>
struct EstimateBounds {
  using ThetaVector = Eigen::Matrix<double, q, 1>;
  using RhoVector = Eigen::Matrix<double, r, 1>;
  static constexpr double kInfinity = std::numeric_limits<double>::infinity();

  ThetaVector theta_min = ThetaVector::Constant(-kInfinity);
  ThetaVector theta_max = ThetaVector::Constant(kInfinity);
  RhoVector rho_min = RhoVector::Constant(-kInfinity);
  RhoVector rho_max = RhoVector::Constant(kInfinity);

  /// Throws std::invalid_argument, naming the entry, for a NaN bound or min > max.
  void validate() const {
    for (int j = 0; j < q; ++j) check("theta", j, theta_min(j), theta_max(j));
    for (int k = 0; k < r; ++k) check("rho", k, rho_min(k), rho_max(k));
  }
  /// Is some bound of Θ̂ (resp. ϱ̂) finite, i.e. can the projection act on it?
  bool bounds_theta() const { return any_finite(theta_min, theta_max); }
  bool bounds_rho() const { return any_finite(rho_min, rho_max); }

  /// Are the estimates in the (closed) box?
  bool contains(const ThetaVector& theta_hat, const RhoVector& rho_hat) const {
    for (int j = 0; j < q; ++j)
      if (!(theta_hat(j) >= theta_min(j) && theta_hat(j) <= theta_max(j))) return false;
    for (int k = 0; k < r; ++k)
      if (!(rho_hat(k) >= rho_min(k) && rho_hat(k) <= rho_max(k))) return false;
    return true;
  }
  /// Moves the estimates to the nearest point of the box (after a discrete update step).
  void clamp(ThetaVector& theta_hat, RhoVector& rho_hat) const {
    for (int j = 0; j < q; ++j) theta_hat(j) = std::clamp(theta_hat(j), theta_min(j), theta_max(j));
    for (int k = 0; k < r; ++k) rho_hat(k) = std::clamp(rho_hat(k), rho_min(k), rho_max(k));
  }

  /// rate ← Proj(rate) at the estimates θ̂ (resp. ϱ̂), component-wise.
  void project_theta(const ThetaVector& theta_hat, ThetaVector& rate) const {
    for (int j = 0; j < q; ++j) rate(j) = project_rate(theta_hat(j), theta_min(j), theta_max(j), rate(j));
  }
  void project_rho(const RhoVector& rho_hat, RhoVector& rate) const {
    for (int k = 0; k < r; ++k) rate(k) = project_rate(rho_hat(k), rho_min(k), rho_max(k), rate(k));
  }

 private:
  static void check(const char* name, int index, double lower, double upper) {
    const char* problem = std::isnan(lower) || std::isnan(upper) ? " is NaN"
                          : lower > upper                        ? ": min > max"
                                                                 : nullptr;
    if (problem)
      throw std::invalid_argument("EstimateBounds: " + checks::entry(std::string(name) + "_min/" + name + "_max", index) +
                                  problem);
  }
  template <class V>
  static bool any_finite(const V& lower, const V& upper) {
    for (int j = 0; j < V::RowsAtCompileTime; ++j)
      if (std::isfinite(lower(j)) || std::isfinite(upper(j))) return true;
    return false;
  }
};

}  // namespace backstep
