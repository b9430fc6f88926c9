// backstep/sim/sundials_support.hpp
//
// What the SUNDIALS wrappers (CvodeIntegrator, ArkodeIntegrator) share: owners of SUNDIALS
// objects, the counters they report, the error they throw, and a fixed-size dense linear solver
// for their Newton iterations. SUNDIALS 6.x and 7.x; sunrealtype must be double.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <exception>
#include <limits>
#include <memory>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>
#include <type_traits>
#include <utility>

#include <Eigen/Core>
#include <Eigen/LU>

#include <nvector/nvector_serial.h>
#include <sundials/sundials_config.h>
#include <sundials/sundials_context.h>
#include <sundials/sundials_linearsolver.h>
#include <sundials/sundials_matrix.h>
#include <sundials/sundials_nvector.h>
#include <sundials/sundials_types.h>
#include <sunmatrix/sunmatrix_dense.h>

#if SUNDIALS_VERSION_MAJOR < 6
#error "backstep::sim requires SUNDIALS 6.0 or newer (SUNContext API)"
#endif

static_assert(std::is_same_v<sunrealtype, double>,
              "backstep::sim maps SUNDIALS data onto Eigen double vectors: "
              "SUNDIALS must be built with double precision");

namespace backstep::sim {

/// What both integrators take of their error control and step limits (CvodeOptions and
/// ArkodeOptions add their own method's settings).
struct StepControlOptions {
  double relative_tolerance = 1e-8;
  double absolute_tolerance = 1e-10;        // applied to every component, unless...
  std::vector<double> absolute_tolerances;  // ...this holds one per component (size N)
  long max_steps_per_output = 500000;       // internal steps allowed per advance_to
  double max_step_size = 0.0;               // 0 = no limit
  double initial_step_size = 0.0;           // 0 = the integrator's own estimate
  /// Never stepped past (+inf = no stop time); advance_to beyond it is an error.
  double stop_time = std::numeric_limits<double>::infinity();
};

/// An integrator's counters (CVODE's or ARKODE's), summed over restarts.
struct IntegratorStatistics {
  long steps = 0;
  long rhs_evaluations = 0;               // by the integrator's own stages and iterations
  long rhs_evaluations_for_jacobian = 0;  // by difference-quotient Jacobians
  long jacobian_evaluations = 0;          // exact or difference-quotient
  long linear_solver_setups = 0;
  long error_test_failures = 0;
  long nonlinear_iterations = 0;
  long nonlinear_convergence_failures = 0;
  double last_step_size = 0.0;
  double current_time = 0.0;  // the integrator's internal time: may be ahead of the last output
  int last_order = 0;  // BDF order (CVODE) or the method's order (ARKODE)
  long restarts = 0;  // calls of restart()

  /// Every rhs call: the integrator's and the difference quotients'.
  long total_rhs_calls() const { return rhs_evaluations + rhs_evaluations_for_jacobian; }
};

// A SUNDIALS call failed. time() is the time the integrator had reached (t0 for failures during
// construction); flag() is the SUNDIALS return flag.
class SundialsError : public std::runtime_error {
 public:
  SundialsError(const std::string& message, double time, int flag)
      : std::runtime_error(message), time_(time), flag_(flag) {}

  double time() const noexcept { return time_; }
  int flag() const noexcept { return flag_; }

 private:
  double time_;
  int flag_;
};

// Tag for "no Jacobian callback": the integrator uses difference quotients.
struct NoJacobian {};

namespace detail {

// Return values of CVODE's and ARKODE's callbacks.
inline constexpr int kCallbackSuccess = 0;
inline constexpr int kCallbackRecoverable = 1;    // the integrator retries with a smaller step
inline constexpr int kCallbackUnrecoverable = -1;  // the integrator stops

using FlagNamer = char* (*)(long int);

// SUNDIALS returns a malloc'ed copy of the flag name that the caller must free.
inline std::string flag_name(FlagNamer namer, int flag) {
  const std::unique_ptr<char, decltype(&std::free)> name(namer(flag), &std::free);
  return name ? std::string(name.get()) : std::string("unknown flag");
}

inline std::string format_time(double t) {
  std::ostringstream out;
  out.precision(12);
  out << t;
  return out.str();
}

// Owners of SUNDIALS objects. Destruction cannot report failure, so the
// destroy functions' return codes are deliberately ignored here.
struct ContextDeleter {
  void operator()(SUNContext context) const noexcept { SUNContext_Free(&context); }
};
struct VectorDeleter {
  void operator()(N_Vector vector) const noexcept { N_VDestroy(vector); }
};
struct MatrixDeleter {
  void operator()(SUNMatrix matrix) const noexcept { SUNMatDestroy(matrix); }
};
struct LinearSolverDeleter {
  void operator()(SUNLinearSolver solver) const noexcept { (void)SUNLinSolFree(solver); }
};

// A SUNLinearSolver (direct, custom) that factors the dense N×N Newton matrix of CVODE or ARKODE with Eigen's
// fixed-size partial-pivoting LU: no allocation after construction, loops of known length.
// The ops' signatures are those of SUNDIALS 6 and 7 alike (SUNErrCode is an int in 7).
// Success is 0 in SUNDIALS 6 (SUNLS_SUCCESS) and 7 (SUN_SUCCESS); a singular factor is a
// positive, recoverable code.
inline constexpr int kLinearSolverSuccess = 0;
#ifdef SUNLS_LUFACT_FAIL
inline constexpr int kLinearSolverSingular = SUNLS_LUFACT_FAIL;
#else
inline constexpr int kLinearSolverSingular = 1;
#endif

template <int N>
struct FixedSizeLu {
  using Matrix = Eigen::Matrix<double, N, N>;
  using Vector = Eigen::Matrix<double, N, 1>;
  Eigen::PartialPivLU<Matrix> lu{Matrix::Identity()};

  static FixedSizeLu& of(SUNLinearSolver solver) { return *static_cast<FixedSizeLu*>(solver->content); }
  static SUNLinearSolver_Type type(SUNLinearSolver) { return SUNLINEARSOLVER_DIRECT; }
  static SUNLinearSolver_ID id(SUNLinearSolver) { return SUNLINEARSOLVER_CUSTOM; }
  static int setup(SUNLinearSolver solver, SUNMatrix matrix) {
    FixedSizeLu& self = of(solver);
    self.lu.compute(Eigen::Map<const Matrix>(SUNDenseMatrix_Data(matrix)));
    // A zero pivot: singular Newton matrix. Positive = recoverable (the step is cut),
    // as SUNLinSol_Dense reports it.
    const bool singular = !(self.lu.matrixLU().diagonal().cwiseAbs().minCoeff() > 0.0);
    return singular ? kLinearSolverSingular : kLinearSolverSuccess;
  }
  static int solve(SUNLinearSolver solver, SUNMatrix, N_Vector x, N_Vector b, sunrealtype) {
    Eigen::Map<Vector>(N_VGetArrayPointer(x)) =
        of(solver).lu.solve(Eigen::Map<const Vector>(N_VGetArrayPointer(b)));
    return kLinearSolverSuccess;
  }
  static int free(SUNLinearSolver solver) {
    if (solver == nullptr) return kLinearSolverSuccess;
    delete static_cast<FixedSizeLu*>(solver->content);
    solver->content = nullptr;
    SUNLinSolFreeEmpty(solver);
    return kLinearSolverSuccess;
  }
  static SUNLinearSolver create(SUNContext context) {
    SUNLinearSolver solver = SUNLinSolNewEmpty(context);
    if (solver == nullptr) return nullptr;
    solver->content = new FixedSizeLu();
    solver->ops->gettype = &FixedSizeLu::type;
    solver->ops->getid = &FixedSizeLu::id;
    solver->ops->setup = &FixedSizeLu::setup;
    solver->ops->solve = &FixedSizeLu::solve;
    solver->ops->free = &FixedSizeLu::free;
    return solver;
  }
};

using ContextHandle = std::unique_ptr<std::remove_pointer_t<SUNContext>, ContextDeleter>;
using VectorHandle = std::unique_ptr<std::remove_pointer_t<N_Vector>, VectorDeleter>;
using MatrixHandle = std::unique_ptr<std::remove_pointer_t<SUNMatrix>, MatrixDeleter>;
using LinearSolverHandle =
    std::unique_ptr<std::remove_pointer_t<SUNLinearSolver>, LinearSolverDeleter>;

inline bool is_positive_finite(double value) { return std::isfinite(value) && value > 0.0; }
inline bool is_nonnegative_finite(double value) { return std::isfinite(value) && value >= 0.0; }

// What a wrapper's callbacks leave for it (a base of its Solver, whose address SUNDIALS holds):
// the exception a callback threw, rethrown by advance_to; SUNDIALS' text for the last error; the
// last recoverable failure. Only touched on failure paths.
struct CallbackRecord {
  std::exception_ptr callback_exception;
  std::string message;
  const char* last_failure_reason = nullptr;
  double last_failure_time = 0.0;

  // What SUNDIALS' error handlers get as their data: this record, whatever derives from it.
  void* handler_data() noexcept { return this; }
  void rethrow_callback_exception() {
    if (callback_exception) std::rethrow_exception(std::exchange(callback_exception, nullptr));
  }

  int recoverable_failure(double t, const char* reason) noexcept {
    last_failure_time = t;
    last_failure_reason = reason;
    return kCallbackRecoverable;
  }
  void keep_message(const char* text) noexcept {
    try {
      message = text != nullptr ? text : "";
    } catch (...) {
      // Out of memory while reporting an error: the flag alone must do.
    }
  }
  void forget_failures() noexcept {
    message.clear();
    last_failure_reason = nullptr;
  }

  // SUNDIALS' error handlers; `self` is the CallbackRecord. Warnings (e.g. "t + h = t") are
  // not failures; they are not printed either.
#if SUNDIALS_VERSION_MAJOR >= 7
  static void keep_sundials_message(int /*line*/, const char* /*function*/, const char* /*file*/,
                                    const char* text, SUNErrCode /*code*/, void* self,
                                    SUNContext /*context*/) noexcept {
    static_cast<CallbackRecord*>(self)->keep_message(text);
  }
#else
  static void keep_sundials_message(int error_code, const char* /*module*/, const char* /*function*/,
                                    char* text, void* self) noexcept {
    if (error_code < 0) static_cast<CallbackRecord*>(self)->keep_message(text);
  }
#endif
};

// rhs(t, y, ydot) on Eigen views of SUNDIALS' storage when it takes them, else on copies.
template <class Vector, class Rhs>
bool call_rhs(Rhs& rhs, double t, const Eigen::Map<const Vector>& y_view, Eigen::Map<Vector>& ydot_view) {
  if constexpr (std::is_invocable_r_v<bool, Rhs&, double, const Eigen::Map<const Vector>&,
                                      Eigen::Map<Vector>&>) {
    return rhs(t, y_view, ydot_view);
  } else {
    const Vector y_value = y_view;
    Vector ydot_value = ydot_view;
    const bool ok = rhs(t, y_value, ydot_value);
    ydot_view = ydot_value;
    return ok;
  }
}

// The right-hand-side callback of CVODE and ARKODE (the same C signature): user_data is a
// Solver with a member `rhs` and CallbackRecord as a base. Never throws across the C boundary.
template <class Vector, class Solver>
int rhs_trampoline(sunrealtype t, N_Vector y_in, N_Vector ydot_out, void* user_data) noexcept {
  Solver& self = *static_cast<Solver*>(user_data);
  const Eigen::Map<const Vector> y_view(N_VGetArrayPointer(y_in));
  Eigen::Map<Vector> ydot_view(N_VGetArrayPointer(ydot_out));
  try {
    if (!call_rhs<Vector>(self.rhs, t, y_view, ydot_view))
      return self.recoverable_failure(t, "rhs returned false");
  } catch (...) {
    self.callback_exception = std::current_exception();
    return kCallbackUnrecoverable;
  }
  if (!ydot_view.allFinite()) return self.recoverable_failure(t, "rhs returned a non-finite ydot");
  return kCallbackSuccess;
}

// The argument checks of the wrappers' advance_to, restart and set_stop_time; `who` names the
// function ("CvodeIntegrator::advance_to"). std::invalid_argument on failure.
inline void check_output_time(const char* who, double t_out, double last_output, double stop_time) {
  if (!(t_out > last_output) || !std::isfinite(t_out))
    throw std::invalid_argument(std::string(who) + ": t_out = " + format_time(t_out) +
                                " must be finite and greater than the last output time " +
                                format_time(last_output));
  if (t_out > stop_time)
    throw std::invalid_argument(std::string(who) + ": t_out = " + format_time(t_out) +
                                " is beyond stop_time = " + format_time(stop_time));
}
inline void check_restart(const char* who, double t0, bool y0_is_finite) {
  if (!std::isfinite(t0))
    throw std::invalid_argument(std::string(who) + ": t0 must be finite (got " + format_time(t0) + ")");
  if (!y0_is_finite) throw std::invalid_argument(std::string(who) + ": y0 must be finite");
}
inline void check_stop_time(const char* who, double t_stop, double last_output) {
  if (!(t_stop > last_output) || !std::isfinite(t_stop))
    throw std::invalid_argument(std::string(who) + ": " + format_time(t_stop) +
                                " must be finite and after the last output time " +
                                format_time(last_output));
}

// A SUNContext with no MPI communicator (the argument's type changed in SUNDIALS 7).
inline SUNContext create_context() {
  SUNContext context = nullptr;
#if SUNDIALS_VERSION_MAJOR >= 7
  const int code = SUNContext_Create(SUN_COMM_NULL, &context);
#else
  const int code = SUNContext_Create(nullptr, &context);
#endif
  if (code != 0 || context == nullptr)
    throw SundialsError("SUNContext_Create failed (code " + std::to_string(code) + ")", 0.0, code);
  return context;
}

// What CVODE's and ARKODE's Solvers (the object a wrapper allocates once, whose address SUNDIALS
// holds) have in common: the SUNDIALS objects, and the checks that turn failed calls into
// Module::Error with SUNDIALS' message. Module describes the integrator:
//   using Error = CvodeError;                           // what every SUNDIALS failure throws
//   static constexpr const char* kName = "CVODE";       // in messages: "CVODE says: ..."
//   static constexpr int kMemoryFailure = CV_MEM_FAIL;  // the flag of a failed creation
//   static constexpr FlagNamer kFlagName = &CVodeGetReturnFlagName;
//   static void free(void* memory) noexcept;            // CVodeFree
// Failures of setup and query calls are dated at the initial time.
template <class Module>
struct SolverBase : CallbackRecord {
  using Error = typename Module::Error;

  explicit SolverBase(double t0) : initial_time(t0) {}
  SolverBase(const SolverBase&) = delete;
  SolverBase& operator=(const SolverBase&) = delete;

  // Owns `new_context`. SUNDIALS 7 reports every error through the context's handler stack,
  // whose default prints to stderr: keep_sundials_message replaces it (SUNDIALS 6 has a handler
  // per integrator instead, set by the wrapper).
  void adopt_context(SUNContext new_context) {
    context.reset(new_context);
#if SUNDIALS_VERSION_MAJOR >= 7
    check_core(SUNContext_ClearErrHandlers(context.get()), "SUNContext_ClearErrHandlers");
    check_core(SUNContext_PushErrHandler(context.get(), &keep_sundials_message, handler_data()),
               "SUNContext_PushErrHandler");
#endif
  }
  // A serial N_Vector of `length` entries copied from `values`, with the fused operations on:
  // without them every linear combination of a Runge–Kutta stage runs as a chain of N_VLinearSum
  // calls, which at a handful of entries costs more than the arithmetic (docs/performance.md).
  VectorHandle new_vector(sunindextype length, const double* values) const {
    VectorHandle vector(created(N_VNew_Serial(length, context.get()), "N_VNew_Serial"));
    check_core(N_VEnableFusedOps_Serial(vector.get(), SUNTRUE), "N_VEnableFusedOps_Serial");
    std::copy(values, values + length, N_VGetArrayPointer(vector.get()));
    return vector;
  }
  double* state() { return N_VGetArrayPointer(y.get()); }  // y's entries

  void check(int flag, const char* function) const {
    if (flag < 0) throw setup_error(Module::kFlagName, flag, function);
  }
  void check_core(int code, const char* function) const {  // SUNContext_* return codes
    if (code != 0)
      throw Error(std::string(function) + " failed (code " + std::to_string(code) + ")",
                  initial_time, code);
  }
  template <class T>
  T* created(T* object, const char* function) const {
    if (object == nullptr)
      throw Error(std::string(function) + " failed to create its object", initial_time,
                  Module::kMemoryFailure);
    return object;
  }
  Error setup_error(FlagNamer namer, int flag, const char* function) const {
    std::ostringstream out;
    out << function << " failed (" << flag_name(namer, flag) << ", flag " << flag << ')';
    append_sundials_message(out);
    return Error(out.str(), initial_time, flag);
  }

  // After a successful advance the integrator stands exactly at t_out (also when t_out is the
  // stop time); anywhere else, its y is not y(t_out).
  void check_reached(double t_reached, double t_out, int flag) const {
    if (t_reached != t_out)
      throw Error(std::string(Module::kName) + " returned at t = " + format_time(t_reached) +
                      " s instead of the requested t_out = " + format_time(t_out) + " s",
                  t_reached, flag);
  }
  // The tail of an integration failure's message: the last callback failure, SUNDIALS' text.
  void append_failure_causes(std::ostringstream& out) const {
    if (last_failure_reason != nullptr)
      out << ". Last callback failure: " << last_failure_reason << " at t = "
          << format_time(last_failure_time) << " s";
    append_sundials_message(out);
  }
  void append_sundials_message(std::ostringstream& out) const {
    if (!message.empty()) out << ". " << Module::kName << " says: \"" << message << '"';
  }

  struct MemoryDeleter {
    void operator()(void* memory) const noexcept { Module::free(memory); }
  };

  double initial_time;

  // Destroyed in the reverse order, as SUNDIALS needs: the integrator first, the context last.
  ContextHandle context;
  VectorHandle y;  // the initial state, then each output
  MatrixHandle matrix;
  LinearSolverHandle linear_solver;
  std::unique_ptr<void, MemoryDeleter> memory;  // the integrator's: CVodeCreate, ARKStepCreate
};

// The wrappers' advance_to, restart and set_stop_time, on a Solver derived from SolverBase with
//   int evolve(double t_out, sunrealtype* t_reached);  // CVode / ARKStepEvolve, normal task
//   Error integration_error(int flag, double t_reached, double t_out, const Options&) const;
//   void reinitialize(double t0);                        // CVodeReInit / ARKStepReset, from y
//   void apply_stop_time(double t_stop);                 // CVodeSetStopTime / ARKStepSetStopTime
// and the wrapper's output time and stop time (+inf = none), which they keep up to date.

// Integrates to t_out and stores y(t_out) in y_out; on failure both it and output_time are left
// unchanged.
template <class Solver, class Options, class Vector>
void advance_to(Solver& solver, const char* who, double t_out, double& output_time,
                const Options& options, Vector& y_out) {
  check_output_time(who, t_out, output_time, options.stop_time);
  solver.forget_failures();
  sunrealtype t_reached = output_time;
  const int flag = solver.evolve(t_out, &t_reached);
  solver.rethrow_callback_exception();
  if (flag < 0) throw solver.integration_error(flag, t_reached, t_out, options);
  solver.check_reached(t_reached, t_out, flag);
  output_time = t_out;
  y_out = Eigen::Map<const Vector>(solver.state());
}

// Starts again from (t0, y0), after check_restart. A stop time at or before t0 would fail the
// next step and SUNDIALS 6.4 cannot clear one: it is moved out of reach.
template <class Solver, class Vector>
void restart(Solver& solver, double t0, const Vector& y0, double& output_time, double& stop_time) {
  Eigen::Map<Vector>(solver.state()) = y0;
  solver.forget_failures();
  solver.reinitialize(t0);
  if (!(stop_time > t0)) {
    solver.apply_stop_time(std::numeric_limits<double>::max());
    stop_time = std::numeric_limits<double>::infinity();
  }
  output_time = t0;
}

template <class Solver>
void set_stop_time(Solver& solver, const char* who, double t_stop, double output_time,
                   double& stop_time) {
  check_stop_time(who, t_stop, output_time);
  solver.apply_stop_time(t_stop);
  stop_time = t_stop;
}

// The Solver of a wrapper, or std::logic_error if the wrapper (`who`) was moved from.
template <class Solver>
Solver& checked(const std::unique_ptr<Solver>& solver, const char* who) {
  if (!solver) throw std::logic_error(std::string(who) + ": used after being moved from");
  return *solver;
}

}  // namespace detail
}  // namespace backstep::sim
