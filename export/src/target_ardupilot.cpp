// target_ardupilot.cpp — an ArduPilot parameter file (Mission Planner .parm: `NAME,VALUE` lines).
//
// ArduPilot's own formula, libraries/AP_Compass/AP_Compass_Backend.cpp @b9a5c47:
//   accumulate_sample() (lines 147–157) calls rotate_field(), then correct_field();
//   rotate_field() (lines 17–69) applies the driver's and board's rotations, then for an external
//     compass the user's COMPASS_ORIENT (lines 56–68), for an internal one AHRS_ORIENTATION (54);
//   correct_field() (lines 86–114): mag += offsets (COMPASS_OFS, line 99); mag *= scale_factor when
//     have_scale_factor() (COMPASS_SCALE inside its sanity range, lines 103–105); mag = M·mag with
//     M = [[DIA_X, ODI_X, ODI_Y], [ODI_X, DIA_Y, ODI_Z], [ODI_Y, ODI_Z, DIA_Z]] (lines 108–114).
//   So out = M·(SCALE·(E·raw + OFS)): the offset is ADDED, after the orientation E, in milligauss
//   (COMPASS_OFS_* "@Units: mGauss", AP_Compass.cpp var_info).
// What is written, with s = mG per calibration unit and E the alignment's right-angle part (the
// identity without an alignment):
//   COMPASS_ORIENT = E, COMPASS_OFS = −E·(s·b), COMPASS_SCALE = 1 (inside the sanity range
//   [1/1.5, 1.5] of CompassCalibrator.h; ×1 either way), DIA/ODI from M = E·A·Eᵀ (symmetric as A
//   is): out = E·A·Eᵀ·(E·raw_mG − E·s·b) = E·A·(raw_mG − s·b) = s·E·A·(raw − b). A fine rotation
//   left over (alignment = fine·E) cannot be folded into M: M·E would have to equal fine·E·A, which
//   is not symmetric. It is lost and said so.
// Names (AP_Compass.cpp var_info @0040d87): compass 1 is COMPASS_OFS_X … COMPASS_DEV_ID; compasses
// 2 and 3 put their digit after the group: COMPASS_OFS2_X, COMPASS_DIA2_X, COMPASS_ODI2_X,
// COMPASS_SCALE2, COMPASS_ORIENT2, COMPASS_DEV_ID2 (…3 likewise).
// File: Mission Planner's ParamFile.loadParamFile (ExtLibs/Utilities/ParamFile.cs @2f6c1d7, lines
// 17–39) skips lines starting with '#', splits on ' ', ',' and '\t', keeps lines of exactly two
// items and reads the value with double.Parse (invariant culture); MAVProxy reads the same lines.
#include <cmath>
#include <cstdint>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "mat3.hpp"
#include "orientation.hpp"
#include "render.hpp"
#include "text.hpp"

namespace magcal::exporting {
namespace {

// AP_COMPASS_OFFSETS_MAX_DEFAULT (AP_Compass.cpp): the default COMPASS_OFFS_MAX, above which
// ArduPilot's arming check refuses the offsets.
constexpr double kOffsetsMaxDefaultMilligauss = 1800.0;

// "COMPASS_OFS_X" for compass 1, "COMPASS_OFS2_X" for compass 2: the digit follows the group name.
std::string param(std::string_view group, int instance, std::string_view axis = "") {
  std::string name = "COMPASS_";
  name += group;
  if (instance > 1) name += std::to_string(instance);
  if (!axis.empty()) {
    name += '_';  // appended piecewise: GCC 12 misreports "_" + std::string as overlapping memcpy
    name += axis;
  }
  return name;
}

// The parameter lines, in file order: OFS = −E·b, DIA/ODI from M = E·A·Eᵀ, SCALE = 1, ORIENT = E.
std::vector<std::pair<std::string, std::string>> parameters(const Prepared& cal, int n,
                                                            const OrientationChoice& orientation,
                                                            std::optional<std::int64_t> dev_id) {
  const Mat3& e = orientation.right_angle;
  const Vec3 ofs = scaled(multiply(e, cal.offset), -1.0);
  const Mat3 m = multiply(multiply(e, cal.soft_iron), transpose(e));
  std::vector<std::pair<std::string, std::string>> values{
      {param("OFS", n, "X"), number(ofs[0])},
      {param("OFS", n, "Y"), number(ofs[1])},
      {param("OFS", n, "Z"), number(ofs[2])},
      {param("DIA", n, "X"), number(m[0][0])},
      {param("DIA", n, "Y"), number(m[1][1])},
      {param("DIA", n, "Z"), number(m[2][2])},
      {param("ODI", n, "X"), number(m[0][1])},
      {param("ODI", n, "Y"), number(m[0][2])},
      {param("ODI", n, "Z"), number(m[1][2])},
      {param("SCALE", n), "1"},
      {param("ORIENT", n), std::to_string(orientation.value)},
  };
  if (dev_id) values.emplace_back(param("DEV_ID", n), std::to_string(*dev_id));
  return values;
}

// What the user must know besides what is lost: where ORIENT acts, DEV_ID, OFFS_MAX, COMPASS_MOT.
void add_notes(const Prepared& cal, const RenderInput& input, std::vector<std::string>& notes) {
  const int n = input.instance;
  if (!cal.alignment)
    notes.push_back("no alignment given: " + param("ORIENT", n) +
                    " is set to 0 (None) because ArduPilot adds the offsets after rotating; the "
                    "samples magcald fitted must be the compass readings before that rotation");
  notes.push_back(param("ORIENT", n) +
                  " applies to an external compass only (rotate_field); an internal compass "
                  "follows AHRS_ORIENTATION, which turns the whole board");
  const double ofs_length =
      std::sqrt(cal.offset[0] * cal.offset[0] + cal.offset[1] * cal.offset[1] +
                cal.offset[2] * cal.offset[2]);  // E keeps the length
  if (ofs_length > kOffsetsMaxDefaultMilligauss)
    notes.push_back("the offset is " + number_rounded(ofs_length, 1) +
                    " mG long: above the default COMPASS_OFFS_MAX (1800 mG) ArduPilot refuses to "
                    "arm");
  if (!input.options.device_id_param)
    notes.push_back(param("DEV_ID", n) + " is not written: the values apply to whichever compass " +
                    "holds slot " + std::to_string(n) + "; give device_id_param to pin them");
  notes.push_back("COMPASS_MOT_* (motor interference) is left as configured");
}

}  // namespace

Rendered render_ardupilot(const RenderInput& input) {
  const Prepared& cal = input.calibration;
  const int n = input.instance;
  std::vector<std::string> lost;
  std::vector<std::string> notes = input.notes;
  OrientationChoice orientation{0, "ROTATION_NONE", identity3(), 0.0};
  if (cal.alignment) {
    auto choice = choose_orientation(*cal.alignment, OrientationTable::ardupilot, "ArduPilot");
    if (auto* failure = std::get_if<ExportError>(&choice)) return *failure;
    orientation = std::get<OrientationChoice>(choice);
    if (auto sentence = fine_rotation_lost(orientation, param("ORIENT", n),
                                           "ArduPilot's soft-iron matrix (DIA/ODI)"))
      lost.push_back(*sentence);
  }
  add_notes(cal, input, notes);

  std::string body;
  append_comments(
      body, "# ",
      header_lines(input.options.header, "ArduPilot (compass " + std::to_string(n) + ")",
                   "out_mG = M·(SCALE·(ORIENT·raw_mG + OFS)), M = [[DIA_X, ODI_X, "
                   "ODI_Y], [ODI_X, DIA_Y, ODI_Z], [ODI_Y, ODI_Z, DIA_Z]]",
                   lost, notes));
  for (const auto& [name, value] : parameters(cal, n, orientation, input.options.device_id_param))
    body += name + "," + value + "\n";
  return ExportedFile{std::move(body), "text/plain; charset=utf-8", input.stem + "-ardupilot.parm",
                      std::move(lost), std::move(notes)};
}

}  // namespace magcal::exporting
