// The temperature model of the offset (magcal/thermal.hpp) and drift that takes it into account:
// the order rule, the order the evidence picks, the accuracy of compensated offsets against the
// truth, the extrapolation rule, refusals. Seeded DriftPoints drawn from the series model (the
// fitted version is in drift_sim_fit_test.cpp).
#include "magcal/thermal.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "drift_support.hpp"
#include "magcal/drift.hpp"
#include "magcal/sim.hpp"

namespace magcal {
namespace {

using testing::point;
using testing::rate;

// The simulated thermal sensor: PX4-like magnitudes (≈ 10 µT over 0–45 °C on the worst axis:
// 0.22 µT/°C and 0.004 µT/°C² on x), 0.35 µT of session scatter, fits with a formal
// 1σ of 0.05 µT, F = 50 µT.
sim::SessionDevice thermal_sensor() {
  sim::SessionDevice d;
  d.reference_c = 25.0;
  d.thermal_linear = {0.22, -0.15, 0.10};
  d.thermal_quadratic = {0.004, 0.003, -0.002};
  d.session_scatter = 0.35;
  return d;
}
constexpr double kFormalSigma = 0.05;

// `count` temperatures evenly over [lo, hi], in shuffled order, one session a day.
std::vector<sim::Session> shuffled_sessions(int count, double lo, double hi, std::mt19937_64& rng) {
  std::vector<sim::Session> s;
  for (int i = 0; i < count; ++i) s.push_back({0.0, lo + (hi - lo) * i / (count - 1)});
  std::shuffle(s.begin(), s.end(), rng);
  for (int i = 0; i < count; ++i) s[i].day = i;
  return s;
}

// DriftPoints of those sessions: the true session offset plus the fit's own error (σ 0.05).
std::vector<DriftPoint> points_of(const std::vector<sim::SessionTruth>& truths,
                                  std::mt19937_64& rng) {
  std::normal_distribution<double> fit_error(0.0, kFormalSigma);
  std::vector<DriftPoint> pts;
  for (const sim::SessionTruth& t : truths) {
    Vec3 b = t.offset;
    for (double& v : b) v += fit_error(rng);
    DriftPoint p = point(b, kFormalSigma, 50.0, t.day);
    p.temperature_c = t.temperature_c;
    pts.push_back(p);
  }
  return pts;
}

// Temperatures halfway between consecutive calibration temperatures.
std::vector<double> midpoints(const std::vector<sim::Session>& sessions) {
  std::vector<double> t;
  for (const auto& s : sessions) t.push_back(s.temperature_c);
  std::sort(t.begin(), t.end());
  std::vector<double> mid;
  for (std::size_t i = 1; i < t.size(); ++i) mid.push_back(0.5 * (t[i - 1] + t[i]));
  return mid;
}

// 15 calibrations at 5…45 °C in shuffled order, 1,000 trials (seed 6000).
// Order: the quadratic term (0.004·20² = 1.6 µT at the ends on x, against 0.35 µT of scatter over
// 15 sessions) is never missed; a cubic wins by chance when its likelihood gain beats 3·ln 45 =
// 11.4: ≈ 1 % for a χ²₃ gain, ≈ 3 % measured because the cubic also shrinks its own τ estimate
// (45 observations are far from BIC's asymptotics): ≥ 95 % quadratic asserted (sd 0.5 %).
// Accuracy: at the 14 midpoints between calibration temperatures, per axis, the model's offset
// m(T) against the sensor's true mean offset, and the newest calibration compensated to T
// against the same truth. With τ estimated on ν ≈ 4 + 3·12 = 40 dof the z-scores are ≈ t₄₀, so
// |z| > 2.5 happens 1.7 % of the time (1.24 % if Gaussian); ≤ 2.5 % asserted over the 42,000
// (correlated) values per rule. The compensated newest's 1σ includes the session scatter, so it
// errs on the safe side (≈ 0.8 %).
TEST(Thermal, QuadraticSensorCalibratedAtShuffledTemperatures) {
  const sim::SessionDevice device = thermal_sensor();
  constexpr int kTrials = 1000;
  std::mt19937_64 rng(6000);
  int quadratic = 0, model_outside = 0, compensated_outside = 0, values = 0, axes_outside = 0;
  double max_model_z = 0.0;
  for (int trial = 0; trial < kTrials; ++trial) {
    const auto sessions = shuffled_sessions(15, 5.0, 45.0, rng);
    const auto truths = sim::session_truths(device, sessions, 6000 + trial);
    const auto pts = points_of(truths, rng);
    const ThermalModel m = fit_thermal(pts);
    ASSERT_TRUE(m.identified) << m.reason;
    quadratic += m.order == 2;
    EXPECT_DOUBLE_EQ(m.reference_c, 25.0);
    EXPECT_EQ(m.range_c[0], 5.0);
    EXPECT_EQ(m.range_c[1], 45.0);
    Vec3 worst{};
    for (double t : midpoints(sessions)) {
      const auto model = thermal_offset(m, t);
      ASSERT_TRUE(model);
      EXPECT_FALSE(model->extrapolated);
      const auto comp = compensate(m, pts.back(), t);
      ASSERT_TRUE(std::holds_alternative<ThermalCompensation>(comp));
      const auto& c = std::get<ThermalCompensation>(comp);
      const Vec3 truth = sim::mean_offset(device, 0.0, t);
      for (int a = 0; a < 3; ++a) {
        const double z = (model->offset[a] - truth[a]) / model->offset_std[a];
        max_model_z = std::max(max_model_z, std::abs(z));
        model_outside += std::abs(z) > 2.5;
        compensated_outside += std::abs(c.offset[a] - truth[a]) > 2.5 * c.offset_std[a];
        worst[a] = std::max(worst[a], std::abs(c.offset[a] - truth[a]) / c.offset_std[a]);
        ++values;
      }
    }
    for (double z : worst) axes_outside += z > 2.5;
  }
  std::printf(
      "[ measured ] thermal, 15 calibrations 5-45 C shuffled, %d trials (seed 6000): "
      "quadratic chosen %.1f %%; beyond 2.5 sigma of the truth at midpoints: model %.2f %%,"
      " newest compensated %.2f %% (of %d values), its worst midpoint per axis %.2f %%; largest"
      " model |z| %.2f\n",
      kTrials, 100 * rate(quadratic, kTrials), 100 * rate(model_outside, values),
      100 * rate(compensated_outside, values), values, 100 * rate(axes_outside, 3 * kTrials),
      max_model_z);
  EXPECT_GE(rate(quadratic, kTrials), 0.95);
  EXPECT_LE(rate(model_outside, values), 0.025);
  EXPECT_LE(rate(compensated_outside, values), 0.025);
  // The worst of the 14 midpoints per axis: they share the anchor's own deviation, so this is
  // the rate of 14 strongly correlated chances, a few times the single one (measured 2.4 %).
  EXPECT_LE(rate(axes_outside, 3 * kTrials), 0.04);
}

// The evidence picks the true order at the other orders too: a flat sensor gives the constant
// (identified: no dependence over the range), a linear one the line; a false extra order needs
// a gain > 3·ln 45 = 11.4 (≈ 1–3 %, as above). 500 trials each (seed 6100/6200), ≥ 95 % asserted
// (sd ≈ 0.8 %).
TEST(Thermal, EvidenceChoosesTheTrueOrder) {
  for (int truth_order : {0, 1}) {
    sim::SessionDevice device = thermal_sensor();
    device.thermal_quadratic = {0, 0, 0};
    if (truth_order == 0) device.thermal_linear = {0, 0, 0};
    constexpr int kTrials = 500;
    std::mt19937_64 rng(6100 + 100 * truth_order);
    int right = 0;
    for (int trial = 0; trial < kTrials; ++trial) {
      const auto sessions = shuffled_sessions(15, 5.0, 45.0, rng);
      const ThermalModel m =
          fit_thermal(points_of(sim::session_truths(device, sessions, 7000 + trial), rng));
      ASSERT_TRUE(m.identified);
      right += m.order == truth_order;
    }
    std::printf("[ measured ] thermal, true order %d, %d trials: chosen %.1f %%\n", truth_order,
                kTrials, 100 * rate(right, kTrials));
    EXPECT_GE(rate(right, kTrials), 0.95) << "true order " << truth_order;
  }
}

// The coefficients' 1σ is honest: over 500 trials the linear coefficient's error divided by its
// stated 1σ has an sd near 1 (sampling sd of an sd from 500·3 values ≈ 2 %; ±15 % allows for the
// t-tails of an estimated τ and the order chosen).
TEST(Thermal, CoefficientUncertaintyMatchesTheirScatter) {
  const sim::SessionDevice device = thermal_sensor();
  std::mt19937_64 rng(6300);
  double sum2 = 0.0;
  int n = 0;
  for (int trial = 0; trial < 500; ++trial) {
    const auto sessions = shuffled_sessions(15, 5.0, 45.0, rng);
    const ThermalModel m =
        fit_thermal(points_of(sim::session_truths(device, sessions, 8000 + trial), rng));
    if (m.order != 2) continue;
    for (int a = 0; a < 3; ++a) {
      const double z = (m.coefficients[1][a] - device.thermal_linear[a]) / m.coefficients_std[1][a];
      sum2 += z * z;
      ++n;
    }
  }
  const double sd = std::sqrt(sum2 / n);
  std::printf("[ measured ] thermal linear coefficient: sd of error/stated 1 sigma = %.3f (%d)\n",
              sd, n);
  EXPECT_NEAR(sd, 1.0, 0.15);
}

// The extrapolation rule: range 5–45 °C, margin 10 % of the span = 4 °C. Inside: answered;
// within the margin (47 °C, 2 °C): answered, flagged; beyond (50 °C, 0 °C): refused.
TEST(Thermal, OutOfRangeTemperaturesAreFlaggedThenRefused) {
  std::mt19937_64 rng(6400);
  const auto sessions = shuffled_sessions(15, 5.0, 45.0, rng);
  const auto pts = points_of(sim::session_truths(thermal_sensor(), sessions, 6400), rng);
  const ThermalModel m = fit_thermal(pts);
  ASSERT_TRUE(m.identified);
  EXPECT_EQ(thermal_range(m, 30.0), ThermalRange::inside);
  EXPECT_EQ(thermal_range(m, 47.0), ThermalRange::margin);
  EXPECT_EQ(thermal_range(m, 2.0), ThermalRange::margin);
  EXPECT_EQ(thermal_range(m, 50.0), ThermalRange::outside);
  EXPECT_EQ(thermal_range(m, 0.5), ThermalRange::outside);
  const auto inside = std::get<ThermalCompensation>(compensate(m, pts.back(), 30.0));
  EXPECT_FALSE(inside.extrapolated);
  const auto margin = std::get<ThermalCompensation>(compensate(m, pts.back(), 47.0));
  EXPECT_TRUE(margin.extrapolated);
  EXPECT_GT(margin.offset_std[0], inside.offset_std[0]);
  const auto beyond = compensate(m, pts.back(), 50.0);
  ASSERT_TRUE(std::holds_alternative<ThermalRefusal>(beyond));
  EXPECT_EQ(std::get<ThermalRefusal>(beyond).code, ThermalRefusalCode::outside_range);
  EXPECT_NE(std::get<ThermalRefusal>(beyond).reason.find("5.0"), std::string::npos);
  EXPECT_FALSE(thermal_offset(m, 50.0));
  EXPECT_TRUE(thermal_offset(m, 47.0)->extrapolated);
}

// Compensation is anchored to the calibration: at its own temperature the offset is the
// calibration's; offset_at_reference + the model's change to T is the compensated offset; and
// the 1σ at the calibration's own temperature is √(formal² + τ²) (the model's change is zero).
TEST(Thermal, CompensationIsAnchoredToTheCalibration) {
  std::mt19937_64 rng(6500);
  const auto sessions = shuffled_sessions(15, 5.0, 45.0, rng);
  const auto pts = points_of(sim::session_truths(thermal_sensor(), sessions, 6500), rng);
  const ThermalModel m = fit_thermal(pts);
  const DriftPoint& cal = pts.back();
  const auto same = std::get<ThermalCompensation>(compensate(m, cal, *cal.temperature_c));
  for (int a = 0; a < 3; ++a) {
    EXPECT_NEAR(same.offset[a], cal.offset[a], 1e-9);
    EXPECT_NEAR(same.offset_std[a], std::hypot(kFormalSigma, m.scatter.tau), 1e-9);
  }
  const auto at40 = std::get<ThermalCompensation>(compensate(m, cal, 40.0));
  const Vec3 change = thermal_change_from_reference(m, 40.0);
  for (int a = 0; a < 3; ++a)
    EXPECT_NEAR(at40.offset[a], at40.offset_at_reference[a] + change[a], 1e-9);
  // From the model's own values m(T) (thermal_offset), not from the function under test: the
  // change from the reference is m(T) − m(T₀), zero at T₀, so the intercept cancels and
  // offset_at_reference = b_cal − (m(T_cal) − m(T₀)). (Offsets are tens of µT: 1e-9 bounds
  // rounding only.)
  const auto m_cal = thermal_offset(m, *cal.temperature_c);
  const auto m_40 = thermal_offset(m, 40.0);
  const auto m_ref = thermal_offset(m, m.reference_c);
  ASSERT_TRUE(m_cal && m_40 && m_ref);
  const Vec3 none = thermal_change_from_reference(m, m.reference_c);
  for (int a = 0; a < 3; ++a) {
    EXPECT_NEAR(none[a], 0.0, 1e-9) << "axis " << a;
    EXPECT_NEAR(change[a], m_40->offset[a] - m_ref->offset[a], 1e-9) << "axis " << a;
    EXPECT_NEAR(at40.offset_at_reference[a], cal.offset[a] - (m_cal->offset[a] - m_ref->offset[a]),
                1e-9)
        << "axis " << a;
  }
  // The same calibration expressed in mG is compensated in mG by the µT model, exactly ×10.
  DriftPoint in_mg = converted(cal, Unit::milligauss);
  const auto mg = std::get<ThermalCompensation>(compensate(m, in_mg, 40.0));
  for (int a = 0; a < 3; ++a) {
    EXPECT_NEAR(mg.offset[a], 10.0 * at40.offset[a], 1e-9);
    EXPECT_NEAR(mg.offset_std[a], 10.0 * at40.offset_std[a], 1e-9);
  }
}

// The span-and-count rule: no cubic (nor anything) from three points 2 °C apart; a 10 °C span
// allows at most the line even when the truth is cubic; eight calibrations over 40 °C allow the
// cubic to be tried.
TEST(Thermal, OrderIsLimitedBySpanAndCount) {
  std::vector<DriftPoint> three;
  for (double t : {20.0, 22.0, 24.0}) {
    DriftPoint p = point({1.0 + 0.001 * t * t * t, 0, 0}, kFormalSigma, 50.0, t);
    p.temperature_c = t;
    three.push_back(p);
  }
  const ThermalModel none = fit_thermal(three);
  EXPECT_FALSE(none.identified);
  EXPECT_EQ(none.calibrations, 3u);
  EXPECT_NE(none.reason.find("at least 4"), std::string::npos) << none.reason;
  const auto refused = compensate(none, three.back(), 22.0);
  ASSERT_TRUE(std::holds_alternative<ThermalRefusal>(refused));
  EXPECT_EQ(std::get<ThermalRefusal>(refused).code, ThermalRefusalCode::not_identified);

  std::vector<DriftPoint> narrow;  // 11 calibrations 20–30 °C of a strongly cubic offset
  for (int i = 0; i <= 10; ++i) {
    const double t = 20.0 + i, x = t - 25.0;
    DriftPoint p = point({0.2 * x + 0.05 * x * x + 0.02 * x * x * x, 0, 0}, kFormalSigma, 50.0, i);
    p.temperature_c = t;
    narrow.push_back(p);
  }
  const ThermalModel line = fit_thermal(narrow);
  ASSERT_TRUE(line.identified) << line.reason;
  EXPECT_LE(line.order, 1) << line.reason;
  EXPECT_TRUE(std::isnan(line.bic[2]));
  EXPECT_TRUE(std::isnan(line.bic[3]));
  EXPECT_NE(line.reason.find("quadratic not tried"), std::string::npos) << line.reason;

  std::mt19937_64 rng(6600);
  const auto eight = points_of(
      sim::session_truths(thermal_sensor(), shuffled_sessions(8, 5.0, 45.0, rng), 6600), rng);
  const ThermalModel wide = fit_thermal(eight);
  ASSERT_TRUE(wide.identified);
  EXPECT_TRUE(std::isfinite(wide.bic[3])) << wide.reason;
}

TEST(Thermal, RefusesWhatItCannotCompensate) {
  std::mt19937_64 rng(6700);
  auto pts = points_of(
      sim::session_truths(thermal_sensor(), shuffled_sessions(15, 5.0, 45.0, rng), 6700), rng);
  const ThermalModel m = fit_thermal(pts);
  DriftPoint no_temperature = pts.back();
  no_temperature.temperature_c.reset();
  EXPECT_EQ(std::get<ThermalRefusal>(compensate(m, no_temperature, 30.0)).code,
            ThermalRefusalCode::no_temperature);
  DriftPoint counts = pts.back();
  counts.unit = Unit::counts;
  EXPECT_EQ(std::get<ThermalRefusal>(compensate(m, counts, 30.0)).code,
            ThermalRefusalCode::unit_mismatch);
  EXPECT_EQ(std::get<ThermalRefusal>(compensate(m, pts.back(), NAN)).code,
            ThermalRefusalCode::invalid_temperature);
  // Points without a temperature are counted and left out of the fit.
  pts.push_back(no_temperature);
  const ThermalModel again = fit_thermal(pts);
  EXPECT_EQ(again.calibrations, 15u);
  EXPECT_EQ(again.without_temperature, 1u);
}

// Drift through the thermal model: a sensor calibrated daily at random temperatures between 5
// and 45 °C. Compared as measured, the temperature changes (up to ≈ 10 µT on x) are scatter the
// repeatability must swallow — τ inflates several-fold and a real step drowns in it; compensated
// to the reference temperature they vanish and τ is the session scatter again. 20 calibrations
// per trial, 1,000 trials (seed 6800). Stable: requirement recalibrate ≤ 1 %, drifting ≤ 5 % (the
// thermal coefficients cost 3 dof each of ≈ 55). A step of 4× the repeatability on every axis in
// the newest: found ≥ 97 % with the model (≈ 99 % as without temperature, less what the
// estimated compensation adds), and far less often without it. Mean τ within ±0.05 µT of the
// session scatter 0.35: its sampling spread is small (each τ rests on ≈ 55 dof, sd ≈ τ/√110 ≈
// 0.033 µT; over 1,000 trials ≈ 0.001 µT), so the allowance is for bias only — the prior blend
// pulls τ toward 0.25 µT with 4 of ≈ 59 dof (→ 0.344) and the fitted thermal terms take a little
// of the scatter; a compensation that left the ≈ 10 µT thermal change in would move τ several-fold.
TEST(Thermal, ChangeExplainedByTemperatureIsNotDrift) {
  const sim::SessionDevice device = thermal_sensor();
  const double step = 4.0 * std::hypot(0.35, kFormalSigma);
  constexpr int kTrials = 1000;
  std::mt19937_64 rng(6800);
  std::uniform_real_distribution<double> temperature(5.0, 45.0);
  DriftOptions raw;
  raw.thermal = false;
  int recalibrate = 0, drifting = 0, compensated = 0, found = 0, found_raw = 0;
  double tau = 0.0, tau_raw = 0.0;
  for (int trial = 0; trial < kTrials; ++trial) {
    std::vector<sim::Session> sessions;
    for (int d = 0; d < 20; ++d) sessions.push_back({double(d), temperature(rng)});
    auto pts = points_of(sim::session_truths(device, sessions, 9000 + trial), rng);
    const DriftReport r = analyse_drift(pts);
    recalibrate += r.verdict == DriftVerdict::recalibrate;
    drifting += r.verdict == DriftVerdict::drifting;
    compensated += r.thermally_compensated;
    tau += r.offset_scatter.tau / kTrials;
    tau_raw += analyse_drift(pts, raw).offset_scatter.tau / kTrials;
    for (double& v : pts.back().offset) v += step;
    found += analyse_drift(pts).verdict == DriftVerdict::recalibrate;
    found_raw += analyse_drift(pts, raw).verdict == DriftVerdict::recalibrate;
  }
  std::printf(
      "[ measured ] thermal sensor, 20 calibrations at random 5-45 C, %d trials "
      "(seed 6800): compensated %.1f %%, recalibrate %.2f %%, drifting %.2f %%, mean tau "
      "%.3f uT (as measured: %.3f); 4x step found %.1f %% (as measured: %.1f %%)\n",
      kTrials, 100 * rate(compensated, kTrials), 100 * rate(recalibrate, kTrials),
      100 * rate(drifting, kTrials), tau, tau_raw, 100 * rate(found, kTrials),
      100 * rate(found_raw, kTrials));
  EXPECT_EQ(compensated, kTrials);
  EXPECT_LE(rate(recalibrate, kTrials), 0.01);
  EXPECT_LE(rate(drifting, kTrials), 0.05);
  EXPECT_NEAR(tau, 0.35, 0.05);
  EXPECT_GT(tau_raw, 3.0 * tau) << "the scenario must need the model";
  EXPECT_GE(rate(found, kTrials), 0.97);
  EXPECT_LE(rate(found_raw, kTrials), 0.5);
}

// A client far from the calibration's temperature is not "stale" when the thermal model covers
// its temperature: the offset can be compensated instead. Outside the model's range it is.
TEST(Thermal, ModelCoveringTheClientTemperatureReplacesStaleness) {
  std::mt19937_64 rng(6900);
  auto pts = points_of(
      sim::session_truths(thermal_sensor(), shuffled_sessions(15, 5.0, 45.0, rng), 6900), rng);
  pts.back().temperature_c = 10.0;
  DriftOptions o;
  o.client_temperature_c = 40.0;
  DriftReport r = analyse_drift(pts, o);
  EXPECT_FALSE(r.stale) << r.reason;
  EXPECT_NE(r.reason.find("compensates the offset"), std::string::npos) << r.reason;
  o.client_temperature_c = 60.0;  // beyond 45 + 4
  r = analyse_drift(pts, o);
  EXPECT_TRUE(r.stale) << r.reason;
  EXPECT_EQ(r.stale_reasons.at(0), StaleReason::temperature);
}

}  // namespace
}  // namespace magcal
