// A discrete extended Kalman filter on a plant description of the class, for a sampled
// controller that reads noisy sensors: between samples the estimate follows the plant's own
// model ẋ = f(x, u; Θ, ϱ) with the held command and the parameters the controller currently
// believes (so adaptation improves the filter's model too); at a sample it is corrected by the
// states the sensors read, one scalar measurement at a time (exactly the batch update for
// independent sensors, with no matrix inverse), and keeps estimating the others from the model.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include <Eigen/Cholesky>
#include <Eigen/Core>

#include "backstep/argument_checks.hpp"
#include "backstep/dual.hpp"
#include "backstep/sim/measurement_model.hpp"
#include "backstep/strict_feedback.hpp"

namespace backstep::sim {

template <class Plant>
class StrictFeedbackKalmanFilter {
 public:
  static constexpr int n = Plant::n;
  using Vector = Eigen::Matrix<double, n, 1>;
  using Matrix = Eigen::Matrix<double, n, n>;
  using Parameters = StrictFeedbackParameters<Plant>;

  struct Options {
    /// Model error as white noise on ẋ: intensity per state (units² per second), the filter's
    /// trust in its model. Larger: follows the sensors more closely.
    Vector process_noise_intensity = Vector::Constant(std::nan(""));
    /// σ of each sensor (the measurement model's noise); an unmeasured state's is not read.
    Vector measurement_sd = Vector::Constant(std::nan(""));
    /// Which states the sensors read; the rest are estimated from the model alone.
    std::array<bool, n> measured = every_state<n>();
    /// Resolution of each sensor (0: none): its rounding adds quantum²/12 to the sensor's variance.
    Vector quantum = Vector::Zero();
    /// σ of the initial estimate.
    Vector initial_sd = Vector::Constant(std::nan(""));
    /// Longest RK4 step of the prediction (s): short enough for the integration error to be
    /// small next to the filter's own σ (docs/sampled-data.md measures it for the EHSS); no
    /// default, since what is short depends on the plant's fastest mode.
    double max_substep_s = std::nan("");
    /// The estimate is kept in this box (the model's physical range, e.g. a pressure below the
    /// supply's, where a noisy correction could otherwise leave the model's domain): a correction
    /// is clamped into it, a prediction that leaves it is reported as divergence (predict).
    Vector lower = Vector::Constant(-std::numeric_limits<double>::infinity());
    Vector upper = Vector::Constant(std::numeric_limits<double>::infinity());
    /// What the divergence message calls each state (empty: "state i"); all n or none.
    std::vector<std::string> state_names;
  };

  /// Throws std::invalid_argument naming the first option that is not set, negative or not
  /// finite (a measured state's σ and max_substep_s must be positive).
  StrictFeedbackKalmanFilter(Plant plant, const Options& options, const Vector& x0)
      : plant_(std::move(plant)), options_(options), x_(x0) {
    const std::string where = "StrictFeedbackKalmanFilter: Options::";
    checks::require_non_negative_entries(options.process_noise_intensity, where + "process_noise_intensity");
    for (int i = 0; i < n; ++i)
      if (options.measured[i]) checks::require_positive(options.measurement_sd(i), checks::entry(where + "measurement_sd", i));
    checks::require_non_negative_entries(options.quantum, where + "quantum");
    checks::require_non_negative_entries(options.initial_sd, where + "initial_sd");
    checks::require_positive(options.max_substep_s, where + "max_substep_s");
    if (!x0.allFinite()) throw std::invalid_argument("StrictFeedbackKalmanFilter: x0 must be finite");
    if (!(options.lower.array() < options.upper.array()).all())
      throw std::invalid_argument("StrictFeedbackKalmanFilter: Options::lower must be below upper");
    checks::require_all_or_no_names(options.state_names, n, where + "state_names");
    covariance_ = options.initial_sd.cwiseAbs2().asDiagonal();
    for (int i = 0; i < n; ++i)
      sensor_variance_(i) = options.measured[i] ? options.measurement_sd(i) * options.measurement_sd(i) +
                                                      options.quantum(i) * options.quantum(i) / 12.0
                                                : 0.0;
  }

  /// The estimate after the measurement y; entries of unmeasured states are not read.
  /// Throws std::invalid_argument for a measured entry that is not finite.
  const Vector& correct(const Vector& y) {
    for (int i = 0; i < n; ++i) {
      if (!options_.measured[i]) continue;
      if (!std::isfinite(y(i)))
        throw std::invalid_argument("StrictFeedbackKalmanFilter::correct: measurement " + std::to_string(i + 1) +
                                    " is not finite");
      const Vector column = covariance_.col(i);
      const double innovation_variance = column(i) + sensor_variance_(i);
      const Vector gain = column * (1.0 / innovation_variance);
      x_ += gain * (y(i) - x_(i));
      // The Joseph form (I − k e_iᵀ) P (I − k e_iᵀ)ᵀ + k r kᵀ expanded into its rank-one terms,
      // P − k P_iᵀ − P_i kᵀ + (P_ii + r) k kᵀ: exactly symmetric, at a third of the products' cost.
      covariance_.noalias() -= gain * column.transpose();
      covariance_.noalias() -= column * gain.transpose();
      covariance_.noalias() += innovation_variance * gain * gain.transpose();
    }
    x_ = x_.cwiseMax(options_.lower).cwiseMin(options_.upper);
    return x_;
  }

  /// Propagates the estimate and its covariance over h with the held command u.
  /// Throws std::runtime_error ("diverged: ...") when the model, driven by u, leaves its domain
  /// or its box (Options::lower, upper) within the period: a command no state of the model can
  /// follow. (Whether the flow's few evaluations happen to meet the domain's edge depends on the
  /// step; the box is checked at the period's end whatever the step.)
  void predict(double u, double h, const Parameters& parameters) {
    Matrix transition;
    try {
      transition = flow(u, h, parameters);
    } catch (const std::domain_error& error) {
      throw divergence(u, std::string("its domain within one sample (") + error.what() + ")");
    }
    covariance_ = transition * covariance_ * transition.transpose();
    covariance_.diagonal() += h * options_.process_noise_intensity;
    if (!x_.allFinite() || !covariance_.allFinite())
      throw std::runtime_error("StrictFeedbackKalmanFilter: the prediction became non-finite");
    for (int i = 0; i < n; ++i) {
      if (x_(i) >= options_.lower(i) && x_(i) <= options_.upper(i)) continue;
      std::ostringstream where;
      where << "its range within one sample (" << checks::state_label(options_.state_names, i, "state ")
            << " reached " << x_(i)
            << " in the model's units, outside [" << options_.lower(i) << ", " << options_.upper(i) << "])";
      throw divergence(u, where.str());
    }
  }

  const Vector& estimate() const { return x_; }
  const Options& options() const { return options_; }
  const Matrix& covariance() const { return covariance_; }

 private:

  // RK4 of the model over h in steps of at most max_substep_s, moving x_; returns the
  // transition matrix: the RK4 map of the model linearized at the sample's start, A = ∂f/∂x
  // from the first stage of the first substep evaluated on duals (every other stage runs on
  // doubles), i.e. T(A dt)^steps with T the degree-4 Taylor polynomial of exp. Exact for a
  // linear plant; on a nonlinear one within O(h²) of the map's own derivative (the standard
  // EKF linearization at the prior estimate), at one Jacobian per sample.
  Matrix flow(double u, double h, const Parameters& parameters) {
    const int steps = std::max(1, static_cast<int>(std::ceil(h / options_.max_substep_s)));
    const double dt = h / steps;
    using State = std::array<double, n>;
    auto f = [&](const State& state) { return strict_feedback_vector_field(plant_, parameters, state, u); };
    auto plus = [](const State& a, double scale, const State& b) {
      State out;
      for (int i = 0; i < n; ++i) out[i] = a[i] + scale * b[i];
      return out;
    };
    State x;
    for (int i = 0; i < n; ++i) x[i] = x_(i);
    std::array<Dual<double, n>, n> probe;
    for (int j = 0; j < n; ++j) probe[j].set_variable(x[j], j);
    const std::array<Dual<double, n>, n> slope = strict_feedback_vector_field(plant_, parameters, probe, u);
    State k1;
    Matrix jacobian_dt;
    for (int i = 0; i < n; ++i) {
      k1[i] = slope[i].v;
      for (int j = 0; j < n; ++j) jacobian_dt(i, j) = dt * slope[i].d[j];
    }
    for (int k = 0; k < steps; ++k) {
      if (k > 0) k1 = f(x);
      const State k2 = f(plus(x, 0.5 * dt, k1));
      const State k3 = f(plus(x, 0.5 * dt, k2));
      const State k4 = f(plus(x, dt, k3));
      for (int i = 0; i < n; ++i) x[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    }
    for (int i = 0; i < n; ++i) x_(i) = x[i];
    // I + M + M²/2 + M³/6 + M⁴/24 = I + M + M²(I/2 + M/6 + M²/24): two products, not Horner's three.
    const Matrix squared = jacobian_dt.lazyProduct(jacobian_dt);
    Matrix tail = jacobian_dt * (1.0 / 6.0) + squared * (1.0 / 24.0);  // products, not 50 divisions
    tail.diagonal().array() += 0.5;
    Matrix taylor = jacobian_dt + squared.lazyProduct(tail);
    taylor.diagonal().array() += 1.0;
    return power(taylor, steps);
  }

  // The divergence predict() reports: the command u and where the model went.
  static std::runtime_error divergence(double u, const std::string& left) {
    return std::runtime_error("diverged: driven by the command u = " + std::to_string(u) +
                              ", the filter's model left " + left);
  }

  // a^k (k ≥ 1) by repeated squaring: ⌊log₂ k⌋ + (ones in k) − 1 products (none for one
  // substep, 2 for four).
  static Matrix power(Matrix a, int k) {
    for (; (k & 1) == 0; k >>= 1) a = a.lazyProduct(a).eval();
    Matrix out = a;
    while ((k >>= 1) != 0) {
      a = a.lazyProduct(a).eval();
      if (k & 1) out = out.lazyProduct(a).eval();
    }
    return out;
  }

  Plant plant_;
  Options options_;
  Vector x_;
  Matrix covariance_;
  Vector sensor_variance_;  // σ² + quantum²/12 of each measured state, 0 for the others
};

}  // namespace backstep::sim
