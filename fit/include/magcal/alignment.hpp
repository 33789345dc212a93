// magcal/alignment.hpp — joint magnetometer + accelerometer alignment: the field in the IMU's
// frame.
//
// Eigen-free, like fit.hpp (api/ and server/ translation units that include httplib.h include it).
//
// What it estimates. A magnetometer calibration (fit()) gives calibrated = A·(raw − b), a vector
// of constant length in the magnetometer's own axes. An orientation filter needs it in the
// accelerometer's axes: field_imu = matrix · A · (raw − b). `matrix` (orthogonal, det ±1) is the
// product of a right-angle part — one of the 48 signed axis permutations, reflections included
// (the MPU-9250's AK8963 is "+y,+x,−z" relative to its accelerometer; an LSM9DS1's raw
// magnetometer is a reflection of its accelerometer) — and a fine proper rotation of a few
// degrees (the mounting error of every board).
//
// The principle (dot-product invariance; Li & Li 2012, Kok & Schön 2016). At rest the
// accelerometer measures gravity only, and the angle between gravity and the Earth's field is the
// same in every orientation: for unit vectors ĝᵢ (down, accelerometer frame) and m̂ᵢ (calibrated
// field), ĝᵢ·(matrix·m̂ᵢ) = sin(dip) for every quasi-static sample i. With varied attitudes that
// fixes the three angles of the rotation and the dip; a rotation about gravity alone leaves the
// rotation about the vertical undetermined (alignment_unobservable).
//
// Steps (one numeric file each in fit/src): (a) quasi-static samples, (b) the axis map,
// (c) robust least-squares refinement of the fine rotation and the dip, (d) covariance and the
// predicted heading error, (e) optionally the accelerometer's own offset and per-axis scale.
// The headers of those files give each rule, its thresholds and why.
//
// Sign conventions. The accelerometer is read as a direction only (any unit), except by step (e).
// `specific_force` (what a MEMS accelerometer reads at rest: +1 g on the axis pointing up) or
// `gravity` (drivers that negate it): down = −a/|a| or +a/|a|. Dip is positive when the field
// points below the horizon (magnetic northern hemisphere). The data alone cannot tell a map S
// from −S (they differ in handedness and give opposite dips); the choice is made by the client's
// `handedness` when given, else by `hemisphere` (default north: dip > 0).
//
// Verdict rule. The magnetometer calibration's verdict never depends on the alignment:
// Calibration::accepted judges the magnetometer alone, and an accepted calibration stays accepted
// and usable (in the magnetometer's frame) when the alignment is not identified. Alignment's own
// verdict is `identified`, with `reasons` (alignment_unobservable, inconsistent_dip,
// too_few_samples) and `notes` when it is not. The field in the IMU frame is usable when both
// Calibration::accepted and Alignment::identified hold.
#pragma once

#include <cstddef>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

#include "magcal/fit.hpp"

namespace magcal {

// What the accelerometer reads at rest. Wire names "specific_force", "gravity".
enum class AccelConvention {
  specific_force,  // +1 g on the axis pointing up (what the sensor measures; the default)
  gravity,         // −1 g on the axis pointing up (drivers that negate the reading)
};
std::string_view to_string(AccelConvention convention);
std::optional<AccelConvention> parse_accel_convention(std::string_view text);

// Handedness of the magnetometer axes relative to the accelerometer's: right = `matrix` is a
// proper rotation (det +1), left = it includes a reflection (det −1). Wire names "right", "left".
enum class Handedness { right, left };
std::string_view to_string(Handedness handedness);
std::optional<Handedness> parse_handedness(std::string_view text);

// The magnetic hemisphere: north = the field points below the horizon (dip > 0): Europe, North
// America, most of Asia; south = dip < 0. Wire names "north", "south".
enum class Hemisphere { north, south };
std::string_view to_string(Hemisphere hemisphere);
std::optional<Hemisphere> parse_hemisphere(std::string_view text);

struct AlignmentOptions {
  AccelConvention accel_convention = AccelConvention::specific_force;
  // Decides between a map S and −S (see the header): a known handedness wins; else the dip's sign.
  std::optional<Handedness> handedness;
  Hemisphere hemisphere = Hemisphere::north;
  // Step (e): estimate the accelerometer's offset and per-axis scale from the quasi-static samples
  // first (refused, with the reason in AccelCalibration::why_not, when their attitudes do not
  // determine them); the alignment then uses the calibrated accelerometer.
  bool calibrate_accelerometer = false;
  // Robust refinement (samples whose dip is inconsistent are rejected and listed). Off: every
  // quasi-static sample counts.
  bool robust = true;
};

// Step (e): calibrated accelerometer = scale ⊙ (raw − offset) (per-axis scale, no cross terms).
struct AccelCalibration {
  bool requested = false;
  bool fitted = false;  // identified by the samples and applied; else why_not says why
  std::string why_not;
  Vec3 offset{};              // in the accelerometer's unit
  Vec3 scale{1.0, 1.0, 1.0};  // geometric mean 1
  double gravity = 0.0;       // |scale ⊙ (raw − offset)| at rest, in the accelerometer's unit
  Vec3 offset_std{};          // 1σ, accelerometer's unit
  Vec3 scale_std{};           // 1σ, dimensionless
  double rmse_pct = 0.0;      // rms of |calibrated| − gravity over the samples used, % of gravity
  std::size_t samples_used = 0;
};

struct Alignment {
  // calibrated magnetometer frame → accelerometer frame: field_imu = matrix · soft_iron · (raw −
  // offset). Orthogonal, det ±1; matrix = fine · axis_map_matrix.
  Mat3 matrix{};
  Mat3 axis_map_matrix{};  // the signed permutation (entries 0, ±1)
  // The right-angle part in words, row by row: accelerometer x, y, z in terms of magnetometer
  // axes, e.g. "+y,+x,-z" (MPU-9250).
  std::string axis_map;
  Handedness handedness = Handedness::right;

  // The fine proper rotation beyond the axis map (matrix · axis_map_matrixᵀ) as a rotation vector
  // in the accelerometer frame (degrees about its x, y, z) with the 1σ of each component, and its
  // angle with 1σ. The 1σ combine the alignment's own covariance with the magnetometer fit's.
  Vec3 misalignment_angles_deg{};
  Vec3 misalignment_angles_std_deg{};
  double misalignment_deg = 0.0;
  double misalignment_std_deg = 0.0;

  double dip_deg = 0.0;  // angle of the field below the horizon
  double dip_std_deg = 0.0;
  // RMS over the samples used of the per-sample dip minus dip_deg; and the same with the axis map
  // alone (no fine rotation), to show what the fine alignment buys.
  double dip_residual_deg = 0.0;
  double axis_map_dip_residual_deg = 0.0;

  // Predicted heading error (1σ, degrees) of a tilt-compensated compass using these parameters,
  // RMS over uniformly random attitudes: from the alignment's own noise and from the magnetometer
  // calibration's uncertainty (directly and through the alignment it biases), and both combined.
  // The accelerometer's own errors are not included.
  double heading_std_deg = 0.0;
  double heading_std_alignment_deg = 0.0;
  double heading_std_magnetometer_deg = 0.0;

  std::size_t samples = 0;            // samples given
  std::size_t static_samples = 0;     // quasi-static and not a magnetometer outlier
  std::size_t samples_used = 0;       // static samples after rejection
  std::vector<std::size_t> rejected;  // static samples whose dip is inconsistent (input indices)
  // Per input sample, its dip minus dip_deg (degrees, first order: residual / cos dip); NaN for
  // samples that are not quasi-static or are magnetometer outliers.
  std::vector<double> dip_residuals_deg;

  // Diagnostics of observability. map_contrast: robust dip scatter of the runner-up axis map over
  // the chosen one's (≈ 1: two maps fit equally). rotation_spread_deg: rms angular spread of the
  // attitudes about the worst-determined axis.
  double map_contrast = 0.0;
  double rotation_spread_deg = 0.0;

  AccelCalibration accel;

  bool identified = false;
  std::vector<Reason> reasons;     // empty iff identified
  std::vector<std::string> notes;  // human explanations (reasons, assumptions, accel step)
};

using AlignmentResult = std::variant<Alignment, FitError>;

// The figures of `alignment` a series follows (Calibration::alignment_summary).
AlignmentSummary summarise(const Alignment& alignment);

// The alignment of a given magnetometer calibration (the calibration is not changed).
//   takes    the magnetometer calibration fitted on `magnetometer` (its outlier indices refer to
//            it), the raw magnetometer samples, the accelerometer samples parallel to them (same
//            length, any unit, taken at the same instants), and options;
//   returns  an Alignment (identified or not, with reasons), or a FitError when the input cannot
//            be used at all: invalid_option (lengths differ, or the calibration does not belong
//            to these samples / is not a valid calibration), non_finite (with the sample index),
//            degenerate_samples (the accelerometer reads zero throughout);
//   never    throws for bad input (std::bad_alloc only).
// Its 1σ combine the alignment's own covariance with the magnetometer fit's, propagated through
// the alignment fitted on top of it.
AlignmentResult align(const Calibration& calibration, std::span<const Vec3> magnetometer,
                      std::span<const Vec3> accelerometer, const AlignmentOptions& options = {});

struct AlignedCalibration {
  Calibration calibration;
  Alignment alignment;
};
using AlignedFitResult = std::variant<AlignedCalibration, FitError>;

// The whole fit with alignment: fit(request), then align(), then — when the alignment is
// identified — one joint step that estimates the magnetometer calibration and the alignment
// together from both residuals (the radial one of every magnetometer inlier and the dip of every
// consistent quasi-static sample), leaving out of the magnetometer's residuals the samples whose
// dip was rejected (a disturbance that turned the field more than it changed its magnitude).
// The returned calibration then has the refined offset, soft iron, field strength, radii and
// axes with the joint 1σ, those samples added to `outliers`, and a note; its verdict, coverage
// and rmse are fit()'s. When the alignment is not identified the calibration is exactly fit()'s
// (apart from alignment_summary, which every returned calibration carries: its alignment's).
//   takes    a FitRequest (as fit()) and the accelerometer samples parallel to its samples;
//   returns  both, or fit()'s FitError, or align()'s;
//   never    throws for bad input (std::bad_alloc only).
AlignedFitResult fit_aligned(const FitRequest& request, std::span<const Vec3> accelerometer,
                             const AlignmentOptions& options = {});

// ---- the field in the IMU frame: when it may be used ------------------------------------------
// The one rule every consumer of `matrix` follows (`magcal apply --frame imu`, the exports with
// frame=imu): the field in the IMU frame needs an alignment (a batch with accelerometer samples)
// that is identified, on an accepted calibration — the verdict rule above. Checked in that order,
// so the first sentence a user reads names the first thing to fix.
enum class ImuFrameRefusal {
  no_alignment,              // magnetometer-only batch: nothing relates its axes to the IMU's
  alignment_not_identified,  // Alignment::identified is false (its reasons and first note say why)
  refused_calibration,       // Calibration::accepted is false
};
// Stable slugs: "no-alignment", "alignment-not-identified", "refused-calibration".
std::string_view to_string(ImuFrameRefusal refusal);

struct ImuFrameProblem {
  ImuFrameRefusal code;
  std::string detail;  // one sentence naming `subject` and what to do, e.g. "… has no alignment …"
};

// The wire names of `reasons` joined with ", " ("alignment_unobservable, inconsistent_dip"; empty
// for none): how the rule's sentences list reasons, and how every sentence the CLI prints does, so
// a reason reads the same wherever a user meets it.
std::string reasons_text(const std::vector<Reason>& reasons);

// Why `calibration` must not be applied in any frame, or nullopt when it may: a refused
// calibration (Calibration::accepted false) is no calibration of the sensor — its numbers are
// what the fit reached on data its verdict rejects — so no output may present them as calibrated,
// in the magnetometer's axes or the IMU's. The sentence names `subject` and lists the reasons
// ("the calibration of cal.json is refused: insufficient_coverage"). The IMU frame's rule below
// ends with this check (refused_calibration); the magnetometer's own frame needs only this one.
//   never    throws (std::bad_alloc only).
std::optional<std::string> refused_calibration_problem(const Calibration& calibration,
                                                       std::string_view subject);

// Why the field in the IMU frame cannot be written with `calibration` and `alignment`, or nullopt
// when it can.
//   takes    the calibration, its alignment (nullopt for a magnetometer-only batch) and the words
//            naming them in the sentence (e.g. "device 'imu-07'", "cal.json");
//   returns  the first refusal of the rule above with its sentence, or nullopt;
//   never    throws (std::bad_alloc only).
std::optional<ImuFrameProblem> imu_frame_problem(const Calibration& calibration,
                                                 const std::optional<Alignment>& alignment,
                                                 std::string_view subject);

}  // namespace magcal
