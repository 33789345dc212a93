// tar.hpp — a POSIX ustar archive writer (IEEE Std 1003.1 "pax" interchange format, ustar header).
//
// Layout: per member a 512-byte header, then the data padded with zeros to a multiple of 512; the
// archive ends with two zero blocks. Header fields used: name[100] at 0, mode[8] at 100, uid[8] at
// 108, gid[8] at 116, size[12] at 124, mtime[12] at 136 (octal, NUL-terminated), chksum[8] at 148
// (sum of all header bytes with this field taken as 8 spaces, written as 6 octal digits, NUL,
// space), typeflag '0' at 156, magic "ustar\0" at 257, version "00" at 263. Everything else zero.
// Enough for regular files with short names; GNU tar, bsdtar and Python's tarfile read it.
#pragma once

#include <cstdint>
#include <span>
#include <string>

namespace magcal::exporting {

struct TarMember {
  std::string name;  // < 100 bytes, no leading '/'
  std::string data;
};

// Takes members (names checked by the caller) and the modification time written in every header
// (seconds since 1970, clamped to the 11-octal-digit field); returns the archive bytes.
std::string write_ustar(std::span<const TarMember> members, std::int64_t mtime);

}  // namespace magcal::exporting
