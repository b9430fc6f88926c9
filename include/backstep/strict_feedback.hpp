// What a parametric strict-feedback plant description provides, and what the library derives
// from it (sizes, parameter layout, which variables each stabilizing function depends on).
//
// The plant class (steps are 0-based here: code step i is step i+1 of the spec):
//     ẋ_i = b_i β_i(x_0..x_i) x_{i+1} + φ_i(x_0..x_i)ᵀ θ,   i = 0..n-1,   x_n := u
//
// A plant description is a class with
//     static constexpr int n;                              // order
//     static constexpr int p;                              // number of unknown parameters θ
//     static constexpr std::array<int, n> coefficient_sign; // 0: b_i known (absorbed in β_i, b_i = 1)
//                                                           // +1/-1: b_i unknown, of that sign
//     template <class S> S beta(int i, const std::array<S, n>& x) const;            // β_i
//     template <class S> std::array<S, p> phi(int i, const std::array<S, n>& x) const; // φ_i
// and optionally
//     static constexpr std::array<int, p> theta_first_step; // smallest i with φ_i,j ≢ 0
// β_i and φ_i may read only x_0..x_i. They are templates on the scalar S so that the controller
// can evaluate them on (nested) dual numbers; write them with `using std::sqrt;` etc.
// `theta_first_step` is a promise about structure (φ_i,j ≡ 0 for i < theta_first_step[j]) that
// lets the controller skip derivatives that are identically zero; omit it to promise nothing.
#pragma once

#include <array>
#include <type_traits>

#include <Eigen/Core>

namespace backstep {

/// A measurement selection (one flag per state: has a sensor) that reads all N states.
template <int N>
constexpr std::array<bool, N> every_state() {
  std::array<bool, N> all{};
  for (auto& entry : all) entry = true;
  return all;
}

namespace detail {
template <class Plant, class = void>
struct has_theta_first_step : std::false_type {};
template <class Plant>
struct has_theta_first_step<Plant, std::void_t<decltype(Plant::theta_first_step)>>
    : std::true_type {};
}  // namespace detail

/// Sizes and index maps derived from a plant description. All members are compile-time.
///
/// Extended parameter vector Θ = [θ; (b_k)_{k∈U'}] (size q), estimated with tuning functions;
/// ϱ_k = 1/b_k for k ∈ U (size r), estimated by a plain Lyapunov update. U = steps with unknown
/// b_k, U' = U without the last step.
///
/// The controller differentiates with respect to the variable vector
///     v = [x (n) | Θ̂ (q) | ϱ̂ (r) | t]   of size kVariables.
template <class Plant>
struct StrictFeedbackStructure {
  static constexpr int n = Plant::n;
  static constexpr int p = Plant::p;
  static_assert(n >= 1, "plant order n must be >= 1");
  static_assert(p >= 0, "number of parameters p must be >= 0");
  // The law multiplies by the sign, so any other value would silently scale it.
  static_assert([] {
    for (int i = 0; i < n; ++i)
      if (Plant::coefficient_sign[i] < -1 || Plant::coefficient_sign[i] > 1) return false;
    return true;
  }(), "coefficient_sign entries must be -1, 0 or +1 "
        "(0: b_i known; +1/-1: b_i unknown, of that sign)");

  static constexpr bool is_unknown(int i) { return Plant::coefficient_sign[i] != 0; }

  /// r = |U|.
  static constexpr int r = [] {
    int count = 0;
    for (int i = 0; i < n; ++i) count += is_unknown(i) ? 1 : 0;
    return count;
  }();
  /// q = p + |U'|.
  static constexpr int q = p + r - (is_unknown(n - 1) ? 1 : 0);

  /// Index of ϱ_i in ϱ̂ (size r), or -1 when b_i is known.
  static constexpr int rho_index(int i) {
    int index = 0;
    for (int k = 0; k < i; ++k) index += is_unknown(k) ? 1 : 0;
    return is_unknown(i) ? index : -1;
  }
  /// Index of b_i in Θ (size q), or -1 when b_i is known or i = n-1.
  static constexpr int b_index(int i) {
    return (is_unknown(i) && i < n - 1) ? p + rho_index(i) : -1;
  }
  /// The same maps as tables (constant loads, which the optimizer folds through loops).
  static constexpr std::array<int, n> kRhoIndex = [] {
    std::array<int, n> table{};
    for (int i = 0; i < n; ++i) table[i] = rho_index(i);
    return table;
  }();
  static constexpr std::array<int, n> kBIndex = [] {
    std::array<int, n> table{};
    for (int i = 0; i < n; ++i) table[i] = b_index(i);
    return table;
  }();

  /// Step at which θ_j first enters (0 when the plant promises nothing).
  static constexpr int theta_first_step(int j) {
    if constexpr (detail::has_theta_first_step<Plant>::value) {
      return Plant::theta_first_step[j];
    } else {
      (void)j;
      return 0;
    }
  }

  // ---- variable vector v = [x | Θ̂ | ϱ̂ | t] ----
  static constexpr int kVariables = n + q + r + 1;
  static constexpr int x_offset = 0;
  static constexpr int theta_offset = n;
  static constexpr int rho_offset = n + q;
  static constexpr int t_index = n + q + r;

  /// Does α_k (spec numbering, α_0 = y_r, k = 0..n-1) depend on variable m of v?
  /// α_k reads x_0..x_{k-1}, the θ_j entering steps < k, the b_i of steps i < k-1, the ϱ_i of
  /// steps i < k, and t. Everything else has an identically zero partial derivative.
  static constexpr bool alpha_depends_on(int k, int m) {
    if (m == t_index) return true;
    if (m < theta_offset) return m < k;
    if (m < rho_offset) {
      const int j = m - theta_offset;
      if (j < p) return theta_first_step(j) < k;
      for (int i = 0; i + 1 < k; ++i)
        if (b_index(i) == j) return true;
      return false;
    }
    for (int i = 0; i < k; ++i)
      if (rho_index(i) == m - rho_offset) return true;
    return false;
  }
  /// Number of variables α_k depends on: the size of the dual number that differentiates it.
  static constexpr int alpha_variable_count(int k) {
    int count = 0;
    for (int m = 0; m < kVariables; ++m) count += alpha_depends_on(k, m) ? 1 : 0;
    return count;
  }
  /// For α_k: slot of variable m among its active variables, or -1.
  static constexpr int alpha_slot(int k, int m) {
    if (!alpha_depends_on(k, m)) return -1;
    int slot = 0;
    for (int j = 0; j < m; ++j) slot += alpha_depends_on(k, j) ? 1 : 0;
    return slot;
  }
};

/// Has `value` the known sign `sign` (+1 or −1) of an unknown virtual-control coefficient? 0 has
/// neither sign. 1/b has b's sign, so the rule serves b, ϱ = 1/b and their estimates alike.
inline bool has_known_sign(int sign, double value) { return sign > 0 ? value > 0.0 : value < 0.0; }

/// The first step i (0-based) with an unknown b_i whose entry of `values` (size r, indexed as ϱ
/// and b are, by StrictFeedbackStructure::kRhoIndex) lacks b_i's known sign; −1 if none does.
template <class Plant, class Values>
int first_step_without_its_sign(const Values& values) {
  using Structure = StrictFeedbackStructure<Plant>;
  for (int i = 0; i < Structure::n; ++i)
    if (Structure::is_unknown(i) &&
        !has_known_sign(Plant::coefficient_sign[i], values(Structure::kRhoIndex[i])))
      return i;
  return -1;
}

/// True parameters of a plant in the class: θ and the unknown coefficients b_k, k ∈ U
/// (in the order of the steps).
template <class Plant>
struct StrictFeedbackParameters {
  using Structure = StrictFeedbackStructure<Plant>;
  Eigen::Matrix<double, Structure::p, 1> theta;
  Eigen::Matrix<double, Structure::r, 1> b;

  /// Θ = [θ; (b_k)_{k∈U'}], the vector the tuning functions estimate.
  Eigen::Matrix<double, Structure::q, 1> extended_theta() const {
    Eigen::Matrix<double, Structure::q, 1> Theta;
    Theta.template head<Structure::p>() = theta;
    for (int i = 0; i < Structure::n; ++i)
      if (Structure::kBIndex[i] >= 0) Theta(Structure::kBIndex[i]) = b(Structure::kRhoIndex[i]);
    return Theta;
  }
  /// ϱ_k = 1/b_k, k ∈ U.
  Eigen::Matrix<double, Structure::r, 1> rho() const { return b.cwiseInverse(); }

  /// The parameters a controller believes: θ and b_k (k ∈ U') from Θ̂, b_n = 1/ϱ̂_n when b_n
  /// is unknown (its only estimate).
  static StrictFeedbackParameters from_estimates(const Eigen::Matrix<double, Structure::q, 1>& theta_hat,
                                                 const Eigen::Matrix<double, Structure::r, 1>& rho_hat) {
    StrictFeedbackParameters parameters;
    parameters.theta = theta_hat.template head<Structure::p>();
    for (int i = 0; i < Structure::n; ++i) {
      if (Structure::kRhoIndex[i] < 0) continue;
      parameters.b(Structure::kRhoIndex[i]) = Structure::kBIndex[i] >= 0
                                                  ? theta_hat(Structure::kBIndex[i])
                                                  : 1.0 / rho_hat(Structure::kRhoIndex[i]);
    }
    return parameters;
  }
};

/// The plant's vector field ẋ for input u, with the true parameters, at scalar S (double, or
/// duals for its derivatives): the closed loop of a plant exactly in the class (tests, matched
/// simulations, the Kalman filter's model).
template <class Plant, class S>
std::array<S, Plant::n> strict_feedback_vector_field(const Plant& plant,
                                                      const StrictFeedbackParameters<Plant>& parameters,
                                                      const std::array<S, Plant::n>& x, double u) {
  using Structure = StrictFeedbackStructure<Plant>;
  constexpr int n = Plant::n;
  std::array<S, n> xdot;
  for (int i = 0; i < n; ++i) {
    const S next = (i + 1 < n) ? x[i + 1] : S(u);
    const double b = Structure::is_unknown(i) ? parameters.b(Structure::kRhoIndex[i]) : 1.0;
    const std::array<S, Plant::p> phi = plant.phi(i, x);
    S drift(0.0);
    for (int j = 0; j < Plant::p; ++j) drift += phi[j] * parameters.theta(j);
    xdot[i] = b * plant.beta(i, x) * next + drift;
  }
  return xdot;
}
template <class Plant>
Eigen::Matrix<double, Plant::n, 1> strict_feedback_vector_field(
    const Plant& plant, const StrictFeedbackParameters<Plant>& parameters,
    const Eigen::Matrix<double, Plant::n, 1>& x, double u) {
  constexpr int n = Plant::n;
  std::array<double, n> xs{};
  for (int i = 0; i < n; ++i) xs[i] = x(i);
  const std::array<double, n> xdot = strict_feedback_vector_field(plant, parameters, xs, u);
  Eigen::Matrix<double, n, 1> out;
  for (int i = 0; i < n; ++i) out(i) = xdot[i];
  return out;
}

}  // namespace backstep
