// Plants in the strict-feedback class used by several tests (spec numbering in comments).
#pragma once

#include <array>
#include <cmath>

#include "backstep/examples/thesis_example_266.hpp"

namespace backstep::test {

/// Thesis example (2.66): ẋ1 = x2 + a1 x1², ẋ2 = u + a2 x2; θ = [a1, a2].
using ThesisExample = examples::ThesisExample266;

/// EHSS-shaped 5th-order plant: unknown b3 and b5 (positive), β3 = √(Ps − k x3).
///   ẋ1 = x2,  ẋ2 = x3 + θ1 x1² + θ2 x2²,  ẋ3 = b3 β3 x4 + θ3 x2 + θ4 x3,
///   ẋ4 = x5,  ẋ5 = b5 u + θ5 x4 + θ6 x5.
struct EhssShaped {
  static constexpr int n = 5;
  static constexpr int p = 6;
  static constexpr std::array<int, n> coefficient_sign{0, 0, +1, 0, +1};
  static constexpr std::array<int, p> theta_first_step{1, 1, 2, 2, 4, 4};
  double supply = 4.0;  // Ps
  double k = 1.0;
  template <class S>
  S beta(int i, const std::array<S, n>& x) const {
    using std::sqrt;
    return i == 2 ? sqrt(supply - k * x[2]) : S(1.0);
  }
  template <class S>
  std::array<S, p> phi(int i, const std::array<S, n>& x) const {
    const S o(0.0);
    switch (i) {
      case 1: return {x[0] * x[0], x[1] * x[1], o, o, o, o};
      case 2: return {o, o, x[1], x[2], o, o};
      case 4: return {o, o, o, o, x[3], x[4]};
      default: return {o, o, o, o, o, o};
    }
  }
};

/// 4th-order plant with unknown b1 (+), b2 (−), b4 (+) and state-dependent β_i, φ_i everywhere.
struct FourthOrderUnknown {
  static constexpr int n = 4;
  static constexpr int p = 3;
  static constexpr std::array<int, n> coefficient_sign{+1, -1, 0, +1};
  template <class S>
  S beta(int i, const std::array<S, n>& x) const {
    using std::cos;
    using std::exp;
    using std::sin;
    switch (i) {
      case 0: return 2.0 + sin(x[0]);
      case 1: return 1.5 + 0.5 * cos(x[0] * x[1]);
      case 2: return exp(0.2 * x[2]) + 0.1 * x[0] * x[0];
      default: return 1.0 + 0.1 * x[3] * x[3] + 0.05 * x[1] * x[1];
    }
  }
  template <class S>
  std::array<S, p> phi(int i, const std::array<S, n>& x) const {
    using std::sin;
    switch (i) {
      case 0: return {x[0] * x[0], S(0.0), sin(x[0])};
      case 1: return {x[0] * x[1], x[1], S(0.0)};
      case 2: return {S(0.0), x[2] * x[1], x[0] * x[2] * x[2]};
      default: return {sin(x[3]) * x[0], x[2], x[3]};
    }
  }
};

/// Chain of integrators with one unknown parameter per step: ẋ_i = x_{i+1} + θ_i sin(x_i).
template <int N>
struct ParametricChain {
  static constexpr int n = N;
  static constexpr int p = N;
  static constexpr std::array<int, n> coefficient_sign{};
  static constexpr std::array<int, p> theta_first_step = [] {
    std::array<int, p> s{};
    for (int j = 0; j < p; ++j) s[j] = j;
    return s;
  }();
  template <class S>
  S beta(int /*i*/, const std::array<S, n>& /*x*/) const {
    return S(1.0);
  }
  template <class S>
  std::array<S, p> phi(int i, const std::array<S, n>& x) const {
    using std::sin;
    std::array<S, p> out;  // not out{}: that zero-fills every nested layer of a dual
    out.fill(S(0.0));
    out[i] = sin(x[i]);
    return out;
  }
};

}  // namespace backstep::test
