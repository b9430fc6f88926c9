// The modular adaptive design as a DSP runs it: a backstepping law that treats the parameter
// estimates as inputs (no tuning functions: Γ = 0, γ = 0, with nonlinear damping for
// robustness to their errors) and a ParameterIdentifier that updates them once per sample from
// the raw measurements and the commands it sent. The adaptation rate then never enters the
// control law, so it cannot put a fast mode into the sampled loop: the identifier is a
// recursive least-squares filter, stable at any sample period. Optionally a Kalman filter
// smooths the state the law reads (the identifier always sees the measurements themselves: a
// filter that trusts the model would hide the model's errors from it); with sensors on only
// some states the filter is required, and estimates the rest.
//
// Saturation: a sample whose applied command was at the command limit, or whose measurement
// reached a level beyond which the model no longer describes the plant (a spool at its stroke),
// teaches the identifier nothing true; it is passed to the identifier as not informative. The
// law itself has no state to wind up: with the estimates kept, it leaves saturation as it
// entered it.
#pragma once

#include <algorithm>
#include <cmath>
#include <optional>
#include <limits>
#include <sstream>
#include <string>
#include <stdexcept>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "backstep/controller_types.hpp"
#include "backstep/parameter_identifier.hpp"
#include "backstep/sim/command_hold.hpp"
#include "backstep/sim/kalman_filter.hpp"
#include "backstep/sim/sampled_controller.hpp"
#include "backstep/sim/sampled_loop.hpp"
#include "backstep/strict_feedback.hpp"

namespace backstep::sim {

/// `Controller`: the interface of TuningFunctionController, with zero adaptation gains.
template <class Controller>
class SampledModularController {
 public:
  using Plant = typename Controller::PlantDescription;
  using Identifier = ParameterIdentifier<Plant>;
  using Filter = StrictFeedbackKalmanFilter<Plant>;
  BACKSTEP_CONTROLLER_TYPES(Controller);
  using Output = typename Controller::Output;

  /// `sampling`: the loop's options (SampledDataLoop applies the command computed at sample k
  /// from sample k + d, limited): the identifier regresses on what the plant received.
  /// `model_limit`: a sample with |measured x_i| ≥ model_limit_i (a measured state) is not
  /// informative (+∞: none). Throws std::invalid_argument for a controller that adapts (Γ or γ
  /// nonzero), options SampledDataOptions::validate refuses, an unmeasured state without a
  /// filter, or a filter whose sensors are not the identifier's.
  SampledModularController(Controller controller, Identifier identifier, const SampledDataOptions& sampling,
                           std::optional<Filter> filter = std::nullopt,
                           const StateVector& model_limit =
                               StateVector::Constant(std::numeric_limits<double>::infinity()))
      : controller_(std::move(controller)),
        identifier_(std::move(identifier)),
        filter_(std::move(filter)),
        period_(sampling.sample_period_s),
        model_limit_(model_limit),
        hold_(sampling.delay_samples, sampling.command_limit, sampling.initial_command) {
    sampling.validate();
    if (!controller_.gains().Gamma.isZero(0.0) || !controller_.gains().gamma.isZero(0.0))
      throw std::invalid_argument(
          "SampledModularController: the law's adaptation gains Gamma and gamma must be zero "
          "(the identifier estimates the parameters)");
    const auto& measured = identifier_.options().measured;
    for (int i = 0; i < n; ++i) {
      if (!measured[i] && !filter_)
        throw std::invalid_argument("SampledModularController: state " + std::to_string(i + 1) +
                                    " is not measured: the law needs a filter to estimate it");
      if (filter_ && filter_->options().measured[i] != measured[i])
        throw std::invalid_argument("SampledModularController: the filter and the identifier disagree on "
                                    "whether state " + std::to_string(i + 1) + " is measured");
    }
    if (!(model_limit_.array() > 0.0).all())
      throw std::invalid_argument("SampledModularController: the model limits must be positive");
    adopt_estimates();
  }

  /// The sample at t_k: the identifier takes the measurement with the command applied since
  /// t_{k−1}, then the law computes u with the new estimates. Returns u.
  double sample(double t, const StateVector& measured) { return sample(t, measured, measured); }
  /// The same with a second reading of the sensors, whose noise is its own
  /// (SampledDataOptions::second_reading): the identifier regresses on `identifier_reading`, the
  /// filter and the law read `measured`. The loop answers the noise of what the law reads; an
  /// identifier regressing on that same noise finds the answer correlated with its regressors'
  /// errors, which the bias compensation assumes they are not (docs/identification.md).
  double sample(double t, const StateVector& measured, const StateVector& identifier_reading) {
    const double applied = hold_.applied();  // over the period that ends now
    identifier_.update(identifier_reading, applied, period_, informative(identifier_reading));
    adopt_estimates();
    const StateVector& state = filter_ ? filter_->correct(measured) : measured;
    controller_.evaluate(state, theta_hat_, rho_hat_, t, last_);
    hold_.push(t, last_.u);
    // The filter predicts with what the plant will receive over the next period.
    if (filter_) filter_->predict(hold_.applied(), period_, identifier_.estimates());
    return last_.u;
  }

  /// Σ c_i z_i² at the true state x with the estimates held since the last sample.
  double dissipation_rate(double t, const StateVector& x) const {
    return detail::held_dissipation_rate(controller_, x, theta_hat_, rho_hat_, t, scratch_);
  }

  const Controller& controller() const { return controller_; }
  const Identifier& identifier() const { return identifier_; }
  /// The Kalman filter of the law's state, if any.
  const Filter* filter() const { return filter_ ? &*filter_ : nullptr; }
  /// The estimates in use since the last sample, in the law's layout (Θ̂ = [θ̂; b̂_U'], ϱ̂ = 1/b̂_U).
  const ThetaVector& theta_hat() const { return theta_hat_; }
  const RhoVector& rho_hat() const { return rho_hat_; }
  const Output& last_output() const { return last_; }
  double sample_period_s() const { return period_; }

 private:
  bool informative(const StateVector& measured) const {
    if (hold_.applied_at_limit()) return false;
    const auto& sensors = identifier_.options().measured;
    for (int i = 0; i < n; ++i)
      if (sensors[i] && std::abs(measured(i)) >= model_limit_(i)) return false;
    return true;
  }
  void adopt_estimates() {
    const auto estimates = identifier_.estimates();
    theta_hat_ = estimates.extended_theta();
    rho_hat_ = estimates.rho();
  }

  Controller controller_;
  Identifier identifier_;
  std::optional<Filter> filter_;
  double period_;
  StateVector model_limit_;
  CommandHold hold_;  // what the plant receives: the loop's delay and limit
  ThetaVector theta_hat_;
  RhoVector rho_hat_;
  Output last_ = detail::zeroed_output<Output>();
  mutable Output scratch_ = detail::zeroed_output<Output>();
};

}  // namespace backstep::sim
