// magcal/wire/csv.hpp — the one CSV row grammar of magcald: text/csv request bodies
// (samples_from_csv), the files of `magcal fit` / `magcal upload`, and the streams of
// `magcal apply`, read line by line in constant memory.
//
// Grammar (one line at a time; LF ends a line, a CR before it is ignored):
//   blank  = only spaces, tabs and CRs                         → skipped
//   row    = exactly `columns` fields (3: x,y,z), each a number
//   header = the first non-blank line, when it has `columns` fields and none of them is a number
//            or begins like one (a digit, '.', '+' or '-'): "x,y,z", "mx;my;mz"      → skipped
// Layout (CsvRowReader::any_layout()): a recording says what its columns are. A first content line
// of 6 fields must be the header `mx,my,mz,ax,ay,az` (names compared ignoring case): magnetometer
// then accelerometer, 6 columns from there on. Six columns without that header are refused — the
// order of the two sensors cannot be guessed, and a wrong guess calibrates the accelerometer as a
// magnetometer. Any other first line means the magnetometer-only layout (3 columns).
// Fields: when the line holds ',' or ';', those separate the fields and blanks around each field
// are trimmed ("1, 2, 3", "1;2;3"); otherwise runs of spaces and tabs separate them ("1 2 3",
// "1\t2\t3"). One kind per line: "1\t2,3" is two fields, not three.
// Numbers: the whole field is one decimal number as std::from_chars reads it (locale-independent,
// correctly rounded: a value written by samples_to_csv reads back bit-exact), optionally preceded
// by one '+' ("+1.5e3"; "+-1" is not a number). Overflow ("1e400"), "inf" and "nan" spellings are
// numbers that are not finite: an error (the data is bad, the line is not a header); underflow
// reads as 0 or a subnormal.
//
// Why one grammar: the server and the client must agree on what a recording says — a line the
// server refuses must not be calibrated by `apply` (or the other way round).
//
// More columns: `columns` and the column names are the reader's parameters, so the 6-column
// layout (mx,my,mz,ax,ay,az) is a CsvColumns value, not a second parser.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <string_view>

namespace magcal::wire {

// What a refusal means for the client: a line that is not a row (400 malformed-body), a row
// whose values are not finite (422 invalid-samples), more rows than allowed (413).
enum class ParseErrorCode { malformed, invalid_samples, too_many_rows };

struct ParseError {
  ParseErrorCode code = ParseErrorCode::malformed;
  std::string detail;  // human, names the line ("line 17: y is not a number") or the index
};

// The column layout of a CSV: its names (for messages; their count is the field count).
struct CsvColumns {
  std::span<const std::string_view> names;
  std::size_t count() const { return names.size(); }
};
// x,y,z: one magnetometer reading per row.
CsvColumns magnetometer_columns();
// mx,my,mz,ax,ay,az: a magnetometer reading and the accelerometer's of the same instant per row.
CsvColumns imu_columns();

// Reads a CSV one line at a time, keeping only the line number and whether a content line was
// seen (for the header rule): constant memory whatever the input's length.
class CsvRowReader {
 public:
  enum class Line { blank, header, row, error };

  // Most fields a row can have: the widest layout the grammar is ready for (6: mx..az).
  static constexpr std::size_t kMaxColumns = 6;

  // `plain_row_shortcut`: read lines of plain numbers in one pass before splitting (the fast
  // path; see csv.cpp). Off only for the differential test that checks it changes no answer.
  explicit CsvRowReader(CsvColumns columns = magnetometer_columns(),
                        bool plain_row_shortcut = true);
  // A reader whose layout the first content line decides (see "Layout" above): 3 columns unless
  // that line is the header mx,my,mz,ax,ay,az. columns() says which once that line is read; out
  // must have room for kMaxColumns values.
  static CsvRowReader any_layout(bool plain_row_shortcut = true);

  // The layout rows are read with (for any_layout(): magnetometer_columns() until the first
  // content line said otherwise).
  CsvColumns columns() const { return columns_; }

  // Reads the next line. Takes the line's text without its LF (a trailing CR is ignored) and
  // room for columns.count() values; returns what the line was — for a row, its values are in
  // `out`; for an error, error() says why (the reader may go on, but callers stop there).
  Line next(std::string_view line, std::span<double> out);

  // The refusal of the last line next() called an error. Valid until the next call.
  const ParseError& error() const { return error_; }
  // 1-based number of the last line read.
  std::uint64_t line_number() const { return line_number_; }

 private:
  Line fail(ParseErrorCode code, std::string what);
  // any_layout()'s decision on the first content line: Line::header when it is the 6-column
  // header (columns_ switched), Line::error when it has 6 fields but is not that header,
  // Line::blank when the line is for the 3-column rules.
  Line choose_layout(std::string_view line);

  CsvColumns columns_;
  bool plain_row_shortcut_;
  bool choose_layout_ = false;
  std::uint64_t line_number_ = 0;
  bool seen_content_ = false;
  ParseError error_;
};

}  // namespace magcal::wire
