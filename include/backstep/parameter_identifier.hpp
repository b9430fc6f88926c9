// A discrete-time identifier of a strict-feedback plant's parameters, for the modular
// (estimation-based) design of Krstić, Kanellakopoulos & Kokotović 1995, ch. 6: the controller
// treats the estimates as inputs and the identifier runs beside it, at the sample rate.
//
// Each step of the plant is linear in ϑ = [θ; (b_k)_{k∈U}]:
//     ẋ_i = k_i(x, u) + ψ_i(x, u)ᵀ ϑ,   k_i = β_i x_{i+1} (b_i known), 0 (b_i unknown),
// ψ_i = [φ_i; β_i x_{i+1} e_{b_i}]. Filtering both sides with λ/(s + λ) (the x-swapping filter
// with A_0 = −λI) removes the derivative:
//     y_i := λ(x_i − x_i^f) − k_i^f = ψ_i^fᵀ ϑ,
// exact for x^f(0) = x(0) and zero filtered regressors. The filters are discretized with the
// trapezoidal rule on the samples (the input held over each period), so the equation holds to
// O(h²). ϑ is then estimated by recursive least squares — a Kalman filter for a random walk
// ϑ̇ = w — one step's equation at a time: stable at any sample period (unlike a sampled
// gradient law, whose gain bounds the period), with a prior covariance that states how far the
// nominal values may be off and an equation noise that states how noisy y_i is. Estimates are
// clamped into a box after each update.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <stdexcept>
#include <string>

#include <Eigen/Core>

#include "backstep/strict_feedback.hpp"

namespace backstep {

/// Recursive least-squares identifier of ϑ = [θ; b_U] on filtered regressors (see the file
/// comment). `Plant`: a plant description (strict_feedback.hpp).
template <class Plant>
class ParameterIdentifier {
 public:
  using Structure = StrictFeedbackStructure<Plant>;
  static constexpr int n = Structure::n;
  static constexpr int p = Structure::p;
  static constexpr int r = Structure::r;
  /// Size of ϑ = [θ; b_U].
  static constexpr int m = p + r;
  using StateVector = Eigen::Matrix<double, n, 1>;
  using ParameterVector = Eigen::Matrix<double, m, 1>;
  using ParameterMatrix = Eigen::Matrix<double, m, m>;
  using Parameters = StrictFeedbackParameters<Plant>;

  /// Every member must be set; the defaults are NaN ("not set") and the constructor refuses them.
  struct Options {
    /// λ of the filters λ/(s + λ) (1 / time unit of the plant): the bandwidth in which ẋ is
    /// reconstructed. Larger passes more noise into y, smaller lags the regressors.
    double filter_rate = std::numeric_limits<double>::quiet_NaN();
    /// Standard deviation of each parameter's prior, ϑ's units (the initial covariance is
    /// diag(prior_sd²)). 0 keeps that parameter at its initial value.
    ParameterVector prior_sd = ParameterVector::Constant(std::numeric_limits<double>::quiet_NaN());
    /// Drift intensity of each parameter (ϑ's units² per time unit), the random walk that keeps
    /// the estimator alert; 0 for constant parameters.
    ParameterVector drift_intensity = ParameterVector::Constant(std::numeric_limits<double>::quiet_NaN());
    /// Standard deviation of the equation error of each step's y_i (x_i's units per time unit):
    /// sensor noise through the filter's high pass, plus what the model misses. Must be > 0.
    StateVector equation_sd = StateVector::Constant(std::numeric_limits<double>::quiet_NaN());
    /// Box the estimates are kept in (∓∞ = none). The b_k bounds must lie strictly on the
    /// side of 0 given by the known sign.
    ParameterVector lower = ParameterVector::Constant(-std::numeric_limits<double>::infinity());
    ParameterVector upper = ParameterVector::Constant(std::numeric_limits<double>::infinity());
  };

  /// Throws std::invalid_argument naming the first option that is wrong, or initial estimates
  /// that are not finite or outside the box.
  ParameterIdentifier(Plant plant, const Options& options, const Parameters& initial)
      : plant_(std::move(plant)), options_(options) {
    validate();
    estimate_.template head<p>() = initial.theta;
    estimate_.template tail<r>() = initial.b;
    if (!estimate_.allFinite())
      throw std::invalid_argument("ParameterIdentifier: the initial estimates must be finite");
    for (int j = 0; j < m; ++j)
      if (estimate_(j) < options_.lower(j) || estimate_(j) > options_.upper(j))
        throw std::invalid_argument("ParameterIdentifier: initial estimate " + std::to_string(j) +
                                    " lies outside its bounds");
    covariance_ = options_.prior_sd.cwiseAbs2().asDiagonal();
  }

  /// One sample: `x` measured at this sample, `u_held` the input applied since the previous
  /// sample, `period` the time since it. The first call only initializes the filters.
  void update(const StateVector& x, double u_held, double period) {
    if (!initialized_) {
      filtered_x_ = x;
      filtered_known_.setZero();
      filtered_regressor_.setZero();
      previous_x_ = x;
      initialized_ = true;
      return;
    }
    if (!(period > 0.0) || !std::isfinite(period))
      throw std::invalid_argument("ParameterIdentifier::update: the period must be positive and finite");
    // Trapezoidal filter s^f_{k+1} = a s^f_k + g (s_k + s_{k+1}) of λ/(s + λ).
    const double half = 0.5 * options_.filter_rate * period;
    const double a = (1.0 - half) / (1.0 + half), g = half / (1.0 + half);
    StepTerms before, after;
    terms(previous_x_, u_held, before);
    terms(x, u_held, after);
    filtered_x_ = a * filtered_x_ + g * (previous_x_ + x);
    filtered_known_ = a * filtered_known_ + g * (before.known + after.known);
    filtered_regressor_ = a * filtered_regressor_ + g * (before.regressor + after.regressor);
    previous_x_ = x;

    regression_.y = options_.filter_rate * (x - filtered_x_) - filtered_known_;
    regression_.regressor = filtered_regressor_;

    covariance_.diagonal() += period * options_.drift_intensity;
    for (int i = 0; i < n; ++i) {
      const auto psi = filtered_regressor_.col(i);
      if (psi.isZero(0.0)) continue;  // a step without unknowns (or not excited yet)
      const double y = regression_.y(i);
      const ParameterVector pp = covariance_ * psi;
      const double s = options_.equation_sd(i) * options_.equation_sd(i) + psi.dot(pp);
      const ParameterVector gain = pp / s;
      estimate_ += gain * (y - psi.dot(estimate_));
      covariance_ -= gain * pp.transpose();
      covariance_ = 0.5 * (covariance_ + covariance_.transpose()).eval();
    }
    for (int j = 0; j < m; ++j) estimate_(j) = std::clamp(estimate_(j), options_.lower(j), options_.upper(j));
    if (!estimate_.allFinite() || !covariance_.allFinite())
      throw std::runtime_error("ParameterIdentifier: the estimates became non-finite");
  }

  /// The regressions y_i = ψ_i^fᵀϑ the last update used (zero before the second sample):
  /// y − regressorᵀϑ at the true ϑ is the equation error the estimates were fitted through.
  struct Regression {
    StateVector y = StateVector::Zero();                                         ///< y_i
    Eigen::Matrix<double, m, n> regressor = Eigen::Matrix<double, m, n>::Zero();  ///< column i: ψ_i^f
  };
  const Regression& last_regression() const { return regression_; }

  /// The current estimates as plant parameters (θ̂, b̂).
  Parameters estimates() const {
    Parameters out;
    out.theta = estimate_.template head<p>();
    out.b = estimate_.template tail<r>();
    return out;
  }
  const ParameterVector& estimate() const { return estimate_; }
  const ParameterMatrix& covariance() const { return covariance_; }
  const Options& options() const { return options_; }
  const Plant& plant() const { return plant_; }

 private:
  struct StepTerms {
    StateVector known;
    Eigen::Matrix<double, m, n> regressor;  // column i: ψ_i
  };

  void terms(const StateVector& x, double u, StepTerms& out) const {
    std::array<double, n> xs{};
    for (int i = 0; i < n; ++i) xs[i] = x(i);
    out.regressor.setZero();
    for (int i = 0; i < n; ++i) {
      const double next = i + 1 < n ? xs[i + 1] : u;
      const double input = plant_.beta(i, xs) * next;
      const std::array<double, p> phi = plant_.phi(i, xs);
      for (int j = 0; j < p; ++j) out.regressor(j, i) = phi[j];
      if (Structure::is_unknown(i)) {
        out.known(i) = 0.0;
        out.regressor(p + Structure::kRhoIndex[i], i) = input;
      } else {
        out.known(i) = input;
      }
    }
  }

  void validate() const {
    auto fail = [](const std::string& what) {
      throw std::invalid_argument("ParameterIdentifier: " + what);
    };
    if (!(options_.filter_rate > 0.0) || !std::isfinite(options_.filter_rate))
      fail("filter_rate must be positive and finite");
    for (int j = 0; j < m; ++j) {
      const std::string entry = "(" + std::to_string(j) + ")";
      if (!(options_.prior_sd(j) >= 0.0) || !std::isfinite(options_.prior_sd(j)))
        fail("prior_sd" + entry + " must be >= 0 and finite");
      if (!(options_.drift_intensity(j) >= 0.0) || !std::isfinite(options_.drift_intensity(j)))
        fail("drift_intensity" + entry + " must be >= 0 and finite");
      if (std::isnan(options_.lower(j)) || std::isnan(options_.upper(j)) ||
          options_.lower(j) > options_.upper(j))
        fail("lower/upper" + entry + " must be numbers with lower <= upper");
    }
    for (int i = 0; i < n; ++i) {
      if (!Structure::is_unknown(i)) continue;
      const int j = p + Structure::kRhoIndex[i];
      const bool positive = Plant::coefficient_sign[i] > 0;
      const bool same_side = positive ? options_.lower(j) > 0.0 : options_.upper(j) < 0.0;
      if (!same_side)
        fail("the bounds of b of step " + std::to_string(i) +
             " must exclude 0 on the side of its known sign (" + (positive ? "lower > 0" : "upper < 0") + ")");
    }
    for (int i = 0; i < n; ++i)
      if (!(options_.equation_sd(i) > 0.0) || !std::isfinite(options_.equation_sd(i)))
        fail("equation_sd(" + std::to_string(i) + ") must be positive and finite");
  }

  Plant plant_;
  Options options_;
  ParameterVector estimate_;
  ParameterMatrix covariance_;
  StateVector filtered_x_ = StateVector::Zero();
  StateVector filtered_known_ = StateVector::Zero();
  Eigen::Matrix<double, m, n> filtered_regressor_ = Eigen::Matrix<double, m, n>::Zero();
  StateVector previous_x_ = StateVector::Zero();
  Regression regression_;
  bool initialized_ = false;
};

}  // namespace backstep
