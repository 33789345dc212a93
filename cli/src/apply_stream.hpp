// apply_stream.hpp — `magcal apply`: calibrated = A·(raw − b) over a CSV stream of any length.
//
// Built for millions of rows: input is read with read(2) into one 1 MiB buffer and parsed in
// place (std::from_chars, no per-line allocation, no iostreams); rows are calibrated in blocks of
// kApplyBlockRows through magcal::apply (fit/'s fast path) and written with std::to_chars into a
// 1 MiB output buffer flushed with write(2). Memory is constant whatever the input size.
//
// Input dialect (the same as the server's CSV, magcal::wire::samples_from_csv): one `x,y,z` per
// line; separators ',' ';' tab or spaces; an optional header line (a first non-blank line that is
// not numeric) which is copied to the output; blank lines skipped; CR LF accepted.
// Output: one `x,y,z` line per input row, shortest round-trip decimal (or `digits` significant
// digits when set).
//
// Contract of apply_stream():
//   takes   input and output file descriptors, the calibration (A, b), options;
//   returns ApplyStats (rows written) or an ApplyError naming the 1-based input line (a row with
//           other than 3 numeric fields, a non-finite value) or the failed read/write;
//           rows before the bad one have already been written.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <variant>

#include "magcal/fit.hpp"

namespace magcal::cli {

inline constexpr std::size_t kApplyBlockRows = 4096;  // rows per magcal::apply call (96 KiB in)

struct ApplyOptions {
  std::optional<int> digits;  // significant digits (1–17); unset: shortest round-trip
};

struct ApplyStats {
  std::uint64_t rows = 0;
  bool header = false;
};

struct ApplyError {
  std::string message;
  std::uint64_t line = 0;  // 0 when not about a line (I/O error)
};

std::variant<ApplyStats, ApplyError> apply_stream(int in_fd, int out_fd, const Mat3& soft_iron,
                                                  const Vec3& offset, const ApplyOptions& options);

}  // namespace magcal::cli
