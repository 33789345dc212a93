// Fuzz target: JSON request bodies → nlohmann parser → the wire codec's sample and calibration
// readers (wire/). Properties: never throws, never crashes; samples that parse are finite and
// survive a JSON render/parse round trip bit-exactly; a calibration document that parses renders
// again without throwing; the routes' body reader (parse_sample_body) answers as the exact path.
#include <cmath>
#include <cstring>
#include <string_view>

#include "fuzz_entry.hpp"
#include "magcal/api/requests.hpp"
#include "magcal/wire.hpp"

namespace {

// Same bound as the server's body limit (8 MiB default): larger inputs are refused before parsing.
constexpr std::size_t kMaxInput = 8u << 20;

void check_samples(const nlohmann::json& array) {
  auto parsed = magcal::wire::samples_from_json(array);
  if (!std::holds_alternative<std::vector<magcal::Vec3>>(parsed)) {
    FUZZ_CHECK(!std::get<magcal::wire::ParseError>(parsed).detail.empty());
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
  FUZZ_CHECK(back.empty() ||
             std::memcmp(back.data(), samples.data(), samples.size() * sizeof(magcal::Vec3)) == 0);
}

// The routes' JSON body reader (api/src/requests.cpp: a fast reader, the exact DOM path for
// whatever it declines) gives the exact path's answer: the same problem, or the same samples
// bit for bit and the same fields.
void check_body_reader(std::string_view text) {
  using namespace magcal::api;
  for (bool batch_fields : {false, true}) {
    const auto got = parse_sample_body(BodyKind::json, text, {}, batch_fields);
    auto doc = parse_json_body(text);
    const auto want =
        std::holds_alternative<Problem>(doc)
            ? std::variant<SampleInput, Problem>(std::get<Problem>(doc))
            : sample_input_from_json(std::get<nlohmann::json>(doc), batch_fields, SampleInput{});
    FUZZ_CHECK(got.index() == want.index());
    if (const auto* p = std::get_if<Problem>(&got)) {
      const auto& w = std::get<Problem>(want);
      FUZZ_CHECK(p->status == w.status && p->slug == w.slug && p->detail == w.detail);
      continue;
    }
    const auto& g = std::get<SampleInput>(got);
    const auto& w = std::get<SampleInput>(want);
    FUZZ_CHECK(g.samples.size() == w.samples.size());
    FUZZ_CHECK(g.samples.empty() || std::memcmp(g.samples.data(), w.samples.data(),
                                                g.samples.size() * sizeof(magcal::Vec3)) == 0);
    FUZZ_CHECK(g.unit == w.unit && g.model == w.model && g.recorded_at_us == w.recorded_at_us &&
               g.meta_json == w.meta_json);
    FUZZ_CHECK(g.reference_field == w.reference_field && g.temperature_c == w.temperature_c);
  }
}

}  // namespace

extern "C" int MAGCAL_FUZZ_ENTRY(const uint8_t* data, std::size_t size) {
  if (size > kMaxInput) return 0;
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  check_body_reader(text);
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
