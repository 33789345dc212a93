#include "apply_stream.hpp"

#include <unistd.h>

#include <array>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstring>
#include <span>
#include <vector>

namespace magcal::cli {
namespace {

// 1 MiB buffers: large enough that read/write syscalls are a negligible share of the time,
// small enough to stay in L2/L3 with the blocks.
constexpr std::size_t kBufferBytes = 1 << 20;
// Longest accepted line: three 24-char numbers with separators fit many times over; anything
// longer is not a sample row (and would otherwise grow the buffer without bound).
constexpr std::size_t kMaxLineBytes = 4096;
// Room one output row needs at most: 3 × 24 chars (shortest double) + 2 commas + newline.
constexpr std::size_t kMaxRowChars = 80;

bool is_separator(char c) { return c == ',' || c == ';' || c == '\t' || c == ' '; }

// numbers: a sample; blank: skipped; text: not numeric (a header if first); non_finite: a NaN/Inf
// sample, always an error (it is data, not a header).
enum class RowKind { numbers, blank, text, non_finite };

// Parses one line (without its '\n') into three doubles.
RowKind parse_row(const char* p, const char* end, Vec3& out, std::string* why) {
  if (end > p && end[-1] == '\r') --end;
  while (p < end && (*p == ' ' || *p == '\t')) ++p;
  while (end > p && (end[-1] == ' ' || end[-1] == '\t')) --end;
  if (p == end) return RowKind::blank;
  int field = 0;
  while (true) {
    if (field == 3) {
      *why = "more than 3 fields";
      return RowKind::text;
    }
    if (p < end && *p == '+') ++p;  // from_chars does not take a leading '+'
    double v = 0.0;
    const auto [next, ec] = std::from_chars(p, end, v);
    if (ec != std::errc() || next == p) {
      *why = "field " + std::to_string(field + 1) + " is not a number";
      return RowKind::text;
    }
    if (!std::isfinite(v)) {
      *why = "field " + std::to_string(field + 1) + " is not finite";
      return RowKind::non_finite;
    }
    out[field++] = v;
    p = next;
    if (p == end) break;
    // One separator, allowing spaces around it ("1, 2, 3" and "1 2 3").
    while (p < end && *p == ' ') ++p;
    if (p < end && is_separator(*p)) ++p;
    while (p < end && *p == ' ') ++p;
    if (p == end) {
      *why = "trailing separator";
      return RowKind::text;
    }
  }
  if (field != 3) {
    *why = "expected 3 fields, found " + std::to_string(field);
    return RowKind::text;
  }
  return RowKind::numbers;
}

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
  bool put_rows(std::span<const Vec3> rows) {
    for (const Vec3& v : rows) {
      if (buf_.size() - used_ < kMaxRowChars && !flush()) return false;
      char* p = buf_.data() + used_;
      char* const end = buf_.data() + buf_.size();
      for (int i = 0; i < 3; ++i) {
        const auto r = digits_ ? std::to_chars(p, end, v[i], std::chars_format::general, *digits_)
                               : std::to_chars(p, end, v[i]);
        p = r.ptr;
        *p++ = i < 2 ? ',' : '\n';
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
  std::vector<Vec3> raw(kApplyBlockRows), cal(kApplyBlockRows);
  std::size_t block = 0, have = 0;
  std::uint64_t line = 0;
  bool seen_data_or_header = false;
  bool eof = false;
  std::string why;

  const auto flush_block = [&]() -> bool {
    if (block == 0) return true;
    magcal::apply(soft_iron, offset, std::span<const Vec3>(raw.data(), block),
                  std::span<Vec3>(cal.data(), block));
    const bool ok = writer.put_rows(std::span<const Vec3>(cal.data(), block));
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
      ++line;
      const RowKind kind = parse_row(p, line_end, raw[block], &why);
      if (kind == RowKind::numbers) {
        seen_data_or_header = true;
        if (++block == kApplyBlockRows && !flush_block()) return write_failed();
      } else if (kind == RowKind::non_finite) {
        return bad_row(ApplyError{"line " + std::to_string(line) + ": " + why, line});
      } else if (kind == RowKind::text) {
        if (seen_data_or_header)
          return bad_row(ApplyError{"line " + std::to_string(line) + ": " + why, line});
        // The first non-blank line is not numeric: the header, copied through.
        seen_data_or_header = true;
        stats.header = true;
        std::size_t n = static_cast<std::size_t>(line_end - p);
        if (n > 0 && p[n - 1] == '\r') --n;
        if (!writer.put_text(p, n)) return write_failed();
      }
      p = nl ? nl + 1 : end;
    }
    // Move the incomplete tail to the front of the buffer.
    const std::size_t tail = static_cast<std::size_t>(end - p);
    if (tail > kMaxLineBytes)
      return bad_row(ApplyError{"line " + std::to_string(line + 1) + ": longer than " +
                                    std::to_string(kMaxLineBytes) + " bytes",
                                line + 1});
    std::memmove(buf.data(), p, tail);
    have = tail;
  }
  if (!flush_block() || !writer.flush()) return write_failed();
  return stats;
}

}  // namespace magcal::cli
