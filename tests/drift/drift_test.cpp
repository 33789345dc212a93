// Unit tests of the drift analysis (magcal/drift.hpp): hand-computed statistics, the χ²
// thresholds, the floor, staleness, and a seeded simulated device whose offset starts to move.
// Hand-computed cases are exact arithmetic on small numbers: their tolerances (1e-12, 1e-9 where a
// square root or a Cholesky solve is involved) bound rounding only. The statistical cases derive
// theirs from the stated σ where they are.
#include "magcal/drift.hpp"

#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include <gtest/gtest.h>

namespace magcal {
namespace {

constexpr int64_t kDayUs = int64_t{86400} * 1000000;

DriftPoint point(Vec3 offset, double sigma, double field = 50.0, int64_t day = 0) {
  DriftPoint p;
  p.time_us = day * kDayUs;
  p.batch_id = day + 1;
  p.offset = offset;
  p.radii = {field, field, field};
  p.field_strength = field;
  p.rmse = 0.1;
  p.offset_std = {sigma, sigma, sigma};
  p.radii_std = {sigma, sigma, sigma};
  for (int i = 0; i < 3; ++i) p.offset_cov[i][i] = sigma * sigma;
  return p;
}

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
  EXPECT_FALSE(r.repeatability);
  EXPECT_NE(r.reason.find("only one calibration"), std::string::npos);
}

TEST(Drift, IdenticalCalibrationsAreStable) {
  const std::vector<DriftPoint> pts(5, point({10, -4, 2.5}, 0.1));
  const DriftReport r = analyse_drift(pts, {});
  EXPECT_EQ(r.verdict, DriftVerdict::stable);
  ASSERT_TRUE(r.latest_change);
  EXPECT_EQ(r.latest_change->mahalanobis_squared, 0.0);
  EXPECT_EQ(r.latest_change->radii_mahalanobis_squared, 0.0);
  ASSERT_TRUE(r.baseline_change);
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

// With zero covariances only the floor s = 1e-3·F acts: F = 1000 → s = 1, S = I, D² = |d|².
// So |d|² = 7 < 7.815 → stable; 9 → drifting; 16 < 16.266 → drifting; 25 → recalibrate.
TEST(Drift, FloorMakesZeroCovarianceUsableAndThresholdsAreChiSquareQuantiles) {
  const auto verdict_for_dx = [](double dx) {
    DriftPoint a = point({0, 0, 0}, 0.0, 1000.0), b = point({dx, 0, 0}, 0.0, 1000.0);
    const DriftChange c = compare_calibrations(a, b);
    EXPECT_TRUE(c.covariance_floored);
    EXPECT_NEAR(c.mahalanobis_squared, dx * dx, 1e-9);
    return c.verdict;
  };
  EXPECT_EQ(verdict_for_dx(std::sqrt(7.0)), DriftVerdict::stable);
  EXPECT_EQ(verdict_for_dx(3.0), DriftVerdict::drifting);
  EXPECT_EQ(verdict_for_dx(4.0), DriftVerdict::drifting);
  EXPECT_EQ(verdict_for_dx(5.0), DriftVerdict::recalibrate);
  EXPECT_NEAR(kDriftingChi2, 7.8147, 1e-3);      // χ²₃ 95 % quantile
  EXPECT_NEAR(kRecalibrateChi2, 16.2662, 1e-3);  // χ²₃ 99.9 % quantile
}

TEST(Drift, RadiiChangeAloneCanTriggerRecalibrate) {
  DriftPoint a = point({0, 0, 0}, 0.1), b = a;
  b.radii = {55.0, 50.0, 50.0};  // r1 grew 5 µT against σ 0.1 → D² ≈ 25 / 0.0225 ≈ 1100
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
  EXPECT_EQ(p.offset_cov[1][1], 0.04);
  EXPECT_EQ(p.temperature_c, 21.5);
}

// A calibration of an unchanged sensor scatters around the true offset with its stated 1σ.
// Then D² of the latest change is χ²₃ (times (2σ²)/(2σ² + s²), here 0.5/0.5025 ≈ 0.995 because
// of the floor s = 0.05 at F = 50, σ = 0.5), so "not stable" must happen ≈ 5 % of the time and
// "recalibrate" ≈ 0.1 %. 4000 seeded trials: binomial sd of the 5 % rate = sqrt(.05·.95/4000)
// = 0.0034; we allow ±4 sd (0.0138) around 0.05 (the floor's 0.5 % shift of D² moves the rate by
// < 0.001). For 0.1 %, expected 4 of 4000; ≤ 15 is > 4 Poisson sd above.
TEST(Drift, FalseAlarmRateOfAnUnchangedSensorMatchesTheChiSquareLevel) {
  std::mt19937_64 rng(20261214);
  constexpr double sigma = 0.5;
  std::normal_distribution<double> noise(0.0, sigma);
  constexpr int trials = 4000;
  int not_stable = 0, recalibrate = 0;
  for (int t = 0; t < trials; ++t) {
    const Vec3 truth{12.0, -7.0, 3.0};
    DriftPoint a =
        point({truth[0] + noise(rng), truth[1] + noise(rng), truth[2] + noise(rng)}, sigma);
    DriftPoint b =
        point({truth[0] + noise(rng), truth[1] + noise(rng), truth[2] + noise(rng)}, sigma);
    b.radii_std = a.radii_std = {1e3, 1e3, 1e3};  // isolate the offset test
    const DriftChange c = compare_calibrations(a, b);
    not_stable += c.verdict != DriftVerdict::stable;
    recalibrate += c.verdict == DriftVerdict::recalibrate;
  }
  const double rate = static_cast<double>(not_stable) / trials;
  EXPECT_NEAR(rate, 0.05, 0.0138);
  EXPECT_LE(recalibrate, 15);
}

// A simulated device: daily calibrations with σ = 0.2 µT per axis (true scatter = stated 1σ);
// the true offset is constant for days 0–5, then creeps by 0.3 µT/day along x. Analysing the
// growing window each day, the verdict must start stable and end recalibrate.
// Expected size: at day 20 the baseline change is 0.3·15 = 4.5 µT against a combined σ of
// sqrt(2·0.04 + 0.05²) = 0.287 µT → D² ≈ 245 ≫ 16.3 (noise adds ~χ²₃, a few units). During
// days 1–5 nothing moved, so "recalibrate" there has probability < 0.1 % per comparison
// (≤ 9 comparisons); the seed is fixed, so this is deterministic.
TEST(Drift, SimulatedCreepingOffsetChangesVerdictFromStableToRecalibrate) {
  std::mt19937_64 rng(7);
  constexpr double sigma = 0.2;
  std::normal_distribution<double> noise(0.0, sigma);
  std::vector<DriftPoint> pts;
  std::vector<DriftVerdict> verdicts;
  for (int day = 0; day <= 20; ++day) {
    const double creep = day > 5 ? 0.3 * (day - 5) : 0.0;
    pts.push_back(
        point({20.0 + creep + noise(rng), -5.0 + noise(rng), 8.0 + noise(rng)}, sigma, 50.0, day));
    verdicts.push_back(analyse_drift(pts, {}).verdict);
  }
  for (int day = 0; day <= 5; ++day)
    EXPECT_NE(verdicts[day], DriftVerdict::recalibrate) << "day " << day;
  EXPECT_EQ(verdicts[0], DriftVerdict::stable);
  EXPECT_EQ(verdicts[1], DriftVerdict::stable);
  EXPECT_EQ(verdicts.back(), DriftVerdict::recalibrate);
  const DriftReport last = analyse_drift(pts, {});
  ASSERT_TRUE(last.baseline_change);
  EXPECT_GT(last.baseline_change->mahalanobis_squared, 100.0);
  EXPECT_NEAR(last.baseline_change->offset_delta[0], 4.5, 4 * std::sqrt(2.0) * sigma);
  // The repeatability over the window reflects the creep on x, not on y/z. Expected x spread: the
  // creep c_d is 0 on days 0–5 and 0.3·k µT (k = 1..15) after, so over the 21 points
  // mean c = 0.3·120/21 = 1.714, mean c² = 0.09·1240/21 = 5.314, population variance 2.376; with
  // the noise σ² = 0.04 the rmse is √2.416 = 1.554 µT. The noise moves it by about σ/√21 ≈ 0.04 µT
  // (its covariance with the creep), so > 1.0 holds by more than 10 of those. y holds noise only:
  // its population rmse is σ·√(χ²₂₀/21) ≈ σ, and P(> 2σ) = P(χ²₂₀ > 84) < 1e-8.
  EXPECT_GT(last.repeatability->offset_rmse[0], 1.0);
  EXPECT_LT(last.repeatability->offset_rmse[1], 2 * sigma);
  EXPECT_NE(last.reason.find("oldest calibration"), std::string::npos) << last.reason;
}

// The step: a magnetised part appears between two calibrations. The latest change alone flags it.
TEST(Drift, SuddenOffsetJumpIsFlaggedByTheLatestChange) {
  std::vector<DriftPoint> pts;
  for (int day = 0; day < 4; ++day) pts.push_back(point({10, 10, 10}, 0.1, 50.0, day));
  pts.push_back(point({11.5, 10, 10}, 0.1, 50.0, 4));
  const DriftReport r = analyse_drift(pts, {});
  EXPECT_EQ(r.latest_change->verdict, DriftVerdict::recalibrate);
  EXPECT_EQ(r.verdict, DriftVerdict::recalibrate);
  EXPECT_NEAR(r.latest_change->offset_delta[0], 1.5, 1e-12);
  EXPECT_NEAR(r.latest_change->elapsed_s, 86400.0, 1e-9);
  EXPECT_NE(r.reason.find("previous calibration"), std::string::npos) << r.reason;
}

}  // namespace
}  // namespace magcal
