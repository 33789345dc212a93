// Seeded rates of the drift verdicts on simulated calibration histories (DriftPoints drawn from
// the model of magcal/series.hpp: the rules are about statistics, so no fit is run here; the
// fitted versions are in drift_sim_fit_test.cpp). Each test states the rate it expects, why, and
// how far the measured rate may sit from it for the trial count used.
#include <cmath>
#include <cstdio>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "drift_support.hpp"
#include "magcal/drift.hpp"

namespace magcal {
namespace {

using testing::calibration;
using testing::rate;
using testing::SensorModel;

// A history of `n` daily calibrations of a stable sensor followed by the newest one, whose true
// offset is `truth + newest_shift`.
std::vector<DriftPoint> history(const SensorModel& s, int n, const Vec3& newest_shift,
                                std::mt19937_64& rng) {
  std::vector<DriftPoint> pts;
  for (int d = 0; d < n; ++d) pts.push_back(calibration(s, s.offset, d, rng));
  Vec3 moved = s.offset;
  for (int i = 0; i < 3; ++i) moved[i] += newest_shift[i];
  pts.push_back(calibration(s, moved, n, rng));
  return pts;
}

struct Rates {
  double recalibrate = 0.0, drifting = 0.0;
};

Rates stable_rates(const SensorModel& s, int window, int trials, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  int recalibrate = 0, drifting = 0;
  for (int t = 0; t < trials; ++t) {
    const auto pts = history(s, window - 1, {0, 0, 0}, rng);
    const DriftReport r = analyse_drift(pts);
    recalibrate += r.verdict == DriftVerdict::recalibrate;
    drifting += r.verdict == DriftVerdict::drifting;
  }
  return {rate(recalibrate, trials), rate(drifting, trials)};
}

// The stable sensor (0.35 µT between sessions, inside the study's 0.33–0.55 µT) in windows of 2–20
// calibrations. Requirement: `recalibrate` ≤ 1 %, `drifting` ≤ 5 %. Design value: two step tests
// at 0.25 % (≈ 0.5 %) and two trend tests at 1 % (≈ 2 %). 8,000 trials per window: the binomial
// sd at 1 % is 0.11 %, at 5 % 0.24 %, so a rate that really met the design would sit many sd
// below the requirement; the assertion is the requirement itself.
TEST(DriftRates, StableSensorRaisesFewFalseAlarmsAtEveryHistoryLength) {
  const SensorModel sensor;
  constexpr int kTrials = 8000;
  for (int window : {2, 3, 5, 10, 20}) {
    const Rates r = stable_rates(sensor, window, kTrials, 1000 + window);
    std::printf(
        "[ measured ] stable sensor, window %2d, %d trials (seed %d): recalibrate %.3f %%, "
        "drifting %.3f %%\n",
        window, kTrials, 1000 + window, 100 * r.recalibrate, 100 * r.drifting);
    EXPECT_LE(r.recalibrate, 0.01) << "window " << window;
    EXPECT_LE(r.drifting, 0.05) << "window " << window;
  }
}

// A sensor at the study's upper end (0.55 µT, 1.1 % of F: 2.2× the prior's τ, near the top of
// its 90 % interval) — short histories lean on the prior and alarm more often. The history takes
// over as the window grows: at 10 calibrations the blend still sits ≈ 10 % low in τ² (4 prior dof
// at 0.0625 against 24 history dof at 0.30), which at these tail levels roughly doubles the
// nominal 0.5 %: ≤ 2 % asserted; at 20 the requirement (≤ 1 %) holds again.
TEST(DriftRates, NoisierSensorThanThePriorIsLearnedFromItsHistory) {
  SensorModel sensor;
  sensor.offset_scatter = 0.55;
  sensor.radii_scatter = 0.55;
  constexpr int kTrials = 8000;
  for (int window : {2, 3, 5, 10, 20}) {
    const Rates r = stable_rates(sensor, window, kTrials, 2000 + window);
    std::printf(
        "[ measured ] noisy sensor (0.55 uT), window %2d, %d trials (seed %d): "
        "recalibrate %.3f %%, drifting %.3f %%\n",
        window, kTrials, 2000 + window, 100 * r.recalibrate, 100 * r.drifting);
    if (window >= 10) {
      EXPECT_LE(r.recalibrate, window >= 20 ? 0.01 : 0.02) << "window " << window;
      EXPECT_LE(r.drifting, 0.05) << "window " << window;
    }
  }
}

// A step of 4× the repeatability (the total 1σ per axis, √(0.35² + 0.05²) = 0.354 µT) on every
// axis of the newest calibration. D² has non-centrality 3·16/(1 + 1/m) against the bound
// 3·F⁻¹(0.9975; 3, ν): with m = 10 earlier calibrations (ν = 4 + 24 = 28, bound 18.3) a known τ
// would find it 99.3 % of the time (noncentral χ²₃(43.6) > 18.3) and the estimated τ costs
// ≈ 0.3 %: ≈ 99.0 %, at the requirement's edge, so it is measured and printed but asserted only
// at ≥ 98.5 %; with m = 15 (λ = 45, ν = 43, bound 16.8) and 20 the expected ≈ 99.6 % meets the
// requirement (≥ 99 %) with a margin of 5 binomial sd (0.1 % at 4,000 trials). A step on one axis
// only (non-centrality 14.5) is found about half the time: printed, not a requirement.
TEST(DriftRates, StepOfFourRepeatabilitiesIsDetected) {
  const SensorModel sensor;
  const double repeatability = std::sqrt(0.35 * 0.35 + 0.05 * 0.05);
  const double step = 4.0 * repeatability;
  constexpr int kTrials = 4000;
  for (int earlier : {10, 15, 20}) {
    std::mt19937_64 rng(3000 + earlier);
    int found = 0, found_one_axis = 0;
    for (int t = 0; t < kTrials; ++t) {
      found += analyse_drift(history(sensor, earlier, {step, step, step}, rng)).verdict ==
               DriftVerdict::recalibrate;
      found_one_axis += analyse_drift(history(sensor, earlier, {step, 0, 0}, rng)).verdict ==
                        DriftVerdict::recalibrate;
    }
    std::printf(
        "[ measured ] step 4x repeatability (%.3f uT) after %d calibrations, %d trials "
        "(seed %d): every axis %.2f %%, one axis only %.2f %%\n",
        step, earlier, kTrials, 3000 + earlier, 100 * rate(found, kTrials),
        100 * rate(found_one_axis, kTrials));
    EXPECT_GE(rate(found, kTrials), earlier >= 15 ? 0.99 : 0.985) << earlier << " earlier";
  }
}

// The step is found against the calibrations since an earlier step, not hidden by it: a history
// of 10 with a 5 µT step after the fifth, then a newest that matches the post-step sensor (must
// stay `stable`-or-`drifting` as often as a stable sensor), or one that steps again by 4×
// repeatability (must be found). The repeatability estimate must not be inflated by the earlier
// step: its mean over the trials stays within 10 % of the true 0.354 µT (the sd of one estimate
// with ≈ 28 degrees of freedom is ≈ 13 %, of the mean of 2,000 ≈ 0.3 %; the prior pulls ≈ 4 %).
TEST(DriftRates, EarlierStepNeitherHidesNorFakesANewOne) {
  const SensorModel sensor;
  const double repeatability = std::sqrt(0.35 * 0.35 + 0.05 * 0.05);
  constexpr int kTrials = 2000;
  std::mt19937_64 rng(4000);
  int false_step = 0, found = 0, wrong_segment = 0;
  double tau_sum = 0.0;
  for (int t = 0; t < kTrials; ++t) {
    for (bool second_step : {false, true}) {
      std::vector<DriftPoint> pts;
      Vec3 truth = sensor.offset;
      for (int d = 0; d < 10; ++d) {
        if (d == 5) truth[1] += 5.0;
        pts.push_back(calibration(sensor, truth, d, rng));
      }
      if (second_step)
        for (double& v : truth) v += 4.0 * repeatability;
      pts.push_back(calibration(sensor, truth, 10, rng));
      const DriftReport r = analyse_drift(pts);
      if (second_step) {
        found += r.verdict == DriftVerdict::recalibrate;
      } else {
        false_step += r.verdict == DriftVerdict::recalibrate;
        tau_sum += std::hypot(r.offset_scatter.tau, 0.05);
        wrong_segment += r.segment_start != 5u;
      }
    }
  }
  const double tau_mean = tau_sum / kTrials;
  std::printf(
      "[ measured ] history with a 5 uT step, %d trials (seed 4000): false recalibrate "
      "%.2f %%, second 4x step found %.2f %%, segment not at the step %.2f %%, mean "
      "repeatability %.3f uT (true %.3f)\n",
      kTrials, 100 * rate(false_step, kTrials), 100 * rate(found, kTrials),
      100 * rate(wrong_segment, kTrials), tau_mean, repeatability);
  EXPECT_LE(rate(false_step, kTrials), 0.01);
  // With 5 earlier calibrations in the newest's segment the non-centrality is 3·16/(1 + 1/5) = 40
  // against a bound of ≈ 17: ≈ 97.5 % expected (binomial sd 0.35 % at 2,000 trials). A history
  // without the earlier step would give the same: the step costs only the reference's length.
  EXPECT_GE(rate(found, kTrials), 0.95);
  // False cuts: ≈ 0.25 % per successive difference, 8 differences besides the step's.
  EXPECT_LE(rate(wrong_segment, kTrials), 0.03);
  EXPECT_NEAR(tau_mean, repeatability, 0.1 * repeatability);
}

// A creep far below the repeatability per session: 0.1 µT/day along x (0.28 σ per step) over 20
// daily calibrations, 2 µT in total. The slope's 1σ is 0.354/√665 = 0.0137 µT/day (Σ(t − t̄)² =
// 20·399/12), so the trend D² has non-centrality (0.1/0.0137)² ≈ 53 against a bound of ≈ 12:
// found ≥ 99.9 % (1,000 trials). It is the trend test that finds it: the step test compares the
// newest with the history's trend line once the history trends, so a creep reads `drifting`, not
// `recalibrate` (the step test alone fires at about its false-alarm rate).
TEST(DriftRates, CreepingTrendIsDetectedAsDrifting) {
  const SensorModel sensor;
  constexpr int kTrials = 1000;
  std::mt19937_64 rng(5000);
  int not_stable = 0, drifting = 0, step_alone = 0, cut = 0;
  for (int t = 0; t < kTrials; ++t) {
    std::vector<DriftPoint> pts;
    for (int d = 0; d < 20; ++d) {
      Vec3 truth = sensor.offset;
      truth[0] += 0.1 * d;
      pts.push_back(calibration(sensor, truth, d, rng));
    }
    const DriftReport r = analyse_drift(pts);
    not_stable += r.verdict != DriftVerdict::stable;
    drifting += r.verdict == DriftVerdict::drifting;
    step_alone += r.step && r.step->change.verdict == DriftVerdict::recalibrate;
    cut += r.segment_start != 0;
  }
  std::printf(
      "[ measured ] creep 0.1 uT/day over 20 days, %d trials (seed 5000): not stable "
      "%.1f %%, drifting %.1f %%, step test alone %.1f %%, history cut %.1f %%\n",
      kTrials, 100 * rate(not_stable, kTrials), 100 * rate(drifting, kTrials),
      100 * rate(step_alone, kTrials), 100 * rate(cut, kTrials));
  EXPECT_GE(rate(not_stable, kTrials), 0.99);
  EXPECT_GE(rate(drifting, kTrials), 0.97);
}

}  // namespace
}  // namespace magcal
