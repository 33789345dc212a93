// fit/src/alignment_accel.cpp — step (e), optional: the accelerometer's offset and per-axis scale.
//
// At rest |calibrated accelerometer| is 1 g in every attitude. With calibrated = k ⊙ (a − o)
// (per-axis gain k, offset o; 6 parameters, the axis-aligned ellipsoid of the magnetometer's
// `diagonal` model), the residual of a quasi-static sample is rᵢ = |k ⊙ (aᵢ − o)| − 1, with
// gradient ∂r/∂o = −k ⊙ ŷ, ∂r/∂k = ŷ ⊙ (a − o), ŷ the unit calibrated reading. Gauss–Newton with
// Tukey hard rejection (τ = 4.685·σ̂, σ̂ from the MAD; a sample still moving has the wrong
// magnitude) runs on a time-stratified subsample of the gated samples, then polishes on all of
// them; the covariance σ̂²(JᵀJ)⁻¹ gives the 1σ.
//
// Identification: the attitudes must span gravity directions along every axis, in both senses,
// for offset and gain to separate (turning about the vertical alone keeps gravity fixed in the
// body: nothing is determined). That is judged by what it implies, the 1σ: offset 1σ below
// kMaxOffsetStd of g and gain 1σ below kMaxGainStd on every axis, else the step is refused and
// the alignment uses the raw readings' directions.
//
// Reported in the public convention: scale = k / geomean(k) (geometric mean 1) and gravity =
// 1/geomean(k), so scale ⊙ (a − offset) has magnitude `gravity`, in the accelerometer's unit.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>

#include "alignment_detail.hpp"
#include "robust.hpp"

namespace magcal::detail {
namespace {

using Vector6d = Eigen::Matrix<double, 6, 1>;
using Matrix6d = Eigen::Matrix<double, 6, 6>;

// 0.5 % of g: an offset error that large tilts the vertical by ≤ 0.29°, about the alignment's own
// 1σ on a 300-sample recording; larger means the attitudes do not pin the offset down.
constexpr double kMaxOffsetStd = 0.005;
// 0.5 % gain error tilts the vertical by ≤ 0.14° (half the gain difference between two axes, at
// 45°): the same order.
constexpr double kMaxGainStd = 0.005;
// Below this many samples used the MAD scale and the covariance are too noisy (≈ 8 per parameter).
constexpr std::size_t kMinSamples = 50;
constexpr std::size_t kSubsample = kAlignSubsampleSize;
constexpr int kMaxSubsampleSteps = 30;
constexpr int kMaxFullPasses = 4;
// Subsample iterations stop at a relative step of 1e-10; the full-data polish stops once a step
// is below 1 % of the parameters' 1σ (Mahalanobis length), as the magnetometer's polish does.
constexpr double kRelativeStep = 1e-10;
constexpr double kPolishSigmaFraction = 0.01;

struct Sums {
  Matrix6d jtj = Matrix6d::Zero();
  Vector6d jtr = Vector6d::Zero();
  double rss = 0.0;
  std::size_t used = 0;
};

double residual(const Vector6d& t, const Vec3& a, Vector6d* gradient) {
  const Vector3d d(a[0] - t[0], a[1] - t[1], a[2] - t[2]);
  const Vector3d y = t.tail<3>().cwiseProduct(d);
  const double len = y.norm();
  if (gradient && len > 0.0) {
    const Vector3d u = y / len;
    gradient->head<3>() = -t.tail<3>().cwiseProduct(u);
    gradient->tail<3>() = u.cwiseProduct(d);
  }
  return len - 1.0;
}

// One pass over `items` (input indices): residuals, selection at `threshold`, normal sums.
Sums accumulate(std::span<const Vec3> accel, const std::vector<std::size_t>& items,
                const Vector6d& t, double threshold, std::vector<double>* residuals) {
  Sums s;
  if (residuals) residuals->resize(items.size());
  Vector6d g;
  for (std::size_t k = 0; k < items.size(); ++k) {
    const double r = residual(t, accel[items[k]], &g);
    if (residuals) (*residuals)[k] = r;
    if (!(std::fabs(r) <= threshold)) continue;
    s.jtj.noalias() += g * g.transpose();
    s.jtr += g * r;
    s.rss += r * r;
    ++s.used;
  }
  return s;
}

bool gauss_newton_step(const Sums& s, Vector6d& step) {
  const Eigen::SelfAdjointEigenSolver<Matrix6d> eig(s.jtj);
  if (eig.info() != Eigen::Success) return false;
  const Vector6d lam = eig.eigenvalues();
  Vector6d proj = eig.eigenvectors().transpose() * (-s.jtr);
  for (int k = 0; k < 6; ++k) proj[k] = lam[k] > kSingularRatio * lam[5] ? proj[k] / lam[k] : 0.0;
  step = eig.eigenvectors() * proj;
  return step.allFinite();
}

std::string percent(const char* what, double value, double limit) {
  char buf[160];
  std::snprintf(buf, sizeof buf, "%s 1σ %.2f %% exceeds %.2f %%", what, 100 * value, 100 * limit);
  return buf;
}

}  // namespace

AccelModel fit_accelerometer(std::span<const Vec3> raw_accel, const StaticBand& band) {
  AccelModel model;
  model.report.requested = true;
  std::vector<std::size_t> items;
  for (std::size_t i = 0; i < raw_accel.size(); ++i)
    if (band.contains(raw_accel[i])) items.push_back(i);
  if (items.size() < kMinSamples || !(band.median_norm > 0.0)) {
    model.report.why_not = "too few quasi-static samples (" + std::to_string(items.size()) + ")";
    return model;
  }
  // Work in units of the median |a| (≈ 1 g): offsets O(0.01), gains O(1), whatever the unit, so
  // JᵀJ is well scaled. `accel` is then the normalised copy.
  const double unit = band.median_norm;
  std::vector<Vec3> normalised(raw_accel.size());
  for (std::size_t i = 0; i < raw_accel.size(); ++i)
    for (int a = 0; a < 3; ++a) normalised[i][a] = raw_accel[i][a] / unit;
  const std::span<const Vec3> accel = normalised;
  Vector6d t;
  t << 0, 0, 0, 1, 1, 1;

  // Subsample: Gauss–Newton with re-estimated scale and selection.
  std::vector<std::size_t> sub;
  for (std::size_t k : stratified(items.size(), kSubsample)) sub.push_back(items[k]);
  std::vector<double> r, scratch;
  double threshold = std::numeric_limits<double>::infinity();
  for (int step = 0; step < kMaxSubsampleSteps; ++step) {
    accumulate(accel, sub, t, std::numeric_limits<double>::infinity(), &r);
    threshold = kTukeyC * robust_scale(r, scratch);
    const Sums s = accumulate(accel, sub, t, threshold, nullptr);
    Vector6d delta;
    if (s.used <= 6 || !gauss_newton_step(s, delta)) break;
    t += delta;
    if (delta.norm() <= kRelativeStep * t.norm()) break;
  }
  // All gated samples.
  Sums s;
  for (int pass = 0; pass < kMaxFullPasses; ++pass) {
    s = accumulate(accel, items, t, threshold, nullptr);
    Vector6d delta;
    if (s.used <= 6 || !gauss_newton_step(s, delta)) break;
    const double sigma2 = s.rss / double(s.used - 6);
    const double mahalanobis = std::sqrt(std::max(0.0, delta.dot(s.jtj * delta)) / sigma2);
    t += delta;
    if (mahalanobis <= kPolishSigmaFraction) break;
  }

  AccelCalibration& rep = model.report;
  rep.samples_used = s.used;
  if (s.used < kMinSamples) {
    rep.why_not = "too few samples consistent with rest (" + std::to_string(s.used) + ")";
    return model;
  }
  const Eigen::SelfAdjointEigenSolver<Matrix6d> eig(s.jtj);
  const Vector6d lam = eig.eigenvalues();
  const double sigma2 = s.rss / double(s.used - 6);
  const Vector6d inv = lam.cwiseMax(kSingularRatio * lam[5]).cwiseInverse();
  const Matrix6d cov =
      sigma2 * eig.eigenvectors() * inv.asDiagonal() * eig.eigenvectors().transpose();

  const Vector3d k = t.tail<3>();
  const double geomean = std::cbrt(k[0] * k[1] * k[2]);
  if (!(geomean > 0.0) || !t.allFinite()) {
    rep.why_not = "the fit is not an ellipsoid (a gain is not positive)";
    return model;
  }
  rep.gravity = unit / geomean;
  double worst_offset = 0.0, worst_gain = 0.0;
  for (int a = 0; a < 3; ++a) {
    rep.offset[a] = unit * t[a];
    rep.scale[a] = k[a] / geomean;
    rep.offset_std[a] = unit * std::sqrt(std::max(0.0, cov(a, a)));
    // scale_a = k_a / geomean(k): ∂/∂k_j = scale_a·(δ_aj/k_a − 1/(3k_j)).
    Vector6d grad = Vector6d::Zero();
    for (int j = 0; j < 3; ++j)
      grad[3 + j] = rep.scale[a] * ((a == j ? 1.0 / k[a] : 0.0) - 1.0 / (3.0 * k[j]));
    rep.scale_std[a] = std::sqrt(std::max(0.0, grad.dot(cov * grad)));
    worst_offset = std::max(worst_offset, rep.offset_std[a] / rep.gravity);
    worst_gain = std::max(worst_gain, std::sqrt(std::max(0.0, cov(3 + a, 3 + a))) / k[a]);
  }
  rep.rmse_pct = 100.0 * std::sqrt(s.rss / double(s.used));
  if (!(lam[0] > kSingularRatio * lam[5]))
    rep.why_not = "the attitudes do not determine offset and scale (singular)";
  else if (worst_offset > kMaxOffsetStd)
    rep.why_not = percent("offset", worst_offset, kMaxOffsetStd) + " of g";
  else if (worst_gain > kMaxGainStd)
    rep.why_not = percent("scale", worst_gain, kMaxGainStd);
  rep.fitted = rep.why_not.empty();
  if (rep.fitted) {
    model.offset = unit * t.head<3>();
    model.gain = k / unit;
  }
  return model;
}

}  // namespace magcal::detail
