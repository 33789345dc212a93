// target_slimevr.cpp — the magnetometer fields of SlimeVR-Tracker-ESP's MPU-9250 calibration.
//
// SlimeVR's own formula, src/sensors/mpu9250sensor.cpp @00461f6 (getMPUScaled): the AK8963 counts
// from imu.getMotion9() are remapped "in accordance with the datasheet" to
// Mxyz = (my, mx, −mz), then temp = Mxyz − M_B and Mxyz = M_Ainv·temp (rows M_Ainv[i][0..2]).
// Later versions do the same in parseMagData() (@da6bd74). M_B[3] and M_Ainv[3][3] are floats of
// SlimeVR::Configuration::MPU9250CalibrationConfig (src/configuration/CalibrationConfig.h), which
// the firmware's own calibration writes to flash; there is no text import, so the export is the
// two C++ arrays to put there.
// Units: raw counts. Frames: with P the remap (my, mx, −mz) = P·(mx, my, mz), and the samples
// magcald fitted being the AK8963's own (mx, my, mz):
//   M_B = P·(s·b),  M_Ainv = R·A·Pᵀ  →  out = R·A·Pᵀ·(P·raw − P·s·b) = s·R·A·(raw − b).
// Without an alignment R = P: SlimeVR's remap stands for the alignment, and the output is magcald's
// calibrated field in SlimeVR's axes. Both are exact (M_Ainv is a full matrix).
#include <string>

#include "mat3.hpp"
#include "render.hpp"
#include "text.hpp"

namespace magcal::exporting {
namespace {

// Mxyz[0] = my, Mxyz[1] = mx, Mxyz[2] = −mz.
constexpr Mat3 kSlimeRemap{{{0, 1, 0}, {1, 0, 0}, {0, 0, -1}}};

}  // namespace

Rendered render_slimevr(const RenderInput& input) {
  const Prepared& cal = input.calibration;
  const Mat3 rotation = cal.alignment ? *cal.alignment : kSlimeRemap;
  const Mat3 ainv = multiply(multiply(rotation, cal.soft_iron), transpose(kSlimeRemap));
  const Vec3 b = multiply(kSlimeRemap, cal.offset);
  std::vector<std::string> lost;
  std::vector<std::string> notes = input.notes;
  notes.push_back(
      "SlimeVR has no calibration import: put M_B and M_Ainv into the "
      "MPU9250CalibrationConfig the firmware loads (its own calibration writes them)");
  notes.push_back(
      "the samples magcald fitted must be the AK8963 counts as imu.getMagnetometer() "
      "returns them (mx, my, mz); SlimeVR remaps them to (my, mx, -mz) first");
  if (!cal.alignment)
    notes.push_back(
        "no alignment given: SlimeVR's remap stands for it, so the output is magcald's "
        "calibrated field in SlimeVR's axes");
  notes.push_back("the accelerometer and gyroscope fields (A_B, A_Ainv, G_off) are not touched");

  std::string body;
  append_comments(
      body, "// ",
      header_lines(input.options.header, "SlimeVR-Tracker-ESP (MPU-9250)",
                   "Mxyz = (my, mx, -mz); Mxyz = M_Ainv·(Mxyz − M_B), unit counts", lost, notes));
  body += "const float M_B[3] = {" + c_float(b[0]) + ", " + c_float(b[1]) + ", " + c_float(b[2]) +
          "};\n";
  body += "const float M_Ainv[3][3] = {";
  for (int r = 0; r < 3; ++r) {
    body += r == 0 ? "{" : ", {";
    for (int c = 0; c < 3; ++c) {
      if (c > 0) body += ", ";
      body += c_float(ainv[r][c]);
    }
    body += "}";
  }
  body += "};\n";
  return ExportedFile{std::move(body), "text/x-c; charset=utf-8", input.stem + "-slimevr.h",
                      std::move(lost), std::move(notes)};
}

}  // namespace magcal::exporting
