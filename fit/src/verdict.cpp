// verdict.cpp — step 9 of fit() (see fit.cpp's essay): every acceptance check with its named
// threshold (acceptance.hpp). Reasons are collected, not short-circuited, so a client learns
// everything wrong at once; each reason comes with a note in plain words.
#include <algorithm>

#include "acceptance.hpp"
#include "engine.hpp"

namespace magcal::detail {
namespace {

void add(Calibration& cal, Reason r, std::string note) {
  if (std::find(cal.reasons.begin(), cal.reasons.end(), r) == cal.reasons.end())
    cal.reasons.push_back(r);
  cal.notes.push_back(std::move(note));
}

bool plausible_microtesla(double f_ut) {
  return f_ut >= kMinFieldMicrotesla && f_ut <= kMaxFieldMicrotesla;
}

// Raw-count resolutions of common low-cost magnetometers (µT per LSB, from their datasheets at
// the default or most used range): the usual reason for an implausible F is raw counts sent as
// µT. Several chips share a resolution; each entry names them.
struct CountScale {
  double microtesla_per_count;
  const char* chips;
};
constexpr CountScale kCountScales[] = {
    {0.6, "AK8963 14-bit"},                      // AK8963 datasheet: 0.6 µT/LSB (14-bit output)
    {0.3, "AK8975, BMM150"},                     // AK8975: 0.3 µT/LSB; BMM150: 0.3 µT resolution
    {0.15, "AK8963 16-bit, AK09916, AK09911"},   // 0.15 µT/LSB (MPU-9250, ICM-20948)
    {0.0917, "HMC5883L at gain 1090 LSB/G"},     // 1 G = 100 µT; 100/1090
    {0.0333, "QMC5883L at 8 G (3000 LSB/G)"},    // 100/3000
    {0.0146, "LIS3MDL at ±4 G (6842 LSB/G)"},    // 100/6842
    {0.00833, "QMC5883L at 2 G (12000 LSB/G)"},  // 100/12000
};

// Which other reading of the numbers would make a fitted field F (in the declared physical
// unit `declared`) plausible for Earth: the physical units, then raw counts of the chips in
// kCountScales. Returns "" when none would (the field really is implausible, e.g. a magnet).
std::string unit_hint(double field, Unit declared) {
  std::string physical;
  for (Unit u : {Unit::microtesla, Unit::nanotesla, Unit::milligauss, Unit::gauss}) {
    const std::optional<double> ut = microtesla_per_unit(u);
    if (u == declared || !ut || !plausible_microtesla(field * *ut)) continue;
    if (!physical.empty()) physical += " or ";
    physical += std::string(to_string(u)) + " (F = " + format("%.1f", field * *ut) + " µT)";
  }
  std::string counts;
  for (const CountScale& s : kCountScales) {
    if (!plausible_microtesla(field * s.microtesla_per_count)) continue;
    if (!counts.empty()) counts += "; ";
    counts += format("~%.3g µT", s.microtesla_per_count) + " (" + s.chips +
              ": F = " + format("%.0f", field * s.microtesla_per_count) + " µT)";
  }
  std::string hint;
  if (!physical.empty()) hint += "; plausible if the unit were " + physical;
  if (!counts.empty())
    hint += std::string(physical.empty() ? "; plausible" : ", or") +
            " if these were raw counts of " + counts + " — then send the unit counts";
  return hint;
}

}  // namespace

void judge(Calibration& cal, const Prepared& prep, const ModelFit& f, const Choice& choice,
           const FitRequest& req) {
  if (cal.samples < kMinAcceptSamples)
    add(cal, Reason::too_few_samples,
        format("%.0f samples; acceptance needs at least %.0f", double(cal.samples),
               double(kMinAcceptSamples)));
  if (cal.coverage.fraction < kMinCoverageFraction)
    add(cal, Reason::insufficient_coverage,
        format("%.0f %% of the sphere of directions covered; at least %.0f %% needed",
               100 * cal.coverage.fraction, 100 * kMinCoverageFraction));
  if (choice.inadequate) add(cal, Reason::insufficient_coverage, choice.inadequacy);
  const double thickness = prep.spread[0] / prep.spread[2];
  if (thickness < kMinThicknessRatio)
    add(cal, Reason::degenerate_geometry,
        format("samples nearly planar: thickness %.3f of their extent (minimum %.2f)", thickness,
               kMinThicknessRatio));
  if (!f.valid || f.singular)
    add(cal, Reason::degenerate_geometry, "the samples do not determine the model's parameters");
  if (!f.converged) add(cal, Reason::degenerate_geometry, "the geometric fit did not converge");
  if (!f.valid) return;
  if (cal.rmse_pct > kMaxRmsePct)
    add(cal, Reason::residual_too_high,
        format("rms residual %.2f %% of F exceeds %.1f %%", cal.rmse_pct, kMaxRmsePct));
  const auto ut = microtesla_per_unit(req.unit);
  if (req.options.reference_field) {
    const double ratio = f.field / *req.options.reference_field;
    if (ratio > kMaxFieldRatio || ratio < 1.0 / kMaxFieldRatio)
      add(cal, Reason::implausible_field,
          format("F = %.4g is %.2f× the reference field (allowed ratio within ×/÷ %.1f)", f.field,
                 ratio, kMaxFieldRatio));
  } else if (ut) {
    const double f_ut = f.field * *ut;
    if (f_ut < kMinFieldMicrotesla || f_ut > kMaxFieldMicrotesla)
      add(cal, Reason::implausible_field,
          format("F = %.1f µT is outside Earth's %.0f–%.0f µT", f_ut, kMinFieldMicrotesla,
                 kMaxFieldMicrotesla) +
              unit_hint(f.field, req.unit));
  }
  if (f.axis_ratio > kMaxAxisRatio)
    add(cal, Reason::implausible_soft_iron,
        format("largest/smallest radius %.2f exceeds %.2f", f.axis_ratio, kMaxAxisRatio));
  const double so = f.offset_std.maxCoeff() / f.field, sr = f.radii_std.maxCoeff() / f.field;
  if (so > kMaxOffsetStdFraction || sr > kMaxRadiusStdFraction)
    add(cal, Reason::uncertainty_too_high,
        format("1σ offset %.2f %%, radii %.2f %% of F (limit %.2f %%)", 100 * so, 100 * sr,
               100 * kMaxOffsetStdFraction));
}

}  // namespace magcal::detail
