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
//
// Unmeasured states. When a state x_j has no sensor, the regressions move to filters of
// relative degree two, λ²/(s + λ)², on the measured states (the swapping filters of KKK 1995
// ch. 6): every state is first passed through λ/(s + λ), x̂ = F x, which for an unmeasured x_j
// whose step j−1 is a known integrator (ẋ_{j−1} = β x_j, β constant, b_{j−1} known, φ_{j−1} = 0,
// x_{j−1} measured) is the filtered derivative x̂_j = λ(x_{j−1} − F x_{j−1})/β, and the
// regression above then runs on x̂ in place of x. Where ψ_i is linear in the state that is the
// exact swapping identity F²ẋ_i = F²k_i + (F²ψ_i)ᵀϑ; a nonlinear ψ_i is evaluated at F x instead
// of being filtered itself, an error of second order in 1/λ (docs/identification.md).
//
// Errors in variables. Sensor noise in a regressor biases least squares towards zero (the
// noise adds its own variance to ψψᵀ). Given each sensor's σ (Options::sensor_sd), the
// identifier solves the bias-compensated normal equations instead,
//     Σ_k (ψψᵀ − Σ_ψ) ϑ = Σ_k (ψ y − c),
// with Σ_ψ = J A Jᵀ and c = J(λ B_i − λ A_i − A Kᵀ) the noise's own covariances: A and B are the
// stationary covariances of the filtered measurement noise (from the discrete filters' impulse
// responses), J = ∂ψ/∂x̂ and K = ∂k/∂x̂ at the sample. They are solved with the prior, each
// direction's pull weighed by its own noise variance (from the sensors' σ too; see solve): data
// weaker than the noise subtracted do not move the estimates. Each estimate's σ is then the
// sandwich A⁻¹ M A⁻¹ of the normal equations, with M the long-run variance of their score at the
// current estimate (batch means over blocks of sixteen filter memories, long enough for the
// high-passed noise in y to cancel within a block; updated at each block's end): the scatter the
// estimate actually has, coloured noise and model errors included (docs/identification.md). The batch
// means of B blocks hold B − 1 degrees of freedom (the estimate zeroes their sum), so M is
// scaled by B/(B − 1), and the prior's σ stands until kMinimumBlocks blocks have ended: from
// one or two blocks M is near zero and the σ it gives claims a precision the data do not have.
//
// The noise covariances subtracted follow the filters' own build-up from their start. Samples
// the model cannot explain (an input at a limit the model
// does not describe) are kept out: update(..., informative = false) advances the filters but skips the least-squares step,
// and so do the samples after it until the filters' memory of it has decayed below 1 %.
#pragma once

#include <algorithm>
#include <array>
#include <limits>
#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "backstep/argument_checks.hpp"
#include "backstep/projection.hpp"
#include "backstep/small_cholesky.hpp"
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
  /// Blocks of the batch means before the sandwich σ replaces the prior's (bias compensation).
  static constexpr long kMinimumBlocks = 8;
  /// Added to the diagonal of each group's Ĩ² + M̂, relative to its largest entry (solve): about
  /// 200 times the rounding bound of a 3 × 3 Cholesky factor's pivots (γ₄ ≈ 4.4e-16).
  static constexpr double kRelativeJitter = 1e-13;
  using StateVector = Eigen::Matrix<double, n, 1>;
  using ParameterVector = Eigen::Matrix<double, m, 1>;
  using ParameterMatrix = Eigen::Matrix<double, m, m>;
  using StateMatrix = Eigen::Matrix<double, n, n>;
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
    /// Box the estimates are kept in (∓∞ = none). The bounds of each b_k are none or lie
    /// strictly on the side of 0 given by its known sign (bounds_keep_known_sign).
    ParameterVector lower = ParameterVector::Constant(-std::numeric_limits<double>::infinity());
    ParameterVector upper = ParameterVector::Constant(std::numeric_limits<double>::infinity());
    /// Which states are measured. An unmeasured state must follow a known integrator step from
    /// a measured one (see the file comment); the constructor checks it.
    std::array<bool, n> measured = every_state<n>();
    /// σ of each measured state's sensor, quantization included (x_i's units); all 0: no
    /// errors-in-variables compensation (recursive least squares). With a σ set the parameters
    /// must be constant (drift_intensity = 0).
    StateVector sensor_sd = StateVector::Zero();
  };

  /// Throws std::invalid_argument naming the first option that is wrong, or initial estimates
  /// that are not finite or outside the box.
  ParameterIdentifier(Plant plant, const Options& options, const Parameters& initial)
      : plant_(std::move(plant)), options_(options) {
    validate();
    for (int j = 0; j < n; ++j) {
      if (options_.measured[j]) continue;
      const double gain = known_integrator_gain(j);
      integrator_gain_[j - 1] = gain;
      reconstructs_ = true;
    }
    estimate_.template head<p>() = initial.theta;
    estimate_.template tail<r>() = initial.b;
    if (!estimate_.allFinite())
      throw std::invalid_argument("ParameterIdentifier: the initial estimates must be finite");
    for (int j = 0; j < m; ++j)
      if (estimate_(j) < options_.lower(j) || estimate_(j) > options_.upper(j))
        throw std::invalid_argument("ParameterIdentifier: " + checks::entry("initial estimate", j) +
                                    " lies outside its bounds");
    covariance_ = options_.prior_sd.cwiseAbs2().asDiagonal();
    for (int i = 0; i < n; ++i) compensates_ = compensates_ || (options_.measured[i] && options_.sensor_sd(i) > 0.0);
    initial_ = estimate_;
  }

  /// One sample: `x` measured at this sample (entries of unmeasured states are not read),
  /// `u_held` the input applied since the previous sample, `period` the time since it;
  /// `informative = false` for a sample the model cannot explain (see the file comment). The
  /// first call only initializes the filters (from rest in the unmeasured states).
  void update(const StateVector& x, double u_held, double period, bool informative = true) {
    for (int i = 0; i < n; ++i)
      if (options_.measured[i] && !std::isfinite(x(i)))
        throw std::invalid_argument("ParameterIdentifier::update: measured state " + std::to_string(i + 1) +
                                    " is not finite");
    if (!initialized_) {
      initialize(x, u_held);
      return;
    }
    if (!(period > 0.0) || !std::isfinite(period))
      throw std::invalid_argument("ParameterIdentifier::update: the period must be positive and finite");
    const double half = 0.5 * options_.filter_rate * period;
    const Trapezoid filter{(1.0 - half) / (1.0 + half), half / (1.0 + half)};
    if (reconstructs_) {
      const double u_before = prefiltered_u_;
      prefilter(x, u_held, filter);
      regress(prefiltered_x_, u_before, prefiltered_u_, filter);
    } else {
      regress(x, u_held, u_held, filter);  // the held input over the whole period
    }

    ++samples_since_start_;
    if (!informative) excluded_samples_ = static_cast<long>(std::ceil(filter_memory() / period));
    if (excluded_samples_ > 0) {
      --excluded_samples_;
      ++skipped_samples_;
      return;
    }
    if (compensates_) {
      compensate_and_solve(period);
      return;
    }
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
  /// σ of each estimate, √diag(P): what the least-squares fit claims, given equation_sd.
  ParameterVector standard_deviation() const { return covariance_.diagonal().cwiseMax(0.0).cwiseSqrt(); }
  /// Whether the regressions run on λ²/(s + λ)² filters (some state is unmeasured).
  bool reconstructs_unmeasured_states() const { return reconstructs_; }
  /// Samples whose least-squares step was skipped (not informative, or within the filters'
  /// memory of one that was not).
  long skipped_samples() const { return skipped_samples_; }
  const Options& options() const { return options_; }
  const Plant& plant() const { return plant_; }

 private:
  struct StepTerms {
    StateVector known;
    Eigen::Matrix<double, m, n> regressor;  // column i: ψ_i
  };
  // s^f_{k+1} = a s^f_k + g (s_k + s_{k+1}): the trapezoidal rule for λ/(s + λ).
  struct Trapezoid {
    double a, g;
  };

  void initialize(const StateVector& x, double u_held) {
    StateVector start = x;
    for (int j = 0; j < n; ++j)
      if (!options_.measured[j]) start(j) = 0.0;
    previous_measured_ = start;
    prefiltered_x_ = start;
    prefiltered_u_ = u_held;
    filtered_x_ = start;
    filtered_known_.setZero();
    filtered_regressor_.setZero();
    previous_x_ = start;
    has_last_terms_ = false;
    initialized_ = true;
  }

  // x̂ = F x on the measured states, the filtered derivative of the predecessor on the others.
  void prefilter(const StateVector& x, double u_held, const Trapezoid& f) {
    StateVector measured = x;
    for (int j = 0; j < n; ++j)
      if (!options_.measured[j]) measured(j) = 0.0;
    prefiltered_x_ = f.a * prefiltered_x_ + f.g * (previous_measured_ + measured);
    prefiltered_u_ = f.a * prefiltered_u_ + f.g * (u_held + u_held);
    previous_measured_ = measured;
    for (int j = 1; j < n; ++j)  // state 1 is always measured (the constructor checks it)
      if (!options_.measured[j])
        prefiltered_x_(j) = options_.filter_rate * (measured(j - 1) - prefiltered_x_(j - 1)) / integrator_gain_[j - 1];
  }

  // The trapezoidal λ/(s + λ) of the state, the known terms and the regressors, and the
  // regressions y_i = λ(x_i − x_i^f) − k_i^f = ψ_i^fᵀϑ, on `signal` (x, or x̂), the input
  // u_before at the previous sample and u at this one.
  void regress(const StateVector& signal, double u_before, double u, const Trapezoid& f) {
    // The previous sample evaluated the terms at (previous_x_, its u): reused where u_before is
    // that u (always when the input is prefiltered; with a held input, when it did not change).
    StepTerms& before = step_terms_[last_terms_slot_];
    if (!has_last_terms_ || u_before != last_input_) terms(previous_x_, u_before, before);
    last_terms_slot_ = 1 - last_terms_slot_;
    StepTerms& after = step_terms_[last_terms_slot_];
    terms(signal, u, after);
    has_last_terms_ = true;
    last_input_ = u;
    filtered_x_ = f.a * filtered_x_ + f.g * (previous_x_ + signal);
    filtered_known_ = f.a * filtered_known_ + f.g * (before.known + after.known);
    filtered_regressor_ = f.a * filtered_regressor_ + f.g * (before.regressor + after.regressor);
    previous_x_ = signal;
    regression_.y = options_.filter_rate * (signal - filtered_x_) - filtered_known_;
    regression_.regressor = filtered_regressor_;
  }

  // The covariances of the filtered sensor noise, A = E[F δx̂ F δx̂ᵀ] and B = E[F δx̂ δx̂ᵀ], t + 1
  // samples after the filters started (stationary once t exceeds their memory), from the impulse
  // responses of the same discrete filters, per sensor: the noise a filter holds builds up over
  // its memory, and subtracting the stationary amount from the start over-corrects.
  void compute_noise_covariances(double period) {
    noise_period_ = period;
    const double half = 0.5 * options_.filter_rate * period;
    const Trapezoid f{(1.0 - half) / (1.0 + half), half / (1.0 + half)};
    const long length = static_cast<long>(std::ceil(30.0 / (options_.filter_rate * period))) + 8;
    noise_a_history_.assign(static_cast<std::size_t>(length), StateMatrix::Zero());
    noise_b_history_.assign(static_cast<std::size_t>(length), StateMatrix::Zero());
    for (int k = 0; k < n; ++k) {
      if (!options_.measured[k] || !(options_.sensor_sd(k) > 0.0)) continue;
      const double variance = options_.sensor_sd(k) * options_.sensor_sd(k);
      StateVector raw_before = StateVector::Zero(), pre = StateVector::Zero(), hat_before = StateVector::Zero(),
                  filtered = StateVector::Zero();
      for (long t = 0; t < length; ++t) {
        StateVector raw = StateVector::Zero();
        if (t == 0) raw(k) = 1.0;
        StateVector hat = raw;
        if (reconstructs_) {
          pre = f.a * pre + f.g * (raw_before + raw);
          hat = pre;
          for (int j = 1; j < n; ++j)
            if (!options_.measured[j])
              hat(j) = options_.filter_rate * (raw(j - 1) - pre(j - 1)) / integrator_gain_[j - 1];
        }
        filtered = f.a * filtered + f.g * (hat_before + hat);
        noise_a_history_[static_cast<std::size_t>(t)] += variance * filtered * filtered.transpose();
        noise_b_history_[static_cast<std::size_t>(t)] += variance * filtered * hat.transpose();
        raw_before = raw;
        hat_before = hat;
      }
    }
    for (std::size_t t = 1; t < noise_a_history_.size(); ++t) {
      noise_a_history_[t] += noise_a_history_[t - 1];
      noise_b_history_[t] += noise_b_history_[t - 1];
    }
  }

  // One sample of the bias-compensated normal equations, their solution and its sandwich σ.
  void compensate_and_solve(double period) {
    if (std::abs(period - noise_period_) > 1e-9 * period) compute_noise_covariances(period);
    const std::size_t age = static_cast<std::size_t>(
        std::min<long>(samples_since_start_, static_cast<long>(noise_a_history_.size())) - 1);
    const StateMatrix& noise_a = noise_a_history_[age];
    const StateMatrix& noise_b = noise_b_history_[age];
    const StateVector& at = previous_x_;  // the signal the regressors were evaluated at last
    const StepTerms& centre = step_terms_[last_terms_slot_];  // at (at, last_input_), by regress
    Eigen::Matrix<double, m, n> slopes[n];  // slopes[l].col(i) = ∂ψ_i/∂x̂_l
    StateVector known_slopes[n];            // known_slopes[l](i) = ∂k_i/∂x̂_l
    std::array<double, n> probe;
    for (int i = 0; i < n; ++i) probe[i] = at(i);
    for (int l = 0; l < n; ++l) {
      probe[l] = at(l) + 1e-6 * std::max(1.0, std::abs(at(l)));
      const double per_step = 1.0 / (probe[l] - at(l));  // the step actually taken; one division
      // β_i and φ_i read only x_0..x_i (strict_feedback.hpp), so x_l enters steps l − 1 onwards:
      // the earlier steps' slopes are exact zeros, and their terms are not evaluated again.
      for (int i = 0; i < n; ++i) {
        if (i + 1 < l) {
          slopes[l].col(i).setZero();
          known_slopes[l](i) = 0.0;
          continue;
        }
        step_slopes(i, probe, last_input_, centre, per_step, slopes[l].col(i), known_slopes[l](i));
      }
      probe[l] = at(l);
    }
    for (int i = 0; i < n; ++i) {
      const auto psi = filtered_regressor_.col(i);
      if (psi.isZero(0.0)) continue;
      // A step's regressor involves few of ϑ's entries and few states: the sums below run over
      // those it has involved at some sample so far (the others add exact zeros).
      note_pattern(i, psi, slopes);
      const StepPattern& pattern = step_pattern_[i];
      const std::array<int, n>& states = pattern.states;  // l with ∂ψ_i/∂x̂_l ≠ 0
      const int state_count = pattern.state_count;
      const std::array<int, m>& entries = pattern.entries;  // j with ψ_i^f(j) ≠ 0 or ∂ψ_i(j)/∂x̂ ≠ 0
      const int entry_count = pattern.entry_count;
      StateVector known_gradient;
      for (int l = 0; l < n; ++l) known_gradient(l) = known_slopes[l](i);
      const StateVector cross_weights =
          options_.filter_rate * (noise_b.col(i) - noise_a.col(i)) - noise_a * known_gradient;
      const double weight = 1.0 / (options_.equation_sd(i) * options_.equation_sd(i));
      const double y = regression_.y(i);
      // The residual's long-run variance from the sensors: its gradient in x̂ times each
      // measured sensor's σ² (a filter of DC gain 1; a reconstructed state's noise is high-passed).
      double residual_variance = 0.0;
      for (int l = 0; l < n; ++l) {
        if (!options_.measured[l] || !(options_.sensor_sd(l) > 0.0)) continue;
        double gradient = known_slopes[l](i);
        for (int c = 0; c < entry_count; ++c) gradient += slopes[l](entries[c], i) * estimate_(entries[c]);
        residual_variance += gradient * gradient * options_.sensor_sd(l) * options_.sensor_sd(l);
      }
      const double score_weight = weight * (1.0 + weight * residual_variance);
      // (J A)(j, ·) on the active states, then J A Jᵀ and J c on the active entries.
      double jacobian_noise[m][n];
      for (int a = 0; a < entry_count; ++a)
        for (int c2 = 0; c2 < state_count; ++c2) {
          double sum = 0.0;
          for (int c1 = 0; c1 < state_count; ++c1)
            sum += slopes[states[c1]](entries[a], i) * noise_a(states[c1], states[c2]);
          jacobian_noise[a][c2] = sum;
        }
      for (int a = 0; a < entry_count; ++a) {
        const int row = entries[a];
        double cross = 0.0;
        for (int c = 0; c < state_count; ++c) cross += slopes[states[c]](row, i) * cross_weights(states[c]);
        const double moment_term = weight * (psi(row) * y - cross);
        moment_(row) += moment_term;
        block_moment_(row) += moment_term;
        for (int b = 0; b <= a; ++b) {  // the terms are symmetric in (row, column)
          const int column = entries[b];
          double noise = 0.0;
          for (int c = 0; c < state_count; ++c) noise += jacobian_noise[a][c] * slopes[states[c]](column, i);
          const double information_term = weight * (psi(row) * psi(column) - noise);
          const double score_noise_term = score_weight * psi(row) * psi(column) + weight * noise;
          information_(row, column) += information_term;
          block_information_(row, column) += information_term;
          score_noise_(row, column) += score_noise_term;
          if (column == row) continue;
          information_(column, row) += information_term;
          block_information_(column, row) += information_term;
          score_noise_(column, row) += score_noise_term;
        }
      }
    }
    // The score of the normal equations over a block is a_b − B_b ϑ (block_moment_,
    // block_information_): its second moments are kept so that the long-run variance is
    // evaluated at the current estimate, not at the estimates each block had.
    const bool block_ends = ++block_samples_ >= static_cast<long>(std::ceil(16.0 * filter_memory() / period));
    if (block_ends) {
      const Eigen::Map<const Eigen::Matrix<double, m * m, 1>> b(block_information_.data());
      moment_moment_.noalias() += block_moment_ * block_moment_.transpose();
      moment_information_.noalias() += block_moment_ * b.transpose();
      information_information_.noalias() += b * b.transpose();
      block_moment_.setZero();
      block_information_.setZero();
      block_samples_ = 0;
      ++blocks_;
    }
    solve(block_ends && blocks_ >= kMinimumBlocks);
  }

  // M(ϑ) = Σ_b (a_b − B_b ϑ)(a_b − B_b ϑ)ᵀ from the blocks' second moments.
  ParameterMatrix score_variance_at(const ParameterVector& v) const {
    // B_b ϑ = (ϑᵀ ⊗ I) vec(B_b): with K = ϑᵀ ⊗ I (m × m²), M = S_aa − S_aB Kᵀ − K S_aBᵀ + K S_BB Kᵀ.
    Eigen::Matrix<double, m, m * m> k = Eigen::Matrix<double, m, m * m>::Zero();
    for (int col = 0; col < m; ++col) k.template block<m, m>(0, col * m) = v(col) * ParameterMatrix::Identity();
    const Eigen::Matrix<double, m, m * m> kb = k * information_information_;
    ParameterMatrix out = moment_moment_;
    const ParameterMatrix cross = moment_information_ * k.transpose();
    out -= cross + cross.transpose();
    out.noalias() += kb * k.transpose();
    return out;
  }

  // ϑ̂ from the normal equations with the prior, in coordinates whitened by it: with
  // S = diag(prior_sd) and w = S⁻¹(ϑ − ϑ₀) the prior is N(0, I) in every direction, so what
  // counts as "little information" does not depend on ϑ's units (a parameter with prior σ 0 has
  // S_jj = 0 and stays at its initial value). The whitened pull of the data, r = S(moment − I ϑ₀),
  // is an observation r = Ĩ w + ε of w, with Ĩ = S I S the compensated information and ε the
  // score's noise, of variance M̂ = S M S (M from the sensors' σ, score_noise_). Its posterior
  // mean is
  //     w = (Ĩ M̂⁻¹ Ĩ + I)⁻¹ Ĩ M̂⁻¹ r = Ĩ (Ĩ² + M̂)⁻¹ r,
  // one Cholesky factor of Ĩ² + M̂, positive definite whatever the sign of Ĩ's eigenvalues (the
  // noise subtracted can exceed what weak data hold). Along a direction the data barely inform,
  // w = λ r/(λ² + m): continuous through λ = 0, and small while the pull is mostly noise. Ĩ is
  // block diagonal (regroup), and so are Ĩ² + M̂ and its factor: each group is solved on its own.
  void solve(bool update_covariance) {
    const ParameterVector& scale = options_.prior_sd;
    const ParameterVector pull = scale.cwiseProduct(moment_ - information_ * initial_);
    if (grouping_stale_) regroup();
    ParameterVector step;  // w, in ϑ's order
    ParameterMatrix gain;  // H = Ĩ(Ĩ² + M̂)⁻¹, in ϑ's order: only for the covariance, at a block's end
    if (update_covariance) gain.setZero();
    for (int begin = 0; begin < m; begin = grouping_.end[begin])
      if (!solve_group<1>(begin, grouping_.end[begin] - begin, pull, step, update_covariance ? &gain : nullptr))
        return;
    const ParameterVector solution = initial_ + scale.cwiseProduct(step);
    if (!solution.allFinite()) return;
    estimate_ = solution;
    for (int j = 0; j < m; ++j) estimate_(j) = std::clamp(estimate_(j), options_.lower(j), options_.upper(j));
    if (!update_covariance) return;
    // w − w_true = (HĨ − I) w_true + H ε with H = Ĩ(Ĩ² + M̂)⁻¹, w_true ~ N(0, I) (the prior) and ε
    // of the scores' measured variance M̃ = S M_blocks S: Σ = S ((HĨ − I)(HĨ − I)ᵀ + H M̃ Hᵀ) S. A
    // direction the data do not inform keeps the prior's σ.
    const double degrees_of_freedom = static_cast<double>(blocks_) / static_cast<double>(blocks_ - 1);
    const ParameterMatrix score_variance =
        degrees_of_freedom * scale.asDiagonal() * score_variance_at(estimate_) * scale.asDiagonal();
    const ParameterMatrix bias = gain * whitened_information() - ParameterMatrix::Identity();
    const ParameterMatrix whitened_covariance =
        bias * bias.transpose() + gain * score_variance * gain.transpose();
    covariance_ = scale.asDiagonal() * whitened_covariance * scale.asDiagonal();
    covariance_ = 0.5 * (covariance_ + covariance_.transpose()).eval();
  }

  // One group's share of solve: its entries of w (and of H), from the group's own blocks of Ĩ and
  // Ĩ² + M̂. The group's size is a compile-time constant (Size, found by counting up from 1), so
  // that the small loops unroll; false if its Ĩ² + M̂ is not positive definite.
  template <int Size>
  bool solve_group(int begin, int size, const ParameterVector& pull, ParameterVector& step,
                   ParameterMatrix* gain) const {
    if constexpr (Size < m) {
      if (size != Size) return solve_group<Size + 1>(begin, size, pull, step, gain);
    }
    const ParameterVector& scale = options_.prior_sd;
    const int* order = grouping_.order.data() + begin;
    Eigen::Matrix<double, Size, Size> whitened;  // the group's block of Ĩ
    for (int a = 0; a < Size; ++a)
      for (int b = 0; b < Size; ++b)
        whitened(a, b) = scale(order[a]) * information_(order[a], order[b]) * scale(order[b]);
    Eigen::Matrix<double, Size, Size> system;  // its block of Ĩ² + M̂: the lower triangle
    for (int a = 0; a < Size; ++a) {
      for (int b = 0; b <= a; ++b) {
        double entry = scale(order[a]) * score_noise_(order[a], order[b]) * scale(order[b]);
        for (int c = 0; c < Size; ++c) entry += whitened(a, c) * whitened(c, b);
        system(a, b) = entry;
      }
      if (!(system(a, a) > 0.0)) system(a, a) = 1.0;  // a fixed or not yet excited parameter's empty row
    }
    // Ĩ² + M̂ is positive semidefinite, and singular while few samples span the group (at the
    // first, one regressor): whether its Cholesky factor exists must not depend on rounding, or
    // two evaluations of the same law that differ in the last bit take different paths here.
    // A jitter far above rounding and, on the EHSS, far below what the data hold settles it
    // (docs/identification.md).
    const double jitter = kRelativeJitter * system.diagonal().maxCoeff();
    system.diagonal().array() += jitter;
    SmallCholesky<Size> factor;
    if (!factor.compute(system)) return false;
    Eigen::Matrix<double, Size, 1> grouped;
    for (int a = 0; a < Size; ++a) grouped(a) = pull(order[a]);
    factor.solve_in_place(grouped);
    for (int a = 0; a < Size; ++a) {
      double entry = 0.0;
      for (int c = 0; c < Size; ++c) entry += whitened(a, c) * grouped(c);
      step(order[a]) = entry;
    }
    if (gain) {
      const Eigen::Matrix<double, Size, Size> block = whitened * factor.inverse();
      for (int a = 0; a < Size; ++a)
        for (int b = 0; b < Size; ++b) (*gain)(order[a], order[b]) = block(a, b);
    }
    return true;
  }

  // Ĩ = S I S, in ϑ's order.
  ParameterMatrix whitened_information() const {
    const ParameterVector& scale = options_.prior_sd;
    return scale.asDiagonal() * information_ * scale.asDiagonal();
  }

  // Adds to step i's pattern the states on which its regressor's slopes are not zero at this
  // sample, and the entries of ϑ its regressor or those slopes touch.
  template <class Column>
  void note_pattern(int i, const Column& psi, const Eigen::Matrix<double, m, n> (&slopes)[n]) {
    StepPattern& pattern = step_pattern_[i];
    ParameterVector activity = psi.cwiseAbs();
    bool grew = false;
    for (int l = 0; l < n; ++l) {
      const auto column = slopes[l].col(i);
      if (!pattern.has_state[l]) {
        if (column.isZero(0.0)) continue;
        pattern.has_state[l] = true;
        grew = true;
      }
      activity += column.cwiseAbs();
    }
    for (int j = 0; j < m; ++j) {
      if (pattern.has_entry[j] || activity(j) == 0.0) continue;
      pattern.has_entry[j] = true;
      grew = true;
    }
    if (!grew) return;
    pattern.state_count = 0;
    for (int l = 0; l < n; ++l)
      if (pattern.has_state[l]) pattern.states[pattern.state_count++] = l;
    pattern.entry_count = 0;
    for (int j = 0; j < m; ++j)
      if (pattern.has_entry[j]) pattern.entries[pattern.entry_count++] = j;
    grouping_stale_ = true;
  }

  // The groups of ϑ's entries that some step's regression has coupled (connected through the
  // steps), each in ascending order, one after the other: the information matrix is block
  // diagonal in that order (an entry no step has involved is a group of its own).
  void regroup() {
    std::array<int, m> group;
    for (int j = 0; j < m; ++j) group[j] = j;
    bool merged = true;
    while (merged) {  // label each entry with the smallest entry it is connected to
      merged = false;
      for (int i = 0; i < n; ++i) {
        int lowest = m;
        for (int j = 0; j < m; ++j)
          if (step_pattern_[i].has_entry[j]) lowest = std::min(lowest, group[j]);
        for (int j = 0; j < m; ++j)
          if (step_pattern_[i].has_entry[j] && group[j] != lowest) {
            group[j] = lowest;
            merged = true;
          }
      }
    }
    int next = 0;
    for (int label = 0; label < m; ++label) {
      const int begin = next;
      for (int j = 0; j < m; ++j)
        if (group[j] == label) grouping_.order[next++] = j;
      for (int a = begin; a < next; ++a) grouping_.end[a] = next;
    }
    grouping_stale_ = false;
  }

  // Time for the filters' impulse response to fall below 1 % of its peak: e^{−λt} = 0.01 for
  // λ/(s + λ), (1 + λt)e^{−λt} = 0.01 for λ²/(s + λ)².
  double filter_memory() const { return (reconstructs_ ? 6.64 : 4.61) / options_.filter_rate; }

  void terms(const StateVector& x, double u, StepTerms& out) const {
    std::array<double, n> xs{};
    for (int i = 0; i < n; ++i) xs[i] = x(i);
    out.regressor.setZero();
    for (int i = 0; i < n; ++i) {
      const double input = input_term(i, xs, u);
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

  // β_i x_{i+1} (x_n := u): k_i, or ψ_i's entry of b_i where b_i is unknown.
  double input_term(int i, const std::array<double, n>& x, double u) const {
    return plant_.beta(i, x) * (i + 1 < n ? x[i + 1] : u);
  }

  // Step i's forward-difference slopes ∂ψ_i/∂x_l and ∂k_i/∂x_l: its terms at `probe` (x_l moved
  // by 1/per_step) against `centre`'s at x, differenced as they are evaluated (no second
  // StepTerms: storing one and reading it back as vectors stalls on store forwarding).
  template <class Column>
  void step_slopes(int i, const std::array<double, n>& probe, double u, const StepTerms& centre,
                   double per_step, Column slope, double& known_slope) const {
    const double input = input_term(i, probe, u);
    const std::array<double, p> phi = plant_.phi(i, probe);
    for (int j = 0; j < p; ++j) slope(j) = (phi[j] - centre.regressor(j, i)) * per_step;
    slope.template tail<r>().setZero();
    if (Structure::is_unknown(i)) {
      const int row = p + Structure::kRhoIndex[i];
      slope(row) = (input - centre.regressor(row, i)) * per_step;
      known_slope = 0.0;
    } else {
      known_slope = (input - centre.known(i)) * per_step;
    }
  }

  void validate() const {
    auto fail = [](const std::string& what) {
      throw std::invalid_argument("ParameterIdentifier: " + what);
    };
    const std::string where = "ParameterIdentifier: ";
    checks::require_positive(options_.filter_rate, where + "filter_rate");
    checks::require_non_negative_entries(options_.prior_sd, where + "prior_sd");
    checks::require_non_negative_entries(options_.drift_intensity, where + "drift_intensity");
    for (int j = 0; j < m; ++j)
      checks::require(!std::isnan(options_.lower(j)) && !std::isnan(options_.upper(j)) &&
                          options_.lower(j) <= options_.upper(j),
                      where + checks::entry("lower/upper", j) + " must be numbers with lower <= upper");
    for (int i = 0; i < n; ++i) {
      if (!Structure::is_unknown(i)) continue;
      const int j = p + Structure::kRhoIndex[i];
      const bool positive = Plant::coefficient_sign[i] > 0;
      if (!bounds_keep_known_sign(Plant::coefficient_sign[i], options_.lower(j), options_.upper(j)))
        fail("the bounds of b_" + std::to_string(i + 1) + " must exclude 0 on the side of its known sign (" +
             (positive ? "lower > 0" : "upper < 0") + "), or both be infinite");
    }
    checks::require_positive_entries(options_.equation_sd, where + "equation_sd");
    checks::require_non_negative_entries(options_.sensor_sd, where + "sensor_sd");
    bool noisy = false;
    for (int i = 0; i < n; ++i) noisy = noisy || (options_.measured[i] && options_.sensor_sd(i) > 0.0);
    if (noisy && !options_.drift_intensity.isZero(0.0))
      fail("the bias compensation (sensor_sd set) needs constant parameters: drift_intensity must be 0");
  }

  // β of step j − 1, which must be a known integrator from a measured state into the unmeasured
  // x_j: checked at a few states (β the same constant, φ zero), the structure a kinematic chain
  // (position → velocity, spool → spool velocity) has.
  double known_integrator_gain(int j) const {
    auto fail = [j](const std::string& why) {
      throw std::invalid_argument("ParameterIdentifier: state " + std::to_string(j + 1) +
                                  " is not measured, but " + why);
    };
    if (j == 0) fail("the first state must be measured");
    if (!options_.measured[j - 1]) fail("state " + std::to_string(j) + " before it is not measured either");
    if (Structure::is_unknown(j - 1)) fail("the b of step " + std::to_string(j) + " before it is unknown");
    std::array<double, n> probe{};
    const double gain = plant_.beta(j - 1, probe);
    for (int trial = 0; trial < 3; ++trial) {
      for (int k = 0; k < n; ++k) probe[k] = 1e-2 * (trial + 1) * (k + 1) * (trial == 1 ? -1.0 : 1.0);
      const std::array<double, p> phi = plant_.phi(j - 1, probe);
      const bool integrator = plant_.beta(j - 1, probe) == gain &&
                              std::all_of(phi.begin(), phi.end(), [](double v) { return v == 0.0; });
      if (!integrator) fail("step " + std::to_string(j) + " before it is not a known integrator (constant β, φ = 0)");
    }
    if (!(gain != 0.0) || !std::isfinite(gain)) fail("the β of step " + std::to_string(j) + " is 0");
    return gain;
  }

  Plant plant_;
  Options options_;
  ParameterVector estimate_;
  ParameterMatrix covariance_;
  StateVector filtered_x_ = StateVector::Zero();
  StateVector filtered_known_ = StateVector::Zero();
  Eigen::Matrix<double, m, n> filtered_regressor_ = Eigen::Matrix<double, m, n>::Zero();
  StateVector previous_x_ = StateVector::Zero();
  StateVector previous_measured_ = StateVector::Zero();
  StateVector prefiltered_x_ = StateVector::Zero();  // x̂ = F x (reconstructed where unmeasured)
  double prefiltered_u_ = 0.0;
  std::array<double, n> integrator_gain_{};  // β of step j (a known integrator into unmeasured x_{j+1})
  Regression regression_;
  bool reconstructs_ = false;
  bool initialized_ = false;
  // The bias-compensated estimator (Options::sensor_sd set).
  bool compensates_ = false;
  long samples_since_start_ = 0;
  std::vector<StateMatrix> noise_a_history_, noise_b_history_;  // the covariances after t + 1 samples (sized once)
  ParameterVector initial_ = ParameterVector::Zero();
  double last_input_ = 0.0;
  StepTerms step_terms_[2];  // [last_terms_slot_]: at (previous_x_, last_input_) once has_last_terms_
  int last_terms_slot_ = 0;
  bool has_last_terms_ = false;
  double noise_period_ = 0.0;
  ParameterMatrix information_ = ParameterMatrix::Zero();
  ParameterMatrix score_noise_ = ParameterMatrix::Zero();
  ParameterVector moment_ = ParameterVector::Zero();
  ParameterVector block_moment_ = ParameterVector::Zero();
  ParameterMatrix block_information_ = ParameterMatrix::Zero();
  ParameterMatrix moment_moment_ = ParameterMatrix::Zero();                    // Σ_b a_b a_bᵀ
  Eigen::Matrix<double, m, m * m> moment_information_ = Eigen::Matrix<double, m, m * m>::Zero();  // Σ_b a_b vec(B_b)ᵀ
  Eigen::Matrix<double, m * m, m * m> information_information_ =
      Eigen::Matrix<double, m * m, m * m>::Zero();  // Σ_b vec(B_b) vec(B_b)ᵀ
  // What each step's regression has involved so far (note_pattern), in ascending order; its
  // entries give the normal equations' block structure (regroup).
  struct StepPattern {
    std::array<bool, n> has_state{};
    std::array<bool, m> has_entry{};
    std::array<int, n> states{};
    std::array<int, m> entries{};
    int state_count = 0;
    int entry_count = 0;
  };
  std::array<StepPattern, n> step_pattern_{};
  struct Grouping {
    std::array<int, m> order{};  // ϑ's entries, group by group
    std::array<int, m> end{};    // end[a]: one past the last entry of a's group, in that order
  } grouping_;
  bool grouping_stale_ = true;
  long block_samples_ = 0;
  long blocks_ = 0;  // blocks ended
  long excluded_samples_ = 0;
  long skipped_samples_ = 0;
};

}  // namespace backstep
