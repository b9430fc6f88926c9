// A plant that branches on its state (a comparison the generator decides at its trace point and
// guards): β_2 = √(x1 + 1) where x1 + 1 > 0, else 1.
#pragma once

#include <array>
#include <cmath>

namespace backstep::test {

struct GuardedPlant {
  static constexpr int n = 3;
  static constexpr int p = 2;
  static constexpr std::array<int, n> coefficient_sign{0, 0, 0};
  template <class S>
  S beta(int i, const std::array<S, n>& x) const {
    using std::sqrt;
    if (i != 1) return S(1.0);
    const S margin = x[0] + 1.0;
    if (margin > 0.0) return sqrt(margin);
    return S(1.0);
  }
  template <class S>
  std::array<S, p> phi(int i, const std::array<S, n>& x) const {
    using std::tanh;
    switch (i) {
      case 0: return {x[0] * x[0], S(0.0)};
      case 2: return {S(0.0), tanh(x[2]) * x[1]};
      default: return {S(0.0), S(0.0)};
    }
  }
};

}  // namespace backstep::test
