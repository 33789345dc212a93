// apply_stream.cpp — `magcal apply`: read, parse, calibrate and write in constant memory.
#include "apply_stream.hpp"

#include <unistd.h>

#include <array>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstring>
#include <span>
#include <string_view>
#include <vector>

#include "magcal/wire/csv.hpp"

namespace magcal::cli {
namespace {

// 1 MiB buffers: large enough that read/write syscalls are a negligible share of the time,
// small enough to stay in L2/L3 with the blocks.
constexpr std::size_t kBufferBytes = 1 << 20;
// Longest accepted line: three 24-char numbers with separators fit many times over; anything
// longer is not a sample row (and would otherwise grow the buffer without bound).
constexpr std::size_t kMaxLineBytes = 4096;
// Room one output row needs at most: 6 × 24 chars (shortest double) + 5 commas + newline.
constexpr std::size_t kMaxRowChars = 160;

bool write_all(int fd, const char* data, std::size_t n) {
  while (n > 0) {
    const ssize_t w = ::write(fd, data, n);
    if (w < 0) {
      if (errno == EINTR) continue;
      return false;
    }
    data += w;
    n -= static_cast<std::size_t>(w);
  }
  return true;
}

class Writer {
 public:
  Writer(int fd, std::optional<int> digits) : fd_(fd), digits_(digits), buf_(kBufferBytes) {}
  // Calibrated rows, each followed by its accelerometer reading when `accel` is not empty
  // (parallel to `rows`; shortest round-trip whatever `digits`: passed through unchanged).
  bool put_rows(std::span<const Vec3> rows, std::span<const Vec3> accel) {
    for (std::size_t k = 0; k < rows.size(); ++k) {
      if (buf_.size() - used_ < kMaxRowChars && !flush()) return false;
      char* p = buf_.data() + used_;
      char* const end = buf_.data() + buf_.size();
      const Vec3& v = rows[k];
      for (int i = 0; i < 3; ++i) {
        const auto r = digits_ ? std::to_chars(p, end, v[i], std::chars_format::general, *digits_)
                               : std::to_chars(p, end, v[i]);
        p = r.ptr;
        *p++ = i < 2 || !accel.empty() ? ',' : '\n';
      }
      if (!accel.empty()) {
        for (int i = 0; i < 3; ++i) {
          p = std::to_chars(p, end, accel[k][i]).ptr;
          *p++ = i < 2 ? ',' : '\n';
        }
      }
      used_ = static_cast<std::size_t>(p - buf_.data());
    }
    return true;
  }
  bool put_text(const char* p, std::size_t n) {
    if (buf_.size() - used_ < n + 1 && !flush()) return false;
    std::memcpy(buf_.data() + used_, p, n);
    used_ += n;
    buf_[used_++] = '\n';
    return true;
  }
  bool flush() {
    const bool ok = write_all(fd_, buf_.data(), used_);
    used_ = 0;
    return ok;
  }

 private:
  int fd_;
  std::optional<int> digits_;
  std::vector<char> buf_;
  std::size_t used_ = 0;
};

}  // namespace

std::variant<ApplyStats, ApplyError> apply_stream(int in_fd, int out_fd, const Mat3& soft_iron,
                                                  const Vec3& offset, const ApplyOptions& options) {
  ApplyStats stats;
  Writer writer(out_fd, options.digits);
  std::vector<char> buf(kBufferBytes);
  std::vector<Vec3> raw(kApplyBlockRows), cal(kApplyBlockRows), accel;
  std::size_t block = 0, have = 0;
  // The one CSV grammar (magcal/wire/csv.hpp), line by line; its first line decides between
  // x,y,z and mx,my,mz,ax,ay,az (the accelerometer columns are passed through).
  wire::CsvRowReader reader = wire::CsvRowReader::any_layout();
  std::array<double, wire::CsvRowReader::kMaxColumns> fields{};
  bool eof = false;

  const auto flush_block = [&]() -> bool {
    if (block == 0) return true;
    magcal::apply(soft_iron, offset, std::span<const Vec3>(raw.data(), block),
                  std::span<Vec3>(cal.data(), block));
    const bool ok = writer.put_rows(std::span<const Vec3>(cal.data(), block),
                                    std::span<const Vec3>(accel.data(), accel.empty() ? 0 : block));
    stats.rows += block;
    block = 0;
    return ok;
  };
  const auto write_failed = [] {
    return ApplyError{"cannot write output: " + std::string(std::strerror(errno)), 0};
  };
  // A bad row: what came before it is still written (the user sees how far it got).
  const auto bad_row = [&](ApplyError error) -> ApplyError {
    if (!flush_block() || !writer.flush()) return write_failed();
    return error;
  };

  while (!eof) {
    const ssize_t r = ::read(in_fd, buf.data() + have, buf.size() - have);
    if (r < 0) {
      if (errno == EINTR) continue;
      return ApplyError{"cannot read input: " + std::string(std::strerror(errno)), 0};
    }
    eof = r == 0;
    have += static_cast<std::size_t>(r);
    const char* p = buf.data();
    const char* const end = buf.data() + have;
    while (p < end) {
      const char* nl =
          static_cast<const char*>(std::memchr(p, '\n', static_cast<std::size_t>(end - p)));
      if (!nl && !eof) break;  // incomplete line: keep it for the next read
      const char* line_end = nl ? nl : end;
      const std::string_view text(p, static_cast<std::size_t>(line_end - p));
      switch (reader.next(text, fields)) {
        case wire::CsvRowReader::Line::row:
          raw[block] = {fields[0], fields[1], fields[2]};
          if (!accel.empty()) accel[block] = {fields[3], fields[4], fields[5]};
          if (++block == kApplyBlockRows && !flush_block()) return write_failed();
          break;
        case wire::CsvRowReader::Line::header: {
          stats.accel = reader.columns().count() == wire::imu_columns().count();
          if (stats.accel) accel.resize(kApplyBlockRows);
          // Copied through, without a CR of its own line end.
          const std::size_t n =
              !text.empty() && text.back() == '\r' ? text.size() - 1 : text.size();
          stats.header = true;
          if (!writer.put_text(text.data(), n)) return write_failed();
          break;
        }
        case wire::CsvRowReader::Line::blank: break;
        case wire::CsvRowReader::Line::error:
          return bad_row(ApplyError{reader.error().detail, reader.line_number()});
      }
      p = nl ? nl + 1 : end;
    }
    // Move the incomplete tail to the front of the buffer.
    const std::size_t tail = static_cast<std::size_t>(end - p);
    if (tail > kMaxLineBytes) {
      const std::uint64_t line = reader.line_number() + 1;
      return bad_row(ApplyError{"line " + std::to_string(line) + ": longer than " +
                                    std::to_string(kMaxLineBytes) + " bytes",
                                line});
    }
    std::memmove(buf.data(), p, tail);
    have = tail;
  }
  if (!flush_block() || !writer.flush()) return write_failed();
  return stats;
}

}  // namespace magcal::cli
