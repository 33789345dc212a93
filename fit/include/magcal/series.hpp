// magcal/series.hpp — a device's accepted calibrations as one series: the points the drift and
// thermal analyses take, the rule that puts them in one unit, and the between-session scatter
// (repeatability) model both analyses share.
//
// Eigen-free, HTTP-free: plain std:: types, so api/ and cli/ translation units may include it.
//
// The model of a series
// ---------------------
// Each calibration i measures a quantity Y (one offset axis, one major radius, or F) as
//
//     Yᵢ = truth(tᵢ, Tᵢ) + uᵢ + eᵢ,   uᵢ ~ N(0, τ²),   eᵢ ~ N(0, vᵢ)
//
// where vᵢ is the fit's own formal variance (σ̂²(JᵀJ)⁻¹: white noise at the Cramér–Rao bound) and
// τ² the between-session scatter: what the fit does not know about — the trajectory, time-
// correlated noise, board currents, the sensor itself settling differently each session. τ² is
// what the reference study measured as repeatability; vᵢ is usually several times smaller. Every
// test of a change uses the total variance τ² + vᵢ. τ is one figure per quantity family (offset
// axes share one, radii share one, F has its own), in the series' unit.
//
// The prior for τ (a device with little history)
// ----------------------------------------------
// τ = kPriorScatterFraction × F, worth kPriorScatterDof degrees of freedom. Evidence, as
// fractions of F (so it holds for any unit, counts included):
//   - the reference study, MPU-9250 (AK8963): 0.33–0.55 µT RMSE of origin and radii at F ≈ 50 µT
//     → 0.66 % – 1.1 %;
//   - the same RM3100, same day, same trajectory (rm3100_mxl_test0/test1_axisrot), fitted with
//     magcal::fit: |Δb| = 0.732 µT at F = 49.8 µT; per axis τ = √((|Δb|² − Σ formal)/6) = 0.299 µT
//     → 0.60 % (radii: 0.11 %);
//   - the same HMC5883L in one session (hmc5883l_sunsided_set2_axisrot/fullsphere): |Δb| =
//     0.00424 G at F = 0.531 G → 0.33 % (radii: 0.28 %).
//   (The two QMC5883L logs are no evidence: one is refused, residual_too_high.)
// The four offset figures span a factor 3.3 in τ (11 in τ²). A scaled-inverse-χ² prior with ν₀
// degrees of freedom and scale τ₀² has its central 90 % interval of τ² spanning a factor
// χ²₀.₉₅,ν₀ / χ²₀.₀₅,ν₀: 13.3 at ν₀ = 4, 7.7 at ν₀ = 6. So ν₀ = 4, the largest whose 90 % interval
// still covers the evidence; τ₀ = 0.5 % puts that interval at 0.32 %–1.19 % of F (τ/τ₀ ∈
// [0.65, 2.37]). The radii use the same prior: the study gives one figure for origin and radii, and
// the real radii scatter less, so their prior errs towards fewer alarms until history teaches the
// estimate.
//
// How prior and history combine (conjugate blend)
// ----------------------------------------------
// A history estimate τ̂² with ν degrees of freedom and the prior combine as the posterior scale of
// the scaled-inverse-χ² family:   τ² = (ν₀·τ₀² + ν·τ̂²) / (ν₀ + ν),   with ν₀ + ν degrees of
// freedom. The prior is worth four squared deviations; ten calibrations of history (27 offset
// degrees of freedom) outweigh it sevenfold. Thresholds built on τ² are quantiles of F(3, ν₀ + ν)
// instead of χ²₃ (the predictive distribution of D²/3 when τ² itself is estimated), so a short
// history does not raise false alarms; at long histories they tend to the χ²₃ quantiles.
//
// The unit rule
// -------------
// Calibrations are compared in one unit: the newest calibration's. µT, nT, mG and G convert by
// exact factors (microtesla_per_unit); `counts` have no known scale and are compared only with
// `counts`. Calibrations of the other family (counts among physical units or the reverse) are left
// out and counted, never mixed in.
#pragma once

#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <vector>

#include "magcal/fit.hpp"

namespace magcal {

// One accepted calibration as the series analyses see it.
struct DriftPoint {
  int64_t time_us = 0;           // recorded_at, µs since epoch (UTC)
  int64_t batch_id = 0;          // for the caller's bookkeeping; not used in the math
  Unit unit = Unit::microtesla;  // the unit of every number below
  Vec3 offset{};
  Vec3 radii{};  // major radii, descending
  double field_strength = 0.0;
  double rmse = 0.0;
  std::optional<double> temperature_c;
  Vec3 offset_std{};
  Vec3 radii_std{};
  double field_std = 0.0;
  Mat3 offset_cov{};  // all zero = unknown: diag(offset_std²) is used
  // The calibration's accelerometer alignment (degrees: no unit conversion applies); unset for a
  // magnetometer-only calibration.
  std::optional<AlignmentSummary> alignment;
};

// Builds a DriftPoint from a fitted Calibration (offset, radii, F, rmse and its uncertainty, and
// its alignment summary when it has one).
DriftPoint drift_point(const Calibration& calibration, int64_t time_us,
                       std::optional<double> temperature_c = std::nullopt, int64_t batch_id = 0);

// Prior 1σ of the between-session scatter of one offset axis or radius, as a fraction of F
// (derivation in the header comment): 0.5 % of F, 0.25 µT at 50 µT.
inline constexpr double kPriorScatterFraction = 0.005;
// Degrees of freedom the prior is worth (its 90 % interval spans the evidence: header comment).
inline constexpr double kPriorScatterDof = 4.0;

// True when `a` and `b` can be compared: both physical units, or both counts.
bool comparable_units(Unit a, Unit b);

// `p` expressed in `to`. Takes a point whose unit is comparable with `to` (asserted); every
// length (offset, radii, F, rmse, their 1σ) scales by the exact factor, covariances by its square.
DriftPoint converted(const DriftPoint& p, Unit to);

struct UnitSeries {
  Unit unit = Unit::microtesla;             // the newest calibration's unit
  std::vector<DriftPoint> points;           // oldest first, all in `unit`
  std::vector<int64_t> left_out_batch_ids;  // calibrations of the other family, oldest first
  std::size_t left_out() const { return left_out_batch_ids.size(); }
};

// Applies the unit rule (header comment). Takes points oldest first; returns the comparable ones
// converted to the newest's unit. An empty input gives an empty series. Never fails.
UnitSeries one_unit_series(std::span<const DriftPoint> oldest_first);

// The between-session scatter τ of one quantity family, prior and history blended.
struct ScatterEstimate {
  double tau = 0.0;                     // blended 1σ per component, in the series' unit
  double prior_tau = 0.0;               // kPriorScatterFraction × F
  std::optional<double> history_tau;    // from the history alone; unset without degrees of freedom
  double history_dof = 0.0;             // degrees of freedom of history_tau
  double dof = kPriorScatterDof;        // prior + history: the dof of the thresholds
  double prior_dof = kPriorScatterDof;  // what the prior was worth
};

// The conjugate blend (header comment). Takes the prior's 1σ and dof and a history estimate of τ²
// (clamped at 0) with its dof (0: prior alone); returns the blend. Never fails; non-finite or
// negative inputs count as "no history".
ScatterEstimate blend_scatter(double prior_tau, double prior_dof, double history_tau_squared,
                              double history_dof);

// The scale F of a series for the prior: the median field strength of the points (robust to one
// odd calibration); falls back to the median largest radius when F is missing, 0 for none.
double series_field_scale(std::span<const DriftPoint> points);

}  // namespace magcal
