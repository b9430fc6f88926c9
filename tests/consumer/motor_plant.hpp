// The consumer's own plant: a motor driving a load through a flexible-free shaft, with
// unknown viscous and tanh-shaped Coulomb friction and an unknown torque constant (b_3 > 0):
//     ẋ1 = x2,   ẋ2 = x3 + θ1 x2 + θ2 tanh(5 x2),   ẋ3 = b3 (1 + 0.1 x1²) u + θ3 x3.
#pragma once

#include <array>
#include <cmath>

namespace consumer {

struct MotorPlant {
  static constexpr int n = 3;
  static constexpr int p = 3;
  static constexpr std::array<int, n> coefficient_sign{0, 0, +1};
  static constexpr std::array<int, p> theta_first_step{1, 1, 2};
  template <class S>
  S beta(int i, const std::array<S, n>& x) const {
    return i == 2 ? 1.0 + 0.1 * x[0] * x[0] : S(1.0);
  }
  template <class S>
  std::array<S, p> phi(int i, const std::array<S, n>& x) const {
    using std::tanh;
    const S o(0.0);
    switch (i) {
      case 1: return {x[1], tanh(5.0 * x[1]), o};
      case 2: return {o, o, x[2]};
      default: return {o, o, o};
    }
  }
};

}  // namespace consumer
