// Verdict thresholds of the engine, each tested on BOTH sides: for every rule in fit.cpp's judge()
// a simulated recording just inside the limit must pass it and one just outside must fail it with
// that rule's reason (and, where the rest of the recording is good, with that reason alone). The
// recordings are built from ground truth so that the quantity the rule judges is known before the
// engine runs; each case says how its figure follows from the noise and the geometry.
//
// Readings without a trajectory: raw = S·(F·u) + b + n for chosen unit directions u (the
// simulator's model, magcal/sim.hpp, with the directions given instead of simulated orientations).
// With S = I the calibrated direction of a sample is u itself, so "which cells hold samples" and
// "how the directions spread" are ground truth.
//
// Two results used below (first order in σ/F, σ = per-axis noise, N samples, offset-only model):
//   * Residual. r = |F·u + n| − F = u·n + (|n|² − (u·n)²)/(2F) + O(σ³/F²). u·n ~ N(0, σ²); the
//   second
//     term has mean σ²/F (absorbed into the fitted F) and variance σ⁴/F², so rms r = σ·√(1 + σ²/F²)
//     (≤ 1.0006·σ at σ = 3.5 % of F), less the p fitted degrees of freedom (√((N − p)/N) ≥ 0.999 at
//     N = 3,000). Its relative sampling error is 1/√(2N).
//   * Offset uncertainty. With θ = (b, F) the Jacobian row of sample i is −(uᵢ, 1), so
//     JᵀJ/N = [[E uuᵀ, E u], [E uᵀ, 1]] and the Schur complement gives Cov(b) = σ²/N · Cov(u)⁻¹
//     (Cov(u) = the covariance of the directions). Uniform over the sphere: Cov(u) = I/3, the
//     familiar σ·√(3/N).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <random>
#include <set>

#include "magcal/fit.hpp"
#include "magcal/sim.hpp"

namespace magcal {
namespace {

// Bands on a statistical estimate are this many of its standard deviations (two-sided chance
// failure ≈ 6e-7 for a Gaussian estimate; every case is seeded, so a run is reproducible).
constexpr double kSigmas = 5.0;

sim::Device isotropic(double field = 50.0) {
  sim::Device d;
  d.soft_iron = {{{1, 0, 0}, {0, 1, 0}, {0, 0, 1}}};
  d.field = field;
  return d;
}

Vec3 normalised(const Vec3& v) {
  const double n = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
  return {v[0] / n, v[1] / n, v[2] / n};
}

// raw = S·(F·u) + b + n, n ~ N(0, σ²I) per axis, for each direction u.
std::vector<Vec3> readings(const sim::Device& d, const std::vector<Vec3>& directions, double sigma,
                           std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> noise(0.0, sigma);
  std::vector<Vec3> out;
  out.reserve(directions.size());
  for (const Vec3& u : directions) {
    Vec3 x{};
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) x[r] += d.soft_iron[r][c] * d.field * u[c];
      x[r] += d.offset[r] + noise(rng);
    }
    out.push_back(x);
  }
  return out;
}

std::vector<Vec3> uniform_directions(std::size_t n, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> g(0.0, 1.0);
  std::vector<Vec3> out(n);
  for (Vec3& u : out) u = normalised({g(rng), g(rng), g(rng)});
  return out;
}

// Area-uniform directions with z in [z_min, z_max] (on the sphere, z is then uniform).
std::vector<Vec3> zone_directions(std::size_t n, double z_min, double z_max, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> z(z_min, z_max), phi(0.0, 2 * std::numbers::pi);
  std::vector<Vec3> out(n);
  for (Vec3& u : out) {
    const double zz = z(rng), r = std::sqrt(1.0 - zz * zz), p = phi(rng);
    u = {r * std::cos(p), r * std::sin(p), zz};
  }
  return out;
}

// `per_cell` directions within 2° of the centre of each listed coverage cell (cells are ≈ 20°
// across; the nearest cell edge is ≥ 6° from any centre, so every direction stays in its cell).
std::vector<Vec3> cell_directions(const std::vector<int>& cells, std::size_t per_cell,
                                  std::uint64_t seed) {
  constexpr double kJitterRad = 2.0 * std::numbers::pi / 180.0;
  const std::vector<Vec3> centres = coverage_cell_centres();
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> t(-kJitterRad / std::sqrt(2.0),
                                           kJitterRad / std::sqrt(2.0));
  std::vector<Vec3> out;
  for (int cell : cells) {
    const Vec3& c = centres[cell];
    // Two tangent vectors at c.
    const Vec3 helper = std::fabs(c[2]) < 0.9 ? Vec3{0, 0, 1} : Vec3{1, 0, 0};
    const Vec3 e1 =
        normalised({helper[1] * c[2] - helper[2] * c[1], helper[2] * c[0] - helper[0] * c[2],
                    helper[0] * c[1] - helper[1] * c[0]});
    const Vec3 e2 = {c[1] * e1[2] - c[2] * e1[1], c[2] * e1[0] - c[0] * e1[2],
                     c[0] * e1[1] - c[1] * e1[0]};
    for (std::size_t k = 0; k < per_cell; ++k) {
      const double a = t(rng), b = t(rng);
      const Vec3 u = normalised({c[0] + a * e1[0] + b * e2[0], c[1] + a * e1[1] + b * e2[1],
                                 c[2] + a * e1[2] + b * e2[2]});
      out.push_back(u);
    }
  }
  return out;
}

// k cells spread over the whole sphere: indices ⌊j·100/k⌋ (the index runs ring by ring from +z,
// so a stride visits every ring and spreads in longitude).
std::vector<int> spread_cells(int k) {
  std::vector<int> cells;
  for (int j = 0; j < k; ++j) cells.push_back(j * kCoverageCellCount / k);
  return cells;
}

Calibration fit_samples(const std::vector<Vec3>& samples, Model model = Model::automatic,
                        Unit unit = Unit::microtesla,
                        std::optional<double> reference_field = std::nullopt) {
  FitRequest rq;
  rq.samples = samples;
  rq.model = model;
  rq.unit = unit;
  rq.options.reference_field = reference_field;
  FitResult r = fit(rq);
  if (auto* e = std::get_if<FitError>(&r)) ADD_FAILURE() << "unexpected FitError: " << e->detail;
  return std::holds_alternative<Calibration>(r) ? std::get<Calibration>(r) : Calibration{};
}

std::string reasons_of(const Calibration& c) {
  std::string s;
  for (Reason r : c.reasons) s += std::string(to_string(r)) + " ";
  for (const std::string& n : c.notes) s += "| " + n + " ";
  return s;
}

bool has(const Calibration& c, Reason r) {
  return std::find(c.reasons.begin(), c.reasons.end(), r) != c.reasons.end();
}

::testing::AssertionResult accepted(const Calibration& c) {
  if (c.accepted && c.reasons.empty()) return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure() << "refused: " << reasons_of(c);
}

::testing::AssertionResult refused_only_for(const Calibration& c, Reason reason) {
  if (!c.accepted && c.reasons == std::vector<Reason>{reason}) return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure() << "want only " << to_string(reason)
                                       << "; accepted=" << c.accepted << " " << reasons_of(c);
}

// -------------------------------------------------------------------------- residual ---------

// kMaxRmsePct = 3 %: noise at 2.5 % and 3.5 % of F (σ = pct/100·F, see the header: rms residual
// = σ to 0.1 %), uniform directions, N = 3,000. Both recordings are otherwise ideal (offset 1σ
// σ·√(3/N) ≤ 0.11 % of F, full coverage), so only the residual rule may decide.
TEST(Thresholds, ResidualLimitBothSides) {
  constexpr std::size_t kN = 3000;
  const sim::Device device = isotropic();
  for (const double pct : {2.5, 3.5}) {
    const double sigma = pct / 100.0 * device.field;
    const Calibration c = fit_samples(readings(device, uniform_directions(kN, 11), sigma, 12));
    // rmse_pct estimates pct with relative 1σ 1/√(2N) = 1.3 %.
    EXPECT_NEAR(c.rmse_pct, pct, kSigmas * pct / std::sqrt(2.0 * kN)) << pct;
    if (pct < 3.0)
      EXPECT_TRUE(accepted(c)) << "noise " << pct << " % of F";
    else
      EXPECT_TRUE(refused_only_for(c, Reason::residual_too_high)) << "noise " << pct << " % of F";
  }
}

// -------------------------------------------------------------------------- coverage ---------

// kMinCoverageFraction = 0.25: samples in 24 and in 25 of the 100 cells, the cells spread over the
// whole sphere (so the geometry is good: the full model is well determined) and 20 samples each
// near the cell centres. Ground-truth coverage is exactly 24 % / 25 %, and the rule is "fewer
// than 25 % of the cells": 25 passes, 24 fails.
TEST(Thresholds, CoverageLimitBothSides) {
  for (const int cells : {24, 25}) {
    const std::vector<int> chosen = spread_cells(cells);
    const std::vector<Vec3> dirs = cell_directions(chosen, 20, 21);
    for (std::size_t i = 0; i < dirs.size(); ++i)
      ASSERT_EQ(coverage_cell_index(dirs[i]), chosen[i / 20]) << "test data: direction " << i;
    const Calibration c = fit_samples(readings(isotropic(), dirs, 0.4, 22));
    EXPECT_DOUBLE_EQ(c.coverage.fraction, cells / 100.0) << cells << " cells";
    std::set<int> empty(c.coverage.empty_cells.begin(), c.coverage.empty_cells.end());
    for (int k : chosen) EXPECT_FALSE(empty.count(k)) << "cell " << k << " holds samples";
    EXPECT_EQ(empty.size(), std::size_t(kCoverageCellCount - cells));
    if (cells >= 25)
      EXPECT_TRUE(accepted(c)) << cells << " cells";
    else
      EXPECT_TRUE(refused_only_for(c, Reason::insufficient_coverage)) << cells << " cells";
  }
}

// -------------------------------------------------------------------------- uncertainty ------

// kMaxOffsetStdFraction = 1 %: an offset-only fit of N = 100 samples in the band |z| ≤ 0.3 around
// the equator (rings 3–5 of the cells hold samples: coverage ≈ 40 % passes; thickness 0.25 passes).
// The band's Cov(u) has var(u_z) = 0.3²/3 = 0.03 and E u = 0, so the z offset's 1σ is
// σ/√(0.03·N) = 0.577·σ while F, decoupled from b by the zero mean, has σ/√N = 0.1·σ — only the
// offset can cross its limit (the radii's limit, kMaxRadiusStdFraction, stays 6× away: with a cap
// instead of a band, F's 1σ is 0.72 of b_z's and would cross too). Noise σ = 1.21 % and 2.43 % of F
// puts the z offset's 1σ at 0.7 % and 1.4 % of F (√2 either side of the limit) while the residual
// stays below 3 %. The test recomputes the prediction from the realised directions (Cov of those
// 100 u); the engine's 1σ uses its own σ̂, whose relative error is 1/√(2N) = 7 %.
TEST(Thresholds, OffsetUncertaintyLimitBothSides) {
  constexpr std::size_t kN = 100;
  const sim::Device device = isotropic();
  const std::vector<Vec3> dirs = zone_directions(kN, -0.3, 0.3, 31);
  // Cov(u) of the realised directions, then σ_b,z = σ·√([Cov⁻¹]_zz / N).
  double mean[3] = {0, 0, 0}, cov[3][3] = {};
  for (const Vec3& u : dirs)
    for (int k = 0; k < 3; ++k) mean[k] += u[k] / kN;
  for (const Vec3& u : dirs)
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) cov[r][c] += (u[r] - mean[r]) * (u[c] - mean[c]) / kN;
  const double det = cov[0][0] * (cov[1][1] * cov[2][2] - cov[1][2] * cov[2][1]) -
                     cov[0][1] * (cov[1][0] * cov[2][2] - cov[1][2] * cov[2][0]) +
                     cov[0][2] * (cov[1][0] * cov[2][1] - cov[1][1] * cov[2][0]);
  const double inv_zz = (cov[0][0] * cov[1][1] - cov[0][1] * cov[1][0]) / det;
  for (const double target_pct : {0.7, 1.4}) {
    const double sigma = target_pct / 100.0 * device.field / std::sqrt(inv_zz / kN);
    ASSERT_LT(sigma, 0.03 * device.field) << "the residual rule must not decide";
    const Calibration c = fit_samples(readings(device, dirs, sigma, 32), Model::offset);
    const double predicted = sigma * std::sqrt(inv_zz / kN);
    EXPECT_NEAR(c.uncertainty.offset_std[2], predicted, kSigmas * predicted / std::sqrt(2.0 * kN))
        << "offset z 1σ for target " << target_pct << " %";
    EXPECT_GE(c.coverage.fraction, 0.25) << reasons_of(c);
    EXPECT_LT(c.uncertainty.field_std, 0.5 * 0.01 * c.field_strength) << "F must stay determined";
    if (target_pct < 1.0)
      EXPECT_TRUE(accepted(c)) << "offset 1σ ≈ " << target_pct << " % of F";
    else
      EXPECT_TRUE(refused_only_for(c, Reason::uncertainty_too_high))
          << "offset 1σ ≈ " << target_pct << " % of F";
  }
}

// -------------------------------------------------------------------------- sample count -----

// kMinAcceptSamples = 100: 99 samples are refused for that alone, 100 are accepted (uniform
// directions, σ = 0.4 µT: offset 1σ 0.4·√(3/100) = 0.07 µT, far inside every other limit).
TEST(Thresholds, SampleCountLimitBothSides) {
  for (const std::size_t n : {99u, 100u}) {
    const Calibration c = fit_samples(readings(isotropic(), uniform_directions(n, 41), 0.4, 42));
    if (n >= 100)
      EXPECT_TRUE(accepted(c)) << n << " samples";
    else
      EXPECT_TRUE(refused_only_for(c, Reason::too_few_samples)) << n << " samples";
  }
}

// -------------------------------------------------------------------------- plausibility -----

// Earth's field bounds (15–100 µT, no reference field): F = 14 and 16 µT, 95 and 105 µT, noise
// 0.8 % of F (σ_F = σ/√N: 0.04 % of F at N = 500, so each F is far from the bound it tests). The
// same in Gauss (0.14 / 0.16 G) checks that the bound is applied in µT.
TEST(Thresholds, EarthFieldBoundsBothSides) {
  struct Case {
    double field_ut;
    Unit unit;
    bool plausible;
  };
  for (const Case& k : {Case{14, Unit::microtesla, false}, Case{16, Unit::microtesla, true},
                        Case{95, Unit::microtesla, true}, Case{105, Unit::microtesla, false},
                        Case{14, Unit::gauss, false}, Case{16, Unit::gauss, true}}) {
    const double scale = k.unit == Unit::gauss ? 0.01 : 1.0;  // G per µT
    sim::Device device = isotropic(k.field_ut * scale);
    for (double& b : device.offset) b *= scale;
    const Calibration c =
        fit_samples(readings(device, uniform_directions(500, 51), 0.008 * device.field, 52),
                    Model::automatic, k.unit);
    const std::string what =
        std::to_string(k.field_ut) + " µT as " + std::string(to_string(k.unit));
    if (k.plausible)
      EXPECT_TRUE(accepted(c)) << what;
    else
      EXPECT_TRUE(refused_only_for(c, Reason::implausible_field)) << what;
  }
}

// Reference field ratio (kMaxFieldRatio = 1.5 either way): F / reference = 1.45 and 1/1.45 pass,
// 1.55 and 1/1.55 fail. F is known to 0.04 % (as above), ≪ the 3 % distance to the bound.
TEST(Thresholds, ReferenceFieldRatioBothSides) {
  const sim::Device device = isotropic();
  const std::vector<Vec3> samples = readings(device, uniform_directions(500, 61), 0.4, 62);
  for (const double ratio : {1.45, 1.55, 1.0 / 1.45, 1.0 / 1.55}) {
    const Calibration c =
        fit_samples(samples, Model::automatic, Unit::microtesla, device.field / ratio);
    if (ratio < 1.5 && ratio > 1.0 / 1.5)
      EXPECT_TRUE(accepted(c)) << "F/reference " << ratio;
    else
      EXPECT_TRUE(refused_only_for(c, Reason::implausible_field)) << "F/reference " << ratio;
  }
}

// kMaxAxisRatio = 3: an axis-aligned soft iron with gains 1.6 / 1 / (1.6/2.8) has a largest/
// smallest radius ratio of 2.8 (passes); 1.6 / 1 / 0.5 has 3.2 (fails). The radii of the fitted
// ellipsoid are |h|·eig(S); their 1σ at N = 1,000 and σ = 0.3 µT is ≈ 0.03 µT, so the fitted ratio
// is within 0.2 % of the truth (checked below) and cannot cross the bound by chance.
TEST(Thresholds, SoftIronAxisRatioBothSides) {
  for (const double ratio : {2.8, 3.2}) {
    sim::Device device = isotropic();
    device.soft_iron[0][0] = 1.6;
    device.soft_iron[2][2] = 1.6 / ratio;
    const Calibration c = fit_samples(readings(device, uniform_directions(1000, 71), 0.3, 72));
    EXPECT_NEAR(c.radii[0] / c.radii[2], ratio, 0.002 * ratio);
    if (ratio < 3.0)
      EXPECT_TRUE(accepted(c)) << "axis ratio " << ratio;
    else
      EXPECT_TRUE(refused_only_for(c, Reason::implausible_soft_iron)) << "axis ratio " << ratio;
  }
}

// -------------------------------------------------------------------------- geometry ---------

// kMinThicknessRatio = 0.1 (rms spread normal to the samples' best plane / largest rms spread):
// directions in the band |z| ≤ h, z uniform. The raw scatter has variance F²h²/3 + σ² along z and
// F²(1 − h²/3)/2 + σ² in the plane, so thickness = √((F²h²/3 + σ²)/(F²(1 − h²/3)/2 + σ²)); h is
// solved for thickness 0.08 and 0.12 (20 % either side; the realised scatter of N = 2,000 uniform
// z has relative error √(0.8/N) = 2 %). The band covers only ring 4 of the cells, so both are
// refused for coverage; only the thin one may also be degenerate_geometry.
TEST(Thresholds, PlanarThicknessLimitBothSides) {
  constexpr double kF = 50.0, kSigma = 0.4;
  for (const double thickness : {0.08, 0.12}) {
    // Solve t² = (F²h²/3 + σ²)/(F²(1 − h²/3)/2 + σ²) for h².
    const double t2 = thickness * thickness, s2 = kSigma * kSigma, f2 = kF * kF;
    const double h2 = (t2 * (f2 / 2 + s2) - s2) / (f2 / 3 + t2 * f2 / 6);
    const Calibration c =
        fit_samples(readings(isotropic(kF),
                             zone_directions(2000, -std::sqrt(h2), std::sqrt(h2), 81), kSigma, 82),
                    Model::offset);
    EXPECT_TRUE(has(c, Reason::insufficient_coverage)) << reasons_of(c);
    if (thickness >= 0.1)
      EXPECT_FALSE(has(c, Reason::degenerate_geometry))
          << "thickness " << thickness << ": " << reasons_of(c);
    else
      EXPECT_TRUE(has(c, Reason::degenerate_geometry))
          << "thickness " << thickness << ": " << reasons_of(c);
  }
}

// -------------------------------------------------------------------------- model choice -----

// kBicMargin = 10: with `auto`, a richer model replaces a simpler one only when it lowers the BIC
// by more than 10 ("very strong" evidence), so a small, real axis-gain difference is kept as
// `offset` until the data prove it. The BIC gap each recording gives is measured here by fitting
// both models explicitly (BIC = n·ln(RSS/n) + p·ln n from each fit's rmse and samples_used, all N
// samples); auto must then choose `diagonal` exactly when that gap exceeds 10. Gaps within 2 of the
// margin are not judged (auto's own fits may differ from the explicit ones by a fraction of a BIC
// unit); the sweep must contain gaps on both sides, including some in (0, 10), where "any BIC
// gain" and "strong evidence" disagree. A sensor with x gain 1 + ε, N = 3,000, σ = 0.4 µT: the
// gap grows as ε², from noise level (≈ −15 = −2·ln N + χ²₂) at ε = 0 to ≈ 55 at ε = 0.004.
double bic(const Calibration& c, int parameters) {
  const double n = double(c.samples_used);
  return n * std::log(c.rmse * c.rmse) + parameters * std::log(n);
}

TEST(Thresholds, RicherModelNeedsStrongEvidence) {
  constexpr double kMargin = 10.0, kUnjudged = 2.0;
  int below = 0, above = 0;
  for (const double epsilon :
       {0.0, 0.0008, 0.0012, 0.0016, 0.0018, 0.002, 0.0022, 0.0024, 0.003, 0.004}) {
    sim::Device device = isotropic();
    device.soft_iron[0][0] = 1.0 + epsilon;
    const std::vector<Vec3> samples = readings(device, uniform_directions(3000, 91), 0.4, 92);
    const double gap =
        bic(fit_samples(samples, Model::offset), 4) - bic(fit_samples(samples, Model::diagonal), 6);
    const Calibration automatic = fit_samples(samples);
    std::printf("x gain 1 + %.4f: BIC gap offset − diagonal %.1f, auto chose %s\n", epsilon, gap,
                std::string(to_string(automatic.model)).c_str());
    if (std::fabs(gap - kMargin) < kUnjudged) continue;
    if (gap > kMargin) {
      ++above;
      EXPECT_EQ(automatic.model, Model::diagonal)
          << "gap " << gap << ": " << automatic.model_reason;
    } else {
      below += gap > 0.0;
      EXPECT_EQ(automatic.model, Model::offset) << "gap " << gap << ": " << automatic.model_reason;
    }
  }
  EXPECT_GE(below, 1) << "no recording had a BIC gain the margin must ignore";
  EXPECT_GE(above, 1) << "no recording had strong evidence for the richer model";
}

// -------------------------------------------------------------------------- outliers ---------

// Robust rejection (Tukey's biweight, c = 4.685): a sample whose residual exceeds 4.685 robust σ
// gets weight 0 and is reported as an outlier; below it, it is kept. N = 3,000 clean samples
// (σ = 0.4 µT, uniform directions, no soft iron) with two groups of 50 pushed radially: by 8σ
// (their residual 8σ + n exceeds 4.685σ unless n < −3.3σ: P = 5e-4 each) and by 2σ (exceeds only
// if n > 2.685σ: P = 0.4 %, 0.2 of 50 expected). So ≥ 48 of the first and ≤ 3 of the second group
// must be reported (binomial tails < 1e-4), and the clean samples' false rejections
// (2.8e-6 · 2,900 ≈ 0.01 expected) stay ≤ 3. σ̂ (1.4826·MAD) moves by the 3 % of displaced
// samples only a little (≈ 2 %), which the margins absorb.
TEST(Thresholds, OutlierRejectionAtTheTukeyLimitBothSides) {
  constexpr std::size_t kN = 3000, kGroup = 50;
  constexpr double kSigma = 0.4;
  const sim::Device device = isotropic();
  const std::vector<Vec3> dirs = uniform_directions(kN, 101);
  std::vector<Vec3> samples = readings(device, dirs, kSigma, 102);
  std::set<std::size_t> far, near;
  for (std::size_t k = 0; k < kGroup; ++k) {
    const std::size_t i = 7 + 60 * k, j = 37 + 60 * k;  // spread over the recording
    far.insert(i);
    near.insert(j);
    for (int a = 0; a < 3; ++a) {
      samples[i][a] += 8.0 * kSigma * dirs[i][a];
      samples[j][a] += 2.0 * kSigma * dirs[j][a];
    }
  }
  const Calibration c = fit_samples(samples, Model::offset);
  std::size_t far_rejected = 0, near_rejected = 0, clean_rejected = 0;
  for (std::size_t i : c.outliers) {
    if (far.count(i))
      ++far_rejected;
    else if (near.count(i))
      ++near_rejected;
    else
      ++clean_rejected;
  }
  std::printf("rejected: %zu of %zu at 8σ, %zu of %zu at 2σ, %zu clean\n", far_rejected, kGroup,
              near_rejected, kGroup, clean_rejected);
  EXPECT_GE(far_rejected, kGroup - 2);
  EXPECT_LE(near_rejected, 3u);
  EXPECT_LE(clean_rejected, 3u);
  EXPECT_EQ(c.samples_used, kN - c.outliers.size());
}

}  // namespace
}  // namespace magcal
