// Engine tests against the seeded simulator (tests/support): ground truth is known, tolerances
// follow from the noise σ and N, never from the engine's own output.
//
// Reference precision used below (derivation). For the offset-only model with directions u_i
// spread uniformly over the sphere, the residual of sample i is r_i ≈ u_i·(x_i − b) − F, so
// ∂r/∂b = −u_i and JᵀJ = Σ u_i u_iᵀ ≈ (N/3)·I: the ML offset has per-axis 1σ = σ·√(3/N).
// The soft-iron parameters are almost uncorrelated with b under uniform coverage, so the same
// figure holds for the full model to within a few per cent. A test bound of kSigmas = 5 such σ
// per axis fails by chance with probability ≈ 6e-7 per axis. Trajectories with poorer geometry use
// the fit's own predicted 1σ, which Uncertainty.* checks against a Monte-Carlo spread for them.
//
// Radii (full model, uniform coverage): changing semi-axis k by δa moves the surface point seen in
// direction u radially by δa·u_k², uncorrelated with the offset and rotation terms (odd moments of
// u vanish), so JᵀJ/N = E[u_j²u_k²] = (1 + 2δ_jk)/15 and var(a_k) = σ²/N·15·[(J + 2I)⁻¹]_kk
// = 6σ²/N: the radii's 1σ is σ·√(6/N). The fitted radius is also biased by ≈ σ²/F (the mean of
// |F·u + n| − F, as for F itself).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <numeric>
#include <random>

#include "magcal/fit.hpp"
#include "magcal/sim.hpp"

namespace magcal {
namespace {

constexpr double kSigmas = 5.0;
constexpr double kDegree = std::numbers::pi / 180.0;

Calibration fit_ok(const sim::SimData& d, Model model = Model::automatic, bool robust = true,
                   Unit unit = Unit::microtesla) {
  FitRequest rq;
  rq.samples = d.raw;
  rq.model = model;
  rq.unit = unit;
  rq.options.robust = robust;
  FitResult r = fit(rq);
  if (auto* e = std::get_if<FitError>(&r)) ADD_FAILURE() << "unexpected FitError: " << e->detail;
  return std::holds_alternative<Calibration>(r) ? std::get<Calibration>(r) : Calibration{};
}

double max_offset_error(const Calibration& c, const sim::SimData& d) {
  double e = 0.0;
  for (int k = 0; k < 3; ++k) e = std::max(e, std::fabs(c.offset[k] - d.true_offset[k]));
  return e;
}

bool has(const Calibration& c, Reason r) {
  return std::find(c.reasons.begin(), c.reasons.end(), r) != c.reasons.end();
}

sim::SimData make(sim::Trajectory t, std::size_t n, double noise, std::uint64_t seed = 1,
                  const sim::Device& dev = sim::Device{}) {
  sim::Options o;
  o.trajectory = t;
  o.samples = n;
  o.noise = noise;
  o.seed = seed;
  return sim::simulate(dev, o);
}

sim::Device no_soft_iron() {
  sim::Device d;
  d.soft_iron = {{{1, 0, 0}, {0, 1, 0}, {0, 0, 1}}};
  return d;
}

// ------------------------------------------------------------------ simulator sanity ---------

// Exact algebra (A·S·h = F·ĥ): only floating-point rounding (≈ 1e-16 relative per operation)
// separates the two sides, so 1e-9 is a rounding bound with room for a few hundred operations.
TEST(Simulator, TruthMapsCleanReadingsOntoTheSphere) {
  const auto d = make(sim::Trajectory::random_orientations, 200, 0.4);
  for (const Vec3& x : d.clean_raw) {
    Vec3 c{};
    for (int r = 0; r < 3; ++r)
      for (int k = 0; k < 3; ++k) c[r] += d.true_soft_iron[r][k] * (x[k] - d.true_offset[k]);
    EXPECT_NEAR(std::hypot(c[0], c[1], c[2]), d.true_field, 1e-9 * d.true_field);
  }
  EXPECT_NEAR(sim::rms_heading_error_deg(d, d.true_soft_iron, d.true_offset), 0.0, 1e-9);
}

TEST(Simulator, DriftingDeviceMovesLinearly) {
  sim::DriftingDevice dev{sim::Device{}, {0.5, -1.0, 0.0}};
  EXPECT_DOUBLE_EQ(sim::device_at(dev, 4.0).offset[0], sim::Device{}.offset[0] + 2.0);
  EXPECT_DOUBLE_EQ(sim::device_at(dev, 4.0).offset[1], sim::Device{}.offset[1] - 4.0);
  sim::Options o;
  const double times[] = {0.0, 1.0, 2.0};
  const auto s = sim::simulate_sessions(dev, o, times);
  ASSERT_EQ(s.size(), 3u);
  EXPECT_DOUBLE_EQ(s[2].true_offset[1] - s[0].true_offset[1], -2.0);
}

// ------------------------------------------------------------------ validation --------------

TEST(Validation, NonFiniteNamesTheSample) {
  auto d = make(sim::Trajectory::random_orientations, 50, 0.4);
  d.raw[17][1] = std::nan("");
  FitRequest rq;
  rq.samples = d.raw;
  const FitResult r = fit(rq);
  ASSERT_TRUE(std::holds_alternative<FitError>(r));
  EXPECT_EQ(std::get<FitError>(r).code, FitErrorCode::non_finite);
  EXPECT_EQ(std::get<FitError>(r).index, std::optional<std::size_t>(17));
  d.raw[17][1] = INFINITY;
  EXPECT_EQ(std::get<FitError>(fit(rq)).code, FitErrorCode::non_finite);
}

TEST(Validation, TooFewSamplesForTheModel) {
  const auto d = make(sim::Trajectory::random_orientations, 9, 0.4);
  FitRequest rq;
  rq.samples = d.raw;
  rq.model = Model::full;  // 9 parameters need ≥ 10 samples
  const FitResult r = fit(rq);
  ASSERT_TRUE(std::holds_alternative<FitError>(r));
  EXPECT_EQ(std::get<FitError>(r).code, FitErrorCode::too_few_samples);
  rq.model = Model::offset;  // 4 parameters: fits, but is refused for acceptance
  const FitResult ok = fit(rq);
  ASSERT_TRUE(std::holds_alternative<Calibration>(ok));
  EXPECT_FALSE(std::get<Calibration>(ok).accepted);
  EXPECT_TRUE(has(std::get<Calibration>(ok), Reason::too_few_samples));
  rq.samples = {};
  EXPECT_EQ(std::get<FitError>(fit(rq)).code, FitErrorCode::too_few_samples);
}

TEST(Validation, IdenticalAndCollinearSamples) {
  std::vector<Vec3> same(100, Vec3{3000.0, -20.0, 41.5});
  FitRequest rq;
  rq.samples = same;
  EXPECT_EQ(std::get<FitError>(fit(rq)).code, FitErrorCode::degenerate_samples);
  std::vector<Vec3> line;
  for (int i = 0; i < 100; ++i) line.push_back({1.0 + i, 2.0 + 2 * i, -3.0 * i});
  rq.samples = line;
  EXPECT_EQ(std::get<FitError>(fit(rq)).code, FitErrorCode::degenerate_samples);
}

TEST(Validation, InvalidReferenceField) {
  const auto d = make(sim::Trajectory::random_orientations, 100, 0.4);
  FitRequest rq;
  rq.samples = d.raw;
  for (double bad : {0.0, -50.0, double(NAN), double(INFINITY)}) {
    rq.options.reference_field = bad;
    EXPECT_EQ(std::get<FitError>(fit(rq)).code, FitErrorCode::invalid_option) << bad;
  }
}

TEST(Names, RoundTrip) {
  for (Unit u : {Unit::microtesla, Unit::nanotesla, Unit::milligauss, Unit::gauss, Unit::counts})
    EXPECT_EQ(parse_unit(to_string(u)), u);
  for (Model m : {Model::offset, Model::diagonal, Model::full, Model::automatic})
    EXPECT_EQ(parse_model(to_string(m)), m);
  EXPECT_EQ(to_string(Model::automatic), "auto");
  EXPECT_EQ(to_string(Reason::insufficient_coverage), "insufficient_coverage");
  EXPECT_EQ(parse_reason("uncertainty_too_high"), Reason::uncertainty_too_high);
  EXPECT_FALSE(parse_unit("tesla").has_value());
  EXPECT_EQ(microtesla_per_unit(Unit::gauss), 100.0);
  EXPECT_FALSE(microtesla_per_unit(Unit::counts).has_value());
}

// ------------------------------------------------------------------ coverage map ------------

TEST(CoverageMap, CellsAreStableAndEqualArea) {
  const auto centres = coverage_cell_centres();
  ASSERT_EQ(int(centres.size()), kCoverageCellCount);
  for (int k = 0; k < kCoverageCellCount; ++k) EXPECT_EQ(coverage_cell_index(centres[k]), k);
  EXPECT_EQ(coverage_cell_index({0, 0, 1}), 0);
  EXPECT_EQ(coverage_cell_index({0, 0, -1}), 97);
  EXPECT_EQ(coverage_cell_index({0, 0, 0}), -1);
  // Equal area: uniform directions fill every cell with ≈ N/100 (binomial σ = √(N·0.01·0.99)).
  const auto d = make(sim::Trajectory::random_orientations, 100000, 0.0);
  std::vector<int> count(kCoverageCellCount, 0);
  for (const Vec3& u : d.body_direction) ++count[coverage_cell_index(u)];
  const double expected = 1000.0, sd = std::sqrt(100000 * 0.01 * 0.99);
  for (int k = 0; k < kCoverageCellCount; ++k)
    EXPECT_NEAR(count[k], expected, kSigmas * sd) << "cell " << k;
}

// The cell index avoids atan2 (a fast octant guess settled by exact cross products). It must be
// the textbook definition: ring by z between 1 − 2C/100 boundaries, sector ⌊φ·n/2π⌋ with
// φ = atan2(y, x) ∈ [0, 2π). Directions within 1e-9 rad of a boundary may go either way (the two
// computations round differently there); none of 200,000 random ones may disagree otherwise.
TEST(CoverageMap, CellIndexIsTheTextbookDefinition) {
  constexpr int kRings[9] = {3, 9, 14, 16, 16, 16, 14, 9, 3};
  std::mt19937_64 rng(7);
  std::normal_distribution<double> normal;
  int disagreements = 0;
  for (int trial = 0; trial < 200000; ++trial) {
    const Vec3 u = {normal(rng), normal(rng), normal(rng)};
    const double len = std::sqrt(u[0] * u[0] + u[1] * u[1] + u[2] * u[2]);
    const double z = u[2] / len;
    int ring = 0, first = 0;
    while (ring < 8 && z < 1.0 - 2.0 * (first + kRings[ring]) / 100.0) first += kRings[ring++];
    double phi = std::atan2(u[1], u[0]);
    if (phi < 0) phi += 2 * std::numbers::pi;
    const double position = phi / (2 * std::numbers::pi) * kRings[ring];
    const int sector = std::min(int(position), kRings[ring] - 1);
    const double to_edge =
        std::min(position - std::floor(position), std::ceil(position) - position);
    const bool near_edge = to_edge * 2 * std::numbers::pi / kRings[ring] < 1e-9 ||
                           std::fabs(z - (1.0 - 2.0 * first / 100.0)) < 1e-12;
    if (coverage_cell_index(u) != first + sector && !near_edge) ++disagreements;
  }
  EXPECT_EQ(disagreements, 0);
}

// ------------------------------------------------------------------ accuracy ----------------

TEST(Accuracy, RandomOrientationsFullModel) {
  const double sigma = 0.4;
  const std::size_t n = 3000;
  const auto d = make(sim::Trajectory::random_orientations, n, sigma, 3);
  const Calibration c = fit_ok(d, Model::full);
  EXPECT_TRUE(c.accepted);
  EXPECT_TRUE(c.converged);
  EXPECT_LE(max_offset_error(c, d), kSigmas * sigma * std::sqrt(3.0 / n));
  // F: residuals are radial, ∂r/∂F = −1, so var F ≈ σ²/N (plus σ²/F bias of the |·|, ≪ 1σ here).
  EXPECT_NEAR(c.field_strength, d.true_field,
              kSigmas * sigma / std::sqrt(double(n)) + sigma * sigma / d.true_field);
  for (int k = 0; k < 3; ++k)
    EXPECT_NEAR(c.radii[k], d.true_radii[k],
                kSigmas * sigma * std::sqrt(6.0 / n) + sigma * sigma / d.true_field)
        << "radius " << k;
  // Heading: an offset error δ tilts headings by ≈ δ/(F cos I) rad; with δ ≤ 5σ√(3/N) = 0.063 µT
  // and F cos I = 25 µT that is ≤ 0.15°.
  EXPECT_LE(sim::rms_heading_error_deg(d, c.soft_iron, c.offset), 0.15);
  // 3,000 uniform directions leave a given cell (1 % of the sphere) empty with probability
  // 0.99^3000 ≈ 8e-14: every cell holds samples; 0.95 allows for none of that to matter.
  EXPECT_GE(c.coverage.fraction, 0.95);
  EXPECT_NEAR(c.coverage.direction_eigenvalues[0] + c.coverage.direction_eigenvalues[1] +
                  c.coverage.direction_eigenvalues[2],
              1.0, 1e-9);
}

TEST(Accuracy, ThreeAxisRotationsAreAcceptedWithTheFullModel) {
  // One 360° turn about each body axis, ~300 samples, realistic noise. Three circles of directions
  // determine b less evenly than a tumble; the bound is kSigmas of the fit's own predicted 1σ per
  // axis, whose honesty on this very trajectory
  // Uncertainty.PredictedSigmaMatchesMonteCarloSpreadForThreeAxisRotations checks.
  // Heading: sample i (body → world R_i) turns an offset error δb into a heading error
  // (R_iᵀe)·δb/(F cos I), e = east, so over the recording E[rms²] = tr(M·C_b)/(F cos I)² with
  // M = mean (R_iᵀe)(R_iᵀe)ᵀ and C_b the predicted offset covariance; a soft-iron error tilts
  // directions by about the radii's relative 1σ, |σ_r|/F, i.e. headings by that over cos I.
  // Bound: kSigmas times their root sum of squares.
  for (double sigma : {0.3, 0.5}) {
    for (std::uint64_t seed : {1u, 2u, 3u}) {
      const auto d = make(sim::Trajectory::axis_rotations, 300, sigma, seed);
      const Calibration c = fit_ok(d);
      EXPECT_TRUE(c.accepted) << "σ=" << sigma << " seed " << seed << ": " << c.model_reason;
      EXPECT_EQ(c.model, Model::full) << c.model_reason;
      for (int k = 0; k < 3; ++k)
        EXPECT_NEAR(c.offset[k], d.true_offset[k], kSigmas * c.uncertainty.offset_std[k])
            << "axis " << k << " σ=" << sigma << " seed " << seed;
      double m[3][3] = {};
      for (const Mat3& r : d.orientation)
        for (int j = 0; j < 3; ++j)
          for (int k = 0; k < 3; ++k) m[j][k] += r[1][j] * r[1][k] / double(d.orientation.size());
      double offset_part = 0.0;  // tr(M·C_b)
      for (int j = 0; j < 3; ++j)
        for (int k = 0; k < 3; ++k) offset_part += m[j][k] * c.uncertainty.offset_cov[k][j];
      const double horizontal = d.true_field * std::cos(sim::Device{}.inclination_deg * kDegree);
      const double radii_part = std::hypot(c.uncertainty.radii_std[0], c.uncertainty.radii_std[1],
                                           c.uncertainty.radii_std[2]) /
                                d.true_field / std::cos(sim::Device{}.inclination_deg * kDegree);
      const double expected_rad = std::hypot(std::sqrt(offset_part) / horizontal, radii_part);
      const double heading = sim::rms_heading_error_deg(d, c.soft_iron, c.offset);
      std::printf("three-axis σ=%.1f seed %d: heading RMS %.3f°, predicted 1σ %.3f°\n", sigma,
                  int(seed), heading, expected_rad / kDegree);
      EXPECT_LE(heading, kSigmas * expected_rad / kDegree) << "σ=" << sigma << " seed " << seed;
    }
  }
}

TEST(Accuracy, HighNoiseStaysUnbiasedButIsRefused) {
  const double sigma = 3.0;
  const std::size_t n = 3000;
  const auto d = make(sim::Trajectory::random_orientations, n, sigma, 5);
  const Calibration c = fit_ok(d);
  EXPECT_LE(max_offset_error(c, d), kSigmas * sigma * std::sqrt(3.0 / n));
  // rms residual ≈ σ = 6 % of F: above the 3 % acceptance limit. Precisely: the radial part of the
  // calibrated noise A·n, averaged over uniform directions, has variance σ²·tr(AAᵀ)/3, and the
  // curvature term adds a factor √(1 + σ²/F²) (verdict_test.cpp's header); the estimate's relative
  // 1σ is 1/√(2N).
  EXPECT_FALSE(c.accepted);
  EXPECT_TRUE(has(c, Reason::residual_too_high));
  double trace = 0.0;
  for (int r = 0; r < 3; ++r)
    for (int k = 0; k < 3; ++k) trace += d.true_soft_iron[r][k] * d.true_soft_iron[r][k];
  const double expected = sigma * std::sqrt(trace / 3.0) *
                          std::sqrt(1.0 + sigma * sigma / (d.true_field * d.true_field));
  EXPECT_NEAR(c.rmse, expected, kSigmas * expected / std::sqrt(2.0 * n));
}

TEST(Accuracy, QuantisedCounts) {
  // 1-count steps at 6.67 counts/µT (0.15 µT) add uniform noise of σ_q = q/√12 = 0.043 µT.
  sim::Options o;
  o.samples = 1000;
  o.noise = 0.3;
  o.unit = Unit::counts;
  o.quantum = 1.0;
  o.seed = 9;
  const auto d = sim::simulate(sim::Device{}, o);
  const double sigma = std::hypot(0.3, 0.15 / std::sqrt(12.0)) * o.counts_per_microtesla;
  const Calibration c = fit_ok(d, Model::automatic, true, Unit::counts);
  EXPECT_TRUE(c.accepted) << c.model_reason;
  EXPECT_LE(max_offset_error(c, d), kSigmas * sigma * std::sqrt(3.0 / 1000));
}

TEST(Accuracy, UnitsGiveTheSameCalibration) {
  // Same recording in five units (counts with an ADC offset of thousands): once converted back to
  // µT every result must agree to rounding, proving the internal normalisation. No noise enters:
  // the inputs differ by an exact scale and shift, so the normalised problems are the same up to
  // the conversion's rounding and the solver takes the same steps; results then differ by that
  // rounding times the problem's conditioning (well under 1e-9 of F). 1e-7 of F (1e-6 for the 1σ
  // and rmse_pct) is above that and below the solver's own resolution (it stops at a step of 1 %
  // of 1σ ≈ 6e-6 of F here), so a unit-dependent path through the solver would be caught.
  Calibration ref;
  for (Unit u : {Unit::microtesla, Unit::milligauss, Unit::gauss, Unit::nanotesla, Unit::counts}) {
    sim::Options o;
    o.samples = 500;
    o.seed = 11;
    o.unit = u;
    o.outlier_fraction = 0.05;
    const auto d = sim::simulate(sim::Device{}, o);
    const Calibration c = fit_ok(d, Model::automatic, true, u);
    const double k = d.unit_per_microtesla;
    const Vec3 extra = u == Unit::counts ? o.counts_offset : Vec3{0, 0, 0};
    if (u == Unit::microtesla) {
      ref = c;
      continue;
    }
    EXPECT_EQ(c.model, ref.model);
    EXPECT_EQ(c.outliers, ref.outliers) << to_string(u);
    for (int i = 0; i < 3; ++i) {
      EXPECT_NEAR((c.offset[i] - extra[i]) / k, ref.offset[i], 1e-7 * ref.field_strength);
      EXPECT_NEAR(c.uncertainty.offset_std[i] / k, ref.uncertainty.offset_std[i],
                  1e-6 * ref.uncertainty.offset_std[i]);
      for (int j = 0; j < 3; ++j) EXPECT_NEAR(c.soft_iron[i][j], ref.soft_iron[i][j], 1e-7);
    }
    EXPECT_NEAR(c.field_strength / k, ref.field_strength, 1e-7 * ref.field_strength);
    EXPECT_NEAR(c.rmse_pct, ref.rmse_pct, 1e-6);
  }
}

// ------------------------------------------------------------------ robustness --------------

TEST(Robust, FivePercentDisturbancesDoNotBendTheFit) {
  // Goal from the brief: heading error ≤ 0.2° RMS with 5 % outliers of 30–90 µT; a plain
  // least-squares fit of the same data must do clearly worse (it is pulled by the outliers).
  double robust_sum = 0.0, plain_sum = 0.0;
  const int seeds = 5;
  for (int s = 0; s < seeds; ++s) {
    sim::Options o;
    o.samples = 1000;
    o.noise = 0.4;
    o.outlier_fraction = 0.05;
    o.outlier_burst = 5;
    o.seed = 100 + s;
    const auto d = sim::simulate(sim::Device{}, o);
    const Calibration robust = fit_ok(d, Model::full, true);
    const Calibration plain = fit_ok(d, Model::full, false);
    const double hr = sim::rms_heading_error_deg(d, robust.soft_iron, robust.offset);
    const double hp = sim::rms_heading_error_deg(d, plain.soft_iron, plain.offset);
    EXPECT_LE(hr, 0.2) << "seed " << o.seed;
    robust_sum += hr;
    plain_sum += hp;
    // Every reported outlier index is valid, and most true disturbances are caught. A disturbance d
    // (|d| = m uniform in 30–90 µT, random direction θ to the field) changes |x| by
    // √(F² + 2Fm·cos θ + m²) − F, which stays inside the rejection band ±4.685σ = ±1.9 µT only for
    // cos θ in an interval of width 4·1.9·F/(2F·m) = 3.7/m: probability 1.9/m, 3.4 % averaged over
    // m. Disturbances come in 10 bursts of 5 sharing one d, so ≥ 3 bursts (15 samples) must be
    // missed to catch fewer than 80 %: C(10,3)·0.034³ ≈ 5e-3 per seed (seeds fixed). False
    // rejections of Gaussian samples beyond 4.685σ: 2.8e-6 · 950 ≈ 0.003 expected; 5 spare ones
    // allow for σ̂'s own 5 % error moving the band.
    std::size_t caught = 0;
    for (std::size_t i : d.outliers)
      caught += std::binary_search(robust.outliers.begin(), robust.outliers.end(), i);
    EXPECT_GE(double(caught), 0.8 * double(d.outliers.size()));
    EXPECT_LE(robust.outliers.size(), d.outliers.size() + 5);
    EXPECT_EQ(robust.samples_used, d.raw.size() - robust.outliers.size());
  }
  std::printf("heading RMS (mean of %d seeds): robust %.3f°, plain LS %.3f°\n", seeds,
              robust_sum / seeds, plain_sum / seeds);
  // Not a tolerance but the claim itself: robust fitting must matter. Least squares weighs every
  // disturbed sample (each 30–90 µT off, i.e. 75–225 σ) like a clean one and is pulled by them; the
  // robust fit gives them weight 0. The brief puts them at ≈ 3° against ≤ 0.2°; "clearly worse"
  // is taken as 3×.
  EXPECT_GT(plain_sum, 3.0 * robust_sum);
}

// ------------------------------------------------------------------ uncertainty -------------

// 50 seeds per trajectory: the empirical std of each offset component and radius must be within
// ±35 % of the mean predicted 1σ (the relative std of a 50-sample std estimate is 1/√(2·49) ≈ 10 %,
// so ±35 % is a 3.5σ band). For uniform coverage of a sensor without soft iron the prediction
// itself must be the analytic one of the header (offset σ·√(3/N), radii σ·√(6/N)) to ±5 %: its
// run-to-run spread (σ̂ to 1/√(2N) = 4 %, the directions' fourth moments to ≈ 8 %) averages down
// by √50 to ≈ 1.3 %, so that is a ≈ 4σ band. (With soft iron the residual is measured after
// calibration, and the figures move by about the axis gains' spread — ±8 % for the default device.)
// Without soft iron the three radii are equal, and reported sorted: each index is then an order
// statistic of three (the largest of three N(0, s²) has an s.d. of ≈ 0.75 s), so the Monte-Carlo
// comparison of the radii needs distinct radii (the default device's differ by ≥ 3.5 µT ≫ 0.06 µT).
void expect_honest_uncertainty(sim::Trajectory trajectory, Model model, bool analytic,
                               const sim::Device& device = sim::Device{},
                               bool radii_distinct = true) {
  constexpr int kRuns = 50;
  constexpr std::size_t kN = 300;
  constexpr double kNoise = 0.4;
  std::vector<std::array<double, 3>> off;
  std::array<double, 3> pred{}, pred_r{};
  std::vector<std::array<double, 3>> rad;
  for (int s = 0; s < kRuns; ++s) {
    const auto d = make(trajectory, kN, kNoise, 1000 + s, device);
    const Calibration c = fit_ok(d, model);
    off.push_back({c.offset[0], c.offset[1], c.offset[2]});
    rad.push_back({c.radii[0], c.radii[1], c.radii[2]});
    for (int k = 0; k < 3; ++k) {
      pred[k] += c.uncertainty.offset_std[k] / kRuns;
      pred_r[k] += c.uncertainty.radii_std[k] / kRuns;
    }
  }
  for (int k = 0; k < 3; ++k) {
    for (const auto* set : {&off, &rad}) {
      double mean = 0, var = 0;
      for (const auto& v : *set) mean += v[k] / kRuns;
      for (const auto& v : *set) var += (v[k] - mean) * (v[k] - mean) / (kRuns - 1);
      const double predicted = set == &off ? pred[k] : pred_r[k];
      std::printf("%s[%d]: empirical σ %.4f, predicted %.4f\n", set == &off ? "offset" : "radius",
                  k, std::sqrt(var), predicted);
      if (set == &off || radii_distinct) {
        EXPECT_NEAR(std::sqrt(var) / predicted, 1.0, 0.35);
      }
      if (analytic) {
        const double formula = kNoise * std::sqrt((set == &off ? 3.0 : 6.0) / kN);
        std::printf("  analytic %.4f (ratio %.3f)\n", formula, predicted / formula);
        EXPECT_NEAR(predicted / formula, 1.0, 0.05) << (set == &off ? "offset " : "radius ") << k;
      }
    }
  }
}

TEST(Uncertainty, PredictedSigmaMatchesMonteCarloSpread) {
  expect_honest_uncertainty(sim::Trajectory::random_orientations, Model::full, false);
}

TEST(Uncertainty, PredictedSigmaIsTheAnalyticOneForUniformCoverage) {
  expect_honest_uncertainty(sim::Trajectory::random_orientations, Model::full, true, no_soft_iron(),
                            /*radii_distinct=*/false);
}

TEST(Uncertainty, PredictedSigmaMatchesMonteCarloSpreadForThreeAxisRotations) {
  expect_honest_uncertainty(sim::Trajectory::axis_rotations, Model::automatic, false);
}

// ------------------------------------------------------------------ model choice ------------

// An isotropic sensor gets `offset`, one with axis gains x_gain, z_gain (no cross terms)
// `diagonal`: N samples of random orientations, σ = 0.4 µT, seeds `seed` and seed + 1.
void expect_simpler_models_kept(std::size_t n, std::uint64_t seed, double x_gain, double z_gain) {
  const auto iso = make(sim::Trajectory::random_orientations, n, 0.4, seed, no_soft_iron());
  EXPECT_EQ(fit_ok(iso).model, Model::offset) << "N=" << n << ": " << fit_ok(iso).model_reason;
  sim::Device diag = no_soft_iron();
  diag.soft_iron[0][0] = x_gain;
  diag.soft_iron[2][2] = z_gain;
  const auto dd = make(sim::Trajectory::random_orientations, n, 0.4, seed + 1, diag);
  EXPECT_EQ(fit_ok(dd).model, Model::diagonal) << "N=" << n << ": " << fit_ok(dd).model_reason;
}

TEST(ModelChoice, AutoTakesTheRichestModelTheDataSupport) {
  expect_simpler_models_kept(3000, 21, 1.08, 0.93);
  const auto full = make(sim::Trajectory::random_orientations, 3000, 0.4, 23);
  const Calibration c = fit_ok(full);
  EXPECT_EQ(c.model, Model::full);
  EXPECT_EQ(c.requested_model, Model::automatic);
  EXPECT_NE(c.model_reason.find("BIC"), std::string::npos) << c.model_reason;
}

// At large N the models are compared on all samples, not on the subsample's BIC extrapolated to
// N (which credits the richer model with N/n times the subsample's noise: past N ≈ 20,000 an
// isotropic sensor would get the full model). σ = 0.4 µT, 60,000 samples, seeded.
TEST(ModelChoice, LargeNIsotropicAndAxisAlignedSensorsKeepTheirSimplerModels) {
  expect_simpler_models_kept(60000, 41, 1.05, 0.96);
}

// With soft iron the full fit alone predicts how far behind the simpler models' BIC is (the Wald
// statistic of their constraints, fit.cpp kWaldSkipMargin), and they are then not fitted. The
// prediction is checked against the gap measured by fitting the diagonal model explicitly:
// BIC = n·ln(RSS/n) + p·ln n from each fit's rmse and samples_used (all N samples; the same unit,
// so the scale cancels). What must hold: a model that was skipped really trails by more than
// kBicMargin (10) — the choice is the one a full comparison makes — and the prediction
// n·ln(1 + W/(n − p)) − Δp·ln n matches the measured gap. The two differ only by the first-order
// step (RSS of the constrained fit ≈ RSS + W·σ̂²) and by the diagonal fit's own outlier rejection;
// measured: 119 vs 119, 496 vs 496, 1,233 vs 1,233, 3,334 vs 3,336 (the plain W − Δp·ln n
// overshot by 24 % at 1,233 and 84 % at 3,336: ln is not linear). The bound cannot be derived
// from the noise (the difference is the approximation's, not a sampling error); 10 % is 150× the
// largest measured difference (0.06 %) and still far inside what would change a decision: a
// skipped model trails by > 100 (kWaldSkipMargin) against a decision margin of 10.
double bic_of(const Calibration& c, int parameters) {
  const double n = double(c.samples_used);
  return n * std::log(c.rmse * c.rmse) + parameters * std::log(n);
}

double predicted_gap(const std::string& reason, const std::string& model) {
  const std::string key = model + " BIC ≈ ";
  const auto at = reason.find(key);
  return at == std::string::npos ? std::nan("") : std::atof(reason.c_str() + at + key.size());
}

TEST(ModelChoice, SimplerModelsFarBehindAreNotFittedAndThePredictedGapIsRight) {
  for (const double off_diagonal : {0.003, 0.006, 0.01, 0.02}) {
    sim::Device device = no_soft_iron();
    device.soft_iron[0][1] = device.soft_iron[1][0] = off_diagonal;
    device.soft_iron[1][2] = device.soft_iron[2][1] = -0.5 * off_diagonal;
    const auto d = make(sim::Trajectory::random_orientations, 3000, 0.4, 31, device);
    const Calibration automatic = fit_ok(d);
    const Calibration full = fit_ok(d, Model::full);
    const Calibration diagonal = fit_ok(d, Model::diagonal);
    ASSERT_EQ(automatic.model, Model::full) << automatic.model_reason;
    const double measured = bic_of(diagonal, 6) - bic_of(full, 9);
    const double predicted = predicted_gap(automatic.model_reason, "diagonal");
    std::printf("off-diagonal %.3f: diagonal BIC gap measured %.0f, predicted %.0f\n", off_diagonal,
                measured, predicted);
    const bool skipped = !std::isnan(predicted);
    if (skipped) {
      EXPECT_GT(measured, 10.0) << "skipped a model a full comparison might choose";
      EXPECT_NEAR(predicted / measured, 1.0, 0.10) << automatic.model_reason;
    }
    if (measured > 300) {
      EXPECT_TRUE(skipped) << automatic.model_reason;
    }
    // Skipping changes nothing reported: auto is the explicit full fit.
    EXPECT_EQ(automatic.offset, full.offset);
    EXPECT_EQ(automatic.soft_iron, full.soft_iron);
  }
}

// ------------------------------------------------------------------ partial coverage --------

// The rule: partial coverage never yields an accepted calibration that is wrong. "Wrong" here is
// a heading error above 1° RMS (what an uncalibrated 6 % soft iron already costs), or a full
// model that is a squeezed ellipsoid.
void expect_not_accepted_wrong(const sim::SimData& d, const Calibration& c, const char* what) {
  if (!c.accepted) {
    EXPECT_FALSE(c.reasons.empty()) << what;
    EXPECT_FALSE(c.notes.empty()) << what;
    return;
  }
  EXPECT_LE(sim::rms_heading_error_deg(d, c.soft_iron, c.offset), 1.0)
      << what << ": " << c.model_reason;
  EXPECT_LE(c.radii[0] / c.radii[2], 3.0) << what;  // kMaxAxisRatio
}

TEST(PartialCoverage, PlanarIsAlwaysRefused) {
  for (int axis = 0; axis < 3; ++axis) {
    for (const sim::Device& dev : {sim::Device{}, no_soft_iron()}) {
      sim::Options o;
      o.trajectory = sim::Trajectory::planar;
      o.planar_axis = axis;
      o.samples = 300;
      const auto d = sim::simulate(dev, o);
      for (Model m : {Model::automatic, Model::full, Model::offset}) {
        const Calibration c = fit_ok(d, m);
        EXPECT_FALSE(c.accepted) << "axis " << axis << " model " << to_string(m);
        EXPECT_TRUE(has(c, Reason::degenerate_geometry)) << "axis " << axis;
        EXPECT_NE(c.model, Model::full) << "a degenerate ellipsoid must not be returned";
      }
    }
  }
}

TEST(PartialCoverage, LevelOnlyAndShortFigureEight) {
  for (std::uint64_t seed = 1; seed <= 4; ++seed) {
    for (const sim::Device& dev : {sim::Device{}, no_soft_iron(), sim::random_device(seed)}) {
      for (sim::Trajectory t : {sim::Trajectory::level_only, sim::Trajectory::figure_eight}) {
        const auto d = make(t, 300, 0.4, seed, dev);
        for (Model m : {Model::automatic, Model::full}) {
          const Calibration c = fit_ok(d, m);
          expect_not_accepted_wrong(d, c, t == sim::Trajectory::level_only ? "level" : "figure-8");
          if (c.model != m) {
            EXPECT_FALSE(c.model_reason.empty());
          }
        }
      }
    }
  }
}

TEST(PartialCoverage, LevelOnlyWithoutSoftIronIsNeverWrong) {
  // A sensor without soft iron kept level (70° cap of directions). With few samples the full
  // ellipsoid is not identified and the engine must fall back (and say so) or refuse; with many
  // samples the cap may identify it. Either way an accepted result must be right.
  for (std::size_t n : {300u, 2000u}) {
    const auto d = make(sim::Trajectory::level_only, n, 0.3, 7, no_soft_iron());
    const Calibration c = fit_ok(d, Model::full);
    if (c.model != Model::full) {
      EXPECT_FALSE(c.notes.empty());
      EXPECT_NE(c.model_reason.find("fell back"), std::string::npos) << c.model_reason;
    }
    expect_not_accepted_wrong(d, c, "level, no soft iron");
  }
}

// ------------------------------------------------------------------ verdict -----------------

TEST(Verdict, ReferenceFieldAndPhysicalRange) {
  const auto d = make(sim::Trajectory::random_orientations, 500, 0.4);
  FitRequest rq;
  rq.samples = d.raw;
  rq.options.reference_field = 2.0 * d.true_field;
  Calibration c = std::get<Calibration>(fit(rq));
  EXPECT_TRUE(has(c, Reason::implausible_field));
  rq.options.reference_field = 1.1 * d.true_field;
  EXPECT_TRUE(std::get<Calibration>(fit(rq)).accepted);
  // 50 µT labelled as nT is 0.05 µT: implausible for Earth.
  rq.options.reference_field.reset();
  rq.unit = Unit::nanotesla;
  EXPECT_TRUE(has(std::get<Calibration>(fit(rq)), Reason::implausible_field));
  // Counts have no physical scale: no field check.
  rq.unit = Unit::counts;
  EXPECT_TRUE(std::get<Calibration>(fit(rq)).accepted);
}

// The note of an implausible field names the readings that would make it plausible: other
// physical units, and raw counts of common chips (no behaviour change: still refused).
TEST(Verdict, ImplausibleFieldNoteSuggestsTheUnit) {
  const auto d = make(sim::Trajectory::random_orientations, 500, 0.4);
  auto note_of = [](const Calibration& c) {
    std::string all;
    for (const std::string& n : c.notes) all += n + "\n";
    return all;
  };
  FitRequest rq;
  rq.samples = d.raw;
  rq.unit = Unit::nanotesla;  // µT numbers labelled nT: F ≈ 0.05 µT
  Calibration as_nt = std::get<Calibration>(fit(rq));
  ASSERT_TRUE(has(as_nt, Reason::implausible_field));
  EXPECT_NE(note_of(as_nt).find("plausible if the unit were uT"), std::string::npos)
      << note_of(as_nt);
  // AK8963 counts (0.15 µT each) sent as µT: F ≈ 333.
  constexpr double kAk8963MicroteslaPerCount = 0.15;
  std::vector<Vec3> scaled(d.raw.begin(), d.raw.end());
  for (auto& s : scaled)
    for (double& v : s) v /= kAk8963MicroteslaPerCount;
  rq.samples = scaled;
  rq.unit = Unit::microtesla;
  Calibration counts = std::get<Calibration>(fit(rq));
  ASSERT_TRUE(has(counts, Reason::implausible_field));
  EXPECT_FALSE(counts.accepted);
  EXPECT_NE(note_of(counts).find("raw counts of ~0.15 µT (AK8963 16-bit"), std::string::npos)
      << note_of(counts);
  EXPECT_NE(note_of(counts).find("send the unit counts"), std::string::npos) << note_of(counts);
  // A field no reading makes plausible (a strong magnet, 10⁶ times Earth's) gets no hint.
  for (auto& s : scaled)
    for (double& v : s) v *= 1e6;
  Calibration magnet = std::get<Calibration>(fit(rq));
  ASSERT_TRUE(has(magnet, Reason::implausible_field));
  EXPECT_EQ(note_of(magnet).find("plausible if"), std::string::npos) << note_of(magnet);
}

TEST(Verdict, ImplausibleSoftIron) {
  sim::Device dev = no_soft_iron();
  dev.soft_iron[0][0] = 1.8;
  dev.soft_iron[2][2] = 0.55;  // radius ratio 3.3 > kMaxAxisRatio 3
  const auto d = make(sim::Trajectory::random_orientations, 1000, 0.3, 4, dev);
  const Calibration c = fit_ok(d, Model::full);
  EXPECT_TRUE(has(c, Reason::implausible_soft_iron));
  // Radii 90 and 27.5 µT, each with 1σ ≈ σ·√(6/N) = 0.023 µT (header): the ratio's relative 1σ is
  // √((0.023/90)² + (0.023/27.5)²) = 8.8e-4.
  const double ratio = 1.8 / 0.55;
  const double ratio_sd = ratio * std::hypot(0.3 * std::sqrt(6.0 / 1000) / (50 * 1.8),
                                             0.3 * std::sqrt(6.0 / 1000) / (50 * 0.55));
  EXPECT_NEAR(c.radii[0] / c.radii[2], ratio, kSigmas * ratio_sd);
}

// ------------------------------------------------------------------ apply -------------------

TEST(Apply, MatchesTheModel) {
  const auto d = make(sim::Trajectory::random_orientations, 500, 0.2);
  const Calibration c = fit_ok(d);
  std::vector<Vec3> out(d.raw.size());
  apply(c.soft_iron, c.offset, d.raw, out);
  double sum = 0.0;
  for (std::size_t i = 0; i < out.size(); ++i) {
    const Vec3 one = apply(c, d.raw[i]);
    for (int k = 0; k < 3; ++k) EXPECT_DOUBLE_EQ(one[k], out[i][k]);
    const double r = std::hypot(out[i][0], out[i][1], out[i][2]) - c.field_strength;
    sum += r * r;
  }
  // The same residuals computed twice (here and in the engine): rounding only.
  EXPECT_NEAR(std::sqrt(sum / double(out.size())), c.rmse, 1e-9 * c.field_strength);
}

}  // namespace
}  // namespace magcal
