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
// two samples at a time (one per SIMD lane), fully unrolled for the fixed P. Passes never
// materialise the N×P Jacobian; only the lower triangle of the symmetric JᵀWJ is summed
// (P(P+1)/2 products instead of P²).
#pragma once

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <vector>

namespace magcal::detail {

// Eigenvalue ratio (smallest/largest of a normal-equations matrix JᵀWJ or a Hessian) below which
// a parameter combination counts as not determined at all: the solvers floor eigenvalues there
// before inverting, and the callers report the combination as singular. 1e-12 is ~10⁴ ε of
// double precision: far below any ratio a determined, O(1)-normalised problem produces.
constexpr double kSingularRatio = 1e-12;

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

// Two doubles in one SSE2 register (GCC/Clang vector extension: baseline x86-64 has SSE2, and on
// other targets the compiler maps it to their vectors or to scalar code). Every pass works on two
// samples at once, one per lane: the arithmetic of a residual and of its normal-equation update
// is the same for every sample, so this halves the instructions of the innermost loop.
typedef double Pair __attribute__((vector_size(16)));

inline Pair pair_sqrt(Pair x) { return Pair{std::sqrt(x[0]), std::sqrt(x[1])}; }

// Residuals r and gradients g = ∂r/∂θ of two normalised samples (one per lane). With
// d = y − b, u = M d, n = |u|, e = n − 1, r = F_y·e:
//   ∂n/∂b = −M u / n;   ∂n/∂M_jk = u_j d_k / n  (off-diagonal parameters touch M_jk and M_kj);
//   ∂r/∂θ = F_y·∂n/∂θ + e·c.
// Returns |u| per lane: a lane with |u| ≤ kTinyNorm sits on the fitted centre, has no defined
// gradient, and must be given weight 0 and zeroed by the caller (see zero_lane).
template <int P>
inline Pair residual_and_gradient(const Geometry<P>& geo, const Pair* y, Pair& r, Pair* g) {
  const double* m = geo.m;
  const Pair d0 = y[0] - geo.b[0], d1 = y[1] - geo.b[1], d2 = y[2] - geo.b[2];
  const Pair u0 = m[0] * d0 + m[1] * d1 + m[2] * d2;
  const Pair u1 = m[3] * d0 + m[4] * d1 + m[5] * d2;
  const Pair u2 = m[6] * d0 + m[7] * d1 + m[8] * d2;
  const Pair n = pair_sqrt(u0 * u0 + u1 * u1 + u2 * u2);
  const Pair s = geo.f / n;
  const Pair e = n - 1.0;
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
  return n;
}

template <int P>
inline void zero_lane(int lane, Pair& r, Pair* g) {
  r[lane] = 0.0;
  for (int k = 0; k < P; ++k) g[k][lane] = 0.0;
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

// The weighted normal equations JᵀWJ θ = −JᵀWr of one pass, their residual sum of squares and
// sample counts. Sums are kept per lane (packed lower triangle of JᵀWJ) and folded on reading.
template <int P>
class NormalSums {
 public:
  static constexpr int kPacked = P * (P + 1) / 2;
  std::size_t used = 0;  // samples with w > 0
  bool valid = false;    // θ described an ellipsoid

  // Two samples' rows g[P] (lanes), residuals r and weights w (a lane of weight 0 adds nothing;
  // its g and r must be finite). kWithJtJ = false sums only JᵀWr and the RSS.
  template <bool kWithJtJ = true>
  inline void add(const Pair* g, Pair r, Pair w) {
    int k = 0;
#pragma GCC unroll 9
    for (int c = 0; c < P; ++c) {
      const Pair wg = w * g[c];
      jtr_[c] += wg * r;
      if constexpr (kWithJtJ) {
#pragma GCC unroll 9
        for (int q = c; q < P; ++q) h_[k++] += wg * g[q];
      }
    }
    rss_ += w * r * r;
    weight_ += w;
    used += (w[0] > 0.0) + (w[1] > 0.0);
  }
  // JᵀWJ of `other` (a pass at nearly the same θ) in place of this pass's own.
  void take_jtj(const NormalSums& other) { std::copy(other.h_, other.h_ + kPacked, h_); }

  MatP<P> jtj() const {
    MatP<P> a;
    int k = 0;
    for (int c = 0; c < P; ++c)
      for (int q = c; q < P; ++q, ++k) a(q, c) = a(c, q) = h_[k][0] + h_[k][1];
    return a;
  }
  VecP<P> jtr() const {
    VecP<P> v;
    for (int c = 0; c < P; ++c) v[c] = jtr_[c][0] + jtr_[c][1];
    return v;
  }
  // Σ w r² (∞ when θ was not an ellipsoid, so that a solver rejects the step) and Σ w.
  double rss() const { return valid ? rss_[0] + rss_[1] : std::numeric_limits<double>::infinity(); }
  double weight_sum() const { return weight_[0] + weight_[1]; }

 private:
  Pair h_[kPacked] = {};
  Pair jtr_[P] = {};
  Pair rss_ = {0.0, 0.0};
  Pair weight_ = {0.0, 0.0};
};

// One pass over n samples at θ = t: `point(i, y)` writes normalised sample i to y[3];
// `weight(i, r)` gives its weight (0 = skip); `visit(i, r, used)` sees every sample, in order
// (outlier lists, truncated costs; r = ∞ for a sample on the centre). A θ that is not an
// ellipsoid returns valid = false (rss() = ∞). kWithJtJ = false sums only JᵀWr and the RSS (a
// third of the cost).
template <int P, bool kWithJtJ = true, class PointOf, class WeightOf, class Visit>
NormalSums<P> accumulate(std::size_t n, const VecP<P>& t, PointOf point, WeightOf weight,
                         Visit visit) {
  NormalSums<P> acc;
  const Geometry<P> geo = geometry<P>(t);
  if (!geo.valid) return acc;
  acc.valid = true;
  double ya[3], yb[3];
  Pair y[3], r, g[P];
  for (std::size_t i = 0; i < n; i += 2) {
    const bool pair = i + 1 < n;
    point(i, ya);
    if (pair) point(i + 1, yb);
    for (int k = 0; k < 3; ++k) y[k] = Pair{ya[k], pair ? yb[k] : ya[k]};
    const Pair norm = residual_and_gradient<P>(geo, y, r, g);
    Pair w = {0.0, 0.0};
    for (int lane = 0; lane < 1 + int(pair); ++lane) {
      if (norm[lane] > kTinyNorm) {
        w[lane] = weight(i + lane, r[lane]);
        visit(i + lane, r[lane], w[lane] > 0.0);
      } else {
        visit(i + lane, std::numeric_limits<double>::infinity(), false);
        zero_lane<P>(lane, r, g);
      }
    }
    if (w[0] > 0.0 || w[1] > 0.0) acc.template add<kWithJtJ>(g, r, w);
  }
  return acc;
}

template <int P, class PointOf, class WeightOf>
NormalSums<P> accumulate(std::size_t n, const VecP<P>& t, PointOf point, WeightOf weight) {
  return accumulate<P>(n, t, point, weight, [](std::size_t, double, bool) {});
}

}  // namespace magcal::detail
