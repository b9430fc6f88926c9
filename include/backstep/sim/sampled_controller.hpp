// A tuning-function controller as it runs on a DSP: evaluated once per sample on the measured
// state, its estimates Θ̂, ϱ̂ controller states advanced between samples by forward Euler with
// the rates computed at the sample (the only causal one-step rule: the rates at t_{k+1} are
// not known at t_k; explicit multistep rules have smaller stability regions than Euler's).
// When the controller's gains carry estimate bounds, each update is clamped into them.
#pragma once

#include <cmath>
#include <sstream>
#include <stdexcept>
#include <type_traits>
#include <utility>

#include <Eigen/Core>

#include "backstep/controller_types.hpp"
#include "backstep/strict_feedback.hpp"

namespace backstep::sim {

namespace detail {
template <class Controller, class = void>
struct has_estimate_bounds : std::false_type {};
template <class Controller>
struct has_estimate_bounds<
    Controller, std::void_t<decltype(std::declval<const Controller&>().gains().bounds.clamp(
                    std::declval<typename Controller::ThetaVector&>(),
                    std::declval<typename Controller::RhoVector&>()))>> : std::true_type {};
/// An Output with every member zeroed (Eigen members are not zeroed by {}).
template <class Output>
Output zeroed_output() {
  Output out{};
  out.theta_hat_dot.setZero();
  out.rho_hat_dot.setZero();
  out.z.setZero();
  return out;
}

/// Σ c_i z_i² of `controller` at (x, Θ̂, ϱ̂, t), evaluated into `scratch`: the rate of
/// Q = ∫ Σ c_i z_i² dt of a sampled controller with its estimates held.
template <class Controller>
double held_dissipation_rate(const Controller& controller, const typename Controller::StateVector& x,
                             const typename Controller::ThetaVector& theta_hat,
                             const typename Controller::RhoVector& rho_hat, double t,
                             typename Controller::Output& scratch) {
  controller.evaluate(x, theta_hat, rho_hat, t, scratch);
  return (controller.gains().c.array() * scratch.z.array().square()).sum();
}
}  // namespace detail

/// `Controller`: the interface of TuningFunctionController (evaluate, gains, Output, n, q, r).
template <class Controller>
class SampledTuningController {
 public:
  BACKSTEP_CONTROLLER_TYPES(Controller);
  using Output = typename Controller::Output;

  /// Throws std::invalid_argument for a period that is not positive and finite or initial
  /// estimates that are not finite.
  SampledTuningController(Controller controller, const ThetaVector& theta_hat0,
                          const RhoVector& rho_hat0, double sample_period_s)
      : controller_(std::move(controller)),
        theta_hat_(theta_hat0),
        rho_hat_(rho_hat0),
        period_(sample_period_s) {
    if (!(period_ > 0.0) || !std::isfinite(period_))
      throw std::invalid_argument("SampledTuningController: the sample period must be positive and finite");
    if (!theta_hat_.allFinite() || !rho_hat_.allFinite())
      throw std::invalid_argument("SampledTuningController: initial estimates must be finite");
    clamp_to_bounds();
  }

  /// The sample at t_k on the measured state: first the Euler step of the estimates from the
  /// previous sample's rates, then u, the new rates and z with those estimates. Returns u.
  double sample(double t, const StateVector& measured) {
    if (sampled_) {
      theta_hat_ += period_ * last_.theta_hat_dot;
      rho_hat_ += period_ * last_.rho_hat_dot;
      clamp_to_bounds();
      check_estimate_signs(t);
    }
    controller_.evaluate(measured, theta_hat_, rho_hat_, t, last_);
    sampled_ = true;
    if (!std::isfinite(last_.u) || !last_.theta_hat_dot.allFinite() || !last_.rho_hat_dot.allFinite()) {
      std::ostringstream message;
      message << "the controller returned a non-finite "
              << (std::isfinite(last_.u) ? "estimate rate" : "command") << " at t = " << t << " s";
      throw std::runtime_error(message.str());
    }
    return last_.u;
  }

  /// Σ c_i z_i² at the true state x with the estimates held since the last sample: the rate of
  /// Q = ∫ Σ c_i z_i² dt.
  double dissipation_rate(double t, const StateVector& x) const {
    return detail::held_dissipation_rate(controller_, x, theta_hat_, rho_hat_, t, scratch_);
  }

  const Controller& controller() const { return controller_; }
  /// The estimates in use since the last sample.
  const ThetaVector& theta_hat() const { return theta_hat_; }
  const RhoVector& rho_hat() const { return rho_hat_; }
  /// What the last sample computed (on the measured state).
  const Output& last_output() const { return last_; }
  double sample_period_s() const { return period_; }

 private:
  // An Euler step that carries an estimate of 1/b_k across 0 (or onto it) leaves the law's
  // domain: the adaptation has diverged at this sample period. Said so before the law is
  // evaluated there.
  void check_estimate_signs(double t) const {
    using Plant = typename Controller::PlantDescription;
    const int i = first_step_without_its_sign<Plant>(rho_hat_);
    if (i < 0) return;
    std::ostringstream message;
    message << "diverged: the estimate of 1/b_" << i + 1 << " crossed 0 ("
            << rho_hat_(StrictFeedbackStructure<Plant>::kRhoIndex[i]) << ") at t = " << t
            << " s: the adaptation is unstable at this sample period (sample faster, or bound the estimates)";
    throw std::runtime_error(message.str());
  }

  void clamp_to_bounds() {
    if constexpr (detail::has_estimate_bounds<Controller>::value)
      controller_.gains().bounds.clamp(theta_hat_, rho_hat_);
  }

  Controller controller_;
  ThetaVector theta_hat_;
  RhoVector rho_hat_;
  double period_;
  bool sampled_ = false;
  Output last_ = detail::zeroed_output<Output>();
  mutable Output scratch_ = detail::zeroed_output<Output>();
};

}  // namespace backstep::sim
