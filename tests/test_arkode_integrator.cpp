// Tests of backstep::sim::ArkodeIntegrator: known solutions, the sampled double integrator
// against its exact zero-order-hold discretization, restarts, and errors.

#include "backstep/sim/arkode_integrator.hpp"
#include "backstep/sim/cvode_integrator.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace {

using backstep::sim::ArkodeError;
using backstep::sim::ArkodeIntegrator;
using backstep::sim::ArkodeMethod;
using backstep::sim::ArkodeOptions;
using backstep::sim::make_arkode_integrator;

using Vector2 = Eigen::Matrix<double, 2, 1>;

class BothMethods : public ::testing::TestWithParam<ArkodeMethod> {
 protected:
  ArkodeOptions options() const {
    ArkodeOptions o;
    o.method = GetParam();
    o.relative_tolerance = 1e-11;
    o.absolute_tolerance = 1e-13;
    return o;
  }
};

std::string method_name(const ::testing::TestParamInfo<ArkodeMethod>& info) {
  return info.param == ArkodeMethod::explicit_runge_kutta ? "Explicit" : "Implicit";
}

// y' = A y, A = [[0, 1], [-1, 0]]: a rotation, y(t) = (cos t, -sin t) from (1, 0).
TEST_P(BothMethods, FollowsTheRotationToItsTolerance) {
  auto rhs = [](double, const auto& y, auto& ydot) {
    ydot(0) = y(1);
    ydot(1) = -y(0);
    return true;
  };
  auto integrator = make_arkode_integrator<2>(rhs, 0.0, Vector2(1.0, 0.0), options());
  Vector2 y;
  for (int k = 1; k <= 20; ++k) {
    const double t = 0.5 * k;
    integrator.advance_to(t, y);
    EXPECT_NEAR(y(0), std::cos(t), 1e-8) << "t = " << t;
    EXPECT_NEAR(y(1), -std::sin(t), 1e-8) << "t = " << t;
  }
  EXPECT_GT(integrator.statistics().steps, 0);
}

// The double integrator p' = v, v' = u under a zero-order hold of u = -k_p p - k_v v at
// t_k = k h, restarted at every sample: the exact ZOH map is
//   p+ = p + h v + h²/2 u,  v+ = v + h u.
TEST_P(BothMethods, SampledDoubleIntegratorEqualsItsExactZeroOrderHold) {
  const double h = 1e-2, k_p = 4.0, k_v = 2.0;
  double held = 0.0;
  auto rhs = [&held](double, const auto& y, auto& ydot) {
    ydot(0) = y(1);
    ydot(1) = held;
    return true;
  };
  Vector2 y(1.0, 0.0), exact = y;
  ArkodeOptions o = options();
  o.stop_time = h;
  ArkodeIntegrator<2, decltype(rhs)> integrator(rhs, 0.0, y, o);
  for (int k = 0; k < 300; ++k) {
    const double t = k * h;
    held = -k_p * exact(0) - k_v * exact(1);  // both read the exact state: one sequence of u
    exact = Vector2(exact(0) + h * exact(1) + 0.5 * h * h * held, exact(1) + h * held);
    integrator.set_stop_time(t + h);
    Vector2 reached;
    integrator.advance_to(t + h, reached);
    ASSERT_NEAR(reached(0), exact(0), 1e-9) << "sample " << k;
    ASSERT_NEAR(reached(1), exact(1), 1e-9) << "sample " << k;
    y = reached;
    integrator.restart(t + h, y);
  }
  EXPECT_EQ(integrator.statistics().restarts, 300);
}

// A restart keeps the step size reached: the second of two equal pieces needs no more steps
// than the first (a multistep method would start again from a tiny first step).
TEST_P(BothMethods, RestartKeepsTheStepSizeReached) {
  auto rhs = [](double, const auto& y, auto& ydot) {
    ydot = -y;
    return true;
  };
  auto integrator = make_arkode_integrator<2>(rhs, 0.0, Vector2(1.0, 2.0), options());
  Vector2 y;
  integrator.advance_to(1.0, y);
  const long first = integrator.statistics().steps;
  integrator.restart(1.0, y);
  integrator.advance_to(2.0, y);
  const long second = integrator.statistics().steps - first;
  EXPECT_LE(second, first);
  EXPECT_NEAR(y(0), std::exp(-2.0), 1e-8);
  EXPECT_EQ(integrator.statistics().restarts, 1);
}

TEST_P(BothMethods, StopsAtTheStopTimeAndRefusesToGoBeyondIt) {
  auto rhs = [](double, const auto& y, auto& ydot) {
    ydot = y;
    return true;
  };
  ArkodeOptions o = options();
  o.stop_time = 0.25;
  auto integrator = make_arkode_integrator<2>(rhs, 0.0, Vector2(1.0, 1.0), o);
  Vector2 y;
  integrator.advance_to(0.25, y);
  EXPECT_LE(integrator.statistics().current_time, 0.25);
  EXPECT_NEAR(y(0), std::exp(0.25), 1e-9);
  EXPECT_THROW(integrator.advance_to(0.5, y), std::invalid_argument);
}

TEST_P(BothMethods, AnExceptionOfTheRhsComesBackUnchanged) {
  auto rhs = [](double t, const auto& y, auto& ydot) {
    if (t > 0.1) throw std::domain_error("outside the model");
    ydot = -y;
    return true;
  };
  auto integrator = make_arkode_integrator<2>(rhs, 0.0, Vector2(1.0, 1.0), options());
  Vector2 y;
  EXPECT_THROW(integrator.advance_to(1.0, y), std::domain_error);
}

TEST_P(BothMethods, ARhsThatKeepsFailingIsAnArkodeErrorNamingTheReason) {
  auto rhs = [](double, const auto& y, auto& ydot) {
    ydot = -y;
    ydot(0) = std::numeric_limits<double>::quiet_NaN();
    return true;
  };
  auto integrator = make_arkode_integrator<2>(rhs, 0.0, Vector2(1.0, 1.0), options());
  Vector2 y;
  try {
    integrator.advance_to(1.0, y);
    FAIL() << "a NaN right-hand side was integrated";
  } catch (const ArkodeError& error) {
    EXPECT_NE(std::string(error.what()).find("non-finite ydot"), std::string::npos) << error.what();
  }
}

INSTANTIATE_TEST_SUITE_P(ArkodeIntegrator, BothMethods,
                         ::testing::Values(ArkodeMethod::explicit_runge_kutta,
                                           ArkodeMethod::implicit_runge_kutta),
                         method_name);

TEST(ArkodeOptions, BadOptionsAreRefusedByName) {
  auto rhs = [](double, const auto& y, auto& ydot) {
    ydot = y;
    return true;
  };
  auto refused = [&](ArkodeOptions o, const std::string& name) {
    try {
      make_arkode_integrator<2>(rhs, 0.0, Vector2(1.0, 1.0), o);
      ADD_FAILURE() << name << " was accepted";
    } catch (const std::invalid_argument& error) {
      EXPECT_NE(std::string(error.what()).find(name), std::string::npos) << error.what();
    }
  };
  ArkodeOptions o;
  o.relative_tolerance = 0.0;
  refused(o, "relative_tolerance");
  o = {};
  o.order = 7;
  refused(o, "order");
  o = {};
  o.absolute_tolerances = {1e-9};
  refused(o, "absolute_tolerances");
  o = {};
  o.stop_time = -1.0;
  refused(o, "stop_time");
  o = {};
  o.max_step_size = std::numeric_limits<double>::quiet_NaN();
  refused(o, "max_step_size");
}

}  // namespace
