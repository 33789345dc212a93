// fit/src/algebraic.hpp — linear (algebraic) fits that start the geometric solvers. Internal.
//
// Both are one pass of outer products over the (sub)sample and a small dense solve; they minimise
// an algebraic distance, not the geometric one, so they are biased by noise and outliers — good
// enough as a start, never reported.
#pragma once

#include "ellipsoid_model.hpp"

namespace magcal::detail {

// Σ rowᵀ·row and Σ row·rhs of a linear design over all samples, two samples per lane pair.
// `row_of(y, row, rhs)` fills one sample's design row (K entries) and right-hand side.
template <int K, class RowOf>
NormalSums<K> design_sums(const std::vector<Vector3d>& ys, RowOf row_of) {
  NormalSums<K> sums;
  sums.valid = true;
  double a[K], b[K], rhs_a = 0.0, rhs_b = 0.0;
  Pair g[K];
  for (std::size_t i = 0; i < ys.size(); i += 2) {
    const bool pair = i + 1 < ys.size();
    row_of(ys[i], a, rhs_a);
    if (pair) row_of(ys[i + 1], b, rhs_b);
    for (int k = 0; k < K; ++k) g[k] = Pair{a[k], pair ? b[k] : 0.0};
    sums.add(g, Pair{rhs_a, pair ? rhs_b : 0.0}, Pair{1.0, pair ? 1.0 : 0.0});
  }
  return sums;
}

// Sphere |y − b|² = R²:  2 b·y + k = |y|², R² = k + |b|².
inline bool algebraic_sphere(const std::vector<Vector3d>& ys, Vector3d& b, double& radius) {
  const NormalSums<4> sums = design_sums<4>(ys, [](const Vector3d& y, double* row, double& rhs) {
    row[0] = 2 * y[0];
    row[1] = 2 * y[1];
    row[2] = 2 * y[2];
    row[3] = 1.0;
    rhs = y.squaredNorm();
  });
  const Eigen::Vector4d sol = sums.jtj().ldlt().solve(sums.jtr());
  if (!sol.allFinite()) return false;
  b = sol.head<3>();
  const double r2 = sol[3] + b.squaredNorm();
  if (!(r2 > 0.0)) return false;
  radius = std::sqrt(r2);
  return true;
}

// General (or axis-aligned) quadric yᵀQy + 2pᵀy + c = 0 as the smallest eigenvector of the
// design scatter (total least squares; Li & Griffiths-style algebraic fit). Returns false when the
// quadric is not an ellipsoid; then callers start from the sphere.
inline bool algebraic_ellipsoid(const std::vector<Vector3d>& ys, bool diagonal_only, Vector3d& b,
                                Matrix3d& m) {
  constexpr int K = 10;
  const double cross = diagonal_only ? 0.0 : 2.0;
  const NormalSums<K> sums =
      design_sums<K>(ys, [cross](const Vector3d& y, double* row, double& rhs) {
        row[0] = y[0] * y[0];
        row[1] = y[1] * y[1];
        row[2] = y[2] * y[2];
        row[3] = cross * y[0] * y[1];
        row[4] = cross * y[0] * y[2];
        row[5] = cross * y[1] * y[2];
        row[6] = 2 * y[0];
        row[7] = 2 * y[1];
        row[8] = 2 * y[2];
        row[9] = 1.0;
        rhs = 0.0;
      });
  MatP<K> s = sums.jtj();
  if (diagonal_only)  // remove the cross terms from the problem (identity keeps it solvable)
    for (int k = 3; k < 6; ++k) {
      s.row(k).setZero();
      s.col(k).setZero();
      s(k, k) = s.trace() + 1.0;
    }
  Eigen::SelfAdjointEigenSolver<MatP<K>> eig(s);
  if (eig.info() != Eigen::Success) return false;
  const VecP<K> v = eig.eigenvectors().col(0);
  Matrix3d q;
  q << v[0], v[3], v[4], v[3], v[1], v[5], v[4], v[5], v[2];
  const Vector3d p(v[6], v[7], v[8]);
  Eigen::SelfAdjointEigenSolver<Matrix3d> qe(q);
  double sign = qe.eigenvalues()[0] > 0 ? 1.0 : (qe.eigenvalues()[2] < 0 ? -1.0 : 0.0);
  if (sign == 0.0) return false;  // not definite: hyperboloid or paraboloid
  q *= sign;
  const Vector3d pp = sign * p;
  b = -q.ldlt().solve(pp);
  const double k = b.dot(q * b) - sign * v[9];
  if (!(k > 0.0) || !b.allFinite()) return false;
  Eigen::SelfAdjointEigenSolver<Matrix3d> qk(q / k);
  if (qk.eigenvalues()[0] <= 0.0) return false;
  m = qk.eigenvectors() * qk.eigenvalues().cwiseSqrt().asDiagonal() * qk.eigenvectors().transpose();
  return m.allFinite();
}

}  // namespace magcal::detail
