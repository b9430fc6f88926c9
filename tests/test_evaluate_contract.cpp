// What evaluate() and LyapunovFunction do with inputs outside the law's domain: refused where the
// constructor can see them, reported (std::domain_error naming what and t) where they arise,
// never returned as NaN, ±inf or a silent u = 0. The generated path keeps the same contract
// (test_generated_controller).
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include <gtest/gtest.h>

#include "backstep/lyapunov.hpp"
#include "backstep/reference.hpp"
#include "backstep/tuning_controller.hpp"
#include "test_plants.hpp"

namespace backstep {
namespace {

// ẋ_1 = β_1 x_2 + θ_1 x_1², ẋ_2 = u: β_1 is the test's (0 makes the law divide by zero).
struct ChainWithGain {
  static constexpr int n = 2;
  static constexpr int p = 1;
  static constexpr std::array<int, n> coefficient_sign{};
  double beta_1 = 1.0;
  template <class S>
  S beta(int i, const std::array<S, n>& /*x*/) const {
    return S(i == 0 ? beta_1 : 1.0);
  }
  template <class S>
  std::array<S, p> phi(int i, const std::array<S, n>& x) const {
    return {i == 0 ? x[0] * x[0] : S(0.0)};
  }
};

template <class Plant>
typename TuningFunctionController<Plant, SineReference>::Gains unit_gains() {
  typename TuningFunctionController<Plant, SineReference>::Gains gains;
  gains.c.setOnes();
  gains.Gamma.setIdentity();
  gains.gamma.setOnes();
  return gains;
}

// The message names the function, the time and what is wrong.
template <class F>
std::string domain_error_of(F&& f) {
  try {
    f();
  } catch (const std::domain_error& e) {
    return e.what();
  }
  return "(no std::domain_error)";
}

TEST(EvaluateContract, AZeroBetaIsReportedNotReturnedAsNaN) {
  ChainWithGain plant;
  plant.beta_1 = 0.0;
  const TuningFunctionController<ChainWithGain, SineReference> controller(plant, SineReference{}, unit_gains<ChainWithGain>());
  const std::string message =
      domain_error_of([&] { controller.evaluate(Eigen::Vector2d(0.1, 0.2), Eigen::Matrix<double, 1, 1>(0.5), {}, 0.25); });
  EXPECT_NE(message.find("TuningFunctionController::evaluate: at t = 0.25 "), std::string::npos) << message;
  EXPECT_NE(message.find("is not finite"), std::string::npos) << message;
  plant.beta_1 = 1.0;  // the same point with β_1 = 1 evaluates
  const TuningFunctionController<ChainWithGain, SineReference> regular(plant, SineReference{}, unit_gains<ChainWithGain>());
  EXPECT_TRUE(std::isfinite(regular.evaluate(Eigen::Vector2d(0.1, 0.2), Eigen::Matrix<double, 1, 1>(0.5), {}, 0.25).u));
}

TEST(EvaluateContract, AGainTooLargeForADoubleIsReportedNotReturnedAsInfinity) {
  auto gains = unit_gains<test::ParametricChain<3>>();
  gains.c(0) = 1e300;  // finite, accepted; c1·c2·z1 overflows
  const TuningFunctionController<test::ParametricChain<3>, SineReference> controller({}, SineReference{}, gains);
  const std::string message = domain_error_of(
      [&] { controller.evaluate(Eigen::Vector3d(0.5, 0.0, 0.0), Eigen::Vector3d::Zero(), {}, 0.0); });
  EXPECT_NE(message.find("at t = 0 u is not finite"), std::string::npos) << message;
}

TEST(EvaluateContract, AnEstimateOfOneOverBWithoutItsKnownSignIsRefused) {
  using Plant = test::FourthOrderUnknown;  // b1 (+), b2 (-), b4 (+)
  const TuningFunctionController<Plant, SineReference> controller({}, SineReference{}, unit_gains<Plant>());
  const Eigen::Vector4d x(0.1, -0.2, 0.3, 0.05);
  const TuningFunctionController<Plant, SineReference>::ThetaVector theta_hat =
      TuningFunctionController<Plant, SineReference>::ThetaVector::Constant(0.5);
  Eigen::Vector3d rho_hat(1.0, -1.0, 1.0);
  EXPECT_TRUE(std::isfinite(controller.evaluate(x, theta_hat, rho_hat, 0.0).u));
  rho_hat(2) = 0.0;  // 1/b4 = 0 gave u = 0 silently
  EXPECT_NE(domain_error_of([&] { controller.evaluate(x, theta_hat, rho_hat, 0.0); })
                .find("the estimate of 1/b_4 is 0; it must have b_4's known sign +"),
            std::string::npos);
  rho_hat << 1.0, 0.5, 1.0;  // 1/b2 of the wrong sign
  EXPECT_NE(domain_error_of([&] { controller.evaluate(x, theta_hat, rho_hat, 0.0); }).find("1/b_2 is 0.5"),
            std::string::npos);
  rho_hat << std::numeric_limits<double>::quiet_NaN(), -1.0, 1.0;
  EXPECT_NE(domain_error_of([&] { controller.evaluate(x, theta_hat, rho_hat, 0.0); }).find("1/b_1 is nan"),
            std::string::npos);
}

TEST(EvaluateContract, ALyapunovFunctionRefusesATrueBOfTheWrongSignOrZero) {
  using Plant = test::FourthOrderUnknown;
  const TuningFunctionController<Plant, SineReference> controller({}, SineReference{}, unit_gains<Plant>());
  StrictFeedbackParameters<Plant> truth;
  truth.theta << 0.1, 0.2, 0.3;
  truth.b << 1.0, -2.0, 0.5;
  EXPECT_NO_THROW(LyapunovFunction(controller, truth));
  for (const auto& [k, value] : {std::pair{0, 0.0}, std::pair{1, 2.0}, std::pair{2, -0.5}}) {
    auto wrong = truth;
    wrong.b(k) = value;
    try {
      LyapunovFunction lyapunov(controller, wrong);
      ADD_FAILURE() << "accepted b(" << k << ") = " << value;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("must have its known sign"), std::string::npos) << e.what();
    }
  }
  auto infinite = truth;
  infinite.theta(0) = std::numeric_limits<double>::infinity();
  EXPECT_THROW(LyapunovFunction(controller, infinite), std::invalid_argument);
}

}  // namespace
}  // namespace backstep
