// Fuzz target: text/csv request bodies → wire::samples_from_csv. Properties: never crashes; rows
// are bounded by max_rows; every parsed value is finite; samples_to_csv → samples_from_csv gives
// the identical doubles (raw samples are kept exactly as uploaded).
#include <cmath>
#include <cstring>
#include <string_view>

#include "fuzz_entry.hpp"
#include "magcal/wire.hpp"

namespace {
constexpr std::size_t kMaxInput = 8u << 20;  // server body limit
constexpr std::size_t kMaxRows = 4096;       // small bound so the max_rows path is reachable
}  // namespace

extern "C" int MAGCAL_FUZZ_ENTRY(const uint8_t* data, std::size_t size) {
  if (size > kMaxInput) return 0;
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  auto parsed = magcal::wire::samples_from_csv(text, kMaxRows);
  if (!std::holds_alternative<std::vector<magcal::Vec3>>(parsed)) {
    FUZZ_CHECK(!std::get<magcal::wire::ParseError>(parsed).detail.empty());
    return 0;
  }
  const auto& samples = std::get<std::vector<magcal::Vec3>>(parsed);
  FUZZ_CHECK(samples.size() <= kMaxRows);
  for (const auto& s : samples)
    for (double v : s) FUZZ_CHECK(std::isfinite(v));

  const std::string rendered = magcal::wire::samples_to_csv(samples);
  auto reparsed = magcal::wire::samples_from_csv(rendered, kMaxRows);
  FUZZ_CHECK(std::holds_alternative<std::vector<magcal::Vec3>>(reparsed));
  const auto& back = std::get<std::vector<magcal::Vec3>>(reparsed);
  FUZZ_CHECK(back.size() == samples.size());
  FUZZ_CHECK(back.empty() ||
             std::memcmp(back.data(), samples.data(), samples.size() * sizeof(magcal::Vec3)) == 0);
  return 0;
}
