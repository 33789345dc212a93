// magcal/export.hpp — a calibration rendered in the file format a target firmware or library loads.
//
// Plain std:: types only (no Eigen, no HTTP, no storage): api/ and cli/ translation units that
// include httplib.h may include it.
//
// What an export is
// -----------------
// magcald's calibration says calibrated = A·(raw − b), |calibrated| ≈ F, in the samples' unit
// (magcal/fit.hpp), optionally followed by an alignment rotation R (calibrated magnetometer frame →
// accelerometer/IMU frame), so aligned = R·A·(raw − b). Every target writes the same correction in
// its own convention: the offset added (ArduPilot) or subtracted (everyone else), in milligauss
// (ArduPilot), gauss (PX4), integer counts (Betaflight, INAV, SlimeVR) or the samples' unit
// (Fusion, MATLAB, json); the matrix applied before (PX4) or after (ArduPilot) the orientation,
// symmetric (ArduPilot, PX4), full (Fusion, MATLAB, SlimeVR), transposed for row vectors (MATLAB),
// diagonal (INAV) or absent (Betaflight). Each target's file in export/src/ quotes the target's own
// source for its formula. docs/export.md has one table per target.
//
// Units. A target in physical units receives raw samples the firmware's driver has already scaled
// (ArduPilot: mG, PX4: G); a target in counts receives the sensor's integer readings. The scale s
// from the calibration's unit to the target's is exact between physical units; between counts and a
// physical unit it is counts_per_ut (counts per µT), which the caller must give. Offsets and F
// scale by s; A is dimensionless and does not.
//
// Frames. The raw samples magcald fitted are taken to be in the frame in which the target applies
// its offset (each target's docs say which: e.g. after Betaflight's mag_align, before INAV's;
// the AK8963's own axes for SlimeVR, which remaps them). A target with an orientation enum
// (ArduPilot COMPASS_ORIENT, PX4 CAL_MAGn_ROT) gets the right-angle part of the alignment when the
// alignment is within kRightAngleToleranceDeg of a right-angle rotation; their soft-iron matrices
// are symmetric and cannot hold the remaining fine rotation, which is then lost (and said so).
// Targets with a full matrix (Fusion, MATLAB, SlimeVR, json) get R·A exactly.
//
// What is lost. Every ExportedFile lists, in plain words, what the target cannot represent
// (`lost`: soft iron for Betaflight, the off-diagonal terms for INAV, a fine rotation for ArduPilot
// and PX4, integer rounding, …) and what the user must know to load it (`notes`). An export that
// loses nothing has an empty `lost`.
//
// Contract of export_calibration():
//   takes   a Calibration (offset, soft_iron, field_strength, unit; `accepted` is checked), an
//           optional alignment (3×3, orthonormal, det ±1) and ExportOptions;
//   returns an ExportedFile (body, content type, file name, lost, notes) or an ExportError with a
//           stable code and a sentence naming the offending value;
//   never   throws for bad input (std::bad_alloc only); the body is complete or not produced.
#pragma once

#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

#include "magcal/fit.hpp"

namespace magcal::exporting {

enum class Target { ardupilot, px4, fusion, matlab, slimevr, betaflight, inav, json };
// Wire names: "ardupilot", "px4", "fusion", "matlab", "slimevr", "betaflight", "inav", "json".
std::string_view to_string(Target target);
std::optional<Target> parse_target(std::string_view text);
// Every target, in the order above (for listings and help texts).
std::span<const Target> all_targets();

// A right-angle part is emitted as ArduPilot/PX4's orientation enum only when the alignment is
// within this angle of it. Hand-mounted boards are off by 1–3° (the alignment engine's expected
// mounting error); a residual beyond 5° means the board is not mounted at a right angle (or the
// alignment is wrong), and silently dropping more than that would cost more heading than the rest
// of the calibration leaves.
inline constexpr double kRightAngleToleranceDeg = 5.0;

// What the comment header of a file names (where the format has comments). Free text is written
// with control characters and backslashes replaced, so it cannot end a comment early.
struct HeaderInfo {
  std::string device_id;
  std::optional<std::int64_t> batch_id;
  std::string recorded_at;      // RFC 3339, as stored
  std::string magcald_version;  // e.g. "0.1.0"
};

struct ExportOptions {
  std::string target;  // wire name, see to_string(Target); anything else is unknown_target
  // Compass slot where the target has several: ArduPilot 1–3 (COMPASS_…, COMPASS_…2, …3; default
  // 1), PX4 0–3 (CAL_MAG0_… … CAL_MAG3_…; default 0). Other targets have none: giving one is an
  // error.
  std::optional<int> instance;
  // COMPASS_DEV_ID / CAL_MAGn_ID (ArduPilot and PX4 only). 0 … 2³¹−1 (both store an int32).
  std::optional<std::int64_t> device_id_param;
  // Counts per µT of the sensor's driver: needed between a counts calibration and a target in
  // physical units, and between a physical calibration and a target in counts. Finite, > 0.
  std::optional<double> counts_per_ut;
  // MAVLink system and component id written in each row of a QGroundControl .params file (PX4).
  // QGroundControl refuses a whole file whose system id differs from the vehicle's. 1–255.
  int mavlink_system_id = 1;
  int mavlink_component_id = 1;
  // Export a calibration magcald refused (accepted == false). Off: such a calibration is an error.
  bool allow_refused = false;
  HeaderInfo header;
};

struct ExportedFile {
  std::string body;
  std::string content_type;        // e.g. "text/plain; charset=utf-8"
  std::string filename;            // suggested, [A-Za-z0-9._-] only
  std::vector<std::string> lost;   // what the target cannot represent, one sentence each
  std::vector<std::string> notes;  // what the user must know to load the file
};

enum class ExportErrorCode {
  // The request itself is malformed (HTTP 400):
  unknown_target,         // options.target is not a wire name
  invalid_option,         // a value out of its domain, or an option the target does not take
  instance_out_of_range,  // instance outside the target's compass slots
  // The request is well-formed but this calibration cannot be exported so (HTTP 422):
  counts_per_ut_required,       // counts ↔ physical units without options.counts_per_ut
  invalid_calibration,          // non-finite values, F ≤ 0, soft iron not symmetric where needed
  refused_calibration,          // accepted == false and allow_refused is off
  invalid_alignment,            // not orthonormal (‖RᵀR − I‖ > 1e-6) or not finite
  alignment_not_representable,  // e.g. a reflection, or no right angle within tolerance
  value_out_of_range,           // a value does not fit the target's field (e.g. int16 counts)
};
// Stable slugs: "unknown-target", "invalid-option", "instance-out-of-range",
// "counts-per-ut-required", "invalid-calibration", "refused-calibration", "invalid-alignment",
// "alignment-not-representable", "value-out-of-range".
std::string_view to_string(ExportErrorCode code);
// True for the codes above the line (the client's request is wrong: 400); false for the others
// (this calibration cannot be exported as asked: 422).
bool is_request_error(ExportErrorCode code);

struct ExportError {
  ExportErrorCode code;
  std::string detail;  // one sentence, e.g. "instance 4 is out of range: ArduPilot has compass 1–3"
};

using ExportResult = std::variant<ExportedFile, ExportError>;

// The one entry point: renders `calibration` (followed by `alignment` when given) for
// options.target. See the contract at the top of this file.
ExportResult export_calibration(const Calibration& calibration,
                                const std::optional<Mat3>& alignment, const ExportOptions& options);

// ---- suits ----------------------------------------------------------------------------------
// A suit export is one POSIX ustar archive holding each device's file (named by the device, as
// export_calibration names it) and MANIFEST.txt (suit, target, and per device its file, what is
// lost and the notes). Every member is exported with the same options except the header and the
// device id parameter; the first member that cannot be exported makes the whole export an error
// naming that device (nothing half-written). Member names that collide after sanitising get
// "-2", "-3", … before the extension.
struct SuitMember {
  const Calibration* calibration = nullptr;  // not owned; must outlive the call
  std::optional<Mat3> alignment;
  HeaderInfo header;  // header.device_id names the member file
  std::optional<std::int64_t> device_id_param;
};

struct SuitExportOptions {
  std::string suit_id;
  ExportOptions member_options;    // target, instance, counts_per_ut, … (its header is ignored)
  std::int64_t archive_mtime = 0;  // seconds since 1970 written in every member header
};

// Returns the archive (content type "application/x-tar", filename "<suit>-<target>.tar", lost and
// notes prefixed with the device id) or the first member's ExportError (detail prefixed with the
// device id). An empty suit is invalid_option.
ExportResult export_suit(std::span<const SuitMember> members, const SuitExportOptions& options);

}  // namespace magcal::exporting
