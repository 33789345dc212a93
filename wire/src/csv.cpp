// csv.cpp — the CSV row grammar (see magcal/wire/csv.hpp for the rules).
//
// The hot path — a row of plain numbers — is one pass of std::from_chars over the line
// (read_plain_row); every other line goes through the general path that splits the fields first
// and decides header, row or error. Nothing allocates unless a line is refused.
#include "magcal/wire/csv.hpp"

#include <cassert>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdlib>
#include <limits>

namespace magcal::wire {
namespace {

constexpr std::string_view kMagnetometerNames[] = {"x", "y", "z"};
constexpr std::string_view kImuNames[] = {"mx", "my", "mz", "ax", "ay", "az"};

bool same_name(std::string_view field, std::string_view name) {
  if (field.size() != name.size()) return false;
  for (std::size_t i = 0; i < name.size(); ++i)
    if (std::tolower(static_cast<unsigned char>(field[i])) != name[i]) return false;
  return true;
}

bool is_blank_char(char c) { return c == ' ' || c == '\t' || c == '\r'; }

std::string_view trim(std::string_view s) {
  while (!s.empty() && is_blank_char(s.front())) s.remove_prefix(1);
  while (!s.empty() && is_blank_char(s.back())) s.remove_suffix(1);
  return s;
}

// Splits a trimmed, non-blank line into at most `max` fields; returns how many there were (which
// may exceed `max`: counting goes on so the message can say how many were found). With ',' or ';'
// in the line those separate (fields trimmed); otherwise runs of blanks do. An empty field
// (",,", a trailing ',') counts as a field and is refused by the number rule.
std::size_t split(std::string_view line, std::string_view* fields, std::size_t max) {
  const bool explicit_separators = line.find_first_of(",;") != std::string_view::npos;
  std::size_t n = 0;
  std::size_t pos = 0;
  for (;;) {
    std::size_t end =
        explicit_separators ? line.find_first_of(",;", pos) : line.find_first_of(" \t", pos);
    if (end == std::string_view::npos) end = line.size();
    if (n < max)
      fields[n] =
          explicit_separators ? trim(line.substr(pos, end - pos)) : line.substr(pos, end - pos);
    ++n;
    if (end == line.size()) return n;
    pos = end + 1;
    if (!explicit_separators)
      while (pos < line.size() && (line[pos] == ' ' || line[pos] == '\t')) ++pos;
  }
}

enum class Number { finite, non_finite, not_a_number };

// One field as a number (see the header for what counts).
Number parse_number(std::string_view text, double* out) {
  if (text.size() > 1 && text[0] == '+' && text[1] != '-' && text[1] != '+') text.remove_prefix(1);
  const char* first = text.data();
  const char* last = first + text.size();
  const auto [ptr, ec] = std::from_chars(first, last, *out);
  if (ptr != last || text.empty()) return Number::not_a_number;
  if (ec == std::errc::result_out_of_range) {
    // from_chars leaves *out untouched on overflow and underflow; strtod (C locale: nothing here
    // calls setlocale) tells them apart: ±HUGE_VAL is an overflow, anything else an underflow.
    const std::string copy(text);
    *out = std::strtod(copy.c_str(), nullptr);
    if (std::fabs(*out) == HUGE_VAL) return Number::non_finite;
    return Number::finite;
  }
  if (ec != std::errc()) return Number::not_a_number;
  return std::isfinite(*out) ? Number::finite : Number::non_finite;
}

// The common line — `columns` finite numbers and the separators between them — read in one pass
// without splitting first. Returns false whenever the line is anything else (or merely unusual:
// an overflow, a '+' sign, "nan"), leaving the decision to the general path, so it only ever
// accepts lines that path would read as the same row. Takes a trimmed, non-blank line.
bool read_plain_row(std::string_view line, std::span<double> out) {
  const char* p = line.data();
  const char* const end = p + line.size();
  enum class Separators { unknown, explicit_, blanks } mode = Separators::unknown;
  const std::size_t columns = out.size();
  for (std::size_t k = 0; k < columns; ++k) {
    const auto [next, ec] = std::from_chars(p, end, out[k]);
    if (ec != std::errc() || next == p || !std::isfinite(out[k])) return false;
    p = next;
    const char* after = p;
    while (p != end && (*p == ' ' || *p == '\t')) ++p;
    if (k + 1 == columns) return p == end;
    if (p == end) return false;  // too few fields
    if (*p == ',' || *p == ';') {
      if (mode == Separators::blanks) return false;  // the line has both kinds
      mode = Separators::explicit_;
      ++p;
      while (p != end && (*p == ' ' || *p == '\t')) ++p;
    } else {
      // Blanks alone separate only in a line without ',' or ';' (checked as the line goes on).
      if (p == after || mode == Separators::explicit_) return false;
      mode = Separators::blanks;
    }
  }
  return false;
}

bool begins_like_a_number(std::string_view field) {
  if (field.empty()) return false;
  const char c = field.front();
  return (c >= '0' && c <= '9') || c == '.' || c == '+' || c == '-';
}

}  // namespace

CsvColumns magnetometer_columns() { return CsvColumns{kMagnetometerNames}; }
CsvColumns imu_columns() { return CsvColumns{kImuNames}; }

CsvRowReader CsvRowReader::any_layout(bool plain_row_shortcut) {
  CsvRowReader reader(magnetometer_columns(), plain_row_shortcut);
  reader.choose_layout_ = true;
  return reader;
}

CsvRowReader::Line CsvRowReader::choose_layout(std::string_view line) {
  choose_layout_ = false;
  const CsvColumns imu = imu_columns();
  std::string_view fields[kMaxColumns];
  if (split(line, fields, kMaxColumns) != imu.count()) return Line::blank;
  bool is_header = true;
  for (std::size_t k = 0; k < imu.count(); ++k)
    is_header = is_header && same_name(fields[k], imu.names[k]);
  if (!is_header)
    return fail(ParseErrorCode::malformed,
                "6 columns need the header mx,my,mz,ax,ay,az (magnetometer, then accelerometer) "
                "on the first line; a magnetometer-only file has 3 columns");
  columns_ = imu;
  return Line::header;
}

CsvRowReader::CsvRowReader(CsvColumns columns, bool plain_row_shortcut)
    : columns_(columns), plain_row_shortcut_(plain_row_shortcut) {
  assert(columns_.count() >= 1 && columns_.count() <= kMaxColumns && "a layout of 1–6 columns");
}

CsvRowReader::Line CsvRowReader::fail(ParseErrorCode code, std::string what) {
  error_.code = code;
  error_.detail = "line " + std::to_string(line_number_) + ": " + what;
  return Line::error;
}

CsvRowReader::Line CsvRowReader::next(std::string_view line, std::span<double> out) {
  assert(out.size() >= columns_.count() && "room for one value per column");
  ++line_number_;
  line = trim(line);
  if (line.empty()) return Line::blank;
  const bool may_be_header = !seen_content_;
  seen_content_ = true;
  if (choose_layout_)
    if (const Line chosen = choose_layout(line); chosen != Line::blank) return chosen;
  if (plain_row_shortcut_ && read_plain_row(line, out.first(columns_.count()))) return Line::row;

  const std::size_t columns = columns_.count();
  std::string_view fields[kMaxColumns];
  const std::size_t found = split(line, fields, columns);
  if (found != columns) {
    std::string names;
    for (std::string_view name : columns_.names)
      names.append(names.empty() ? "" : ",").append(name);
    return fail(ParseErrorCode::malformed, "expected " + std::to_string(columns) + " fields (" +
                                               names + "), found " + std::to_string(found));
  }
  // A field that is not a number makes the line malformed (or the header); only a line of
  // numbers can be refused for a non-finite one.
  std::size_t not_a_number = columns, non_finite = columns;
  bool header = may_be_header;
  for (std::size_t k = 0; k < columns; ++k) {
    const Number n = parse_number(fields[k], &out[k]);
    if (n != Number::not_a_number || fields[k].empty() || begins_like_a_number(fields[k]))
      header = false;
    if (n == Number::not_a_number && not_a_number == columns) not_a_number = k;
    if (n == Number::non_finite && non_finite == columns) non_finite = k;
  }
  if (header) return Line::header;
  if (not_a_number < columns)
    return fail(ParseErrorCode::malformed,
                std::string(columns_.names[not_a_number]) + " is not a number");
  if (non_finite < columns)
    return fail(ParseErrorCode::invalid_samples,
                std::string(columns_.names[non_finite]) + " is not finite");
  return Line::row;
}

}  // namespace magcal::wire
