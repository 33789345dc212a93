// Unit tests of the drift analysis (magcal/drift.hpp, magcal/series.hpp): hand-computed
// statistics, the bounds, the prior blend, the unit rule, staleness and the reason text.
// Hand-computed cases are exact arithmetic on small numbers: their tolerances (1e-12, 1e-9 where a
// square root, a Cholesky solve or a time conversion is involved) bound rounding only; the table
// quantiles carry the table's last printed digit. The seeded statistical cases are in
// drift_rates_test.cpp and derive their bounds from the stated σ there.
#include "magcal/drift.hpp"

#include <cmath>
#include <limits>
#include <vector>

#include <gtest/gtest.h>

#include "drift_support.hpp"

namespace magcal {
namespace {

using testing::kDayUs;
using testing::point;

TEST(Drift, EmptyWindowSaysRecalibrate) {
  const DriftReport r = analyse_drift({}, {});
  EXPECT_EQ(r.verdict, DriftVerdict::recalibrate);
  EXPECT_EQ(r.reason, "no calibration");
  EXPECT_FALSE(r.latest_change);
}

TEST(Drift, SingleCalibrationIsStableWithNothingToCompare) {
  const std::vector<DriftPoint> pts{point({1, 2, 3}, 0.1)};
  const DriftReport r = analyse_drift(pts, {});
  EXPECT_EQ(r.verdict, DriftVerdict::stable);
  EXPECT_FALSE(r.latest_change);
  EXPECT_FALSE(r.step);
  EXPECT_FALSE(r.repeatability);
  EXPECT_NE(r.reason.find("only one calibration"), std::string::npos);
  // The prior still states what a repeat calibration would scatter by: 0.5 % of F = 0.25.
  EXPECT_DOUBLE_EQ(r.offset_scatter.tau, 0.25);
}

TEST(Drift, IdenticalCalibrationsAreStable) {
  const std::vector<DriftPoint> pts(5, point({10, -4, 2.5}, 0.1));
  const DriftReport r = analyse_drift(pts, {});
  EXPECT_EQ(r.verdict, DriftVerdict::stable);
  ASSERT_TRUE(r.latest_change);
  EXPECT_EQ(r.latest_change->mahalanobis_squared, 0.0);
  EXPECT_EQ(r.latest_change->radii_mahalanobis_squared, 0.0);
  ASSERT_TRUE(r.baseline_change);
  ASSERT_TRUE(r.step);
  EXPECT_EQ(r.step->reference_count, 4u);
  ASSERT_TRUE(r.repeatability);
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(r.repeatability->offset_rmse[i], 0.0);
    EXPECT_EQ(r.repeatability->radii_rmse[i], 0.0);
  }
  EXPECT_EQ(r.repeatability->field_rmse, 0.0);
  EXPECT_EQ(r.reason.rfind("stable: ", 0), 0u) << r.reason;
}

// Hand-computed: x offsets 1, 2, 3, 6 → mean 3, squared deviations 4+1+0+9 = 14, /n = 3.5.
// y offsets all 5 → 0. z offsets −1, 1, −1, 1 → mean 0, each deviation² 1 → RMSE 1.
// Radii r1 = 40, 42, 44, 46 → mean 43, deviations² 9+1+1+9 = 20 → sqrt(5). F likewise.
TEST(Drift, RepeatabilityIsPopulationRmseAroundTheMean) {
  std::vector<DriftPoint> pts;
  const double xs[] = {1, 2, 3, 6}, zs[] = {-1, 1, -1, 1}, rs[] = {40, 42, 44, 46};
  for (int k = 0; k < 4; ++k) {
    DriftPoint p = point({xs[k], 5.0, zs[k]}, 0.1);
    p.radii = {rs[k], 30.0, 20.0};
    p.field_strength = rs[k];
    pts.push_back(p);
  }
  const Repeatability rep = repeatability(pts);
  EXPECT_EQ(rep.count, 4u);
  EXPECT_NEAR(rep.offset_rmse[0], std::sqrt(3.5), 1e-12);
  EXPECT_NEAR(rep.offset_rmse[1], 0.0, 1e-12);
  EXPECT_NEAR(rep.offset_rmse[2], 1.0, 1e-12);
  EXPECT_NEAR(rep.radii_rmse[0], std::sqrt(5.0), 1e-12);
  EXPECT_NEAR(rep.radii_rmse[1], 0.0, 1e-12);
  EXPECT_NEAR(rep.field_rmse, std::sqrt(5.0), 1e-12);
  EXPECT_NEAR(rep.offset_mean[0], 3.0, 1e-12);
  EXPECT_NEAR(rep.radii_mean[0], 43.0, 1e-12);
}

// Hand-computed Mahalanobis with a correlated covariance. Each point has
// C = [[2,1,0],[1,2,0],[0,0,1]], so the sum is [[4,2,0],[2,4,0],[0,0,2]]; its xy block inverts to
// (1/12)[[4,−2],[−2,4]]. d = (1,1,1): dᵀS⁻¹d = (1/12)(4−2−2+4) + 1/2 = 1/3 + 1/2 = 5/6.
// F = 0 and radii = 0 so only the absolute floor (1e-9) applies: negligible at this precision.
TEST(Drift, MahalanobisUsesTheSumOfBothFullCovariances) {
  DriftPoint a{}, b{};
  a.offset_cov = b.offset_cov = Mat3{{{2, 1, 0}, {1, 2, 0}, {0, 0, 1}}};
  b.offset = {1, 1, 1};
  const DriftChange c = compare_calibrations(a, b);
  EXPECT_NEAR(c.mahalanobis_squared, 5.0 / 6.0, 1e-9);
  EXPECT_NEAR(c.mahalanobis, std::sqrt(5.0 / 6.0), 1e-9);
  EXPECT_NEAR(c.offset_delta_norm, std::sqrt(3.0), 1e-12);
  EXPECT_FALSE(c.covariance_floored);
  EXPECT_EQ(c.verdict, DriftVerdict::stable);
}

// The total variance: each session adds τ² per axis. Formal 1σ 0.1, τ = 0.3: per-axis variance
// of the difference 2·(0.01 + 0.09) = 0.2; d = (0.4, −0.2, 0) → D² = 0.2/0.2 = 1. Without τ it
// would be 0.2/0.02 = 10.
TEST(Drift, ComparisonsUseTheTotalVarianceOfBothSessions) {
  const DriftPoint a = point({0, 0, 0}, 0.1), b = point({0.4, -0.2, 0}, 0.1);
  EXPECT_NEAR(compare_calibrations(a, b, {}, 0.3, 0.3).mahalanobis_squared, 1.0, 1e-12);
  EXPECT_NEAR(compare_calibrations(a, b).mahalanobis_squared, 10.0, 1e-12);
}

// With zero covariances and τ only the floor s = 1e-3·F acts: F = 1000 → s = 1, S = I, D² = |d|².
// The bound at (practically) infinite degrees of freedom is the χ²₃ quantile at 1 − 0.25 %,
// 14.32: |d|² = 14 stays stable, 15 is a step.
TEST(Drift, FloorMakesZeroCovarianceUsable) {
  const auto change_for_dx = [](double dx) {
    const DriftPoint a = point({0, 0, 0}, 0.0, 1000.0), b = point({dx, 0, 0}, 0.0, 1000.0);
    const DriftChange c = compare_calibrations(a, b);
    EXPECT_TRUE(c.covariance_floored);
    EXPECT_NEAR(c.mahalanobis_squared, dx * dx, 1e-9);
    return c;
  };
  EXPECT_NEAR(change_for_dx(0.0).bound, 14.32, 0.01);
  EXPECT_EQ(change_for_dx(std::sqrt(14.0)).verdict, DriftVerdict::stable);
  EXPECT_EQ(change_for_dx(std::sqrt(15.0)).verdict, DriftVerdict::recalibrate);
}

// drift_bound is 3·F⁻¹(1 − α; 3, ν). Table values (Fisher's F, e.g. NIST/SEMATECH e-Handbook
// 1.3.6.7.3): F₀.₉₅(3, 4) = 6.591, F₀.₉₉(3, 10) = 6.552, F₀.₉₉₉(3, 4) = 56.18; and for ν → ∞ the
// χ²₃ quantiles 7.815 (95 %) and 16.266 (99.9 %).
TEST(Drift, BoundsAreQuantilesOfFisherF) {
  EXPECT_NEAR(drift_bound(0.05, 4), 3 * 6.591, 3 * 0.001);
  EXPECT_NEAR(drift_bound(0.01, 10), 3 * 6.552, 3 * 0.001);
  EXPECT_NEAR(drift_bound(0.001, 4), 3 * 56.18, 3 * 0.01);
  EXPECT_NEAR(drift_bound(0.05, 1e9), 7.815, 0.001);
  EXPECT_NEAR(drift_bound(0.001, 1e9), 16.266, 0.001);
  EXPECT_GT(drift_bound(kRecalibrateFalseAlarm, 4), drift_bound(kRecalibrateFalseAlarm, 40));
}

// The conjugate blend: prior τ₀ = 0.25 worth 4 dof, history τ̂² = 0.16 with 12 dof:
// τ² = (4·0.0625 + 12·0.16)/16 = 0.135625.
TEST(Drift, PriorAndHistoryBlendAsPseudoCounts) {
  const ScatterEstimate e = blend_scatter(0.25, 4.0, 0.16, 12.0);
  EXPECT_NEAR(e.tau, std::sqrt(0.135625), 1e-12);
  EXPECT_DOUBLE_EQ(e.dof, 16.0);
  EXPECT_DOUBLE_EQ(e.history_dof, 12.0);
  ASSERT_TRUE(e.history_tau);
  EXPECT_NEAR(*e.history_tau, 0.4, 1e-12);
  const ScatterEstimate prior_only = blend_scatter(0.25, 4.0, 0.0, 0.0);
  EXPECT_DOUBLE_EQ(prior_only.tau, 0.25);
  EXPECT_FALSE(prior_only.history_tau);
  EXPECT_DOUBLE_EQ(blend_scatter(0.25, 4.0, -1.0, 12.0).tau, std::sqrt(0.25 / 16.0));
}

// Two calibrations: the history is one point, so τ is the prior's (0.5 % of F = 0.25 µT, 4 dof).
TEST(Drift, TwoCalibrationsLeanOnThePriorAlone) {
  const std::vector<DriftPoint> pts{point({0, 0, 0}, 0.05), point({0.3, 0, 0}, 0.05, 50.0, 1)};
  const DriftReport r = analyse_drift(pts);
  EXPECT_DOUBLE_EQ(r.offset_scatter.tau, 0.25);
  EXPECT_DOUBLE_EQ(r.offset_scatter.dof, kPriorScatterDof);
  EXPECT_FALSE(r.offset_scatter.history_tau);
  // D² = 0.09/(2·0.0025 + 2·0.0625) = 0.692.
  EXPECT_NEAR(r.step->change.mahalanobis_squared, 0.09 / 0.13, 1e-9);
  EXPECT_EQ(r.verdict, DriftVerdict::stable);
}

// Hand-computed history estimate: x offsets 1, 3, 2 on days 0, 1, 2, then a newest at 2; y, z
// and radii constant, formal variances 0 (σ = 0). The history is one segment (the robust first
// τ² ≈ 0.27 gives the 2 µT difference D² ≈ 7.5 against a bound ≈ 40 at 7 dof: no cut). Its
// least-squares line in time is 1.5 + 0.5·t, residuals −0.5, 1, −0.5: RSS = 1.5 over 3·(3 − 2) = 3
// dof → τ̂² = 0.5; blended with τ₀² = 0.0625 (4 dof): τ² = (0.25 + 1.5)/7 = 0.25.
TEST(Drift, RepeatabilityPoolsTheHistoryAboutItsLineInTime) {
  std::vector<DriftPoint> pts;
  const double xs[] = {1.0, 3.0, 2.0, 2.0};
  for (int d = 0; d < 4; ++d) pts.push_back(point({xs[d], 0, 0}, 0.0, 50.0, d));
  const DriftReport r = analyse_drift(pts);
  EXPECT_EQ(r.segment_start, 0u);
  ASSERT_TRUE(r.offset_scatter.history_tau);
  EXPECT_NEAR(*r.offset_scatter.history_tau, std::sqrt(0.5), 1e-12);
  EXPECT_DOUBLE_EQ(r.offset_scatter.history_dof, 3.0);
  EXPECT_NEAR(r.offset_scatter.tau, 0.5, 1e-12);
  EXPECT_NEAR(r.step->change.offset_delta[0], 0.0, 1e-12);
  EXPECT_EQ(r.verdict, DriftVerdict::stable);
  // The modelled repeatability is √(τ² + mean formal variance) = τ here.
  EXPECT_NEAR(r.repeatability->offset_total_std[0], 0.5, 1e-12);
}

// A linear creep without noise: the slope is recovered exactly and judged against its 1σ.
TEST(Drift, TrendIsTheWeightedSlopePerDay) {
  std::vector<DriftPoint> pts;
  for (int d = 0; d < 6; ++d) pts.push_back(point({10.0 + 0.5 * d, 0, 0}, 0.05, 50.0, d));
  const DriftReport r = analyse_drift(pts);
  ASSERT_TRUE(r.trend);
  EXPECT_NEAR(r.trend->offset_slope_per_day[0], 0.5, 1e-9);
  EXPECT_NEAR(r.trend->offset_slope_per_day[1], 0.0, 1e-12);
  EXPECT_NEAR(r.trend->span_days, 5.0, 1e-12);
  EXPECT_EQ(r.trend->count, 6u);
  EXPECT_TRUE(r.trend->detected);
  EXPECT_NE(r.verdict, DriftVerdict::stable);
  EXPECT_NE(r.reason.find("offset trend"), std::string::npos) << r.reason;
}

// All at one time (e.g. several recordings of one session): no trend can be fitted.
TEST(Drift, NoTrendWithoutTimeSpread) {
  const std::vector<DriftPoint> pts(4, point({1, 1, 1}, 0.05));
  EXPECT_FALSE(analyse_drift(pts).trend);
}

// µT, nT, mG and G convert exactly: the same physical offset in four units is no change at all.
TEST(Drift, PhysicalUnitsAreComparedInTheNewestsUnit) {
  DriftPoint ut = point({12.0, -25.0, 8.0}, 0.05, 50.0, 0);
  DriftPoint gauss = testing::point({0.12, -0.25, 0.08}, 0.0005, 0.5, 1);
  gauss.unit = Unit::gauss;
  DriftPoint nt = point({12000.0, -25000.0, 8000.0}, 50.0, 50000.0, 2);
  nt.unit = Unit::nanotesla;
  DriftPoint mg = point({120.0, -250.0, 80.0}, 0.5, 500.0, 3);
  mg.unit = Unit::milligauss;
  const std::vector<DriftPoint> pts{ut, gauss, nt, mg};
  const DriftReport r = analyse_drift(pts);
  EXPECT_EQ(r.unit, Unit::milligauss);
  EXPECT_EQ(r.count, 4u);
  EXPECT_EQ(r.left_out_units, 0u);
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(r.step->change.offset_delta[i], 0.0, 1e-9);
  EXPECT_NEAR(r.offset_scatter.prior_tau, 0.005 * 500.0, 1e-9);  // in mG
  EXPECT_EQ(r.verdict, DriftVerdict::stable) << r.reason;
  EXPECT_NE(r.reason.find("mG"), std::string::npos) << r.reason;
}

// A suit upload in counts after µT batches of the same device used to read "radii changed by up
// to 285 counts": counts are compared only with counts, the µT calibrations are left out.
TEST(Drift, CountsAreComparedOnlyWithCounts) {
  std::vector<DriftPoint> pts;
  for (int d = 0; d < 3; ++d) pts.push_back(point({12, -25, 8}, 0.05, 50.0, d));
  DriftPoint counts = point({3080, -2167, 4553}, 0.3, 333.0, 3);
  counts.unit = Unit::counts;
  pts.push_back(counts);
  DriftReport r = analyse_drift(pts);
  EXPECT_EQ(r.unit, Unit::counts);
  EXPECT_EQ(r.count, 1u);
  EXPECT_EQ(r.left_out_units, 3u);
  EXPECT_EQ(r.verdict, DriftVerdict::stable) << r.reason;
  EXPECT_NE(r.reason.find("3 calibrations in another unit family left out"), std::string::npos)
      << r.reason;
  // And the reverse: a µT newest leaves the counts out.
  pts.push_back(point({12, -25, 8}, 0.05, 50.0, 4));
  r = analyse_drift(pts);
  EXPECT_EQ(r.unit, Unit::microtesla);
  EXPECT_EQ(r.count, 4u);
  EXPECT_EQ(r.left_out_units, 1u);
  EXPECT_EQ(r.verdict, DriftVerdict::stable) << r.reason;
}

TEST(Drift, RadiiChangeAloneCanTriggerRecalibrate) {
  DriftPoint a = point({0, 0, 0}, 0.1), b = a;
  b.radii = {55.0, 50.0, 50.0};  // r1 grew 5 µT against a prior τ of 0.25 → D² ≈ 25/0.145 ≈ 170
  const std::vector<DriftPoint> pts{a, b};
  const DriftReport r = analyse_drift(pts, {});
  EXPECT_EQ(r.verdict, DriftVerdict::recalibrate);
  EXPECT_NEAR(r.latest_change->radii_delta[0], 5.0, 1e-12);
  EXPECT_NE(r.reason.find("radii"), std::string::npos) << r.reason;
}

TEST(Drift, NonPositiveDefiniteOrNonFiniteCovarianceGivesAFiniteAnswer) {
  DriftPoint a = point({0, 0, 0}, 0.1), b = point({0.05, 0, 0}, 0.1);
  a.offset_cov = Mat3{{{1, 5, 0}, {5, 1, 0}, {0, 0, 1}}};  // indefinite
  b.offset_cov[0][0] = std::numeric_limits<double>::quiet_NaN();
  const DriftChange c = compare_calibrations(a, b);
  EXPECT_TRUE(std::isfinite(c.mahalanobis_squared));
  EXPECT_TRUE(c.covariance_floored);
  const std::vector<DriftPoint> pts{a, b, a};
  EXPECT_TRUE(std::isfinite(analyse_drift(pts).offset_scatter.tau));
}

TEST(Drift, OldCalibrationIsStaleAndMustBeRedone) {
  const std::vector<DriftPoint> pts(2, point({1, 1, 1}, 0.1, 50.0, 0));
  DriftOptions o;
  o.now_us = 40 * kDayUs;
  o.max_age_s = 30.0 * 86400;
  const DriftReport r = analyse_drift(pts, o);
  EXPECT_TRUE(r.stale);
  ASSERT_EQ(r.stale_reasons.size(), 1u);
  EXPECT_EQ(r.stale_reasons[0], StaleReason::age);
  ASSERT_TRUE(r.age_s);
  EXPECT_DOUBLE_EQ(*r.age_s, 40.0 * 86400);
  EXPECT_EQ(r.verdict, DriftVerdict::recalibrate);
  EXPECT_NE(r.reason.find("stale"), std::string::npos) << r.reason;

  o.max_age_s = 50.0 * 86400;  // young enough now
  EXPECT_FALSE(analyse_drift(pts, o).stale);
  EXPECT_EQ(analyse_drift(pts, o).verdict, DriftVerdict::stable);
}

TEST(Drift, TemperatureFarFromClientIsStaleUnknownTemperatureIsOnlyNoted) {
  std::vector<DriftPoint> pts(2, point({1, 1, 1}, 0.1));
  pts.back().temperature_c = 20.0;
  DriftOptions o;
  o.client_temperature_c = 35.0;  // 15 °C > default 10 °C
  DriftReport r = analyse_drift(pts, o);
  EXPECT_TRUE(r.stale);
  ASSERT_EQ(r.stale_reasons.size(), 1u);
  EXPECT_EQ(r.stale_reasons[0], StaleReason::temperature);
  EXPECT_DOUBLE_EQ(*r.temperature_delta_c, 15.0);
  EXPECT_EQ(r.verdict, DriftVerdict::recalibrate);

  o.client_temperature_c = 25.0;
  EXPECT_FALSE(analyse_drift(pts, o).stale);

  pts.back().temperature_c.reset();
  o.client_temperature_c = 60.0;
  r = analyse_drift(pts, o);
  EXPECT_FALSE(r.stale);
  EXPECT_EQ(r.verdict, DriftVerdict::stable);
  EXPECT_NE(r.reason.find("temperature not checked"), std::string::npos) << r.reason;
}

// The rule is a distance in either direction: "more than max_temperature_delta_c away". A client
// recording in the cold (5 °C against a calibration made at 20 °C) is as stale as a warm one; a
// mismatch of exactly the limit is not "more than" it, on either side.
TEST(Drift, ColderClientIsStaleTooAndTheLimitItselfIsNot) {
  std::vector<DriftPoint> pts(2, point({1, 1, 1}, 0.1));
  pts.back().temperature_c = 20.0;
  DriftOptions o;
  o.client_temperature_c = 5.0;  // 15 °C colder > default 10 °C
  DriftReport r = analyse_drift(pts, o);
  EXPECT_TRUE(r.stale) << r.reason;
  ASSERT_EQ(r.stale_reasons.size(), 1u);
  EXPECT_EQ(r.stale_reasons[0], StaleReason::temperature);
  EXPECT_DOUBLE_EQ(*r.temperature_delta_c, -15.0);  // client − calibration
  EXPECT_EQ(r.verdict, DriftVerdict::recalibrate);
  ASSERT_EQ(r.stale_notes.size(), 1u);
  EXPECT_NE(r.stale_notes[0].find("client reports 5.0"), std::string::npos) << r.stale_notes[0];

  o.client_temperature_c = 12.0;  // 8 °C colder: within the limit
  EXPECT_FALSE(analyse_drift(pts, o).stale);
  for (const double exactly_the_limit : {10.0, 30.0}) {
    o.client_temperature_c = exactly_the_limit;
    EXPECT_FALSE(analyse_drift(pts, o).stale) << "client at " << exactly_the_limit << " °C";
  }
  o.max_temperature_delta_c = 4.0;  // the limit is the option's, not a constant
  o.client_temperature_c = 15.0;
  EXPECT_TRUE(analyse_drift(pts, o).stale);
}

// Age: "older than max_age_s" — stale strictly beyond the limit, measured from the NEWEST
// calibration of the window (an old first calibration does not make a fresh one stale).
TEST(Drift, AgeIsMeasuredFromTheNewestCalibration) {
  std::vector<DriftPoint> pts{point({1, 1, 1}, 0.1, 50.0, 0), point({1, 1, 1}, 0.1, 50.0, 39)};
  DriftOptions o;
  o.now_us = 40 * kDayUs;
  o.max_age_s = 2.0 * 86400;
  DriftReport r = analyse_drift(pts, o);
  EXPECT_FALSE(r.stale) << r.reason;
  EXPECT_DOUBLE_EQ(*r.age_s, 86400.0);
  o.max_age_s = 86400.0;  // exactly the age: not older than the limit
  EXPECT_FALSE(analyse_drift(pts, o).stale);
  o.max_age_s = 86399.0;
  EXPECT_TRUE(analyse_drift(pts, o).stale);
}

// Each verdict's reason says what it means for takes already recorded.
TEST(Drift, ReasonSaysWhatTheVerdictMeansForRecordedTakes) {
  std::vector<DriftPoint> stable(4, point({1, 1, 1}, 0.05));
  for (int d = 0; d < 4; ++d) stable[d].time_us = d * kDayUs;
  std::vector<DriftPoint> step = stable;
  step.back().offset[0] += 10.0;
  std::vector<DriftPoint> creep;
  for (int d = 0; d < 6; ++d) creep.push_back(point({1.0 + 0.5 * d, 1, 1}, 0.05, 50.0, d));
  const DriftReport rs = analyse_drift(stable), rr = analyse_drift(step), rd = analyse_drift(creep);
  EXPECT_EQ(rs.verdict, DriftVerdict::stable);
  EXPECT_EQ(rr.verdict, DriftVerdict::recalibrate);
  EXPECT_EQ(rd.verdict, DriftVerdict::drifting);
  for (const DriftReport* r : {&rs, &rr, &rd})
    EXPECT_NE(r->reason.find("takes recorded"), std::string::npos) << r->reason;
  EXPECT_NE(rr.reason.find("the sensor changed"), std::string::npos) << rr.reason;
  EXPECT_NE(rd.reason.find("calibrate closer to each take"), std::string::npos) << rd.reason;
}

TEST(Drift, VerdictWireNamesRoundTrip) {
  for (auto v : {DriftVerdict::stable, DriftVerdict::drifting, DriftVerdict::recalibrate})
    EXPECT_EQ(parse_drift_verdict(to_string(v)), v);
  EXPECT_FALSE(parse_drift_verdict("fine"));
  EXPECT_EQ(to_string(StaleReason::age), "age");
  EXPECT_EQ(to_string(StaleReason::temperature), "temperature");
}

TEST(Drift, DriftPointTakesOffsetRadiiAndUncertaintyFromACalibration) {
  Calibration c;
  c.unit = Unit::milligauss;
  c.offset = {1, 2, 3};
  c.radii = {6, 5, 4};
  c.field_strength = 5;
  c.rmse = 0.2;
  c.uncertainty.offset_std = {0.1, 0.2, 0.3};
  c.uncertainty.radii_std = {0.4, 0.5, 0.6};
  c.uncertainty.field_std = 0.7;
  c.uncertainty.offset_cov[1][1] = 0.04;
  const DriftPoint p = drift_point(c, 123, 21.5, 7);
  EXPECT_EQ(p.time_us, 123);
  EXPECT_EQ(p.batch_id, 7);
  EXPECT_EQ(p.unit, Unit::milligauss);
  EXPECT_EQ(p.offset, c.offset);
  EXPECT_EQ(p.radii, c.radii);
  EXPECT_EQ(p.field_strength, 5.0);
  EXPECT_EQ(p.offset_std, c.uncertainty.offset_std);
  EXPECT_EQ(p.radii_std, c.uncertainty.radii_std);
  EXPECT_EQ(p.field_std, 0.7);
  EXPECT_EQ(p.offset_cov[1][1], 0.04);
  EXPECT_EQ(p.temperature_c, 21.5);
}

}  // namespace
}  // namespace magcal
