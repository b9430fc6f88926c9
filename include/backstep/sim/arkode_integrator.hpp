// backstep/sim/arkode_integrator.hpp
//
// ArkodeIntegrator<N, Rhs>: a thin RAII wrapper of SUNDIALS ARKODE (ARKStep) for the
// fixed-size initial value problem y'(t) = f(t, y), y(t0) = y0, y in R^N, integrated by an
// adaptive one-step Runge–Kutta method: explicit (ERK) or diagonally implicit (DIRK, Newton
// iterations on difference-quotient Jacobians, Eigen's fixed-size LU).
//
// Why a one-step method: a sampled-data loop restarts the integrator at every sample, where
// the held input jumps. A multistep method (CVODE's BDF) loses its history there and starts
// again at order 1 from a tiny step; a Runge–Kutta method needs no history, and restart()
// keeps the step size it had reached (ARKStepReset retains the step-size history).
//
// The interface is CvodeIntegrator's (advance_to, restart, set_stop_time, output_time,
// statistics), so a loop can be written once for either:
//  * advance_to(t_out, y) integrates until y(t_out) is available (ARKODE may step past t_out
//    and interpolate unless a stop time forbids it). Output times must strictly increase.
//  * rhs: bool(double t, const V& y, W& ydot), values or Eigen views, as for CvodeIntegrator;
//    false or a non-finite ydot is a recoverable failure (the step is retried smaller); an
//    exception stops ARKODE and is rethrown, unchanged, by advance_to.
//  * Errors: bad options throw std::invalid_argument naming the culprit; every SUNDIALS
//    failure throws ArkodeError (time(), flag()) with ARKODE's message.
//  * Ownership: as CvodeIntegrator (owns its SUNContext; movable, not copyable).
//  * SUNDIALS 6.x and 7.x: from 7.1 the generic ARKode* functions, before it ARKStep*'s (the
//    right-hand-side counter from 7.2).
#pragma once

#include <cmath>
#include <exception>
#include <limits>
#include <memory>
#include <sstream>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "backstep/sim/sundials_support.hpp"

#include <arkode/arkode.h>
#include <arkode/arkode_arkstep.h>
#include <arkode/arkode_ls.h>
#include <nvector/nvector_serial.h>
#include <sunmatrix/sunmatrix_dense.h>

// ARKODE 7.1 moved the step-module functions to ARKode*; ARKStep* remained, deprecated.
#if SUNDIALS_VERSION_MAJOR > 7 || (SUNDIALS_VERSION_MAJOR == 7 && SUNDIALS_VERSION_MINOR >= 1)
#define BACKSTEP_ARKODE(function) ARKode##function
#else
#define BACKSTEP_ARKODE(function) ARKStep##function
#endif

namespace backstep::sim {

/// The Runge–Kutta family of ArkodeIntegrator (docs/sampled-data.md measures both on the EHSS).
enum class ArkodeMethod {
  explicit_runge_kutta,  ///< ERK: no Jacobian, no linear algebra; step bounded by stability
  implicit_runge_kutta,  ///< DIRK: Newton iterations; for stiff problems
};

struct ArkodeOptions : StepControlOptions {
  ArkodeMethod method = ArkodeMethod::explicit_runge_kutta;
  int order = 0;  // 0 = ARKODE's default (4); else 2..5
};

// An ARKODE call failed.
class ArkodeError : public SundialsError {
 public:
  using SundialsError::SundialsError;
};

namespace detail {

// ARKODE's particulars for SolverBase.
struct ArkodeModule {
  using Error = ArkodeError;
  static constexpr const char* kName = "ARKODE";
  static constexpr int kMemoryFailure = ARK_MEM_FAIL;
  static constexpr FlagNamer kFlagName = &BACKSTEP_ARKODE(GetReturnFlagName);
  static void free(void* memory) noexcept { BACKSTEP_ARKODE(Free)(&memory); }
};

[[noreturn]] inline void throw_invalid_arkode_option(const char* name, const char* requirement,
                                                     double value) {
  std::ostringstream out;
  out << "ArkodeOptions::" << name << " must be " << requirement << " (got " << value << ')';
  throw std::invalid_argument(out.str());
}

inline void validate(const ArkodeOptions& options, double t0, int dimension) {
  if (!std::isfinite(t0))
    throw std::invalid_argument("ArkodeIntegrator: t0 must be finite (got " + format_time(t0) + ")");
  if (!is_positive_finite(options.relative_tolerance))
    throw_invalid_arkode_option("relative_tolerance", "positive and finite", options.relative_tolerance);
  if (!is_positive_finite(options.absolute_tolerance))
    throw_invalid_arkode_option("absolute_tolerance", "positive and finite", options.absolute_tolerance);
  if (!options.absolute_tolerances.empty() &&
      options.absolute_tolerances.size() != static_cast<std::size_t>(dimension))
    throw_invalid_arkode_option("absolute_tolerances", "empty or of size N",
                                static_cast<double>(options.absolute_tolerances.size()));
  for (double value : options.absolute_tolerances)
    if (!is_positive_finite(value))
      throw_invalid_arkode_option("absolute_tolerances[i]", "positive and finite", value);
  if (options.order != 0 && (options.order < 2 || options.order > 5))
    throw_invalid_arkode_option("order", "0 (ARKODE's default) or in 2..5", options.order);
  if (options.max_steps_per_output <= 0)
    throw_invalid_arkode_option("max_steps_per_output", "positive",
                                static_cast<double>(options.max_steps_per_output));
  if (!is_nonnegative_finite(options.max_step_size))
    throw_invalid_arkode_option("max_step_size", "finite and >= 0 (0 = no limit)",
                                options.max_step_size);
  if (!is_nonnegative_finite(options.initial_step_size))
    throw_invalid_arkode_option("initial_step_size", "finite and >= 0 (0 = ARKODE's estimate)",
                                options.initial_step_size);
  if (!(options.stop_time > t0))  // also rejects NaN
    throw_invalid_arkode_option("stop_time", "greater than t0 (+inf = none)", options.stop_time);
}

}  // namespace detail

template <int N, class Rhs>
class ArkodeIntegrator {
  static_assert(N > 0, "ArkodeIntegrator needs a fixed, positive dimension N");

 public:
  using Vector = Eigen::Matrix<double, N, 1>;
  using ConstVectorView = Eigen::Map<const Vector>;
  using VectorView = Eigen::Map<Vector>;

  ArkodeIntegrator(Rhs rhs, double t0, const Vector& y0,
                   const ArkodeOptions& options = ArkodeOptions{})
      : output_time_(t0), options_(options) {
    detail::validate(options, t0, N);
    if (!y0.allFinite()) throw std::invalid_argument("ArkodeIntegrator: y0 must be finite");
    solver_ = std::make_unique<Solver>(std::move(rhs), t0, y0, options);
  }

  ArkodeIntegrator(const ArkodeIntegrator&) = delete;
  ArkodeIntegrator& operator=(const ArkodeIntegrator&) = delete;
  ArkodeIntegrator(ArkodeIntegrator&&) noexcept = default;  // the Solver ARKODE points at stays put
  ArkodeIntegrator& operator=(ArkodeIntegrator&&) noexcept = default;

  // Integrates to t_out (> output_time(), <= stop_time) and stores y(t_out) in y_out. Throws
  // ArkodeError if ARKODE fails (y_out unchanged), or rethrows what the rhs threw.
  void advance_to(double t_out, Vector& y_out) {
    detail::advance_to(checked_solver(), "ArkodeIntegrator::advance_to", t_out, output_time_,
                       options_, y_out);
  }

  double output_time() const noexcept { return output_time_; }

  // Begins a new problem at (t0, y0) with the same right-hand side and options, keeping the
  // step size reached (ARKStepReset). The stop time is kept if still ahead of t0, else cleared.
  void restart(double t0, const Vector& y0) {
    Solver& solver = checked_solver();
    detail::check_restart("ArkodeIntegrator::restart", t0, y0.allFinite());
    ++restarts_;
    detail::restart(solver, t0, y0, output_time_, options_.stop_time);
  }

  // ARKODE will not step past t_stop (> the last output time).
  void set_stop_time(double t_stop) {
    detail::set_stop_time(checked_solver(), "ArkodeIntegrator::set_stop_time", t_stop, output_time_,
                          options_.stop_time);
  }

  // ARKODE keeps its counters over resets: these are the whole run's.
  IntegratorStatistics statistics() const {
    Solver& solver = checked_solver();
    void* const arkode = solver.memory.get();
    IntegratorStatistics stats;
    long explicit_evaluations = 0, implicit_evaluations = 0;
#if SUNDIALS_VERSION_MAJOR > 7 || (SUNDIALS_VERSION_MAJOR == 7 && SUNDIALS_VERSION_MINOR >= 2)
    // The counter moved to ARKode* a release later than the others (partition 0: explicit).
    solver.check(ARKodeGetNumRhsEvals(arkode, 0, &explicit_evaluations), "ARKodeGetNumRhsEvals");
    solver.check(ARKodeGetNumRhsEvals(arkode, 1, &implicit_evaluations), "ARKodeGetNumRhsEvals");
#else
    solver.check(ARKStepGetNumRhsEvals(arkode, &explicit_evaluations, &implicit_evaluations),
                 "ARKStepGetNumRhsEvals");
#endif
    stats.rhs_evaluations = explicit_evaluations + implicit_evaluations;
    solver.check(BACKSTEP_ARKODE(GetNumSteps)(arkode, &stats.steps), "ARKStepGetNumSteps");
    solver.check(BACKSTEP_ARKODE(GetNumErrTestFails)(arkode, &stats.error_test_failures),
                 "ARKStepGetNumErrTestFails");
    if (options_.method == ArkodeMethod::implicit_runge_kutta) {
      solver.check(BACKSTEP_ARKODE(GetNumLinRhsEvals)(arkode, &stats.rhs_evaluations_for_jacobian),
                   "ARKStepGetNumLinRhsEvals");
      solver.check(BACKSTEP_ARKODE(GetNumJacEvals)(arkode, &stats.jacobian_evaluations),
                   "ARKStepGetNumJacEvals");
      solver.check(BACKSTEP_ARKODE(GetNumLinSolvSetups)(arkode, &stats.linear_solver_setups),
                   "ARKStepGetNumLinSolvSetups");
      solver.check(BACKSTEP_ARKODE(GetNumNonlinSolvIters)(arkode, &stats.nonlinear_iterations),
                   "ARKStepGetNumNonlinSolvIters");
      solver.check(BACKSTEP_ARKODE(GetNumNonlinSolvConvFails)(
                       arkode, &stats.nonlinear_convergence_failures),
                   "ARKStepGetNumNonlinSolvConvFails");
    }
    solver.check(BACKSTEP_ARKODE(GetLastStep)(arkode, &stats.last_step_size), "ARKStepGetLastStep");
    solver.check(BACKSTEP_ARKODE(GetCurrentTime)(arkode, &stats.current_time),
                 "ARKStepGetCurrentTime");
    stats.last_order = options_.order == 0 ? 4 : options_.order;
    stats.restarts = restarts_;
    return stats;
  }

 private:
  static constexpr bool kRhsTakesViews =
      std::is_invocable_r_v<bool, Rhs&, double, const ConstVectorView&, VectorView&>;
  static_assert(kRhsTakesViews ||
                    std::is_invocable_r_v<bool, Rhs&, double, const Vector&, Vector&>,
                "rhs must be callable as bool(double t, const Vector& y, Vector& ydot)");

  // Everything ARKODE points into; heap-allocated once so that its address (ARKODE's
  // user_data) survives moves of the integrator.
  struct Solver : detail::SolverBase<detail::ArkodeModule> {
    Solver(Rhs&& rhs_in, double t0, const Vector& y0, const ArkodeOptions& options)
        : SolverBase(t0), rhs(std::move(rhs_in)) {
      const bool is_implicit = options.method == ArkodeMethod::implicit_runge_kutta;
      adopt_context(detail::create_context());
      y = new_vector(N, y0.data());
      ARKRhsFn explicit_part = is_implicit ? nullptr : &detail::rhs_trampoline<Vector, Solver>;
      ARKRhsFn implicit_part = is_implicit ? &detail::rhs_trampoline<Vector, Solver> : nullptr;
      memory.reset(created(ARKStepCreate(explicit_part, implicit_part, t0, y.get(), context.get()),
                           "ARKStepCreate"));
      void* const arkode = memory.get();
#if SUNDIALS_VERSION_MAJOR < 7
      check(ARKStepSetErrHandlerFn(arkode, &keep_sundials_message, handler_data()),
            "ARKStepSetErrHandlerFn");
#endif
      check(BACKSTEP_ARKODE(SetUserData)(arkode, this), "ARKStepSetUserData");
      if (options.absolute_tolerances.empty()) {
        check(BACKSTEP_ARKODE(SStolerances)(arkode, options.relative_tolerance,
                                            options.absolute_tolerance),
              "ARKStepSStolerances");
      } else {
        const detail::VectorHandle tolerances = new_vector(N, options.absolute_tolerances.data());
        check(BACKSTEP_ARKODE(SVtolerances)(arkode, options.relative_tolerance, tolerances.get()),
              "ARKStepSVtolerances");
      }
      if (is_implicit) {
        matrix.reset(created(SUNDenseMatrix(N, N, context.get()), "SUNDenseMatrix"));
        linear_solver.reset(
            created(detail::FixedSizeLu<N>::create(context.get()), "SUNLinSolNewEmpty"));
        check(BACKSTEP_ARKODE(SetLinearSolver)(arkode, linear_solver.get(), matrix.get()),
              "ARKStepSetLinearSolver");
        // The stages' Newton iterations start from the interpolant of the last step: from the
        // trivial predictor (the default), a step cut short to end at the stop time is off by
        // 1e4 tolerances under SUNDIALS 6.4 (test_arkode_integrator).
        check(BACKSTEP_ARKODE(SetPredictorMethod)(arkode, 1), "ARKStepSetPredictorMethod");
      }
      if (options.order != 0)
        check(BACKSTEP_ARKODE(SetOrder)(arkode, options.order), "ARKStepSetOrder");
      check(BACKSTEP_ARKODE(SetMaxNumSteps)(arkode, options.max_steps_per_output),
            "ARKStepSetMaxNumSteps");
      // ARKODE reads 0 as "no limit" and "estimate it", like ArkodeOptions.
      check(BACKSTEP_ARKODE(SetMaxStep)(arkode, options.max_step_size), "ARKStepSetMaxStep");
      check(BACKSTEP_ARKODE(SetInitStep)(arkode, options.initial_step_size), "ARKStepSetInitStep");
      if (std::isfinite(options.stop_time)) apply_stop_time(options.stop_time);
    }

    // The module-specific steps of detail::advance_to, restart and set_stop_time.
    int evolve(double t_out, sunrealtype* t_reached) {
      return BACKSTEP_ARKODE(Evolve)(memory.get(), t_out, y.get(), t_reached, ARK_NORMAL);
    }
    void reinitialize(double t0) {  // keeps the step size reached
      check(BACKSTEP_ARKODE(Reset)(memory.get(), t0, y.get()), "ARKStepReset");
    }
    void apply_stop_time(double t_stop) {
      check(BACKSTEP_ARKODE(SetStopTime)(memory.get(), t_stop), "ARKStepSetStopTime");
    }

    ArkodeError integration_error(int flag, double t_reached, double /*t_out*/,
                                  const ArkodeOptions& options) const {
      std::ostringstream out;
      out << "ARKODE failed at t = " << detail::format_time(t_reached) << " s ("
          << detail::flag_name(&BACKSTEP_ARKODE(GetReturnFlagName), flag) << ", flag " << flag
          << ')';
      if (flag == ARK_TOO_MUCH_WORK)
        out << ": more than " << options.max_steps_per_output << " steps before the next output";
      append_failure_causes(out);
      return ArkodeError(out.str(), t_reached, flag);
    }

    Rhs rhs;
  };

  Solver& checked_solver() const { return detail::checked(solver_, "ArkodeIntegrator"); }

  std::unique_ptr<Solver> solver_;
  double output_time_;
  ArkodeOptions options_;
  long restarts_ = 0;
};

// auto integrator = make_arkode_integrator<2>(rhs, t0, y0, options);
template <int N, class Rhs>
ArkodeIntegrator<N, std::decay_t<Rhs>> make_arkode_integrator(
    Rhs&& rhs, double t0, const Eigen::Matrix<double, N, 1>& y0,
    const ArkodeOptions& options = ArkodeOptions{}) {
  return {std::forward<Rhs>(rhs), t0, y0, options};
}

}  // namespace backstep::sim

#undef BACKSTEP_ARKODE
