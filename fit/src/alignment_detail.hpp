// fit/src/alignment_detail.hpp — what the alignment steps share. Internal (Eigen); never include
// from a public header.
//
// Data flow (alignment.cpp runs it):
//   (a) alignment_static.cpp   quasi-static samples: |a| within kQuasiStaticTolerance of its median
//   (e) alignment_accel.cpp    optional accelerometer offset and per-axis scale from those samples
//   (b) alignment_axis_map.cpp the right-angle part among the 48 signed axis permutations
//   (c) alignment_refine.cpp   robust least squares for the fine rotation and the dip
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
#include <span>
#include <string>
#include <vector>

#include "magcal/alignment.hpp"

namespace magcal::detail {

using Eigen::Matrix3d;
using Eigen::Vector3d;
using Vector9d = Eigen::Matrix<double, 9, 1>;
using Matrix9d = Eigen::Matrix<double, 9, 9>;

// The iterative work of (b), (c) and (d) runs on a time-stratified subsample of at most this many
// static samples (as the magnetometer fit does, fit.cpp): 500 samples put the robust scale within
// ≈ 5 % and a start within √(N/500) full-data 1σ of the answer, from which the full-data pass
// needs one Gauss–Newton solve (in moment space, O(1)).
inline constexpr std::size_t kAlignSubsampleSize = 500;

// The quasi-static samples prepared for the alignment, parallel arrays.
struct StaticSet {
  std::vector<std::size_t> index;  // input index of each sample, ascending
  std::vector<Vector3d> down;      // unit gravity direction, accelerometer frame
  std::vector<Vector3d> field;     // unit calibrated field, magnetometer frame
  std::vector<double> field_norm;  // |A(raw − b)|, data unit (for the magnetometer covariance)
  std::vector<double> radial_z;  // (|A(raw − b)| − F) / rmse: the radial residual, standardised
  std::size_t size() const { return index.size(); }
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

// Moments of x over a set of samples.
struct Moments {
  Matrix9d lower = Matrix9d::Zero();  // lower triangle of Σ x xᵀ
  Vector9d x = Vector9d::Zero();      // Σ x
  double n = 0.0;                     // count
  void add(const Vector3d& down, const Vector3d& field, double sign = 1.0);
  Matrix9d full() const;  // Σ x xᵀ
  // Σ (x·v − s)² for s = mean x·v (the least-squares dip for this Q): the cost of Q.
  double centred_cost(const Vector9d& v) const;
  double mean(const Vector9d& v) const { return n > 0 ? x.dot(v) / n : 0.0; }
};

// The columns ∂vec(exp([ω]×)Q)/∂ω_a at ω = 0: vec([e_a]× Q). Residual gradient: uᵢ = Bᵀxᵢ =
// Q m̂ᵢ × ĝᵢ.
Eigen::Matrix<double, 9, 3> rotation_jacobian(const Matrix3d& q);
// exp([ω]×) (Rodrigues).
Matrix3d rotation_exp(const Vector3d& omega);
// Rotation vector of a proper rotation (inverse of rotation_exp for angles < π).
Vector3d rotation_log(const Matrix3d& r);

// ---------------------------------------------------------------- (a) quasi-static ----------

struct StaticGate {
  std::vector<char> is_static;  // per input sample
  double median_norm = 0.0;     // robust median of |a| (input unit)
  std::size_t count = 0;
};
// Samples whose |a| lies within kQuasiStaticTolerance of the median |a| of the nonzero ones.
// Returns count 0 (median 0) when every sample reads zero.
StaticGate quasi_static(std::span<const Vec3> accel);

// ---------------------------------------------------------------- (e) accelerometer ---------

struct AccelModel {
  AccelCalibration report;
  Vector3d offset = Vector3d::Zero();
  Vector3d gain = Vector3d::Ones();  // calibrated = gain ⊙ (raw − offset), |calibrated| ≈ 1 at rest
};
// Fits offset and per-axis gain to the samples `gate` marks static (robust: Tukey hard rejection
// of moving samples). report.fitted is false, with why_not, when the attitudes do not identify
// them (singular or 1σ above the limits).
AccelModel fit_accelerometer(std::span<const Vec3> accel, const StaticGate& gate);

// ---------------------------------------------------------------- (b) axis map --------------

struct AxisMapChoice {
  Matrix3d map = Matrix3d::Identity();  // signed permutation, accel = map · mag
  double contrast = 0.0;                // runner-up's robust dip scatter / the chosen one's
  bool sign_from_handedness = false;
  bool sign_ambiguous = false;  // |dip| too small for its sign to pick S or −S
  std::string note;             // how the sign was chosen
};
// Ranks the 48 signed permutations on the subsample `sub` of `set` (positions) by the scatter of
// ĝ·(P m̂) and picks the one with the least robust scatter; S vs −S by options (see
// alignment.hpp).
AxisMapChoice choose_axis_map(const StaticSet& set, const std::vector<std::size_t>& sub,
                              const AlignmentOptions& options);
// "+y,+x,-z" for a signed permutation.
std::string axis_map_words(const Matrix3d& map);

// ---------------------------------------------------------------- (c) refinement ------------

struct Refinement {
  Matrix3d q = Matrix3d::Identity();  // mag → accel
  double s = 0.0;                     // sin dip
  Moments inliers;                    // moments of the samples used
  std::vector<char> used;             // per static sample
  std::vector<double> residual;       // per static sample, rᵢ = ĝᵢᵀ Q m̂ᵢ − s
  double threshold = 0.0;             // rejection |r| > threshold (∞ when not robust)
  double rss = 0.0;                   // Σ rᵢ² over the samples used
  bool converged = false;
};
// From `start` (the axis map), robust on the subsample `sub` first, then on every static sample.
Refinement refine(const StaticSet& set, const std::vector<std::size_t>& sub, const Matrix3d& start,
                  bool robust);

// ---------------------------------------------------------------- (d) uncertainty -----------

// Parameters of the covariance (alignment_uncertainty.cpp's header): e = (θ_m, ω, s), θ_m the
// magnetometer calibration's error in the calibrated frame (p = 4, 6 or 9 entries for the offset,
// diagonal and full models), ω the rotation error (accelerometer frame), s = sin dip.
using Row9 = Eigen::Matrix<double, 9, 1>;  // a row over θ_m (first p entries used)
int magnetometer_parameters(Model model);
// uᵀ ∂m'/∂θ_m at the calibrated field m, m' = (I + E)m + β.
Row9 directional(Model model, const Vector3d& u, const Vector3d& m);

// The information the residuals carry, before weighting by their variances.
struct Information {
  Model model = Model::full;
  int p = 9;
  Eigen::MatrixXd radial;  // p×p: Σ J_rᵀJ_r over the radial (magnetometer) inliers
  Eigen::MatrixXd dd;      // p×p: Σ DᵀD over the dip inliers, D = ∂r_dip/∂θ_m
  Eigen::MatrixXd jd;      // 4×p: Σ J_dᵀD, J_d = ∂r_dip/∂(ω, s) = [uᵀ, −1]
  Eigen::Matrix4d align = Eigen::Matrix4d::Zero();  // Σ J_dᵀJ_d
  double radial_sigma2 = 0.0;                       // variance of a radial residual
  double dip_sigma2 = 0.0;                          // variance of a dip residual
  std::size_t radial_samples = 0;
};
// Sums over `radial_inlier` samples of `magnetometer` and the refinement's dip inliers; the p×p
// and 4×p sums come from time-stratified subsamples scaled to the full counts.
Information information(const Refinement& fit, const StaticSet& set, const Calibration& calibration,
                        std::span<const Vec3> magnetometer, const std::vector<char>& radial_inlier);
// Covariance of e, (p + 4)², when the magnetometer was fitted first and the alignment on top of
// it (align()), and when both are estimated together (the joint step).
Eigen::MatrixXd sequential_covariance(const Information& info);
Eigen::MatrixXd joint_covariance(const Information& info);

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
Prediction predict(const Eigen::MatrixXd& cov, const Information& info, const Matrix3d& q, double s,
                   double field);

// ---------------------------------------------------------------- joint step ----------------

struct JointStep {
  Eigen::VectorXd delta;  // e: θ_m, ω, s
  Eigen::MatrixXd cov;    // joint covariance
  bool valid = false;
};
// One Newton step on both residuals at once from the sequential solution (alignment_joint.cpp).
// `excluded`: samples the magnetometer fit used that the dip test rejected; they leave the radial
// residual set (info must have been computed without them).
JointStep joint_step(const Information& info, const Refinement& fit, const StaticSet& set,
                     const Calibration& calibration, std::span<const Vec3> magnetometer,
                     const std::vector<char>& radial_inlier,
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
