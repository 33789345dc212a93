// fit/src/ellipsoid_model.hpp — the ellipsoid's parametrisation, its geometric residual and the
// one-pass accumulation of the normal equations. Internal (Eigen); never include from a public
// header.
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
// Speed: every pass of every solver goes through residual_and_gradient() and NormalSums::add(),
// so both are plain scalar code on fixed-size arrays that the compiler fully unrolls (≈ 60
// multiply-adds per sample for P = 9). Passes never materialise the N×P Jacobian; only the lower
// triangle of the symmetric JᵀWJ is summed (P(P+1)/2 products instead of P²).
#pragma once

#include <Eigen/Dense>
#include <algorithm>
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

// Per-pass constants of the residual: M (row-major), b, F_y = det(M)^{−1/3} and c = ∂F_y/∂θ
// (c_j = −(F_y/3)·tr(M⁻¹ ∂M/∂θ_j), zero for the offset). valid = M positive definite.
template <int P>
struct Geometry {
  double m[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
  double b[3] = {0, 0, 0};
  double f = 1.0;
  double c[P] = {};
  bool valid = false;
};

template <int P>
Geometry<P> geometry(const VecP<P>& t) {
  Geometry<P> g;
  const Matrix3d m = soft_matrix<P>(t);
  const Eigen::LLT<Matrix3d> llt(m);
  if (llt.info() != Eigen::Success || !t.allFinite()) return g;
  g.f = 1.0 / std::cbrt(m.determinant());
  if (!std::isfinite(g.f)) return g;
  for (int r = 0; r < 3; ++r) {
    g.b[r] = t[r];
    for (int q = 0; q < 3; ++q) g.m[3 * r + q] = m(r, q);
  }
  const Matrix3d inv = llt.solve(Matrix3d::Identity());
  const double k = -g.f / 3.0;
  if constexpr (P == 4) {
    g.c[3] = k * inv.trace();
  } else {
    for (int d = 0; d < 3; ++d) g.c[3 + d] = k * inv(d, d);
    if constexpr (P == 9) {
      g.c[6] = k * 2.0 * inv(0, 1);
      g.c[7] = k * 2.0 * inv(0, 2);
      g.c[8] = k * 2.0 * inv(1, 2);
    }
  }
  g.valid = true;
  return g;
}

// Residual r and gradient g = ∂r/∂θ of one normalised sample y. With d = y − b, u = M d, n = |u|,
// e = n − 1, r = F_y·e:
//   ∂n/∂b = −M u / n;   ∂n/∂M_jk = u_j d_k / n  (off-diagonal parameters touch M_jk and M_kj);
//   ∂r/∂θ = F_y·∂n/∂θ + e·c.
// Returns false (no gradient) when the sample sits on the fitted centre.
template <int P>
inline bool residual_and_gradient(const Geometry<P>& geo, const double* y, double& r, double* g) {
  const double* m = geo.m;
  const double d0 = y[0] - geo.b[0], d1 = y[1] - geo.b[1], d2 = y[2] - geo.b[2];
  const double u0 = m[0] * d0 + m[1] * d1 + m[2] * d2;
  const double u1 = m[3] * d0 + m[4] * d1 + m[5] * d2;
  const double u2 = m[6] * d0 + m[7] * d1 + m[8] * d2;
  const double n = std::sqrt(u0 * u0 + u1 * u1 + u2 * u2);
  if (!(n > kTinyNorm)) return false;
  const double s = geo.f / n;
  const double e = n - 1.0;
  r = geo.f * e;
  g[0] = -(m[0] * u0 + m[3] * u1 + m[6] * u2) * s;
  g[1] = -(m[1] * u0 + m[4] * u1 + m[7] * u2) * s;
  g[2] = -(m[2] * u0 + m[5] * u1 + m[8] * u2) * s;
  if constexpr (P == 4) {
    g[3] = (u0 * d0 + u1 * d1 + u2 * d2) * s + e * geo.c[3];
  } else {
    g[3] = u0 * d0 * s + e * geo.c[3];
    g[4] = u1 * d1 * s + e * geo.c[4];
    g[5] = u2 * d2 * s + e * geo.c[5];
    if constexpr (P == 9) {
      g[6] = (u0 * d1 + u1 * d0) * s + e * geo.c[6];
      g[7] = (u0 * d2 + u2 * d0) * s + e * geo.c[7];
      g[8] = (u1 * d2 + u2 * d1) * s + e * geo.c[8];
    }
  }
  return true;
}

template <int P>
inline double residual(const Geometry<P>& geo, const double* y) {
  const double* m = geo.m;
  const double d0 = y[0] - geo.b[0], d1 = y[1] - geo.b[1], d2 = y[2] - geo.b[2];
  const double u0 = m[0] * d0 + m[1] * d1 + m[2] * d2;
  const double u1 = m[3] * d0 + m[4] * d1 + m[5] * d2;
  const double u2 = m[6] * d0 + m[7] * d1 + m[8] * d2;
  return geo.f * (std::sqrt(u0 * u0 + u1 * u1 + u2 * u2) - 1.0);
}

// Two doubles in one SSE2 register (GCC/Clang vector extension; plain x86-64 has SSE2, and the
// extension falls back to scalar code on other targets).
typedef double Pair __attribute__((vector_size(16)));

// The weighted normal equations JᵀWJ θ = −JᵀWr of one pass, their residual sum of squares and
// sample counts. add() is the innermost operation of every pass, so JᵀWJ is summed two columns
// at a time: row c of `h` holds entries (c, q) for q from c rounded down to even up to P padded
// to even (the symmetric upper triangle plus at most one spare entry per row), so each sample
// costs ⌈(P − c)/2⌉ paired multiply-adds per row instead of P − c scalar read-modify-writes.
template <int P>
struct NormalSums {
  static constexpr int kPairs = (P + 1) / 2;  // pairs per padded row
  Pair h[P * kPairs] = {};
  double jtr_sum[P] = {};
  double rss = 0.0;         // Σ w r²
  double weight_sum = 0.0;  // Σ w
  std::size_t used = 0;     // samples with w > 0
  bool valid = false;       // θ described an ellipsoid

  // A pass that needs only the gradient (see accumulate's kWithJtJ) skips the JᵀWJ sums.
  inline void add_gradient(const double* g, double r, double w) {
#pragma GCC unroll 9
    for (int c = 0; c < P; ++c) jtr_sum[c] += w * g[c] * r;
    rss += w * r * r;
    weight_sum += w;
    ++used;
  }
  // JᵀWJ of `other` (a pass at nearly the same θ) in place of this pass's own.
  void take_jtj(const NormalSums& other) { std::copy(other.h, other.h + P * kPairs, h); }
  inline void add(const double* g, double r, double w) {
    Pair gp[kPairs];
#pragma GCC unroll 5
    for (int j = 0; j < kPairs; ++j)
      gp[j] = Pair{g[2 * j], 2 * j + 1 < P ? g[2 * j + 1] : 0.0};
#pragma GCC unroll 9
    for (int c = 0; c < P; ++c) {
      const double wg = w * g[c];
      jtr_sum[c] += wg * r;
      const Pair wgp = {wg, wg};
#pragma GCC unroll 5
      for (int j = c / 2; j < kPairs; ++j) h[c * kPairs + j] += wgp * gp[j];
    }
    rss += w * r * r;
    weight_sum += w;
    ++used;
  }
  MatP<P> jtj() const {
    MatP<P> a;
    for (int c = 0; c < P; ++c)
      for (int q = c; q < P; ++q) a(q, c) = a(c, q) = h[c * kPairs + q / 2][q % 2];
    return a;
  }
  VecP<P> jtr() const { return Eigen::Map<const VecP<P>>(jtr_sum); }
};

// One pass over n samples at θ = t: `point(i, y)` writes normalised sample i to y[3];
// `weight(i, r)` gives its weight (0 = skip); `visit(i, r, used)` sees every sample (outlier
// lists, truncated costs). A θ that is not an ellipsoid returns valid = false and rss = ∞, so a
// solver rejects the step. kWithJtJ = false sums only JᵀWr and the RSS (a third of the cost).
template <int P, class PointOf, class WeightOf, class Visit, bool kWithJtJ = true>
NormalSums<P> accumulate(std::size_t n, const VecP<P>& t, PointOf point, WeightOf weight,
                         Visit visit) {
  NormalSums<P> acc;
  const Geometry<P> geo = geometry<P>(t);
  if (!geo.valid) {
    acc.rss = std::numeric_limits<double>::infinity();
    return acc;
  }
  acc.valid = true;
  double y[3], g[P], r = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    point(i, y);
    if (!residual_and_gradient<P>(geo, y, r, g)) {
      visit(i, std::numeric_limits<double>::infinity(), false);
      continue;
    }
    const double w = weight(i, r);
    visit(i, r, w > 0.0);
    if (!(w > 0.0)) continue;
    if constexpr (kWithJtJ)
      acc.add(g, r, w);
    else
      acc.add_gradient(g, r, w);
  }
  return acc;
}

template <int P, class PointOf, class WeightOf>
NormalSums<P> accumulate(std::size_t n, const VecP<P>& t, PointOf point, WeightOf weight) {
  return accumulate<P>(n, t, point, weight, [](std::size_t, double, bool) {});
}

}  // namespace magcal::detail
