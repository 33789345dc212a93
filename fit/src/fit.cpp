// fit.cpp — the calibration engine's entry point, fit(), and apply().
//
// How a calibration is computed (in the spirit of ArduPilot's CompassCalibrator header)
// ==================================================================================
// 1. Validate and normalise. One pass checks every coordinate is finite (else FitError
//    non_finite with the index) and accumulates the mean c and the centred scatter of the samples.
//    s = rms distance from c. All numerics run on y = (x − c)/s, so counts with offsets of
//    thousands, nT, mG, µT and G give the same normalised problem; results are mapped back
//    exactly (b = c + s·b_y, F = s·F_y, A unchanged), which is what makes the fit unit-invariant.
//    All samples identical, or collinear (second scatter eigenvalue ≈ 0) → FitError
//    degenerate_samples: no ellipsoid passes through them.
// 2. Subsample. The iterative work (algebraic start, robust stages, model choice) runs on a
//    deterministic, time-stratified subsample of at most kSubsampleSize samples (sample
//    ⌊k·N/n⌋ for k = 0..n−1: it keeps the trajectory's shape and any disturbed stretch in
//    proportion). Everything reported (parameters, outliers, covariance, residual) is then
//    computed on ALL N samples by full-data Gauss–Newton polish passes (step 5).
// 3. Algebraic start: a linear least-squares quadric (sphere for `offset`; axis-aligned or
//    general ellipsoid otherwise; algebraic.hpp). If it is not an ellipsoid the sphere is the
//    start. Simpler models start from the richest model's solution when that one is identified.
// 4. Geometric refinement (ellipsoid_model.hpp, lm.hpp) on r = |A(y − b)| − F_y with real
//    convergence tests (relative step, cost decrease, gradient, or a step below a fraction of
//    the parameters' own 1σ; iteration caps are safety nets). Robust mode (robust.hpp) minimises
//    Σρ(r/σ̂): Huber (k = 1.345, on every other subsample point) to get out of the outliers'
//    pull, then Tukey's biweight (c = 4.685), which gives weight 0 to gross outliers; σ̂ is
//    1.4826·median|r| (MAD), re-estimated at every accepted step. Simpler models reuse the
//    richest model's Tukey weights for one weighted LM.
// 5. Polish (polish_on): Gauss–Newton passes with hard rejection of samples whose
//    |r| > kTukeyC·σ̂ (exactly the samples Tukey's loss gives zero weight), on the subsample for
//    model choice and on all N samples for every fit compared once the richest model is
//    identified (and for the reported one). The first pass sums JᵀJ; later passes keep it and
//    sum only JᵀWr (the start is within ~1σ of the subsample, over which JᵀJ changes by ~10⁻³).
//    Converged when a step is below kPolishSigmaFraction of 1σ (Mahalanobis length; a subsample
//    polish stops once its BIC is right to kChoiceBicTolerance); that last step is applied and
//    the pass's RSS holds at the solution. Covariance C = σ̂²(JᵀJ)⁻¹ with σ̂² = RSS/(n_used − p);
//    the last pass lists the rejected samples.
// 6. Derived quantities and their 1σ by first-order propagation of C:
//      det A = 1 fixes the scale ambiguity of (A, F) (as MATLAB magcal does): A = M/det(M)^{1/3},
//      F = s·det(M)^{−1/3} (the geometric mean of the radii); radii r_k = s/μ_k(M) = F/λ_k(A),
//      axes the eigenvectors, radii descending; dμ_k = v_kᵀ dM v_k, dF = −(F/3) tr(M⁻¹ dM).
// 7. Model choice (`auto`, and a fallback for explicit requests the data cannot support):
//    a model is *identified* when its fit is an ellipsoid with a non-singular JᵀJ, plausible axis
//    ratio, and 1σ of offset and radii below kMaxOffsetStdFraction / kMaxRadiusStdFraction of F.
//    Among identified models a richer one replaces a simpler one only when BIC drops by more
//    than kBicMargin. When the full model is identified, a simpler model whose BIC the full fit's
//    Wald statistic already puts more than kWaldSkipMargin behind is not fitted (real soft iron);
//    an explicit request the samples identify fits no simpler model at all. If a richer,
//    unidentified model still fits much better (BIC and an rms misfit above kMaxMisfitFraction
//    of F), the chosen model is biased by soft iron the trajectory cannot
//    pin down: refused as insufficient_coverage rather than accepted wrong.
// 8. Coverage on the calibrated directions of the samples used (100 equal-area cells, see
//    coverage.cpp) and the eigenvalues of their scatter.
// 9. Verdict: every acceptance check with its named threshold; reasons are collected, not
//    short-circuited, so a client learns everything wrong at once.
//
// Where each step lives: prepare.cpp (1–2), polish.cpp (3–6, one model), model_choice.cpp (7),
// coverage.cpp (8), verdict.cpp (9) with its thresholds in acceptance.hpp; engine.hpp declares
// what the steps hand each other. The numeric kernels: ellipsoid_model.hpp (parametrisation,
// residual, normal equations), lm.hpp (Levenberg–Marquardt, minimum-norm Gauss–Newton),
// algebraic.hpp (linear quadric start), robust.hpp (Huber → Tukey M-estimation).
#include <algorithm>
#include <string>

#include "engine.hpp"
#include "magcal/fit.hpp"
#include "robust.hpp"

namespace magcal {
namespace {

using namespace detail;

Calibration assemble(const Prepared& prep, Choice& choice, const FitRequest& req) {
  const ModelFit& f = choice.fit;
  Calibration cal;
  cal.model = f.model;
  cal.requested_model = req.model;
  cal.model_reason = choice.reason;
  cal.unit = req.unit;
  cal.offset = to_vec3(f.offset);
  cal.soft_iron = to_mat3(f.soft);
  cal.field_strength = f.field;
  cal.radii = to_vec3(f.radii);
  cal.axes = to_mat3(f.axes);
  cal.rmse = f.rmse;
  cal.rmse_pct = f.field > 0 ? 100.0 * f.rmse / f.field : 0.0;
  cal.uncertainty.offset_std = to_vec3(f.offset_std);
  cal.uncertainty.radii_std = to_vec3(f.radii_std);
  cal.uncertainty.field_std = f.field_std;
  cal.uncertainty.offset_cov = to_mat3(f.offset_cov);
  cal.coverage = compute_coverage(prep, f);
  cal.samples = prep.raw.size();
  cal.samples_used = f.used;
  cal.outliers = f.outliers;
  cal.iterations = f.iterations;
  cal.converged = f.converged;
  cal.notes = choice.notes;
  if (!cal.outliers.empty())
    cal.notes.push_back(
        std::to_string(cal.outliers.size()) +
        format(" samples rejected as disturbed (|residual| > %.3f robust σ)", kTukeyC));
  judge(cal, prep, f, choice, req);
  cal.accepted = cal.reasons.empty();
  return cal;
}

}  // namespace

FitResult fit(const FitRequest& request) {
  if (auto err = validate_options(request)) return *err;
  auto prepared = prepare(request.samples);
  if (auto* err = std::get_if<FitError>(&prepared)) return *err;
  const Prepared& prep = std::get<Prepared>(prepared);
  Choice choice = choose(prep, request.model, request.options.robust);
  return assemble(prep, choice, request);
}

Vec3 apply(const Calibration& calibration, const Vec3& raw) {
  Vec3 out{};
  apply(calibration.soft_iron, calibration.offset, std::span<const Vec3>(&raw, 1),
        std::span<Vec3>(&out, 1));
  return out;
}

void apply(const Mat3& a, const Vec3& b, std::span<const Vec3> raw, std::span<Vec3> out) {
  const std::size_t n = std::min(raw.size(), out.size());
  for (std::size_t i = 0; i < n; ++i) {
    const double d0 = raw[i][0] - b[0], d1 = raw[i][1] - b[1], d2 = raw[i][2] - b[2];
    out[i] = {a[0][0] * d0 + a[0][1] * d1 + a[0][2] * d2,
              a[1][0] * d0 + a[1][1] * d1 + a[1][2] * d2,
              a[2][0] * d0 + a[2][1] * d1 + a[2][2] * d2};
  }
}

}  // namespace magcal
