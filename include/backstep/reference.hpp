// Reference signals y_r(t) written as templates on the scalar type, so that evaluating them on
// (nested) dual numbers in t yields their exact derivatives to any order the controller needs.
//
// Every reference provides   template <class S> S operator()(const S& t) const;
// reference_derivatives<K>(ref, t) returns y_r, ẏ_r, ..., y_r^(K) at a double t.
#pragma once

#include <array>
#include <cmath>
#include <stdexcept>
#include <string>
#include <utility>
#include <variant>
#include <vector>

#include "backstep/dual.hpp"

namespace backstep {

/// y_r(t) = value.
struct ConstantReference {
  double value = 0.0;
  template <class S>
  S operator()(const S& /*t*/) const {
    return S(value);
  }
  template <int K>
  std::array<double, K + 1> derivatives(double /*t*/) const {
    std::array<double, K + 1> out{};
    out[0] = value;
    return out;
  }
};

/// y_r(t) = offset + amplitude · sin(frequency · t + phase); frequency in rad/s.
struct SineReference {
  double amplitude = 1.0;
  double frequency = 1.0;  // rad/s
  double phase = 0.0;      // rad
  double offset = 0.0;
  template <class S>
  S operator()(const S& t) const {
    using std::sin;
    return offset + amplitude * sin(frequency * t + phase);
  }
  /// y^(k) = A ω^k sin(ωt + φ + kπ/2), from one sine and one cosine.
  template <int K>
  std::array<double, K + 1> derivatives(double t) const {
    const double angle = frequency * t + phase;
    const double sine = std::sin(angle), cosine = std::cos(angle);
    std::array<double, K + 1> out{};
    double scale = amplitude;
    for (int k = 0; k <= K; ++k, scale *= frequency) {
      switch (k % 4) {
        case 0: out[k] = scale * sine; break;
        case 1: out[k] = scale * cosine; break;
        case 2: out[k] = -scale * sine; break;
        default: out[k] = -scale * cosine; break;
      }
    }
    out[0] += offset;
    return out;
  }
};

/// y_r(t) = Σ_k coefficients[k] t^k (Horner's scheme).
struct PolynomialReference {
  std::vector<double> coefficients;  // constant term first
  template <class S>
  S operator()(const S& t) const {
    S y(0.0);
    for (auto it = coefficients.rbegin(); it != coefficients.rend(); ++it) y = y * t + *it;
    return y;
  }
};

/// A step of height `amplitude` at t = start_time, passed through the critically damped
/// prefilter ω^m / (s + ω)^m (all m poles at -ω), from rest:
///     y_r(t) = amplitude · (1 - e^{-ωτ} Σ_{k<m} (ωτ)^k / k!),   τ = t - start_time ≥ 0.
/// Its first m-1 derivatives are continuous, so a controller of order n needs m ≥ n + 1
/// (y_r^(n) continuous). y_r reaches 98 % of the step at ωτ ≈ 12.03 for m = 6.
struct FilteredStepReference {
  double amplitude = 1.0;
  double bandwidth = 1.0;  // ω, rad/s
  int order = 6;           // m
  double start_time = 0.0;

  FilteredStepReference() = default;
  FilteredStepReference(double amplitude_, double bandwidth_, int order_, double start_time_ = 0.0)
      : amplitude(amplitude_), bandwidth(bandwidth_), order(order_), start_time(start_time_) {
    if (!(bandwidth > 0.0) || !std::isfinite(bandwidth))
      throw std::invalid_argument("FilteredStepReference: bandwidth must be positive and finite");
    if (order < 1 || order > kMaxOrder)
      throw std::invalid_argument("FilteredStepReference: order must be in [1, 32]");
  }

  template <class S>
  S operator()(const S& t) const {
    using std::exp;
    if (t <= start_time) return S(0.0);
    const S s = bandwidth * (t - start_time);
    // Σ_{k<m} s^k / k! by Horner: (((s/(m-1) + 1) s/(m-2) + 1) ...) s/1 + 1
    S partial_sum(1.0);
    for (int k = order - 1; k >= 1; --k) partial_sum = partial_sum * s / double(k) + 1.0;
    return amplitude * (1.0 - exp(-s) * partial_sum);
  }
  /// Closed form: for k ≥ 1, d^k/ds^k of 1 - e^{-s} Σ_{j<m} s^j/j! is e^{-s} p_k(s) with
  /// p_1 = s^{m-1}/(m-1)! and p_{k+1} = p_k' - p_k; y^(k) = A ω^k e^{-s} p_k(s).
  template <int K>
  std::array<double, K + 1> derivatives(double t) const {
    std::array<double, K + 1> out{};
    if (t <= start_time) return out;
    const double s = bandwidth * (t - start_time);
    out[0] = (*this)(t);
    std::array<double, kMaxOrder> poly{};  // p_k, degree m-1, constant term first
    double factorial = 1.0;
    for (int j = 2; j < order; ++j) factorial *= j;
    poly[order - 1] = 1.0 / factorial;
    const double decay = std::exp(-s);
    double scale = amplitude * bandwidth;
    for (int k = 1; k <= K; ++k, scale *= bandwidth) {
      double value = 0.0;
      for (int j = order - 1; j >= 0; --j) value = value * s + poly[j];
      out[k] = scale * decay * value;
      // p <- p' - p
      for (int j = 0; j < order; ++j) poly[j] = (j + 1 < order ? (j + 1) * poly[j + 1] : 0.0) - poly[j];
    }
    return out;
  }

  static constexpr int kMaxOrder = 32;
};

namespace detail {
// K nested one-directional duals in t: TimeJet<K>::type carries d^K/dt^K.
template <int K>
struct TimeJet {
  using type = Dual<typename TimeJet<K - 1>::type, 1>;
};
template <>
struct TimeJet<0> {
  using type = double;
};

template <int K>
typename TimeJet<K>::type seed_time(double t) {
  if constexpr (K == 0) {
    return t;
  } else {
    return TimeJet<K>::type::variable(seed_time<K - 1>(t), 0);
  }
}

// Entry (d/dt)^k of a K-jet, k ≤ K: the path "derivative k times, then values".
template <int K>
double jet_derivative(const typename TimeJet<K>::type& y, int k) {
  if constexpr (K == 0) {
    (void)k;
    return y;
  } else {
    return k == 0 ? jet_derivative<K - 1>(y.v, 0) : jet_derivative<K - 1>(y.derivative(0), k - 1);
  }
}
}  // namespace detail

/// y_r(t), ..., y_r^(K)(t) by nested one-directional dual numbers in t (any reference).
template <int K, class Reference>
std::array<double, K + 1> reference_derivatives_by_jets(const Reference& reference, double t) {
  const auto y = reference(detail::seed_time<K>(t));
  std::array<double, K + 1> out{};
  for (int k = 0; k <= K; ++k) out[k] = detail::jet_derivative<K>(y, k);
  return out;
}

template <class Reference, int K, class = void>
struct has_closed_form_derivatives : std::false_type {};
template <class Reference, int K>
struct has_closed_form_derivatives<
    Reference, K, std::void_t<decltype(std::declval<const Reference&>().template derivatives<K>(0.0))>>
    : std::true_type {};

/// y_r(t), ẏ_r(t), ..., y_r^(K)(t), exactly: by the reference's closed form when it has one,
/// else by nested dual numbers in t.
template <int K, class Reference>
std::array<double, K + 1> reference_derivatives(const Reference& reference, double t) {
  if constexpr (has_closed_form_derivatives<Reference, K>::value) {
    return reference.template derivatives<K>(t);
  } else {
    return reference_derivatives_by_jets<K>(reference, t);
  }
}

/// y(t) on a (nested) dual t from the derivatives y^(0..K) at value_of(t), by the chain rule:
/// the derivative part of y(t) is y'(t.v) t.d, recursively. Lets the controller use a
/// reference's closed-form derivatives at every nesting depth.
template <int K, class S>
S compose_with_derivatives(const double* derivatives, const S& t) {
  if constexpr (!is_dual<S>::value) {
    (void)t;
    return S(derivatives[0]);
  } else {
    static_assert(K >= 1, "compose_with_derivatives: too few derivatives for this nesting depth");
    using T = typename S::Scalar;
    return detail::chain(t, compose_with_derivatives<K, T>(derivatives, t.v),
                         compose_with_derivatives<K - 1, T>(derivatives + 1, t.v));
  }
}

/// A reference chosen at run time among the kinds above. Still a template on the scalar.
class AnyReference {
 public:
  using Variant =
      std::variant<ConstantReference, SineReference, PolynomialReference, FilteredStepReference>;
  AnyReference() = default;
  template <class R, std::enable_if_t<std::is_constructible_v<Variant, R>, int> = 0>
  AnyReference(R reference) : reference_(std::move(reference)) {}  // NOLINT(runtime/explicit)

  template <class S>
  S operator()(const S& t) const {
    return std::visit([&t](const auto& r) { return r(t); }, reference_);
  }
  template <int K>
  std::array<double, K + 1> derivatives(double t) const {
    return std::visit([t](const auto& r) { return reference_derivatives<K>(r, t); }, reference_);
  }
  const Variant& variant() const { return reference_; }

 private:
  Variant reference_{ConstantReference{}};
};

}  // namespace backstep
