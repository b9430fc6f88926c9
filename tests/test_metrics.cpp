// Tracking metrics on synthetic error signals with known answers.
#include "backstep/sim/metrics.hpp"

#include <cmath>

#include <gtest/gtest.h>

namespace backstep::sim {
namespace {

TEST(TrackingMetrics, SineErrorHasRmsAmplitudeOverRootTwo) {
  TrackingMetrics m;
  const int n = 100000;
  for (int k = 0; k <= n; ++k) {
    const double t = 2.0 * M_PI * k / n;
    m.add(t, 0.3 * std::sin(t));
  }
  EXPECT_NEAR(m.rms(), 0.3 / std::sqrt(2.0), 1e-5);
  EXPECT_NEAR(m.max_abs(), 0.3, 1e-9);
  EXPECT_NEAR(m.final_abs(), 0.0, 1e-12);
  EXPECT_TRUE(std::isnan(m.settling_time()));
}

TEST(TrackingMetrics, SettlingTimeIsTheLastExitFromTheBand) {
  // e(t) = e^{-t} cos(10 t) sampled every 1 ms; band 0.02.
  TrackingMetrics m(0.02);
  double last_outside = 0.0;
  for (int k = 0; k <= 10000; ++k) {
    const double t = 1e-3 * k;
    const double e = std::exp(-t) * std::cos(10.0 * t);
    if (std::abs(e) > 0.02) last_outside = t;
    m.add(t, e);
  }
  EXPECT_DOUBLE_EQ(m.settling_time(), last_outside);
  // The envelope e^{-t} crosses 0.02 at t = ln 50 ≈ 3.91 s; the last peak above it is before.
  EXPECT_GT(m.settling_time(), 3.3);
  EXPECT_LT(m.settling_time(), std::log(50.0));
}

TEST(TrackingMetrics, SettlingTimeIsZeroWhenNeverOutsideAndRmsOfConstant) {
  TrackingMetrics m(1.0);
  for (int k = 0; k < 10; ++k) m.add(k, -0.5);
  EXPECT_EQ(m.settling_time(), 0.0);
  EXPECT_DOUBLE_EQ(m.rms(), 0.5);
  EXPECT_DOUBLE_EQ(m.max_abs(), 0.5);
  EXPECT_EQ(m.samples(), 10u);
}

TEST(TrackingMetrics, RejectsSamplesOutOfTimeOrder) {
  TrackingMetrics m;
  m.add(1.0, 0.0);
  EXPECT_THROW(m.add(0.5, 0.0), std::invalid_argument);
}

TEST(Quantile, InterpolatesBetweenOrderStatistics) {
  EXPECT_DOUBLE_EQ(quantile({3.0, 1.0, 2.0}, 0.5), 2.0);
  EXPECT_DOUBLE_EQ(quantile({1.0, 2.0, 3.0, 4.0}, 0.5), 2.5);
  EXPECT_DOUBLE_EQ(quantile({1.0, 2.0, 3.0, 4.0, 5.0}, 0.95), 4.8);
  EXPECT_DOUBLE_EQ(quantile({7.0}, 0.95), 7.0);
  EXPECT_TRUE(std::isnan(quantile({}, 0.5)));
}

}  // namespace
}  // namespace backstep::sim
