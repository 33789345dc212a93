// fit/src/alignment_refine.cpp — step (c): the fine rotation and the dip by robust least squares.
//
// Problem. Minimise Σ (ĝᵢᵀ Q m̂ᵢ − s)² over the samples used, Q = exp([ω]×)·Q₀ (ω in the
// accelerometer frame, Q₀ the current estimate, starting at the axis map) and s = sin dip. For a
// given Q the optimal s is the mean dot product, so the cost is the centred quadratic form
// vec(Q)ᵀ K vec(Q) with K = Σxxᵀ − (Σx)(Σx)ᵀ/n (alignment_detail.hpp). Gauss–Newton in ω:
// vec(exp([ω]×)Q) ≈ vec(Q) + Bω with B = rotation_jacobian(Q), so the step solves
// (BᵀKB) ω = −BᵀK vec(Q) — 3×3, from the moments alone. The residual is linear in Q and Q starts
// within a few degrees, so it converges in 2–3 steps. Directions of BᵀKB with no information
// (rotation about gravity when the sensor only turned about the vertical) get no step
// (minimum-norm solve), leaving the axis map's value there.
//
// Robustness. Samples whose dip disagrees (a steel object near the sensor, a moving sample the
// |a| gate let through) are rejected by hard thresholding at τ = 4.685·σ̂, σ̂ = 1.4826·median|rᵢ|
// (Tukey's biweight gives such samples zero weight; the same constants as the magnetometer fit,
// robust.hpp). A disturbance moderate in both the dip and the field's magnitude is caught by
// the two residuals together: a sample is also rejected when (rᵢ/σ̂)² + zᵢ² > kJointChi2, zᵢ
// its radial residual |mᵢ| − F in units of the magnetometer fit's rms (StaticSet::radial_z). On the
// subsample: solve, recompute residuals and τ, re-select, until the selection no longer changes.
// Then on every static sample with that τ: one pass selects and sums the moments, Gauss–Newton
// solves in moment space, and further passes only move the samples whose status changed between the
// sums (adding or subtracting their xxᵀ) until none does.
#include <cmath>
#include <limits>

#include "alignment_detail.hpp"
#include "robust.hpp"

namespace magcal::detail {
namespace {

// Gauss–Newton steps below this (radians) change nothing: 1e-10 rad is 6e-9°.
constexpr double kRotationTolerance = 1e-10;
// Safety nets; a well-posed problem converges in 2–4 steps and 2–5 selection rounds.
constexpr int kMaxGaussNewtonSteps = 20;
constexpr int kMaxSelectionRounds = 20;
constexpr int kMaxFullDataPasses = 6;
// Eigenvalues of BᵀKB below this fraction of the largest carry no information (minimum-norm step).
constexpr double kNoInformationRatio = 1e-12;
// The χ² (2 degrees of freedom) quantile with the tail probability of |r| > 4.685σ for one
// Gaussian residual, 2.8·10⁻⁶: −2·ln(2.8·10⁻⁶) = 25.6. Noise alone rejects as few samples as the
// one-residual threshold does.
constexpr double kJointChi2 = 25.6;

// Whether sample k is used at dip threshold τ (= kTukeyC·σ̂).
bool consistent(double r, double radial_z, double threshold) {
  if (!(std::fabs(r) <= threshold)) return false;
  const double a = r * kTukeyC / threshold;  // r/σ̂
  return a * a + radial_z * radial_z <= kJointChi2;
}

// Minimises the centred cost of the samples in `moments` over Q from `q`.
Matrix3d solve_rotation(const Moments& moments, Matrix3d q, bool& converged) {
  converged = false;
  if (!(moments.n > 1)) return q;
  const Matrix9d xx = moments.full();
  const Matrix9d k = xx - moments.x * moments.x.transpose() / moments.n;
  for (int step = 0; step < kMaxGaussNewtonSteps; ++step) {
    const Eigen::Matrix<double, 9, 3> b = rotation_jacobian(q);
    const Vector9d kv = k * vec(q);
    const Matrix3d h = b.transpose() * k * b;
    const Vector3d g = b.transpose() * kv;
    const Eigen::SelfAdjointEigenSolver<Matrix3d> eig(h);
    const Vector3d lam = eig.eigenvalues();
    Vector3d proj = eig.eigenvectors().transpose() * (-g);
    for (int a = 0; a < 3; ++a)
      proj[a] = lam[a] > kNoInformationRatio * lam[2] && lam[a] > 0.0 ? proj[a] / lam[a] : 0.0;
    const Vector3d omega = eig.eigenvectors() * proj;
    if (!omega.allFinite()) return q;
    q = rotation_exp(omega) * q;
    if (omega.norm() <= kRotationTolerance) {
      converged = true;
      break;
    }
  }
  return q;
}

double dot_residual(const Matrix3d& q, double s, const Vector3d& down, const Vector3d& field) {
  return down.dot(q * field) - s;
}

}  // namespace

Refinement refine(const StaticSet& set, const std::vector<std::size_t>& sub, const Matrix3d& start,
                  bool robust) {
  Refinement out;
  const double inf = std::numeric_limits<double>::infinity();
  Matrix3d q = start;
  double threshold = inf;
  bool converged = false;

  // Subsample rounds: solve, re-estimate the scale, re-select.
  std::vector<char> used_sub(sub.size(), 1);
  Moments moments;
  for (std::size_t k : sub) moments.add(set.down[k], set.field[k]);
  std::vector<double> r(sub.size()), scratch;
  for (int round = 0; round < kMaxSelectionRounds; ++round) {
    q = solve_rotation(moments, q, converged);
    const double s = moments.mean(vec(q));
    for (std::size_t k = 0; k < sub.size(); ++k)
      r[k] = dot_residual(q, s, set.down[sub[k]], set.field[sub[k]]);
    if (!robust) break;
    threshold = kTukeyC * robust_scale(r, scratch);
    bool changed = false;
    for (std::size_t k = 0; k < sub.size(); ++k) {
      const char now = consistent(r[k], set.radial_z[sub[k]], threshold);
      if (now == used_sub[k]) continue;
      changed = true;
      moments.add(set.down[sub[k]], set.field[sub[k]], now ? 1.0 : -1.0);
      used_sub[k] = now;
    }
    if (!changed) break;
  }

  // Every static sample, with the subsample's threshold.
  const std::size_t n = set.size();
  out.used.assign(n, 0);
  out.residual.assign(n, 0.0);
  Moments all;
  double s = moments.mean(vec(q));
  for (std::size_t i = 0; i < n; ++i) {
    const double ri = dot_residual(q, s, set.down[i], set.field[i]);
    if (consistent(ri, set.radial_z[i], threshold)) {
      out.used[i] = 1;
      all.add(set.down[i], set.field[i]);
    }
  }
  for (int pass = 0; pass < kMaxFullDataPasses; ++pass) {
    q = solve_rotation(all, q, converged);
    s = all.mean(vec(q));
    bool changed = false;
    for (std::size_t i = 0; i < n; ++i) {
      const double ri = dot_residual(q, s, set.down[i], set.field[i]);
      out.residual[i] = ri;
      const char now = consistent(ri, set.radial_z[i], threshold);
      if (now == out.used[i]) continue;
      changed = true;
      all.add(set.down[i], set.field[i], now ? 1.0 : -1.0);
      out.used[i] = now;
    }
    if (!changed) break;
    converged = false;
  }
  out.q = q;
  out.s = s;
  out.threshold = threshold;
  out.rss = all.centred_cost(vec(q));
  out.inliers = std::move(all);
  out.converged = converged;
  return out;
}

}  // namespace magcal::detail
