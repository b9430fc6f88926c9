// The thesis' illustrative example (2.66), a second-order plant in the class:
//     ẋ1 = x2 + a1 x1²,   ẋ2 = u + a2 x2,   θ = [a1, a2] unknown (a1 = 1, a2 = 2 in the thesis).
#pragma once

#include <array>

namespace backstep::examples {

struct ThesisExample266 {
  static constexpr int n = 2;
  static constexpr int p = 2;
  static constexpr std::array<int, n> coefficient_sign{0, 0};
  static constexpr std::array<int, p> theta_first_step{0, 1};
  template <class S>
  S beta(int /*i*/, const std::array<S, n>& /*x*/) const {
    return S(1.0);
  }
  template <class S>
  std::array<S, p> phi(int i, const std::array<S, n>& x) const {
    if (i == 0) return {x[0] * x[0], S(0.0)};
    return {S(0.0), x[1]};
  }
};

}  // namespace backstep::examples
