// target_inav.cpp — INAV CLI commands: `set magzero_x = …` … `set maggain_z = …`.
//
// INAV's own formula, src/main/sensors/compass.c @005b1ee (compassUpdate()): the driver's counts
// are copied to the int32 mag.magADC, then, outside calibration,
//   magADC[axis] = (magADC[axis] − magZero.raw[axis]) · 1024 / magGain[axis]
// in integer arithmetic, and only then rotated by the alignment (align_mag or the external
// align_mag_roll/pitch/yaw). The offset and gain act in the sensor's own axes, before alignment.
// INAV's calibration sets magGain[axis] = |largest deviation − magZero| on that axis — the extent
// of the field ellipsoid along the axis — so each axis reads ±1024 at its extreme. Settings
// magzero_x/ y/z and maggain_x/y/z (int16; 1024 = no scaling). What is written, with s = counts per
// calibration unit, b_t = s·b, F_t = s·F:
//   magzero = round(b_t), maggain_i = round(F_t·sqrt((A⁻²)_ii)), the ellipsoid's extent along axis
//   i (for a diagonal A that is F_t/A_ii, and then INAV's output is exactly 1024·A·(raw − b)/F: the
//   calibrated field normalised so that |field| = 1024). Kept: offset and per-axis gains, to the
//   nearest count. Lost: the off-diagonal soft iron, the rounding, and any alignment.
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <string>

#include "mat3.hpp"
#include "render.hpp"
#include "text.hpp"

namespace magcal::exporting {
namespace {

constexpr double kInavUnityGain = 1024.0;  // magGain of an uncalibrated INAV compass

// Inverse of a symmetric positive definite 3×3 (adjugate over determinant).
Mat3 inverse(const Mat3& m) {
  const double det = determinant(m);
  Mat3 inv{};
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) {
      const int r1 = (c + 1) % 3, r2 = (c + 2) % 3, c1 = (r + 1) % 3, c2 = (r + 2) % 3;
      inv[r][c] = (m[r1][c1] * m[r2][c2] - m[r1][c2] * m[r2][c1]) / det;
    }
  return inv;
}

bool has_offdiagonal(const Mat3& a) { return a[0][1] != 0 || a[0][2] != 0 || a[1][2] != 0; }

}  // namespace

Rendered render_inav(const RenderInput& input) {
  const Prepared& cal = input.calibration;
  std::vector<std::string> lost;
  std::vector<std::string> notes = input.notes;
  const Mat3 a_inv = inverse(cal.soft_iron);
  std::array<long, 3> zero{}, gain{};
  double worst_zero = 0.0, worst_gain = 0.0;
  for (int i = 0; i < 3; ++i) {
    const auto z = rounded_within(cal.offset[i], std::numeric_limits<std::int16_t>::min(),
                                  std::numeric_limits<std::int16_t>::max());
    const double extent =
        cal.field * std::sqrt(a_inv[i][0] * a_inv[i][0] + a_inv[i][1] * a_inv[i][1] +
                              a_inv[i][2] * a_inv[i][2]);
    const auto g = rounded_within(extent, 1, std::numeric_limits<std::int16_t>::max());
    if (!z || !g)
      return ExportError{ExportErrorCode::value_out_of_range,
                         "offset " + number(cal.offset[i]) + " or gain " + number(extent) +
                             " counts does not fit INAV's int16 magzero/maggain (gain ≥ 1)"};
    zero[i] = *z;
    gain[i] = *g;
    worst_zero = std::max(worst_zero, std::abs(cal.offset[i] - static_cast<double>(*z)));
    worst_gain = std::max(worst_gain, std::abs(extent - static_cast<double>(*g)) / extent);
  }
  if (has_offdiagonal(cal.soft_iron))
    lost.push_back("the off-diagonal soft iron is not applied (" + soft_iron_size(cal.soft_iron) +
                   "): INAV scales each axis on its own; maggain is the field's extent per axis");
  if (worst_zero > 0)
    lost.push_back("magzero is rounded to whole counts (up to " +
                   number_rounded(worst_zero, 0.001) + " counts per axis)");
  if (worst_gain > 0)
    lost.push_back("maggain is rounded to whole counts (up to " +
                   number_rounded(worst_gain * 100, 1e-4) + " % per axis)");
  if (cal.alignment) lost.push_back("the alignment is not exported: set align_mag yourself");
  notes.push_back(
      "INAV subtracts magzero and scales by 1024/maggain before its alignment: the "
      "samples magcald fitted must be the sensor's own counts");
  notes.push_back("INAV's output is normalised: the field reads about " + number(kInavUnityGain) +
                  " counts long, not " + number_rounded(cal.field, 1));

  std::string body;
  append_comments(body, "# ",
                  header_lines(input.options.header, "INAV (CLI)",
                               "magADC = (raw − magzero)·1024/maggain per axis, then align, unit "
                               "counts",
                               lost, notes));
  const char axes[] = {'x', 'y', 'z'};
  for (int i = 0; i < 3; ++i)
    body += std::string("set magzero_") + axes[i] + " = " + std::to_string(zero[i]) + "\n";
  for (int i = 0; i < 3; ++i)
    body += std::string("set maggain_") + axes[i] + " = " + std::to_string(gain[i]) + "\n";
  body += "save\n";
  return ExportedFile{std::move(body), "text/plain; charset=utf-8", input.stem + "-inav.txt",
                      std::move(lost), std::move(notes)};
}

}  // namespace magcal::exporting
