#include <cmath>
#include <limits>
#include <random>

#include <Eigen/Cholesky>
#include <Eigen/QR>
#include <gtest/gtest.h>

#include "backstep/small_cholesky.hpp"

namespace {

template <int N>
Eigen::Matrix<double, N, N> random_spd(std::mt19937_64& rng, double conditioning) {
  std::normal_distribution<double> normal;
  Eigen::Matrix<double, N, N> a;
  for (int i = 0; i < N; ++i)
    for (int j = 0; j < N; ++j) a(i, j) = normal(rng);
  const Eigen::HouseholderQR<Eigen::Matrix<double, N, N>> qr(a);
  const Eigen::Matrix<double, N, N> q = qr.householderQ();
  Eigen::Matrix<double, N, 1> spectrum;
  for (int i = 0; i < N; ++i) spectrum(i) = N == 1 ? 1.0 : std::pow(conditioning, -static_cast<double>(i) / (N - 1));
  return q * spectrum.asDiagonal() * q.transpose();
}

template <int N>
void agrees_with_eigen_llt() {
  std::mt19937_64 rng(20261224);
  std::normal_distribution<double> normal;
  for (double conditioning : {1.0, 1e3, 1e8}) {
    for (int trial = 0; trial < 50; ++trial) {
      const Eigen::Matrix<double, N, N> g = random_spd<N>(rng, conditioning);
      Eigen::Matrix<double, N, 1> v;
      for (int i = 0; i < N; ++i) v(i) = normal(rng);
      backstep::SmallCholesky<N> small;
      ASSERT_TRUE(small.compute(g));
      const Eigen::LLT<Eigen::Matrix<double, N, N>> reference(g);
      const Eigen::Matrix<double, N, 1> expected = reference.solve(v);
      // Both are backward stable: they agree to the conditioning times the rounding.
      const double tolerance = 1e-14 * conditioning * 50.0;
      EXPECT_LT((small.solve(v) - expected).norm() / expected.norm(), tolerance);
      const Eigen::Matrix<double, N, N> inverse = reference.solve(Eigen::Matrix<double, N, N>::Identity());
      EXPECT_LT((small.inverse() - inverse).norm() / inverse.norm(), tolerance);
    }
  }
}

TEST(SmallCholesky, SolvesAndInvertsAsEigensLltDoes) {
  agrees_with_eigen_llt<1>();
  agrees_with_eigen_llt<3>();
  agrees_with_eigen_llt<9>();
}

TEST(SmallCholesky, RefusesAMatrixThatIsNotPositiveDefinite) {
  backstep::SmallCholesky<3> small;
  Eigen::Matrix3d g = Eigen::Matrix3d::Identity();
  g(2, 2) = -1e-3;
  EXPECT_FALSE(small.compute(g));
  g(2, 2) = 0.0;  // singular
  EXPECT_FALSE(small.compute(g));
  g << 1, 2, 0, 2, 1, 0, 0, 0, 1;  // positive diagonal, eigenvalue −1
  EXPECT_FALSE(small.compute(g));
  EXPECT_FALSE(small.ok());
  g.setIdentity();
  g(1, 1) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(small.compute(g));
  g(1, 1) = 4.0;
  ASSERT_TRUE(small.compute(g));
  EXPECT_EQ(small.solve(Eigen::Vector3d(1, 4, 1)), Eigen::Vector3d(1, 1, 1));
}

// A block-diagonal matrix with each diagonal block factored on its own (as the parameter
// identifier solves its groups): the solves and the inverse are the whole matrix's, bit for bit
// (the terms the whole factor adds are products with exact zeros), and a block that is not
// positive definite fails its own factor as it fails the whole one.
TEST(SmallCholesky, FactorsOfTheDiagonalBlocksSolveAsTheWholeFactorDoes) {
  std::mt19937_64 rng(20261226);
  std::normal_distribution<double> normal;
  Eigen::Matrix<double, 9, 9> g = Eigen::Matrix<double, 9, 9>::Zero();
  g.block<3, 3>(0, 0) = random_spd<3>(rng, 1e3);
  g(3, 3) = 2.5;
  g.block<5, 5>(4, 4) = random_spd<5>(rng, 1e5);
  Eigen::Matrix<double, 9, 1> v;
  for (int i = 0; i < 9; ++i) v(i) = normal(rng);
  backstep::SmallCholesky<9> whole;
  backstep::SmallCholesky<3> first;
  backstep::SmallCholesky<1> middle;
  backstep::SmallCholesky<5> last;
  ASSERT_TRUE(whole.compute(g));
  ASSERT_TRUE(first.compute(g.block<3, 3>(0, 0)));
  ASSERT_TRUE(middle.compute(g.block<1, 1>(3, 3)));
  ASSERT_TRUE(last.compute(g.block<5, 5>(4, 4)));
  Eigen::Matrix<double, 9, 1> by_blocks;
  by_blocks << first.solve(v.head<3>()), middle.solve(v.segment<1>(3)), last.solve(v.tail<5>());
  EXPECT_EQ(by_blocks, whole.solve(v));
  Eigen::Matrix<double, 9, 9> inverse = Eigen::Matrix<double, 9, 9>::Zero();
  inverse.block<3, 3>(0, 0) = first.inverse();
  inverse.block<1, 1>(3, 3) = middle.inverse();
  inverse.block<5, 5>(4, 4) = last.inverse();
  EXPECT_EQ(inverse, whole.inverse());

  Eigen::Matrix<double, 9, 9> indefinite = g;
  indefinite(3, 3) = -1.0;  // the middle block
  EXPECT_FALSE(whole.compute(indefinite));
  EXPECT_FALSE(middle.compute(indefinite.block<1, 1>(3, 3)));
  indefinite(3, 3) = 2.5;
  indefinite(8, 8) = -1.0;  // the last
  EXPECT_FALSE(whole.compute(indefinite));
  EXPECT_FALSE(last.compute(indefinite.block<5, 5>(4, 4)));
}

}  // namespace
