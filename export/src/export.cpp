// export.cpp — the entry point of magcal/export.hpp.
//
// Order of checks (the first failure is the answer, nothing is rendered before all pass):
//   1. the target name;                                          → unknown_target
//   2. the options against the target (slot, device id, counts_per_ut, MAVLink ids);
//                                                                → instance_out_of_range,
//                                                                invalid_option
//   3. the calibration (finite, F > 0, A symmetric, accepted);   → invalid_calibration,
//   refused_calibration
//   4. the alignment (finite, orthonormal);                      → invalid_alignment
//   5. the unit conversion (counts ↔ physical needs counts_per_ut);  → counts_per_ut_required
//   6. the target's renderer (what its format cannot hold).      → alignment_not_representable,
//   value_out_of_range
// One table below says, per target, its unit, its compass slots and which options it takes.
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <string>

#include "magcal/export.hpp"
#include "mat3.hpp"
#include "render.hpp"
#include "text.hpp"

namespace magcal::exporting {
namespace {

enum class TargetUnit {
  milligauss,   // ArduPilot: drivers deliver mG (COMPASS_OFS_* "Units: mGauss")
  gauss,        // PX4: sensor_mag x/y/z "[Gauss]" (msg/SensorMag.msg lines 6–8)
  counts,       // Betaflight, INAV, SlimeVR: the sensor's integer readings
  calibration,  // Fusion, MATLAB, json: unit-agnostic, written in the calibration's own unit
};

struct InstanceRange {
  int first, last, fallback;
};

struct TargetSpec {
  Target target;
  std::string_view wire;
  std::string_view title;
  TargetUnit unit;
  std::optional<InstanceRange> instances;
  bool takes_device_id;
  bool takes_mavlink_ids;
  Rendered (*render)(const RenderInput&);
};

constexpr std::array<TargetSpec, 8> kTargets{{
    {Target::ardupilot, "ardupilot", "ArduPilot", TargetUnit::milligauss, InstanceRange{1, 3, 1},
     true, false, render_ardupilot},
    {Target::px4, "px4", "PX4", TargetUnit::gauss, InstanceRange{0, 3, 0}, true, true, render_px4},
    {Target::fusion, "fusion", "Fusion", TargetUnit::calibration, std::nullopt, false, false,
     render_fusion},
    {Target::matlab, "matlab", "MATLAB", TargetUnit::calibration, std::nullopt, false, false,
     render_matlab},
    {Target::slimevr, "slimevr", "SlimeVR", TargetUnit::counts, std::nullopt, false, false,
     render_slimevr},
    {Target::betaflight, "betaflight", "Betaflight", TargetUnit::counts, std::nullopt, false, false,
     render_betaflight},
    {Target::inav, "inav", "INAV", TargetUnit::counts, std::nullopt, false, false, render_inav},
    {Target::json, "json", "json", TargetUnit::calibration, std::nullopt, false, false,
     render_json},
}};

constexpr std::array<Target, 8> kAllTargets{Target::ardupilot, Target::px4,     Target::fusion,
                                            Target::matlab,    Target::slimevr, Target::betaflight,
                                            Target::inav,      Target::json};

const TargetSpec& spec_of(Target target) {
  for (const TargetSpec& spec : kTargets)
    if (spec.target == target) return spec;
  return kTargets[0];  // unreachable: every Target has a row
}

ExportError error(ExportErrorCode code, std::string detail) { return {code, std::move(detail)}; }

// Step 2. Sets `instance` to the slot to write (the target's default when none is given).
std::optional<ExportError> check_options(const TargetSpec& spec, const ExportOptions& options,
                                         int& instance) {
  const std::string title(spec.title);
  instance = 0;
  if (spec.instances) {
    const InstanceRange range = *spec.instances;
    instance = options.instance.value_or(range.fallback);
    if (instance < range.first || instance > range.last)
      return error(ExportErrorCode::instance_out_of_range,
                   "instance " + std::to_string(instance) + " is out of range: " + title +
                       " has compass " + std::to_string(range.first) + "–" +
                       std::to_string(range.last));
  } else if (options.instance) {
    return error(ExportErrorCode::invalid_option,
                 title + " has no compass index; leave instance out");
  }
  if (options.device_id_param) {
    if (!spec.takes_device_id)
      return error(ExportErrorCode::invalid_option,
                   title + " has no device id parameter; leave device_id_param out");
    constexpr std::int64_t kInt32Max = std::numeric_limits<std::int32_t>::max();
    if (*options.device_id_param < 0 || *options.device_id_param > kInt32Max)
      return error(ExportErrorCode::invalid_option,
                   "device_id_param " + std::to_string(*options.device_id_param) +
                       " does not fit the int32 parameter (0–2147483647)");
  }
  if (options.counts_per_ut &&
      !(std::isfinite(*options.counts_per_ut) && *options.counts_per_ut > 0))
    return error(ExportErrorCode::invalid_option, "counts_per_ut must be a finite number > 0");
  const bool mavlink_given = options.mavlink_system_id != 1 || options.mavlink_component_id != 1;
  if (mavlink_given && !spec.takes_mavlink_ids)
    return error(ExportErrorCode::invalid_option,
                 title + " files carry no MAVLink ids; leave them out");
  for (const int id : {options.mavlink_system_id, options.mavlink_component_id})
    if (id < 1 || id > 255)
      return error(ExportErrorCode::invalid_option,
                   "MAVLink system and component ids are 1–255, not " + std::to_string(id));
  return std::nullopt;
}

bool all_finite(const Vec3& v) {
  return std::isfinite(v[0]) && std::isfinite(v[1]) && std::isfinite(v[2]);
}
bool all_finite(const Mat3& m) { return all_finite(m[0]) && all_finite(m[1]) && all_finite(m[2]); }

// Step 3.
std::optional<ExportError> check_calibration(const Calibration& cal, const ExportOptions& options) {
  if (!all_finite(cal.offset) || !all_finite(cal.soft_iron) || !std::isfinite(cal.field_strength))
    return error(ExportErrorCode::invalid_calibration,
                 "the calibration has a non-finite offset, soft iron or field strength");
  if (!(cal.field_strength > 0))
    return error(ExportErrorCode::invalid_calibration,
                 "the calibration's field strength is not > 0");
  // The engine's A is symmetric by construction; a relative asymmetry above 1e-9 is not rounding
  // but a foreign matrix, which ArduPilot's and PX4's symmetric parameters could not hold.
  constexpr double kSymmetryTolerance = 1e-9;
  double largest = 1.0;
  for (const Vec3& row : cal.soft_iron)
    for (double v : row) largest = std::max(largest, std::abs(v));
  if (max_abs_difference(cal.soft_iron, transpose(cal.soft_iron)) > kSymmetryTolerance * largest)
    return error(ExportErrorCode::invalid_calibration, "the soft-iron matrix is not symmetric");
  if (!cal.accepted && !options.allow_refused)
    return error(ExportErrorCode::refused_calibration,
                 "magcald refused this calibration; export it only with allow_refused");
  return std::nullopt;
}

// Step 4. The engine produces an orthonormal matrix; 1e-6 leaves room for a matrix that went
// through JSON or float storage, and is far below any angle that matters for heading (1e-6 rad).
std::optional<ExportError> check_alignment(const std::optional<Mat3>& alignment) {
  if (!alignment) return std::nullopt;
  if (!all_finite(*alignment))
    return error(ExportErrorCode::invalid_alignment, "the alignment matrix is not finite");
  constexpr double kOrthonormalTolerance = 1e-6;
  if (max_abs_difference(multiply(transpose(*alignment), *alignment), identity3()) >
      kOrthonormalTolerance)
    return error(ExportErrorCode::invalid_alignment,
                 "the alignment matrix is not a rotation (RᵀR differs from I by more than 1e-6)");
  return std::nullopt;
}

struct UnitScale {
  double scale = 1.0;  // target units per calibration unit
  std::string label;
};

// Step 5. 1 µT = 10 mG = 0.01 G.
std::variant<UnitScale, ExportError> unit_scale(Unit from, TargetUnit to,
                                                std::optional<double> counts_per_ut,
                                                std::string_view title,
                                                std::vector<std::string>& notes) {
  const std::optional<double> ut_per_unit = microtesla_per_unit(from);  // nullopt for counts
  const std::string from_name(to_string(from));
  if (to == TargetUnit::calibration) {
    if (counts_per_ut)
      notes.push_back("counts_per_ut is not used: " + std::string(title) +
                      " takes the calibration in its own unit (" + from_name + ")");
    return UnitScale{1.0, from_name};
  }
  if (to == TargetUnit::counts) {
    if (!ut_per_unit) {
      if (counts_per_ut) notes.push_back("counts_per_ut is not used: the calibration is in counts");
      return UnitScale{1.0, "counts"};
    }
    if (!counts_per_ut)
      return error(ExportErrorCode::counts_per_ut_required,
                   std::string(title) +
                       " works in the sensor's counts and this calibration is in " + from_name +
                       ": give counts_per_ut (counts per µT of the driver)");
    return UnitScale{*ut_per_unit * *counts_per_ut, "counts"};
  }
  const double target_per_ut = to == TargetUnit::milligauss ? 10.0 : 0.01;
  const std::string label = to == TargetUnit::milligauss ? "mG" : "G";
  if (ut_per_unit) {
    if (counts_per_ut)
      notes.push_back("counts_per_ut is not used: the calibration is in " + from_name);
    return UnitScale{*ut_per_unit * target_per_ut, label};
  }
  if (!counts_per_ut)
    return error(ExportErrorCode::counts_per_ut_required,
                 std::string(title) + " works in " + label +
                     " and this calibration is in counts: give counts_per_ut (counts per µT of the "
                     "sensor's driver)");
  return UnitScale{target_per_ut / *counts_per_ut, label};
}

}  // namespace

std::string_view to_string(Target target) { return spec_of(target).wire; }

std::optional<Target> parse_target(std::string_view text) {
  for (const TargetSpec& spec : kTargets)
    if (spec.wire == text) return spec.target;
  return std::nullopt;
}

std::span<const Target> all_targets() { return kAllTargets; }

std::string_view to_string(ExportErrorCode code) {
  switch (code) {
    case ExportErrorCode::unknown_target: return "unknown-target";
    case ExportErrorCode::invalid_option: return "invalid-option";
    case ExportErrorCode::instance_out_of_range: return "instance-out-of-range";
    case ExportErrorCode::counts_per_ut_required: return "counts-per-ut-required";
    case ExportErrorCode::invalid_calibration: return "invalid-calibration";
    case ExportErrorCode::refused_calibration: return "refused-calibration";
    case ExportErrorCode::invalid_alignment: return "invalid-alignment";
    case ExportErrorCode::alignment_not_representable: return "alignment-not-representable";
    case ExportErrorCode::value_out_of_range: return "value-out-of-range";
  }
  return "invalid-option";
}

bool is_request_error(ExportErrorCode code) {
  return code == ExportErrorCode::unknown_target || code == ExportErrorCode::invalid_option ||
         code == ExportErrorCode::instance_out_of_range;
}

ExportResult export_calibration(const Calibration& calibration,
                                const std::optional<Mat3>& alignment,
                                const ExportOptions& options) {
  const std::optional<Target> target = parse_target(options.target);
  if (!target) {
    std::string known;
    for (const TargetSpec& spec : kTargets) {
      if (!known.empty()) known += ", ";
      known += spec.wire;
    }
    return error(ExportErrorCode::unknown_target, "unknown target '" +
                                                      comment_safe(options.target.substr(0, 40)) +
                                                      "' (one of " + known + ")");
  }
  const TargetSpec& spec = spec_of(*target);
  int instance = 0;
  if (auto failure = check_options(spec, options, instance)) return *failure;
  if (auto failure = check_calibration(calibration, options)) return *failure;
  if (auto failure = check_alignment(alignment)) return *failure;

  std::vector<std::string> notes;
  auto scale = unit_scale(calibration.unit, spec.unit, options.counts_per_ut, spec.title, notes);
  if (auto* failure = std::get_if<ExportError>(&scale)) return *failure;
  const UnitScale& unit = std::get<UnitScale>(scale);

  const Prepared prepared{scaled(calibration.offset, unit.scale), calibration.soft_iron,
                          calibration.field_strength * unit.scale, unit.label, alignment};
  const RenderInput input{prepared, options, instance, file_stem(options.header.device_id),
                          std::move(notes)};
  return spec.render(input);
}

// ---- shared by the renderers -----------------------------------------------------------------

Mat3 aligned_matrix(const Prepared& calibration) {
  return calibration.alignment ? multiply(*calibration.alignment, calibration.soft_iron)
                               : calibration.soft_iron;
}

std::string soft_iron_size(const Mat3& soft_iron) {
  return "largest |A − I| entry " +
         number_rounded(max_abs_difference(soft_iron, identity3()), 1e-4);
}

bool is_identity(const Mat3& soft_iron) {
  return max_abs_difference(soft_iron, identity3()) == 0.0;
}

std::optional<long> rounded_within(double value, long lo, long hi) {
  if (!std::isfinite(value)) return std::nullopt;
  const double r = std::round(value);
  if (r < static_cast<double>(lo) || r > static_cast<double>(hi)) return std::nullopt;
  return static_cast<long>(r);
}

}  // namespace magcal::exporting
