// fit/src/alignment_uncertainty.cpp — step (d): covariance, 1σ, and the predicted heading error.
//
// Parameters. e = (θ_m, ω, s). θ_m is the magnetometer calibration's error, parametrised in the
// calibrated frame: the field is m' = (I + E)m + β, with β (3) and E as the fitted model allows —
// εI for `offset`, diagonal for `diagonal`, symmetric for `full` — so θ_m has as many entries as
// the model has parameters (4, 6, 9; the scale part of E plays the field strength's role). A
// rotation part of E would rotate the calibrated frame, which the alignment absorbs. ω is the
// rotation error in the accelerometer frame, s = sin dip. The estimated field in the accelerometer
// frame is f = exp([ω]×)·Q·m'(θ_m), so an error e changes it by δf = ω × f + Q(E m + β).
//
// Residuals and their information (struct Information). Radial, per magnetometer inlier:
// |m'| − F (the magnetometer fit's own residual), J_r = m̂ᵀ∂m'/∂θ_m, variance from the fit's rmse.
// Dip, per quasi-static inlier: ĝᵀ f/|f| − s, J_d = [uᵀ, −1] for (ω, s) with u = Q m̂ × ĝ (whose
// sums come from the moments, alignment_detail.hpp) and D = tᵀ∂m'/∂θ_m for θ_m with
// t = (I − m̂m̂ᵀ)Qᵀĝ/|m|; variance RSS/(n − 4). The two residuals of a sample see orthogonal
// components of the noise (radial vs tangential), so they are independent.
//
// Sequential covariance (align(): the magnetometer fitted first, the alignment on top of it):
// Σ_m = σ_r²(ΣJ_rᵀJ_r)⁻¹, Σ_a = σ_d²(ΣJ_dᵀJ_d)⁻¹; an error of the magnetometer moves the
// alignment fitted on it by G = −(ΣJ_dᵀJ_d)⁻¹ΣJ_dᵀD per unit θ_m, so
//     cov(e) = [[Σ_m, Σ_m Gᵀ], [G Σ_m, Σ_a + G Σ_m Gᵀ]].
// Joint covariance (both estimated at once): the inverse of the summed information
//     [[ΣJ_rᵀJ_r/σ_r² + ΣDᵀD/σ_d², ΣDᵀJ_d/σ_d²], [ΣJ_dᵀD/σ_d², ΣJ_dᵀJ_d/σ_d²]].
// The dip residual adds information about θ_m in the directions the radial one cannot see.
//
// Heading. A tilt-compensated compass at an attitude with north n, east e, down d (sensor frame)
// errs by δψ = eᵀδf/(F cos dip) = ℓᵀe with ℓ = [wᵀ∂m'/∂θ_m/(F cos dip), cᵀ, 0], c = d − tan(dip)n,
// w = Qᵀe, m = Qᵀ F(cos dip·n + sin dip·d). The prediction is the RMS over uniformly random
// attitudes of its 1σ, √mean(ℓᵀ cov ℓ), and the same for the θ_m and ω parts alone (which do not
// add in quadrature when correlated). The integrand is a polynomial of degree ≤ 4 in the
// attitude's rotation matrix, so the 60 rotations of the icosahedral group average it exactly
// (their 120 unit quaternions are a spherical 11-design; degree 4 in R is degree 8 in the
// quaternion).
//
// The p×p and 4×p sums run over time-stratified subsamples of at most kCovarianceSubsample
// samples scaled to the full counts; the 4×4 block is the full-data pass's.
// Directions the data do not determine get a floored eigenvalue: a huge, finite variance that the
// verdict refuses.
#include <algorithm>
#include <array>
#include <cassert>
#include <cmath>
#include <numbers>

#include "alignment_detail.hpp"

namespace magcal::detail {
namespace {

using Matrix4d = Eigen::Matrix4d;

// The p×p and 4×p sums are averages over the trajectory; a time-stratified subsample of 150 gives
// them to ≈ 8 % (like random sampling, √(2/150), at worst; a smooth trajectory does better), so
// the 1σ they feed to ≈ 4 % (the accuracy tests check the 1σ against the errors).
constexpr std::size_t kCovarianceSubsample = 150;

// H⁻¹ = L⁻ᵀL⁻¹ from the Cholesky factor L (lower): plain loops over the triangles. At these sizes
// (≤ 13) Eigen's general triangular solves with an identity right-hand side (blocked, packed) cost
// several times the ≈ n³/3 products.
template <class M>
M cholesky_inverse(const Eigen::LLT<M>& llt) {
  const M& l = llt.matrixLLT();  // L in the lower triangle
  const Eigen::Index n = l.rows();
  M inv_l = M::Zero(n, n);  // L⁻¹, lower triangular
  for (Eigen::Index j = 0; j < n; ++j) {
    inv_l(j, j) = 1.0 / l(j, j);
    for (Eigen::Index i = j + 1; i < n; ++i) {
      double sum = 0.0;
      for (Eigen::Index k = j; k < i; ++k) sum += l(i, k) * inv_l(k, j);
      inv_l(i, j) = -sum / l(i, i);
    }
  }
  M out(n, n);
  for (Eigen::Index c = 0; c < n; ++c)
    for (Eigen::Index r = c; r < n; ++r) {
      double sum = 0.0;
      for (Eigen::Index k = r; k < n; ++k) sum += inv_l(k, r) * inv_l(k, c);
      out(r, c) = out(c, r) = sum;
    }
  return out;
}

// H⁻¹ for a symmetric positive semi-definite H, eigenvalues floored (kSingularRatio).
template <class M>
M floored_inverse(const M& h) {
  // Well-conditioned (the usual case): Cholesky, a fraction of the eigen-decomposition's cost.
  const Eigen::LLT<M> llt(h);
  if (llt.info() == Eigen::Success && llt.rcond() > kSingularRatio) return cholesky_inverse(llt);
  const Eigen::SelfAdjointEigenSolver<M> eig(h);
  const auto lam = eig.eigenvalues();
  const double top = std::max(lam.maxCoeff(), 1e-300);
  const auto inv = lam.cwiseMax(kSingularRatio * top).cwiseInverse();
  return eig.eigenvectors() * inv.asDiagonal() * eig.eigenvectors().transpose();
}

// The 60 rotations of the icosahedral group (unit quaternions of the binary icosahedral group,
// one of each ±q): 4 from (±1,0,0,0) and its permutations, 8 from (±½,±½,±½,±½), 48 from
// ½(±φ, ±1, ±1/φ, 0) under even permutations of the four positions — each set halved by sign.
std::vector<Matrix3d> icosahedral_rotations() {
  const double phi = (1.0 + std::sqrt(5.0)) / 2.0;
  std::vector<Eigen::Vector4d> q;
  for (int k = 0; k < 4; ++k) q.push_back(Eigen::Vector4d::Unit(k));
  for (int bits = 0; bits < 8; ++bits)
    q.push_back(
        0.5 * Eigen::Vector4d(1.0, (bits & 1) ? -1 : 1, (bits & 2) ? -1 : 1, (bits & 4) ? -1 : 1));
  const std::array<double, 4> base{phi, 1.0, 1.0 / phi, 0.0};
  std::array<int, 4> perm{0, 1, 2, 3};
  do {
    int inversions = 0;
    for (int a = 0; a < 4; ++a)
      for (int b = a + 1; b < 4; ++b) inversions += perm[a] > perm[b];
    if (inversions % 2) continue;
    for (int bits = 0; bits < 8; ++bits) {
      // Signs on the three nonzero entries (base[0..2]); the zero entry has no sign.
      Eigen::Vector4d v;
      for (int k = 0; k < 4; ++k) {
        const int from = perm[k];
        v[k] = 0.5 * (from < 3 && ((bits >> from) & 1) ? -base[from] : base[from]);
      }
      int first = 0;  // keep one of ±q: the first nonzero component positive
      while (v[first] == 0.0) ++first;
      if (v[first] > 0.0) q.push_back(v);
    }
  } while (std::next_permutation(perm.begin(), perm.end()));
  std::vector<Matrix3d> out;
  out.reserve(q.size());
  for (const auto& v : q)
    out.push_back(Eigen::Quaterniond(v[0], v[1], v[2], v[3]).toRotationMatrix());
  return out;
}

}  // namespace

int magnetometer_parameters(Model model) {
  switch (model) {
    case Model::offset: return 4;
    case Model::diagonal: return 6;
    default: return 9;
  }
}

Information information(const Refinement& fit, const StaticSet& set, const Calibration& calibration,
                        std::span<const Vec3> magnetometer,
                        const std::vector<std::size_t>& radial_excluded) {
  Information info;
  info.model = calibration.model;
  const int p = info.p = magnetometer_parameters(calibration.model);

  // Radial rows on a subsample of the magnetometer inliers. The j-th inlier is sample j + e, e the
  // number of excluded samples before it: one walk along the (few) excluded ones, no pass over
  // all samples.
  assert(std::is_sorted(radial_excluded.begin(), radial_excluded.end()));
  const std::size_t radial_count = magnetometer.size() - radial_excluded.size();
  info.radial_samples = radial_count;
  LowerSums<9> radial_sums;
  const std::vector<std::size_t> radial_sub = stratified(radial_count, kCovarianceSubsample);
  std::size_t before = 0;  // excluded samples before the current inlier
  for (std::size_t j : radial_sub) {
    while (before < radial_excluded.size() && radial_excluded[before] <= j + before) ++before;
    const Vec3& raw = magnetometer[j + before];
    const Vector3d m = set.soft_iron * Vector3d(raw[0] - set.offset[0], raw[1] - set.offset[1],
                                                raw[2] - set.offset[2]);
    const double len = m.norm();
    if (!(len > 0.0)) continue;
    const Row9 row = directional(info.model, m / len, m);
    radial_sums.add(row.data());
  }
  radial_sums.flush();
  info.radial = radial_sums.outer().topLeftCorner(p, p);
  if (!radial_sub.empty()) info.radial *= double(radial_count) / double(radial_sub.size());
  const double nr = double(radial_count);
  if (nr > p) info.radial_sigma2 = calibration.rmse * calibration.rmse * nr / (nr - p);

  // Dip rows on the subsample's consistent samples, scaled to all consistent samples: (ω, s)
  // from the moments, θ_m summed.
  info.align = fit.align_information;
  if (fit.n_used > 4) info.dip_sigma2 = fit.rss / (fit.n_used - 4.0);
  // Rows [D (9), u (3)]: their outer sum holds ΣDᵀD and Σuᵀ D; ΣJ_dᵀD's last row, that of J_d's
  // constant −1, is −ΣD (summing the constant's products would cost 13 of 91 per sample).
  LowerSums<12> dip_sums;
  const Matrix3d qt = fit.q.transpose();
  // A time-stratified subsample of the subsample's consistent samples, scaled to all of them.
  std::vector<std::size_t> consistent_sub;
  for (std::size_t k = 0; k < set.sub_pairs.size(); ++k)
    if (fit.used_sub[k]) consistent_sub.push_back(k);
  double counted = 0.0;
  for (std::size_t j : stratified(consistent_sub.size(), kCovarianceSubsample)) {
    const std::size_t k = consistent_sub[j];
    counted += 1.0;
    const UnitPair& pair = set.sub_pairs[k];
    const Vector3d qtg = qt * pair.down;
    const Vector3d t = (qtg - pair.field * pair.field.dot(qtg)) / pair.norm;
    Eigen::Matrix<double, 12, 1> row;
    row.head<9>() = directional(info.model, t, pair.field * pair.norm);
    row.segment<3>(9) = (fit.q * pair.field).cross(pair.down);
    dip_sums.add(row.data());
  }
  dip_sums.flush();
  const Eigen::Matrix<double, 12, 12> dip_outer = dip_sums.outer();
  const double dip_scale = counted > 0 ? fit.n_used / counted : 0.0;
  info.dd = dip_scale * dip_outer.topLeftCorner(p, p);
  info.jd.resize(4, p);
  info.jd.topRows(3) = dip_scale * dip_outer.block(9, 0, 3, p);
  info.jd.row(3) = -dip_scale * dip_sums.sum().head(p).transpose();
  return info;
}

MatrixE sequential_covariance(const Information& info) {
  const int p = info.p;
  const MatrixE cov_m = info.radial_sigma2 * floored_inverse<MatrixE>(info.radial);
  const Matrix4d align_inv = floored_inverse<Matrix4d>(info.align);
  const Matrix4d cov_a = info.dip_sigma2 * align_inv;
  const MatrixE g = -align_inv * info.jd;  // 4 × p
  MatrixE cov(p + 4, p + 4);
  cov.topLeftCorner(p, p) = cov_m;
  cov.topRightCorner(p, 4) = cov_m * g.transpose();
  cov.bottomLeftCorner(4, p) = g * cov_m;
  cov.bottomRightCorner(4, 4) = cov_a + g * cov_m * g.transpose();
  return cov;
}

MatrixE joint_covariance(const Information& info) {
  const int p = info.p;
  MatrixE h(p + 4, p + 4);
  h.topLeftCorner(p, p) = info.radial / info.radial_sigma2 + info.dd / info.dip_sigma2;
  h.topRightCorner(p, 4) = info.jd.transpose() / info.dip_sigma2;
  h.bottomLeftCorner(4, p) = info.jd / info.dip_sigma2;
  h.bottomRightCorner(4, 4) = info.align / info.dip_sigma2;
  return floored_inverse<MatrixE>(h);
}

Prediction predict(const MatrixE& cov, const Information& info, const Matrix3d& q, double s,
                   double field) {
  Prediction out;
  const int p = info.p;
  const double cos2 = std::max(1.0 - s * s, 1e-12);
  const double cos_dip = std::sqrt(cos2);
  out.angle_cov = cov.block(p, p, 3, 3);
  out.angle_std = out.angle_cov.diagonal().cwiseMax(0.0).cwiseSqrt();
  out.sine_std = std::sqrt(std::max(0.0, cov(p + 3, p + 3)));
  const double n = info.align(3, 3);
  if (n > 0) {
    const Vector3d hu = -info.align.topRightCorner<3, 1>();
    const Matrix3d schur = info.align.topLeftCorner<3, 3>() - hu * hu.transpose() / n;
    out.spread = Eigen::SelfAdjointEigenSolver<Matrix3d>(schur / (n * cos2)).eigenvalues();
  }

  // ℓ over 12 entries (θ_m at 0..p−1, ω at 9..11, zeros elsewhere; its s entry is 0 and left
  // out); its mean outer product over the attitudes M = mean ℓℓᵀ, then each variance is a sum of
  // cov ⊙ M over a block.
  using Vector12d = Eigen::Matrix<double, 12, 1>;
  const double tan_dip = s / cos_dip;
  static const std::vector<Matrix3d> attitudes = icosahedral_rotations();
  LowerSums<12> sums;
  Vector12d ell = Vector12d::Zero();
  for (const Matrix3d& r : attitudes) {
    const Vector3d north = r.col(0), east = r.col(1), down = r.col(2);
    const Vector3d m = q.transpose() * (field * (cos_dip * north + s * down));
    ell.head<9>() = directional(info.model, q.transpose() * east, m) / (field * cos_dip);
    ell.segment<3>(9) = down - tan_dip * north;
    sums.add(ell.data());
  }
  sums.flush();
  const Eigen::Matrix<double, 12, 12> mean_outer = sums.outer() / sums.count();
  const auto block_sum = [&](int row, int col, int rows, int cols) {
    return (cov.block(row < 9 ? row : row - 9 + p, col < 9 ? col : col - 9 + p, rows, cols)
                .cwiseProduct(mean_outer.block(row, col, rows, cols)))
        .sum();
  };
  const double magnetometer = block_sum(0, 0, p, p);
  const double rotation = block_sum(9, 9, 3, 3);
  const double all = magnetometer + rotation + 2.0 * block_sum(0, 9, p, 3);  // ℓ_s = 0
  out.heading = std::sqrt(std::max(0.0, all));
  out.heading_alignment = std::sqrt(std::max(0.0, rotation));
  out.heading_magnetometer = std::sqrt(std::max(0.0, magnetometer));
  return out;
}

}  // namespace magcal::detail
