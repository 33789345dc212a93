// prepare.cpp — step 1 and 2 of fit(): validate, normalise, subsample (see fit.cpp's essay).
#include <algorithm>
#include <cassert>
#include <cmath>

#include "engine.hpp"

namespace magcal::detail {
namespace {

// Iterative work (robust stages, model choice) runs on at most this many samples; above it the
// full data only see two or three polish passes. 500 samples are ~55 per parameter of the full
// model: enough for the MAD scale (its relative error ≈ 1.1/√n ≈ 5 %), for the outlier weights
// and for BIC to tell the models apart, and they put the start within ≈ √(N/500) full-data 1σ of
// the answer, from where Gauss–Newton needs one step (checked by a second pass). Halving it from
// 1000 left every simulator and real-data accuracy test unchanged.
constexpr std::size_t kSubsampleSize = 500;
// Collinear input: second-largest scatter eigenvalue below this fraction of the largest.
constexpr double kCollinearRatio = 1e-12;
// All samples identical: spread below this fraction of the samples' magnitude (rounding only).
constexpr double kIdenticalRatio = 1e-12;

}  // namespace

int param_count(Model m) {
  switch (m) {
    case Model::offset: return 4;
    case Model::diagonal: return 6;
    case Model::full: return 9;
    case Model::automatic: return 4;
  }
  return 9;
}

std::optional<FitError> validate_options(const FitRequest& req) {
  if (req.options.reference_field &&
      !(std::isfinite(*req.options.reference_field) && *req.options.reference_field > 0.0))
    return FitError{FitErrorCode::invalid_option, "reference_field must be finite and positive",
                    std::nullopt};
  const int p = param_count(req.model);
  if (req.samples.size() < std::size_t(p) + 1)
    return FitError{FitErrorCode::too_few_samples,
                    "model " + std::string(to_string(req.model)) + " needs at least " +
                        std::to_string(p + 1) + " samples (" + std::to_string(p) +
                        " parameters + 1 for the noise), got " + std::to_string(req.samples.size()),
                    std::nullopt};
  return std::nullopt;
}

// Finiteness, mean, centred scatter (shifted by the first sample for precision), subsample.
std::variant<Prepared, FitError> prepare(std::span<const Vec3> raw) {
  assert(!raw.empty());
  static constexpr const char* kAxis[3] = {"x", "y", "z"};
  const Vector3d x0 = to_eigen(raw[0]);
  // Sums of d = x − x₀ and of the six distinct products d_j·d_k; |x|∞ for the identical test.
  double s0 = 0, s1 = 0, s2 = 0, s00 = 0, s11 = 0, s22 = 0, s01 = 0, s02 = 0, s12 = 0;
  double magnitude = 0.0;
  for (std::size_t i = 0; i < raw.size(); ++i) {
    const Vec3& x = raw[i];
    if (!(std::isfinite(x[0]) && std::isfinite(x[1]) && std::isfinite(x[2]))) {
      const int k = !std::isfinite(x[0]) ? 0 : !std::isfinite(x[1]) ? 1 : 2;
      return FitError{FitErrorCode::non_finite,
                      "sample " + std::to_string(i) + " has a non-finite " + kAxis[k], i};
    }
    const double d0 = x[0] - x0[0], d1 = x[1] - x0[1], d2 = x[2] - x0[2];
    s0 += d0;
    s1 += d1;
    s2 += d2;
    s00 += d0 * d0;
    s11 += d1 * d1;
    s22 += d2 * d2;
    s01 += d0 * d1;
    s02 += d0 * d2;
    s12 += d1 * d2;
    magnitude = std::max({magnitude, std::fabs(x[0]), std::fabs(x[1]), std::fabs(x[2])});
  }
  const Vector3d sum(s0, s1, s2);
  Matrix3d sum2;
  sum2 << s00, s01, s02, s01, s11, s12, s02, s12, s22;
  const double n = double(raw.size());
  const Vector3d mean_d = sum / n;
  const Matrix3d cov = sum2 / n - mean_d * mean_d.transpose();
  Eigen::SelfAdjointEigenSolver<Matrix3d> eig(cov);
  const Vector3d ev = eig.eigenvalues().cwiseMax(0.0);
  const double tiny = kIdenticalRatio * std::max(magnitude, 1e-300);
  if (std::sqrt(ev[2]) <= tiny)
    return FitError{FitErrorCode::degenerate_samples, "all samples are identical", std::nullopt};
  if (ev[1] <= kCollinearRatio * ev[2])
    return FitError{FitErrorCode::degenerate_samples,
                    "all samples lie on one line: no ellipsoid passes through them", std::nullopt};
  Prepared p;
  p.raw = raw;
  p.centre = x0 + mean_d;
  p.scale = std::sqrt(cov.trace());
  p.inv_scale = 1.0 / p.scale;
  p.spread = ev.cwiseSqrt();
  const std::size_t m = std::min(raw.size(), kSubsampleSize);
  p.sub.reserve(m);
  for (std::size_t k = 0; k < m; ++k) {
    const std::size_t i = k * raw.size() / m;  // k < kSubsampleSize: no overflow below 3.6e16
    p.sub.push_back((to_eigen(raw[i]) - p.centre) * p.inv_scale);
  }
  return p;
}

}  // namespace magcal::detail
