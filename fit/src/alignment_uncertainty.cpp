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
// sums come exactly from the moments, alignment_detail.hpp) and D = tᵀ∂m'/∂θ_m for θ_m with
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
// samples scaled to the full counts (a covariance from 500 samples is right to ≈ 5 %); the 4×4
// block is exact. Directions the data do not determine get a floored eigenvalue: a huge, finite
// variance that the verdict refuses.
#include <algorithm>
#include <array>
#include <cmath>
#include <numbers>

#include "alignment_detail.hpp"

namespace magcal::detail {
namespace {

using Matrix4d = Eigen::Matrix4d;
using Eigen::MatrixXd;

constexpr std::size_t kCovarianceSubsample = kAlignSubsampleSize;
// Eigenvalues below this fraction of the largest are floored there before inverting.
constexpr double kSingularRatio = 1e-12;

// H⁻¹ for a symmetric positive semi-definite H, eigenvalues floored (kSingularRatio).
template <class M>
M floored_inverse(const M& h) {
  const Eigen::SelfAdjointEigenSolver<M> eig(h);
  const auto lam = eig.eigenvalues();
  const double top = std::max(lam.maxCoeff(), 1e-300);
  const auto inv = lam.cwiseMax(kSingularRatio * top).cwiseInverse();
  return eig.eigenvectors() * inv.asDiagonal() * eig.eigenvectors().transpose();
}

Vector3d calibrated(const Calibration& c, const Vec3& raw) {
  const Vec3 v = apply(c, raw);
  return {v[0], v[1], v[2]};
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

Row9 directional(Model model, const Vector3d& u, const Vector3d& m) {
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

Information information(const Refinement& fit, const StaticSet& set, const Calibration& calibration,
                        std::span<const Vec3> magnetometer,
                        const std::vector<char>& radial_inlier) {
  Information info;
  info.model = calibration.model;
  const int p = info.p = magnetometer_parameters(calibration.model);

  // Radial rows on a subsample of the magnetometer inliers.
  std::vector<std::size_t> radial;
  for (std::size_t i = 0; i < magnetometer.size(); ++i)
    if (radial_inlier[i]) radial.push_back(i);
  info.radial_samples = radial.size();
  info.radial = MatrixXd::Zero(p, p);
  const std::vector<std::size_t> radial_sub = stratified(radial.size(), kCovarianceSubsample);
  for (std::size_t k : radial_sub) {
    const Vector3d m = calibrated(calibration, magnetometer[radial[k]]);
    const double len = m.norm();
    if (!(len > 0.0)) continue;
    const Row9 row = directional(info.model, m / len, m);
    info.radial.noalias() += row.head(p) * row.head(p).transpose();
  }
  if (!radial_sub.empty()) info.radial *= double(radial.size()) / double(radial_sub.size());
  const double nr = double(radial.size());
  if (nr > p) info.radial_sigma2 = calibration.rmse * calibration.rmse * nr / (nr - p);

  // Dip rows: (ω, s) exactly from the moments, θ_m on a subsample of the dip inliers.
  const Moments& mo = fit.inliers;
  const Eigen::Matrix<double, 9, 3> b = rotation_jacobian(fit.q);
  const Vector3d hu = b.transpose() * mo.x;
  info.align.topLeftCorner<3, 3>() = b.transpose() * mo.full() * b;
  info.align.topRightCorner<3, 1>() = -hu;
  info.align.bottomLeftCorner<1, 3>() = -hu.transpose();
  info.align(3, 3) = mo.n;
  if (mo.n > 4) info.dip_sigma2 = fit.rss / (mo.n - 4.0);

  std::vector<std::size_t> used;
  for (std::size_t i = 0; i < set.size(); ++i)
    if (fit.used[i]) used.push_back(i);
  info.dd = MatrixXd::Zero(p, p);
  info.jd = MatrixXd::Zero(4, p);
  const std::vector<std::size_t> dip_sub = stratified(used.size(), kCovarianceSubsample);
  for (std::size_t k : dip_sub) {
    const std::size_t i = used[k];
    const Vector3d& g = set.down[i];
    const Vector3d& mh = set.field[i];
    const Vector3d qtg = fit.q.transpose() * g;
    const Vector3d t = (qtg - mh * mh.dot(qtg)) / set.field_norm[i];
    const Row9 d = directional(info.model, t, mh * set.field_norm[i]);
    Eigen::Vector4d j;
    j.head<3>() = (fit.q * mh).cross(g);
    j[3] = -1.0;
    info.dd.noalias() += d.head(p) * d.head(p).transpose();
    info.jd.noalias() += j * d.head(p).transpose();
  }
  if (!dip_sub.empty()) {
    const double scale = double(used.size()) / double(dip_sub.size());
    info.dd *= scale;
    info.jd *= scale;
  }
  return info;
}

MatrixXd sequential_covariance(const Information& info) {
  const int p = info.p;
  const MatrixXd cov_m = info.radial_sigma2 * floored_inverse<MatrixXd>(info.radial);
  const Matrix4d align_inv = floored_inverse<Matrix4d>(info.align);
  const Matrix4d cov_a = info.dip_sigma2 * align_inv;
  const MatrixXd g = -align_inv * info.jd;  // 4 × p
  MatrixXd cov(p + 4, p + 4);
  cov.topLeftCorner(p, p) = cov_m;
  cov.topRightCorner(p, 4) = cov_m * g.transpose();
  cov.bottomLeftCorner(4, p) = g * cov_m;
  cov.bottomRightCorner(4, 4) = cov_a + g * cov_m * g.transpose();
  return cov;
}

MatrixXd joint_covariance(const Information& info) {
  const int p = info.p;
  MatrixXd h(p + 4, p + 4);
  h.topLeftCorner(p, p) = info.radial / info.radial_sigma2 + info.dd / info.dip_sigma2;
  h.topRightCorner(p, 4) = info.jd.transpose() / info.dip_sigma2;
  h.bottomLeftCorner(4, p) = info.jd / info.dip_sigma2;
  h.bottomRightCorner(4, 4) = info.align / info.dip_sigma2;
  return floored_inverse<MatrixXd>(h);
}

Prediction predict(const MatrixXd& cov, const Information& info, const Matrix3d& q, double s,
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

  const double tan_dip = s / cos_dip;
  static const std::vector<Matrix3d> attitudes = icosahedral_rotations();
  double all = 0.0, rotation = 0.0, magnetometer = 0.0;
  Eigen::VectorXd ell = Eigen::VectorXd::Zero(p + 4);
  for (const Matrix3d& r : attitudes) {
    const Vector3d north = r.col(0), east = r.col(1), down = r.col(2);
    const Vector3d c = down - tan_dip * north;
    const Vector3d m = q.transpose() * (field * (cos_dip * north + s * down));
    ell.head(p) = directional(info.model, q.transpose() * east, m).head(p) / (field * cos_dip);
    ell.segment<3>(p) = c;
    all += ell.dot(cov * ell);
    rotation += c.dot(out.angle_cov * c);
    magnetometer += ell.head(p).dot(cov.topLeftCorner(p, p) * ell.head(p));
  }
  const double k = double(attitudes.size());
  out.heading = std::sqrt(std::max(0.0, all / k));
  out.heading_alignment = std::sqrt(std::max(0.0, rotation / k));
  out.heading_magnetometer = std::sqrt(std::max(0.0, magnetometer / k));
  return out;
}

}  // namespace magcal::detail
