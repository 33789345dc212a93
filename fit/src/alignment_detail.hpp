// fit/src/alignment_detail.hpp — what the alignment steps share. Internal (Eigen); never include
// from a public header.
//
// Data flow (alignment.cpp runs it):
//   (a) alignment_static.cpp   quasi-static samples: |a| within kQuasiStaticTolerance of its median
//   (e) alignment_accel.cpp    optional accelerometer offset and per-axis scale from those samples
//   (b) alignment_axis_map.cpp the right-angle part among the 48 signed axis permutations
//   (c) alignment_refine.cpp   robust least squares for the fine rotation and the dip
//       alignment_pass.cpp     its full-data pass, several samples per SIMD register
//   (d) alignment_uncertainty.cpp covariance, 1σ, predicted heading error
//
// The least-squares problem of (b)–(d). For static sample i with unit down ĝᵢ and unit calibrated
// field m̂ᵢ, the residual is rᵢ = ĝᵢᵀ Q m̂ᵢ − s (Q the mag→accel matrix, s = sin dip). It is linear
// in the nine entries of Q: rᵢ = xᵢ·vec(Q) − s with xᵢ = ĝᵢ ⊗ m̂ᵢ (xᵢ[3j+k] = ĝᵢ_j m̂ᵢ_k, vec
// row-major). So for a fixed set of samples, every sum the solver needs is a linear function of
// the moments Σxᵢxᵢᵀ (9×9), Σxᵢ and the count (struct Moments): the cost function, its gradient
// and Gauss–Newton normal equations for any Q cost O(9²), whatever the number of samples. Passes
// over the samples are only needed to compute residuals (to decide which samples are rejected)
// and to change the moments of the samples whose status changed.
#pragma once

#include <Eigen/Dense>
#include <cstddef>
#include <limits>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "ellipsoid_model.hpp"  // Pair: two doubles in one SIMD register
#include "magcal/alignment.hpp"
#include "robust.hpp"  // kTukeyC

namespace magcal::detail {

// Selections two samples at a time, one per SIMD lane, without a branch per lane: a comparison of
// Pairs gives a Mask (all bits set in a lane where it holds, none where it does not).
using Mask = decltype(Pair{} < Pair{});

// Both masks' lanes set. GCC's SSE2 andpd builtin where it has one: GCC 12 turns `a & b` of two
// comparison results into a per-lane extraction and rebuild (Clang has no such builtin and no
// need of it).
inline Mask both(Mask a, Mask b) {
#if defined(__SSE2__) && !defined(__clang__)
  return Mask(__builtin_ia32_andpd(Pair(a), Pair(b)));
#else
  return a & b;
#endif
}
inline bool both(bool a, bool b) { return a & b; }  // no branch between the two tests
// Bit 0 set when lane 0 of the mask is, bit 1 for lane 1 (SSE2's movmskpd where the target has
// it).
inline int lane_bits(Mask m) {
#if defined(__SSE2__)
  return __builtin_ia32_movmskpd(Pair(m));
#else
  return int(m[0] & 1) | int(m[1] & 2);
#endif
}

inline double magnitude(double x) { return std::fabs(x); }

// For any vector of doubles (Pair, and alignment_pass.cpp's four lanes, used only in code compiled
// for AVX2): both masks' lanes set (Mask has its own above), a where m is set and b elsewhere
// (bitwise: `m ? a : b` is compiled per lane with branches), |x| (sign bits cleared). Always
// inlined, at every optimisation level: an out-of-line copy would be compiled for the baseline,
// which passes 32-byte vectors differently from the AVX2 caller (a crash, not a slowdown).
template <class M>
__attribute__((always_inline)) inline M both(M a, M b) {
  return a & b;
}
template <class M, class V>
__attribute__((always_inline)) inline V blend(M m, V a, V b) {
  return V((m & M(a)) | (~m & M(b)));
}
template <class V>
__attribute__((always_inline)) inline V magnitude(V x) {
  using M = decltype(x < x);
  return V(M(x) & ~M(-V{}));  // −V{} is −0.0 in every lane: the sign bits
}

using Eigen::Matrix3d;
using Eigen::Vector3d;
using Vector9d = Eigen::Matrix<double, 9, 1>;
using Matrix9d = Eigen::Matrix<double, 9, 9>;

// The iterative work of (b) and (c) runs on a time-stratified subsample of at most this many
// static samples (as the magnetometer fit does, fit.cpp, with 500 for its 9 parameters): 250 are
// ≈ 60 per parameter of the 4-parameter alignment, put the robust scale within ≈ 7 % (1.1/√n)
// and the solution within √(N/250) full-data 1σ of the answer, from which one Newton step with
// the full data's gradient and JᵀJ (one pass over them) lands on it: the residual is linear in Q
// to ≈ |ω| over that step, 10⁻³ even at N = 10⁶.
inline constexpr std::size_t kAlignSubsampleSize = 250;

// One quasi-static sample as the alignment sees it.
struct UnitPair {
  Vector3d down = Vector3d::Zero();   // unit gravity direction, accelerometer frame
  Vector3d field = Vector3d::Zero();  // unit calibrated field, magnetometer frame
  double norm = 0.0;                  // |A(raw − b)|, data unit
  double radial_z = 0.0;  // (norm − F) / rmse: the radial residual, standardised (∞ if norm 0)
};

// The quasi-static samples that are not magnetometer outliers: their input indices, the unit
// vectors of a stratified subsample of them, and what it takes to compute any one's (the
// full-data pass computes them on the fly instead of storing N of them).
struct StaticSet {
  // Input index of each static sample, ascending: size() of them in a buffer with room for every
  // input sample (static_set() writes it branch-free).
  std::unique_ptr<std::size_t[]> index;
  std::size_t count = 0;
  std::vector<std::size_t> sub;     // positions (into index) of the subsample
  std::vector<UnitPair> sub_pairs;  // their unit vectors, parallel to sub
  std::span<const Vec3> magnetometer, accelerometer;
  Matrix3d soft_iron = Matrix3d::Identity();
  Vector3d offset = Vector3d::Zero();
  double field_strength = 1.0;
  double inv_rmse = 0.0;
  double down_sign = -1.0;  // specific force: down = −a/|a|
  std::size_t size() const { return count; }
  UnitPair pair(std::size_t position) const {
    const std::size_t i = index[position];
    const Vec3& raw = magnetometer[i];
    const Vec3& a = accelerometer[i];
    const Vector3d m =
        soft_iron * Vector3d(raw[0] - offset[0], raw[1] - offset[1], raw[2] - offset[2]);
    const Vector3d g(a[0], a[1], a[2]);
    UnitPair p;
    p.norm = m.norm();
    const double g_norm = g.norm();
    if (!(p.norm > 0.0) || !(g_norm > 0.0)) {
      p.radial_z = std::numeric_limits<double>::infinity();
      return p;
    }
    p.field = m / p.norm;
    p.down = g * (down_sign / g_norm);
    p.radial_z = (p.norm - field_strength) * inv_rmse;
    return p;
  }
};

// Positions 0..n−1 of a time-stratified subsample of at most `cap` of n items: ⌊k·n/m⌋.
std::vector<std::size_t> stratified(std::size_t n, std::size_t cap);

// x = down ⊗ field (see the header).
inline Vector9d kron(const Vector3d& down, const Vector3d& field) {
  Vector9d x;
  for (int j = 0; j < 3; ++j)
    for (int k = 0; k < 3; ++k) x[3 * j + k] = down[j] * field[k];
  return x;
}
// vec(Q), row-major: vec(Q)·kron(g, m) = gᵀ Q m.
inline Vector9d vec(const Matrix3d& q) {
  Vector9d v;
  for (int j = 0; j < 3; ++j)
    for (int k = 0; k < 3; ++k) v[3 * j + k] = q(j, k);
  return v;
}

// cos² dip floor of the angle cost (dip within 0.06° of ±90°: not a magnetic field on Earth
// outside the poles' immediate vicinity).
inline constexpr double kMinCos2 = 1e-6;

// Moments of x over a set of samples.
struct Moments {
  Matrix9d lower = Matrix9d::Zero();  // lower triangle of Σ x xᵀ
  Vector9d x = Vector9d::Zero();      // Σ x
  double n = 0.0;                     // count
  // One sample in (sign +1) or out (−1).
  void add(const Vector3d& down, const Vector3d& field, double sign = 1.0) {
    const Vector9d v = kron(down, field);
    const Vector9d sv = sign * v;
    for (int c = 0; c < 9; ++c)
      for (int r = c; r < 9; ++r) lower(r, c) += sv[r] * v[c];
    x += sv;
    n += sign;
  }
  Matrix9d full() const;  // Σ x xᵀ
  // Σ (x·v − s)² for s = mean x·v (the least-squares dip for this Q): the cost of Q.
  double centred_cost(const Vector9d& v) const;
  double mean(const Vector9d& v) const { return n > 0 ? x.dot(v) / n : 0.0; }
  // centred_cost / (1 − mean²): the squared dip residuals in radians (a direction error ε moves a
  // dot product by ε·cos dip). cos² dip is floored at kMinCos2.
  double angle_cost(const Vector9d& v) const;
};

// Σ v vᵀ (lower triangle) and Σ v of vectors v of size P, two vectors at a time, one per SIMD
// lane (ellipsoid_model.hpp's Pair): half the instructions of summing them one by one, and far
// fewer than a general rank update of small fixed-size matrices.
template <int P>
class LowerSums {
 public:
  void add(const double* v) {
    double* lane = lane_ == 0 ? first_ : second_;
    for (int r = 0; r < P; ++r) lane[r] = v[r];
    if (++lane_ == 2) flush();
  }
  void flush() {
    if (lane_ == 0) return;
    if (lane_ == 1)
      for (int r = 0; r < P; ++r) second_[r] = 0.0;
    Pair v[P];
    for (int r = 0; r < P; ++r) v[r] = Pair{first_[r], second_[r]};
    // Fully unrolled (P is a constant): the index arithmetic would otherwise cost more than the
    // products.
    int idx = 0;
#pragma GCC unroll 16
    for (int c = 0; c < P; ++c)
#pragma GCC unroll 16
      for (int r = c; r < P; ++r) products_[idx++] += v[r] * v[c];
    for (int r = 0; r < P; ++r) sum_[r] += v[r];
    count_ += lane_;
    lane_ = 0;
  }
  // The full symmetric Σ v vᵀ, Σ v and the count (after flush()).
  Eigen::Matrix<double, P, P> outer() const {
    Eigen::Matrix<double, P, P> m;
    int idx = 0;
    for (int c = 0; c < P; ++c)
      for (int r = c; r < P; ++r, ++idx) m(r, c) = m(c, r) = products_[idx][0] + products_[idx][1];
    return m;
  }
  Eigen::Matrix<double, P, 1> sum() const {
    Eigen::Matrix<double, P, 1> v;
    for (int r = 0; r < P; ++r) v[r] = sum_[r][0] + sum_[r][1];
    return v;
  }
  double count() const { return double(count_); }

 private:
  Pair products_[P * (P + 1) / 2] = {};
  Pair sum_[P] = {};
  double first_[P] = {}, second_[P] = {};
  int lane_ = 0;
  long count_ = 0;
};

// The moments of many samples (the subsample's), summed with LowerSums.
Moments moments_of(const std::vector<struct UnitPair>& pairs);

// The columns ∂vec(exp([ω]×)Q)/∂ω_a at ω = 0: vec([e_a]× Q). Residual gradient: uᵢ = Bᵀxᵢ =
// Q m̂ᵢ × ĝᵢ.
Eigen::Matrix<double, 9, 3> rotation_jacobian(const Matrix3d& q);
// exp([ω]×) (Rodrigues).
Matrix3d rotation_exp(const Vector3d& omega);
// Rotation vector of a proper rotation (inverse of rotation_exp for angles < π).
Vector3d rotation_log(const Matrix3d& r);

// ---------------------------------------------------------------- (a) quasi-static ----------

inline double squared_norm(const Vec3& a) { return a[0] * a[0] + a[1] * a[1] + a[2] * a[2]; }

// The quasi-static band: |a| within kQuasiStaticTolerance of the median |a| of the nonzero,
// finite readings (alignment_static.cpp). median_norm is 0 when every reading is zero.
struct StaticBand {
  double median_norm = 0.0;
  double low2 = 0.0, high2 = 0.0;  // limits of |a|²
  // For one |a|² (double: a bool) or two (Pair: a Mask).
  template <class T>
  auto contains_squared(T q) const {
    return both(q >= low2, q <= high2);
  }
  bool contains(const Vec3& a) const { return contains_squared(squared_norm(a)); }
};
StaticBand quasi_static_band(std::span<const Vec3> accel);

// ---------------------------------------------------------------- (e) accelerometer ---------

struct AccelModel {
  AccelCalibration report;
  Vector3d offset = Vector3d::Zero();
  Vector3d gain = Vector3d::Ones();  // calibrated = gain ⊙ (raw − offset), |calibrated| ≈ 1 at rest
};
// Fits offset and per-axis gain to the samples `gate` marks static (robust: Tukey hard rejection
// of moving samples). report.fitted is false, with why_not, when the attitudes do not identify
// them (singular or 1σ above the limits).
AccelModel fit_accelerometer(std::span<const Vec3> accel, const StaticBand& band);

// ---------------------------------------------------------------- (b) axis map --------------

struct AxisMapChoice {
  Matrix3d map = Matrix3d::Identity();  // signed permutation, accel = map · mag
  double contrast = 0.0;                // runner-up's robust dip scatter / the chosen one's
  bool sign_from_handedness = false;
  bool sign_ambiguous = false;  // |dip| too small for its sign to pick S or −S
  std::string note;             // how the sign was chosen
};
// Ranks the 48 signed permutations on the subsample of `set` by the scatter of ĝ·(P m̂) and picks
// the one with the least robust scatter; S vs −S by options (see alignment.hpp).
AxisMapChoice choose_axis_map(const StaticSet& set, const Moments& sub_moments,
                              const AlignmentOptions& options);
// "+y,+x,-z" for a signed permutation.
std::string axis_map_words(const Matrix3d& map);

// ---------------------------------------------------------------- (c) refinement ------------

struct Refinement {
  Matrix3d q = Matrix3d::Identity();  // mag → accel, the subsample's solution
  double s = 0.0;                     // sin dip, likewise
  double threshold = 0.0;             // rejection |r| > threshold (∞ when not robust)
  std::vector<char> used_sub;         // per subsample sample: consistent
  Moments sub_inliers;                // moments of the subsample's consistent samples
  // The full-data pass at (q, s): per input sample (set.magnetometer.size() entries), the residual
  // rᵢ = ĝᵢᵀ Q m̂ᵢ − s of a static sample, consistent or not, and NaN for the others; the input
  // indices of the static samples that are not consistent, ascending; sums over the consistent
  // ones.
  std::vector<double> residual;
  std::vector<std::size_t> rejected;
  double n_used = 0.0;
  double rss = 0.0;  // Σ rᵢ²
  // Gradients: Σuᵢrᵢ and Σrᵢ for (ω, s) (uᵢ = Q m̂ᵢ × ĝᵢ); Σwᵢ and the symmetric part of
  // Σwᵢmᵢᵀ (all that the gradient uses) with wᵢ = rᵢtᵢ for θ_m (alignment_joint.cpp).
  Vector3d sum_ur = Vector3d::Zero();
  double sum_r = 0.0;
  Vector3d sum_w = Vector3d::Zero();
  Matrix3d sum_wm_sym = Matrix3d::Zero();
  bool converged = false;
  // JᵀJ of the dip residual in (ω, s) over the samples used, [[Σuuᵀ, −Σu], [−Σuᵀ, n]], at (q, s).
  Eigen::Matrix4d align_information = Eigen::Matrix4d::Zero();
};
// The χ² (2 degrees of freedom) quantile with the tail probability of |r| > 4.685σ for one
// Gaussian residual, 2.8·10⁻⁶: −2·ln(2.8·10⁻⁶) = 25.6. Noise alone rejects as few samples as the
// one-residual threshold does (alignment_refine.cpp's header: the two tests together).
inline constexpr double kJointChi2 = 25.6;

// Whether a sample is used at dip threshold τ (= kTukeyC·σ̂), r its dip residual and radial_z its
// radial one in units of the magnetometer fit's rms: for one sample (double, the subsample rounds:
// a bool) or one per lane (Pair or Quad, the full-data pass: a mask). Both tests are evaluated,
// without a branch between them, and are false for a NaN. r/σ̂ by a multiplication: kTukeyC/τ is
// the same for every sample (the compiler computes it once per loop), and a division per sample
// would stand on the full-data pass's longest dependency chain (residual → selection → sums).
template <class T>
__attribute__((always_inline)) inline auto consistent(T r, T radial_z, double threshold) {
  const T a = r * (kTukeyC / threshold);  // r/σ̂
  return both(magnitude(r) <= threshold, a * a + radial_z * radial_z <= kJointChi2);
}

// From `start` (the axis map): robust rounds on the subsample (its moments `sub_moments`), then
// the full-data pass at the subsample's solution.
Refinement refine(const StaticSet& set, const Moments& sub_moments, const Matrix3d& start,
                  bool robust);

// The Newton step of the alignment alone from the refinement's sums: the full-data solution.
struct AlignmentStep {
  Matrix3d q = Matrix3d::Identity();
  double s = 0.0;
  double rss = 0.0;  // at the new point (quadratic model: rss + gᵀδ)
};
AlignmentStep alignment_step(const Refinement& fit);

// The full-data pass at (q, s) with rejection threshold `threshold` (alignment_pass.cpp): fills
// out.residual (sized beforehand to the input samples; it writes the static samples' entries),
// out.rejected, out.n_used and the sums of Refinement. The set's spans hold the samples its index
// refers to. `lanes` chooses the encoding: the widest the processor has, or the baseline's two
// lanes; the two give the same residuals and selection, and sums equal to rounding (tests compare
// them).
enum class PassLanes { widest, two };
void full_data_pass(const StaticSet& set, const Matrix3d& q, double s, double threshold,
                    Refinement& out, PassLanes lanes = PassLanes::widest);

// ---------------------------------------------------------------- (d) uncertainty -----------

// Parameters of the covariance (alignment_uncertainty.cpp's header): e = (θ_m, ω, s), θ_m the
// magnetometer calibration's error in the calibrated frame (p = 4, 6 or 9 entries for the offset,
// diagonal and full models), ω the rotation error (accelerometer frame), s = sin dip.
using Row9 = Eigen::Matrix<double, 9, 1>;  // a row over θ_m (first p entries used)
// Matrices and vectors over e (size p + 4 ≤ 13): dynamic size, fixed capacity (no allocation).
inline constexpr int kMaxParameters = 13;
using MatrixE =
    Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, kMaxParameters, kMaxParameters>;
using VectorE = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, kMaxParameters, 1>;
int magnetometer_parameters(Model model);
// uᵀ ∂m'/∂θ_m at the calibrated field m, m' = (I + E)m + β. Inline: it runs per sample in the
// covariance sums, where a call costs as much as its products.
inline Row9 directional(Model model, const Vector3d& u, const Vector3d& m) {
  Row9 row = Row9::Zero();
  row.head<3>() = u;
  if (model == Model::offset) {
    row[3] = u.dot(m);
    return row;
  }
  for (int j = 0; j < 3; ++j) row[3 + j] = u[j] * m[j];
  if (model == Model::diagonal) return row;
  row[6] = u[0] * m[1] + u[1] * m[0];
  row[7] = u[0] * m[2] + u[2] * m[0];
  row[8] = u[1] * m[2] + u[2] * m[1];
  return row;
}

// The information the residuals carry, before weighting by their variances.
struct Information {
  Model model = Model::full;
  int p = 9;
  MatrixE radial;  // p×p: Σ J_rᵀJ_r over the radial (magnetometer) inliers
  MatrixE dd;      // p×p: Σ DᵀD over the dip inliers, D = ∂r_dip/∂θ_m
  MatrixE jd;      // 4×p: Σ J_dᵀD, J_d = ∂r_dip/∂(ω, s) = [uᵀ, −1]
  Eigen::Matrix4d align = Eigen::Matrix4d::Zero();  // Σ J_dᵀJ_d
  double radial_sigma2 = 0.0;                       // variance of a radial residual
  double dip_sigma2 = 0.0;                          // variance of a dip residual
  std::size_t radial_samples = 0;
};
// Sums over the radial inliers of `magnetometer` (every sample but `radial_excluded`: ascending,
// distinct indices) and the refinement's dip inliers; the p×p and 4×p sums come from
// time-stratified subsamples scaled to the full counts.
Information information(const Refinement& fit, const StaticSet& set, const Calibration& calibration,
                        std::span<const Vec3> magnetometer,
                        const std::vector<std::size_t>& radial_excluded);
// Covariance of e, (p + 4)², when the magnetometer was fitted first and the alignment on top of
// it (align()), and when both are estimated together (the joint step).
MatrixE sequential_covariance(const Information& info);
MatrixE joint_covariance(const Information& info);

struct Prediction {
  Matrix3d angle_cov = Matrix3d::Zero();  // of the rotation vector, rad²
  Vector3d angle_std = Vector3d::Zero();
  double sine_std = 0.0;               // 1σ of s = sin dip
  double heading = 0.0;                // rad, RMS over attitudes, all of e
  double heading_alignment = 0.0;      // ... the ω part alone
  double heading_magnetometer = 0.0;   // ... the θ_m part alone
  Vector3d spread = Vector3d::Zero();  // eigenvalues (ascending) of the centred scatter of
                                       // (Q m̂ × ĝ)/cos dip over the dip inliers
};
// 1σ and the predicted heading error of a tilt-compensated compass from the covariance `cov` of e.
Prediction predict(const MatrixE& cov, const Information& info, const Matrix3d& q, double s,
                   double field);

// ---------------------------------------------------------------- joint step ----------------

struct JointStep {
  VectorE delta;  // e: θ_m, ω, s
  MatrixE cov;    // joint covariance
  bool valid = false;
};
// One Newton step on both residuals at once from the sequential solution (alignment_joint.cpp).
// `excluded`: samples the magnetometer fit used that the dip test rejected; they leave the radial
// residual set (info must have been computed without them).
JointStep joint_step(const Information& info, const Refinement& fit, const Calibration& calibration,
                     std::span<const Vec3> magnetometer, const std::vector<char>& radial_inlier,
                     const std::vector<std::size_t>& excluded);
// The calibration and mag→accel matrix after the step: field_imu = matrix · soft_iron ·
// (raw − offset) with det(soft_iron) = 1 (polar decomposition; its rotation part joins matrix).
struct Updated {
  Matrix3d soft_iron;
  Vector3d offset;
  double field = 0.0;
  Matrix3d matrix;
  double s = 0.0;
};
Updated apply_step(const JointStep& step, const Calibration& calibration, const Matrix3d& q,
                   double s);

}  // namespace magcal::detail
