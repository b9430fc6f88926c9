// The one wording of argument checks: entries counted from 1, the value given in the message;
// and the library's option checks use it (the controller's gains, the filter, the sensors).
#include <cmath>
#include <limits>
#include <string>

#include <Eigen/Core>
#include <gtest/gtest.h>

#include "backstep/argument_checks.hpp"
#include "backstep/sim/measurement_model.hpp"

namespace {

std::string refusal(void (*check)()) {
  try {
    check();
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "accepted";
}

TEST(ArgumentChecks, NameTheEntryFromOneAndTheValueGiven) {
  using namespace backstep::checks;
  EXPECT_EQ(entry("kappa_w", 0), "kappa_w entry 1");
  EXPECT_EQ(refusal([] { require_positive(0.0, "gain c_1"); }), "gain c_1 must be positive and finite, got 0");
  EXPECT_EQ(refusal([] { require_positive(std::numeric_limits<double>::infinity(), "h"); }),
            "h must be positive and finite, got inf");
  EXPECT_EQ(refusal([] { require_non_negative(-2.5, "noise"); }), "noise must be >= 0 and finite, got -2.5");
  EXPECT_EQ(refusal([] { require_non_negative(std::nan(""), "noise"); }), "noise must be >= 0 and finite, got nan");
  EXPECT_EQ(refusal([] { require_non_negative_entries(Eigen::Vector3d(0.0, 1.0, -1.0), "q"); }),
            "q entry 3 must be >= 0 and finite, got -1");
  EXPECT_EQ(refusal([] { require_positive_entries(Eigen::Vector2d(1.0, 2.0), "q"); }), "accepted");
  EXPECT_EQ(refusal([] { require(false, "why"); }), "why");
}

TEST(ArgumentChecks, TheSensorModelNamesItsEntryFromOne) {
  EXPECT_EQ(refusal([] {
              backstep::sim::MeasurementModel<3>::Options options;
              options.noise_sd(1) = -1.0;
              backstep::sim::MeasurementModel<3> model(options);
            }),
            "MeasurementModel: noise_sd entry 2 must be >= 0 and finite, got -1");
}

}  // namespace
