// Alignment tests against the simulator's accelerometer (tests/support/sim_imu): the mag→accel
// matrix, the dip and the heading error of a tilt-compensated compass are known, tolerances follow
// from the noise.
//
// Noise figures used below (derivation). Magnetometer σ = 0.5 µT on F = 50 µT: each sample's
// calibrated direction errs by σ/F = 0.010 rad per tangential axis; accelerometer σ_a = 3 mg:
// 0.003 rad. A sample's dip therefore scatters by σ_dip = √(0.010² + 0.003²) = 0.0104 rad = 0.60°
// (the simulator's dip residual, measured: 0.60°). A rotation error ω changes a dip by ω·e, e the
// east direction in the sensor frame, so the misalignment's information is n·cov(e)/σ_dip²: for
// uniformly random attitudes cov(e) = I/3 and 1,000 samples give 1σ = 0.60°·√(3/1000) = 0.033°
// per axis; the one-rotation-per-axis procedure (home yaw 35°) gives cov(e) eigenvalues ≈ 0.17,
// 0.29, 0.42, so 300 samples give 0.085°, 0.064°, 0.054°. The magnetometer fit's own errors add
// to those through the alignment; the joint step takes them out again in part. The engine's
// covariance accounts for all of it, so the accuracy tests compare the errors with the engine's
// own 1σ over many seeds (and check, separately, that this 1σ is honest), and the targets
// with that validated prediction.
//
// Statistics over seeds. For S seeds, the RMS over seeds of an error with k degrees of freedom
// (3 for a rotation) has relative sampling error ≈ 1/√(2kS); a ratio of two RMS figures of the
// same seeds is allowed three of those (plus the prediction's own ≈ 5 % error, from subsampling).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <limits>
#include <numbers>
#include <set>
#include <sstream>
#include <string>

#include "magcal/alignment.hpp"
#include "magcal/fit.hpp"
#include "magcal/sim_imu.hpp"

namespace magcal {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

bool has(const std::vector<Reason>& reasons, Reason r) {
  return std::find(reasons.begin(), reasons.end(), r) != reasons.end();
}

// "+y,+x,-z" for a signed permutation, written independently of the engine.
std::string words(const Mat3& map) {
  std::string out;
  for (int j = 0; j < 3; ++j)
    for (int k = 0; k < 3; ++k) {
      if (map[j][k] == 0.0) continue;
      if (!out.empty()) out += ',';
      out += map[j][k] > 0 ? '+' : '-';
      out += char('x' + k);
    }
  return out;
}

double det(const Mat3& m) {
  return m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) -
         m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0]) +
         m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
}

struct Case {
  sim::Trajectory trajectory = sim::Trajectory::random_orientations;
  std::size_t samples = 300;
  double noise = 0.5;
  std::uint64_t seed = 1;
  Mat3 map = sim::mpu9250_axis_map();
  double disturbed = 0.0;
  double moving = 0.0;
  double turned = 0.0;  // share of accelerometer readings turned by turn_deg
  double turn_deg = 0.0;
  sim::Device device{};
};

sim::ImuData make(const Case& c) {
  sim::ImuOptions o;
  o.mag.trajectory = c.trajectory;
  o.mag.samples = c.samples;
  o.mag.noise = c.noise;
  o.mag.seed = c.seed;
  o.accel.mag_to_accel = sim::mounted(c.map, c.seed);
  o.disturbed_fraction = c.disturbed;
  o.moving_fraction = c.moving;
  if (c.turned > 0.0) {
    o.turned_fraction = c.turned;
    o.turn_min_deg = o.turn_max_deg = c.turn_deg;
  }
  return sim::simulate_imu(c.device, o);
}

AlignedCalibration fit_both(const sim::ImuData& d, const AlignmentOptions& options = {}) {
  FitRequest rq;
  rq.samples = d.mag.raw;
  AlignedFitResult r = fit_aligned(rq, d.accel, options);
  if (auto* e = std::get_if<FitError>(&r)) ADD_FAILURE() << "unexpected FitError: " << e->detail;
  return std::holds_alternative<AlignedCalibration>(r) ? std::get<AlignedCalibration>(r)
                                                       : AlignedCalibration{};
}

double heading_error(const sim::Device& dev, const sim::ImuData& d, const Calibration& c,
                     const Alignment& a, std::uint64_t seed) {
  sim::CompassParameters p{c.soft_iron, c.offset, a.matrix};
  p.accel_offset = a.accel.offset;
  p.accel_scale = a.accel.scale;
  return sim::rms_compass_heading_error_deg(dev, d, p, 2000, seed);
}

double predicted_angle_rms(const Alignment& a) {
  double s = 0.0;
  for (double v : a.misalignment_angles_std_deg) s += v * v;
  return std::sqrt(s);
}

// ------------------------------------------------------------------ names and validation ----

TEST(AlignmentNames, WireNamesRoundTrip) {
  EXPECT_EQ(to_string(Reason::alignment_unobservable), "alignment_unobservable");
  EXPECT_EQ(to_string(Reason::inconsistent_dip), "inconsistent_dip");
  EXPECT_EQ(parse_reason("inconsistent_dip"), Reason::inconsistent_dip);
  EXPECT_EQ(parse_accel_convention("specific_force"), AccelConvention::specific_force);
  EXPECT_EQ(parse_accel_convention("gravity"), AccelConvention::gravity);
  EXPECT_EQ(to_string(AccelConvention::gravity), "gravity");
  EXPECT_EQ(parse_handedness("left"), Handedness::left);
  EXPECT_EQ(to_string(Handedness::right), "right");
  EXPECT_EQ(parse_hemisphere("south"), Hemisphere::south);
  EXPECT_FALSE(parse_accel_convention("up"));
}

TEST(AlignmentValidation, RefusesWhatCannotBeUsed) {
  const auto d = make({});
  FitRequest rq;
  rq.samples = d.mag.raw;
  const Calibration cal = std::get<Calibration>(fit(rq));

  std::vector<Vec3> short_accel(d.accel.begin(), d.accel.end() - 1);
  auto r = align(cal, d.mag.raw, short_accel);
  ASSERT_TRUE(std::holds_alternative<FitError>(r));
  EXPECT_EQ(std::get<FitError>(r).code, FitErrorCode::invalid_option);

  std::vector<Vec3> bad = d.accel;
  bad[17][2] = std::nan("");
  r = align(cal, d.mag.raw, bad);
  ASSERT_TRUE(std::holds_alternative<FitError>(r));
  EXPECT_EQ(std::get<FitError>(r).code, FitErrorCode::non_finite);
  EXPECT_EQ(std::get<FitError>(r).index, std::optional<std::size_t>(17));
  // An infinity (of either sign) is refused as a NaN is, and named by its index.
  bad = d.accel;
  bad[23][0] = -std::numeric_limits<double>::infinity();
  r = align(cal, d.mag.raw, bad);
  ASSERT_TRUE(std::holds_alternative<FitError>(r));
  EXPECT_EQ(std::get<FitError>(r).code, FitErrorCode::non_finite);
  EXPECT_EQ(std::get<FitError>(r).index, std::optional<std::size_t>(23));

  std::vector<Vec3> zeros(d.accel.size(), Vec3{0, 0, 0});
  r = align(cal, d.mag.raw, zeros);
  ASSERT_TRUE(std::holds_alternative<FitError>(r));
  EXPECT_EQ(std::get<FitError>(r).code, FitErrorCode::degenerate_samples);

  // A calibration of other samples: its outlier indices would point anywhere.
  std::vector<Vec3> fewer(d.mag.raw.begin(), d.mag.raw.end() - 10);
  std::vector<Vec3> fewer_accel(d.accel.begin(), d.accel.end() - 10);
  r = align(cal, fewer, fewer_accel);
  ASSERT_TRUE(std::holds_alternative<FitError>(r));
  EXPECT_EQ(std::get<FitError>(r).code, FitErrorCode::invalid_option);
}

// ------------------------------------------------------------------ (a) quasi-static --------

// The gate is |a| within 5 % of its median: a sample at 1.06 g is left out (its dip residual is
// NaN), one at 1.04 g is used.
TEST(AlignmentStatic, GateIsFivePercentOfTheMedian) {
  auto d = make({});
  for (int k = 0; k < 3; ++k) {
    d.accel[10][k] *= 1.06;
    d.accel[11][k] *= 1.04;
    d.accel[12][k] *= 0.94;
  }
  const Alignment a = fit_both(d).alignment;
  EXPECT_TRUE(std::isnan(a.dip_residuals_deg[10]));
  EXPECT_FALSE(std::isnan(a.dip_residuals_deg[11]));
  EXPECT_TRUE(std::isnan(a.dip_residuals_deg[12]));
  EXPECT_EQ(a.static_samples, d.mag.raw.size() - 2);
}

// The band is symmetric in |a|: a sample at 0.96 g (a still sensor whose low-gain axis points
// up) is used like the one at 1.04 g above. Squared norms are compared, so each limit must be
// squared: 0.95² = 0.9025 of the median |a|², not 0.95 (which would be |a| ≥ 0.975). The margin,
// 0.01 g from either limit, is 3.3 times the simulator's accelerometer noise (3 mg).
TEST(AlignmentStatic, LowerLimitIsFivePercentBelowTheMedianToo) {
  auto d = make({});
  for (int k = 0; k < 3; ++k) {
    d.accel[20][k] *= 0.96;
    d.accel[21][k] *= 0.94;
  }
  const Alignment a = fit_both(d).alignment;
  EXPECT_FALSE(std::isnan(a.dip_residuals_deg[20]));
  EXPECT_TRUE(std::isnan(a.dip_residuals_deg[21]));
  EXPECT_EQ(a.static_samples, d.mag.raw.size() - 1);
}

// Every quasi-static sample gets a dip residual and is either used or listed as rejected, with an
// even and with an odd number of them (the full-data pass takes the samples two at a time, one per
// SIMD lane, and an odd last one alone): no other sample has a residual, the listed ones are
// static, ascending, and the counts add up.
TEST(AlignmentStatic, EveryStaticSampleHasAResidualAndIsUsedOrListed) {
  Case c;
  c.disturbed = 0.15;  // some static samples are rejected by their dip
  const sim::ImuData d0 = make(c);
  sim::ImuData d1 = d0;
  const Alignment a0 = fit_both(d0).alignment;
  // The second recording has one quasi-static sample fewer: the other parity.
  const auto first_static = std::find_if(a0.dip_residuals_deg.begin(), a0.dip_residuals_deg.end(),
                                         [](double r) { return !std::isnan(r); });
  ASSERT_NE(first_static, a0.dip_residuals_deg.end());
  const std::size_t moved = std::size_t(first_static - a0.dip_residuals_deg.begin());
  for (int k = 0; k < 3; ++k) d1.accel[moved][k] *= 1.2;
  const Alignment a1 = fit_both(d1).alignment;
  EXPECT_EQ(a1.static_samples + 1, a0.static_samples);
  for (const Alignment* a : {&a0, &a1}) {
    std::size_t with_residual = 0;
    for (double r : a->dip_residuals_deg) with_residual += std::isnan(r) ? 0 : 1;
    EXPECT_EQ(with_residual, a->static_samples);
    EXPECT_EQ(a->samples_used + a->rejected.size(), a->static_samples);
    EXPECT_FALSE(a->rejected.empty());
    EXPECT_TRUE(std::is_sorted(a->rejected.begin(), a->rejected.end()));
    for (std::size_t i : a->rejected) EXPECT_FALSE(std::isnan(a->dip_residuals_deg[i])) << i;
  }
}

// Moving samples (20 %, 0.1–0.5 g of linear acceleration in bursts) are left out by the gate or
// rejected by their dip, and do not spoil the result: the heading error stays within the
// undisturbed one's sampling error. The bound: over 20 seeds the RMS heading error's relative
// sampling error is ≈ 1/√(2·20) = 16 %; the moving recording also has ≈ 15 % fewer usable samples
// (√(1/0.85) = 1.08): 1.08·(1 + 2·0.16) = 1.43.
TEST(AlignmentStatic, MovingSamplesDoNotSpoilTheAlignment) {
  double still = 0.0, moving = 0.0;
  constexpr int kSeeds = 20;
  for (int seed = 1; seed <= kSeeds; ++seed) {
    Case c;
    c.samples = 1000;
    c.seed = seed;
    const auto d0 = make(c);
    c.moving = 0.2;
    const auto d1 = make(c);
    const auto r0 = fit_both(d0), r1 = fit_both(d1);
    ASSERT_TRUE(r1.alignment.identified);
    const double h0 = heading_error(c.device, d0, r0.calibration, r0.alignment, 100 + seed);
    const double h1 = heading_error(c.device, d1, r1.calibration, r1.alignment, 100 + seed);
    still += h0 * h0;
    moving += h1 * h1;
  }
  EXPECT_LE(std::sqrt(moving / still), 1.43);
}

// ------------------------------------------------------------------ (b) axis map ------------

// Every one of the 48 signed axis permutations (24 proper, 24 with a reflection), each with its
// own 1–3° mounting error, is found on 300 random attitudes; the dip is positive (northern, the
// default hemisphere) so the sign rule picks the true map rather than its mirror image.
TEST(AlignmentAxisMap, FindsAllFortyEightSignedPermutations) {
  const std::vector<Mat3> maps = sim::signed_axis_maps();
  ASSERT_EQ(maps.size(), 48u);
  int k = 0;
  for (const Mat3& map : maps) {
    Case c;
    c.map = map;
    c.seed = 100 + k++;
    const auto d = make(c);
    const Alignment a = fit_both(d).alignment;
    EXPECT_EQ(a.axis_map, words(map)) << "map " << words(map);
    EXPECT_EQ(a.handedness, det(map) > 0 ? Handedness::right : Handedness::left);
    EXPECT_TRUE(a.identified) << words(map);
    EXPECT_LT(sim::rotation_angle_deg(a.matrix, d.accelerometer.mag_to_accel), 1.0);
  }
}

// S and −S fit equally (opposite handedness and dip): in the southern magnetic hemisphere the
// default (north) picks the mirror image; the stated handedness or hemisphere picks the truth.
TEST(AlignmentAxisMap, HandednessOrHemisphereResolvesTheMirrorImage) {
  Case c;
  c.device.inclination_deg = -55.0;
  const auto d = make(c);
  const Alignment by_default = fit_both(d).alignment;
  EXPECT_EQ(by_default.axis_map, "-y,-x,+z");  // the mirror of "+y,+x,-z"
  EXPECT_EQ(by_default.handedness, Handedness::left);
  EXPECT_GT(by_default.dip_deg, 0.0);

  AlignmentOptions hand;
  hand.handedness = Handedness::right;
  const Alignment by_hand = fit_both(d, hand).alignment;
  EXPECT_EQ(by_hand.axis_map, "+y,+x,-z");
  EXPECT_NEAR(by_hand.dip_deg, -55.0, 0.5);

  AlignmentOptions south;
  south.hemisphere = Hemisphere::south;
  EXPECT_EQ(fit_both(d, south).alignment.axis_map, "+y,+x,-z");
}

// Within 3° of the magnetic equator the dip's sign does not choose between S and −S (an
// uncalibrated accelerometer's scale errors bias the dip by ≈ 1°): without a stated handedness
// the alignment is not identified (alignment_unobservable); stated, the map is the true one. The
// dip here, 1.5°, is half the rule's limit, and its own 1σ (0.60°/√300 ≈ 0.035° on 300 samples)
// is far smaller: the sign is measured clearly, it is the rule that refuses to trust it.
TEST(AlignmentAxisMap, NearTheMagneticEquatorTheHandednessMustBeStated) {
  Case c;
  c.device.inclination_deg = 1.5;
  const auto d = make(c);
  const Alignment unstated = fit_both(d).alignment;
  EXPECT_FALSE(unstated.identified);
  EXPECT_TRUE(has(unstated.reasons, Reason::alignment_unobservable));
  AlignmentOptions hand;
  hand.handedness = Handedness::right;  // det(+y,+x,−z) = +1
  const Alignment stated = fit_both(d, hand).alignment;
  EXPECT_TRUE(stated.identified);
  EXPECT_EQ(stated.axis_map, "+y,+x,-z");
  EXPECT_NEAR(stated.dip_deg, 1.5, 0.5);
}

// A driver that reports −1 g up (gravity convention) gives the same answer once the client says
// so.
TEST(AlignmentAxisMap, GravityConventionIsTheClientsToState) {
  Case c;
  sim::ImuOptions o;
  o.mag.samples = 300;
  o.mag.noise = 0.5;
  o.accel.mag_to_accel = sim::mounted(sim::mpu9250_axis_map(), 3);
  o.accel.convention = AccelConvention::gravity;
  const auto d = sim::simulate_imu(c.device, o);
  AlignmentOptions options;
  options.accel_convention = AccelConvention::gravity;
  const Alignment a = fit_both(d, options).alignment;
  EXPECT_EQ(a.axis_map, "+y,+x,-z");
  EXPECT_NEAR(a.dip_deg, c.device.inclination_deg, 0.5);
}

// ------------------------------------------------------------------ (c), (d) accuracy -------

struct Accuracy {
  double misalignment_rms = 0.0;   // of the angle between fitted and true matrix, degrees
  double predicted_rms = 0.0;      // RMS over seeds of √Σσ² of the three angles
  double heading_rms = 0.0;        // compass heading error (ground truth), RMS over seeds
  double predicted_heading = 0.0;  // RMS over seeds of heading_std_deg
  double dip_rms = 0.0, predicted_dip = 0.0;
};

template <class Fit>
Accuracy accuracy(Case c, int seeds, Fit fit_one) {
  Accuracy acc;
  for (int seed = 1; seed <= seeds; ++seed) {
    c.seed = seed;
    const auto d = make(c);
    const AlignedCalibration r = fit_one(d);
    EXPECT_TRUE(r.alignment.identified) << "seed " << seed;
    const double e = sim::rotation_angle_deg(r.alignment.matrix, d.accelerometer.mag_to_accel);
    const double h = heading_error(c.device, d, r.calibration, r.alignment, 1000 + seed);
    acc.misalignment_rms += e * e;
    acc.predicted_rms += std::pow(predicted_angle_rms(r.alignment), 2);
    acc.heading_rms += h * h;
    acc.predicted_heading += std::pow(r.alignment.heading_std_deg, 2);
    acc.dip_rms += std::pow(r.alignment.dip_deg - c.device.inclination_deg, 2);
    acc.predicted_dip += std::pow(r.alignment.dip_std_deg, 2);
  }
  for (double* v : {&acc.misalignment_rms, &acc.predicted_rms, &acc.heading_rms,
                    &acc.predicted_heading, &acc.dip_rms, &acc.predicted_dip})
    *v = std::sqrt(*v / seeds);
  return acc;
}

// The RMS error over S seeds must equal the engine's predicted 1σ within 3 sampling errors
// (1/√(2kS) each, k = 3 for the rotation, 1 for dip and heading) plus 5 % for the prediction.
void expect_honest(double actual, double predicted, int k, int seeds, const char* what) {
  const double tolerance = 3.0 / std::sqrt(2.0 * k * seeds) + 0.05;
  EXPECT_LE(actual, predicted * (1.0 + tolerance)) << what;
  EXPECT_GE(actual, predicted * (1.0 - tolerance)) << what;
}

AlignedCalibration joint_fit(const sim::ImuData& d) { return fit_both(d); }

// The target on the one-rotation-per-axis procedure: misalignment ≤ 0.15°, heading error
// ≤ 0.3° RMS (MPU-9250 axis map, 1–3° mounting error, σ 0.5 µT, dip 60°). The errors over 400
// seeds match the engine's 1σ, and that validated prediction meets the targets. 400 seeds (0.5 s)
// make the check tight enough to catch a 1σ that leaves out a share of the error: the heading's
// tolerance is 3/√800 + 5 % = 16 %, and a heading 1σ without the magnetometer's part is 30 % too
// small. (Measured: error 0.142° against 0.146° predicted; heading 0.242° against 0.244°; dip
// 0.049° against 0.048°; without the magnetometer's part the heading 1σ is 0.169°.)
TEST(AlignmentAccuracy, AxisRotations300MeetTheTargets) {
  Case c;
  c.trajectory = sim::Trajectory::axis_rotations;
  c.samples = 300;
  constexpr int kSeeds = 400;
  const Accuracy a = accuracy(c, kSeeds, joint_fit);
  RecordProperty("misalignment_rms_deg", std::to_string(a.misalignment_rms));
  RecordProperty("heading_rms_deg", std::to_string(a.heading_rms));
  expect_honest(a.misalignment_rms, a.predicted_rms, 3, kSeeds, "misalignment");
  expect_honest(a.heading_rms, a.predicted_heading, 1, kSeeds, "heading");
  expect_honest(a.dip_rms, a.predicted_dip, 1, kSeeds, "dip");
  EXPECT_LE(a.predicted_rms, 0.15);
  EXPECT_LE(a.predicted_heading, 0.3);
}

// 1,000 varied attitudes: heading error ≤ 0.2° (the derivation above: 0.033° per misalignment
// axis; the magnetometer's offset 1σ σ√(3/N) = 0.027 µT adds ≈ 0.027/(50·cos 60°) rad = 0.06°).
TEST(AlignmentAccuracy, VariedAttitudes1000MeetTheTarget) {
  Case c;
  c.samples = 1000;
  constexpr int kSeeds = 30;
  const Accuracy a = accuracy(c, kSeeds, joint_fit);
  RecordProperty("heading_rms_deg", std::to_string(a.heading_rms));
  expect_honest(a.misalignment_rms, a.predicted_rms, 3, kSeeds, "misalignment");
  expect_honest(a.heading_rms, a.predicted_heading, 1, kSeeds, "heading");
  EXPECT_LE(a.predicted_heading, 0.2);
  EXPECT_LE(a.heading_rms, 0.2);
}

// align() on fit()'s calibration is the sequential estimate: its own prediction is honest too,
// and the joint step of fit_aligned() beats it on the three-rotation procedure (Cramér–Rao: 0.37°
// vs 0.24° of heading; the two RMS figures over 40 seeds are each right to ≈ 11 %).
TEST(AlignmentAccuracy, JointStepBeatsTheSequentialEstimate) {
  Case c;
  c.trajectory = sim::Trajectory::axis_rotations;
  constexpr int kSeeds = 40;
  const auto sequential_fit = [](const sim::ImuData& d) {
    FitRequest rq;
    rq.samples = d.mag.raw;
    const Calibration cal = std::get<Calibration>(fit(rq));
    return AlignedCalibration{cal, std::get<Alignment>(align(cal, d.mag.raw, d.accel))};
  };
  const Accuracy seq = accuracy(c, kSeeds, sequential_fit);
  const Accuracy joint = accuracy(c, kSeeds, joint_fit);
  expect_honest(seq.heading_rms, seq.predicted_heading, 1, kSeeds, "sequential heading");
  expect_honest(seq.misalignment_rms, seq.predicted_rms, 3, kSeeds, "sequential misalignment");
  EXPECT_LT(joint.heading_rms, 0.8 * seq.heading_rms);
}

// ------------------------------------------------------------------ disturbances -------------

// 15 % of the samples in bursts with a world-frame field perturbation of 8–15 µT. Listed: a
// disturbed sample whose dip moved by more than 5° must be among the calibration's outliers or the
// alignment's rejected. The rejection threshold is 4.685·σ̂ with σ̂ ≈ σ_dip = 0.60° on clean data
// (2.8°); 5° is that plus 3·σ_dip. Two effects the derivation leaves out make a few misses
// possible, so up to 1 % of those samples may go unlisted: the residuals are taken at the
// magnetometer-only calibration, which absorbs part of a long burst's perturbation when the
// attitudes cover little of the sphere (measured: 1.7° on a 10-sample burst of the three-rotation
// procedure), and the disturbed samples below the threshold inflate σ̂ a little. Measured over
// the 40 seeds: none of 1,038 missed.
// Falsely listed: the two tests' Gaussian false-rejection rate is 2·2.8·10⁻⁶; allow 1 % of the
// samples. Heading: no worse than 1.5× the undisturbed (the target) over 40 seeds.
TEST(AlignmentDisturbance, FifteenPercentDisturbedAreListedAndCostLittle) {
  constexpr int kSeeds = 40;
  double clean = 0.0, disturbed = 0.0;
  std::size_t should_be_listed = 0, missed = 0;
  for (int seed = 1; seed <= kSeeds; ++seed) {
    Case c;
    c.trajectory = sim::Trajectory::axis_rotations;
    c.seed = seed;
    const auto d0 = make(c);
    c.disturbed = 0.15;
    const auto d1 = make(c);
    const auto r0 = fit_both(d0), r1 = fit_both(d1);
    ASSERT_TRUE(r1.alignment.identified) << "seed " << seed;
    std::set<std::size_t> listed(r1.calibration.outliers.begin(), r1.calibration.outliers.end());
    listed.insert(r1.alignment.rejected.begin(), r1.alignment.rejected.end());
    const std::set<std::size_t> truth(d1.disturbed.begin(), d1.disturbed.end());
    for (std::size_t k = 0; k < d1.disturbed.size(); ++k) {
      if (std::fabs(d1.disturbed_dip_change_deg[k]) <= 5.0) continue;
      ++should_be_listed;
      if (listed.count(d1.disturbed[k])) continue;
      ++missed;
      std::cout << "not listed: seed " << seed << " sample " << d1.disturbed[k] << ", dip moved "
                << d1.disturbed_dip_change_deg[k] << "°\n";
    }
    std::size_t false_listed = 0;
    for (std::size_t i : listed) false_listed += !truth.count(i);
    EXPECT_LE(false_listed, d1.mag.raw.size() / 100) << "seed " << seed;
    const double h0 = heading_error(c.device, d0, r0.calibration, r0.alignment, 1000 + seed);
    const double h1 = heading_error(c.device, d1, r1.calibration, r1.alignment, 1000 + seed);
    clean += h0 * h0;
    disturbed += h1 * h1;
  }
  ASSERT_GT(should_be_listed, 0u);
  EXPECT_LE(missed, should_be_listed / 100) << missed << " of " << should_be_listed;
  RecordProperty("heading_ratio", std::to_string(std::sqrt(disturbed / clean)));
  EXPECT_LE(std::sqrt(disturbed / clean), 1.5);
}

// Heavy contamination: a share of the samples' accelerometer readings turned by 45–90° about a
// random axis (a body swinging through the sample, sensors out of sync). |a| is unchanged, so
// only the dip can tell them, and the engine must either find the alignment with the turned
// samples listed or refuse it as inconsistent_dip — never a wrong alignment called identified,
// and never alignment_unobservable on well-varied attitudes.
//
// Tolerances (derivation). Identified: the rotation error e (degrees) is the norm of a 3-vector
// whose covariance the engine reports (Σσ² = predicted_angle_rms²); whatever its shape, P(e² >
// 25·Σσ²) is at most that of one Gaussian beyond 5σ, 5.7·10⁻⁷, so e ≤ 5·√Σσ² fails by chance
// less than once in 10⁵ cases; the dip likewise within 5 of its 1σ. A turned sample whose dip
// moved by more than 5° (the rejection threshold 4.685·σ̂, σ̂ ≈ σ_dip = 0.60° clean, 2.8°, plus
// 3 σ_dip) must be listed; σ̂ computed over a contaminated set is inflated by the turned samples
// that move the dip less than that, so up to 2 % of those may be missed. Refused: the reason is
// inconsistent_dip and not alignment_unobservable. At 20 % (below the refusal threshold) the
// alignment must be identified; at 45 % it must be refused (no estimate is trustworthy once
// nearly half of the samples disagree).
struct Contamination {
  double fraction = 0.0;
  double turn_deg = 0.0;
  std::uint64_t seed = 0;
};

void expect_right_or_refused(const Contamination& k) {
  Case c;
  c.samples = 400;
  c.seed = k.seed;
  c.turned = k.fraction;
  c.turn_deg = k.turn_deg;
  const auto d = make(c);
  const AlignedCalibration r = fit_both(d);
  const Alignment& a = r.alignment;
  const std::string what = "fraction " + std::to_string(k.fraction) + ", turn " +
                           std::to_string(k.turn_deg) + "°, seed " + std::to_string(k.seed);
  EXPECT_FALSE(has(a.reasons, Reason::alignment_unobservable)) << what;
  if (k.fraction <= 0.2) {
    EXPECT_TRUE(a.identified) << what;
  }
  if (k.fraction >= 0.45) {
    EXPECT_FALSE(a.identified) << what;
  }
  if (!a.identified) {
    EXPECT_TRUE(has(a.reasons, Reason::inconsistent_dip)) << what;
    return;
  }
  const double e = sim::rotation_angle_deg(a.matrix, d.accelerometer.mag_to_accel);
  EXPECT_LE(e, 5.0 * predicted_angle_rms(a)) << what;
  EXPECT_NEAR(a.dip_deg, c.device.inclination_deg, 5.0 * a.dip_std_deg) << what;
  const std::set<std::size_t> listed(a.rejected.begin(), a.rejected.end());
  std::size_t should = 0, missed = 0;
  for (std::size_t t = 0; t < d.turned.size(); ++t) {
    if (std::fabs(d.turned_dip_change_deg[t]) <= 5.0) continue;
    ++should;
    missed += !listed.count(d.turned[t]);
  }
  EXPECT_LE(missed, should / 50) << what << ": " << missed << " of " << should << " not listed";
}

TEST(AlignmentDisturbance, HeavilyTurnedAccelerometerIsRightOrRefused) {
  for (const double fraction : {0.20, 0.33, 0.45})
    for (const double turn : {45.0, 60.0, 90.0})
      for (const std::uint64_t seed : {1ull, 2ull, 3ull, 4ull, 5ull, 1000ull})
        expect_right_or_refused({fraction, turn, seed});
}

// ------------------------------------------------------------------ verdict -----------------

// Turned about the vertical only: gravity never moves in the sensor frame, the rotation about it
// is undetermined, and maps that differ by it tie. Refused as alignment_unobservable; the
// magnetometer calibration is exactly fit()'s (whatever its own verdict).
TEST(AlignmentVerdict, TurnsAboutTheVerticalAreUnobservable) {
  for (int axis = 0; axis < 3; ++axis) {
    sim::ImuOptions o;
    o.mag.trajectory = sim::Trajectory::planar;
    o.mag.planar_axis = axis;
    o.mag.samples = 300;
    o.mag.noise = 0.5;
    o.accel.mag_to_accel = sim::mounted(sim::mpu9250_axis_map(), 7);
    const auto d = sim::simulate_imu(sim::Device{}, o);
    FitRequest rq;
    rq.samples = d.mag.raw;
    const Calibration alone = std::get<Calibration>(fit(rq));
    const AlignedCalibration r = fit_both(d);
    EXPECT_FALSE(r.alignment.identified) << "axis " << axis;
    EXPECT_TRUE(has(r.alignment.reasons, Reason::alignment_unobservable)) << "axis " << axis;
    EXPECT_EQ(r.calibration.offset, alone.offset);
    EXPECT_EQ(r.calibration.soft_iron, alone.soft_iron);
    EXPECT_EQ(r.calibration.accepted, alone.accepted);
  }
}

// An accelerometer stream that does not belong to the magnetometer's (here: reversed in time,
// as if the two were not sampled together) disagrees on the dip everywhere: inconsistent_dip
// (or unobservable, when no map fits at all). The magnetometer calibration is good and stays
// accepted, unchanged: only the alignment is refused.
TEST(AlignmentVerdict, OutOfSyncAccelerometerIsRefusedAloneTheCalibrationStays) {
  Case c;
  c.samples = 1000;
  auto d = make(c);
  std::reverse(d.accel.begin(), d.accel.end());
  FitRequest rq;
  rq.samples = d.mag.raw;
  const Calibration alone = std::get<Calibration>(fit(rq));
  ASSERT_TRUE(alone.accepted);
  const AlignedCalibration r = fit_both(d);
  EXPECT_FALSE(r.alignment.identified);
  EXPECT_TRUE(has(r.alignment.reasons, Reason::inconsistent_dip) ||
              has(r.alignment.reasons, Reason::alignment_unobservable));
  EXPECT_TRUE(r.calibration.accepted);
  EXPECT_EQ(r.calibration.offset, alone.offset);
  EXPECT_TRUE(r.calibration.reasons.empty());
}

// Fewer quasi-static samples than the alignment needs: too_few_samples.
TEST(AlignmentVerdict, TooFewStaticSamples) {
  Case c;
  c.samples = 40;
  const Alignment a = fit_both(make(c)).alignment;
  EXPECT_FALSE(a.identified);
  EXPECT_TRUE(has(a.reasons, Reason::too_few_samples));
}

// ------------------------------------------------------------------ (e) accelerometer -------

// Offset (2, −3, 1.5 % of g) and gains (+2, −2, +1 %) recovered from 1,000 varied attitudes: the
// residual |a| − 1 g has σ_a = 3 mg, so like the magnetometer's offset the accelerometer's has
// 1σ ≈ σ_a·√(3/N) = 0.16 mg; the engine's 1σ must be of that order (≤ 2×) and the errors within
// 5 of it. Fitting them lowers the compass heading error (the raw readings tilt the vertical by
// up to ≈ 2°).
TEST(AlignmentAccelerometer, OffsetAndScaleFromVariedAttitudes) {
  sim::ImuOptions o;
  o.mag.samples = 1000;
  o.mag.noise = 0.5;
  o.accel.mag_to_accel = sim::mounted(sim::mpu9250_axis_map(), 11);
  o.accel.offset = {0.02, -0.03, 0.015};
  o.accel.gain = {1.02, 0.98, 1.01};
  const sim::Device dev;
  const auto d = sim::simulate_imu(dev, o);
  AlignmentOptions with;
  with.calibrate_accelerometer = true;
  const AlignedCalibration r = fit_both(d, with);
  const AccelCalibration& acc = r.alignment.accel;
  ASSERT_TRUE(acc.fitted) << acc.why_not;
  const double g = o.accel.unit_per_g;
  const double derived = 0.003 * std::sqrt(3.0 / 1000.0) * g;
  const double gain_mean = std::cbrt(1.02 * 0.98 * 1.01);
  for (int k = 0; k < 3; ++k) {
    EXPECT_LE(acc.offset_std[k], 2.0 * derived);
    EXPECT_NEAR(acc.offset[k], o.accel.offset[k] * g, 5.0 * acc.offset_std[k]);
    // calibrated = scale ⊙ (raw − offset) ∝ raw / gain.
    EXPECT_NEAR(acc.scale[k], gain_mean / o.accel.gain[k], 5.0 * acc.scale_std[k]);
  }
  const AlignedCalibration raw = fit_both(d);
  EXPECT_LT(heading_error(dev, d, r.calibration, r.alignment, 5),
            0.5 * heading_error(dev, d, raw.calibration, raw.alignment, 5));
}

// Turned about the vertical only, gravity is fixed in the sensor: offset and gains are not
// determined, and the step refuses (the alignment goes on with the raw directions).
TEST(AlignmentAccelerometer, RefusedWhenAttitudesDoNotDetermineIt) {
  sim::ImuOptions o;
  o.mag.trajectory = sim::Trajectory::planar;
  o.mag.samples = 300;
  o.accel.mag_to_accel = sim::mounted(sim::mpu9250_axis_map(), 12);
  const auto d = sim::simulate_imu(sim::Device{}, o);
  AlignmentOptions with;
  with.calibrate_accelerometer = true;
  const Alignment a = fit_both(d, with).alignment;
  EXPECT_TRUE(a.accel.requested);
  EXPECT_FALSE(a.accel.fitted);
  EXPECT_FALSE(a.accel.why_not.empty());
}

// ------------------------------------------------------------------ real recordings ---------

// data/real9 (SOURCES.md there): tests/data/real9 when vendored into the tree, else
// ../shared/data/real9; skipped with a message where neither exists.
std::filesystem::path real9() {
  for (const char* p :
       {MAGCAL_SOURCE_DIR "/tests/data/real9", MAGCAL_SOURCE_DIR "/../shared/data/real9"})
    if (std::filesystem::exists(std::filesystem::path(p) / "SOURCES.md")) return p;
  return {};
}

struct Recording {
  std::vector<Vec3> mag, accel;
};
Recording load(const std::filesystem::path& file) {
  Recording r;
  std::ifstream in(file);
  std::string line;
  std::getline(in, line);  // header mx,my,mz,ax,ay,az
  while (std::getline(in, line)) {
    std::replace(line.begin(), line.end(), ',', ' ');
    std::istringstream ss(line);
    Vec3 m{}, a{};
    if (ss >> m[0] >> m[1] >> m[2] >> a[0] >> a[1] >> a[2]) {
      r.mag.push_back(m);
      r.accel.push_back(a);
    }
  }
  return r;
}

AlignedCalibration fit_recording(const Recording& r, Unit unit, AccelConvention convention) {
  FitRequest rq;
  rq.samples = r.mag;
  rq.unit = unit;
  AlignmentOptions options;
  options.accel_convention = convention;
  AlignedFitResult res = fit_aligned(rq, r.accel, options);
  if (auto* e = std::get_if<FitError>(&res)) ADD_FAILURE() << e->detail;
  return std::holds_alternative<AlignedCalibration>(res) ? std::get<AlignedCalibration>(res)
                                                         : AlignedCalibration{};
}

struct Documented {
  const char* folder;
  const char* file;
  Unit unit;
  AccelConvention convention;
  const char* axis_map;  // what SOURCES.md says the source documents (or its check found)
  const char* why;
};

// Axis maps from SOURCES.md: the LSM9DS1's reflected x ("Axyz[0] = -Axyz[0]; //fix accel/gyro
// handedness"), the ICM-20948's AK09916 with y and z reflected (a proper 180° turn about x), the
// sunsided board's documented common axes with an accelerometer that reads −1 g up, and the
// ckexplorer log whose first (flat) rows read az ≈ −1 g (gravity convention).
const Documented kDocumented[] = {
    {"lsm9ds1_jremington", "samples.csv", Unit::counts, AccelConvention::specific_force, "-x,+y,+z",
     "reflection"},
    {"icm20948_jremington", "samples.csv", Unit::counts, AccelConvention::specific_force,
     "+x,-y,-z", "180° about x"},
    {"lsm303_altimu_jremington_set1", "samples.csv", Unit::counts, AccelConvention::specific_force,
     "+x,+y,+z", "no remapping in the source"},
    {"lsm303_altimu_jremington_set2", "samples.csv", Unit::counts, AccelConvention::specific_force,
     "+x,+y,+z", "no remapping in the source"},
    {"icm20948_rm3100_ads_preflight", "samples.csv", Unit::counts, AccelConvention::specific_force,
     "+x,-y,-z", "AK09916 as jremington's"},
    {"icm20948_rm3100_ads_preflight", "samples_rm3100.csv", Unit::counts,
     AccelConvention::specific_force, "+x,-y,-z", "RM3100 against the same accelerometer"},
    {"hmc5883l_mpu6050_sunsided_fullsphere", "samples.csv", Unit::gauss, AccelConvention::gravity,
     "+x,+y,+z", "documented common axes"},
    {"hmc5883l_mpu6050_sunsided_rolltilt", "samples.csv", Unit::gauss, AccelConvention::gravity,
     "+x,+y,+z", "documented common axes"},
    {"ckexplorer_accmag", "samples.csv", Unit::counts, AccelConvention::gravity, "+x,+y,+z",
     "demo of an almost aligned pair"},
};

// The documented axis map; a dip plausible for where it was recorded — the US and Germany
// recordings have 60–72° at their latitudes (World Magnetic Model), the ckexplorer one a low
// |dip| (SOURCES' check: 17.8°) in the northern hemisphere once its accelerometer sign is taken
// from its flat rows; and a dip residual that the fine rotation lowers below the axis map's.
TEST(AlignmentRealData, DocumentedAxisMapsPlausibleDipsLowerResiduals) {
  const auto root = real9();
  if (root.empty()) GTEST_SKIP() << "data/real9 not found (tests/data/real9, ../shared/data/real9)";
  for (const Documented& rec : kDocumented) {
    const AlignedCalibration r =
        fit_recording(load(root / rec.folder / rec.file), rec.unit, rec.convention);
    const Alignment& a = r.alignment;
    const std::string name = std::string(rec.folder) + "/" + rec.file;
    EXPECT_TRUE(a.identified) << name;
    EXPECT_EQ(a.axis_map, rec.axis_map) << name << " (" << rec.why << ")";
    if (std::string(rec.folder) == "ckexplorer_accmag") {
      EXPECT_GT(a.dip_deg, 10.0) << name;
      EXPECT_LT(a.dip_deg, 25.0) << name;
    } else {
      EXPECT_GT(a.dip_deg, 60.0) << name;
      EXPECT_LT(a.dip_deg, 72.0) << name;
    }
    EXPECT_LT(a.dip_residual_deg, a.axis_map_dip_residual_deg) << name;
  }
}

// BROAD trial 02 (optical ground truth, SOURCES.md): mag→accel 0.69° with rotation vector
// (−0.44, 0.40, −0.36)°, dip 69.99°. Its hand rotations never stop, and the only rests are
// upright, so every sample carries some body acceleration; without a gyro or position reference
// the part across the reading is invisible to the |a| gate and biases the vertical in a direction
// fixed in the sensor (towards the hand), i.e. dip and misalignment alike. The bound is three
// times the recording's own measured dynamic acceleration: the rms of |a|/median − 1 over the
// quasi-static samples (≈ 1.1° as an angle). Measured: dip 72.7°, rotation 2.6° from the OMC's.
TEST(AlignmentRealData, BroadAgainstOpticalGroundTruth) {
  const auto root = real9();
  if (root.empty()) GTEST_SKIP() << "data/real9 not found (tests/data/real9, ../shared/data/real9)";
  const Recording rec = load(root / "broad_02_slow_rotation_B" / "samples.csv");
  ASSERT_EQ(rec.mag.size(), 53240u);
  const AlignedCalibration r =
      fit_recording(rec, Unit::microtesla, AccelConvention::specific_force);
  const Alignment& a = r.alignment;
  EXPECT_EQ(a.axis_map, "+x,+y,+z");
  std::vector<double> norms;
  for (const Vec3& v : rec.accel) norms.push_back(std::hypot(v[0], v[1], v[2]));
  std::vector<double> sorted = norms;
  std::nth_element(sorted.begin(), sorted.begin() + sorted.size() / 2, sorted.end());
  const double median = sorted[sorted.size() / 2];
  double sum = 0.0, n = 0.0;
  for (std::size_t i = 0; i < norms.size(); ++i)
    if (!std::isnan(a.dip_residuals_deg[i])) {
      sum += std::pow(norms[i] / median - 1.0, 2);
      n += 1.0;
    }
  const double bound = 3.0 * std::sqrt(sum / n) / kDeg;
  RecordProperty("dynamics_bound_deg", std::to_string(bound));
  EXPECT_NEAR(a.dip_deg, 69.99, bound);
  const double truth[3] = {-0.44, 0.40, -0.36};
  double d2 = 0.0;
  for (int k = 0; k < 3; ++k) d2 += std::pow(a.misalignment_angles_deg[k] - truth[k], 2);
  EXPECT_LT(std::sqrt(d2), bound);
}

}  // namespace
}  // namespace magcal
