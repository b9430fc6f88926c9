// A sampled tuning-function controller that acts on a filtered state: at each sample the
// Kalman filter corrects its estimate with the measurement, the controller computes u from the
// estimate, and the filter predicts the next sample with u and the controller's current
// parameter estimates as its model.
#pragma once

#include <utility>

#include "backstep/controller_types.hpp"
#include "backstep/sim/kalman_filter.hpp"
#include "backstep/sim/sampled_controller.hpp"
#include "backstep/strict_feedback.hpp"

namespace backstep::sim {

/// `Controller`: the interface of TuningFunctionController; its Plant is the filter's model.
template <class Controller>
class ObservedSampledController {
 public:
  using Sampled = SampledTuningController<Controller>;  // what it feeds the filtered state
  using Plant = typename Controller::PlantDescription;
  using Filter = StrictFeedbackKalmanFilter<Plant>;
  BACKSTEP_CONTROLLER_TYPES(Controller);

  ObservedSampledController(Sampled controller, Filter filter)
      : controller_(std::move(controller)), filter_(std::move(filter)) {}

  double sample(double t, const StateVector& measured) {
    const StateVector& estimate = filter_.correct(measured);
    const double u = controller_.sample(t, estimate);
    filter_.predict(u, controller_.sample_period_s(),
                    StrictFeedbackParameters<Plant>::from_estimates(controller_.theta_hat(), controller_.rho_hat()));
    return u;
  }
  /// Q's integrand at the true state (as SampledTuningController).
  double dissipation_rate(double t, const StateVector& x) const { return controller_.dissipation_rate(t, x); }

  const Sampled& controller() const { return controller_; }
  const Filter& filter() const { return filter_; }
  const ThetaVector& theta_hat() const { return controller_.theta_hat(); }
  const RhoVector& rho_hat() const { return controller_.rho_hat(); }

 private:
  Sampled controller_;
  Filter filter_;
};

}  // namespace backstep::sim
