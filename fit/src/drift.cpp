// drift.cpp — drift, repeatability and staleness of a device's calibrations.
// The model, the estimators and the tests are explained in magcal/drift.hpp (and the shared
// series model in magcal/series.hpp); this file follows its numbered rules. Plain std::
// arithmetic: the only matrix work is one 3×3 Cholesky per comparison.
#include "magcal/drift.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>

#include "distributions.hpp"

namespace magcal {
namespace {

constexpr double kMicrosPerSecond = 1e6;
constexpr double kSecondsPerDay = 86400.0;
// Median of χ²₃ and of χ²₁: the value a squared difference of 3 (1) components, divided by its
// variance, falls below half the time.
constexpr double kMedianChi2With3Dof = 2.365973884375338;
constexpr double kMedianChi2With1Dof = 0.454936423119573;
// Degrees of freedom one successive difference is worth to the median estimator (rule 2a). The
// sample median of m values of c·χ²_k estimates c with asymptotic relative variance
// 1/(4·m·f(M)²·M²) (f the χ²_k density at its median M): 1.264/m for k = 3, 5.44/m for k = 1. A
// scaled χ²_ν has relative variance 2/ν, so each difference counts 2/1.264 = 1.58 (k = 3) or
// 2/5.44 = 0.37 (k = 1) degrees of freedom.
constexpr double kMedianDofPerDifference3 = 1.58;
constexpr double kMedianDofPerDifference1 = 0.37;
// Bisection steps for the median equation of rule 2a (halves the bracket below 1e-15 of it).
constexpr int kMedianBisectionSteps = 50;
// Probability that a successive difference of an unchanged sensor cuts the history (rule 2b).
// Far below the step test's: over a 20-calibration history the false cuts stay near 0.2 %, while
// a re-mount (several µT, ≫ 8τ) is still cut.
constexpr double kSegmentFalseAlarm = 1e-4;

bool finite(double v) { return std::isfinite(v); }
double finite_or_zero(double v) { return finite(v) ? v : 0.0; }
double square(double v) { return v * v; }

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

// The offset covariance of one point: its full covariance when given and finite, else
// diag(offset_std²) (non-finite std → 0, left to τ and the floor).
Mat3 offset_covariance(const DriftPoint& p) {
  if (!all_zero(p.offset_cov) && all_finite(p.offset_cov)) return p.offset_cov;
  Mat3 c{};
  for (int i = 0; i < 3; ++i) c[i][i] = square(finite_or_zero(p.offset_std[i]));
  return c;
}

// One quantity family of a series, as plain per-point components (F uses component 0 only).
enum class Family { offset, radii, field };

struct Components {
  int dims = 3;
  std::vector<Vec3> value;     // per point
  std::vector<Vec3> variance;  // formal variance per component
};

Components components(std::span<const DriftPoint> pts, Family family) {
  Components c;
  c.dims = family == Family::field ? 1 : 3;
  for (const DriftPoint& p : pts) {
    Vec3 y{}, v{};
    if (family == Family::offset) {
      const Mat3 cov = offset_covariance(p);
      for (int i = 0; i < 3; ++i) y[i] = p.offset[i], v[i] = cov[i][i];
    } else if (family == Family::radii) {
      for (int i = 0; i < 3; ++i) y[i] = p.radii[i], v[i] = square(finite_or_zero(p.radii_std[i]));
    } else {
      y[0] = p.field_strength;
      v[0] = square(finite_or_zero(p.field_std));
    }
    c.value.push_back(y);
    c.variance.push_back(v);
  }
  return c;
}

// Half-open index range of points.
struct Range {
  std::size_t begin = 0, end = 0;
  std::size_t size() const { return end - begin; }
};

// Rule 2a: τ² from the successive differences of [r.begin, r.end) by the median equation.
// Returns {τ², dof}; dof 0 when there is no difference.
std::pair<double, double> robust_tau2(const Components& c, Range r) {
  if (r.size() < 2) return {0.0, 0.0};
  std::vector<double> d2, s;
  for (std::size_t k = r.begin; k + 1 < r.end; ++k) {
    double sum = 0.0, formal = 0.0;
    for (int i = 0; i < c.dims; ++i) {
      sum += square(c.value[k + 1][i] - c.value[k][i]);
      formal += c.variance[k][i] + c.variance[k + 1][i];
    }
    if (!finite(sum)) continue;
    d2.push_back(sum);
    s.push_back(formal / c.dims);
  }
  if (d2.empty()) return {0.0, 0.0};
  const double target = c.dims == 3 ? kMedianChi2With3Dof : kMedianChi2With1Dof;
  const double dof_each = c.dims == 3 ? kMedianDofPerDifference3 : kMedianDofPerDifference1;
  const double dof = dof_each * static_cast<double>(d2.size());
  // The median of Dₖ/(2τ² + sₖ), decreasing in τ².
  std::vector<double> ratio(d2.size());  // reused by every evaluation
  auto median_ratio = [&](double tau2) {
    for (std::size_t k = 0; k < d2.size(); ++k) {
      const double den = 2.0 * tau2 + s[k];
      ratio[k] = den > 0.0 ? d2[k] / den : (d2[k] > 0.0 ? INFINITY : 0.0);
    }
    const std::size_t mid = ratio.size() / 2;
    std::nth_element(ratio.begin(), ratio.begin() + static_cast<std::ptrdiff_t>(mid), ratio.end());
    double med = ratio[mid];
    if (ratio.size() % 2 == 0)
      med = 0.5 * (med + *std::max_element(ratio.begin(),
                                           ratio.begin() + static_cast<std::ptrdiff_t>(mid)));
    return med;
  };
  if (median_ratio(0.0) <= target) return {0.0, dof};
  // At τ² = max(D)/(2·target) every ratio is ≤ target: the root lies in [0, hi].
  double lo = 0.0, hi = *std::max_element(d2.begin(), d2.end()) / (2.0 * target);
  for (int i = 0; i < kMedianBisectionSteps; ++i) {
    const double mid = 0.5 * (lo + hi);
    (median_ratio(mid) > target ? lo : hi) = mid;
  }
  return {0.5 * (lo + hi), dof};
}

// Time of a point in days since the first of `range`.
double day_of(std::span<const DriftPoint> pts, std::size_t k, std::size_t first) {
  return static_cast<double>(pts[k].time_us - pts[first].time_us) /
         (kMicrosPerSecond * kSecondsPerDay);
}

// Rule 2c: the pooled within-segment moment estimate about each segment's least-squares line in
// time (about its mean when the segment has no time spread), less `lost_per_component` degrees
// of freedom per component (thermal coefficients). Returns {τ², dof}.
std::pair<double, double> pooled_tau2(const Components& c, std::span<const DriftPoint> pts,
                                      const std::vector<Range>& segments,
                                      double lost_per_component) {
  double excess = 0.0, dof = 0.0;
  for (const Range& r : segments) {
    if (r.size() < 2) continue;
    const double m = static_cast<double>(r.size());
    double tm = 0.0, sxx = 0.0;
    for (std::size_t k = r.begin; k < r.end; ++k) tm += day_of(pts, k, r.begin) / m;
    for (std::size_t k = r.begin; k < r.end; ++k) sxx += square(day_of(pts, k, r.begin) - tm);
    const bool line = sxx > 0.0 && r.size() >= 3;
    if (!line && sxx > 0.0) continue;  // two points at two times: a line leaves no residual
    for (int i = 0; i < c.dims; ++i) {
      double ym = 0.0, sxy = 0.0;
      for (std::size_t k = r.begin; k < r.end; ++k) ym += c.value[k][i] / m;
      if (line)
        for (std::size_t k = r.begin; k < r.end; ++k)
          sxy += (day_of(pts, k, r.begin) - tm) * (c.value[k][i] - ym);
      const double slope = line ? sxy / sxx : 0.0;
      for (std::size_t k = r.begin; k < r.end; ++k) {
        const double dt = day_of(pts, k, r.begin) - tm;
        const double leverage = 1.0 / m + (line ? dt * dt / sxx : 0.0);
        excess += square(c.value[k][i] - ym - slope * dt) - c.variance[k][i] * (1.0 - leverage);
      }
    }
    dof += c.dims * (m - (line ? 2.0 : 1.0));
  }
  dof -= c.dims * lost_per_component;
  if (!(dof > 0.0) || !finite(excess)) return {0.0, 0.0};
  return {excess / dof, dof};
}

// What a calibration (or the mean of several) is compared against: its value and the total
// covariance of that value (τ included).
struct Reference {
  Vec3 offset{};
  Mat3 offset_cov{};
  Vec3 radii{};
  Vec3 radii_var{};
  double field = 0.0;
  int64_t time_us = 0;
  int64_t batch_id = 0;  // the newest point it stands for
};

Reference reference_of_point(const DriftPoint& p, double tau_b, double tau_r) {
  Reference r;
  r.offset = p.offset;
  r.offset_cov = offset_covariance(p);
  for (int i = 0; i < 3; ++i) {
    r.offset_cov[i][i] += tau_b * tau_b;
    r.radii[i] = p.radii[i];
    r.radii_var[i] = square(finite_or_zero(p.radii_std[i])) + tau_r * tau_r;
  }
  r.field = p.field_strength;
  r.time_us = p.time_us;
  r.batch_id = p.batch_id;
  return r;
}

// Weights 1/(τ² + v) per component; floor² keeps them finite.
Reference reference_of_mean(std::span<const DriftPoint> pts, Range range, double tau_b,
                            double tau_r, double floor2) {
  Reference r;
  Vec3 wb{}, wr{};
  double field_sum = 0.0;
  for (std::size_t k = range.begin; k < range.end; ++k) {
    const DriftPoint& p = pts[k];
    const Mat3 cov = offset_covariance(p);
    for (int i = 0; i < 3; ++i) {
      const double w = 1.0 / std::max(cov[i][i] + tau_b * tau_b, floor2);
      r.offset[i] += w * p.offset[i];
      wb[i] += w;
      const double u =
          1.0 / std::max(square(finite_or_zero(p.radii_std[i])) + tau_r * tau_r, floor2);
      r.radii[i] += u * p.radii[i];
      wr[i] += u;
    }
    field_sum += p.field_strength;
  }
  for (int i = 0; i < 3; ++i) {
    r.offset[i] /= wb[i];
    r.offset_cov[i][i] = 1.0 / wb[i];
    r.radii[i] /= wr[i];
    r.radii_var[i] = 1.0 / wr[i];
  }
  r.field = field_sum / static_cast<double>(range.size());
  r.time_us = pts[range.end - 1].time_us;
  r.batch_id = pts[range.end - 1].batch_id;
  return r;
}

// The std floor s for a comparison: a fraction of the field strength, never below an absolute
// minimum.
double std_floor(double field, double fraction) {
  const double f = finite(field) && field > 0.0 ? field : 0.0;
  const double floor = (finite(fraction) && fraction > 0.0 ? fraction : 0.0) * f;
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

// `to` against a reference with the total variance: the reference's total covariance plus the
// point's own plus τ² (rule 3). `bound` decides the comparison's own verdict.
DriftChange compare(const Reference& from, const DriftPoint& to, double tau_b, double tau_r,
                    double floor_fraction, double bound) {
  DriftChange c;
  c.from_batch_id = from.batch_id;
  c.to_batch_id = to.batch_id;
  c.elapsed_s = static_cast<double>(to.time_us - from.time_us) / kMicrosPerSecond;
  c.bound = bound;
  const double s = std_floor(
      std::max(finite_or_zero(from.field), finite_or_zero(to.field_strength)), floor_fraction);
  const double s2 = s * s;
  const Mat3 cb = offset_covariance(to);
  Mat3 sum{};
  double norm2 = 0.0;
  for (int i = 0; i < 3; ++i) {
    c.offset_delta[i] = to.offset[i] - from.offset[i];
    norm2 += c.offset_delta[i] * c.offset_delta[i];
    for (int j = 0; j < 3; ++j) sum[i][j] = from.offset_cov[i][j] + cb[i][j];
    sum[i][i] += tau_b * tau_b;
    if (!(sum[i][i] >= s2)) {
      c.covariance_floored = true;
      sum[i][i] = s2;
    }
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
    double var = from.radii_var[i] + square(finite_or_zero(to.radii_std[i])) + tau_r * tau_r;
    if (!(var >= s2)) var = s2;
    radii_chi2 += c.radii_delta[i] * c.radii_delta[i] / var;
  }
  c.radii_mahalanobis_squared = radii_chi2;
  c.field_delta = to.field_strength - from.field;
  // NaN D² (non-finite input) counts as a change: never "stable" by accident.
  const bool step = !(c.mahalanobis_squared < bound) || !(radii_chi2 < bound);
  c.verdict = step ? DriftVerdict::recalibrate : DriftVerdict::stable;
  return c;
}

// Rule 4 for one family over a range: WLS slope per component against time in days.
struct Slope {
  Vec3 slope{};
  Vec3 std{};
  Vec3 mean_day{};    // weighted mean time per component, days since the range's first point
  Vec3 mean_value{};  // weighted mean value per component
  Vec3 weight_sum{};  // Σw per component
  double chi2 = 0.0;
  bool ok = false;
  // The line's value at `day` (days since the range's first point) and its variance.
  double predict(int i, double day) const { return mean_value[i] + slope[i] * (day - mean_day[i]); }
  double prediction_variance(int i, double day) const {
    return 1.0 / weight_sum[i] + square((day - mean_day[i]) * std[i]);
  }
};

Slope trend_of(std::span<const DriftPoint> pts, const Components& c, Range r, double tau,
               double floor2) {
  Slope out;
  for (int i = 0; i < c.dims; ++i) {
    double sw = 0.0, swt = 0.0, swy = 0.0;
    for (std::size_t k = r.begin; k < r.end; ++k) {
      const double w = 1.0 / std::max(tau * tau + c.variance[k][i], floor2);
      sw += w;
      swt += w * day_of(pts, k, r.begin);
      swy += w * c.value[k][i];
    }
    const double tm = swt / sw, ym = swy / sw;
    double sxx = 0.0, sxy = 0.0;
    for (std::size_t k = r.begin; k < r.end; ++k) {
      const double w = 1.0 / std::max(tau * tau + c.variance[k][i], floor2);
      const double t = day_of(pts, k, r.begin) - tm;
      sxx += w * t * t;
      sxy += w * t * (c.value[k][i] - ym);
    }
    if (!(sxx > 0.0)) return out;
    out.slope[i] = sxy / sxx;
    out.std[i] = std::sqrt(1.0 / sxx);
    out.mean_day[i] = tm;
    out.mean_value[i] = ym;
    out.weight_sum[i] = sw;
    out.chi2 += out.slope[i] * out.slope[i] * sxx;
  }
  out.ok = finite(out.chi2);
  return out;
}

// Rule 3's reference: the weighted mean of the newest's segment, or — for a family whose
// segment already trends as clearly as a step would have to stand out (slope D² beyond
// `trend_bound`, the step bound) — that trend's line extrapolated to the newest's time, so that a
// creep is judged by the trend test and not mistaken for a step. The strict bound keeps a chance
// trend (whose extrapolation is less precise than the mean) from costing the step test power.
Reference reference_for_step(std::span<const DriftPoint> pts, Range range, const Components& b,
                             const Components& rad, double tb, double tr, double floor2,
                             double trend_bound, bool& against_trend) {
  Reference ref = reference_of_mean(pts, range, tb, tr, floor2);
  against_trend = false;
  if (range.size() < kMinTrendPoints) return ref;
  const double newest_day = day_of(pts, range.end, range.begin);
  const Slope sb = trend_of(pts, b, range, tb, floor2);
  if (sb.ok && !(sb.chi2 < trend_bound)) {
    for (int i = 0; i < 3; ++i) {
      ref.offset[i] = sb.predict(i, newest_day);
      ref.offset_cov[i][i] = sb.prediction_variance(i, newest_day);
    }
    against_trend = true;
  }
  const Slope sr = trend_of(pts, rad, range, tr, floor2);
  if (sr.ok && !(sr.chi2 < trend_bound)) {
    for (int i = 0; i < 3; ++i) {
      ref.radii[i] = sr.predict(i, newest_day);
      ref.radii_var[i] = sr.prediction_variance(i, newest_day);
    }
    against_trend = true;
  }
  return ref;
}

DriftVerdict worse(DriftVerdict a, DriftVerdict b) { return a > b ? a : b; }

std::string format(const char* fmt, double a, double b = 0.0, double c = 0.0) {
  char buf[200];
  std::snprintf(buf, sizeof buf, fmt, a, b, c);
  return buf;
}

std::string join(const std::vector<std::string>& parts) {
  std::string out;
  for (const auto& p : parts) {
    if (!out.empty()) out += "; ";
    out += p;
  }
  return out;
}

// "offset moved 1.23 uT (D² 4.5 < 19.2, within the repeatability) since the previous calibration".
std::string describe_change(const DriftChange& c, const std::string& unit, const char* against) {
  const bool offset_rules = c.mahalanobis_squared >= c.radii_mahalanobis_squared;
  std::string text;
  if (offset_rules) {
    text = format("offset moved %.3g ", c.offset_delta_norm) + unit +
           format(" (Mahalanobis %.2f, D\xC2\xB2 %.1f", c.mahalanobis, c.mahalanobis_squared);
  } else {
    double largest = 0.0;
    for (double v : c.radii_delta) largest = std::max(largest, std::abs(v));
    text = format("radii changed by up to %.3g ", largest) + unit +
           format(" (D\xC2\xB2 %.1f", c.radii_mahalanobis_squared);
  }
  if (c.verdict == DriftVerdict::recalibrate)
    text += format(" \xE2\x89\xA5 %.1f, beyond the repeatability)", c.bound);
  else
    text += format(" < %.1f, within the repeatability)", c.bound);
  return text + " " + against;
}

// Fills age / temperature fields and stale flags; `info` gets notes on checks that could not run.
void check_staleness(const DriftPoint& newest, const ThermalModel* model, const DriftOptions& o,
                     DriftReport& r, std::vector<std::string>& info) {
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
      const bool compensable =
          model && model->identified &&
          thermal_range(*model, *o.client_temperature_c) != ThermalRange::outside &&
          thermal_range(*model, *newest.temperature_c) != ThermalRange::outside;
      if (compensable) {
        info.push_back(format("client at %.1f \xC2\xB0"
                              "C: the thermal model (%.1f\xE2\x80\x93",
                              *o.client_temperature_c, model->range_c[0]) +
                       format("%.1f \xC2\xB0"
                              "C) compensates the offset to it",
                              model->range_c[1]));
      } else if (std::abs(*r.temperature_delta_c) > o.max_temperature_delta_c) {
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

// Rule 1: compensates the offsets to the model's reference temperature when the model is
// identified with order ≥ 1 and the newest has a temperature; points without one are dropped.
// The newest's covariance grows by the model's uncertainty at its temperature (the model comes
// from the history and is extrapolated to it). Returns the points to analyse.
std::vector<DriftPoint> apply_thermal(std::vector<DriftPoint> pts, const ThermalModel& model,
                                      DriftReport& r, std::vector<std::string>& notes) {
  if (!model.identified || model.order < 1 || !comparable_units(model.unit, pts.back().unit))
    return pts;
  const DriftPoint& newest = pts.back();
  if (!newest.temperature_c || !finite(*newest.temperature_c)) {
    notes.push_back("offsets compared as measured: the newest calibration has no temperature");
    return pts;
  }
  const double k = model.unit == newest.unit || newest.unit == Unit::counts
                       ? 1.0
                       : *microtesla_per_unit(model.unit) / *microtesla_per_unit(newest.unit);
  std::vector<DriftPoint> out;
  for (std::size_t n = 0; n < pts.size(); ++n) {
    DriftPoint p = pts[n];
    if (!p.temperature_c || !finite(*p.temperature_c)) {
      ++r.left_out_temperature;
      continue;
    }
    const Vec3 change = thermal_change_from_reference(model, *p.temperature_c);
    for (int i = 0; i < 3; ++i) p.offset[i] -= k * change[i];
    if (n + 1 == pts.size()) {
      const Vec3 sd = thermal_change_std(model, *p.temperature_c, model.reference_c);
      p.offset_cov = offset_covariance(p);
      for (int i = 0; i < 3; ++i) {
        p.offset_cov[i][i] += square(k * sd[i]);
        p.offset_std[i] = std::sqrt(p.offset_cov[i][i]);
      }
    }
    out.push_back(p);
  }
  r.thermally_compensated = true;
  notes.push_back(format("offsets compared at %.1f \xC2\xB0"
                         "C through the thermal model",
                         model.reference_c) +
                  " (" +
                  std::string(model.order == 1   ? "linear"
                              : model.order == 2 ? "quadratic"
                                                 : "cubic") +
                  ")");
  if (r.left_out_temperature)
    notes.push_back(
        format("%.0f calibrations without a temperature left out", double(r.left_out_temperature)));
  return out;
}

// Rule 1's model: fitted on the history (so that a step in the newest cannot bend the model
// towards itself), unless the newest's temperature lies beyond the history model's range and
// margin — then on every point, noted.
ThermalModel history_thermal_model(const std::vector<DriftPoint>& pts,
                                   std::vector<std::string>& notes) {
  if (pts.size() < 2) return fit_thermal(pts);
  ThermalModel history = fit_thermal(std::span(pts).first(pts.size() - 1));
  const std::optional<double>& t = pts.back().temperature_c;
  if (!history.identified || !t || thermal_range(history, *t) != ThermalRange::outside)
    return history;
  notes.push_back(format("the newest calibration's %.1f \xC2\xB0"
                         "C lies beyond the history's ",
                         *t) +
                  format("%.1f\xE2\x80\x93%.1f \xC2\xB0"
                         "C: thermal model fitted with it",
                         history.range_c[0], history.range_c[1]));
  return fit_thermal(pts);
}

// Rule 2c for one family, blended with the prior.
ScatterEstimate estimate_scatter(const Components& c, std::span<const DriftPoint> pts,
                                 const std::vector<Range>& segments, double prior_tau,
                                 const DriftOptions& o, double lost) {
  const auto [tau2, dof] = pooled_tau2(c, pts, segments, lost);
  return blend_scatter(prior_tau, o.prior_scatter_dof, tau2, dof);
}

// √(τ² + mean formal variance) per component: the 1σ a repeat calibration scatters by.
Vec3 total_std(const Components& c, double tau) {
  Vec3 out{};
  const double n = static_cast<double>(c.variance.size());
  for (int i = 0; i < c.dims; ++i) {
    double mean_var = 0.0;
    for (const Vec3& v : c.variance) mean_var += v[i] / n;
    out[i] = std::sqrt(tau * tau + mean_var);
  }
  return out;
}

std::string verdict_sentence(DriftVerdict v, const DriftReport& r, const std::string& unit) {
  const std::string tau = format("%.3g ", r.offset_scatter.tau) + unit;
  switch (v) {
    case DriftVerdict::stable:
      return "stable: within the device's repeatability (offset 1\xCF\x83 " + tau +
             " per axis between sessions); takes recorded with any of these calibrations are "
             "consistent; keep using the newest";
    case DriftVerdict::drifting:
      return "drifting: the calibrations trend across sessions beyond the repeatability (" + tau +
             " per axis); each was right when made, but takes recorded long after one carry an "
             "error growing with the time since it: calibrate closer to each take";
    case DriftVerdict::recalibrate: break;
  }
  return "recalibrate: the newest calibration stepped beyond the repeatability (" + tau +
         " per axis) from the ones before it: the sensor changed (a magnet, a re-mount, a battery "
         "swap) since the previous calibration; takes recorded since then may need the newest "
         "calibration; calibrate again to confirm it";
}

}  // namespace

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

double drift_bound(double false_alarm, double dof) {
  if (!(false_alarm > 0.0 && false_alarm < 1.0) || !(dof > 0.0)) return INFINITY;
  return 3.0 * detail::f_quantile(1.0 - false_alarm, 3.0, dof);
}

DriftChange compare_calibrations(const DriftPoint& from, const DriftPoint& to,
                                 const DriftOptions& o, double offset_tau, double radii_tau,
                                 double bound_dof) {
  const double tb = finite_or_zero(offset_tau), tr = finite_or_zero(radii_tau);
  return compare(reference_of_point(from, tb, tr), to, tb, tr, o.std_floor_fraction,
                 drift_bound(o.recalibrate_false_alarm, bound_dof));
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
      r.offset_rmse[i] += square(p.offset[i] - r.offset_mean[i]);
      r.radii_rmse[i] += square(p.radii[i] - r.radii_mean[i]);
    }
    r.field_rmse += square(p.field_strength - r.field_mean);
  }
  for (int i = 0; i < 3; ++i) {
    r.offset_rmse[i] = std::sqrt(r.offset_rmse[i] / n);
    r.radii_rmse[i] = std::sqrt(r.radii_rmse[i] / n);
  }
  r.field_rmse = std::sqrt(r.field_rmse / n);
  return r;
}

namespace {

// The analysed series (after rules 0 and 1) with its components and floor.
struct Series {
  std::vector<DriftPoint> pts;
  Components offsets, radii, fields;
  double prior_tau = 0.0;
  double floor2 = 0.0;
  Range history() const { return {0, pts.size() - 1}; }
};

Series make_series(std::vector<DriftPoint> pts, const DriftOptions& o) {
  Series s;
  const double scale = series_field_scale(pts);
  s.prior_tau = finite_or_zero(o.prior_scatter_fraction) * scale;
  s.floor2 = square(std_floor(scale, o.std_floor_fraction));
  s.offsets = components(pts, Family::offset);
  s.radii = components(pts, Family::radii);
  s.fields = components(pts, Family::field);
  s.pts = std::move(pts);
  return s;
}

// Rule 2a–b: the history's segments, cut where a calibration steps from the one before under the
// robust first estimate of τ. Returns the segments, oldest first (the last is the newest's).
std::vector<Range> segment_history(const Series& s, const DriftOptions& o) {
  const Range history = s.history();
  const auto [b2, bdof] = robust_tau2(s.offsets, history);
  const auto [r2, rdof] = robust_tau2(s.radii, history);
  const ScatterEstimate b = blend_scatter(s.prior_tau, o.prior_scatter_dof, b2, bdof);
  const ScatterEstimate r = blend_scatter(s.prior_tau, o.prior_scatter_dof, r2, rdof);
  const double bound = drift_bound(kSegmentFalseAlarm, std::min(b.dof, r.dof));
  std::vector<Range> segments;
  std::size_t start = 0;
  for (std::size_t k = 1; k < history.end; ++k) {
    const DriftChange c = compare(reference_of_point(s.pts[k - 1], b.tau, r.tau), s.pts[k], b.tau,
                                  r.tau, o.std_floor_fraction, bound);
    if (c.verdict == DriftVerdict::recalibrate) {
      segments.push_back({start, k});
      start = k;
    }
  }
  segments.push_back({start, history.end});
  return segments;
}

// The repeatability shown: the observed spread and the modelled total 1σ.
Repeatability shown_repeatability(const Series& s, const DriftReport& r) {
  Repeatability rep = repeatability(s.pts);
  rep.offset_total_std = total_std(s.offsets, r.offset_scatter.tau);
  rep.radii_total_std = total_std(s.radii, r.radii_scatter.tau);
  rep.field_total_std = total_std(s.fields, r.field_scatter.tau)[0];
  return rep;
}

// Rule 3 and the pairwise comparisons of rule 5; appends the step's sentence to `reasons`.
void step_test(const Series& s, std::size_t start, double bound, const DriftOptions& o,
               DriftReport& r, std::vector<std::string>& reasons) {
  const double tb = r.offset_scatter.tau, tr = r.radii_scatter.tau;
  const DriftPoint& newest = s.pts.back();
  const Range ref_range{start, s.history().end};
  DriftStep step;
  step.reference_count = ref_range.size();
  step.reference_from_batch_id = s.pts[ref_range.begin].batch_id;
  const Reference ref = reference_for_step(s.pts, ref_range, s.offsets, s.radii, tb, tr, s.floor2,
                                           bound, step.against_trend);
  step.change = compare(ref, newest, tb, tr, o.std_floor_fraction, bound);
  r.step = step;
  r.latest_change = compare(reference_of_point(s.pts[s.pts.size() - 2], tb, tr), newest, tb, tr,
                            o.std_floor_fraction, bound);
  if (s.pts.size() >= 3)
    r.baseline_change = compare(reference_of_point(s.pts.front(), tb, tr), newest, tb, tr,
                                o.std_floor_fraction, bound);
  std::string against = "against the calibration before it";
  if (step.reference_count > 1) {
    against = format(step.against_trend ? "against the trend of the %.0f calibrations before it"
                                        : "against the mean of the %.0f calibrations before it",
                     double(step.reference_count));
    if (start > 0)
      against += format(" since the step at batch %.0f", double(s.pts[start].batch_id));
  }
  reasons.push_back(describe_change(step.change, std::string(to_string(r.unit)), against.c_str()));
}

// Rule 4 over [start, end); appends its sentence to `reasons`. Unset when no line can be fitted.
std::optional<DriftTrend> trend_test(const Series& s, Range range, double bound,
                                     const DriftReport& r, std::vector<std::string>& reasons) {
  if (range.size() < kMinTrendPoints) return std::nullopt;
  const Slope sb = trend_of(s.pts, s.offsets, range, r.offset_scatter.tau, s.floor2);
  const Slope sr = trend_of(s.pts, s.radii, range, r.radii_scatter.tau, s.floor2);
  if (!sb.ok || !sr.ok) return std::nullopt;
  DriftTrend t;
  t.count = range.size();
  t.span_days = day_of(s.pts, range.end - 1, range.begin);
  t.offset_slope_per_day = sb.slope;
  t.offset_slope_std = sb.std;
  t.offset_chi2 = sb.chi2;
  t.radii_slope_per_day = sr.slope;
  t.radii_slope_std = sr.std;
  t.radii_chi2 = sr.chi2;
  t.bound = bound;
  t.detected = !(t.offset_chi2 < t.bound) || !(t.radii_chi2 < t.bound);
  const bool offset_rules = t.offset_chi2 >= t.radii_chi2;
  const Vec3& v = offset_rules ? t.offset_slope_per_day : t.radii_slope_per_day;
  reasons.push_back(
      format(offset_rules ? "offset trend %.3g " : "radii trend %.3g ",
             std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])) +
      std::string(to_string(r.unit)) +
      format("/day over %.0f calibrations and %.1f days", double(t.count), t.span_days) +
      format(" (D\xC2\xB2 %.1f ", offset_rules ? t.offset_chi2 : t.radii_chi2) +
      (t.detected ? "\xE2\x89\xA5 " : "< ") + format("%.1f)", t.bound));
  return t;
}

// ---- Rule 7: the alignment series ----------------------------------------------------------

bool aligned(const DriftPoint& p) { return p.alignment && p.alignment->identified; }

// The misalignment rotation vector (3 angles) or the dip (1) of aligned points, degrees.
Components alignment_components(std::span<const DriftPoint> pts, bool misalignment) {
  Components c;
  c.dims = misalignment ? 3 : 1;
  for (const DriftPoint& p : pts) {
    const AlignmentSummary& a = *p.alignment;
    Vec3 y{}, v{};
    if (misalignment) {
      for (int i = 0; i < 3; ++i) {
        y[i] = a.misalignment_angles_deg[i];
        v[i] = square(finite_or_zero(a.misalignment_angles_std_deg[i]));
      }
    } else {
      y[0] = a.dip_deg;
      v[0] = square(finite_or_zero(a.dip_std_deg));
    }
    c.value.push_back(y);
    c.variance.push_back(v);
  }
  return c;
}

// Weighted mean (weights 1/(τ² + v)) of a range per component, with its variance 1/Σw.
struct WeightedMean {
  Vec3 value{};
  Vec3 variance{};
};

WeightedMean weighted_mean(const Components& c, Range r, double tau, double floor2) {
  WeightedMean m;
  for (int i = 0; i < c.dims; ++i) {
    double sw = 0.0, swy = 0.0;
    for (std::size_t k = r.begin; k < r.end; ++k) {
      const double w = 1.0 / std::max(tau * tau + c.variance[k][i], floor2);
      sw += w;
      swy += w * c.value[k][i];
    }
    m.value[i] = swy / sw;
    m.variance[i] = 1.0 / sw;
  }
  return m;
}

// D² of point k against a weighted mean: Σ d²/(v_k + τ² + Var(mean)), each term's variance
// floored.
double d2_against(const Components& c, std::size_t k, const WeightedMean& m, double tau,
                  double floor2) {
  double d2 = 0.0;
  for (int i = 0; i < c.dims; ++i)
    d2 += square(c.value[k][i] - m.value[i]) /
          std::max(c.variance[k][i] + tau * tau + m.variance[i], floor2);
  return d2;
}

// k·F⁻¹(1 − false_alarm; k, dof) for a D² of k components; +∞ without a scale.
double components_bound(double false_alarm, int k, double dof) {
  if (!(false_alarm > 0.0 && false_alarm < 1.0) || !(dof > 0.0)) return INFINITY;
  return k * detail::f_quantile(1.0 - false_alarm, k, dof);
}

// |v| of a quantity's components (the misalignment angle of a rotation vector; |dip − ref| …).
double magnitude(const Vec3& v, int dims) {
  double sum = 0.0;
  for (int i = 0; i < dims; ++i) sum += v[i] * v[i];
  return std::sqrt(sum);
}

// Rule 7b for one quantity over aligned points of one axis map, oldest first.
AlignmentQuantityDrift quantity_drift(std::span<const DriftPoint> pts, const Components& c,
                                      double prior_tau, const DriftOptions& o) {
  AlignmentQuantityDrift q;
  const std::size_t n = pts.size();
  const double floor2 = square(kAlignmentStdFloorDeg);
  const std::size_t newest = n - 1;
  const auto value_of = [&](const Vec3& v) { return c.dims == 3 ? magnitude(v, 3) : v[0]; };
  q.newest_deg = value_of(c.value[newest]);
  q.scatter = blend_scatter(prior_tau, o.prior_scatter_dof, 0.0, 0.0);
  q.count = 1;
  if (n < 2) return q;
  // 2a–b: the robust first τ, and the history cut where a calibration steps from the one before.
  const Range history{0, newest};
  const auto [first_tau2, first_dof] = robust_tau2(c, history);
  const ScatterEstimate first =
      blend_scatter(prior_tau, o.prior_scatter_dof, first_tau2, first_dof);
  const double segment_bound = components_bound(kSegmentFalseAlarm, c.dims, first.dof);
  std::vector<Range> segments;
  std::size_t start = 0;
  for (std::size_t k = 1; k < history.end; ++k) {
    const WeightedMean before = weighted_mean(c, {k - 1, k}, first.tau, floor2);
    if (!(d2_against(c, k, before, first.tau, floor2) < segment_bound)) {
      segments.push_back({start, k});
      start = k;
    }
  }
  segments.push_back({start, history.end});
  // 2c: the pooled within-segment scatter, blended with the prior.
  const auto [tau2, dof] = pooled_tau2(c, pts, segments, 0.0);
  q.scatter = blend_scatter(prior_tau, o.prior_scatter_dof, tau2, dof);
  const double tau = q.scatter.tau;
  // 3: the newest against its segment's weighted mean.
  const WeightedMean reference = weighted_mean(c, {start, newest}, tau, floor2);
  q.count = n - start;
  q.reference_deg = value_of(reference.value);
  Vec3 delta{};
  for (int i = 0; i < c.dims; ++i) delta[i] = c.value[newest][i] - reference.value[i];
  q.change_deg = magnitude(delta, c.dims);
  q.mahalanobis_squared = d2_against(c, newest, reference, tau, floor2);
  q.step_bound = components_bound(o.alignment_step_false_alarm, c.dims, q.scatter.dof);
  q.step = !(q.mahalanobis_squared < q.step_bound);
  // 4: the trend over the segment (without the newest when it is a step).
  const Range trend_range{start, q.step ? newest : n};
  if (trend_range.size() >= kMinTrendPoints) {
    const Slope slope = trend_of(pts, c, trend_range, tau, floor2);
    if (slope.ok) {
      q.slope_deg_per_day = magnitude(slope.slope, c.dims);
      q.trend_chi2 = slope.chi2;
      q.trend_bound = components_bound(o.alignment_trend_false_alarm, c.dims, q.scatter.dof);
      q.trend = !(q.trend_chi2 < q.trend_bound);
    }
  }
  return q;
}

// Rule 7 over the unit series, oldest first. Unset when the newest has no identified alignment.
std::optional<AlignmentDrift> alignment_drift(std::span<const DriftPoint> pts,
                                              const DriftOptions& o) {
  if (pts.empty() || !aligned(pts.back())) return std::nullopt;
  std::vector<DriftPoint> with;
  for (const DriftPoint& p : pts)
    if (aligned(p)) with.push_back(p);
  AlignmentDrift a;
  a.axis_map = with.back().alignment->axis_map;
  if (with.size() >= 2) {
    a.previous_axis_map = with[with.size() - 2].alignment->axis_map;
    a.axis_map_changed = *a.previous_axis_map != a.axis_map;
  }
  // 7a: the newest's run of one axis map.
  std::size_t first = with.size() - 1;
  while (first > 0 && with[first - 1].alignment->axis_map == a.axis_map) --first;
  const std::span<const DriftPoint> run = std::span<const DriftPoint>(with).subspan(first);
  a.count = run.size();
  a.misalignment =
      quantity_drift(run, alignment_components(run, true), o.prior_misalignment_scatter_deg, o);
  a.dip = quantity_drift(run, alignment_components(run, false), o.prior_dip_scatter_deg, o);
  // 7c.
  a.remounted = a.axis_map_changed || a.misalignment.step;
  a.environment_changed = a.dip.step;
  a.drifting = a.misalignment.trend || a.dip.trend;
  a.verdict = a.remounted || a.environment_changed ? DriftVerdict::recalibrate
              : a.drifting                         ? DriftVerdict::drifting
                                                   : DriftVerdict::stable;
  return a;
}

// "misalignment 2.41° against 0.38° (change 2.05°, D² 52.1 ≥ 21.3)".
std::string describe_quantity(const char* name, const AlignmentQuantityDrift& q) {
  std::string text = std::string(name) + format(" %.2f\xC2\xB0", q.newest_deg);
  if (q.count < 2) return text + " (no earlier calibration of this mounting to compare with)";
  text +=
      format(" against %.2f\xC2\xB0 of the %.0f before it", q.reference_deg, double(q.count - 1));
  text += format(" (change %.2f\xC2\xB0, D\xC2\xB2 %.1f ", q.change_deg, q.mahalanobis_squared);
  text += (q.step ? "\xE2\x89\xA5 " : "< ") +
          format("%.1f; 1\xCF\x83 between sessions %.2f\xC2\xB0)", q.step_bound, q.scatter.tau);
  if (q.trend && q.slope_deg_per_day)
    text += format(", trend %.3g\xC2\xB0/day (D\xC2\xB2 %.1f \xE2\x89\xA5 %.1f)",
                   *q.slope_deg_per_day, q.trend_chi2, q.trend_bound);
  return text;
}

// The alignment's sentences for `reasons`: what was found first, then both quantities.
std::vector<std::string> alignment_reasons(const AlignmentDrift& a) {
  std::vector<std::string> out;
  if (a.axis_map_changed)
    out.push_back("remounted: the axis map changed from " + *a.previous_axis_map + " to " +
                  a.axis_map);
  out.push_back((a.misalignment.step ? "remounted: " : "alignment: ") +
                describe_quantity("misalignment", a.misalignment));
  out.push_back((a.dip.step ? "magnetic environment changed: " : "alignment: ") +
                describe_quantity("dip", a.dip));
  return out;
}

// The verdict's sentence when the alignment, not the magnetometer, decides it.
std::string alignment_sentence(const AlignmentDrift& a) {
  if (a.remounted)
    return "recalibrate: the sensor was re-mounted: its magnetometer sits differently relative to "
           "the accelerometer than in the calibrations before (beyond the repeatability); takes "
           "recorded since the previous calibration need the newest calibration's alignment; "
           "calibrate again to confirm it";
  if (a.environment_changed)
    return "recalibrate: the magnetic environment changed: the dip differs from the calibrations "
           "before beyond the repeatability (another room, steel nearby); the calibration "
           "describes the sensor where it was made: calibrate where the takes are recorded";
  return "drifting: the alignment (misalignment or dip) trends across sessions beyond its "
         "repeatability: a mount creeping or a field changing; calibrate closer to each take";
}

}  // namespace

DriftReport analyse_drift(std::span<const DriftPoint> input, const DriftOptions& o) {
  DriftReport r;
  if (input.empty()) {
    r.count = 0;
    r.verdict = DriftVerdict::recalibrate;
    r.reason = "no calibration";
    return r;
  }
  // 0. One unit.
  UnitSeries series = one_unit_series(input);
  r.unit = series.unit;
  r.left_out_units = series.left_out();
  const std::string unit(to_string(series.unit));
  std::vector<std::string> notes, info, reasons;
  if (r.left_out_units)
    notes.push_back(
        format("%.0f calibrations in another unit family left out (", double(r.left_out_units)) +
        (series.unit == Unit::counts ? "physical units are" : "counts are") +
        " not comparable with " + unit + ")");
  // 1. Temperature.
  if (o.thermal_model)
    r.thermal = *o.thermal_model;
  else if (o.thermal)
    r.thermal = history_thermal_model(series.points, notes);
  check_staleness(series.points.back(), r.thermal ? &*r.thermal : nullptr, o, r, info);
  // 7. Alignment, over the unit series (angles need no thermal compensation).
  r.alignment = alignment_drift(series.points, o);
  const Series s =
      make_series(r.thermal ? apply_thermal(std::move(series.points), *r.thermal, r, notes)
                            : std::move(series.points),
                  o);
  r.count = s.pts.size();
  // 2. Repeatability from the history (every point but the newest).
  const std::vector<Range> segments = segment_history(s, o);
  const std::size_t start = segments.back().begin;
  r.segment_start = start;
  const double thermal_lost = r.thermally_compensated ? static_cast<double>(r.thermal->order) : 0.0;
  r.offset_scatter = estimate_scatter(s.offsets, s.pts, segments, s.prior_tau, o, thermal_lost);
  r.radii_scatter = estimate_scatter(s.radii, s.pts, segments, s.prior_tau, o, 0.0);
  r.field_scatter = estimate_scatter(s.fields, s.pts, segments, s.prior_tau, o, 0.0);
  if (s.pts.size() >= 2) r.repeatability = shown_repeatability(s, r);
  const double dof = std::min(r.offset_scatter.dof, r.radii_scatter.dof);
  // 3. Step test (and the pairwise comparisons).
  DriftVerdict verdict = DriftVerdict::stable;
  if (s.pts.size() >= 2) {
    step_test(s, start, drift_bound(o.recalibrate_false_alarm, dof), o, r, reasons);
    verdict = r.step->change.verdict;
  } else {
    reasons.push_back("only one calibration: nothing to compare");
  }
  // 4. Trend over the newest's segment (without the newest when it is a step).
  const Range trend_range{start,
                          verdict == DriftVerdict::recalibrate ? s.history().end : s.pts.size()};
  r.trend = trend_test(s, trend_range, drift_bound(o.drifting_false_alarm, dof), r, reasons);
  if (r.trend && r.trend->detected) verdict = worse(verdict, DriftVerdict::drifting);
  const DriftVerdict magnetometer_verdict = verdict;
  if (r.alignment) {
    verdict = worse(verdict, r.alignment->verdict);
    const std::vector<std::string> more = alignment_reasons(*r.alignment);
    reasons.insert(reasons.end(), more.begin(), more.end());
  }
  // 6. Staleness overrides.
  if (r.stale) {
    verdict = DriftVerdict::recalibrate;
    for (const auto& note : r.stale_notes) reasons.push_back("stale: " + note);
  }
  reasons.insert(reasons.end(), notes.begin(), notes.end());
  reasons.insert(reasons.end(), info.begin(), info.end());
  r.verdict = verdict;
  const bool step = r.step && r.step->change.verdict == DriftVerdict::recalibrate;
  const bool alignment_decides = !r.stale && r.alignment && verdict > magnetometer_verdict;
  const std::string sentence =
      r.stale && !step
          ? std::string("recalibrate: the calibration is stale; redo it before the next take")
      : alignment_decides ? alignment_sentence(*r.alignment)
                          : verdict_sentence(verdict, r, unit);
  r.reason = sentence + "; " + join(reasons);
  return r;
}

}  // namespace magcal
