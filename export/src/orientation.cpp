// orientation.cpp — see orientation.hpp. The two enum tables, each from its firmware's source.
#include "orientation.hpp"

#include <array>
#include <cmath>
#include <cstdio>
#include <span>

#include "mat3.hpp"
#include "text.hpp"

namespace magcal::exporting {
namespace {

struct NamedRotation {
  int value;
  const char* name;
  Mat3 matrix;  // body = matrix · sensor
};

// ArduPilot: enum Rotation (libraries/AP_Math/rotations.h) applied by Vector3<T>::rotate
// (libraries/AP_Math/vector3.cpp @063394c, from line 29), which the compass backend calls in
// rotate_field() before correct_field(). Each matrix below is that switch's code applied to the
// basis vectors, e.g. ROTATION_ROLL_90: "tmp = z; z = y; y = -tmp" → (x, −z, y). Only the
// right-angle entries; the 45° ones and ROTATION_ROLL_90_PITCH_68_YAW_293 (38) are not right
// angles. 26 and 27 repeat 14 and 10 (the same matrices), so all 24 rotations are present.
constexpr std::array<NamedRotation, 26> kArduPilot{{
    {0, "ROTATION_NONE", {{{1, 0, 0}, {0, 1, 0}, {0, 0, 1}}}},
    {2, "ROTATION_YAW_90", {{{0, -1, 0}, {1, 0, 0}, {0, 0, 1}}}},
    {4, "ROTATION_YAW_180", {{{-1, 0, 0}, {0, -1, 0}, {0, 0, 1}}}},
    {6, "ROTATION_YAW_270", {{{0, 1, 0}, {-1, 0, 0}, {0, 0, 1}}}},
    {8, "ROTATION_ROLL_180", {{{1, 0, 0}, {0, -1, 0}, {0, 0, -1}}}},
    {10, "ROTATION_ROLL_180_YAW_90", {{{0, 1, 0}, {1, 0, 0}, {0, 0, -1}}}},
    {12, "ROTATION_PITCH_180", {{{-1, 0, 0}, {0, 1, 0}, {0, 0, -1}}}},
    {14, "ROTATION_ROLL_180_YAW_270", {{{0, -1, 0}, {-1, 0, 0}, {0, 0, -1}}}},
    {16, "ROTATION_ROLL_90", {{{1, 0, 0}, {0, 0, -1}, {0, 1, 0}}}},
    {18, "ROTATION_ROLL_90_YAW_90", {{{0, 0, 1}, {1, 0, 0}, {0, 1, 0}}}},
    {20, "ROTATION_ROLL_270", {{{1, 0, 0}, {0, 0, 1}, {0, -1, 0}}}},
    {22, "ROTATION_ROLL_270_YAW_90", {{{0, 0, -1}, {1, 0, 0}, {0, -1, 0}}}},
    {24, "ROTATION_PITCH_90", {{{0, 0, 1}, {0, 1, 0}, {-1, 0, 0}}}},
    {25, "ROTATION_PITCH_270", {{{0, 0, -1}, {0, 1, 0}, {1, 0, 0}}}},
    {26, "ROTATION_PITCH_180_YAW_90", {{{0, -1, 0}, {-1, 0, 0}, {0, 0, -1}}}},
    {27, "ROTATION_PITCH_180_YAW_270", {{{0, 1, 0}, {1, 0, 0}, {0, 0, -1}}}},
    {28, "ROTATION_ROLL_90_PITCH_90", {{{0, 1, 0}, {0, 0, -1}, {-1, 0, 0}}}},
    {29, "ROTATION_ROLL_180_PITCH_90", {{{0, 0, -1}, {0, -1, 0}, {-1, 0, 0}}}},
    {30, "ROTATION_ROLL_270_PITCH_90", {{{0, -1, 0}, {0, 0, 1}, {-1, 0, 0}}}},
    {31, "ROTATION_ROLL_90_PITCH_180", {{{-1, 0, 0}, {0, 0, -1}, {0, -1, 0}}}},
    {32, "ROTATION_ROLL_270_PITCH_180", {{{-1, 0, 0}, {0, 0, 1}, {0, 1, 0}}}},
    {33, "ROTATION_ROLL_90_PITCH_270", {{{0, -1, 0}, {0, 0, -1}, {1, 0, 0}}}},
    {34, "ROTATION_ROLL_180_PITCH_270", {{{0, 0, 1}, {0, -1, 0}, {1, 0, 0}}}},
    {35, "ROTATION_ROLL_270_PITCH_270", {{{0, 1, 0}, {0, 0, 1}, {1, 0, 0}}}},
    {36, "ROTATION_ROLL_90_PITCH_180_YAW_90", {{{0, 0, 1}, {-1, 0, 0}, {0, -1, 0}}}},
    {37, "ROTATION_ROLL_90_YAW_270", {{{0, 0, -1}, {-1, 0, 0}, {0, 1, 0}}}},
}};

// PX4: enum Rotation and rot_lookup[] (src/lib/conversion/rotation.h @019b565: roll, pitch, yaw in
// degrees per value); get_rot_matrix() (rotation.cpp) builds Dcmf{Eulerf{roll, pitch, yaw}}, the
// 3-2-1 matrix Rz(yaw)·Ry(pitch)·Rx(roll) (src/lib/matrix/matrix/Dcm.hpp, Dcm(const Euler&)).
// Magnetometer::Correct() multiplies by it after the scale (sensor_calibration/Magnetometer.hpp).
// Only entries whose three angles are multiples of 90°, up to 43 (ROTATION_PITCH_90_YAW_180):
// ParametersUpdate() resets a CAL_MAGn_ROT ≥ ROTATION_MAX, which is smaller on older firmware.
struct EulerEntry {
  int value;
  const char* name;
  int roll, pitch, yaw;
};
constexpr std::array<EulerEntry, 29> kPx4Euler{{
    {0, "ROTATION_NONE", 0, 0, 0},
    {2, "ROTATION_YAW_90", 0, 0, 90},
    {4, "ROTATION_YAW_180", 0, 0, 180},
    {6, "ROTATION_YAW_270", 0, 0, 270},
    {8, "ROTATION_ROLL_180", 180, 0, 0},
    {10, "ROTATION_ROLL_180_YAW_90", 180, 0, 90},
    {12, "ROTATION_PITCH_180", 0, 180, 0},
    {14, "ROTATION_ROLL_180_YAW_270", 180, 0, 270},
    {16, "ROTATION_ROLL_90", 90, 0, 0},
    {18, "ROTATION_ROLL_90_YAW_90", 90, 0, 90},
    {20, "ROTATION_ROLL_270", 270, 0, 0},
    {22, "ROTATION_ROLL_270_YAW_90", 270, 0, 90},
    {24, "ROTATION_PITCH_90", 0, 90, 0},
    {25, "ROTATION_PITCH_270", 0, 270, 0},
    {26, "ROTATION_PITCH_180_YAW_90", 0, 180, 90},
    {27, "ROTATION_PITCH_180_YAW_270", 0, 180, 270},
    {28, "ROTATION_ROLL_90_PITCH_90", 90, 90, 0},
    {29, "ROTATION_ROLL_180_PITCH_90", 180, 90, 0},
    {30, "ROTATION_ROLL_270_PITCH_90", 270, 90, 0},
    {31, "ROTATION_ROLL_90_PITCH_180", 90, 180, 0},
    {32, "ROTATION_ROLL_270_PITCH_180", 270, 180, 0},
    {33, "ROTATION_ROLL_90_PITCH_270", 90, 270, 0},
    {34, "ROTATION_ROLL_180_PITCH_270", 180, 270, 0},
    {35, "ROTATION_ROLL_270_PITCH_270", 270, 270, 0},
    {36, "ROTATION_ROLL_90_PITCH_180_YAW_90", 90, 180, 90},
    {37, "ROTATION_ROLL_90_YAW_270", 90, 0, 270},
    {41, "ROTATION_ROLL_270_YAW_180", 270, 0, 180},
    {42, "ROTATION_ROLL_270_YAW_270", 270, 0, 270},
    {43, "ROTATION_PITCH_90_YAW_180", 0, 90, 180},
}};

// Exact integer sine/cosine of a multiple of 90°.
int cos90(int degrees) { return std::array{1, 0, -1, 0}[(degrees / 90) % 4]; }
int sin90(int degrees) { return std::array{0, 1, 0, -1}[(degrees / 90) % 4]; }

// The Dcm(Euler) formula of PX4's matrix library, with exact right-angle sines and cosines.
Mat3 px4_dcm(const EulerEntry& e) {
  const double cp = cos90(e.roll), sp = sin90(e.roll);
  const double ct = cos90(e.pitch), st = sin90(e.pitch);
  const double cs = cos90(e.yaw), ss = sin90(e.yaw);
  return Mat3{{{ct * cs, -cp * ss + sp * st * cs, sp * ss + cp * st * cs},
               {ct * ss, cp * cs + sp * st * ss, -sp * cs + cp * st * ss},
               {-st, sp * ct, cp * ct}}};
}

// The proper signed permutation matrix nearest to R: for each of the 6 permutations and 8 sign
// patterns with det +1, the one with the largest trace(Eᵀ R) = Σ sign·R[row][perm(row)].
Mat3 nearest_right_angle(const Mat3& r) {
  constexpr std::array<std::array<int, 3>, 6> kPermutations{
      {{0, 1, 2}, {0, 2, 1}, {1, 0, 2}, {1, 2, 0}, {2, 0, 1}, {2, 1, 0}}};
  Mat3 best{};
  double best_score = -1e300;
  for (const auto& perm : kPermutations) {
    for (int signs = 0; signs < 8; ++signs) {
      Mat3 e{};
      double score = 0.0;
      for (int row = 0; row < 3; ++row) {
        const double sign = (signs >> row) & 1 ? -1.0 : 1.0;
        e[row][perm[row]] = sign;
        score += sign * r[row][perm[row]];
      }
      if (determinant(e) < 0) continue;
      if (score > best_score) {
        best_score = score;
        best = e;
      }
    }
  }
  return best;
}

std::string describe(double degrees) { return number_rounded(degrees, 0.01) + "°"; }

}  // namespace

std::variant<OrientationChoice, ExportError> choose_orientation(const Mat3& alignment,
                                                                OrientationTable table,
                                                                std::string_view target_title) {
  const std::string title(target_title);
  if (determinant(alignment) < 0)
    return ExportError{ExportErrorCode::alignment_not_representable,
                       "the alignment is a reflection (det −1, a left-handed magnetometer); " +
                           title +
                           " rotates by proper rotations only — export without the alignment, the "
                           "firmware's driver fixes the handedness"};
  const Mat3 right_angle = nearest_right_angle(alignment);
  const double fine = rotation_angle_deg(multiply(alignment, transpose(right_angle)));
  if (fine > kRightAngleToleranceDeg)
    return ExportError{ExportErrorCode::alignment_not_representable,
                       "the alignment is " + describe(fine) +
                           " from the nearest right-angle rotation (tolerance " +
                           describe(kRightAngleToleranceDeg) + "); " + title +
                           "'s orientation parameter takes right angles only"};
  constexpr double kExact = 1e-12;  // the tables hold exact integers
  if (table == OrientationTable::ardupilot) {
    for (const NamedRotation& entry : kArduPilot)
      if (max_abs_difference(entry.matrix, right_angle) < kExact)
        return OrientationChoice{entry.value, entry.name, right_angle, fine};
  } else {
    for (const EulerEntry& entry : kPx4Euler)
      if (max_abs_difference(px4_dcm(entry), right_angle) < kExact)
        return OrientationChoice{entry.value, entry.name, right_angle, fine};
  }
  // Both tables hold all 24 right-angle rotations (tests/export checks), so this is unreachable
  // unless a table is edited wrongly.
  return ExportError{ExportErrorCode::alignment_not_representable,
                     title + " has no orientation value for this right-angle rotation"};
}

std::optional<std::string> fine_rotation_lost(const OrientationChoice& choice,
                                              std::string_view parameter, std::string_view matrix) {
  if (choice.fine_deg < kNegligibleRotationDeg) return std::nullopt;
  return "the alignment's fine rotation of " + number_rounded(choice.fine_deg, 0.001) +
         "° is not applied: " + std::string(parameter) + " takes the right-angle part (" +
         choice.name + ") and " + std::string(matrix) +
         " is symmetric, so it cannot hold a rotation; headings are off by up to that angle";
}

}  // namespace magcal::exporting
