// target_matlab.cpp — a MATLAB .m script assigning magcal's outputs A, b and expmfs.
//
// MATLAB's own convention (Navigation / Sensor Fusion Toolbox, magcal reference page):
// "[A,b,expmfs] = magcal(D) … To produce the calibrated magnetometer data C, use equation
// C = (D-b)*A. The calibrated data C lies on a sphere of radius expmfs." D holds one sample per
// ROW, b is a 1×3 row vector and A multiplies from the right. magcald's column form
// c = R·A·(raw − b) is, per row, cᵀ = (rawᵀ − bᵀ)·(R·A)ᵀ, so A_matlab = (R·A)ᵀ (= A for a symmetric
// A without an alignment), b_matlab = bᵀ, expmfs = F — in the calibration's own unit.
// The file name starts with a letter and holds only letters, digits and '_', so the script can be
// run by its name.
#include <string>

#include "mat3.hpp"
#include "render.hpp"
#include "text.hpp"

namespace magcal::exporting {

Rendered render_matlab(const RenderInput& input) {
  const Prepared& cal = input.calibration;
  const Mat3 a = transpose(aligned_matrix(cal));
  std::vector<std::string> lost;
  std::vector<std::string> notes = input.notes;
  if (cal.alignment) notes.push_back("A includes the alignment: C is in the accelerometer frame");

  std::string body;
  append_comments(
      body, "% ",
      header_lines(input.options.header, "MATLAB (magcal convention)",
                   "C = (D - b) * A, one sample per row of D; |C| = expmfs, unit " + cal.unit, lost,
                   notes));
  body += "A = [";
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) {
      if (c > 0) body += ' ';
      body += number(a[r][c]);
    }
    body += r < 2 ? "; " : "];\n";
  }
  body += "b = [" + number(cal.offset[0]) + " " + number(cal.offset[1]) + " " +
          number(cal.offset[2]) + "];\n";
  body += "expmfs = " + number(cal.field) + ";\n";
  std::string name = "magcald_" + input.stem;
  for (char& c : name)
    if (c == '-' || c == '.') c = '_';
  return ExportedFile{std::move(body), "text/x-matlab; charset=utf-8", name + ".m", std::move(lost),
                      std::move(notes)};
}

}  // namespace magcal::exporting
