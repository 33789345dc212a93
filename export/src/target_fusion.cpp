// target_fusion.cpp — a C/C++ snippet for xioTechnologies/Fusion.
//
// Fusion's own formula: FusionModelMagnetic(uncalibrated, softIronMatrix, hardIronOffset) returns
// FusionMatrixMultiply(softIronMatrix, FusionVectorSubtract(uncalibrated, hardIronOffset)), i.e.
// softIronMatrix·(u − hardIronOffset) (Fusion/FusionModel.h @9bc9229, lines 37–39; the same as
// FusionCalibrationMagnetic in Fusion/FusionCalibration.h @21f3108, lines 37–39). FusionMatrix is
// row-major (FusionMath.h: element xx, xy, xz, yx, …; FusionMatrixMultiply: x = xx·v.x + xy·v.y +
// xz·v.z), and a brace initialiser lists the nine floats row by row, as Fusion's
// Examples/C/Advanced/main.c declares `const FusionMatrix softIronMatrix = {1.0f, 0.0f, …}`.
// Older releases (types FusionVector3 / FusionRotationMatrix) computed softIronMatrix·u −
// hardIronBias instead; these values are for the current formula.
// Fusion takes the magnetometer in any unit, so the calibration's own unit is kept.
// What is written: softIronMatrix = R·A (A without an alignment), hardIronOffset = b:
//   out = R·A·(raw − b), exactly magcald's (aligned) calibrated field.
#include <string>

#include "render.hpp"
#include "text.hpp"

namespace magcal::exporting {

Rendered render_fusion(const RenderInput& input) {
  const Prepared& cal = input.calibration;
  const Mat3 m = aligned_matrix(cal);
  std::vector<std::string> lost;
  std::vector<std::string> notes = input.notes;
  notes.push_back(
      "for Fusion releases with FusionModelMagnetic / FusionCalibrationMagnetic "
      "computing softIronMatrix·(u − hardIronOffset); older releases computed "
      "softIronMatrix·u − hardIronBias");
  notes.push_back("the compiler rounds each literal to float (about 6e-8 relative)");
  if (cal.alignment)
    notes.push_back(
        "softIronMatrix includes the alignment: the output is in the accelerometer frame");

  std::string body;
  append_comments(body, "// ",
                  header_lines(input.options.header, "Fusion (xioTechnologies/Fusion)",
                               "magnetometer = FusionModelMagnetic(magnetometer, softIronMatrix, "
                               "hardIronOffset) = softIronMatrix·(magnetometer − hardIronOffset), "
                               "unit " +
                                   cal.unit,
                               lost, notes));
  body += "const FusionMatrix softIronMatrix = {";
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) {
      if (r + c > 0) body += ", ";
      body += c_float(m[r][c]);
    }
  body += "};\n";
  body += "const FusionVector hardIronOffset = {" + c_float(cal.offset[0]) + ", " +
          c_float(cal.offset[1]) + ", " + c_float(cal.offset[2]) + "};\n";
  return ExportedFile{std::move(body), "text/x-c; charset=utf-8", input.stem + "-fusion.h",
                      std::move(lost), std::move(notes)};
}

}  // namespace magcal::exporting
