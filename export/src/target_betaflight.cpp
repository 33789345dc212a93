// target_betaflight.cpp — Betaflight CLI commands: `set mag_calibration = x,y,z`.
//
// Betaflight's own formula, src/main/sensors/compass.c @58ae3fd (compassUpdate()): the driver's
// int16 counts are copied to mag.magADC, rotated by the sensor alignment (alignSensorViaRotation /
// alignSensorViaMatrix for mag_align), and then magZero is subtracted:
//   magADC = align(raw) − magZero.
// magZero is the CLI setting "mag_calibration" (cli/settings.c: VAR_INT16 | MODE_ARRAY, three
// values, offsetof(compassConfig_t, magZero.raw)). Offsets only, integer counts, in the aligned
// frame: the samples magcald fitted must be Betaflight's aligned counts.
// What is written: mag_calibration = round(s·b). Kept: the offset, to the nearest count. Lost:
// the soft iron (Betaflight has no scale or matrix), the sub-count part of the offset, and any
// alignment (mag_align stays as configured).
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <string>

#include "render.hpp"
#include "text.hpp"

namespace magcal::exporting {

Rendered render_betaflight(const RenderInput& input) {
  const Prepared& cal = input.calibration;
  std::vector<std::string> lost;
  std::vector<std::string> notes = input.notes;
  std::array<long, 3> zero{};
  double worst_rounding = 0.0;
  for (int i = 0; i < 3; ++i) {
    const auto value = rounded_within(cal.offset[i], std::numeric_limits<std::int16_t>::min(),
                                      std::numeric_limits<std::int16_t>::max());
    if (!value)
      return ExportError{ExportErrorCode::value_out_of_range,
                         "the offset " + number(cal.offset[i]) +
                             " counts does not fit Betaflight's int16 mag_calibration"};
    zero[i] = *value;
    worst_rounding =
        std::max(worst_rounding, std::abs(cal.offset[i] - static_cast<double>(*value)));
  }
  if (!is_identity(cal.soft_iron))
    lost.push_back("the soft iron is not applied (" + soft_iron_size(cal.soft_iron) +
                   "): Betaflight subtracts offsets only");
  if (worst_rounding > 0)
    lost.push_back("the offset is rounded to whole counts (up to " +
                   number_rounded(worst_rounding, 0.001) + " counts per axis)");
  if (cal.alignment) lost.push_back("the alignment is not exported: set mag_align yourself");
  notes.push_back(
      "Betaflight subtracts mag_calibration after its mag_align rotation: the samples "
      "magcald fitted must be Betaflight's aligned counts");

  std::string body;
  append_comments(body, "# ",
                  header_lines(input.options.header, "Betaflight (CLI)",
                               "magADC = align(raw) − mag_calibration, unit counts", lost, notes));
  body += "set mag_calibration = " + std::to_string(zero[0]) + "," + std::to_string(zero[1]) + "," +
          std::to_string(zero[2]) + "\nsave\n";
  return ExportedFile{std::move(body), "text/plain; charset=utf-8", input.stem + "-betaflight.txt",
                      std::move(lost), std::move(notes)};
}

}  // namespace magcal::exporting
