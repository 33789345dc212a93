// fit/src/alignment_refine.cpp — step (c): the fine rotation and the dip by robust least squares.
//
// Problem. Minimise Σ (dᵢ − s)² over the samples used, dᵢ = ĝᵢᵀ Q m̂ᵢ, Q = exp([ω]×)·Q₀ (ω in
// the accelerometer frame, Q₀ the current estimate, starting at the axis map) and s = sin dip.
// For a given Q the optimal s is the mean dot product, so the cost is the centred quadratic form
// vec(Q)ᵀ K vec(Q) with K = Σxxᵀ − (Σx)(Σx)ᵀ/n (alignment_detail.hpp). A direction error ε of
// either vector changes dᵢ by ε·cos(dip) only, so the rotation is chosen on that cost divided by
// cos² dip = 1 − s² (the squared dip residuals in radians): the plain dot-product cost also
// shrinks as Q turns the field towards gravity (dᵢ → 1 flattens every difference), and with
// attitudes bunched around one pose (an upright sensor) that false minimum at dip 90° is deeper
// than the true one. Gauss–Newton in ω:
// vec(exp([ω]×)Q) ≈ vec(Q) + Bω with B = rotation_jacobian(Q), so the step solves
// (BᵀKB) ω = −BᵀK vec(Q) — 3×3, from the moments alone, damped (Levenberg–Marquardt) and taken
// only when it lowers the cost. The residual is linear in Q and Q starts within a few degrees, so
// it converges in 2–4 steps. A direction with no information (rotation about gravity when the
// sensor only turned about the vertical) gets no step, leaving the axis map's value there.
//
// Robustness. Samples whose dip disagrees (a steel object near the sensor, a moving sample the
// |a| gate let through) are rejected by hard thresholding at τ = 4.685·σ̂, σ̂ = 1.4826·median|rᵢ|
// (Tukey's biweight gives such samples zero weight; the same constants as the magnetometer fit,
// robust.hpp). A disturbance moderate in both the dip and the field's magnitude is caught by
// the two residuals together: a sample is also rejected when (rᵢ/σ̂)² + zᵢ² > kJointChi2, zᵢ
// its radial residual |mᵢ| − F in units of the magnetometer fit's rms (StaticSet::radial_z).
// Breakdown. The first selection is made at the axis map itself, not at a least-squares solution:
// there the consistent samples' residuals are bounded by the few degrees of mounting error, the
// disagreeing ones are anywhere, and the dip (their median) and σ̂ (their MAD) hold until half the
// samples disagree. A least-squares start instead lets a third of the samples with their
// accelerometer turned by 45–90° pull the rotation by tens of degrees; σ̂ taken there is inflated
// by every sample's error alike and rejects almost nothing. From that start, each round's σ̂ is
// the MAD of the samples used (a Gaussian cut at 4.685σ keeps its MAD within 10⁻⁵ of σ's): the
// MAD of all samples, still inflated by the rejected ones (×1.7 with a third of them, ×2.5 with
// 45 %), would keep samples whose dip is off by 5–8°. On the subsample: solve, recompute
// residuals and τ, re-select, until the selection no longer changes.
// Then one pass over every static sample at the subsample's solution (alignment_pass.cpp)
// computes each residual, the selection with that τ, the gradient and JᵀJ; the full-data solution
// is one Newton step from there (alignment_step: the plain dot-product cost, whose minimum differs
// from the normalised one's by a term of order σ², ≈ 0.01° here; or the joint step). The residual
// is linear in Q to ≈ |ω| ≤ 10⁻³ over that step (kAlignSubsampleSize), so it lands within ≈ 1 % of
// 1σ of the optimum; the reported per-sample residuals and selection are those of the pass.
#include <algorithm>
#include <cmath>
#include <limits>

#include "alignment_detail.hpp"
#include "robust.hpp"

namespace magcal::detail {
namespace {

// Steps below this (radians) change nothing: 1e-10 rad is 6e-9°.
constexpr double kRotationTolerance = 1e-10;
// A step turns Q by at most 0.1 rad (6°): the fine rotation is a few degrees, so this only
// stops a step along a weakly determined direction from leaving the start's basin.
constexpr double kMaxStepRad = 0.1;
// Levenberg–Marquardt damping (relative to the diagonal): start almost at Gauss–Newton, ×10 on a
// rejected step, ÷10 on an accepted one; past kMaxDamping no step lowers the cost.
constexpr double kInitialDamping = 1e-6;
constexpr double kMinDamping = 1e-9;
constexpr double kMaxDamping = 1e12;
// Safety nets; a well-posed problem converges in 2–4 steps and 2–5 selection rounds.
constexpr int kMaxSteps = 30;

constexpr int kMaxSelectionRounds = 20;
// Eigenvalues of BᵀKB below this fraction of the largest carry no information (minimum-norm step).
constexpr double kNoInformationRatio = 1e-12;
// Minimises the centred cost of the samples in `moments` over Q from `q`: Levenberg–Marquardt
// (Marquardt's scaling; a step is taken only when it lowers the cost, at most kMaxStepRad long),
// so a weakly determined direction cannot throw the rotation into another basin.
Matrix3d solve_rotation(const Moments& moments, Matrix3d q, bool& converged) {
  converged = false;
  if (!(moments.n > 1)) return q;
  const Matrix9d xx = moments.full();
  const Matrix9d k = xx - moments.x * moments.x.transpose() / moments.n;
  // The cost in angle units: Σ(dᵢ − s)²/(1 − s²), s = mean dᵢ (see the header).
  const auto cost = [&](const Matrix3d& r) { return moments.angle_cost(vec(r)); };
  double current = cost(q);
  double damping = kInitialDamping;
  for (int step = 0; step < kMaxSteps; ++step) {
    const Eigen::Matrix<double, 9, 3> b = rotation_jacobian(q);
    const Vector9d v = vec(q);
    const double mean = moments.mean(v);
    const double cos2 = std::max(1.0 - mean * mean, kMinCos2);
    // Gauss–Newton model of the normalised cost: Hessian BᵀKB/cos², gradient of N/D.
    const Matrix3d h = b.transpose() * k * b / cos2;
    const Vector3d g = (b.transpose() * (k * v) +
                        v.dot(k * v) * mean / cos2 * b.transpose() * moments.x / moments.n) /
                       cos2;
    const double floor = kNoInformationRatio * std::max(h.diagonal().maxCoeff(), 1e-300);
    bool accepted = false;
    Vector3d omega = Vector3d::Zero();
    while (damping <= kMaxDamping) {
      Matrix3d a = h;
      for (int d = 0; d < 3; ++d) a(d, d) += damping * std::max(h(d, d), floor) + floor;
      omega = a.ldlt().solve(-g);
      if (!omega.allFinite()) return q;
      if (omega.norm() > kMaxStepRad) omega *= kMaxStepRad / omega.norm();
      const Matrix3d trial = rotation_exp(omega) * q;
      const double c = cost(trial);
      if (c <= current) {
        q = trial;
        current = c;
        damping = std::max(damping / 10.0, kMinDamping);
        accepted = true;
        break;
      }
      damping *= 10.0;
    }
    // No step lowers the cost (the minimum within rounding), or the step is negligible.
    if (!accepted || omega.norm() <= kRotationTolerance) {
      converged = true;
      break;
    }
  }
  return q;
}

double dot_residual(const Matrix3d& q, double s, const UnitPair& p) {
  return p.down.dot(q * p.field) - s;
}

// The 4×4 solve of a Newton step, minimum-norm in directions without information.
Eigen::Vector4d newton_step(const Eigen::Matrix4d& h, const Eigen::Vector4d& g) {
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix4d> eig(h);
  const Eigen::Vector4d lam = eig.eigenvalues();
  Eigen::Vector4d proj = eig.eigenvectors().transpose() * (-g);
  for (int a = 0; a < 4; ++a)
    proj[a] = lam[a] > kNoInformationRatio * lam[3] && lam[a] > 0.0 ? proj[a] / lam[a] : 0.0;
  return eig.eigenvectors() * proj;
}

// The breakdown-resistant start (see the header): the residuals at the axis map itself, about
// their median, and the threshold from their MAD. Fills r and threshold.
void robust_start(const std::vector<UnitPair>& sub, const Matrix3d& map, std::vector<double>& r,
                  std::vector<double>& scratch, double& threshold) {
  for (std::size_t k = 0; k < sub.size(); ++k) r[k] = dot_residual(map, 0.0, sub[k]);
  scratch = r;
  auto mid = scratch.begin() + scratch.size() / 2;
  std::nth_element(scratch.begin(), mid, scratch.end());
  const double s = *mid;
  for (double& v : r) v -= s;
  threshold = kTukeyC * robust_scale(r, scratch);
}

// 1.4826·median|rᵢ| over the samples used (floored as robust_scale is).
double used_scale(const std::vector<double>& r, const std::vector<char>& used,
                  std::vector<double>& scratch) {
  std::vector<double> kept;
  kept.reserve(r.size());
  for (std::size_t k = 0; k < r.size(); ++k)
    if (used[k]) kept.push_back(r[k]);
  if (kept.empty()) return robust_scale(r, scratch);
  return robust_scale(kept, scratch);
}

}  // namespace

Refinement refine(const StaticSet& set, const Moments& sub_moments, const Matrix3d& start,
                  bool robust) {
  Refinement out;
  const std::vector<UnitPair>& sub = set.sub_pairs;
  Matrix3d q = start;
  double threshold = std::numeric_limits<double>::infinity();
  bool converged = false;

  std::vector<char> used_sub(sub.size(), 1);
  Moments moments = sub_moments;
  std::vector<double> r(sub.size()), scratch;
  // Re-selects the subsample at `threshold` from the residuals r, keeping `moments` those of the
  // samples used; returns whether any sample changed.
  const auto select = [&] {
    bool changed = false;
    for (std::size_t k = 0; k < sub.size(); ++k) {
      const char now = consistent(r[k], sub[k].radial_z, threshold) ? 1 : 0;
      if (now == used_sub[k]) continue;
      changed = true;
      moments.add(sub[k].down, sub[k].field, now ? 1.0 : -1.0);
      used_sub[k] = now;
    }
    return changed;
  };
  if (robust) {
    robust_start(sub, start, r, scratch, threshold);
    select();
  }
  // Subsample rounds: solve, re-estimate the scale on the samples used, re-select.
  for (int round = 0; round < kMaxSelectionRounds; ++round) {
    q = solve_rotation(moments, q, converged);
    const double s = moments.mean(vec(q));
    for (std::size_t k = 0; k < sub.size(); ++k) r[k] = dot_residual(q, s, sub[k]);
    if (!robust) break;
    threshold = kTukeyC * used_scale(r, used_sub, scratch);
    if (!select()) break;
  }
  const double s = moments.mean(vec(q));

  out.residual.assign(set.magnetometer.size(), std::numeric_limits<double>::quiet_NaN());
  full_data_pass(set, q, s, threshold, out);
  out.q = q;
  out.s = s;
  out.threshold = threshold;
  out.used_sub = std::move(used_sub);
  out.sub_inliers = std::move(moments);
  out.converged = converged;
  return out;
}

AlignmentStep alignment_step(const Refinement& fit) {
  AlignmentStep out{fit.q, fit.s, fit.rss};
  if (!(fit.sub_inliers.n > 4) || !(fit.n_used > 4)) return out;
  const Eigen::Matrix4d& h = fit.align_information;
  Eigen::Vector4d g;
  g << fit.sum_ur, -fit.sum_r;
  const Eigen::Vector4d step = newton_step(h, g);
  if (!step.allFinite() || step.head<3>().norm() > kMaxStepRad) return out;
  out.q = rotation_exp(step.head<3>()) * fit.q;
  out.s = fit.s + step[3];
  out.rss = std::max(0.0, fit.rss + g.dot(step));
  return out;
}

}  // namespace magcal::detail
