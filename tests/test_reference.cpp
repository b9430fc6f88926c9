// References: exact derivatives against closed forms; the filtered step's shape.
#include "backstep/reference.hpp"

#include <cmath>

#include <gtest/gtest.h>

namespace backstep {
namespace {

TEST(Reference, SineDerivativesAreExact) {
  const SineReference ref{0.1, 2.0, 0.3, 0.05};
  const double t = 1.234;
  const auto d = reference_derivatives<5>(ref, t);
  for (int k = 0; k <= 5; ++k) {
    const double expected = (k == 0 ? 0.05 : 0.0) +
                            0.1 * std::pow(2.0, k) * std::sin(2.0 * t + 0.3 + k * M_PI / 2);
    EXPECT_NEAR(d[k], expected, 1e-14 * std::pow(2.0, k)) << "derivative " << k;
  }
}

TEST(Reference, PolynomialDerivativesAreExact) {
  const PolynomialReference ref{{1.0, -2.0, 0.5, 3.0}};  // 1 - 2t + 0.5t² + 3t³
  const double t = -0.7;
  const auto d = reference_derivatives<4>(ref, t);
  EXPECT_NEAR(d[0], 1 - 2 * t + 0.5 * t * t + 3 * t * t * t, 1e-14);
  EXPECT_NEAR(d[1], -2 + t + 9 * t * t, 1e-14);
  EXPECT_NEAR(d[2], 1 + 18 * t, 1e-14);
  EXPECT_NEAR(d[3], 18, 1e-14);
  EXPECT_NEAR(d[4], 0, 1e-14);
}

TEST(Reference, ConstantHasZeroDerivatives) {
  const auto d = reference_derivatives<3>(ConstantReference{4.2}, 3.0);
  EXPECT_EQ(d[0], 4.2);
  EXPECT_EQ(d[1], 0.0);
  EXPECT_EQ(d[3], 0.0);
}

TEST(Reference, FilteredStepMatchesItsImpulseResponseDerivative) {
  // ẏ of A(1 - e^{-s} Σ_{k<m} s^k/k!) is A ω s^{m-1} e^{-s} / (m-1)!, s = ω t.
  const double A = 0.1, w = 52.3;
  const int m = 6;
  const FilteredStepReference ref(A, w, m);
  for (double t : {0.01, 0.05, 0.1, 0.23, 0.5}) {
    const auto d = reference_derivatives<2>(ref, t);
    const double s = w * t;
    const double dy = A * w * std::pow(s, m - 1) * std::exp(-s) / 120.0;
    const double d2y = A * w * w * std::exp(-s) * (5 * std::pow(s, 4) - std::pow(s, 5)) / 120.0;
    EXPECT_NEAR(d[1], dy, 1e-13 * A * w);
    EXPECT_NEAR(d[2], d2y, 1e-12 * A * w * w);
  }
}

TEST(Reference, FilteredStepIsSmoothAtStartAndReaches98PercentAtTheDesignTime) {
  const double A = 0.1, w = 52.3, t = 1e-9;
  const FilteredStepReference ref(A, w, 6);
  // Near the start y^(k) ~ A ω^k (ωt)^(6-k)/(6-k)!: all but y^(5) vanish to rounding.
  const auto early = reference_derivatives<5>(ref, t);
  for (int k = 0; k <= 4; ++k)
    EXPECT_LE(std::abs(early[k]), 1e-12 * A * std::pow(w, k)) << "derivative " << k;
  EXPECT_NEAR(early[5] / (A * std::pow(w, 6) * t), 1.0, 1e-4);
  EXPECT_EQ(ref(0.0), 0.0);
  EXPECT_EQ(ref(-1.0), 0.0);
  EXPECT_NEAR(ref(12.03 / 52.3) / 0.1, 0.98, 1e-3);
  EXPECT_NEAR(ref(2.0), 0.1, 1e-12);
  EXPECT_THROW(FilteredStepReference(0.1, -1.0, 6), std::invalid_argument);
}

TEST(Reference, AnyReferenceDispatchesToItsKind) {
  const AnyReference any = SineReference{2.0, 1.0, 0.0, 0.0};
  const auto d = reference_derivatives<1>(any, 0.5);
  EXPECT_NEAR(d[0], 2.0 * std::sin(0.5), 1e-15);
  EXPECT_NEAR(d[1], 2.0 * std::cos(0.5), 1e-15);
}

TEST(Reference, ClosedFormDerivativesAgreeWithDualNumberJets) {
  const FilteredStepReference step(0.1 / 0.1, 52.3, 6);
  const SineReference sine{1.0, 1.0, 0.0, 0.0};
  for (double t : {0.004, 0.05, 0.11, 0.3, 1.7}) {
    const auto closed_step = reference_derivatives<5>(step, t);
    const auto jets_step = reference_derivatives_by_jets<5>(step, t);
    const auto closed_sine = reference_derivatives<5>(sine, t);
    const auto jets_sine = reference_derivatives_by_jets<5>(sine, t);
    for (int k = 0; k <= 5; ++k) {
      EXPECT_NEAR(closed_step[k], jets_step[k], 1e-12 * std::pow(52.3, k)) << "t " << t << " k " << k;
      EXPECT_NEAR(closed_sine[k], jets_sine[k], 1e-15) << "t " << t << " k " << k;
    }
  }
}

}  // namespace
}  // namespace backstep
