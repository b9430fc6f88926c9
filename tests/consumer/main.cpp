// Describes the thesis example (2.66) as a plant and evaluates its controller once; exits 0
// when the control and update laws come out finite and the errors vanish where they must.
#include <array>
#include <cmath>
#include <cstdio>

#include <backstep/backstep.hpp>

struct Example {
  static constexpr int n = 2, p = 2;
  static constexpr std::array<int, n> coefficient_sign{0, 0};
  template <class S>
  S beta(int, const std::array<S, n>&) const { return S(1.0); }
  template <class S>
  std::array<S, p> phi(int i, const std::array<S, n>& x) const {
    if (i == 0) return {x[0] * x[0], S(0.0)};
    return {S(0.0), x[1]};
  }
};

int main() {
  using Controller = backstep::TuningFunctionController<Example, backstep::SineReference>;
  Controller::Gains gains;
  gains.c << 1.0, 1.0;
  gains.Gamma.setIdentity();
  const Controller controller(Example{}, backstep::SineReference{1.0, 2.0, 0.0, 0.0}, gains);
  const auto out = controller.evaluate(Controller::StateVector(0.0, 2.0), Controller::ThetaVector::Zero(), {}, 0.0);
  std::printf("u = %g, z = (%g, %g)\n", out.u, out.z(0), out.z(1));
  // At t = 0: y_r = 0, ẏ_r = 2, so z1 = 0 and z2 = x2 - ẏ_r = 0.
  const bool ok = std::isfinite(out.u) && out.z.norm() < 1e-15;
  return ok ? 0 : 1;
}
