// fit/src/alignment.cpp — the alignment's entry point: validation, the steps in order, verdict.
//
// align() (magcal/alignment.hpp) runs
//   validate → (a) quasi-static gate → (e) accelerometer offset/scale when asked (the gate is then
//   applied again to the calibrated readings, whose |a| at rest is exactly 1 g, so it sees only
//   motion) → unit vectors ĝᵢ (down) and m̂ᵢ (calibrated field) of the static samples that are not
//   magnetometer outliers → (b) axis map on a stratified subsample → (c) robust refinement →
//   (d) sequential covariance and prediction → verdict.
// fit_aligned() runs fit(), the same steps, and when the alignment is identified the joint step
// (alignment_joint.cpp), whose covariance replaces the sequential one.
//
// Verdict: every check below with its named threshold; reasons are collected, not short-
// circuited. The magnetometer calibration's verdict is not touched (alignment.hpp states the
// rule): an alignment that is not identified never makes a good magnetometer calibration bad.
#include "magcal/alignment.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <numbers>

#include "alignment_detail.hpp"

namespace magcal {
namespace {

using namespace detail;

constexpr double kDeg = std::numbers::pi / 180.0;

// Static samples needed (before and after rejection): the problem has 4 parameters; 50 samples
// put the MAD scale within ≈ 16 % (1.1/√n) and leave ≈ 12 samples per parameter.
constexpr std::size_t kMinStaticSamples = 50;
// The runner-up axis map's robust dip scatter must be at least twice the chosen one's. A map
// wrong by 90° about an exercised axis scatters the dip by tens of degrees against the ≲ 1–3° of
// noise and mounting error; maps that tie (the sensor never turned about the axis they differ
// about) give ≈ 1.
constexpr double kMinMapContrast = 2.0;
// RMS spread of the attitudes about the worst-determined axis (square root of the smallest
// eigenvalue of the centred scatter of the unit east direction in the sensor frame, degrees). A
// hand holding a sensor that is turned about one axis wobbles by ≈ 3° about the others; an axis
// counts as exercised only at twice that.
constexpr double kMinRotationSpreadDeg = 6.0;
// Largest 1σ of any misalignment angle: 0.5° alone gives ≈ 0.5°/cos(dip) ≈ 1° of heading at a
// 60° dip, the "acceptable" limit of compass calibration tools (< 1°; < 0.5° is "good").
constexpr double kMaxMisalignmentStdDeg = 0.5;
// Share of the static samples whose dip may disagree before the batch is judged inconsistent
// (magnetic disturbance, or magnetometer and accelerometer not sampled together). A quarter:
// - far above what noise rejects (the Tukey threshold's false-rejection rate is < 0.1 % for
//   Gaussian noise) and above the 15 % of disturbed samples a usable recording is specified to
//   survive;
// - the share up to which the start of the refinement (median and MAD of the residuals at the
//   axis map, alignment_refine.cpp) stays sharp: with a share ε disagreeing, the MAD is the
//   1/(2(1 − ε)) quantile of the consistent samples' |r|, σ̂ inflated by Φ⁻¹(½ + 1/(4(1 − ε)))/
//   Φ⁻¹(¾): 1.43× at 25 %, but 1.71× at a third and 2.5× at 45 %, without limit at half; and the
//   samples that disagree by less than the threshold, which no test can tell, grow in proportion;
// - beyond it the disagreement is the finding: a recording of a sensor at rest in which more
//   than a quarter of the samples see another angle between gravity and the field is one of a
//   moving sample or of two sensors not sampled together, and its alignment is not trusted even
//   when the estimate happens to be right.
constexpr double kMaxRejectedFraction = 0.25;

std::string format(const char* fmt, double a, double b = 0.0, double c = 0.0) {
  char buf[256];
  std::snprintf(buf, sizeof buf, fmt, a, b, c);
  return buf;
}

Vec3 to_vec3(const Vector3d& v) { return {v[0], v[1], v[2]}; }
Mat3 to_mat3(const Matrix3d& m) {
  Mat3 out{};
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) out[r][c] = m(r, c);
  return out;
}

bool finite(const Vec3& v) {
  return std::isfinite(v[0]) && std::isfinite(v[1]) && std::isfinite(v[2]);
}

// Whether every component is finite, in one branch-free pass (x − x is 0 for a finite x and NaN
// otherwise, and a NaN stays in the sum), the six components of two samples in three SIMD pairs:
// the usual case costs a fraction of the per-sample tests.
bool all_finite(std::span<const Vec3> samples) {
  Pair sum{};
  std::size_t i = 0;
  for (; i + 2 <= samples.size(); i += 2) {
    const Vec3 &a = samples[i], &b = samples[i + 1];
    const Pair x{a[0], a[1]}, y{a[2], b[0]}, z{b[1], b[2]};
    sum += (x - x) + (y - y) + (z - z);
  }
  double total = sum[0] + sum[1];
  if (i < samples.size()) {
    const Vec3& v = samples[i];
    total += (v[0] - v[0]) + (v[1] - v[1]) + (v[2] - v[2]);
  }
  return total == 0.0;
}

std::optional<FitError> non_finite(std::span<const Vec3> samples, const char* which) {
  static constexpr const char* kAxis[3] = {"x", "y", "z"};
  if (all_finite(samples)) return std::nullopt;
  for (std::size_t i = 0; i < samples.size(); ++i) {
    if (finite(samples[i])) continue;
    const Vec3& v = samples[i];
    const int k = !std::isfinite(v[0]) ? 0 : !std::isfinite(v[1]) ? 1 : 2;
    return FitError{
        FitErrorCode::non_finite,
        std::string(which) + " sample " + std::to_string(i) + " has a non-finite " + kAxis[k], i};
  }
  return std::nullopt;
}

std::optional<FitError> validate(const Calibration& cal, std::span<const Vec3> mag,
                                 std::span<const Vec3> accel, bool check_magnetometer) {
  const auto invalid = [](std::string detail) {
    return FitError{FitErrorCode::invalid_option, std::move(detail), std::nullopt};
  };
  if (mag.size() != accel.size())
    return invalid("accelerometer has " + std::to_string(accel.size()) + " samples, magnetometer " +
                   std::to_string(mag.size()) + ": they must be parallel");
  if (cal.samples != mag.size())
    return invalid("the calibration was fitted on " + std::to_string(cal.samples) +
                   " samples, not on these " + std::to_string(mag.size()));
  bool valid = std::isfinite(cal.field_strength) && cal.field_strength > 0.0 && finite(cal.offset);
  for (const Vec3& row : cal.soft_iron) valid = valid && finite(row);
  if (!valid) return invalid("the calibration has no valid soft iron, offset and field strength");
  for (std::size_t i : cal.outliers)
    if (i >= mag.size()) return invalid("the calibration's outlier indices exceed the samples");
  if (check_magnetometer)
    if (auto e = non_finite(mag, "magnetometer")) return e;
  if (auto e = non_finite(accel, "accelerometer")) return e;
  return std::nullopt;
}

void add(Alignment& out, Reason reason, std::string note) {
  if (std::find(out.reasons.begin(), out.reasons.end(), reason) == out.reasons.end())
    out.reasons.push_back(reason);
  out.notes.push_back(std::move(note));
}

// The quasi-static samples that are not magnetometer outliers, with the unit vectors of a
// stratified subsample of them.
StaticSet static_set(const Calibration& cal, std::span<const Vec3> mag, std::span<const Vec3> accel,
                     const StaticBand& band, const std::vector<char>& mag_inlier,
                     AccelConvention convention) {
  StaticSet set;
  set.magnetometer = mag;
  set.accelerometer = accel;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) set.soft_iron(r, c) = cal.soft_iron[r][c];
  set.offset = Vector3d(cal.offset[0], cal.offset[1], cal.offset[2]);
  set.field_strength = cal.field_strength;
  set.inv_rmse = cal.rmse > 0.0 ? 1.0 / cal.rmse : 0.0;
  set.down_sign = convention == AccelConvention::specific_force ? -1.0 : 1.0;
  // Branch-free: every sample's index is written, the count advanced past the static ones only;
  // two samples' |a|² per SIMD pair, on local copies the compiler keeps in registers.
  const std::size_t n = mag.size();
  set.index.reset(new std::size_t[n]);
  std::size_t* index = set.index.get();
  std::size_t count = 0;
  const char* inlier = mag_inlier.data();
  const Vec3* a = accel.data();
  const StaticBand local = band;
  std::size_t i = 0;
  for (; i + 2 <= n; i += 2) {
    const Vec3 &p = a[i], &q = a[i + 1];
    const Pair x{p[0], q[0]}, y{p[1], q[1]}, z{p[2], q[2]};
    const int in_band = lane_bits(local.contains_squared(x * x + y * y + z * z));
    index[count] = i;
    count += (in_band & 1) & (inlier[i] != 0);
    index[count] = i + 1;
    count += (in_band >> 1) & (inlier[i + 1] != 0);
  }
  if (i < n) {
    index[count] = i;
    count += (inlier[i] != 0) & local.contains(a[i]);
  }
  set.count = count;
  set.sub = stratified(set.size(), kAlignSubsampleSize);
  set.sub_pairs.reserve(set.sub.size());
  for (std::size_t k : set.sub) set.sub_pairs.push_back(set.pair(k));
  return set;
}

void judge(Alignment& out, const AxisMapChoice& choice, const AlignmentOptions& options) {
  if (out.samples_used < kMinStaticSamples) {
    add(out, Reason::too_few_samples,
        format("%.0f quasi-static samples with a consistent dip (|a| close to its median, not "
               "magnetometer outliers); the alignment needs %.0f",
               double(out.samples_used), double(kMinStaticSamples)));
    return;
  }
  if (out.map_contrast < kMinMapContrast)
    add(out, Reason::alignment_unobservable,
        format("two axis maps fit nearly equally (dip scatter ratio %.2f, at least %.1f needed): "
               "turn the sensor about more than one axis",
               out.map_contrast, kMinMapContrast));
  if (out.rotation_spread_deg < kMinRotationSpreadDeg)
    add(out, Reason::alignment_unobservable,
        format("the attitudes turn only %.1f° rms about one axis (at least %.0f° needed): turning "
               "about the vertical alone leaves the rotation about it undetermined",
               out.rotation_spread_deg, kMinRotationSpreadDeg));
  const double worst = *std::max_element(out.misalignment_angles_std_deg.begin(),
                                         out.misalignment_angles_std_deg.end());
  if (worst > kMaxMisalignmentStdDeg)
    add(out, Reason::alignment_unobservable,
        format("misalignment 1σ %.2f° exceeds %.2f°: more samples and attitudes needed", worst,
               kMaxMisalignmentStdDeg));
  if (choice.sign_ambiguous && !options.handedness)
    add(out, Reason::alignment_unobservable,
        format("dip %.1f° is too close to 0 for its sign to tell the axis map from its mirror "
               "image: state the handedness",
               out.dip_deg));
  const double rejected = double(out.rejected.size()) / double(out.static_samples);
  if (rejected > kMaxRejectedFraction)
    add(out, Reason::inconsistent_dip,
        format("%.0f %% of the quasi-static samples disagree on the dip (at most %.0f %%): a "
               "magnetic disturbance, or magnetometer and accelerometer not sampled together",
               100 * rejected, 100 * kMaxRejectedFraction));
}

// The samples outside the radial set, ascending and distinct: the magnetometer outliers (a
// client's calibration may list them in any order) and the static samples the dip test rejected
// (ascending, all magnetometer inliers).
std::vector<std::size_t> radial_excluded(const std::vector<std::size_t>& outliers,
                                         const std::vector<std::size_t>& rejected) {
  std::vector<std::size_t> sorted = outliers;
  if (!std::is_sorted(sorted.begin(), sorted.end())) std::sort(sorted.begin(), sorted.end());
  sorted.erase(std::unique(sorted.begin(), sorted.end()), sorted.end());
  std::vector<std::size_t> out;
  out.reserve(sorted.size() + rejected.size());
  std::merge(sorted.begin(), sorted.end(), rejected.begin(), rejected.end(),
             std::back_inserter(out));
  return out;
}

// Everything the steps computed, for assembling the result and for the joint step.
struct Run {
  Alignment out;
  StaticSet set;
  AxisMapChoice choice;
  Refinement fit;
  std::vector<char> mag_inlier;
  // Magnetometer inliers that are consistent quasi-static samples or not static at all: the
  // radial residual set of the joint step (and of the covariance, the few samples the dip test
  // rejected changing it negligibly), with the information of both residuals on it.
  std::vector<char> radial;
  Information info;
  bool refined = false;  // the steps (b)–(d) ran (enough static samples)
};

// The result's fields that depend on the solution (matrix, s) and its covariance.
void report(Alignment& out, const Prediction& pr, const Matrix3d& matrix, const Matrix3d& map,
            double s, double rss, double used) {
  out.matrix = to_mat3(matrix);
  const Vector3d phi = rotation_log(matrix * map.transpose());
  out.misalignment_angles_deg = to_vec3(phi / kDeg);
  out.misalignment_angles_std_deg = to_vec3(pr.angle_std / kDeg);
  out.misalignment_deg = phi.norm() / kDeg;
  const double angle_var =
      phi.norm() > 0.0
          ? phi.normalized().dot(pr.angle_cov * phi.normalized())
          : Eigen::SelfAdjointEigenSolver<Matrix3d>(pr.angle_cov).eigenvalues().maxCoeff();
  out.misalignment_std_deg = std::sqrt(std::max(0.0, angle_var)) / kDeg;
  const double cos2 = std::max(1.0 - s * s, kMinCos2);
  out.dip_deg = std::asin(std::clamp(s, -1.0, 1.0)) / kDeg;
  out.dip_std_deg = pr.sine_std / std::sqrt(cos2) / kDeg;
  if (used > 0) out.dip_residual_deg = std::sqrt(rss / cos2 / used) / kDeg;
  out.heading_std_deg = pr.heading / kDeg;
  out.heading_std_alignment_deg = pr.heading_alignment / kDeg;
  out.heading_std_magnetometer_deg = pr.heading_magnetometer / kDeg;
  out.rotation_spread_deg = std::sqrt(std::max(0.0, pr.spread[0])) / kDeg;
}

// The fields that depend only on the steps (axis map, selection, per-sample residuals).
void describe(Run& run) {
  Alignment& out = run.out;
  const Refinement& fit = run.fit;
  out.axis_map_matrix = to_mat3(run.choice.map);
  out.axis_map = axis_map_words(run.choice.map);
  out.handedness = run.choice.map.determinant() > 0 ? Handedness::right : Handedness::left;
  out.map_contrast = run.choice.contrast;
  out.samples_used = std::size_t(std::llround(fit.n_used));
  // The axis map's own dip scatter, on the subsample's consistent samples (a diagnostic).
  if (fit.sub_inliers.n > 0)
    out.axis_map_dip_residual_deg =
        std::sqrt(fit.sub_inliers.angle_cost(vec(run.choice.map)) / fit.sub_inliers.n) / kDeg;
  const double cos_dip = std::sqrt(std::max(1.0 - fit.s * fit.s, kMinCos2));
  // The pass's residuals in degrees of dip (NaN stays NaN for the samples that are not static),
  // and its rejected list: nothing after describe() reads them from the refinement.
  const double to_deg = 1.0 / (cos_dip * kDeg);
  out.dip_residuals_deg = std::move(run.fit.residual);
  for (double& r : out.dip_residuals_deg) r *= to_deg;
  out.rejected = std::move(run.fit.rejected);
  out.notes.push_back(run.choice.note);
  if (!out.rejected.empty())
    out.notes.push_back(std::to_string(out.rejected.size()) +
                        " quasi-static samples rejected: their dip disagrees with the rest by "
                        "more than 4.685 robust σ");
}

std::variant<Run, FitError> run_steps(const Calibration& calibration,
                                      std::span<const Vec3> magnetometer,
                                      std::span<const Vec3> accelerometer,
                                      const AlignmentOptions& options, bool check_magnetometer) {
  if (auto e = validate(calibration, magnetometer, accelerometer, check_magnetometer)) return *e;
  StaticBand band = quasi_static_band(accelerometer);
  if (!(band.median_norm > 0.0))
    return FitError{FitErrorCode::degenerate_samples,
                    "the accelerometer reads zero in every sample", std::nullopt};

  Run run;
  Alignment& out = run.out;
  out.samples = magnetometer.size();

  // (e) first: the alignment then uses the calibrated accelerometer.
  std::vector<Vec3> calibrated_accel;
  std::span<const Vec3> accel = accelerometer;
  if (options.calibrate_accelerometer) {
    const AccelModel model = fit_accelerometer(accelerometer, band);
    out.accel = model.report;
    if (model.report.fitted) {
      calibrated_accel.resize(accelerometer.size());
      for (std::size_t i = 0; i < accelerometer.size(); ++i)
        for (int a = 0; a < 3; ++a)
          calibrated_accel[i][a] = model.gain[a] * (accelerometer[i][a] - model.offset[a]);
      accel = calibrated_accel;
      band = quasi_static_band(accel);
    } else {
      out.notes.push_back("accelerometer offset and scale not fitted: " + model.report.why_not +
                          "; the raw readings' directions are used (turn the sensor so that "
                          "each axis points up and down)");
    }
  }

  run.mag_inlier.assign(magnetometer.size(), 1);
  for (std::size_t i : calibration.outliers) run.mag_inlier[i] = 0;
  run.set =
      static_set(calibration, magnetometer, accel, band, run.mag_inlier, options.accel_convention);
  out.static_samples = run.set.size();
  if (run.set.size() < kMinStaticSamples) {
    out.samples_used = run.set.size();
    out.dip_residuals_deg.assign(out.samples, std::numeric_limits<double>::quiet_NaN());
    return run;
  }
  const Moments sub_moments = moments_of(run.set.sub_pairs);
  run.choice = choose_axis_map(run.set, sub_moments, options);
  run.fit = refine(run.set, sub_moments, run.choice.map, options.robust);
  run.refined = true;
  describe(run);
  // The radial set: the magnetometer inliers less the static samples the dip test rejected
  // (describe() has listed them, few, so no second pass over the static set).
  run.radial = run.mag_inlier;
  for (std::size_t i : run.out.rejected) run.radial[i] = 0;
  run.info = information(run.fit, run.set, calibration, magnetometer,
                         radial_excluded(calibration.outliers, run.out.rejected));
  // The calibrated accelerometer lives only in this function: nothing after it reads samples
  // through the set.
  run.set.accelerometer = {};
  run.set.magnetometer = {};
  return run;
}

void finish(Run& run, const AlignmentOptions& options) {
  judge(run.out, run.choice, options);
  run.out.identified = run.out.reasons.empty();
}

// The sequential result: the alignment step on the given calibration, its covariance with the
// magnetometer's propagated.
void sequential(Run& run, const Calibration& cal) {
  const AlignmentStep step = alignment_step(run.fit);
  const Prediction pr =
      predict(sequential_covariance(run.info), run.info, step.q, step.s, cal.field_strength);
  report(run.out, pr, step.q, run.choice.map, step.s, step.rss, run.fit.n_used);
}

// The joint step (alignment_joint.cpp) and its write-back into both results. Returns false (and
// changes nothing) when the step is not valid.
bool joint(Run& run, Calibration& cal, std::span<const Vec3> magnetometer) {
  const std::vector<std::size_t>& excluded = run.out.rejected;  // all were magnetometer inliers
  const Information& info = run.info;
  const JointStep step = joint_step(info, run.fit, cal, magnetometer, run.radial, excluded);
  if (!step.valid) return false;
  const Updated up = apply_step(step, cal, run.fit.q, run.fit.s);
  const Prediction pr = predict(step.cov, info, up.matrix, up.s, up.field);
  report(run.out, pr, up.matrix, run.choice.map, up.s, run.fit.rss, run.fit.n_used);

  // The calibration in the engine's convention, with the joint 1σ.
  const int p = info.p;
  const Matrix3d a = up.soft_iron;
  cal.soft_iron = to_mat3(a);
  cal.offset = to_vec3(up.offset);
  cal.field_strength = up.field;
  const Eigen::SelfAdjointEigenSolver<Matrix3d> eig(a);  // ascending → radii descending
  const MatrixE cov_m = step.cov.topLeftCorner(p, p);
  const MatrixE cov_e = cov_m.bottomRightCorner(p - 3, p - 3);
  for (int k = 0; k < 3; ++k) {
    const Vector3d v = eig.eigenvectors().col(k);
    cal.radii[k] = up.field / eig.eigenvalues()[k];
    for (int r = 0; r < 3; ++r) cal.axes[r][k] = v[r];
    // δr_k = −r_k·v_kᵀ E v_k (first order in E).
    const VectorE g = directional(cal.model, v, v).segment(3, p - 3);
    cal.uncertainty.radii_std[k] = cal.radii[k] * std::sqrt(std::max(0.0, g.dot(cov_e * g)));
  }
  // δb = −M⁻¹β; δF = −(F/3)·tr(E).
  const Matrix3d a_inv = a.inverse();
  const Matrix3d offset_cov = a_inv * cov_m.topLeftCorner(3, 3) * a_inv.transpose();
  cal.uncertainty.offset_cov = to_mat3(offset_cov);
  cal.uncertainty.offset_std = to_vec3(offset_cov.diagonal().cwiseMax(0.0).cwiseSqrt());
  VectorE trace = VectorE::Zero(p - 3);
  if (cal.model == Model::offset)
    trace[0] = 3.0;
  else
    trace.head(3).setOnes();
  cal.uncertainty.field_std = up.field / 3.0 * std::sqrt(std::max(0.0, trace.dot(cov_e * trace)));
  cal.rmse_pct = 100.0 * cal.rmse / cal.field_strength;

  if (!excluded.empty()) {
    std::vector<std::size_t> merged;
    std::merge(cal.outliers.begin(), cal.outliers.end(), excluded.begin(), excluded.end(),
               std::back_inserter(merged));
    cal.outliers = std::move(merged);
    cal.samples_used -= std::min(cal.samples_used, excluded.size());
    cal.notes.push_back(std::to_string(excluded.size()) +
                        " samples left out as disturbed: their dip disagrees with the "
                        "accelerometer's");
  }
  cal.notes.push_back("offset and soft iron refined jointly with the accelerometer alignment (" +
                      std::to_string(run.out.samples_used) + " quasi-static samples)");
  return true;
}

}  // namespace

AlignmentResult align(const Calibration& calibration, std::span<const Vec3> magnetometer,
                      std::span<const Vec3> accelerometer, const AlignmentOptions& options) {
  auto result = run_steps(calibration, magnetometer, accelerometer, options, true);
  if (auto* e = std::get_if<FitError>(&result)) return *e;
  Run& run = std::get<Run>(result);
  if (run.refined) sequential(run, calibration);
  finish(run, options);
  return std::move(run.out);
}

AlignmentSummary summarise(const Alignment& a) {
  AlignmentSummary s;
  s.axis_map = a.axis_map;
  s.identified = a.identified;
  s.misalignment_deg = a.misalignment_deg;
  s.misalignment_std_deg = a.misalignment_std_deg;
  s.misalignment_angles_deg = a.misalignment_angles_deg;
  s.misalignment_angles_std_deg = a.misalignment_angles_std_deg;
  s.dip_deg = a.dip_deg;
  s.dip_std_deg = a.dip_std_deg;
  s.heading_std_deg = a.heading_std_deg;
  return s;
}

namespace {

// fit_aligned()'s steps; the caller attaches the alignment's summary.
AlignedFitResult fit_and_align(const FitRequest& request, std::span<const Vec3> accelerometer,
                               const AlignmentOptions& options) {
  FitResult fitted = fit(request);
  if (auto* e = std::get_if<FitError>(&fitted)) return *e;
  Calibration& cal = std::get<Calibration>(fitted);
  // fit() has checked the magnetometer samples.
  auto result = run_steps(cal, request.samples, accelerometer, options, false);
  if (auto* e = std::get_if<FitError>(&result)) return *e;
  Run& run = std::get<Run>(result);
  if (!run.refined) {
    finish(run, options);
    return AlignedCalibration{std::move(cal), std::move(run.out)};
  }
  // Judged on the joint solution; when that is not identified (or not valid) the result is
  // align()'s and the calibration stays fit()'s.
  Calibration joint_cal = cal;
  const std::size_t notes = run.out.notes.size();
  if (joint(run, joint_cal, request.samples)) {
    finish(run, options);
    if (run.out.identified) return AlignedCalibration{std::move(joint_cal), std::move(run.out)};
    run.out.reasons.clear();
    run.out.notes.resize(notes);
  }
  sequential(run, cal);
  finish(run, options);
  return AlignedCalibration{std::move(cal), std::move(run.out)};
}

}  // namespace

AlignedFitResult fit_aligned(const FitRequest& request, std::span<const Vec3> accelerometer,
                             const AlignmentOptions& options) {
  AlignedFitResult result = fit_and_align(request, accelerometer, options);
  if (auto* aligned = std::get_if<AlignedCalibration>(&result))
    aligned->calibration.alignment_summary = summarise(aligned->alignment);
  return result;
}

}  // namespace magcal
