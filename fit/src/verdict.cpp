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
                 kMaxFieldMicrotesla));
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
