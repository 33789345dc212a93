// tar.cpp — see tar.hpp.
#include "tar.hpp"

#include <algorithm>
#include <array>
#include <cassert>
#include <cstdio>

namespace magcal::exporting {
namespace {

constexpr std::size_t kBlock = 512;
constexpr std::int64_t kMaxOctal11 = (std::int64_t{1} << 33) - 1;  // 11 octal digits

// Writes `value` as `digits` zero-padded octal digits followed by NUL at `field`.
void put_octal(std::array<char, kBlock>& header, std::size_t field, int digits,
               std::int64_t value) {
  char text[24];
  std::snprintf(text, sizeof text, "%0*llo", digits, static_cast<unsigned long long>(value));
  std::copy(text, text + digits, header.begin() + static_cast<std::ptrdiff_t>(field));
  header[field + static_cast<std::size_t>(digits)] = '\0';
}

std::array<char, kBlock> member_header(const TarMember& member, std::int64_t mtime) {
  assert(!member.name.empty() && member.name.size() < 100 && member.name.front() != '/');
  std::array<char, kBlock> h{};
  std::copy(member.name.begin(), member.name.end(), h.begin());
  put_octal(h, 100, 7, 0644);  // mode: rw-r--r--
  put_octal(h, 108, 7, 0);     // uid
  put_octal(h, 116, 7, 0);     // gid
  put_octal(h, 124, 11, static_cast<std::int64_t>(member.data.size()));
  put_octal(h, 136, 11, std::clamp<std::int64_t>(mtime, 0, kMaxOctal11));
  h[156] = '0';  // regular file
  const char magic[] = "ustar";
  std::copy(magic, magic + 6, h.begin() + 257);  // "ustar\0"
  h[263] = '0';
  h[264] = '0';
  std::fill(h.begin() + 148, h.begin() + 156, ' ');
  unsigned sum = 0;
  for (char c : h) sum += static_cast<unsigned char>(c);
  put_octal(h, 148, 6, sum);
  h[155] = ' ';
  return h;
}

}  // namespace

std::string write_ustar(std::span<const TarMember> members, std::int64_t mtime) {
  std::string out;
  for (const TarMember& member : members) {
    const auto header = member_header(member, mtime);
    out.append(header.data(), header.size());
    out += member.data;
    out.append((kBlock - member.data.size() % kBlock) % kBlock, '\0');
  }
  out.append(2 * kBlock, '\0');
  return out;
}

}  // namespace magcal::exporting
