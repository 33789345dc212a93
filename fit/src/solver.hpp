// fit/src/solver.hpp — internal numerics of the engine (Eigen; never include from a public header).
//
// All numerics run on normalised samples y = (x − c)/s (c = mean, s = rms radius about it), so
// every quantity is O(1) whatever the unit. The parameter vector θ (size P) is
//     θ = [b (3), M-entries]   P = 4 offset: M = m·I;   P = 6 diagonal: M = diag(m_xx, m_yy, m_zz);
//                              P = 9 full:   M symmetric (m_xx, m_yy, m_zz, m_xy, m_xz, m_yz)
// M is the soft-iron matrix divided by the field strength (M = A/F with det A = 1), so the
// parametrisation is unconstrained and needs no separate radius. With F_y = det(M)^{−1/3} the
// residual of a sample is the geometric one, in normalised field units:
//     r = F_y·(|M (y − b)| − 1) = |A(y − b)| − F_y        (A = F_y·M, det A = 1)
// i.e. (|A(x − b)| − F)/s. Using |M(y − b)| − 1 alone would divide the cost by F², which pulls
// fits of partial data towards huge radii (a flat patch is "fitted" by an enormous sphere).
//
// Passes over the data never materialise the N×P Jacobian: each accumulates JᵀWJ (P×P), JᵀWr and
// the weighted residual sum of squares in one sweep.
#pragma once

#include <Eigen/Dense>
#include <cmath>
#include <cstddef>
#include <limits>
#include <vector>

namespace magcal::detail {

using Eigen::Matrix3d;
using Eigen::Vector3d;
template <int P>
using VecP = Eigen::Matrix<double, P, 1>;
template <int P>
using MatP = Eigen::Matrix<double, P, P>;

// A sample whose |M(y − b)| is below this (it sits on the fitted centre) has no defined gradient
// and is skipped; normalised samples have |y − b| ≈ 1, so this never triggers for real data.
inline constexpr double kTinyNorm = 1e-12;

template <int P>
Matrix3d soft_matrix(const VecP<P>& t) {
  static_assert(P == 4 || P == 6 || P == 9);
  Matrix3d m = Matrix3d::Zero();
  if constexpr (P == 4) {
    m.diagonal().setConstant(t[3]);
  } else {
    m(0, 0) = t[3];
    m(1, 1) = t[4];
    m(2, 2) = t[5];
    if constexpr (P == 9) {
      m(0, 1) = m(1, 0) = t[6];
      m(0, 2) = m(2, 0) = t[7];
      m(1, 2) = m(2, 1) = t[8];
    }
  }
  return m;
}

// ∂M/∂θ_{3+j} for j = 0..P−4.
template <int P>
std::vector<Matrix3d> soft_matrix_derivatives() {
  std::vector<Matrix3d> d;
  if constexpr (P == 4) {
    d.push_back(Matrix3d::Identity());
  } else {
    for (int k = 0; k < 3; ++k) {
      Matrix3d e = Matrix3d::Zero();
      e(k, k) = 1.0;
      d.push_back(e);
    }
    if constexpr (P == 9) {
      const int pairs[3][2] = {{0, 1}, {0, 2}, {1, 2}};
      for (const auto& pr : pairs) {
        Matrix3d e = Matrix3d::Zero();
        e(pr[0], pr[1]) = e(pr[1], pr[0]) = 1.0;
        d.push_back(e);
      }
    }
  }
  return d;
}

template <int P>
VecP<P> theta_from(const Vector3d& b, const Matrix3d& m) {
  VecP<P> t;
  t.template head<3>() = b;
  if constexpr (P == 4) {
    t[3] = m.trace() / 3.0;
  } else {
    t[3] = m(0, 0);
    t[4] = m(1, 1);
    t[5] = m(2, 2);
    if constexpr (P == 9) {
      t[6] = m(0, 1);
      t[7] = m(0, 2);
      t[8] = m(1, 2);
    }
  }
  return t;
}

// Per-pass constants of the residual: F_y = det(M)^{−1/3} and c = ∂F_y/∂θ
// (c_j = −(F_y/3)·tr(M⁻¹ ∂M/∂θ_j), zero for the offset). valid = M positive definite.
template <int P>
struct Geometry {
  Matrix3d m;
  Vector3d b;
  double f = 1.0;
  VecP<P> c = VecP<P>::Zero();
  bool valid = false;
};

template <int P>
Geometry<P> geometry(const VecP<P>& t) {
  Geometry<P> g;
  g.m = soft_matrix<P>(t);
  g.b = t.template head<3>();
  const Eigen::LLT<Matrix3d> llt(g.m);
  if (llt.info() != Eigen::Success || !t.allFinite()) return g;
  g.f = 1.0 / std::cbrt(g.m.determinant());
  const Matrix3d inv = llt.solve(Matrix3d::Identity());
  if constexpr (P == 4) {
    g.c[3] = -(g.f / 3.0) * inv.trace();
  } else {
    for (int k = 0; k < 3; ++k) g.c[3 + k] = -(g.f / 3.0) * inv(k, k);
    if constexpr (P == 9) {
      g.c[6] = -(g.f / 3.0) * 2.0 * inv(0, 1);
      g.c[7] = -(g.f / 3.0) * 2.0 * inv(0, 2);
      g.c[8] = -(g.f / 3.0) * 2.0 * inv(1, 2);
    }
  }
  g.valid = std::isfinite(g.f);
  return g;
}

// Residual and gradient of one sample. With d = y − b, u = M d, n = |u|, e = n − 1, r = F_y·e:
//   ∂n/∂b = −M u / n;   ∂n/∂M_jk = u_j d_k / n  (off-diagonal parameters touch M_jk and M_kj);
//   ∂r/∂θ = F_y·∂n/∂θ + e·c.
template <int P>
inline bool residual_and_gradient(const Geometry<P>& geo, const Vector3d& y, double& r,
                                  VecP<P>& g) {
  const Matrix3d& m = geo.m;
  const Vector3d d = y - geo.b;
  const Vector3d u = m * d;
  const double n = u.norm();
  if (!(n > kTinyNorm)) return false;
  const double inv = geo.f / n;
  const double e = n - 1.0;
  r = geo.f * e;
  g.template head<3>() = -(m * u) * inv;
  if constexpr (P == 4) {
    g[3] = u.dot(d) * inv;
  } else {
    g[3] = u[0] * d[0] * inv;
    g[4] = u[1] * d[1] * inv;
    g[5] = u[2] * d[2] * inv;
    if constexpr (P == 9) {
      g[6] = (u[0] * d[1] + u[1] * d[0]) * inv;
      g[7] = (u[0] * d[2] + u[2] * d[0]) * inv;
      g[8] = (u[1] * d[2] + u[2] * d[1]) * inv;
    }
  }
  g.noalias() += e * geo.c;
  return true;
}

template <int P>
inline double residual(const Geometry<P>& geo, const Vector3d& y) {
  return geo.f * ((geo.m * (y - geo.b)).norm() - 1.0);
}

template <int P>
struct Normal {
  MatP<P> jtj = MatP<P>::Zero();  // lower triangle filled during accumulation; see symmetric()
  VecP<P> jtr = VecP<P>::Zero();
  double rss = 0.0;               // Σ w r²
  double weight_sum = 0.0;        // Σ w
  std::size_t used = 0;           // samples with w > 0
  bool valid = false;             // θ described an ellipsoid
  MatP<P> symmetric() const {
    MatP<P> s = jtj;
    s.template triangularView<Eigen::StrictlyUpper>() = s.transpose();
    return s;
  }
};

// One pass: `point(i)` yields normalised sample i, `weight(i, r)` its weight (0 = skip).
// `visit(i, r, used)` sees every sample (for outlier lists). Only the lower triangle of JᵀWJ is
// accumulated (P(P+1)/2 multiply-adds per sample instead of P²).
template <int P, class PointOf, class WeightOf, class Visit>
Normal<P> accumulate(std::size_t n, const VecP<P>& t, PointOf point, WeightOf weight, Visit visit) {
  Normal<P> acc;
  const Geometry<P> geo = geometry<P>(t);
  if (!geo.valid) {  // not an ellipsoid: infinitely bad, so LM rejects the step
    acc.rss = std::numeric_limits<double>::infinity();
    return acc;
  }
  acc.valid = true;
  VecP<P> g;
  double r = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    if (!residual_and_gradient<P>(geo, point(i), r, g)) {
      visit(i, std::numeric_limits<double>::infinity(), false);
      continue;
    }
    const double w = weight(i, r);
    visit(i, r, w > 0.0);
    if (!(w > 0.0)) continue;
    const VecP<P> wg = w * g;
    for (int c = 0; c < P; ++c)
      acc.jtj.col(c).tail(P - c).noalias() += wg[c] * g.tail(P - c);
    acc.jtr.noalias() += (w * r) * g;
    acc.rss += w * r * r;
    acc.weight_sum += w;
    ++acc.used;
  }
  return acc;
}

template <int P, class PointOf, class WeightOf>
Normal<P> accumulate(std::size_t n, const VecP<P>& t, PointOf point, WeightOf weight) {
  return accumulate<P>(n, t, point, weight, [](std::size_t, double, bool) {});
}

// Levenberg–Marquardt with Marquardt's diagonal scaling, fixed weights.
// Convergence (any one): relative step ≤ kStepTolerance; relative cost decrease of an accepted
// step ≤ kCostTolerance; gradient ‖JᵀWr‖∞ ≤ kGradientTolerance·Σw. kMaxLmIterations is only a
// safety net (a well-posed problem converges in < 20).
inline constexpr double kStepTolerance = 1e-10;
inline constexpr double kCostTolerance = 1e-12;
inline constexpr double kGradientTolerance = 1e-14;
inline constexpr int kMaxLmIterations = 200;
// Damping: start small (the algebraic start is usually close), ×10 on a rejected step, ÷10 on an
// accepted one. Past kMaxDamping no step reduces the cost: we are at the minimum within rounding.
inline constexpr double kInitialDamping = 1e-4;
inline constexpr double kMaxDamping = 1e12;

struct LmStats {
  int iterations = 0;
  bool converged = false;
};

template <int P>
bool solve_damped(const Normal<P>& nrm, double lambda, VecP<P>& step) {
  MatP<P> a = nrm.symmetric();
  const double floor = 1e-15 * std::max(a.diagonal().maxCoeff(), 1e-300);
  for (int k = 0; k < P; ++k) a(k, k) += lambda * std::max(a(k, k), floor) + floor;
  step = a.ldlt().solve(-nrm.jtr);
  return step.allFinite();
}

// Undamped Gauss–Newton step, minimum-norm: directions of JᵀJ with eigenvalue below
// kStepSingularRatio·λ_max (not determined by the data) get no step instead of a huge one.
inline constexpr double kStepSingularRatio = 1e-12;
template <int P>
bool solve_minimum_norm(const Normal<P>& nrm, VecP<P>& step) {
  Eigen::SelfAdjointEigenSolver<MatP<P>> eig(nrm.symmetric());
  if (eig.info() != Eigen::Success) return false;
  const VecP<P> lam = eig.eigenvalues();
  const double cut = kStepSingularRatio * lam[P - 1];
  VecP<P> proj = eig.eigenvectors().transpose() * (-nrm.jtr);
  for (int k = 0; k < P; ++k) proj[k] = lam[k] > cut ? proj[k] / lam[k] : 0.0;
  step = eig.eigenvectors() * proj;
  return step.allFinite();
}

template <int P, class PointOf, class WeightOf>
VecP<P> levenberg_marquardt(std::size_t n, VecP<P> t, PointOf point, WeightOf weight,
                            LmStats& stats, int max_iterations = kMaxLmIterations) {
  Normal<P> cur = accumulate<P>(n, t, point, weight);
  stats.converged = false;
  if (!cur.valid) return t;
  double lambda = kInitialDamping;
  for (int it = 0; it < max_iterations; ++it) {
    ++stats.iterations;
    if (cur.jtr.cwiseAbs().maxCoeff() <= kGradientTolerance * std::max(cur.weight_sum, 1.0)) {
      stats.converged = true;
      return t;
    }
    VecP<P> step;
    if (!solve_damped<P>(cur, lambda, step)) {
      lambda *= 10.0;
      if (lambda > kMaxDamping) break;
      continue;
    }
    const VecP<P> trial = t + step;
    Normal<P> next = accumulate<P>(n, trial, point, weight);
    if (next.used >= cur.used && next.rss < cur.rss) {
      const double decrease = (cur.rss - next.rss) / std::max(cur.rss, 1e-300);
      const bool small_step = step.norm() <= kStepTolerance * (t.norm() + kStepTolerance);
      t = trial;
      cur = next;
      lambda = std::max(lambda / 10.0, 1e-12);
      if (small_step || decrease <= kCostTolerance) {
        stats.converged = true;
        return t;
      }
    } else {
      lambda *= 10.0;
      if (lambda > kMaxDamping) {  // no descent direction left: minimum within rounding
        stats.converged = true;
        return t;
      }
    }
  }
  return t;
}

// ---- algebraic starts (linear least squares on the subsample) ----

// Sphere |y − b|² = R²:  2 b·y + k = |y|², R² = k + |b|².
inline bool algebraic_sphere(const std::vector<Vector3d>& ys, Vector3d& b, double& radius) {
  Eigen::Matrix4d ata = Eigen::Matrix4d::Zero();
  Eigen::Vector4d atb = Eigen::Vector4d::Zero();
  for (const Vector3d& y : ys) {
    const Eigen::Vector4d row(2 * y[0], 2 * y[1], 2 * y[2], 1.0);
    ata.noalias() += row * row.transpose();
    atb.noalias() += row * y.squaredNorm();
  }
  const Eigen::Vector4d sol = ata.ldlt().solve(atb);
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
  Eigen::Matrix<double, K, K> s = Eigen::Matrix<double, K, K>::Zero();
  for (const Vector3d& y : ys) {
    Eigen::Matrix<double, K, 1> row;
    row << y[0] * y[0], y[1] * y[1], y[2] * y[2], 2 * y[0] * y[1], 2 * y[0] * y[2],
        2 * y[1] * y[2], 2 * y[0], 2 * y[1], 2 * y[2], 1.0;
    if (diagonal_only) row.segment<3>(3).setZero();
    s.noalias() += row * row.transpose();
  }
  if (diagonal_only)  // remove the cross terms from the problem (identity keeps it solvable)
    for (int k = 3; k < 6; ++k) {
      s.row(k).setZero();
      s.col(k).setZero();
      s(k, k) = s.trace() + 1.0;
    }
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, K, K>> eig(s);
  if (eig.info() != Eigen::Success) return false;
  const Eigen::Matrix<double, K, 1> v = eig.eigenvectors().col(0);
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
  m = qk.eigenvectors() * qk.eigenvalues().cwiseSqrt().asDiagonal() *
      qk.eigenvectors().transpose();
  return m.allFinite();
}

}  // namespace magcal::detail
