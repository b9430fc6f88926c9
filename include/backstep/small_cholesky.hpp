// Cholesky factorization G = L Lᵀ of a small fixed-size symmetric positive definite matrix,
// with straight loops over a row-major factor and the reciprocals of its diagonal kept. Of a
// block-diagonal matrix, each diagonal block factored on its own gives the whole factor's
// entries and solves exactly (the terms the whole factor adds are products with exact zeros).
// Eigen's LLT runs its blocked kernels with run-time sizes even for a 9 × 9 matrix, which costs
// twice these loops on the identifier's per-sample solves (docs/performance.md); use Eigen::LLT
// anywhere the size is not small and fixed.
#pragma once

#include <array>
#include <cmath>

#include <Eigen/Core>

namespace backstep {

template <int N>
class SmallCholesky {
 public:
  using Matrix = Eigen::Matrix<double, N, N>;
  using Vector = Eigen::Matrix<double, N, 1>;

  /// Factors the lower triangle of `g`; false (and the factor unusable) unless g is positive
  /// definite to working precision.
  bool compute(const Matrix& g) {
    ok_ = true;
    for (int j = 0; j < N && ok_; ++j) factor_column(g, j);
    return ok_;
  }
  bool ok() const { return ok_; }

  /// v ← G⁻¹ v. Both substitutions update the entries still to come as each one is final (the
  /// column form): the chain of dependent operations is then one multiply-subtract per entry,
  /// not a sum over the row.
  void solve_in_place(Vector& v) const {
    for (int i = 0; i < N; ++i) {
      const double entry = v(i) * inverse_diagonal_[i];
      v(i) = entry;
      for (int k = i + 1; k < N; ++k) v(k) -= factor_[k][i] * entry;
    }
    for (int i = N - 1; i >= 0; --i) {
      const double entry = v(i) * inverse_diagonal_[i];
      v(i) = entry;
      for (int k = 0; k < i; ++k) v(k) -= factor_[i][k] * entry;
    }
  }
  Vector solve(Vector v) const {
    solve_in_place(v);
    return v;
  }
  /// G⁻¹.
  Matrix inverse() const {
    Matrix out;
    for (int j = 0; j < N; ++j) {
      Vector column = Vector::Unit(j);
      solve_in_place(column);
      out.col(j) = column;
    }
    return out;
  }

 private:
  // Column j of L from g and columns 0..j−1; clears ok_ at a pivot that is not positive.
  void factor_column(const Matrix& g, int j) {
    double pivot = g(j, j);
    for (int k = 0; k < j; ++k) pivot -= factor_[j][k] * factor_[j][k];
    if (!(pivot > 0.0) || !std::isfinite(pivot)) {
      ok_ = false;
      return;
    }
    const double diagonal = std::sqrt(pivot);
    factor_[j][j] = diagonal;
    inverse_diagonal_[j] = 1.0 / diagonal;
    for (int i = j + 1; i < N; ++i) {
      double entry = g(i, j);
      for (int k = 0; k < j; ++k) entry -= factor_[i][k] * factor_[j][k];
      factor_[i][j] = entry * inverse_diagonal_[j];
    }
  }

  double factor_[N][N] = {};  // L, row-major, lower triangle
  double inverse_diagonal_[N] = {};
  bool ok_ = false;
};

}  // namespace backstep
