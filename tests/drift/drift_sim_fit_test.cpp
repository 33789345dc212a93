// Drift and thermal analyses on simulated calibrations that go through magcal::fit: recordings
// with between-session offset scatter and AR(1) time-correlated noise (what makes the fits'
// formal 1σ too small), so the repeatability has to come from the history, as on a real sensor.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>
#include <vector>

#include "drift_support.hpp"
#include "magcal/drift.hpp"
#include "magcal/fit.hpp"
#include "magcal/sim.hpp"
#include "magcal/thermal.hpp"

namespace magcal {
namespace {

using testing::kDayUs;

// A three-rotation recording (600 samples, 0.4 µT noise) whose noise is AR(1) with φ = 0.9: the
// noise decorrelates over ≈ 10 samples, so the fit's white-noise covariance understates its real
// error ≈ 3-fold — a part of the between-session scatter the formal 1σ does not know.
sim::Options recording_options(std::uint64_t seed) {
  sim::Options o;
  o.trajectory = sim::Trajectory::axis_rotations;
  o.samples = 600;
  o.noise = 0.4;
  o.noise_correlation = 0.9;
  o.seed = seed;
  return o;
}

std::vector<DriftPoint> fit_sessions(const std::vector<sim::SessionRecording>& recs) {
  std::vector<DriftPoint> pts;
  for (std::size_t i = 0; i < recs.size(); ++i) {
    FitRequest rq;
    rq.samples = recs[i].data.raw;
    const FitResult r = fit(rq);
    const auto* c = std::get_if<Calibration>(&r);
    EXPECT_TRUE(c && c->accepted) << "session " << i;
    if (!c || !c->accepted) continue;
    pts.push_back(drift_point(*c, static_cast<int64_t>(recs[i].truth.day * kDayUs),
                              recs[i].truth.temperature_c, static_cast<int64_t>(i) + 1));
  }
  return pts;
}

// The simulator's additions behave as stated. AR(1) noise: the reading minus the clean reading has
// σ = `noise` and lag-1 correlation φ. 20,000 samples × 3 axes (n = 60,000): the sd of a sample
// correlation is (1 − φ²)/√n ≈ 0.001 and of a sample sd ≈ σ·√((1 + φ²)/(2n(1 − φ²))) ≈ 0.9 %
// — ±0.01 and ±4 % allow for both. Sessions: the scatter has the stated σ (2,000 sessions: sd of
// the estimate 1.6 %, ±6 % allowed) and the mean offset carries the thermal terms, the creep and
// the step.
TEST(DriftSimFit, SimulatorNoiseAndSessionsAreAsStated) {
  sim::Options o;
  o.samples = 20000;
  o.noise = 0.4;
  o.noise_correlation = 0.9;
  o.seed = 77;
  const sim::SimData data = sim::simulate(sim::Device{}, o);
  double sum2 = 0.0, lag = 0.0;
  for (std::size_t i = 0; i < data.raw.size(); ++i) {
    for (int a = 0; a < 3; ++a) {
      const double n = data.raw[i][a] - data.clean_raw[i][a];
      sum2 += n * n;
      if (i > 0) lag += n * (data.raw[i - 1][a] - data.clean_raw[i - 1][a]);
    }
  }
  const double count = 3.0 * static_cast<double>(data.raw.size());
  EXPECT_NEAR(std::sqrt(sum2 / count), 0.4, 0.04 * 0.4);
  EXPECT_NEAR(lag / sum2, 0.9, 0.01);

  sim::SessionDevice d;
  d.reference_c = 25.0;
  d.thermal_linear = {0.2, 0.0, 0.0};
  d.thermal_quadratic = {0.0, 0.01, 0.0};
  d.creep_per_day = {0.0, 0.0, 0.5};
  d.step_day = 10.0;
  d.step = {1.0, 0.0, 0.0};
  d.session_scatter = 0.35;
  const Vec3 b = sim::mean_offset(d, 12.0, 35.0);
  EXPECT_NEAR(b[0], d.base.offset[0] + 0.2 * 10.0 + 1.0, 1e-12);
  EXPECT_NEAR(b[1], d.base.offset[1] + 0.01 * 100.0, 1e-12);
  EXPECT_NEAR(b[2], d.base.offset[2] + 0.5 * 12.0, 1e-12);
  std::vector<sim::Session> sessions(2000, sim::Session{3.0, 25.0});
  double scatter2 = 0.0;
  for (const sim::SessionTruth& t : sim::session_truths(d, sessions, 78))
    for (int a = 0; a < 3; ++a) scatter2 += std::pow(t.offset[a] - t.mean_offset[a], 2);
  EXPECT_NEAR(std::sqrt(scatter2 / 6000.0), 0.35, 0.06 * 0.35);
}

// A sensor calibrated 12 times with the study's repeatability (judged by the fits' formal 1σ
// alone, it read `recalibrate` 11 times out of 11). 10 devices × the 11 growing windows (2–12
// calibrations) = 110 verdicts; each is `recalibrate` with ≈ 0.5 % probability on a stable
// sensor (tests/drift rates), so ≈ 0.5 expected and ≤ 3 asserted (Poisson P(≥ 4) ≈ 0.2 %).
// Then the same devices' 13th calibration steps by 4× the session scatter on every axis:
// found in ≥ 9 of 10 (≈ 99 % each).
TEST(DriftSimFit, RepeatedCalibrationsOfAStableSensorAreStableAndAStepIsFound) {
  int recalibrate = 0, verdicts = 0, found = 0;
  double tau_sum = 0.0;
  for (int device = 0; device < 10; ++device) {
    sim::SessionDevice d;
    d.base = sim::random_device(700 + device);
    d.base.field = 50.0;
    d.session_scatter = 0.35;
    d.step_day = 12.0;
    d.step = {1.4, 1.4, 1.4};  // 4 × 0.35
    std::vector<sim::Session> sessions;
    for (int day = 0; day <= 12; ++day) sessions.push_back({double(day), 25.0});
    const auto pts = fit_sessions(
        sim::simulate_calibration_sessions(d, recording_options(7000 + 100 * device), sessions));
    ASSERT_EQ(pts.size(), 13u);
    for (std::size_t n = 2; n <= 12; ++n) {
      const DriftReport r = analyse_drift(std::span(pts).first(n));
      recalibrate += r.verdict == DriftVerdict::recalibrate;
      ++verdicts;
      if (n == 12) tau_sum += r.offset_scatter.tau;
    }
    found += analyse_drift(pts).verdict == DriftVerdict::recalibrate;
  }
  std::printf(
      "[ measured ] fitted sessions (AR(1) 0.9 noise, 0.35 uT scatter), 10 devices: "
      "recalibrate in %d of %d growing windows; mean tau at 12 calibrations %.3f uT; 4x "
      "step found in %d of 10\n",
      recalibrate, verdicts, tau_sum / 10, found);
  EXPECT_LE(recalibrate, 3);
  EXPECT_GE(found, 9);
}

// A linear + quadratic sensor calibrated at 15 temperatures 5…45 °C in shuffled order, each
// calibration a real fit; 20 devices (seeds 7500…).
// - Order: the quadratic is chosen ≈ 97 % of the time (tests/drift thermal rates): ≥ 17 of 20
//   asserted (Binomial(20, 0.03) gives ≥ 4 misses with probability 0.3 %).
// - Accuracy: the newest calibration compensated to the 14 midpoints between calibration
//   temperatures, against the sensor's true mean offset there. The midpoints of one device share
//   the newest's own deviation (its session scatter and fit error, which the stated 1σ includes),
//   so the unit of chance is a device's axis: its worst midpoint beyond 2.5σ happens 2.4 % of
//   the time (measured over 3,000 axes in thermal_test.cpp), ≈ 1.4 of 60 expected, ≤ 5 asserted
//   (Poisson P(≥ 6) ≈ 0.3 %).
// - Drift over these calibrations, judged at the reference temperature: `recalibrate` ≈ 1 % per
//   device (the rates of tests/drift, plus the fitted sessions' AR(1) error), ≤ 2 of 20 asserted.
TEST(DriftSimFit, ThermalModelFromFittedCalibrations) {
  constexpr int kDevices = 20;
  int quadratic = 0, axes_outside = 0, recalibrate = 0;
  double worst_z = 0.0;
  for (int device = 0; device < kDevices; ++device) {
    sim::SessionDevice d;
    d.base = sim::random_device(750 + device);
    d.base.field = 50.0;
    d.reference_c = 25.0;
    d.thermal_linear = {0.22, -0.15, 0.10};
    d.thermal_quadratic = {0.004, 0.003, -0.002};
    d.session_scatter = 0.35;
    std::mt19937_64 rng(7500 + device);
    std::vector<sim::Session> sessions;
    for (int i = 0; i < 15; ++i) sessions.push_back({0.0, 5.0 + 40.0 * i / 14});
    std::shuffle(sessions.begin(), sessions.end(), rng);
    for (int i = 0; i < 15; ++i) sessions[i].day = i;
    const auto pts = fit_sessions(
        sim::simulate_calibration_sessions(d, recording_options(7500 + 100 * device), sessions));
    const ThermalModel m = fit_thermal(pts);
    ASSERT_TRUE(m.identified) << m.reason;
    quadratic += m.order == 2;
    std::vector<double> temps;
    for (const auto& s : sessions) temps.push_back(s.temperature_c);
    std::sort(temps.begin(), temps.end());
    Vec3 worst{};
    for (std::size_t i = 1; i < temps.size(); ++i) {
      const double t = 0.5 * (temps[i - 1] + temps[i]);
      const auto c = std::get<ThermalCompensation>(compensate(m, pts.back(), t));
      const Vec3 truth = sim::mean_offset(d, 0.0, t);
      for (int a = 0; a < 3; ++a)
        worst[a] = std::max(worst[a], std::abs(c.offset[a] - truth[a]) / c.offset_std[a]);
    }
    for (double z : worst) {
      axes_outside += z > 2.5;
      worst_z = std::max(worst_z, z);
    }
    const DriftReport r = analyse_drift(pts);
    EXPECT_TRUE(r.thermally_compensated);
    recalibrate += r.verdict == DriftVerdict::recalibrate;
  }
  std::printf(
      "[ measured ] thermal from fitted calibrations, %d devices (seeds 7500+): quadratic "
      "%d; device axes whose compensated newest strays beyond 2.5 sigma at some midpoint "
      "%d of %d (worst %.2f sigma); drift recalibrate %d\n",
      kDevices, quadratic, axes_outside, 3 * kDevices, worst_z, recalibrate);
  EXPECT_GE(quadratic, 17);
  EXPECT_LE(axes_outside, 5);
  EXPECT_LE(recalibrate, 2);
}

}  // namespace
}  // namespace magcal
