// Fuzz target: JSON request bodies → nlohmann parser → the wire codec's sample and calibration
// readers (api/json). Properties: never throws, never crashes; samples that parse are finite and
// survive a JSON render/parse round trip bit-exactly; a calibration document that parses renders
// again without throwing.
#include <cmath>
#include <cstring>
#include <string_view>

#include "fuzz_entry.hpp"
#include "magcal/wire.hpp"

namespace {

// Same bound as the server's body limit (8 MiB default): larger inputs are refused before parsing.
constexpr std::size_t kMaxInput = 8u << 20;

void check_samples(const nlohmann::json& array) {
  auto parsed = magcal::wire::samples_from_json(array);
  if (!std::holds_alternative<std::vector<magcal::Vec3>>(parsed)) {
    FUZZ_CHECK(!std::get<magcal::wire::ParseError>(parsed).type.empty());
    return;
  }
  const auto& samples = std::get<std::vector<magcal::Vec3>>(parsed);
  nlohmann::json again = nlohmann::json::array();
  for (const auto& s : samples) {
    for (double v : s) FUZZ_CHECK(std::isfinite(v));
    again.push_back({s[0], s[1], s[2]});
  }
  const auto reparsed = magcal::wire::samples_from_json(nlohmann::json::parse(again.dump()));
  FUZZ_CHECK(std::holds_alternative<std::vector<magcal::Vec3>>(reparsed));
  const auto& back = std::get<std::vector<magcal::Vec3>>(reparsed);
  FUZZ_CHECK(back.size() == samples.size());
  FUZZ_CHECK(back.empty() || std::memcmp(back.data(), samples.data(),
                                         samples.size() * sizeof(magcal::Vec3)) == 0);
}

}  // namespace

extern "C" int MAGCAL_FUZZ_ENTRY(const uint8_t* data, std::size_t size) {
  if (size > kMaxInput) return 0;
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  const nlohmann::json doc = nlohmann::json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (doc.is_discarded()) return 0;

  check_samples(doc);
  if (doc.is_object()) {
    if (auto it = doc.find("samples"); it != doc.end()) check_samples(*it);
    std::string error;
    if (auto calibration = magcal::wire::calibration_from_json(doc, &error)) {
      (void)magcal::wire::to_json(*calibration).dump();
    } else {
      FUZZ_CHECK(!error.empty());
    }
  }
  return 0;
}
