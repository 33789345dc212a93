// magcal/test_data.hpp — where a test finds a real recording.
//
// Two places, in this order (tests/data/README.md says which recordings are where and why):
//   1. tests/data/<set>/<name>/ in the source tree: the recordings whose licence allows
//      redistribution, vendored so that their tests run on every clone;
//   2. <repo>/../shared/data/<set>/<name>/ (CMake cache variable MAGCAL_SHARED_DATA_ROOT): the
//      project machines' full collection, which also holds the recordings whose source states no
//      licence and which therefore cannot be shipped.
// <set> is "real" (x,y,z magnetometer samples) or "real9" (mx,my,mz,ax,ay,az rows).
//
// Contract: recording_file(set, name, file) takes a set, a recording and a file name
// ("samples.csv"); returns the first existing path, or nullopt when the recording is in neither
// place — the test then skips with missing_recording(set, name), which names both places (under
// MAGCAL_REQUIRE_ALL=1 scripts/test turns that skip into a failure). Header-only; the two roots are
// compile definitions of the magcal_test_data CMake target.
#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <string_view>

#ifndef MAGCAL_VENDORED_DATA_DIR
#error "link the magcal_test_data target (it defines MAGCAL_VENDORED_DATA_DIR)"
#endif

namespace magcal::test {

inline const std::filesystem::path& vendored_data_root() {
  static const std::filesystem::path root = MAGCAL_VENDORED_DATA_DIR;
  return root;
}

inline const std::filesystem::path& shared_data_root() {
  static const std::filesystem::path root = MAGCAL_SHARED_DATA_DIR;
  return root;
}

inline std::optional<std::filesystem::path> recording_file(std::string_view set,
                                                           std::string_view name,
                                                           std::string_view file = "samples.csv") {
  for (const std::filesystem::path* root : {&vendored_data_root(), &shared_data_root()}) {
    std::filesystem::path candidate = *root / set / name / file;
    if (std::filesystem::exists(candidate)) return candidate;
  }
  return std::nullopt;
}

// The skip message: which recording, where it was looked for, and why it may be missing.
inline std::string missing_recording(std::string_view set, std::string_view name) {
  return std::string("recording ") + std::string(set) + "/" + std::string(name) +
         " is neither in " + (vendored_data_root() / set).string() + " nor in " +
         (shared_data_root() / set).string() +
         " (recordings without a stated licence are not vendored; see tests/data/README.md)";
}

}  // namespace magcal::test
