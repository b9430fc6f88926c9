// backstep/sim/cvode_integrator.hpp
//
// CvodeIntegrator<N, Rhs, Jacobian>: a thin RAII wrapper of SUNDIALS CVODE for
// the fixed-size initial value problem
//
//     y'(t) = f(t, y),   y(t0) = y0,   y in R^N  (N fixed at compile time),
//
// integrated forward in time by variable-order (1..max_order), variable-step
// BDF with Newton iteration and a dense direct linear solver.
//
// Contract
//  * advance_to(t_out, y) integrates until y(t_out) is available and returns it
//    by CVODE's own interpolation (CVode(..., CV_NORMAL)). CVODE may step past
//    t_out internally; set CvodeOptions::stop_time to forbid stepping past a
//    time (e.g. a discontinuity). Output times must strictly increase.
//  * Callbacks (stored by value, called through CVODE's user_data; inlined):
//        bool rhs(double t, const V& y, W& ydot);                 // ydot = f(t, y)
//        bool jacobian(double t, const V& y, const V& ydot, M& J); // J = df/dy
//    Return false for a recoverable failure (e.g. y outside the model's
//    domain): CVODE retries with a smaller step. A non-finite ydot or J is
//    treated the same way, so NaNs never propagate silently. An exception
//    thrown by a callback stops CVODE and is rethrown, unchanged, by
//    advance_to. Callbacks must write every entry of ydot / J.
//  * Callback argument types: either the concrete Vector / Matrix types (then
//    y, ydot and J travel through stack temporaries: O(N) / O(N^2) copies), or
//    generic (`const auto&`, `auto&`, Eigen::Ref) in which case they receive
//    Eigen::Map views of CVODE's own storage (no copy). Neither allocates.
//  * Jacobian: the callback if one is given and use_exact_jacobian is set,
//    otherwise CVODE's difference quotients.
//  * restart(t, y) begins a new problem at (t, y) with the same callbacks and
//    options (CVodeReInit: no allocation), e.g. after a jump of a held input;
//    set_stop_time(t) moves the stop time. statistics() add up over restarts.
//  * Errors: bad options or arguments throw std::invalid_argument naming the
//    culprit; every SUNDIALS failure throws CvodeError (time(), flag()), with
//    CVODE's own message included.
//  * Ownership: each integrator owns its SUNContext and all SUNDIALS objects.
//    Movable, not copyable; a moved-from integrator may only be destroyed or
//    assigned to. Distinct integrators may run on distinct threads.
//  * Works with SUNDIALS 6.x and 7.x; sunrealtype must be double. CVODE
//    warnings (e.g. "t + h = t") are dropped under SUNDIALS 6, whose error
//    handler this replaces; under SUNDIALS 7 they go to SUNDIALS' logger.

#pragma once

#include <cmath>
#include <cstdlib>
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
#include <Eigen/LU>

#include "backstep/sim/sundials_support.hpp"

#include <cvode/cvode.h>
#include <cvode/cvode_ls.h>
#include <nvector/nvector_serial.h>
#include <sunlinsol/sunlinsol_dense.h>
#include <sunmatrix/sunmatrix_dense.h>

namespace backstep::sim {

/// The dense direct solver of CVODE's Newton iterations: SUNDIALS' own (SUNLinSol_Dense), or
/// Eigen's partial-pivoting LU on the fixed-size N×N matrix. Same algorithm; for small N the
/// fixed-size one is faster (docs/performance.md).
enum class CvodeLinearSolver { sundials_dense, eigen_fixed_size_lu };

struct CvodeOptions : StepControlOptions {
  int max_order = 5;               // BDF order, 1..5
  bool use_exact_jacobian = true;  // ignored without a Jacobian callback
  CvodeLinearSolver linear_solver = CvodeLinearSolver::eigen_fixed_size_lu;
};

/// CVODE's counters, summed over restarts.
using CvodeStatistics = IntegratorStatistics;

// A CVODE call failed. time() is the time CVODE had reached (t0 for failures during
// construction); flag() is the SUNDIALS return flag.
class CvodeError : public SundialsError {
 public:
  using SundialsError::SundialsError;
};

namespace detail {

inline const char* describe_cvode_flag(int flag) {
  switch (flag) {
    case CV_TOO_MUCH_WORK: return "too much work";
    case CV_TOO_MUCH_ACC: return "too much accuracy requested for double precision";
    case CV_ERR_FAILURE:
      return "repeated local error test failures (singularity or discontinuity?)";
    case CV_CONV_FAILURE: return "repeated Newton convergence failures (wrong Jacobian?)";
    case CV_LINIT_FAIL: return "linear solver initialization failed";
    case CV_LSETUP_FAIL: return "linear solver setup failed (Jacobian evaluation or factorization)";
    case CV_LSOLVE_FAIL: return "linear solve failed";
    case CV_RHSFUNC_FAIL: return "right-hand side failed unrecoverably";
    case CV_FIRST_RHSFUNC_ERR: return "right-hand side failed at the initial point";
    case CV_REPTD_RHSFUNC_ERR: return "repeated recoverable right-hand side failures";
    case CV_UNREC_RHSFUNC_ERR: return "right-hand side failure from which CVODE could not recover";
    case CV_NLS_INIT_FAIL:
    case CV_NLS_SETUP_FAIL:
    case CV_NLS_FAIL: return "nonlinear solver failure";
    case CV_MEM_FAIL: return "memory allocation failed";
    case CV_ILL_INPUT: return "illegal input";
    case CV_TOO_CLOSE: return "output time too close to the initial time";
    default: return "CVODE error";
  }
}

// CVODE's particulars for SolverBase.
struct CvodeModule {
  using Error = CvodeError;
  static constexpr const char* kName = "CVODE";
  static constexpr int kMemoryFailure = CV_MEM_FAIL;
  static constexpr FlagNamer kFlagName = &CVodeGetReturnFlagName;
  static void free(void* memory) noexcept { CVodeFree(&memory); }
};

[[noreturn]] inline void throw_invalid_option(const char* name, const char* requirement,
                                              double value) {
  std::ostringstream out;
  out << "CvodeOptions::" << name << " must be " << requirement << " (got " << value << ')';
  throw std::invalid_argument(out.str());
}

inline void validate(const CvodeOptions& options, double t0) {
  if (!std::isfinite(t0)) {
    throw std::invalid_argument("CvodeIntegrator: t0 must be finite (got " + format_time(t0) + ")");
  }
  if (!is_positive_finite(options.relative_tolerance)) {
    throw_invalid_option("relative_tolerance", "positive and finite", options.relative_tolerance);
  }
  if (!is_positive_finite(options.absolute_tolerance)) {
    throw_invalid_option("absolute_tolerance", "positive and finite", options.absolute_tolerance);
  }
  for (double value : options.absolute_tolerances) {
    if (!is_positive_finite(value)) {
      throw_invalid_option("absolute_tolerances[i]", "positive and finite", value);
    }
  }
  if (options.max_steps_per_output <= 0) {
    throw_invalid_option("max_steps_per_output", "positive",
                         static_cast<double>(options.max_steps_per_output));
  }
  if (!is_nonnegative_finite(options.max_step_size)) {
    throw_invalid_option("max_step_size", "finite and >= 0 (0 = no limit)", options.max_step_size);
  }
  if (!is_nonnegative_finite(options.initial_step_size)) {
    throw_invalid_option("initial_step_size", "finite and >= 0 (0 = CVODE's estimate)",
                         options.initial_step_size);
  }
  if (options.max_order < 1 || options.max_order > 5) {
    throw_invalid_option("max_order", "in 1..5 (BDF)", options.max_order);
  }
  if (!(options.stop_time > t0)) {  // also rejects NaN
    throw_invalid_option("stop_time", "greater than t0 (+inf = none)", options.stop_time);
  }
}

}  // namespace detail

template <int N, class Rhs, class Jacobian = NoJacobian>
class CvodeIntegrator {
  static_assert(N > 0, "CvodeIntegrator needs a fixed, positive dimension N");

 public:
  using Vector = Eigen::Matrix<double, N, 1>;
  using Matrix = Eigen::Matrix<double, N, N>;
  // What generic callbacks receive: views of CVODE's storage. A dense
  // SUNMatrix is column-major, like Eigen's default.
  using ConstVectorView = Eigen::Map<const Vector>;
  using VectorView = Eigen::Map<Vector>;
  using MatrixView = Eigen::Map<Matrix>;

  CvodeIntegrator(Rhs rhs, Jacobian jacobian, double t0, const Vector& y0,
                  const CvodeOptions& options = CvodeOptions{})
      : output_time_(t0), options_(options) {
    detail::validate(options, t0);
    if (!options.absolute_tolerances.empty() &&
        options.absolute_tolerances.size() != static_cast<std::size_t>(N)) {
      throw std::invalid_argument("CvodeOptions::absolute_tolerances must be empty or hold N = " +
                                  std::to_string(N) + " values (got " +
                                  std::to_string(options.absolute_tolerances.size()) + ")");
    }
    if (!y0.allFinite()) throw std::invalid_argument("CvodeIntegrator: y0 must be finite");
    solver_ = std::make_unique<Solver>(std::move(rhs), std::move(jacobian), t0, y0, options);
  }

  // Difference-quotient Jacobian.
  CvodeIntegrator(Rhs rhs, double t0, const Vector& y0,
                  const CvodeOptions& options = CvodeOptions{})
      : CvodeIntegrator(std::move(rhs), NoJacobian{}, t0, y0, options) {
    static_assert(kHasJacobian == false,
                  "this constructor is for CvodeIntegrator<N, Rhs, NoJacobian>; "
                  "pass the Jacobian callback to the other constructor");
  }

  CvodeIntegrator(const CvodeIntegrator&) = delete;
  CvodeIntegrator& operator=(const CvodeIntegrator&) = delete;
  // Moving transfers the heap-allocated solver, whose address CVODE holds.
  CvodeIntegrator(CvodeIntegrator&&) noexcept = default;
  CvodeIntegrator& operator=(CvodeIntegrator&&) noexcept = default;

  // Integrates to t_out (> output_time(), <= stop_time) and stores y(t_out) in
  // y_out. Throws CvodeError if CVODE fails (y_out is then left unchanged), or
  // rethrows whatever a callback threw.
  void advance_to(double t_out, Vector& y_out) {
    detail::advance_to(checked_solver(), "CvodeIntegrator::advance_to", t_out, output_time_,
                       options_, y_out);
  }

  // Time of the last successful output (t0 before the first advance_to).
  double output_time() const noexcept { return output_time_; }

  CvodeStatistics statistics() const {
    CvodeStatistics stats = current_segment_statistics();
    add_counters(earlier_, stats);
    stats.restarts = earlier_.restarts;
    return stats;
  }

  // Begins a new problem at (t0, y0) with the same callbacks and options: for a jump in the
  // right-hand side (a held input changing), where integrating across would cost many error
  // test failures. BDF starts again at order 1 with CVODE's own first-step estimate. The stop
  // time is kept if it is still ahead of t0, else cleared.
  void restart(double t0, const Vector& y0) {
    Solver& solver = checked_solver();
    detail::check_restart("CvodeIntegrator::restart", t0, y0.allFinite());
    add_counters(current_segment_statistics(), earlier_);
    ++earlier_.restarts;
    detail::restart(solver, t0, y0, output_time_, options_.stop_time);
  }

  // CVODE will not step past t_stop (> the last output time); advance_to beyond it is an error.
  void set_stop_time(double t_stop) {
    detail::set_stop_time(checked_solver(), "CvodeIntegrator::set_stop_time", t_stop, output_time_,
                          options_.stop_time);
  }

 private:
  // to += the counters of `from` (not the step size, time or order, which describe one segment).
  static void add_counters(const CvodeStatistics& from, CvodeStatistics& to) {
    to.steps += from.steps;
    to.rhs_evaluations += from.rhs_evaluations;
    to.rhs_evaluations_for_jacobian += from.rhs_evaluations_for_jacobian;
    to.jacobian_evaluations += from.jacobian_evaluations;
    to.linear_solver_setups += from.linear_solver_setups;
    to.error_test_failures += from.error_test_failures;
    to.nonlinear_iterations += from.nonlinear_iterations;
    to.nonlinear_convergence_failures += from.nonlinear_convergence_failures;
  }

  CvodeStatistics current_segment_statistics() const {
    Solver& solver = checked_solver();
    void* cvode = solver.memory.get();
    CvodeStatistics stats;
    solver.check(CVodeGetNumSteps(cvode, &stats.steps), "CVodeGetNumSteps");
    solver.check(CVodeGetNumRhsEvals(cvode, &stats.rhs_evaluations), "CVodeGetNumRhsEvals");
    solver.check_ls(CVodeGetNumLinRhsEvals(cvode, &stats.rhs_evaluations_for_jacobian),
                    "CVodeGetNumLinRhsEvals");
    solver.check_ls(CVodeGetNumJacEvals(cvode, &stats.jacobian_evaluations), "CVodeGetNumJacEvals");
    solver.check(CVodeGetNumLinSolvSetups(cvode, &stats.linear_solver_setups),
                 "CVodeGetNumLinSolvSetups");
    solver.check(CVodeGetNumErrTestFails(cvode, &stats.error_test_failures),
                 "CVodeGetNumErrTestFails");
    solver.check(CVodeGetNumNonlinSolvIters(cvode, &stats.nonlinear_iterations),
                 "CVodeGetNumNonlinSolvIters");
    solver.check(CVodeGetNumNonlinSolvConvFails(cvode, &stats.nonlinear_convergence_failures),
                 "CVodeGetNumNonlinSolvConvFails");
    solver.check(CVodeGetLastStep(cvode, &stats.last_step_size), "CVodeGetLastStep");
    solver.check(CVodeGetCurrentTime(cvode, &stats.current_time), "CVodeGetCurrentTime");
    solver.check(CVodeGetLastOrder(cvode, &stats.last_order), "CVodeGetLastOrder");
    return stats;
  }

  static constexpr bool kHasJacobian = !std::is_same_v<Jacobian, NoJacobian>;

  static constexpr bool kRhsTakesViews =
      std::is_invocable_r_v<bool, Rhs&, double, const ConstVectorView&, VectorView&>;
  static_assert(kRhsTakesViews ||
                    std::is_invocable_r_v<bool, Rhs&, double, const Vector&, Vector&>,
                "rhs must be callable as bool(double t, const Vector& y, Vector& ydot)");

  template <class J>
  static constexpr bool kJacobianTakesViews =
      std::is_invocable_r_v<bool, J&, double, const ConstVectorView&, const ConstVectorView&,
                            MatrixView&>;
  template <class J>
  static constexpr bool kJacobianTakesValues =
      std::is_invocable_r_v<bool, J&, double, const Vector&, const Vector&, Matrix&>;
  static_assert(!kHasJacobian || kJacobianTakesViews<Jacobian> || kJacobianTakesValues<Jacobian>,
                "jacobian must be callable as "
                "bool(double t, const Vector& y, const Vector& ydot, Matrix& J)");

  // Everything CVODE points into. Heap-allocated once per integrator (never
  // per call), so its address, CVODE's user_data, survives moves of the
  // integrator; it is never moved itself.
  struct Solver : detail::SolverBase<detail::CvodeModule> {
    Solver(Rhs&& rhs_in, Jacobian&& jacobian_in, double t0, const Vector& y0,
           const CvodeOptions& options)
        : SolverBase(t0), rhs(std::move(rhs_in)), jacobian(std::move(jacobian_in)) {
      SUNContext raw_context = nullptr;
#if SUNDIALS_VERSION_MAJOR >= 7
      // SUNDIALS 7: the communicator argument became a SUNComm.
      check_core(SUNContext_Create(SUN_COMM_NULL, &raw_context), "SUNContext_Create");
#else
      // SUNDIALS 6: the communicator argument is a void* (null = no MPI).
      check_core(SUNContext_Create(nullptr, &raw_context), "SUNContext_Create");
#endif
      adopt_context(created(raw_context, "SUNContext_Create"));
      y = new_vector(N, y0.data());
      matrix.reset(created(SUNDenseMatrix(N, N, context.get()), "SUNDenseMatrix"));
      if (options.linear_solver == CvodeLinearSolver::eigen_fixed_size_lu) {
        linear_solver.reset(
            created(detail::FixedSizeLu<N>::create(context.get()), "SUNLinSolNewEmpty"));
      } else {
        linear_solver.reset(
            created(SUNLinSol_Dense(y.get(), matrix.get(), context.get()), "SUNLinSol_Dense"));
      }
      memory.reset(created(CVodeCreate(CV_BDF, context.get()), "CVodeCreate"));
      void* const cvode = memory.get();
#if SUNDIALS_VERSION_MAJOR < 7
      // SUNDIALS 6: per-integrator error handler; replaces printing to stderr.
      check(CVodeSetErrHandlerFn(cvode, &keep_sundials_message, handler_data()),
            "CVodeSetErrHandlerFn");
#endif
      check(CVodeInit(cvode, &detail::rhs_trampoline<Vector, Solver>, t0, y.get()), "CVodeInit");
      check(CVodeSetUserData(cvode, this), "CVodeSetUserData");
      if (options.absolute_tolerances.empty()) {
        check(CVodeSStolerances(cvode, options.relative_tolerance, options.absolute_tolerance),
              "CVodeSStolerances");
      } else {
        // CVODE copies the tolerances into its own vector.
        const detail::VectorHandle tolerances = new_vector(N, options.absolute_tolerances.data());
        check(CVodeSVtolerances(cvode, options.relative_tolerance, tolerances.get()),
              "CVodeSVtolerances");
      }
      check_ls(CVodeSetLinearSolver(cvode, linear_solver.get(), matrix.get()),
               "CVodeSetLinearSolver");
      if constexpr (kHasJacobian) {
        if (options.use_exact_jacobian) {
          check_ls(CVodeSetJacFn(cvode, &Solver::jacobian_callback), "CVodeSetJacFn");
        }
      }
      check(CVodeSetMaxNumSteps(cvode, options.max_steps_per_output), "CVodeSetMaxNumSteps");
      check(CVodeSetMaxOrd(cvode, options.max_order), "CVodeSetMaxOrd");
      // CVODE reads 0 as "no limit" and "estimate it", exactly like CvodeOptions.
      check(CVodeSetMaxStep(cvode, options.max_step_size), "CVodeSetMaxStep");
      check(CVodeSetInitStep(cvode, options.initial_step_size), "CVodeSetInitStep");
      if (std::isfinite(options.stop_time)) apply_stop_time(options.stop_time);
    }

    // The module-specific steps of detail::advance_to, restart and set_stop_time. CVode returns
    // CV_SUCCESS, or CV_TSTOP_RETURN when t_out is the stop time, and then reports exactly t_out.
    int evolve(double t_out, sunrealtype* t_reached) {
      return CVode(memory.get(), t_out, y.get(), t_reached, CV_NORMAL);
    }
    void reinitialize(double t0) {  // BDF starts again at order 1
      check(CVodeReInit(memory.get(), t0, y.get()), "CVodeReInit");
    }
    void apply_stop_time(double t_stop) {
      check(CVodeSetStopTime(memory.get(), t_stop), "CVodeSetStopTime");
    }

    // --- CVODE callbacks: never throw across the C boundary. ---

    static int jacobian_callback(sunrealtype t, N_Vector y_in, N_Vector ydot_in, SUNMatrix jac_out,
                                 void* user_data, N_Vector /*tmp1*/, N_Vector /*tmp2*/,
                                 N_Vector /*tmp3*/) noexcept {
      Solver& self = *static_cast<Solver*>(user_data);
      const ConstVectorView y_view(N_VGetArrayPointer(y_in));
      const ConstVectorView ydot_view(N_VGetArrayPointer(ydot_in));
      MatrixView jacobian_view(SUNDenseMatrix_Data(jac_out));
      try {
        if (!self.call_jacobian(t, y_view, ydot_view, jacobian_view)) {
          return self.recoverable_failure(t, "jacobian returned false");
        }
      } catch (...) {
        self.callback_exception = std::current_exception();
        return detail::kCallbackUnrecoverable;
      }
      if (!jacobian_view.allFinite()) {
        return self.recoverable_failure(t, "jacobian returned a non-finite entry");
      }
      return detail::kCallbackSuccess;
    }


    // --- Callback dispatch: views when the callable accepts them, else values. ---

    bool call_jacobian(double t, const ConstVectorView& y_view, const ConstVectorView& ydot_view,
                       MatrixView& jacobian_view) {
      if constexpr (kJacobianTakesViews<Jacobian>) {
        return jacobian(t, y_view, ydot_view, jacobian_view);
      } else {
        const Vector y_value = y_view;
        const Vector ydot_value = ydot_view;
        Matrix jacobian_value = jacobian_view;
        const bool ok = jacobian(t, y_value, ydot_value, jacobian_value);
        jacobian_view = jacobian_value;
        return ok;
      }
    }


    CvodeError integration_error(int flag, double t_reached, double t_out,
                                 const CvodeOptions& options) const {
      std::ostringstream out;
      out << "CVODE failed at t = " << detail::format_time(t_reached)
          << " s: " << detail::describe_cvode_flag(flag) << " ("
          << detail::flag_name(&CVodeGetReturnFlagName, flag) << ", flag " << flag << ')';
      if (flag == CV_TOO_MUCH_WORK) {
        out << ": more than " << options.max_steps_per_output
            << " steps before the next output time t_out = " << detail::format_time(t_out) << " s";
      }
      append_failure_causes(out);
      return CvodeError(out.str(), t_reached, flag);
    }

    void check_ls(int flag, const char* function) const {  // CVLS_* flags have their own names
      if (flag < 0) throw setup_error(&CVodeGetLinReturnFlagName, flag, function);
    }

    Rhs rhs;
    Jacobian jacobian;
  };

  Solver& checked_solver() const { return detail::checked(solver_, "CvodeIntegrator"); }

  std::unique_ptr<Solver> solver_;
  double output_time_;
  CvodeOptions options_;
  CvodeStatistics earlier_{};  // counters of the segments before the last restart
};

// Factories that name the lambda types for you:
//   auto integrator = make_cvode_integrator<2>(rhs, jacobian, t0, y0, options);
// (guaranteed copy elision: nothing is moved).
template <int N, class Rhs, class Jacobian>
CvodeIntegrator<N, std::decay_t<Rhs>, std::decay_t<Jacobian>> make_cvode_integrator(
    Rhs&& rhs, Jacobian&& jacobian, double t0, const Eigen::Matrix<double, N, 1>& y0,
    const CvodeOptions& options = CvodeOptions{}) {
  return {std::forward<Rhs>(rhs), std::forward<Jacobian>(jacobian), t0, y0, options};
}

template <int N, class Rhs>
CvodeIntegrator<N, std::decay_t<Rhs>> make_cvode_integrator(
    Rhs&& rhs, double t0, const Eigen::Matrix<double, N, 1>& y0,
    const CvodeOptions& options = CvodeOptions{}) {
  return make_cvode_integrator<N>(std::forward<Rhs>(rhs), NoJacobian{}, t0, y0, options);
}

}  // namespace backstep::sim
