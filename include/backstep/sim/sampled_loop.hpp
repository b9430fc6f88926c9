// A plant under a sampled-data controller: at t_k = k·h the controller reads a measurement of
// the state and computes a command, which a zero-order hold applies from t_{k+d} (d samples of
// computation delay) to the next change, limited to ±command_limit. Between samples a one-step
// Runge–Kutta method (ARKODE) integrates the plant with the held command, restarted at every
// sample, where the right-hand side jumps (PiecewiseIntegrator); CVODE's BDF is the
// alternative, which a restart sends back to order 1 and a tiny first step.
// Q = ∫ Σ c_i z_i² dt, from the true state, is summed by the trapezoidal rule over each sample
// interval (the integrand jumps with the estimates at the samples) when the controller can say
// its rate: two controller evaluations per sample instead of one per right-hand-side call.
//
// A trace row at a sample time shows the state after that sample: the new measurement, command
// and estimates (the hold is right-continuous).
#pragma once

#include <algorithm>
#include <cmath>
#include <exception>
#include <limits>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <utility>
#include <variant>
#include <vector>

#include <Eigen/Core>

#include "backstep/argument_checks.hpp"
#include "backstep/sim/arkode_integrator.hpp"
#include "backstep/sim/command_hold.hpp"
#include "backstep/sim/cvode_integrator.hpp"
#include "backstep/sim/measurement_model.hpp"
#include "backstep/sim/simulate.hpp"

namespace backstep::sim {

/// What integrates the plant between two samples.
enum class PieceIntegrator {
  arkode,  ///< ARKODE's one-step Runge–Kutta method (SampledDataOptions::arkode_method)
  cvode,   ///< CVODE's BDF, as continuous runs use it
};

struct SampledDataOptions {
  double sample_period_s = 0.0;  ///< h > 0
  int delay_samples = 0;         ///< d >= 0: u computed at t_k is applied from t_{k+d}
  /// |applied command| ≤ this (the actuator's range, in the controller's units); +inf = none.
  double command_limit = std::numeric_limits<double>::infinity();
  double initial_command = 0.0;  ///< applied before the first computed command arrives (d > 0)
  PieceIntegrator integrator = PieceIntegrator::arkode;
  /// The Runge–Kutta method when `integrator` is ARKODE; tolerances and step limits are
  /// SimulationOptions::cvode's either way. Explicit of order 5 is the fastest on the EHSS at
  /// 1–100 kHz, implicit and lower orders slower (docs/sampled-data.md).
  ArkodeMethod arkode_method = ArkodeMethod::explicit_runge_kutta;
  int arkode_order = 5;  ///< 2..5, or 0 for ARKODE's default (4)
  /// The states' names in messages ("the load pressure P_L"), one per state; empty: x1..xn.
  std::vector<std::string> state_names;
  /// Read the sensors twice per sample, the second time with noise of its own
  /// (MeasurementModel::second_conversion), and hand the controller both readings:
  /// sample(t, reading, second_reading). A controller that learns from its readings can then
  /// learn from noise its own commands have not answered (SampledModularController's
  /// identifier). The loop refuses a controller without that overload.
  bool second_reading = false;

  /// Throws std::invalid_argument naming the offending option.
  void validate() const {
    checks::require_positive(sample_period_s, "sample period");
    checks::require(delay_samples >= 0, "delay (samples) must be >= 0");
    checks::require(command_limit > 0.0, "command limit must be positive");
    checks::require(std::isfinite(initial_command) && std::abs(initial_command) <= command_limit,
                    "initial command must be finite and within the command limit");
    checks::require(arkode_order == 0 || (arkode_order >= 2 && arkode_order <= 5),
                    "ARKODE order must be 0 (ARKODE's default) or in 2..5");
  }
};

/// The ARKODE options of a sampled loop's pieces: the method and order of `options`, the
/// tolerances and step limits of `cvode` (SimulationOptions::cvode).
inline ArkodeOptions piece_arkode_options(const SampledDataOptions& options, const CvodeOptions& cvode) {
  ArkodeOptions arkode;
  static_cast<StepControlOptions&>(arkode) = cvode;
  arkode.stop_time = std::numeric_limits<double>::infinity();
  arkode.method = options.arkode_method;
  arkode.order = options.arkode_order;
  return arkode;
}

/// The plant between the samples of a sampled loop, integrated piece by piece by the method
/// `options.integrator` names, with the tolerances and step limits of `cvode`: piece k runs from
/// t_k = k h to t_{k+1} under the command held from t_k. The integrator is created at t = 0 and
/// restarted at every later sample, where the held command makes the right-hand side jump.
/// Both SampledDataLoop and a plant stepped alone (a co-simulation unit) integrate through it,
/// so that they take the same steps.
template <int N, class Field>
class PiecewiseIntegrator {
 public:
  using Vector = Eigen::Matrix<double, N, 1>;

  PiecewiseIntegrator(Field field, const Vector& x0, const SampledDataOptions& options, const CvodeOptions& cvode)
      : period_(options.sample_period_s), integrator_(make_integrator(std::move(field), x0, options, cvode)) {}

  /// Piece k begins, its command held: restarts from x at t_k (k > 0) and stops at t_{k+1}.
  void begin_piece(long k, const Vector& x) {
    std::visit(
        [&](auto& integrator) {
          if (k > 0) integrator.restart(sample_time(k), x);
          integrator.set_stop_time(sample_time(k + 1));
        },
        integrator_);
  }
  /// Integrates to t (within the current piece) into x.
  void advance_to(double t, Vector& x) {
    std::visit([&](auto& integrator) { integrator.advance_to(t, x); }, integrator_);
  }
  IntegratorStatistics statistics() const {
    return std::visit([](const auto& integrator) { return integrator.statistics(); }, integrator_);
  }
  double sample_time(long k) const { return static_cast<double>(k) * period_; }

 private:
  using Cvode = CvodeIntegrator<N, Field>;
  using Arkode = ArkodeIntegrator<N, Field>;
  using Integrator = std::variant<Cvode, Arkode>;

  // Built in place (neither integrator moves: SUNDIALS holds a pointer to it).
  static Integrator make_integrator(Field field, const Vector& x0, const SampledDataOptions& options,
                                    const CvodeOptions& cvode) {
    if (options.integrator == PieceIntegrator::cvode) {
      CvodeOptions pieces = cvode;
      pieces.stop_time = options.sample_period_s;
      return Integrator(std::in_place_type<Cvode>, std::move(field), 0.0, x0, pieces);
    }
    ArkodeOptions pieces = piece_arkode_options(options, cvode);
    pieces.stop_time = options.sample_period_s;
    return Integrator(std::in_place_type<Arkode>, std::move(field), 0.0, x0, pieces);
  }

  double period_;
  Integrator integrator_;
};

namespace detail {
template <class Controller, class StateVector, class = void>
struct takes_second_reading : std::false_type {};
template <class Controller, class StateVector>
struct takes_second_reading<Controller, StateVector,
                            std::void_t<decltype(std::declval<Controller&>().sample(
                                0.0, std::declval<const StateVector&>(), std::declval<const StateVector&>()))>>
    : std::true_type {};
template <class Controller, class StateVector, class = void>
struct has_dissipation_rate : std::false_type {};
template <class Controller, class StateVector>
struct has_dissipation_rate<Controller, StateVector,
                            std::void_t<decltype(std::declval<const Controller&>().dissipation_rate(
                                0.0, std::declval<const StateVector&>()))>> : std::true_type {};
}  // namespace detail

/// `DiscreteController`: `double sample(double t, const StateVector& measured)` (called once per
/// sample, in order; may keep state, e.g. SampledTuningController's estimates), and optionally
/// `double dissipation_rate(double t, const StateVector& x) const` (the integrand of Q) and
/// `double sample(double t, const StateVector& measured, const StateVector& second_reading)`
/// (called instead when SampledDataOptions::second_reading is set).
/// `PlantField`: callable ẋ = f(x, u) in the controller's coordinates.
template <class DiscreteController, class PlantField, int N>
class SampledDataLoop {
 public:
  static constexpr int n = N;
  static constexpr int kStates = n;
  using StateVector = Eigen::Matrix<double, n, 1>;
  using Vector = Eigen::Matrix<double, kStates, 1>;

  /// What a sink sees at an output time.
  struct Snapshot {
    double t = 0.0;
    StateVector x = StateVector::Zero();         ///< true state
    double dissipation_integral = 0.0;   ///< Q
    double applied_command = 0.0;        ///< held, delayed, limited
    double computed_command = 0.0;       ///< what the last sample computed
    StateVector measured = StateVector::Zero();  ///< what the last sample read
    /// Its second reading (SampledDataOptions::second_reading); NaN without one.
    StateVector second_measured = StateVector::Constant(std::numeric_limits<double>::quiet_NaN());
  };

  /// `state_limit`: the run fails when |x_i| exceeds limit_i at a sample (a diverging loop is
  /// stopped with that reason rather than left to the integrator); +inf = no limit.
  SampledDataLoop(DiscreteController controller, PlantField plant_field,
                  MeasurementModel<n> measurement, const SampledDataOptions& options,
                  const StateVector& state_limit =
                      StateVector::Constant(std::numeric_limits<double>::infinity()))
      : controller_(std::move(controller)),
        plant_field_(std::move(plant_field)),
        measurement_(std::move(measurement)),
        options_(options),
        state_limit_(state_limit) {
    options_.validate();
    if (!(state_limit_.array() > 0.0).all())
      throw std::invalid_argument("SampledDataLoop: state limits must be positive");
    if (options_.second_reading) {
      if (!kTakesSecondReading)
        throw std::invalid_argument(
            "SampledDataLoop: second_reading is set, but the controller has no sample(t, reading, second_reading)");
      second_measurement_.emplace(measurement_.second_conversion());
    }
    checks::require_all_or_no_names(options_.state_names, n, "SampledDataLoop: state_names");
  }

  /// Runs from x0 at t = 0 over the output grid of `simulation` (its integrator settings apply
  /// to the plant's pieces); sink(const Snapshot&, const DiscreteController&) at t = 0 and every
  /// output time, before_sample() before every sample; either may throw to stop the run (a stop
  /// request, checked per sample), which is reported like any failure.
  template <class Sink, class BeforeSample>
  SimulationOutcome run(const StateVector& x0, const SimulationOptions& simulation, Sink&& sink,
                        BeforeSample&& before_sample) {
    simulation.validate();
    CommandHold hold(options_.delay_samples, options_.command_limit, options_.initial_command);
    auto rhs = [this, &hold](double /*t*/, const auto& y, auto& ydot) {
      ydot = plant_field_(StateVector(y), hold.applied());
      return true;
    };
    PiecewiseIntegrator<kStates, decltype(rhs)> integrator(rhs, x0, options_, simulation.cvode);
    return run_with(integrator, hold, x0, simulation, sink, before_sample);
  }

  template <class Sink>
  SimulationOutcome run(const StateVector& x0, const SimulationOptions& simulation, Sink&& sink) {
    return run(x0, simulation, std::forward<Sink>(sink), [] {});
  }

  const DiscreteController& controller() const { return controller_; }
  const SampledDataOptions& options() const { return options_; }

 private:
  // The loop proper; `integrator` (a PiecewiseIntegrator) integrates the plant under the
  // command `hold` applies.
  template <class Integrator, class Sink, class BeforeSample>
  SimulationOutcome run_with(Integrator& integrator, CommandHold& hold, const StateVector& x0,
                             const SimulationOptions& simulation, Sink& sink,
                             BeforeSample& before_sample) {
    SimulationOutcome outcome;
    Vector y = x0;
    // Q up to the last sample, and its integrand just after that sample.
    double dissipation_at_sample = 0.0, rate_after_sample = 0.0, t_last_sample = 0.0;
    auto dissipation_until = [&](double t_now) {
      if (!(t_now > t_last_sample)) return dissipation_at_sample;
      return dissipation_at_sample +
             0.5 * (t_now - t_last_sample) * (rate_after_sample + dissipation_rate(t_now, y));
    };
    Snapshot snapshot;
    const long outputs = simulation.intervals();
    long next_sample = 0;
    long next_output = 0;
    double t = 0.0;
    // Coincidence of an output time with a sample time, relative to the period.
    const double tolerance = 1e-9 * options_.sample_period_s;
    auto emit = [&](double t_out) {
      snapshot.t = t_out;
      snapshot.x = y;
      snapshot.dissipation_integral = dissipation_until(t_out);
      snapshot.applied_command = hold.applied();
      sink(static_cast<const Snapshot&>(snapshot), static_cast<const DiscreteController&>(controller_));
      outcome.last_output_time = t_out;
    };
    auto advance = [&](double t_to) {
      if (t_to > t) {
        integrator.advance_to(t_to, y);
        t = t_to;
        if (!y.allFinite()) {
          std::ostringstream message;
          message << "the state became non-finite at t = " << t << " s";
          throw std::runtime_error(message.str());
        }
      }
    };
    try {
      while (next_output <= outputs) {
        const double t_sample = integrator.sample_time(next_sample);
        const double t_output = simulation.output_time(next_output);
        if (t_sample <= t_output + tolerance) {
          before_sample();
          advance(t_sample);
          dissipation_at_sample = dissipation_until(t_sample);  // with the old estimates
          take_sample(t_sample, y, hold, snapshot);
          t_last_sample = t_sample;
          rate_after_sample = dissipation_rate(t_sample, y);
          integrator.begin_piece(next_sample, y);
          ++next_sample;
          if (std::abs(t_sample - t_output) <= tolerance) {
            emit(t_output);
            ++next_output;
          }
        } else {
          advance(t_output);
          emit(t_output);
          ++next_output;
        }
      }
      outcome.completed = true;
    } catch (const std::exception& error) {
      outcome.failure = error.what();
    }
    outcome.statistics = integrator.statistics();
    return outcome;
  }

  double dissipation_rate(double t, const StateVector& x) const {
    if constexpr (detail::has_dissipation_rate<DiscreteController, StateVector>::value) {
      return controller_.dissipation_rate(t, x);
    } else {
      (void)t;
      (void)x;
      return 0.0;
    }
  }

  void take_sample(double t, const StateVector& x, CommandHold& hold, Snapshot& snapshot) {
    for (int i = 0; i < n; ++i) {
      if (std::abs(x(i)) > state_limit_(i)) {
        std::ostringstream message;
        message << "diverged: " << checks::state_label(options_.state_names, i, "x") << " reached " << x(i)
                << ", beyond its limit ±" << state_limit_(i) << ", at t = " << t << " s";
        throw std::runtime_error(message.str());
      }
    }
    snapshot.measured = measurement_.measure(x);
    double computed;
    if constexpr (kTakesSecondReading) {
      if (second_measurement_) {
        snapshot.second_measured = second_measurement_->measure(x);
        computed = controller_.sample(t, snapshot.measured, snapshot.second_measured);
      } else {
        computed = controller_.sample(t, snapshot.measured);
      }
    } else {
      computed = controller_.sample(t, snapshot.measured);
    }
    hold.push(t, computed);
    snapshot.computed_command = computed;
  }

  static constexpr bool kTakesSecondReading = detail::takes_second_reading<DiscreteController, StateVector>::value;

  DiscreteController controller_;
  PlantField plant_field_;
  MeasurementModel<n> measurement_;
  std::optional<MeasurementModel<n>> second_measurement_;  // when options_.second_reading
  SampledDataOptions options_;
  StateVector state_limit_;
};

/// Deduces the loop's type: make_sampled_loop(controller, plant_field, measurement, options).
template <class DiscreteController, class PlantField, int N>
SampledDataLoop<DiscreteController, PlantField, N> make_sampled_loop(
    DiscreteController controller, PlantField plant_field, MeasurementModel<N> measurement,
    const SampledDataOptions& options,
    const Eigen::Matrix<double, N, 1>& state_limit =
        Eigen::Matrix<double, N, 1>::Constant(std::numeric_limits<double>::infinity())) {
  return {std::move(controller), std::move(plant_field), std::move(measurement), options,
          state_limit};
}

}  // namespace backstep::sim
