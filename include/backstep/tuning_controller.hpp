// Adaptive backstepping with tuning functions (Krstić, Kanellakopoulos & Kokotović 1995,
// Table 4.1), extended to unknown virtual-control coefficients of known sign at any steps:
// the recursion of docs/control-law.md, with every partial derivative computed by
// forward-mode dual numbers.
//
// Numbering: the spec's steps are 1-based (z_1..z_n, α_0 = y_r); arrays here are 0-based, so
// z[i] is z_{i+1} and the "level" K of the recursion computes the spec's α_K.
//
// Cost: α_K needs ∇α_{K-1}, obtained by evaluating level K-1 on nested duals. Every layer of
// those duals differentiates only the N_{K-1} variables α_{K-1} depends on
// (StrictFeedbackStructure): the results are then scattered into the caller's wider layers,
// whose other components are identically zero, so no layer carries derivatives that are zero
// by construction. Entries of w_K, τ_K and Σ z_k ∂α_{k-1}/∂Θ̂ that the plant's structure makes
// zero are never formed, and the nested layers skip their zero components at run time
// (dual.hpp). The layers of a level all differentiate the same variables, so they form a
// symmetric nest (Dual::set_symmetric_variable) that computes each mixed partial once. Every
// value is written where it is consumed: variables are seeded in place, and products,
// quotients and the terms of ᾱ_K go straight into their results. A level's working set is on
// the stack up to kStackWorkBytes and otherwise allocated once per thread, at its first
// evaluation (evaluate is then not re-entrant from within the plant's functions on that
// thread). What each of these buys is measured in docs/performance.md.
//
// Options (Gains::kappa_*, Gains::bounds; docs/projection-and-damping.md): nonlinear damping
// is a term of ᾱ_i, so the nested duals differentiate it in later steps like the rest; the
// projection of dϱ̂_k/dt happens inside the recursion, where ζ of later steps uses the rate,
// that of dΘ̂/dt only on the output (Θ̂'s rate enters the recursion as Γτ_i). Both are
// switched by flags set once in the constructor, so that off they cost a branch per level.
#pragma once

#include <array>
#include <cmath>
#include <limits>
#include <memory>
#include <sstream>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <utility>

#include <Eigen/Cholesky>
#include <Eigen/Core>

#include "backstep/argument_checks.hpp"
#include "backstep/dual.hpp"
#include "backstep/projection.hpp"
#include "backstep/reference.hpp"
#include "backstep/strict_feedback.hpp"

namespace backstep {

namespace detail {
/// A number as a message shows it (the shortest of %g's forms, "-inf", "nan").
inline std::string number_text(double value) {
  std::ostringstream text;
  text << value;
  return text.str();
}
}  // namespace detail

template <class Plant, class Reference>
class TuningFunctionController {
 public:
  using Structure = StrictFeedbackStructure<Plant>;
  using PlantDescription = Plant;
  static constexpr int n = Structure::n;
  static constexpr int p = Structure::p;
  static constexpr int q = Structure::q;
  static constexpr int r = Structure::r;
  static constexpr int kVariables = Structure::kVariables;

  using StateVector = Eigen::Matrix<double, n, 1>;
  using ThetaVector = Eigen::Matrix<double, q, 1>;
  using ThetaMatrix = Eigen::Matrix<double, q, q>;
  using RhoVector = Eigen::Matrix<double, r, 1>;
  /// v = [x | Θ̂ | ϱ̂ | t], the arguments of the stabilizing functions.
  template <class S>
  using Variables = std::array<S, kVariables>;

  using Bounds = EstimateBounds<q, r>;

  /// Design parameters. c, Gamma and gamma start as NaN ("not set") and the constructor refuses
  /// them so (a gain left unset would otherwise run on whatever the memory held). c_i > 0.
  /// Γ symmetric positive definite and γ_k > 0; Γ = 0 and γ = 0 give non-adaptive backstepping
  /// with the estimates frozen.
  ///
  /// The options default to off, and then the law is exactly the plain one:
  /// - kappa_w, kappa_theta, kappa_x ≥ 0 (entry i-1 for spec step i): nonlinear damping
  ///   ᾱ_i −= d_i z_i, d_i = κ_w w_iᵀΓw_i + κ_θ A_iΓA_iᵀ + κ_x Σ_{k<i} (∂α_{i−1}/∂x_k)²,
  ///   A_i = ∂α_{i−1}/∂Θ̂ (κ_θ and κ_x of step 1 act on nothing: α_0 = y_r). Without active
  ///   projection, dV/dt = −Σ (c_i + d_i) z_i². κ_w damps z_i w_iᵀΘ̃, κ_θ errors in the
  ///   applied dΘ̂/dt, κ_x errors in ẋ_k. With Θ̂ projected, dV/dt ≤ −Σ c_i z_i² holds exactly
  ///   when min_{i≥2} κ_θ,i · min_i κ_w,i ≥ n(n−1)/4, and not in general without damping
  ///   (docs/projection-and-damping.md).
  /// - bounds: box bounds on Θ̂ and ϱ̂ (EstimateBounds; ∓∞ = none). Finite bounds switch on
  ///   Yao's projection of dΘ̂/dt and dϱ̂/dt; the later steps' ζ uses the projected dϱ̂/dt, which
  ///   is exact but makes z_{k+2..n} jump where ϱ̂_k reaches a bound (docs §7). A finite Θ
  ///   bound needs a diagonal Γ. Bounds of ϱ_k and of the b_k entries of Θ must lie strictly
  ///   on the side of 0 given by the known sign (or both be infinite). The true parameters
  ///   must lie in the box; a discrete update of the estimates should be followed by
  ///   bounds.clamp(theta_hat, rho_hat).
  struct Gains {
    StateVector c = StateVector::Constant(std::numeric_limits<double>::quiet_NaN());
    ThetaMatrix Gamma = ThetaMatrix::Constant(std::numeric_limits<double>::quiet_NaN());
    RhoVector gamma = RhoVector::Constant(std::numeric_limits<double>::quiet_NaN());
    StateVector kappa_w = StateVector::Zero();
    StateVector kappa_theta = StateVector::Zero();
    StateVector kappa_x = StateVector::Zero();
    Bounds bounds;

    /// Is some damping gain nonzero / some bound finite (the options that change the law)?
    bool uses_damping() const {
      return (kappa_w.array() != 0.0).any() || (kappa_theta.array() != 0.0).any() ||
             (kappa_x.array() != 0.0).any();
    }
    bool uses_projection() const { return bounds.bounds_theta() || bounds.bounds_rho(); }
  };

  /// One evaluation of the controller.
  struct Output {
    double u = 0.0;            ///< control input α_n
    ThetaVector theta_hat_dot; ///< dΘ̂/dt = Γ τ_n
    RhoVector rho_hat_dot;     ///< dϱ̂_k/dt = -γ_k s_k ᾱ_k z_k
                               ///< (both projected where bounds are set)
    StateVector z;             ///< error coordinates z_1..z_n
  };

  TuningFunctionController(Plant plant, Reference reference, const Gains& gains)
      : plant_(std::move(plant)), reference_(std::move(reference)), gains_(gains) {
    validate_gains();
    gamma_is_diagonal_ = gains_.Gamma.isDiagonal(0.0);
    damped_ = gains_.uses_damping();
    project_theta_ = gains_.bounds.bounds_theta();
    project_rho_ = gains_.bounds.bounds_rho();
  }

  const Plant& plant() const { return plant_; }
  const Reference& reference() const { return reference_; }
  const Gains& gains() const { return gains_; }

  /// u, dΘ̂/dt, dϱ̂/dt and z at state x, estimates (Θ̂, ϱ̂) and time t. The contract of every
  /// controller's evaluate (check_estimates, check_result): throws std::domain_error, naming
  /// what and t, when an estimate ϱ̂_k of 1/b_k lacks b_k's known sign (0 included: the law
  /// divides by it) or when a result is not finite (a gain, an estimate or the plant's β_i(x)
  /// beyond what the law can take), instead of returning it.
  void evaluate(const StateVector& x, const ThetaVector& theta_hat, const RhoVector& rho_hat,
                double t, Output& out) const {
    check_estimates(rho_hat, t, "TuningFunctionController");
    const Variables<double> v = pack(x, theta_hat, rho_hat, t);
    const ReferenceDerivatives yr = reference_derivatives<n>(reference_, t);
    Recursion<double, n> top;
    with_work<LevelWork<n, double>>([&](auto& work) { evaluate_level<n>(v, yr, work, top); });
    out.u = top.alpha;
    for (int i = 0; i < n; ++i) out.z(i) = top.z[i];
    multiply_gamma<n>(top.tau, out.theta_hat_dot);
    if (project_theta_) gains_.bounds.project_theta(theta_hat, out.theta_hat_dot);
    for (int k = 0; k < r; ++k) out.rho_hat_dot(k) = top.rho_dot[k];  // projected in the recursion
    check_result(out, t, "TuningFunctionController");
  }

  /// Throws std::domain_error unless every ϱ̂_k has the known sign of its b_k (`who` names the
  /// controller in the message).
  static void check_estimates(const RhoVector& rho_hat, double t, const char* who) {
    const int i = first_step_without_its_sign<Plant>(rho_hat);
    if (i >= 0) throw_sign_error(rho_hat, i, t, who);
  }
  /// Throws std::domain_error when u, dΘ̂/dt, dϱ̂/dt or z is not finite.
  static void check_result(const Output& out, double t, const char* who) {
    // Every step pays this check: independent tests joined without branches, one branch at the
    // end (a sum of x − x would chain the tests' latencies), the message built out of line.
    bool finite = std::isfinite(out.u);
    for (int j = 0; j < q; ++j) finite &= std::isfinite(out.theta_hat_dot(j));
    for (int k = 0; k < r; ++k) finite &= std::isfinite(out.rho_hat_dot(k));
    for (int i = 0; i < n; ++i) finite &= std::isfinite(out.z(i));
    if (!finite) throw_not_finite(out, t, who);
  }
  Output evaluate(const StateVector& x, const ThetaVector& theta_hat, const RhoVector& rho_hat,
                  double t) const {
    Output out;
    evaluate(x, theta_hat, rho_hat, t, out);
    return out;
  }

  /// The error coordinates z(v). S is double, or Dual<double, kVariables> differentiating all
  /// kVariables variables in order (as LyapunovFunction seeds them).
  template <class S>
  std::array<S, n> errors(const Variables<S>& v) const {
    static_assert(nesting_depth<S>() <= 1, "errors: S is double or Dual<double, kVariables>");
    std::array<S, n> z{};
    const ReferenceDerivatives yr =
        reference_derivatives<n>(reference_, value_of(v[Structure::t_index]));
    if constexpr (n == 1) {
      z[0] = v[0] - compose_with_derivatives<n>(yr.data(), v[Structure::t_index]);
    } else {
      // Level n-1 on layers restricted to α_{n-1}'s variables, scattered back into S.
      using R = LevelScalar<n - 1, nesting_depth<S>()>;
      static constexpr auto to_full = variables_of<n - 1>();
      Variables<double> values;
      for (int m = 0; m < kVariables; ++m) values[m] = value_of(v[m]);
      Recursion<R, n - 1> below;
      with_work<LevelWork<n - 1, R>>([&](auto& work) { evaluate_level<n - 1>(values, yr, work, below); });
      for (int i = 0; i < n - 1; ++i) scatter(below.z[i], to_full, z[i]);
      S alpha;
      scatter(below.alpha, to_full, alpha);
      z[n - 1] = v[n - 1] - alpha;
    }
    return z;
  }

  static Variables<double> pack(const StateVector& x, const ThetaVector& theta_hat,
                                const RhoVector& rho_hat, double t) {
    Variables<double> v{};
    for (int i = 0; i < n; ++i) v[Structure::x_offset + i] = x(i);
    for (int j = 0; j < q; ++j) v[Structure::theta_offset + j] = theta_hat(j);
    for (int k = 0; k < r; ++k) v[Structure::rho_offset + k] = rho_hat(k);
    v[Structure::t_index] = t;
    return v;
  }

 private:
  [[noreturn]] BACKSTEP_NOINLINE static void throw_sign_error(const RhoVector& rho_hat, int i, double t,
                                                              const char* who) {
    const int sign = Plant::coefficient_sign[i];
    throw std::domain_error(std::string(who) + "::evaluate: at t = " + detail::number_text(t) +
                            " the estimate of 1/b_" + std::to_string(i + 1) + " is " +
                            detail::number_text(rho_hat(Structure::kRhoIndex[i])) + "; it must have b_" +
                            std::to_string(i + 1) + "'s known sign " + (sign > 0 ? "+" : "-"));
  }
  [[noreturn]] BACKSTEP_NOINLINE static void throw_not_finite(const Output& out, double t, const char* who) {
    const char* what = !std::isfinite(out.u) ? "u" : !out.z.allFinite() ? "z" : !out.theta_hat_dot.allFinite()
                                                                                 ? "dTheta_hat/dt"
                                                                                 : "drho_hat/dt";
    throw std::domain_error(std::string(who) + "::evaluate: at t = " + detail::number_text(t) + " " + what +
                            " is not finite (u = " + detail::number_text(out.u) +
                            "): a gain, an estimate or the plant's beta_i(x), phi_i(x) is beyond what the law can take");
  }

  // y_r, ..., y_r^(n) at the evaluation time: the reference enters only through these (closed
  // form where the reference has one), composed onto the duals in t at every depth.
  using ReferenceDerivatives = std::array<double, n + 1>;

  // What the recursion carries from level K to level K+1, at scalar S. Entries that are
  // identically zero by the plant's structure are left unset and never read: τ_K[j] unless
  // tau_active<K>(j), z_dalpha_dtheta[j] unless z_dalpha_active<K>(j), and rho_dot[k] of
  // unknown steps above K.
  template <class S, int K>
  struct Recursion {
    std::array<S, K> z;                // z_1..z_K
    std::array<S, q> tau;              // τ_K
    std::array<S, q> z_dalpha_dtheta;  // Σ_{k=2}^{K} z_k ∂α_{k-1}/∂Θ̂
    std::array<S, r> rho_dot;          // dϱ̂_k/dt for unknown steps k ≤ K
    S alpha;                           // α_K
  };
  // w_K[j] ≢ 0, and so τ_K[j] (the sum of w_1..w_K): exactly where α_K depends on Θ̂_j, since
  // α_K = … − w_Kᵀ Θ̂ and the sets grow with K.
  template <int K>
  static constexpr bool tau_active(int j) {
    return Structure::alpha_depends_on(K, Structure::theta_offset + j);
  }
  // Σ_{k=2}^{K} z_k ∂α_{k-1}/∂Θ̂_j ≢ 0: α_{K-1} depends on Θ̂_j.
  template <int K>
  static constexpr bool z_dalpha_active(int j) {
    return K >= 2 && tau_active<K - 1>(j);
  }
  template <int K>
  static constexpr bool any_z_dalpha_active() {
    for (int j = 0; j < q; ++j)
      if (z_dalpha_active<K>(j)) return true;
    return false;
  }
  // out = a·b where out holds nothing yet (started = false), else out += a·b.
  template <class S>
  static void add_or_start_product(S& out, bool started, const S& a, const S& b) {
    if (started) {
      detail::add_product(out, a, b);
    } else {
      detail::assign_product(out, a, b);
    }
  }

  // Nested duals of the same width N at every layer.
  template <int Depth, int N>
  struct UniformNest {
    using type = Dual<typename UniformNest<Depth - 1, N>::type, N>;
  };
  template <int N>
  struct UniformNest<0, N> {
    using type = double;
  };
  template <class S>
  static constexpr int nesting_depth() {
    if constexpr (is_dual<S>::value) {
      return 1 + nesting_depth<typename S::Scalar>();
    } else {
      return 0;
    }
  }

  // The variables at R, a symmetric nest: variable m at slot[m] of every layer, or a constant
  // where slot[m] < 0 (the level does not depend on it).
  template <class R>
  static void seed_restricted(const Variables<double>& values, const std::array<int, kVariables>& slot,
                              Variables<R>& vr) {
    for (int m = 0; m < kVariables; ++m) seed_one(values[m], slot[m], vr[m]);
  }
  // One variable at R: seeded at `slot` of every layer, or a constant where slot < 0.
  template <class R>
  static void seed_one(double value, int slot, R& r) {
    if constexpr (!is_dual<R>::value) {
      r = value;
    } else if (slot >= 0) {
      r.set_symmetric_variable(value, slot);
    } else {
      r.set_constant(value);
    }
  }

  // ∂α_{K-1}/∂v (α_{K-1}'s j-th variable) at level K's scalar S.
  template <int K, class R, class S>
  static void widen_partial(const R& alpha, int j, S& out) {
    if (!alpha.has_derivative(j)) {
      out = S(0.0);
      return;
    }
    static constexpr auto widening = widening_map<K>();
    typename R::Scalar partial;
    symmetric_partial(alpha, j, partial);
    scatter(partial, widening, out);
  }

  // f = r written onto the wider layers of Full: component m of every restricted layer becomes
  // component to_full[m] of Full's; Full's other components are zero. to_full is increasing, so
  // the symmetric nest's order (d[k] holds directions ≤ k) carries over.
  template <class Full, class Restricted, std::size_t W>
  static void scatter(const Restricted& r, const std::array<int, W>& to_full, Full& f) {
    if constexpr (is_dual<Full>::value) {
      static_assert(Restricted::kDirections == static_cast<int>(W), "scatter: map width");
      using Inner = typename Full::Scalar;
      scatter(r.v, to_full, f.v);
      if constexpr (Full::kSparse) {
        using Mask = typename Full::Mask;
        Mask held = 0;
        detail::for_each_direction<Restricted>(r.held_directions(), [&](int m) {
          scatter(r.d[m], to_full, f.d[to_full[m]]);
          held |= Mask(1) << to_full[m];
        });
        Mask allowed = detail::all_directions<Full::kDirections>();
        if (const auto restricted = r.allowed_directions();
            restricted != detail::all_directions<Restricted::kDirections>()) {
          int last = -1;
          for (auto rest = restricted; rest != 0; rest >>= 1) ++last;
          allowed = last < 0 ? Mask(0) : detail::directions_up_to<Full::kDirections>(to_full[last]);
        }
        f.set_held_directions(held, allowed);
      } else {
        f.d.fill(Inner(0.0));
        for (std::size_t m = 0; m < W; ++m) f.d[to_full[m]] = r.d[m];
      }
    } else {
      static_assert(!is_dual<Restricted>::value, "scatter: depths differ");
      (void)to_full;
      f = r;
    }
  }

  // For a level K whose scalar's layers differentiate α_K's variables: slot among α_K's of
  // α_{K-1}'s m-th variable (α_{K-1} depends on a subset of α_K's variables).
  template <int K>
  static constexpr std::array<int, Structure::alpha_variable_count(K - 1)> widening_map() {
    std::array<int, Structure::alpha_variable_count(K - 1)> map{};
    for (int m = 0; m < kVariables; ++m) {
      const int inner = Structure::alpha_slot(K - 1, m);
      if (inner >= 0) map[inner] = Structure::alpha_slot(K, m);
    }
    return map;
  }
  // The variable index (in v) of α_k's m-th variable.
  template <int K>
  static constexpr std::array<int, Structure::alpha_variable_count(K)> variables_of() {
    std::array<int, Structure::alpha_variable_count(K)> map{};
    for (int m = 0; m < kVariables; ++m)
      if (const int s = Structure::alpha_slot(K, m); s >= 0) map[s] = m;
    return map;
  }

  // Slots of the variables α_k depends on, as a table (-1: partial identically zero).
  static constexpr std::array<int, kVariables> alpha_slots(int k) {
    std::array<int, kVariables> slots{};
    for (int m = 0; m < kVariables; ++m) slots[m] = Structure::alpha_slot(k, m);
    return slots;
  }

  // The duals of the level that computes α_K: every layer differentiates α_K's variables.
  template <int K, int Depth>
  using LevelScalar = typename UniformNest<Depth, Structure::alpha_variable_count(K)>::type;

  // What level K works on at its scalar S: level K-1's result one layer deeper, the
  // variables, w_K, α_{K-1} and its gradient, ᾱ_K, and the levels below. Nested duals are
  // large (they grow geometrically with n), so evaluate() holds it on the stack only up
  // to kStackWorkBytes, and otherwise in a block allocated once per thread (with_work).
  struct NoLevel {};
  template <int K, class S>
  struct LevelWork {
    using R = LevelScalar<K - 1, nesting_depth<S>() + 1>;
    Recursion<R, K - 1> inner;
    Variables<S> v;
    std::array<S, n> x;
    std::array<S, q> w;  // where tau_active<K>
    S a;                 // α_{K-1}
    std::array<S, Structure::alpha_variable_count(K - 1)> a_partials;
    S alpha_bar;
    std::conditional_t<(K >= 2), LevelWork<(K >= 2 ? K - 1 : 1), R>, NoLevel> below;
  };
  static constexpr std::size_t kStackWorkBytes = std::size_t(1) << 20;
  // f(work) with a Work on the stack, or the calling thread's, allocated at its first use.
  template <class Work, class F>
  static void with_work(F&& f) {
    if constexpr (sizeof(Work) <= kStackWorkBytes) {
      Work work;
      f(work);
    } else {
      thread_local const std::unique_ptr<Work> work(new Work);
      f(*work);
    }
  }

  // f() in a frame of its own where the scalars S are large, so that at high order the
  // temporaries of one step are on the stack at a time; inline where S is small, where the call
  // costs more than the frame saves.
  static constexpr std::size_t kInlineScalarBytes = 1024;
  template <class S, class F>
  static void in_own_frame(F&& f) {
    if constexpr (sizeof(S) <= kInlineScalarBytes) {
      f();
    } else {
      call_outlined(f);
    }
  }
  template <class F>
  BACKSTEP_NOINLINE static void call_outlined(F& f) {
    f();
  }

  // Level K (spec step K, code step i = K-1): z_K, w_K, ζ_K, τ_K, ᾱ_K, α_K at scalar S, from
  // the variables' values. S is double (K = n) or nested duals whose every layer
  // differentiates α_K's variables. Level K-1 runs first, one layer deeper, then the rest of
  // level K (finish_level), so that the temporaries of one level are on the stack at a time.
  template <int K, class S>
  void evaluate_level(const Variables<double>& values, const ReferenceDerivatives& yr,
                      LevelWork<K, S>& work, Recursion<S, K>& out) const {
    static_assert(K >= 1 && K <= n, "recursion level out of range");
    if constexpr (K == 1) {
      using R = typename LevelWork<K, S>::R;
      in_own_frame<R>([&] { work.inner.alpha = reference_at<R>(values, yr); });
    } else {
      evaluate_level<K - 1>(values, yr, work.below, work.inner);
    }
    in_own_frame<S>([&] { finish_level<K>(values, work, out); });
  }

  // α_0 = y_r(t) on the duals of level 1.
  template <class R>
  R reference_at(const Variables<double>& values, const ReferenceDerivatives& yr) const {
    R t;
    seed_one(values[Structure::t_index], Structure::alpha_slot(0, Structure::t_index), t);
    return compose_with_derivatives<n>(yr.data(), t);
  }

  // Level K-1's results, evaluated on duals, widened to level K's variables: z_k, τ_{K-1},
  // the z ∂α/∂Θ̂ sums and ϱ̂ rates into `out`; a = α_{K-1} and its partials into `work`.
  template <int K, class S>
  void take_level_below(LevelWork<K, S>& work, Recursion<S, K>& out) const {
    using R = typename LevelWork<K, S>::R;
    const Recursion<R, K - 1>& inner = work.inner;
    constexpr int i = K - 1;
    constexpr int NA = Structure::alpha_variable_count(K - 1);
    using RS = typename R::Scalar;
    static constexpr auto widening = widening_map<K>();
    auto widen = [](const RS& restricted, S& wide) { scatter(restricted, widening, wide); };
    if constexpr (K >= 2) {
      for (int k = 0; k < K - 1; ++k) widen(inner.z[k].v, out.z[k]);
      for (int j = 0; j < q; ++j) {
        if (tau_active<K - 1>(j)) widen(inner.tau[j].v, out.tau[j]);  // τ_{K-1} for now
        if (z_dalpha_active<K - 1>(j)) widen(inner.z_dalpha_dtheta[j].v, out.z_dalpha_dtheta[j]);
      }
      if constexpr (r > 0) {
        for (int k = 0; k < i; ++k)
          if (const int k_rho = Structure::kRhoIndex[k]; k_rho >= 0)
            widen(inner.rho_dot[k_rho].v, out.rho_dot[k_rho]);
      }
    }
    // a = α_{K-1} at S and its partials ∂a/∂v_m (slot[m] ≥ 0) at S.
    widen(inner.alpha.v, work.a);
    for (int j = 0; j < NA; ++j) in_own_frame<S>([&, j] { widen_partial<K>(inner.alpha, j, work.a_partials[j]); });
  }

  template <int K, class S>
  void finish_level(const Variables<double>& values, LevelWork<K, S>& work, Recursion<S, K>& out) const {
    constexpr int i = K - 1;
    constexpr int kPrevious = K - 1;  // a := α_{K-1} is differentiated
    static constexpr std::array<int, kVariables> slot = alpha_slots(kPrevious);

    // v at S: the variables α_K depends on, seeded as the level above differentiates them.
    Variables<S>& v = work.v;
    seed_restricted(values, alpha_slots(K), v);
    take_level_below<K>(work, out);
    const S& a = work.a;
    const auto& a_partials = work.a_partials;
    auto partial = [&a_partials](int m) -> const S& { return a_partials[slot[m]]; };

    // --- plant functions at S ---------------------------------------------------------------
    std::array<S, n>& x = work.x;
    for (int k = 0; k < n; ++k) x[k] = v[Structure::x_offset + k];
    const auto theta_hat = [&v](int j) -> const S& { return v[Structure::theta_offset + j]; };

    // z_K
    S& z = out.z[i];
    detail::assign_sum<-1>(z, x[i], a);

    // w_K = [φ_K; 0] - Σ_{k<K} ∂a/∂x_k F_k  [+ β_{K-1} z_{K-1} e(b_{K-1})]
    // ζ_K = -∂a/∂t - Σ_{k<K} ∂a/∂x_k f_k - Σ_{k∈U,k<K} ∂a/∂ϱ̂_k ϱ̇_k  [+ β_{K-1} z_{K-1}]
    std::array<S, q>& w = work.w;  // where tau_active<K>
    in_own_frame<S>([&] { start_regressor<K>(x, w); });
    static_assert([] {
      for (int k = 0; k < i; ++k)
        if (!Structure::alpha_depends_on(kPrevious, Structure::x_offset + k)) return false;
      return true;
    }(), "α_{K-1} depends on every x_k, k < K-1");
    // ᾱ_K accumulates -ζ_K first (the terms of ζ_K with their signs flipped).
    S& alpha_bar = work.alpha_bar;
    alpha_bar = partial(Structure::t_index);
    if constexpr (K >= 2)
      for (int k = 0; k < i; ++k) in_own_frame<S>([&, k] { add_drift_terms<K>(k, x, a_partials, out, w, alpha_bar); });

    // τ_K = τ_{K-1} + w_K z_K
    for (int j = 0; j < q; ++j)
      if (tau_active<K>(j)) add_or_start_product(out.tau[j], tau_active<K - 1>(j), w[j], z);

    // ᾱ_K = -ζ_K - c_K z_K - w_Kᵀ Θ̂ + (∂a/∂Θ̂) Γ τ_K + Σ_{k=2}^{K-1} z_k (∂α_{k-1}/∂Θ̂) Γ w_K
    detail::add_scaled(alpha_bar, -gains_.c(i), z);
    if (damped_) in_own_frame<S>([&] { add_damping<K>(alpha_bar, z, w, partial); });
    for (int j = 0; j < q; ++j)
      if (tau_active<K>(j)) detail::add_product<-1>(alpha_bar, w[j], theta_hat(j));
    in_own_frame<S>([&] {
      add_gamma_form<K>(
          alpha_bar, [](int j) { return slot[Structure::theta_offset + j] >= 0; },
          [&](int j) -> const S& { return partial(Structure::theta_offset + j); }, out.tau);
    });
    if constexpr (any_z_dalpha_active<K - 1>()) {
      in_own_frame<S>([&] {
        add_gamma_form<K>(
            alpha_bar, [](int j) { return z_dalpha_active<K - 1>(j); },
            [&](int j) -> const S& { return out.z_dalpha_dtheta[j]; }, w);
      });
    }

    divide_by_beta<K>(v, x, alpha_bar, z, out);

    // Σ_{k=2}^{K} z_k ∂α_{k-1}/∂Θ̂, for the levels above
    if constexpr (K >= 2) {
      for (int j = 0; j < q; ++j)
        if (z_dalpha_active<K>(j))
          add_or_start_product(out.z_dalpha_dtheta[j], z_dalpha_active<K - 1>(j), z,
                               partial(Structure::theta_offset + j));
    }
  }

  // α_K = ᾱ_K / β_K, or ϱ̂_K ᾱ_K / β_K with dϱ̂_K/dt = -γ_K s_K ᾱ_K z_K (projected) for unknown b_K.
  template <int K, class S>
  void divide_by_beta(const Variables<S>& v, const std::array<S, n>& x, const S& alpha_bar, const S& z,
                      Recursion<S, K>& out) const {
    constexpr int i = K - 1;
    const S beta = plant_.beta(i, x);
    if constexpr (Structure::is_unknown(i)) {
      constexpr int k = Structure::rho_index(i);
      S numerator;
      detail::assign_product(numerator, v[Structure::rho_offset + k], alpha_bar);
      detail::assign_quotient(out.alpha, numerator, beta);
      detail::assign_product(out.rho_dot[k], alpha_bar, z);
      out.rho_dot[k] *= -gains_.gamma(k) * double(Plant::coefficient_sign[i]);
      // Projected here, so that ζ of the steps above compensates the rate ϱ̂_K really has.
      if (project_rho_) {
        const double rate = value_of(out.rho_dot[k]);
        if (project_rate(value_of(v[Structure::rho_offset + k]), gains_.bounds.rho_min(k),
                         gains_.bounds.rho_max(k), rate) != rate)
          out.rho_dot[k] = S(0.0);
      }
    } else {
      detail::assign_quotient(out.alpha, alpha_bar, beta);
    }
  }

  // w_K = [φ_K; 0] where tau_active<K>, before the terms of the steps below.
  template <int K, class S>
  void start_regressor(const std::array<S, n>& x, std::array<S, q>& w) const {
    const std::array<S, p> phi = plant_.phi(K - 1, x);
    for (int j = 0; j < p; ++j)
      if (tau_active<K>(j)) w[j] = phi[j];
    for (int j = p; j < q; ++j)
      if (tau_active<K>(j)) w[j] = S(0.0);
  }

  // The terms of w_K and ζ_K (into ᾱ_K) from step k < K-1 of the drift: ∂a/∂x_k times
  // φ_k, f_k or the b_k component of F_k, ∂a/∂ϱ̂_k ϱ̇_k, and β_{K-1} z_{K-1} at k = K-2. A
  // function of its own, so that the plant's temporaries of one k live on the stack at a time.
  template <int K, class S, std::size_t NA>
  void add_drift_terms(int k, const std::array<S, n>& x, const std::array<S, NA>& a_d,
                                         const Recursion<S, K>& out, std::array<S, q>& w, S& alpha_bar) const {
    constexpr int i = K - 1;
    static constexpr std::array<int, kVariables> slot = alpha_slots(K - 1);
    auto partial = [&a_d](int m) -> const S& { return a_d[slot[m]]; };
    const S& dadx = partial(Structure::x_offset + k);
    const S beta_k = plant_.beta(k, x);
    S drive;  // β_k x_{k+1}
    detail::assign_product(drive, beta_k, x[k + 1]);
    const std::array<S, p> phi_k = plant_.phi(k, x);
    for (int j = 0; j < p; ++j) {
      if (Structure::theta_first_step(j) > k) continue;  // promised zero
      detail::add_product<-1>(w[j], dadx, phi_k[j]);
    }
    if (const int b = Structure::kBIndex[k]; b >= 0) {
      detail::add_product<-1>(w[b], dadx, drive);  // F_k's b_k component
    } else if (!Structure::is_unknown(k)) {
      detail::add_product(alpha_bar, dadx, drive);  // f_k
    }
    if constexpr (r > 0) {
      if (const int k_rho = Structure::kRhoIndex[k]; k_rho >= 0) {
        const int mr = Structure::rho_offset + k_rho;
        if (slot[mr] >= 0) detail::add_product(alpha_bar, partial(mr), out.rho_dot[k_rho]);
      }
    }
    if constexpr (i >= 1) {
      if (k == i - 1) {
        // β_{K-1} z_{K-1}: cancels b_{K-1} β_{K-1} z_{K-1} z_K
        if constexpr (Structure::kBIndex[i - 1] >= 0) {
          detail::add_product(w[Structure::kBIndex[i - 1]], beta_k, out.z[i - 1]);
        } else if (!Structure::is_unknown(i - 1)) {
          detail::add_product<-1>(alpha_bar, beta_k, out.z[i - 1]);
        }
      }
    }
  }

  // ᾱ_K −= d_K z_K, d_K = κ_w w_KᵀΓw_K + κ_θ (∂a/∂Θ̂)Γ(∂a/∂Θ̂)ᵀ + κ_x Σ_{k<K} (∂a/∂x_k)²
  // (a = α_{K-1}); only the terms whose gain is nonzero are formed.
  template <int K, class S, class Partial>
  void add_damping(S& alpha_bar, const S& z, const std::array<S, q>& w, Partial partial) const {
    constexpr int i = K - 1;
    static constexpr std::array<int, kVariables> slot = alpha_slots(K - 1);
    S d(0.0);
    bool any = false;
    if constexpr (q > 0) {
      auto in_w = [](int j) { return tau_active<K>(j); };
      if (gains_.kappa_w(i) != 0.0) {
        S form(0.0);
        in_own_frame<S>([&] { add_gamma_form<K>(form, in_w, [&](int j) -> const S& { return w[j]; }, w); });
        detail::add_scaled(d, gains_.kappa_w(i), form);
        any = true;
      }
      if (K >= 2 && gains_.kappa_theta(i) != 0.0) {
        std::array<S, q> a_theta;  // ∂a/∂Θ̂ on the entries tau_active<K> (a superset)
        for (int j = 0; j < q; ++j)
          if (tau_active<K>(j))
            a_theta[j] = slot[Structure::theta_offset + j] >= 0
                             ? partial(Structure::theta_offset + j)
                             : S(0.0);
        S form(0.0);
        in_own_frame<S>([&] {
          add_gamma_form<K>(
              form, [](int j) { return slot[Structure::theta_offset + j] >= 0; },
              [&](int j) -> const S& { return a_theta[j]; }, a_theta);
        });
        detail::add_scaled(d, gains_.kappa_theta(i), form);
        any = true;
      }
    }
    if (K >= 2 && gains_.kappa_x(i) != 0.0) {
      S sum(0.0);
      for (int k = 0; k < i; ++k) {
        const S& dadx = partial(Structure::x_offset + k);
        detail::add_product(sum, dadx, dadx);
      }
      detail::add_scaled(d, gains_.kappa_x(i), sum);
      any = true;
    }
    if (any) detail::add_product<-1>(alpha_bar, d, z);
  }

  // out += Σ_j c(j) (Γ in)_j over the j where has_c(j) (a subset of tau_active<K>), reading
  // `in` where tau_active<K>. With a diagonal Γ each term is one scaled product.
  template <int K, class S, class HasC, class C>
  void add_gamma_form(S& out, HasC has_c, C c, const std::array<S, q>& in) const {
    if (gamma_is_diagonal_) {
      for (int j = 0; j < q; ++j)
        if (has_c(j)) detail::add_scaled_product(out, gains_.Gamma(j, j), c(j), in[j]);
      return;
    }
    std::array<S, q> gamma_in;
    in_own_frame<S>([&] { multiply_gamma<K>(in, gamma_in); });
    for (int j = 0; j < q; ++j)
      if (has_c(j)) detail::add_product(out, c(j), gamma_in[j]);
  }

  // out = Γ in, reading only the entries of `in` where tau_active<K>; all of `out` is written.
  template <int K, class S, class Out>
  void multiply_gamma(const std::array<S, q>& in, Out& out) const {
    for (int j = 0; j < q; ++j) {
      S sum(0.0);
      for (int l = 0; l < q; ++l)
        if (tau_active<K>(l)) detail::add_scaled(sum, gains_.Gamma(j, l), in[l]);
      out[j] = sum;
    }
  }

  void validate_gains() const {
    auto fail = [](const std::string& what) {
      throw std::invalid_argument("TuningFunctionController: " + what);
    };
    // NaN is the "not set" value of the required members.
    if (gains_.c.hasNaN()) fail("Gains::c was not set (an entry is NaN)");
    if (gains_.Gamma.hasNaN()) fail("Gains::Gamma was not set (an entry is NaN)");
    if (gains_.gamma.hasNaN()) fail("Gains::gamma was not set (an entry is NaN)");
    const std::string where = "TuningFunctionController: ";
    for (int i = 0; i < n; ++i) checks::require_positive(gains_.c(i), where + "gain c_" + std::to_string(i + 1));
    if (!gains_.Gamma.allFinite()) fail("Gamma must be finite");
    if constexpr (q > 0) {
      const double scale = gains_.Gamma.cwiseAbs().maxCoeff();
      if (scale > 0.0) {
        if (!gains_.Gamma.isApprox(gains_.Gamma.transpose(), 1e-12)) fail("Gamma must be symmetric");
        Eigen::LLT<ThetaMatrix> llt(gains_.Gamma);
        if (llt.info() != Eigen::Success) fail("Gamma must be positive definite (or zero)");
      }
    }
    for (int k = 0; k < r; ++k)
      checks::require_non_negative(gains_.gamma(k), where + "gamma_" + std::to_string(k + 1));
    checks::require_non_negative_entries(gains_.kappa_w, where + "Gains::kappa_w");
    checks::require_non_negative_entries(gains_.kappa_theta, where + "Gains::kappa_theta");
    checks::require_non_negative_entries(gains_.kappa_x, where + "Gains::kappa_x");

    const Bounds& b = gains_.bounds;
    try {
      b.validate();
    } catch (const std::invalid_argument& e) {
      fail(e.what());
    }
    // Yao's projection keeps Θ̃ᵀΓ⁻¹(Γτ − Proj(Γτ)) ≤ 0 only for a diagonal Γ.
    if (b.bounds_theta() && !gains_.Gamma.isDiagonal(0.0))
      fail("Gamma must be diagonal when a bound of Theta is finite (Gains::bounds)");
    // An unknown coefficient's estimate keeps the known sign: its box must exclude 0.
    auto check_sign = [&](const std::string& what, int sign, double lower, double upper) {
      if (!bounds_keep_known_sign(sign, lower, upper))
        fail("Gains::bounds: " + what + " has known sign " + (sign > 0 ? "+" : "-") +
             "; its bounds must lie strictly on that side of 0 (or both be infinite)");
    };
    for (int i = 0; i < n; ++i) {
      if (!Structure::is_unknown(i)) continue;
      const int sign = Plant::coefficient_sign[i];
      const int k = Structure::kRhoIndex[i];
      check_sign(checks::entry("rho", k) + " = 1/b_" + std::to_string(i + 1), sign, b.rho_min(k), b.rho_max(k));
      if (const int j = Structure::kBIndex[i]; j >= 0)
        check_sign(checks::entry("theta", j) + " = b_" + std::to_string(i + 1), sign, b.theta_min(j),
                   b.theta_max(j));
    }
  }

  Plant plant_;
  Reference reference_;
  Gains gains_;
  bool gamma_is_diagonal_ = true;
  bool damped_ = false;         // some κ nonzero
  bool project_theta_ = false;  // some bound of Θ̂ finite
  bool project_rho_ = false;    // some bound of ϱ̂ finite
};

}  // namespace backstep
