// target_px4.cpp — a QGroundControl parameter file for PX4 (.params, tab-separated rows).
//
// PX4's own formula, src/lib/sensor_calibration/Magnetometer.hpp (Correct()):
//   _rotation · (_scale · ((data + _power·_power_compensation) − _offset))
// The offset is SUBTRACTED, before the scale and the rotation, in gauss (msg/SensorMag.msg lines
// 6–8, "[Gauss]"). Magnetometer.cpp @3e1c9d7: ParametersUpdate() reads CAL_MAGn_{X,Y,Z}OFF,
// {X,Y,Z}SCALE, {X,Y,Z}ODIAG, ROT, PRIO, COMP; set_scale() fills the diagonal (all three must be
// > 0), set_offdiagonal() sets (0,1)=(1,0) from XODIAG, (0,2)=(2,0) from YODIAG, (1,2)=(2,1) from
// ZODIAG; set_rotation() makes _rotation = Dcm(SENS_BOARD_{X,Y,Z}_OFF) · get_rot_matrix(ROT).
// CAL_MAGn_ROT is honoured for an external magnetometer only; an internal one must hold −1 (PX4
// resets any other value) and follows SENS_BOARD_ROT. The names come from Utilities.cpp
// (GetCalibrationParamsVector3f: "CAL_%s%u_%c%s", e.g. CAL_MAG0_XOFF); slots 0–3
// (MAX_SENSOR_COUNT). PX4 finds a sensor's slot by CAL_MAGn_ID == its device id
// (FindCurrentCalibrationIndex). A quirk of set_offset/set_scale/set_offdiagonal: each takes the
// new vector only when it differs from the one held by more than 0.01
// (Vector3f::longerThan(0.01f)); after boot the held values are zero and identity (Reset()). So an
// offset within 0.01 G of zero, a scale within 0.01 of (1,1,1) or off-diagonals within 0.01 of zero
// are ignored — said in `lost` when it happens. What is written, with s = G per calibration unit:
// OFF = s·b, SCALE = diag(A), ODIAG = (A01, A02, A12), ROT = the alignment's right-angle part E
// when there is an alignment:
//   out = E·A·(raw_G − s·b) = s·E·A·(raw − b). The fine rotation cannot be folded into the
//   symmetric _scale and is lost. Without an alignment ROT is not written: the offset and scale act
//   before the rotation, so they are right whatever rotation is configured.
// File: QGroundControl's ParameterManager (src/FactSystem/ParameterManager.cc,
// readParametersFromStream / writeParametersToStream): lines starting with '#' are skipped, others
// split on '\t' into exactly 5 fields `vehicle-id component-id name value type`; a vehicle id other
// than the connected vehicle's rejects the whole file; the type must be the parameter's
// MAV_PARAM_TYPE (6 INT32 for ID and ROT, 9 REAL32 for the rest) or the row is skipped.
#include <cmath>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "mat3.hpp"
#include "orientation.hpp"
#include "render.hpp"
#include "text.hpp"

namespace magcal::exporting {
namespace {

// Vector3f::longerThan(0.01f) in Magnetometer.cpp's setters (see above).
constexpr double kPx4ChangeThreshold = 0.01;
constexpr int kMavParamTypeInt32 = 6;   // MAV_PARAM_TYPE_INT32
constexpr int kMavParamTypeReal32 = 9;  // MAV_PARAM_TYPE_REAL32

double length(const Vec3& v) { return std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]); }

// One `lost` sentence per CAL_MAG vector PX4 itself will ignore: a non-zero change from its boot
// value (`from`) no longer than kPx4ChangeThreshold.
void add_ignored(std::string_view what, const Vec3& change, std::string_view unit,
                 std::vector<std::string>& lost) {
  const double size = length(change);
  if (size > 0 && size <= kPx4ChangeThreshold)
    lost.push_back("the " + std::string(what) + " (" + number_rounded(size, 1e-5) +
                   std::string(unit) + " from its default) is ignored: PX4 takes a new CAL_MAG " +
                   "vector only when it moves by more than 0.01 from the value held");
}

struct Row {
  std::string name, value;
  int type;  // MAV_PARAM_TYPE
};

std::vector<Row> rows_of(const Prepared& cal, const std::string& prefix,
                         const std::optional<OrientationChoice>& orientation,
                         std::optional<std::int64_t> dev_id) {
  const Mat3& a = cal.soft_iron;
  std::vector<Row> rows{
      {prefix + "XOFF", number(cal.offset[0]), kMavParamTypeReal32},
      {prefix + "YOFF", number(cal.offset[1]), kMavParamTypeReal32},
      {prefix + "ZOFF", number(cal.offset[2]), kMavParamTypeReal32},
      {prefix + "XSCALE", number(a[0][0]), kMavParamTypeReal32},
      {prefix + "YSCALE", number(a[1][1]), kMavParamTypeReal32},
      {prefix + "ZSCALE", number(a[2][2]), kMavParamTypeReal32},
      {prefix + "XODIAG", number(a[0][1]), kMavParamTypeReal32},
      {prefix + "YODIAG", number(a[0][2]), kMavParamTypeReal32},
      {prefix + "ZODIAG", number(a[1][2]), kMavParamTypeReal32},
  };
  if (orientation)
    rows.push_back({prefix + "ROT", std::to_string(orientation->value), kMavParamTypeInt32});
  if (dev_id) rows.push_back({prefix + "ID", std::to_string(*dev_id), kMavParamTypeInt32});
  return rows;
}

void add_notes(const RenderInput& input, const std::string& prefix, bool rotation_written,
               std::vector<std::string>& notes) {
  if (rotation_written)
    notes.push_back(prefix + "ROT is honoured for an external magnetometer only; an internal one " +
                    "follows SENS_BOARD_ROT and PX4 resets its " + prefix + "ROT to -1");
  else
    notes.push_back("no alignment given: " + prefix + "ROT is not written (PX4 applies offset " +
                    "and scale before the rotation, so any configured rotation stays valid)");
  notes.push_back(
      "PX4 applies a changed CAL_MAG vector only when it moves by more than 0.01 from "
      "the value in use: reboot after loading the file");
  if (!input.options.device_id_param)
    notes.push_back(prefix + "ID is not written: PX4 uses a calibration slot only for the sensor " +
                    "whose device id it holds; give device_id_param");
  notes.push_back(prefix + "COMP (power compensation) and " + prefix +
                  "PRIO are left as configured");
}

}  // namespace

Rendered render_px4(const RenderInput& input) {
  const Prepared& cal = input.calibration;
  const Mat3& a = cal.soft_iron;
  const std::string prefix = "CAL_MAG" + std::to_string(input.instance) + "_";
  if (!(a[0][0] > 0 && a[1][1] > 0 && a[2][2] > 0))
    return ExportError{ExportErrorCode::value_out_of_range,
                       "a diagonal soft-iron entry is not > 0, which PX4's set_scale() refuses"};
  std::vector<std::string> lost;
  std::vector<std::string> notes = input.notes;
  std::optional<OrientationChoice> orientation;
  if (cal.alignment) {
    auto choice = choose_orientation(*cal.alignment, OrientationTable::px4, "PX4");
    if (auto* failure = std::get_if<ExportError>(&choice)) return *failure;
    orientation = std::get<OrientationChoice>(choice);
    if (auto sentence = fine_rotation_lost(*orientation, prefix + "ROT", "PX4's scale matrix"))
      lost.push_back(*sentence);
  }
  add_ignored("offset", cal.offset, " G", lost);
  add_ignored("scale", {a[0][0] - 1, a[1][1] - 1, a[2][2] - 1}, "", lost);
  add_ignored("off-diagonal soft iron", {a[0][1], a[0][2], a[1][2]}, "", lost);
  add_notes(input, prefix, orientation.has_value(), notes);

  const int vehicle = input.options.mavlink_system_id;
  std::string body = "# Onboard parameters for Vehicle " + std::to_string(vehicle) + "\n#\n";
  append_comments(body, "# ",
                  header_lines(input.options.header,
                               "PX4 (magnetometer slot " + std::to_string(input.instance) + ")",
                               "out_G = ROT·(SCALE·(raw_G − OFF)), SCALE = [[XSCALE, XODIAG, "
                               "YODIAG], [XODIAG, YSCALE, ZODIAG], [YODIAG, ZODIAG, ZSCALE]]",
                               lost, notes));
  body += "#\n# Vehicle-Id Component-Id Name Value Type\n";
  const std::string ids =
      std::to_string(vehicle) + "\t" + std::to_string(input.options.mavlink_component_id) + "\t";
  for (const Row& row : rows_of(cal, prefix, orientation, input.options.device_id_param))
    body += ids + row.name + "\t" + row.value + "\t" + std::to_string(row.type) + "\n";
  return ExportedFile{std::move(body), "text/plain; charset=utf-8", input.stem + "-px4.params",
                      std::move(lost), std::move(notes)};
}

}  // namespace magcal::exporting
