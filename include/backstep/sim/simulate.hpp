// Integrates a ClosedLoop with CVODE on a fixed output grid t_k = k·h (the last point is the
// final time), handing every grid point to a sink. Failures of any kind end the run with a
// message that names the simulated time; the rows already handed out stay valid.
#pragma once

#include <cmath>
#include <exception>
#include <sstream>
#include <stdexcept>
#include <string>

#include "backstep/argument_checks.hpp"
#include "backstep/sim/cvode_integrator.hpp"

namespace backstep::sim {

struct SimulationOptions {
  double duration_s = 1.0;
  double output_step_s = 1e-3;
  CvodeOptions cvode;

  /// Throws std::invalid_argument naming the offending option.
  void validate() const {
    checks::require_positive(duration_s, "duration");
    checks::require_positive(output_step_s, "output step");
    checks::require(output_step_s <= duration_s, "output step must not exceed the duration");
    checks::require(interval_count() <= kMaxIntervals, "duration / output step must not exceed 1e15 output intervals");
  }
  /// The largest output grid: its count fits a long with room to spare and k·h stays exact to
  /// the last bit of k.
  static constexpr double kMaxIntervals = 1e15;
  /// Number of output intervals as a double: never overflows (+inf for a subnormal step).
  double interval_count() const { return std::ceil(duration_s / output_step_s - 1e-9); }
  /// Number of output intervals; the grid is t_k = k·h for k < K and t_K = duration. Throws
  /// std::invalid_argument beyond kMaxIntervals rather than overflowing the integer.
  long intervals() const {
    const double count = interval_count();
    if (!(count <= kMaxIntervals))
      throw std::invalid_argument("duration / output step must not exceed 1e15 output intervals");
    return static_cast<long>(count);
  }
  double output_time(long k) const {
    return k >= intervals() ? duration_s : static_cast<double>(k) * output_step_s;
  }
};

struct SimulationOutcome {
  bool completed = false;
  double last_output_time = 0.0;  // time of the last row handed to the sink
  std::string failure;            // empty when completed
  CvodeStatistics statistics{};
};

/// sink(double t, const Vector& y) is called at t = 0 and every output time; it may throw to
/// stop the run (e.g. a non-finite row), which is reported like a solver failure.
template <class Loop, class Sink>
SimulationOutcome simulate(const Loop& loop, const typename Loop::Vector& y0,
                           const SimulationOptions& options, Sink&& sink) {
  options.validate();
  SimulationOutcome outcome;
  auto rhs = [&loop](double t, const auto& y, auto& ydot) { return loop.rhs(t, y, ydot); };
  using Vector = typename Loop::Vector;
  constexpr int N = Loop::kStates;
  auto integrator = make_cvode_integrator<N>(rhs, 0.0, y0, options.cvode);
  double t = 0.0;
  try {
    sink(0.0, y0);
    Vector y = y0;
    const long intervals = options.intervals();
    for (long k = 1; k <= intervals; ++k) {
      t = options.output_time(k);
      integrator.advance_to(t, y);
      if (!y.allFinite()) {
        std::ostringstream message;
        message << "the state became non-finite at t = " << t << " s";
        throw std::runtime_error(message.str());
      }
      sink(t, y);
      outcome.last_output_time = t;
    }
    outcome.completed = true;
  } catch (const std::exception& error) {
    std::ostringstream message;
    message << error.what();
    if (!loop.last_domain_error().empty())
      message << " (last model-domain violation: " << loop.last_domain_error() << ")";
    outcome.failure = message.str();
  }
  outcome.statistics = integrator.statistics();
  return outcome;
}

}  // namespace backstep::sim
