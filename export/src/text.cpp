// text.cpp — see text.hpp.
#include "text.hpp"

#include <cassert>
#include <charconv>
#include <cmath>
#include <system_error>

namespace magcal::exporting {

std::string number(double value) {
  assert(std::isfinite(value));
  if (value == 0.0) return "0";  // also −0
  char buffer[400];              // fixed notation of DBL_MAX has 309 digits
  const auto result =
      std::to_chars(buffer, buffer + sizeof buffer, value, std::chars_format::fixed);
  assert(result.ec == std::errc{});
  return std::string(buffer, result.ptr);
}

std::string number_rounded(double value, double step) {
  return number(std::round(value / step) * step);
}

std::string c_float(double value) {
  std::string text = number(value);
  if (text.find('.') == std::string::npos) text += ".0";
  return text + "f";
}

std::string comment_safe(std::string_view text) {
  std::string out(text);
  for (char& c : out) {
    const auto byte = static_cast<unsigned char>(c);
    if (byte < 0x20 || byte == 0x7f || c == '\\') c = '?';
  }
  return out;
}

std::string file_stem(std::string_view text) {
  constexpr std::size_t kMaxStem = 64;  // device ids are at most 64 characters already
  std::string out;
  for (char c : text.substr(0, kMaxStem)) {
    const bool keep = (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') ||
                      c == '.' || c == '_' || c == '-';
    out += keep ? c : '_';
  }
  if (out.empty() || out.find_first_not_of('.') == std::string::npos) return "calibration";
  return out;
}

std::vector<std::string> header_lines(const HeaderInfo& header, std::string_view target_title,
                                      std::string_view formula,
                                      const std::vector<std::string>& lost,
                                      const std::vector<std::string>& notes) {
  std::vector<std::string> lines;
  lines.push_back("magcald magnetometer calibration for " + std::string(target_title));
  if (!header.device_id.empty()) lines.push_back("device: " + comment_safe(header.device_id));
  if (header.batch_id) lines.push_back("batch: " + std::to_string(*header.batch_id));
  if (!header.recorded_at.empty()) lines.push_back("recorded: " + comment_safe(header.recorded_at));
  if (!header.magcald_version.empty())
    lines.push_back("magcald version: " + comment_safe(header.magcald_version));
  lines.push_back("formula: " + std::string(formula));
  for (const std::string& sentence : lost) lines.push_back("lost: " + comment_safe(sentence));
  for (const std::string& sentence : notes) lines.push_back("note: " + comment_safe(sentence));
  return lines;
}

void append_comments(std::string& out, std::string_view prefix,
                     const std::vector<std::string>& lines) {
  for (const std::string& line : lines) {
    if (line.empty()) {
      std::string_view bare = prefix;
      while (!bare.empty() && bare.back() == ' ') bare.remove_suffix(1);
      out += bare;
    } else {
      out += prefix;
      out += line;
    }
    out += '\n';
  }
}

}  // namespace magcal::exporting
