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

// A block-diagonal matrix factored by its blocks: the factor's blocks and the solves are the
// dense loops' own, bit for bit (the terms skipped are products with exact zeros), the entries
// outside the blocks are never read, and a block that is not positive definite fails the
// whole factor as the dense one does.
TEST(SmallCholesky, FactorsABlockDiagonalMatrixBlockByBlockAsTheDenseLoopsDo) {
  std::mt19937_64 rng(20261226);
  std::normal_distribution<double> normal;
  backstep::SmallCholesky<9>::Blocks blocks;
  const int starts[] = {0, 3, 4, 9};  // blocks [0, 3), [3, 4), [4, 9)
  for (int b = 0; b < 3; ++b)
    for (int j = starts[b]; j < starts[b + 1]; ++j) {
      blocks.begin[j] = starts[b];
      blocks.end[j] = starts[b + 1];
    }
  Eigen::Matrix<double, 9, 9> g = Eigen::Matrix<double, 9, 9>::Zero();
  g.block<3, 3>(0, 0) = random_spd<3>(rng, 1e3);
  g(3, 3) = 2.5;
  g.block<5, 5>(4, 4) = random_spd<5>(rng, 1e5);
  Eigen::Matrix<double, 9, 1> v;
  for (int i = 0; i < 9; ++i) v(i) = normal(rng);
  backstep::SmallCholesky<9> dense, by_blocks;
  ASSERT_TRUE(dense.compute(g));
  Eigen::Matrix<double, 9, 9> outside_unread = g;
  for (int i = 0; i < 9; ++i)
    for (int j = 0; j < 9; ++j)
      if (j < blocks.begin[i] || j >= blocks.end[i]) outside_unread(i, j) = std::numeric_limits<double>::quiet_NaN();
  ASSERT_TRUE(by_blocks.compute(outside_unread, blocks));
  EXPECT_EQ(by_blocks.solve(v), dense.solve(v));
  EXPECT_EQ(by_blocks.inverse(), dense.inverse());

  Eigen::Matrix<double, 9, 9> indefinite = outside_unread;
  indefinite(3, 3) = -1.0;  // the middle block
  EXPECT_FALSE(by_blocks.compute(indefinite, blocks));
  indefinite(3, 3) = 2.5;
  indefinite(8, 8) = -1.0;  // the last
  EXPECT_FALSE(by_blocks.compute(indefinite, blocks));
}

}  // namespace
