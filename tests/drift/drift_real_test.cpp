// The drift verdict on the real recordings (SOURCES.md of the data folder says which belong
// together), each fitted with magcal::fit: pairs recorded in one session must not read
// `recalibrate`; the HMC5883L whose hard iron moved between set 1 and set 2 must. And the
// repeatability prior must cover what the repeat recordings show. Recordings are read from
// tests/data/real when vendored there, else from ../shared/data/real; a test skips with a message
// when a recording is in neither.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "drift_support.hpp"
#include "magcal/drift.hpp"
#include "magcal/fit.hpp"

namespace magcal {
namespace {

namespace fs = std::filesystem;

// The folder holding `name`/samples.csv, the vendored tree first.
std::optional<fs::path> recording(const std::string& name) {
  for (const fs::path& root : {fs::path(MAGCAL_TREE_DATA), fs::path(MAGCAL_SHARED_DATA)})
    if (fs::exists(root / name / "samples.csv")) return root / name / "samples.csv";
  return std::nullopt;
}

std::vector<Vec3> load(const fs::path& file) {
  std::ifstream in(file);
  std::vector<Vec3> out;
  std::string line;
  std::getline(in, line);  // header x,y,z
  while (std::getline(in, line)) {
    std::replace(line.begin(), line.end(), ',', ' ');
    std::istringstream ss(line);
    Vec3 v{};
    if (ss >> v[0] >> v[1] >> v[2]) out.push_back(v);
  }
  return out;
}

// Fits a recording (samples scaled by `scale`, e.g. 1000 to express Gauss as mG) as a DriftPoint
// recorded `hours` after an arbitrary epoch.
std::optional<DriftPoint> fitted(const std::string& name, Unit unit, double hours,
                                 double scale = 1.0) {
  const auto file = recording(name);
  if (!file) return std::nullopt;
  std::vector<Vec3> samples = load(*file);
  for (Vec3& v : samples)
    for (double& c : v) c *= scale;
  FitRequest rq;
  rq.samples = samples;
  rq.unit = unit;
  const FitResult r = fit(rq);
  const auto* c = std::get_if<Calibration>(&r);
  if (!c) {
    ADD_FAILURE() << name << ": " << std::get<FitError>(r).detail;
    return std::nullopt;
  }
  EXPECT_TRUE(c->accepted) << name << " must be accepted to be part of a history";
  return drift_point(*c, static_cast<int64_t>(hours * 3600e6), std::nullopt,
                     static_cast<int64_t>(hours) + 1);
}

#define FIT_OR_SKIP(var, ...)                                     \
  const std::optional<DriftPoint> var = fitted(__VA_ARGS__);      \
  if (!var)                                                       \
    GTEST_SKIP() << "recording not found in tests/data/real nor " \
                    "../shared/data/real: " #var;

DriftReport pair_report(const DriftPoint& a, const DriftPoint& b) {
  const std::vector<DriftPoint> pts{a, b};
  const DriftReport r = analyse_drift(pts);
  std::printf("[ measured ] D2 %.2f (radii %.2f) against %.1f, |delta b| %.4g %s: %s\n",
              r.step->change.mahalanobis_squared, r.step->change.radii_mahalanobis_squared,
              r.step->change.bound, r.step->change.offset_delta_norm,
              std::string(to_string(r.unit)).c_str(), r.reason.c_str());
  return r;
}

// The same RM3100, same day, same trajectory: judged by the fits' formal 1σ alone (≤ 0.012 µT
// per axis) the 0.73 µT move would be a step of D² in the thousands. With the prior
// repeatability (0.5 % of F = 0.25 µT per axis) it gives D² ≈ 4.3.
TEST(DriftReal, SameDayRm3100RepeatIsNotRecalibrate) {
  FIT_OR_SKIP(a, "rm3100_mxl_test0_axisrot", Unit::microtesla, 0.0);
  FIT_OR_SKIP(b, "rm3100_mxl_test1_axisrot", Unit::microtesla, 1.0);
  EXPECT_NE(pair_report(*a, *b).verdict, DriftVerdict::recalibrate);
}

// The same HMC5883L in one session, two trajectories (agree to ≈ 0.003 G): not recalibrate; and
// the same comparison with the second recording expressed in mG gives the same D² (the unit rule
// converts exactly; the fit itself is unit-agnostic).
TEST(DriftReal, SameSessionHmc5883lTrajectoriesAreNotRecalibrate) {
  FIT_OR_SKIP(a, "hmc5883l_sunsided_set2_axisrot", Unit::gauss, 0.0);
  FIT_OR_SKIP(b, "hmc5883l_sunsided_set2_fullsphere", Unit::gauss, 1.0);
  FIT_OR_SKIP(b_mg, "hmc5883l_sunsided_set2_fullsphere", Unit::milligauss, 1.0, 1000.0);
  const DriftReport in_gauss = pair_report(*a, *b);
  EXPECT_NE(in_gauss.verdict, DriftVerdict::recalibrate);
  const DriftReport in_mg = pair_report(*a, *b_mg);
  EXPECT_EQ(in_mg.unit, Unit::milligauss);
  EXPECT_NEAR(in_mg.step->change.mahalanobis_squared, in_gauss.step->change.mahalanobis_squared,
              1e-4 * in_gauss.step->change.mahalanobis_squared);
  EXPECT_NEAR(in_mg.step->change.offset_delta_norm,
              1000.0 * in_gauss.step->change.offset_delta_norm,
              1e-4 * in_mg.step->change.offset_delta_norm);
}

// The HMC5883L setup a week later (set 1 → set 2): the hard iron moved ≈ 0.16 G in y and
// 0.23 G in z (SOURCES.md) — 52 % of F, D² in the thousands: recalibrate, against either set-2
// recording. ±0.01 G: SOURCES.md states the shift to two decimals (rounding ±0.005 G) and each
// fit's offset 1σ is ≈ 0.001 G, so a half-unit of the last digit plus several σ stays < 0.01 G.
TEST(DriftReal, Hmc5883lSet1ToSet2ShiftIsRecalibrate) {
  FIT_OR_SKIP(set1, "hmc5883l_sunsided_set1_tiltsphere", Unit::gauss, 0.0);
  FIT_OR_SKIP(full, "hmc5883l_sunsided_set2_fullsphere", Unit::gauss, 7 * 24.0);
  FIT_OR_SKIP(axis, "hmc5883l_sunsided_set2_axisrot", Unit::gauss, 7 * 24.0);
  for (const DriftPoint* set2 : {&*full, &*axis}) {
    const DriftReport r = pair_report(*set1, *set2);
    EXPECT_EQ(r.verdict, DriftVerdict::recalibrate);
    EXPECT_NEAR(r.step->change.offset_delta[1], -0.16, 0.01);
    EXPECT_NEAR(r.step->change.offset_delta[2], 0.23, 0.01);
    EXPECT_NE(r.reason.find("the sensor changed"), std::string::npos) << r.reason;
  }
}

// The prior (series.hpp) must cover the repeat recordings it was derived from: the per-axis τ of
// each same-sensor pair, √((|Δb|² − Σ formal)/6) as a fraction of F, inside the prior's central
// 90 % interval. For ν₀ = 4 that interval of τ/τ₀ is [√(4/χ²₀.₉₅,₄), √(4/χ²₀.₀₅,₄)] =
// [√(4/9.488), √(4/0.7107)] = [0.649, 2.372].
TEST(DriftReal, RepeatabilityPriorCoversTheRepeatRecordings) {
  FIT_OR_SKIP(rm0, "rm3100_mxl_test0_axisrot", Unit::microtesla, 0.0);
  FIT_OR_SKIP(rm1, "rm3100_mxl_test1_axisrot", Unit::microtesla, 1.0);
  FIT_OR_SKIP(hmc_axis, "hmc5883l_sunsided_set2_axisrot", Unit::gauss, 0.0);
  FIT_OR_SKIP(hmc_full, "hmc5883l_sunsided_set2_fullsphere", Unit::gauss, 1.0);
  const double lo = kPriorScatterFraction * std::sqrt(4.0 / 9.488);
  const double hi = kPriorScatterFraction * std::sqrt(4.0 / 0.7107);
  for (const auto& [a, b] : {std::pair{&*rm0, &*rm1}, std::pair{&*hmc_axis, &*hmc_full}}) {
    double d2 = 0.0, formal = 0.0;
    for (int i = 0; i < 3; ++i) {
      d2 += std::pow(b->offset[i] - a->offset[i], 2);
      formal += std::pow(a->offset_std[i], 2) + std::pow(b->offset_std[i], 2);
    }
    const double field = 0.5 * (a->field_strength + b->field_strength);
    const double fraction = std::sqrt(std::max(0.0, d2 - formal) / 6.0) / field;
    std::printf("[ measured ] repeat pair: offset tau %.3f %% of F (prior interval %.2f-%.2f %%)\n",
                100 * fraction, 100 * lo, 100 * hi);
    EXPECT_GE(fraction, lo);
    EXPECT_LE(fraction, hi);
  }
}

}  // namespace
}  // namespace magcal
