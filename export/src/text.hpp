// text.hpp — number and comment formatting shared by every exporter.
//
// Numbers are written in fixed notation with the fewest digits that read back as the same double
// (std::to_chars, shortest round trip): the file is exact to the last bit of magcald's double, and
// no target parser meets an exponent (Mission Planner, QGroundControl, CLIs and C compilers all
// read plain decimals). Free text (device ids, times, versions) goes only into comments, with
// control characters and backslashes replaced: a newline would end the comment, and a backslash at
// the end of a C `//` comment would splice the next line into it.
#pragma once

#include <string>
#include <string_view>
#include <vector>

#include "magcal/export.hpp"

namespace magcal::exporting {

// Shortest round-trip fixed-notation decimal ("-0" written as "0"). Requires a finite value.
std::string number(double value);
// number() of `value` rounded to a multiple of `step` (for sentences: "2.2°", "0.467 counts").
std::string number_rounded(double value, double step);
// A C/C++ float literal of `value`: number(value) with a decimal point ensured, then "f".
std::string c_float(double value);
// `text` with every control character, DEL and backslash replaced by '?'.
std::string comment_safe(std::string_view text);
// A file-name stem: `text` with every character outside [A-Za-z0-9._-] replaced by '_', cut to 64
// characters; "calibration" when empty.
std::string file_stem(std::string_view text);

// The comment header every format starts with (where it has comments): what the file is, the
// device, batch, recording time and magcald version, the target's formula, and the lost/notes
// sentences. Each returned line still needs the format's comment prefix.
std::vector<std::string> header_lines(const HeaderInfo& header, std::string_view target_title,
                                      std::string_view formula,
                                      const std::vector<std::string>& lost,
                                      const std::vector<std::string>& notes);
// Appends `lines` to `out`, each as prefix + line + '\n' (prefix alone, trimmed, for empty lines).
void append_comments(std::string& out, std::string_view prefix,
                     const std::vector<std::string>& lines);

}  // namespace magcal::exporting
