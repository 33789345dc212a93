// orientation.hpp — an alignment rotation as ArduPilot's COMPASS_ORIENT or PX4's CAL_MAGn_ROT.
//
// Both firmwares rotate a magnetometer reading by one of an enumerated list of orientations (most
// of them right angles). The alignment magcald measures is a right-angle rotation E (the mounting:
// which accelerometer axis each magnetometer axis is) times a small fine rotation (the mounting
// error). Split: E is the signed permutation matrix with det +1 nearest to R in the Frobenius norm,
// i.e. the one of the 24 maximising trace(Eᵀ R); fine = R·Eᵀ, so R = fine·E (the fine part acts in
// the accelerometer frame, after E). The fine angle is that of `fine`; it is the heading a target
// that takes only E loses. Of several enum values with the same matrix the lowest is chosen (the
// oldest, known to the most firmware versions).
#pragma once

#include <optional>
#include <string>
#include <variant>

#include "magcal/export.hpp"

namespace magcal::exporting {

struct OrientationChoice {
  int value = 0;          // the enum value written to the parameter
  std::string name;       // e.g. "ROTATION_ROLL_180_YAW_90"
  Mat3 right_angle{};     // E
  double fine_deg = 0.0;  // angle of R·Eᵀ
};

enum class OrientationTable { ardupilot, px4 };

// A fine rotation below this is floating-point rounding of an exact right angle (acos near 1 turns
// 1e-16 into ~1e-6°), not a mounting error, and not worth a "lost" sentence.
inline constexpr double kNegligibleRotationDeg = 0.001;

// Takes an orthonormal alignment R; returns the enum for its right-angle part, or
// alignment_not_representable when R is a reflection (det −1: neither firmware rotates by one) or
// more than kRightAngleToleranceDeg from every right-angle rotation. `target_title` names the
// target in the error sentence.
std::variant<OrientationChoice, ExportError> choose_orientation(const Mat3& alignment,
                                                                OrientationTable table,
                                                                std::string_view target_title);

// The `lost` sentence for a target that takes only the right-angle part, or nullopt when the fine
// rotation is negligible. `parameter` is the orientation parameter (e.g. "COMPASS_ORIENT"),
// `matrix` the target's name for its symmetric soft-iron matrix.
std::optional<std::string> fine_rotation_lost(const OrientationChoice& choice,
                                              std::string_view parameter, std::string_view matrix);

}  // namespace magcal::exporting
