// output.hpp — what `magcal` prints: aligned tables, numbers, calibration summaries, and the
// one-line error reasons (server problems and transport failures) with their exit status.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "http.hpp"
#include "magcal/alignment.hpp"
#include "magcal/fit.hpp"

namespace magcal::cli {

// Exit statuses (documented in docs/cli.md; scripts rely on them).
inline constexpr int kExitOk = 0;
inline constexpr int kExitFailure = 1;      // the server answered with an error, bad file, I/O
inline constexpr int kExitUsage = 2;        // bad command line
inline constexpr int kExitUnreachable = 3;  // no answer from the server (connect/timeout)
// A fit ran but its calibration was refused, or a suit is not ready for a take, or `apply` was
// given a refused calibration (either frame), or a calibration cannot give the field in the IMU
// frame (apply --frame imu, export --frame imu).
inline constexpr int kExitRefused = 4;

// "magcal: <reason>" on stderr, newlines folded so it stays one line.
void print_error(const std::string& reason);

// One-line reason for a failed exchange: "cannot reach http://…: no connection (nothing listens
// there, or the host is unreachable)" or "HTTP 404 no-calibration: device imu-1 has no accepted
// calibration".
std::string describe_failure(const HttpResult& result, const std::string& server_url);
// The exit status for a failed exchange (unreachable vs the server said no).
int failure_status(const HttpResult& result);

// A left-aligned text table with a header row; columns sized to their widest cell.
class Table {
 public:
  explicit Table(std::vector<std::string> header) : rows_{std::move(header)} {}
  void add(std::vector<std::string> row) { rows_.push_back(std::move(row)); }
  std::string render() const;

 private:
  std::vector<std::vector<std::string>> rows_;
};

// Numbers for humans: `digits` significant digits, no exponent for ordinary magnitudes.
std::string num(double value, int digits = 4);
std::string num(const std::optional<double>& value, int digits = 4);  // "-" when absent
std::string vec(const Vec3& v, int digits = 4);                       // "[a, b, c]"
std::string time_text(const std::optional<int64_t>& micros);          // RFC 3339, "-" when absent
std::string join(const std::vector<std::string>& items, const std::string& separator = ", ");
// (Reasons are listed with magcal::reasons_text of magcal/alignment.hpp, the rule's own joiner.)
// The unit as people write it: "µT" for uT; nT, mG, G and counts as named on the wire. Every
// number a human table or line prints is followed by this (the wire name stays in --json).
std::string unit_text(Unit unit);
// A number, or a vector, with its unit: "52.91 µT", "[1, 2, 3] nT".
std::string with_unit(const std::string& number, Unit unit);

// The human block for a calibration: verdict, model, field, offset ±1σ, soft iron, radii, rmse,
// coverage, samples, notes.
std::string describe_calibration(const Calibration& calibration);
// The human block for the alignment with the accelerometer (magcal/alignment.hpp): whether the
// field in the IMU frame is usable (identified, on a calibration whose verdict is
// `calibration_accepted`) or why not, axis map and handedness, misalignment ±1σ, dip ±1σ and its
// residual, predicted heading 1σ, static samples, the accelerometer step when asked for, notes.
// Angles in degrees.
std::string describe_alignment(const Alignment& alignment, bool calibration_accepted);
// One line: "accepted" or "refused: insufficient_coverage, residual_too_high".
std::string verdict_line(const Calibration& calibration);

// "3 h 12 min", "2 d 4 h", "45 s" (of |seconds|: the caller says before or after).
std::string human_duration(double seconds);
// How a recording time relates to a reference time, `offset_s` = reference − recorded:
// "3 d 14 h before T" for positive offsets, "5 d 11 h after T" for negative ones, "at T" for 0;
// `reference` names the reference time ("T", "now").
std::string relative_time(double offset_s, const std::string& reference);

}  // namespace magcal::cli
