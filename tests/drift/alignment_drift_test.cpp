// Rule 7 of magcal/drift.hpp: the misalignment and dip series of an aligned sensor. The points
// are drawn directly from the series model (series.hpp: Y = truth + u + e), like the other rate
// tests: the rules are about statistics, not about fitting.
//
// The simulated aligned sensor: a fine misalignment of (1.2, −0.8, 0.5)° beyond its axis map and
// a dip of 66°, each angle scattering τ = 0.25° between sessions (inside the prior's 90 % interval
// 0.2°–0.7° of kPriorMisalignmentScatterDeg / kPriorDipScatterDeg), with a formal 1σ of 0.1° per
// angle (what the alignment reaches on 300 static samples at σ 0.5 µT: the ≤ 0.15° target).
//
// Where the tolerances come from. After n = 10 earlier calibrations the newest's difference from
// their weighted mean has, per angle, the 1σ s = √(τ² + v + (τ² + v)/n) = √(1.1 · (0.25² + 0.1²))
// = 0.28°. The step bounds at the default false-alarm rate 0.1 % and ν ≈ 4 (prior) + 24 (history:
// 3 angles × (10 − 2) about the segment's line) degrees of freedom are 3·F⁻¹(0.999; 3, 28) ≈ 21.5
// for the 3 misalignment angles and F⁻¹(0.999; 1, 13) ≈ 18.1 for the dip (its history is worth 9
// degrees of freedom in a 1-component series). A re-mount that turns the mounting by 2° gives a
// noncentral D² with λ = (2/0.28)² = 51: with τ known it falls below 21.5 with probability 0.36 %;
// with τ̂² estimated (the prior and 24 degrees of freedom of χ² scatter) 1.2 % (both by Monte
// Carlo of this model, 2·10⁵ draws). The test asks for ≥ 97.5 % found in 500 trials: 6 misses
// expected, 12 allowed (2.6σ of the binomial). A dip change of 5° gives λ = (5/0.28)² =
// 319 against 18.1: never missed in practice; the test asks for ≥ 99.5 %. On the stable sensor
// the two step tests may raise `recalibrate` 0.2 % of the time and the two trend tests `drifting`
// 1 %; with 2,000 seeded trials the tests allow three times that (0.6 %, 3 %): the Poisson
// counts expected (4 and 20) stay below those limits (12 and 60) except with probability < 0.1 %,
// while a bound off by a factor 2 in D² would raise them tenfold.
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

#include "drift_support.hpp"
#include "magcal/drift.hpp"

namespace magcal::testing {
namespace {

constexpr double kTau = 0.25;    // between-session 1σ of every angle (degrees)
constexpr double kFormal = 0.1;  // formal 1σ of every angle (degrees)
constexpr double kDip = 66.0;    // degrees
constexpr int kHistory = 10;     // calibrations before the newest
constexpr int kRateTrials = 2000;
constexpr int kPowerTrials = 500;
const Vec3 kMisalignment{1.2, -0.8, 0.5};

// One aligned calibration on `day`: the magnetometer part from the stable sensor of the other
// rate tests, the alignment drawn about `misalignment` and `dip` with the session scatter and the
// formal error.
DriftPoint aligned_calibration(const Vec3& misalignment, double dip, double day,
                               std::mt19937_64& rng, const char* axis_map = "+y,+x,-z") {
  std::normal_distribution<double> g(0.0, 1.0);
  const double sd = std::sqrt(kTau * kTau + kFormal * kFormal);
  DriftPoint p = calibration(SensorModel{}, SensorModel{}.offset, day, rng);
  AlignmentSummary a;
  a.axis_map = axis_map;
  a.identified = true;
  for (int i = 0; i < 3; ++i) {
    a.misalignment_angles_deg[i] = misalignment[i] + sd * g(rng);
    a.misalignment_angles_std_deg[i] = kFormal;
  }
  a.misalignment_deg = std::hypot(a.misalignment_angles_deg[0], a.misalignment_angles_deg[1],
                                  a.misalignment_angles_deg[2]);
  a.misalignment_std_deg = kFormal;
  a.dip_deg = dip + sd * g(rng);
  a.dip_std_deg = kFormal;
  a.heading_std_deg = 0.2;
  p.alignment = a;
  return p;
}

// kHistory stable aligned calibrations a day apart, then the newest with the given truth.
std::vector<DriftPoint> series(std::mt19937_64& rng, const Vec3& newest_misalignment,
                               double newest_dip) {
  std::vector<DriftPoint> pts;
  for (int d = 0; d < kHistory; ++d)
    pts.push_back(aligned_calibration(kMisalignment, kDip, d, rng));
  pts.push_back(aligned_calibration(newest_misalignment, newest_dip, kHistory, rng));
  return pts;
}

TEST(AlignmentDrift, StableMountingRaisesFewAlarms) {
  std::mt19937_64 rng(12);
  int steps = 0, trends = 0;
  for (int t = 0; t < kRateTrials; ++t) {
    const DriftReport r = analyse_drift(series(rng, kMisalignment, kDip));
    ASSERT_TRUE(r.alignment.has_value());
    EXPECT_EQ(r.alignment->count, static_cast<std::size_t>(kHistory + 1));
    steps += r.alignment->remounted || r.alignment->environment_changed;
    trends += r.alignment->drifting;
  }
  const double step_rate = rate(steps, kRateTrials), trend_rate = rate(trends, kRateTrials);
  std::printf(
      "alignment false alarms on a stable sensor: steps %.2f %%, trends %.2f %% (%d trials)\n",
      100 * step_rate, 100 * trend_rate, kRateTrials);
  EXPECT_LE(step_rate, 0.006);
  EXPECT_LE(trend_rate, 0.03);
}

TEST(AlignmentDrift, RemountOfTwoDegreesIsFound) {
  std::mt19937_64 rng(34);
  int found = 0;
  DriftReport last;
  for (int t = 0; t < kPowerTrials; ++t) {
    // The mounting turned by 2° about the accelerometer's z axis (small rotations add).
    const Vec3 remounted{kMisalignment[0], kMisalignment[1], kMisalignment[2] + 2.0};
    last = analyse_drift(series(rng, remounted, kDip));
    found +=
        last.alignment && last.alignment->remounted && last.verdict == DriftVerdict::recalibrate;
  }
  EXPECT_GE(rate(found, kPowerTrials), 0.975);
  ASSERT_TRUE(last.alignment);
  EXPECT_FALSE(last.alignment->environment_changed);
  EXPECT_NE(last.reason.find("re-mounted"), std::string::npos) << last.reason;
  EXPECT_NEAR(last.alignment->misalignment.change_deg, 2.0, 5 * 0.28);
}

TEST(AlignmentDrift, DipChangeOfFiveDegreesIsANewEnvironment) {
  std::mt19937_64 rng(56);
  int found = 0;
  DriftReport last;
  for (int t = 0; t < kPowerTrials; ++t) {
    last = analyse_drift(series(rng, kMisalignment, kDip - 5.0));
    found += last.alignment && last.alignment->environment_changed &&
             last.verdict == DriftVerdict::recalibrate;
  }
  EXPECT_GE(rate(found, kPowerTrials), 0.995);
  ASSERT_TRUE(last.alignment);
  EXPECT_NE(last.reason.find("magnetic environment changed"), std::string::npos) << last.reason;
  EXPECT_NEAR(last.alignment->dip.change_deg, 5.0, 5 * 0.28);
}

TEST(AlignmentDrift, AnotherAxisMapIsARemount) {
  std::mt19937_64 rng(78);
  std::vector<DriftPoint> pts = series(rng, kMisalignment, kDip);
  pts.back().alignment->axis_map = "+x,+y,+z";
  const DriftReport r = analyse_drift(pts);
  ASSERT_TRUE(r.alignment);
  EXPECT_TRUE(r.alignment->axis_map_changed);
  EXPECT_TRUE(r.alignment->remounted);
  EXPECT_EQ(r.alignment->previous_axis_map.value_or(""), "+y,+x,-z");
  EXPECT_EQ(r.alignment->count, 1u);  // the new mounting's run starts with the newest
  EXPECT_EQ(r.verdict, DriftVerdict::recalibrate);
}

TEST(AlignmentDrift, CalibrationsWithoutAnIdentifiedAlignmentDoNotContribute) {
  std::mt19937_64 rng(90);
  std::vector<DriftPoint> pts = series(rng, kMisalignment, kDip);
  pts[2].alignment.reset();              // magnetometer-only
  pts[5].alignment->identified = false;  // not identified: its numbers say nothing
  pts[5].alignment->dip_deg = 20.0;
  pts[5].alignment->misalignment_angles_deg = {30.0, 0.0, 0.0};
  const DriftReport r = analyse_drift(pts);
  ASSERT_TRUE(r.alignment);
  EXPECT_EQ(r.alignment->count, static_cast<std::size_t>(kHistory - 1));
  EXPECT_EQ(r.count, static_cast<std::size_t>(kHistory + 1));  // the magnetometer series keeps all
  EXPECT_FALSE(r.alignment->remounted);
  EXPECT_FALSE(r.alignment->environment_changed);
  // A newest without an alignment: nothing about the alignment is judged.
  pts.back().alignment.reset();
  EXPECT_FALSE(analyse_drift(pts).alignment.has_value());
}

TEST(AlignmentDrift, MagnetometerOnlySeriesHasNoAlignmentPart) {
  std::mt19937_64 rng(91);
  std::vector<DriftPoint> pts;
  for (int d = 0; d < 5; ++d)
    pts.push_back(calibration(SensorModel{}, SensorModel{}.offset, d, rng));
  const DriftReport r = analyse_drift(pts);
  EXPECT_FALSE(r.alignment.has_value());
  EXPECT_EQ(r.reason.find("alignment"), std::string::npos) << r.reason;
}

}  // namespace
}  // namespace magcal::testing
