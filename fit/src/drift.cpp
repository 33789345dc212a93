// drift.cpp — drift, repeatability and staleness of a device's calibrations.
// The algorithm and its thresholds are explained in magcal/drift.hpp. Plain std:: arithmetic on
// 3×3 matrices (no Eigen needed for a Cholesky of one 3×3).
#include "magcal/drift.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>

namespace magcal {
namespace {

constexpr double kMicrosPerSecond = 1e6;

bool finite(double v) { return std::isfinite(v); }

// Unit label for the human reasons. Kept local (same strings as to_string(Unit) in fit.hpp) so
// the drift analysis links without the rest of the engine.
const char* unit_label(Unit unit) {
  switch (unit) {
    case Unit::microtesla: return "uT";
    case Unit::nanotesla: return "nT";
    case Unit::milligauss: return "mG";
    case Unit::gauss: return "G";
    case Unit::counts: return "counts";
  }
  return "";
}

bool all_zero(const Mat3& m) {
  for (const auto& row : m)
    for (double v : row)
      if (v != 0.0) return false;
  return true;
}

bool all_finite(const Mat3& m) {
  for (const auto& row : m)
    for (double v : row)
      if (!finite(v)) return false;
  return true;
}

// The offset covariance to use for one point: its full covariance when given and finite,
// else diag(offset_std²) (non-finite std → 0, i.e. left to the floor).
Mat3 offset_covariance(const DriftPoint& p) {
  if (!all_zero(p.offset_cov) && all_finite(p.offset_cov)) return p.offset_cov;
  Mat3 c{};
  for (int i = 0; i < 3; ++i) {
    const double s = p.offset_std[i];
    c[i][i] = finite(s) ? s * s : 0.0;
  }
  return c;
}

// The std floor s for a comparison: a fraction of the field strength (the larger of the two,
// so a point with an unknown F does not shrink it), never below an absolute minimum.
double std_floor(const DriftPoint& a, const DriftPoint& b, double fraction) {
  double field = 0.0;
  for (double f : {a.field_strength, b.field_strength})
    if (finite(f) && f > field) field = f;
  if (field == 0.0) {  // F unknown: fall back to the mean radius as the scale
    for (const DriftPoint* p : {&a, &b})
      for (double r : p->radii)
        if (finite(r) && r > field) field = r;
  }
  const double floor = (finite(fraction) && fraction > 0.0 ? fraction : 0.0) * field;
  return std::max(floor, kAbsoluteStdFloor);
}

// Solves S·x = d for symmetric positive-definite S by Cholesky and returns dᵀx = dᵀS⁻¹d.
// nullopt when S is not positive definite (can only happen with a non-PSD input covariance).
std::optional<double> quadratic_form_inverse(const Mat3& s, const Vec3& d) {
  double l[3][3] = {};
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j <= i; ++j) {
      double sum = s[i][j];
      for (int k = 0; k < j; ++k) sum -= l[i][k] * l[j][k];
      if (i == j) {
        if (!(sum > 0.0)) return std::nullopt;
        l[i][i] = std::sqrt(sum);
      } else {
        l[i][j] = sum / l[j][j];
      }
    }
  }
  // Forward substitution L·y = d; then dᵀS⁻¹d = |y|².
  double y[3];
  double result = 0.0;
  for (int i = 0; i < 3; ++i) {
    double sum = d[i];
    for (int k = 0; k < i; ++k) sum -= l[i][k] * y[k];
    y[i] = sum / l[i][i];
    result += y[i] * y[i];
  }
  return result;
}

DriftVerdict verdict_for(double chi2, const DriftOptions& o) {
  if (!(chi2 < o.recalibrate_chi2)) return DriftVerdict::recalibrate;  // NaN → recalibrate
  if (!(chi2 < o.drifting_chi2)) return DriftVerdict::drifting;
  return DriftVerdict::stable;
}

DriftVerdict worse(DriftVerdict a, DriftVerdict b) { return a > b ? a : b; }

std::string format(const char* fmt, double a, double b = 0.0, double c = 0.0) {
  char buf[160];
  std::snprintf(buf, sizeof buf, fmt, a, b, c);
  return buf;
}

// "offset moved 1.23 uT (Mahalanobis 4.5 since the previous calibration)".
std::string describe_change(const DriftChange& c, Unit unit, const char* against,
                            const DriftOptions& o) {
  const std::string u(unit_label(unit));
  const bool offset_rules = c.mahalanobis_squared >= c.radii_mahalanobis_squared;
  std::string text;
  if (offset_rules) {
    text = format("offset moved %.3g ", c.offset_delta_norm) + u +
           format(" (Mahalanobis %.2f, D\xC2\xB2 %.1f", c.mahalanobis, c.mahalanobis_squared);
  } else {
    double largest = 0.0;
    for (double v : c.radii_delta) largest = std::max(largest, std::abs(v));
    text = format("radii changed by up to %.3g ", largest) + u +
           format(" (D\xC2\xB2 %.1f", c.radii_mahalanobis_squared);
  }
  if (c.verdict == DriftVerdict::recalibrate)
    text += format(" \xE2\x89\xA5 %.2f, the 99.9 %% chi-square bound)", o.recalibrate_chi2);
  else if (c.verdict == DriftVerdict::drifting)
    text += format(" \xE2\x89\xA5 %.2f, the 95 %% chi-square bound)", o.drifting_chi2);
  else
    text += format(" < %.2f, within the fits' uncertainty)", o.drifting_chi2);
  return text + " " + against;
}

// Fills age / temperature fields and stale flags; `info` gets notes on checks that could not run.
void check_staleness(const DriftPoint& newest, const DriftOptions& o, DriftReport& r,
                     std::vector<std::string>& info) {
  if (o.now_us) {
    r.age_s = static_cast<double>(*o.now_us - newest.time_us) / kMicrosPerSecond;
    if (o.max_age_s && *r.age_s > *o.max_age_s) {
      r.stale_reasons.push_back(StaleReason::age);
      r.stale_notes.push_back(
          format("calibration is %.0f s old (limit %.0f s)", *r.age_s, *o.max_age_s));
    }
  } else if (o.max_age_s) {
    info.push_back("age not checked: no current time given");
  }
  if (o.client_temperature_c) {
    if (newest.temperature_c && finite(*newest.temperature_c)) {
      r.temperature_delta_c = *o.client_temperature_c - *newest.temperature_c;
      if (std::abs(*r.temperature_delta_c) > o.max_temperature_delta_c) {
        r.stale_reasons.push_back(StaleReason::temperature);
        r.stale_notes.push_back(
            format("calibrated at %.1f \xC2\xB0"
                   "C, client reports %.1f \xC2\xB0"
                   "C (limit \xC2\xB1%.1f)",
                   *newest.temperature_c, *o.client_temperature_c, o.max_temperature_delta_c));
      }
    } else {
      info.push_back("temperature not checked: the calibration has no temperature");
    }
  }
  r.stale = !r.stale_reasons.empty();
}

std::string join(const std::vector<std::string>& parts) {
  std::string out;
  for (const auto& p : parts) {
    if (!out.empty()) out += "; ";
    out += p;
  }
  return out;
}

}  // namespace

DriftPoint drift_point(const Calibration& c, int64_t time_us, std::optional<double> temperature_c,
                       int64_t batch_id) {
  DriftPoint p;
  p.time_us = time_us;
  p.batch_id = batch_id;
  p.unit = c.unit;
  p.offset = c.offset;
  p.radii = c.radii;
  p.field_strength = c.field_strength;
  p.rmse = c.rmse;
  p.temperature_c = temperature_c;
  p.offset_std = c.uncertainty.offset_std;
  p.radii_std = c.uncertainty.radii_std;
  p.offset_cov = c.uncertainty.offset_cov;
  return p;
}

std::string_view to_string(DriftVerdict verdict) {
  switch (verdict) {
    case DriftVerdict::stable: return "stable";
    case DriftVerdict::drifting: return "drifting";
    case DriftVerdict::recalibrate: return "recalibrate";
  }
  return "recalibrate";
}

std::optional<DriftVerdict> parse_drift_verdict(std::string_view text) {
  for (auto v : {DriftVerdict::stable, DriftVerdict::drifting, DriftVerdict::recalibrate})
    if (to_string(v) == text) return v;
  return std::nullopt;
}

std::string_view to_string(StaleReason reason) {
  return reason == StaleReason::age ? "age" : "temperature";
}

DriftChange compare_calibrations(const DriftPoint& from, const DriftPoint& to,
                                 const DriftOptions& o) {
  DriftChange c;
  c.from_batch_id = from.batch_id;
  c.to_batch_id = to.batch_id;
  c.elapsed_s = static_cast<double>(to.time_us - from.time_us) / kMicrosPerSecond;
  const double s = std_floor(from, to, o.std_floor_fraction);
  const double s2 = s * s;

  const Mat3 ca = offset_covariance(from), cb = offset_covariance(to);
  Mat3 sum{};
  double norm2 = 0.0;
  for (int i = 0; i < 3; ++i) {
    c.offset_delta[i] = to.offset[i] - from.offset[i];
    norm2 += c.offset_delta[i] * c.offset_delta[i];
    for (int j = 0; j < 3; ++j) sum[i][j] = ca[i][j] + cb[i][j];
    if (sum[i][i] < s2) c.covariance_floored = true;
    sum[i][i] += s2;
  }
  c.offset_delta_norm = std::sqrt(norm2);
  auto d2 = quadratic_form_inverse(sum, c.offset_delta);
  if (!d2) {  // non-PSD covariance given: fall back to its (floored) diagonal
    Mat3 diag{};
    for (int i = 0; i < 3; ++i) diag[i][i] = std::max(sum[i][i], s2);
    d2 = quadratic_form_inverse(diag, c.offset_delta);
    c.covariance_floored = true;
  }
  c.mahalanobis_squared = d2.value_or(INFINITY);
  c.mahalanobis = std::sqrt(c.mahalanobis_squared);

  double radii_chi2 = 0.0;
  for (int i = 0; i < 3; ++i) {
    c.radii_delta[i] = to.radii[i] - from.radii[i];
    const double va = finite(from.radii_std[i]) ? from.radii_std[i] * from.radii_std[i] : 0.0;
    const double vb = finite(to.radii_std[i]) ? to.radii_std[i] * to.radii_std[i] : 0.0;
    radii_chi2 += c.radii_delta[i] * c.radii_delta[i] / (va + vb + s2);
  }
  c.radii_mahalanobis_squared = radii_chi2;
  c.field_delta = to.field_strength - from.field_strength;
  c.verdict = worse(verdict_for(c.mahalanobis_squared, o), verdict_for(radii_chi2, o));
  return c;
}

Repeatability repeatability(std::span<const DriftPoint> points) {
  Repeatability r;
  r.count = points.size();
  if (points.empty()) return r;
  const double n = static_cast<double>(points.size());
  for (const auto& p : points) {
    for (int i = 0; i < 3; ++i) {
      r.offset_mean[i] += p.offset[i] / n;
      r.radii_mean[i] += p.radii[i] / n;
    }
    r.field_mean += p.field_strength / n;
  }
  for (const auto& p : points) {
    for (int i = 0; i < 3; ++i) {
      r.offset_rmse[i] += (p.offset[i] - r.offset_mean[i]) * (p.offset[i] - r.offset_mean[i]);
      r.radii_rmse[i] += (p.radii[i] - r.radii_mean[i]) * (p.radii[i] - r.radii_mean[i]);
    }
    r.field_rmse += (p.field_strength - r.field_mean) * (p.field_strength - r.field_mean);
  }
  for (int i = 0; i < 3; ++i) {
    r.offset_rmse[i] = std::sqrt(r.offset_rmse[i] / n);
    r.radii_rmse[i] = std::sqrt(r.radii_rmse[i] / n);
  }
  r.field_rmse = std::sqrt(r.field_rmse / n);
  return r;
}

DriftReport analyse_drift(std::span<const DriftPoint> pts, const DriftOptions& o) {
  DriftReport r;
  r.count = pts.size();
  if (pts.empty()) {
    r.verdict = DriftVerdict::recalibrate;
    r.reason = "no calibration";
    return r;
  }
  const DriftPoint& newest = pts.back();
  std::vector<std::string> info;
  check_staleness(newest, o, r, info);

  std::vector<std::string> reasons;
  DriftVerdict verdict = DriftVerdict::stable;
  if (pts.size() >= 2) {
    r.repeatability = repeatability(pts);
    r.latest_change = compare_calibrations(pts[pts.size() - 2], newest, o);
    verdict = r.latest_change->verdict;
    reasons.push_back(
        describe_change(*r.latest_change, newest.unit, "since the previous calibration", o));
  } else {
    reasons.push_back("only one calibration: nothing to compare");
  }
  if (pts.size() >= 3) {
    r.baseline_change = compare_calibrations(pts.front(), newest, o);
    // Mention the baseline only when it says more than the latest step does.
    if (r.baseline_change->verdict > verdict) {
      reasons.push_back(describe_change(*r.baseline_change, newest.unit,
                                        "since the oldest calibration of the window", o));
      verdict = r.baseline_change->verdict;
    }
  }
  if (r.stale) {
    verdict = DriftVerdict::recalibrate;
    for (const auto& note : r.stale_notes) reasons.push_back("stale: " + note);
  }
  reasons.insert(reasons.end(), info.begin(), info.end());
  r.verdict = verdict;
  r.reason = std::string(to_string(verdict)) + ": " + join(reasons);
  return r;
}

}  // namespace magcal
