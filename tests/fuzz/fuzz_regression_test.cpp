// Replays the fuzz seeds (corpus/<target>/) and every crash input found so far
// (regressions/<target>/, one file per finding, named after what it found) through the fuzz
// targets' own code. A property violation aborts the process, so a regression fails this test
// loudly; under scripts/sanitize the same inputs also run with ASan/UBSan.
#include <gtest/gtest.h>

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

extern "C" int magcal_fuzz_json_samples(const uint8_t*, std::size_t);
extern "C" int magcal_fuzz_csv_samples(const uint8_t*, std::size_t);
extern "C" int magcal_fuzz_request_validation(const uint8_t*, std::size_t);
extern "C" int magcal_fuzz_fit(const uint8_t*, std::size_t);

namespace {

using Entry = int (*)(const uint8_t*, std::size_t);

std::vector<std::filesystem::path> inputs(const std::string& target, const char* kind) {
  std::vector<std::filesystem::path> out;
  const std::filesystem::path dir = std::filesystem::path(MAGCAL_FUZZ_DIR) / kind / target;
  if (!std::filesystem::is_directory(dir)) return out;
  for (const auto& entry : std::filesystem::directory_iterator(dir)) {
    if (entry.is_regular_file() && entry.path().filename() != "README.md")
      out.push_back(entry.path());
  }
  return out;
}

std::size_t replay(const std::string& target, Entry entry) {
  std::size_t count = 0;
  for (const char* kind : {"corpus", "regressions"}) {
    for (const auto& path : inputs(target, kind)) {
      std::ifstream in(path, std::ios::binary);
      const std::vector<char> bytes{std::istreambuf_iterator<char>(in), {}};
      SCOPED_TRACE(path.string());
      EXPECT_EQ(entry(reinterpret_cast<const uint8_t*>(bytes.data()), bytes.size()), 0);
      ++count;
    }
  }
  // Also the empty input, which every target must take.
  EXPECT_EQ(entry(nullptr, 0), 0);
  return count;
}

}  // namespace

TEST(FuzzRegression, JsonSamples) {
  EXPECT_GT(replay("json_samples", magcal_fuzz_json_samples), 0u);
}
TEST(FuzzRegression, CsvSamples) { EXPECT_GT(replay("csv_samples", magcal_fuzz_csv_samples), 0u); }
TEST(FuzzRegression, RequestValidation) {
  EXPECT_GT(replay("request_validation", magcal_fuzz_request_validation), 0u);
}
TEST(FuzzRegression, Fit) { EXPECT_GT(replay("fit", magcal_fuzz_fit), 0u); }
