// fit/src/alignment_joint.cpp — the joint step: magnetometer calibration and alignment together.
//
// Why. The magnetometer fit sees only the radial residual |A(raw − b)| − F: the tangential
// components of an offset or soft-iron error are invisible to it. The dip residual of a quasi-
// static sample sees exactly those (its gradient with respect to the calibrated field is
// tangential), with nearly the same precision per sample. Estimating both together uses both:
// on the one-rotation-per-axis procedure (300 samples, σ 0.5 µT) it lowers the predicted heading
// error from 0.37° to 0.24° and the misalignment error from 0.18° to 0.14° (Cramér–Rao bounds of
// the two approaches, computed as in alignment_uncertainty.cpp).
//
// How. The sequential solution (fit(), then align()) is the start. There the gradients of both
// least-squares problems vanish separately, so the joint problem's gradient is only the dip
// residuals' pull on the magnetometer parameters, g_m = Σ rᵢDᵢ/σ_d², plus — when the dip test
// rejected samples the magnetometer fit had used (a disturbance that changed the field's
// direction more than its magnitude) — minus those samples' radial terms, −Σ J_rᵀr/σ_r², since
// they leave the radial set. One Newton step δ = −H⁻¹g with the joint information H
// (alignment_uncertainty.cpp) then lands on the joint optimum: the start is within a few 1σ
// (≈ 10⁻³ of F), over which the residuals are linear to ≈ 10⁻⁶. The inlier sets stay those of
// the sequential stages. When the magnetometer fit did not converge its gradient is not zero, and
// the radial term is summed over every radial inlier instead.
//
// The step's magnetometer part, m' = (I + E)A(raw − b) + β, is written back in the engine's
// convention: M = (I + E)A = U·P (polar decomposition, U a rotation, P symmetric positive
// definite), b' = b − M⁻¹β, soft iron P/det(P)^{1/3}, F' = F/det(P)^{1/3}; U joins the mag→accel
// matrix (the alignment absorbs any rotation of the calibrated frame).
#include <cmath>

#include "alignment_detail.hpp"

namespace magcal::detail {
namespace {

Vector3d calibrated(const Calibration& c, const Vec3& raw) {
  const Vec3 v = apply(c, raw);
  return {v[0], v[1], v[2]};
}

// Σ J_rᵀ r over `samples` (input indices), unweighted.
VectorE radial_gradient(const Information& info, const Calibration& calibration,
                        std::span<const Vec3> magnetometer,
                        const std::vector<std::size_t>& samples) {
  VectorE g = VectorE::Zero(info.p);
  for (std::size_t i : samples) {
    const Vector3d m = calibrated(calibration, magnetometer[i]);
    const double len = m.norm();
    if (!(len > 0.0)) continue;
    g += directional(info.model, m / len, m).head(info.p) * (len - calibration.field_strength);
  }
  return g;
}

// Σ directional(wᵢ, mᵢ) from Σwᵢ and Σwᵢmᵢᵀ (the rows are linear in both, and see only the
// symmetric part of Σwᵢmᵢᵀ).
Row9 dip_gradient(Model model, const Vector3d& sum_w, const Matrix3d& sum_wm) {
  Row9 row = Row9::Zero();
  row.head<3>() = sum_w;
  if (model == Model::offset) {
    row[3] = sum_wm.trace();
    return row;
  }
  for (int j = 0; j < 3; ++j) row[3 + j] = sum_wm(j, j);
  if (model == Model::diagonal) return row;
  row[6] = sum_wm(0, 1) + sum_wm(1, 0);
  row[7] = sum_wm(0, 2) + sum_wm(2, 0);
  row[8] = sum_wm(1, 2) + sum_wm(2, 1);
  return row;
}

}  // namespace

JointStep joint_step(const Information& info, const Refinement& fit, const Calibration& calibration,
                     std::span<const Vec3> magnetometer, const std::vector<char>& radial_inlier,
                     const std::vector<std::size_t>& excluded) {
  JointStep step;
  const int p = info.p;
  if (!(info.radial_sigma2 > 0.0) || !(info.dip_sigma2 > 0.0)) return step;

  // Radial part of the gradient (see the header).
  VectorE g = VectorE::Zero(p + 4);
  if (calibration.converged) {
    g.head(p) = -radial_gradient(info, calibration, magnetometer, excluded) / info.radial_sigma2;
  } else {
    std::vector<std::size_t> all;
    for (std::size_t i = 0; i < magnetometer.size(); ++i)
      if (radial_inlier[i]) all.push_back(i);
    g.head(p) = radial_gradient(info, calibration, magnetometer, all) / info.radial_sigma2;
  }
  // Dip part, from the refinement's final pass: θ_m (rᵢDᵢ = directional(wᵢ, mᵢ) is linear in
  // wᵢ = rᵢtᵢ and in wᵢmᵢᵀ, so Σwᵢ and the symmetric part of Σwᵢmᵢᵀ give it) and (ω, s) (≈ 0 at the
  // sequential optimum).
  g.head(p) += dip_gradient(info.model, fit.sum_w, fit.sum_wm_sym).head(p) / info.dip_sigma2;
  g.segment<3>(p) = fit.sum_ur / info.dip_sigma2;
  g[p + 3] = -fit.sum_r / info.dip_sigma2;

  step.cov = joint_covariance(info);
  step.delta = -step.cov * g;
  step.valid = step.delta.allFinite() && step.cov.allFinite();
  return step;
}

Updated apply_step(const JointStep& step, const Calibration& calibration, const Matrix3d& q,
                   double s) {
  const Model model = calibration.model;
  const int p = magnetometer_parameters(model);
  const VectorE& d = step.delta;
  Matrix3d e = Matrix3d::Zero();
  if (model == Model::offset) {
    e = d[3] * Matrix3d::Identity();
  } else {
    for (int j = 0; j < 3; ++j) e(j, j) = d[3 + j];
    if (model != Model::diagonal) {
      e(0, 1) = e(1, 0) = d[6];
      e(0, 2) = e(2, 0) = d[7];
      e(1, 2) = e(2, 1) = d[8];
    }
  }
  Matrix3d a;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) a(r, c) = calibration.soft_iron[r][c];
  const Vector3d b(calibration.offset[0], calibration.offset[1], calibration.offset[2]);
  const Matrix3d m = (Matrix3d::Identity() + e) * a;
  const Eigen::JacobiSVD<Matrix3d> svd(m, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Matrix3d u = svd.matrixU() * svd.matrixV().transpose();
  const Matrix3d pos =
      svd.matrixV() * svd.singularValues().asDiagonal() * svd.matrixV().transpose();
  const double k = std::cbrt(svd.singularValues().prod());

  Updated out;
  out.offset = b - m.inverse() * d.head<3>();
  out.soft_iron = pos / k;
  out.field = calibration.field_strength / k;
  out.matrix = rotation_exp(d.segment<3>(p)) * q * u;
  out.s = s + d[p + 3];
  return out;
}

}  // namespace magcal::detail
