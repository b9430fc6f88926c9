// The generated chain controllers of n = 7 and 8 equal the dual path at 1000 random states, as
// test_generated_controller checks n = 2..6.
// The comparison runs on a thread with an 8 MiB stack, the default of most platforms' threads:
// the dual path must fit in it at these orders (its working set lives on the heap there).
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdio>
#include <random>
#include <string>
#include <stdexcept>

#include <pthread.h>

#include <gtest/gtest.h>

#include "backstep/codegen/generated_controller.hpp"
#include "backstep/reference.hpp"
#include "backstep/tuning_controller.hpp"
#include "test_plants.hpp"

#include "Chain7Law.hpp"
#include "Chain8Law.hpp"

namespace backstep {
namespace {

constexpr std::size_t kThreadStackBytes = std::size_t{8} << 20;

template <class F>
void on_thread_with_an_8_mib_stack(F& f) {
  pthread_attr_t attributes;
  pthread_attr_init(&attributes);
  ASSERT_EQ(pthread_attr_setstacksize(&attributes, kThreadStackBytes), 0);
  pthread_t thread;
  auto trampoline = [](void* argument) -> void* {
    (*static_cast<F*>(argument))();
    return nullptr;
  };
  ASSERT_EQ(pthread_create(&thread, &attributes, trampoline, &f), 0);
  pthread_attr_destroy(&attributes);
  pthread_join(thread, nullptr);
}

template <class Law, int N>
double worst_difference(unsigned seed, int& overflows) {
  using Plant = test::ParametricChain<N>;
  using Dual = TuningFunctionController<Plant, SineReference>;
  const SineReference reference{0.01, 1.3, 0.2, 0.0};
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0), gain(0.5, 2.0), time(0.0, 5.0);
  typename Dual::Gains gains;
  for (int i = 0; i < N; ++i) gains.c(i) = gain(rng);
  gains.Gamma.setZero();
  for (int j = 0; j < N; ++j) gains.Gamma(j, j) = gain(rng);
  const Dual dual(Plant{}, reference, gains);
  const codegen::GeneratedController<Law, Plant, SineReference> generated(Plant{}, reference, gains);
  double worst = 0.0;
  // Where the dual path overflows (±inf, or NaN from inf - inf), the generated law must too.
  auto compare = [&worst, &overflows](double g, double d) {
    if (!std::isfinite(d)) {
      ++overflows;
      if (!(g == d || (std::isnan(g) && std::isnan(d)))) worst = INFINITY;
      return;
    }
    worst = std::max(worst, std::isfinite(g) ? std::abs(g - d) / std::max(1.0, std::abs(d)) : INFINITY);
  };
  for (int sample = 0; sample < 1000; ++sample) {
    // Small states and estimates on a small reference: the law of these orders is huge almost
    // everywhere else (at states of [-1, 1], or even at z_i = 0.1, u reaches 1e35..1e125 as a
    // sum of far larger terms, and neither path keeps a significant digit).
    const double t = time(rng);
    typename Dual::StateVector x;
    typename Dual::ThetaVector theta_hat;
    for (int i = 0; i < N; ++i) x(i) = 0.01 * u(rng);
    for (int j = 0; j < N; ++j) theta_hat(j) = 0.1 * u(rng);
    const auto d = dual.evaluate(x, theta_hat, {}, t);
    const auto g = generated.evaluate(x, theta_hat, {}, t);
    compare(g.u, d.u);
    for (int j = 0; j < N; ++j) compare(g.theta_hat_dot(j), d.theta_hat_dot(j));
    for (int i = 0; i < N; ++i) compare(g.z(i), d.z(i));
  }
  return worst;
}

constexpr double kTolerance = 1e-12;

TEST(GeneratedController, EqualsTheDualPathOnTheChainsOfOrder7And8) {
  double worst7 = 0.0, worst8 = 0.0;
  int overflows7 = 0, overflows8 = 0;
  auto body = [&] {
    worst7 = worst_difference<backstep_generated::Chain7Law, 7>(7, overflows7);
    worst8 = worst_difference<backstep_generated::Chain8Law, 8>(8, overflows8);
  };
  on_thread_with_an_8_mib_stack(body);
  EXPECT_LE(worst7, kTolerance);
  EXPECT_LE(worst8, kTolerance);
  RecordProperty("worst_relative_difference_n7", std::to_string(worst7));
  RecordProperty("worst_relative_difference_n8", std::to_string(worst8));
  std::printf("worst relative difference: n = 7 %.3e, n = 8 %.3e (outputs where both overflow: %d, %d)\n",
              worst7, worst8, overflows7, overflows8);
  EXPECT_LT(overflows7 + overflows8, 1000) << "most outputs overflow: the comparison says little";
}

}  // namespace
}  // namespace backstep
