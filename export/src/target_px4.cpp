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
#include <string>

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

std::string rounded(double value, double step) { return number(std::round(value / step) * step); }

}  // namespace

Rendered render_px4(const RenderInput& input) {
  const Prepared& cal = input.calibration;
  const std::string prefix = "CAL_MAG" + std::to_string(input.instance) + "_";
  std::vector<std::string> lost;
  std::vector<std::string> notes = input.notes;

  std::optional<OrientationChoice> orientation;
  if (cal.alignment) {
    auto choice = choose_orientation(*cal.alignment, OrientationTable::px4, "PX4");
    if (auto* failure = std::get_if<ExportError>(&choice)) return *failure;
    orientation = std::get<OrientationChoice>(choice);
    if (orientation->fine_deg >= kNegligibleRotationDeg)
      lost.push_back("the alignment's fine rotation of " + rounded(orientation->fine_deg, 0.001) +
                     "° is not applied: " + prefix + "ROT takes the right-angle part (" +
                     orientation->name +
                     ") and PX4's scale matrix is symmetric, so it cannot hold "
                     "a rotation; headings are off by up to that angle");
    notes.push_back(prefix +
                    "ROT is honoured for an external magnetometer only; an internal one "
                    "follows SENS_BOARD_ROT and PX4 resets its " +
                    prefix + "ROT to -1");
  } else {
    notes.push_back("no alignment given: " + prefix +
                    "ROT is not written (PX4 applies offset and "
                    "scale before the rotation, so any configured rotation stays valid)");
  }

  const Mat3& a = cal.soft_iron;
  const Vec3 scale{a[0][0], a[1][1], a[2][2]};
  const Vec3 offdiagonal{a[0][1], a[0][2], a[1][2]};
  if (length(cal.offset) <= kPx4ChangeThreshold && length(cal.offset) > 0)
    lost.push_back("the offset (" + rounded(length(cal.offset), 1e-5) +
                   " G long) is ignored: PX4 "
                   "takes a new CAL_MAG offset only when it moves by more than 0.01 G from zero");
  const Vec3 scale_change{scale[0] - 1, scale[1] - 1, scale[2] - 1};
  if (length(scale_change) <= kPx4ChangeThreshold && length(scale_change) > 0)
    lost.push_back(
        "the scale (" + rounded(length(scale_change), 1e-5) +
        " from (1,1,1)) is ignored: "
        "PX4 takes a new CAL_MAG scale only when it moves by more than 0.01 from identity");
  if (length(offdiagonal) <= kPx4ChangeThreshold && length(offdiagonal) > 0)
    lost.push_back(
        "the off-diagonal soft iron (" + rounded(length(offdiagonal), 1e-5) +
        " long) is "
        "ignored: PX4 takes new ODIAG values only when they move by more than 0.01 from 0");
  if (!(scale[0] > 0 && scale[1] > 0 && scale[2] > 0))
    return ExportError{ExportErrorCode::value_out_of_range,
                       "a diagonal soft-iron entry is not > 0, which PX4's set_scale() refuses"};
  notes.push_back(
      "PX4 applies a changed CAL_MAG vector only when it moves by more than 0.01 from "
      "the value in use: reboot after loading the file");
  if (!input.options.device_id_param)
    notes.push_back(prefix +
                    "ID is not written: PX4 uses a calibration slot only for the sensor "
                    "whose device id it holds; give device_id_param");
  notes.push_back(prefix + "COMP (power compensation) and " + prefix +
                  "PRIO are left as configured");

  struct Row {
    std::string name, value;
    int type;
  };
  std::vector<Row> rows{
      {prefix + "XOFF", number(cal.offset[0]), kMavParamTypeReal32},
      {prefix + "YOFF", number(cal.offset[1]), kMavParamTypeReal32},
      {prefix + "ZOFF", number(cal.offset[2]), kMavParamTypeReal32},
      {prefix + "XSCALE", number(scale[0]), kMavParamTypeReal32},
      {prefix + "YSCALE", number(scale[1]), kMavParamTypeReal32},
      {prefix + "ZSCALE", number(scale[2]), kMavParamTypeReal32},
      {prefix + "XODIAG", number(offdiagonal[0]), kMavParamTypeReal32},
      {prefix + "YODIAG", number(offdiagonal[1]), kMavParamTypeReal32},
      {prefix + "ZODIAG", number(offdiagonal[2]), kMavParamTypeReal32},
  };
  if (orientation)
    rows.push_back({prefix + "ROT", std::to_string(orientation->value), kMavParamTypeInt32});
  if (input.options.device_id_param)
    rows.push_back(
        {prefix + "ID", std::to_string(*input.options.device_id_param), kMavParamTypeInt32});

  std::string body;
  body +=
      "# Onboard parameters for Vehicle " + std::to_string(input.options.mavlink_system_id) + "\n";
  body += "#\n";
  append_comments(body, "# ",
                  header_lines(input.options.header,
                               "PX4 (magnetometer slot " + std::to_string(input.instance) + ")",
                               "out_G = ROT·(SCALE·(raw_G − OFF)), SCALE = [[XSCALE, XODIAG, "
                               "YODIAG], [XODIAG, YSCALE, ZODIAG], [YODIAG, ZODIAG, ZSCALE]]",
                               lost, notes));
  body += "#\n# Vehicle-Id Component-Id Name Value Type\n";
  const std::string ids = std::to_string(input.options.mavlink_system_id) + "\t" +
                          std::to_string(input.options.mavlink_component_id) + "\t";
  for (const Row& row : rows)
    body += ids + row.name + "\t" + row.value + "\t" + std::to_string(row.type) + "\n";
  return ExportedFile{std::move(body), "text/plain; charset=utf-8", input.stem + "-px4.params",
                      std::move(lost), std::move(notes)};
}

}  // namespace magcal::exporting
