// apply_stream.hpp — `magcal apply`: calibrated = A·(raw − b) over a CSV stream of any length.
//
// Built for millions of rows: input is read with read(2) into one 1 MiB buffer and each line is
// parsed in place by the wire library's CSV row reader (magcal/wire/csv.hpp: the same grammar as
// the server's text/csv bodies — a line the server refuses is refused here too); rows are
// calibrated in blocks of kApplyBlockRows through magcal::apply (fit/'s fast path) and written
// with std::to_chars into a 1 MiB output buffer flushed with write(2). Memory is constant
// whatever the input size. A header line is copied to the output.
// Input layout: x,y,z rows, or — after the header mx,my,mz,ax,ay,az — rows whose last three
// columns are the accelerometer's reading of the same instant (magcal/wire/csv.hpp "Layout").
// Output: one `x,y,z` line per input row, shortest round-trip decimal (or `digits` significant
// digits when set); for a 6-column input the accelerometer's three values follow, passed through
// unchanged (shortest round-trip: the same doubles as read, whatever `digits`).
// The matrix is the caller's: soft_iron for the magnetometer's frame, alignment matrix ·
// soft_iron for the accelerometer's (IMU) frame.
//
// Contract of apply_stream():
//   takes   input and output file descriptors, the calibration (A, b), options;
//   returns ApplyStats (rows written) or an ApplyError naming the 1-based input line (what the
//           CSV grammar refuses, or a line over 4 KiB) or the failed read/write;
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
  bool accel = false;  // the input had the accelerometer columns (passed through)
};

struct ApplyError {
  std::string message;
  std::uint64_t line = 0;  // 0 when not about a line (I/O error)
};

std::variant<ApplyStats, ApplyError> apply_stream(int in_fd, int out_fd, const Mat3& soft_iron,
                                                  const Vec3& offset, const ApplyOptions& options);

}  // namespace magcal::cli
