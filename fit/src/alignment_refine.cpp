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
// Then one pass over every static sample at the subsample's solution computes each residual,
// the selection with that τ, the gradient and JᵀJ; the full-data solution is one Newton step from
// there (alignment_step: the plain dot-product cost, whose minimum differs from the normalised
// one's by a term of order σ², ≈ 0.01° here; or the joint step). The residual is linear in Q to
// ≈ |ω| ≤ 10⁻³ over that step (kAlignSubsampleSize), so it lands within ≈ 1 % of 1σ of the
// optimum; the reported per-sample residuals and selection are those of the pass.
#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>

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
// The χ² (2 degrees of freedom) quantile with the tail probability of |r| > 4.685σ for one
// Gaussian residual, 2.8·10⁻⁶: −2·ln(2.8·10⁻⁶) = 25.6. Noise alone rejects as few samples as the
// one-residual threshold does.
constexpr double kJointChi2 = 25.6;

inline double magnitude(double x) { return std::fabs(x); }
inline Pair magnitude(Pair x) { return Pair(Mask(x) & ~Mask(Pair{-0.0, -0.0})); }  // sign cleared

// Whether a sample is used at dip threshold τ (= kTukeyC·σ̂): for one sample (double, the
// subsample rounds) or two, one per lane (Pair, the full-data pass; a Mask). Both tests are
// evaluated, without a branch between them, and are false for a NaN. r/σ̂ by a multiplication:
// kTukeyC/τ is the same for every sample (computed once per loop), and a division per sample
// would stand on the full-data pass's longest dependency chain (residual → selection → sums).
template <class T>
auto consistent(T r, T radial_z, double threshold) {
  const T a = r * (kTukeyC / threshold);  // r/σ̂
  return both(magnitude(r) <= threshold, a * a + radial_z * radial_z <= kJointChi2);
}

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

// √ of both lanes in one instruction where the target has it (SSE2's sqrtpd; correctly rounded,
// so the same as two scalar square roots).
inline Pair lane_sqrt(Pair x) {
#if defined(__SSE2__)
  return __builtin_ia32_sqrtpd(x);
#else
  return pair_sqrt(x);
#endif
}

// The full-data pass at the subsample's solution (q, s): residual and selection of every static
// sample, and the sums of the consistent ones (Refinement). Most of the alignment's cost, so it
// runs two samples at a time, one per SIMD lane (ellipsoid_model.hpp's Pair), on scalar
// expressions, and works in the accelerometer frame: Q is orthogonal, so hᵢ = Q m̂ᵢ =
// QA(rawᵢ − b)/|QA(rawᵢ − b)| comes from one matrix (QA) and |mᵢ| = |QA(rawᵢ − b)|. The θ_m
// gradient needs Σwᵢ and the symmetric part of Σwᵢmᵢᵀ (alignment_joint.cpp), with wᵢ =
// (rᵢ/|mᵢ|)tᵢ, tᵢ = Qᵀĝᵢ − dᵢm̂ᵢ = Qᵀeᵢ, eᵢ = ĝᵢ − dᵢhᵢ: Σwᵢ = QᵀΣ(rᵢ/|mᵢ|)eᵢ and
// sym Σwᵢmᵢᵀ = Qᵀ·sym(Σrᵢeᵢhᵢᵀ)·Q, nine sums instead of the 21 of Σwᵢmᵢᵀ in full (fewer running
// sums than SIMD registers spill less). The selection is made on both lanes at once (masks, no
// branch or lane extraction per sample), and an odd last sample runs alone in lane 0 after the
// loop, so the loop has no test for it.
inline __attribute__((always_inline)) void full_data_pass_body(const StaticSet& set,
                                                               const Matrix3d& q, double s,
                                                               double threshold, Refinement& out) {
  const Matrix3d qa = q * set.soft_iron;
  double me[9];
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) me[3 * r + c] = qa(r, c);
  const double o0 = set.offset[0], o1 = set.offset[1], o2 = set.offset[2];
  const double f_ref = set.field_strength, inv_rmse = set.inv_rmse, sign = set.down_sign;
  Pair rss{}, sum_r{}, ur[3]{}, u_sum[3]{}, uu[6]{}, e_sum[3]{}, eh[6]{};
  // Plain pointers, not the set's vectors and spans: the stores through `residual` and `rejected`
  // could alias their data pointers, which the compiler would then reload after each sample.
  const std::size_t n = set.size();
  const std::size_t* index = set.index.get();
  const Vec3* magnetometer = set.magnetometer.data();
  const Vec3* accelerometer = set.accelerometer.data();
  double* residual = out.residual.data();
  // The rejected samples' indices are written branch-free: every sample's, the count advanced past
  // the rejected ones only.
  const std::unique_ptr<std::size_t[]> rejected(new std::size_t[n]);
  std::size_t n_rejected = 0;
  const Pair one{1.0, 1.0};
  // Samples ia and ib in lanes 0 and 1, `lanes` the lanes that hold a sample: stores their
  // residuals and adds the used ones to the sums; returns which lanes are used (bit 0: lane 0).
  const auto add = [&](std::size_t ia, std::size_t ib, Mask lanes) __attribute__((always_inline)) {
    const Vec3 &ra = magnetometer[ia], &rb = magnetometer[ib];
    const Vec3 &aa = accelerometer[ia], &ab = accelerometer[ib];
    const Pair x0 = Pair{ra[0], rb[0]} - o0, x1 = Pair{ra[1], rb[1]} - o1,
               x2 = Pair{ra[2], rb[2]} - o2;
    const Pair a0{aa[0], ab[0]}, a1{aa[1], ab[1]}, a2{aa[2], ab[2]};
    const Pair m0 = me[0] * x0 + me[1] * x1 + me[2] * x2;  // Q·A(raw − b)
    const Pair m1 = me[3] * x0 + me[4] * x1 + me[5] * x2;
    const Pair m2 = me[6] * x0 + me[7] * x1 + me[8] * x2;
    const Pair m_norm = lane_sqrt(m0 * m0 + m1 * m1 + m2 * m2);
    const Pair a_norm = lane_sqrt(a0 * a0 + a1 * a1 + a2 * a2);
    // A lane whose field or acceleration is zero has no direction: it is not used.
    const Mask ok = both(m_norm > 0.0, a_norm > 0.0);
    const Pair im = one / blend(ok, m_norm, one);
    const Pair ig = sign / blend(ok, a_norm, one);
    const Pair h0 = m0 * im, h1 = m1 * im, h2 = m2 * im;  // Q m̂
    const Pair g0 = a0 * ig, g1 = a1 * ig, g2 = a2 * ig;  // ĝ
    const Pair d = g0 * h0 + g1 * h1 + g2 * h2;
    const Pair r = d - s;
    residual[ib] = r[1];  // lane 1 first: when ib = ia (the odd tail) lane 0's is kept
    residual[ia] = r[0];
    const Pair z = (m_norm - f_ref) * inv_rmse;
    const Mask use = both(both(lanes, ok), consistent(r, z, threshold));
    const Pair w = Pair(use & Mask(one));  // 1 or 0
    const Pair rw = r * w;                 // the residual of a used lane, 0 otherwise
    rss += rw * r;
    sum_r += rw;
    const Pair u0 = h1 * g2 - h2 * g1, u1 = h2 * g0 - h0 * g2, u2 = h0 * g1 - h1 * g0;
    const Pair wu0 = w * u0, wu1 = w * u1, wu2 = w * u2;  // u = Q m̂ × ĝ of a used lane
    ur[0] += wu0 * r;
    ur[1] += wu1 * r;
    ur[2] += wu2 * r;
    u_sum[0] += wu0;
    u_sum[1] += wu1;
    u_sum[2] += wu2;
    uu[0] += wu0 * u0, uu[1] += wu1 * u0, uu[2] += wu2 * u0;
    uu[3] += wu1 * u1, uu[4] += wu2 * u1, uu[5] += wu2 * u2;
    const Pair e0 = g0 - d * h0, e1 = g1 - d * h1, e2 = g2 - d * h2;
    const Pair pn = rw * im, v0 = rw * e0, v1 = rw * e1, v2 = rw * e2;
    e_sum[0] += pn * e0;
    e_sum[1] += pn * e1;
    e_sum[2] += pn * e2;
    eh[0] += v0 * h0, eh[1] += v1 * h1, eh[2] += v2 * h2;
    eh[3] += v0 * h1 + v1 * h0, eh[4] += v0 * h2 + v2 * h0, eh[5] += v1 * h2 + v2 * h1;
    return lane_bits(use);
  };
  const Mask all_lanes{-1, -1};
  std::size_t k = 0;
  for (; k + 2 <= n; k += 2) {
    const std::size_t ia = index[k], ib = index[k + 1];
    const int bits = add(ia, ib, all_lanes);
    rejected[n_rejected] = ia;
    n_rejected += ~bits & 1;
    rejected[n_rejected] = ib;
    n_rejected += (~bits >> 1) & 1;
  }
  if (k < n) {  // alone in lane 0; lane 1 repeats it and is not used
    const std::size_t ia = index[k];
    rejected[n_rejected] = ia;
    n_rejected += ~add(ia, ia, Mask{-1, 0}) & 1;
  }
  out.rejected.assign(rejected.get(), rejected.get() + n_rejected);
  const auto sum = [](const Pair& p) { return p[0] + p[1]; };
  out.n_used = double(n - n_rejected);
  out.rss = sum(rss);
  out.sum_r = sum(sum_r);
  out.sum_ur = Vector3d(sum(ur[0]), sum(ur[1]), sum(ur[2]));
  Eigen::Matrix4d& h = out.align_information;
  h << sum(uu[0]), sum(uu[1]), sum(uu[2]), -sum(u_sum[0]), sum(uu[1]), sum(uu[3]), sum(uu[4]),
      -sum(u_sum[1]), sum(uu[2]), sum(uu[4]), sum(uu[5]), -sum(u_sum[2]), -sum(u_sum[0]),
      -sum(u_sum[1]), -sum(u_sum[2]), out.n_used;
  Matrix3d sym;  // sym(Σ rᵢeᵢhᵢᵀ)
  sym << sum(eh[0]), sum(eh[3]) / 2, sum(eh[4]) / 2, sum(eh[3]) / 2, sum(eh[1]), sum(eh[5]) / 2,
      sum(eh[4]) / 2, sum(eh[5]) / 2, sum(eh[2]);
  out.sum_w = q.transpose() * Vector3d(sum(e_sum[0]), sum(e_sum[1]), sum(e_sum[2]));
  out.sum_wm_sym = q.transpose() * sym * q;
}

// The same pass in the AVX encoding where the processor has it: the same 128-bit operations
// (bit-identical results; no FMA, which would round differently), but in the three-operand form,
// so the ≈ 37 register copies per pair that SSE2's two-operand form needs to keep an operand are
// gone. Chosen at run time: the build's baseline stays SSE2.
#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#define MAGCAL_AVX_PASS 1
__attribute__((target("avx"))) void full_data_pass_avx(const StaticSet& set, const Matrix3d& q,
                                                       double s, double threshold,
                                                       Refinement& out) {
  full_data_pass_body(set, q, s, threshold, out);
}
#endif

void full_data_pass(const StaticSet& set, const Matrix3d& q, double s, double threshold,
                    Refinement& out) {
#if defined(MAGCAL_AVX_PASS)
  // __builtin_cpu_init first: the answer must hold even before static constructors have run.
  static const bool avx = (__builtin_cpu_init(), __builtin_cpu_supports("avx"));
  if (avx) return full_data_pass_avx(set, q, s, threshold, out);
#endif
  full_data_pass_body(set, q, s, threshold, out);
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
