// parse_bench — time to turn one JSON fit/upload body into a SampleInput (samples as doubles plus
// unit/model/…), for 1,000 and 3,000 samples: the per-request parse cost of POST /v1/fit and
// POST /v1/devices/{id}/batches, without HTTP, fit or storage.
//
//   BM_ParseDom      the exact path: parse_json_body (nlohmann DOM with the depth-guard
//                    callback on every token) then sample_input_from_json (DOM walk, one
//                    get<double> per number) — what every body cost before the fast reader, and
//                    still the path of any body the fast reader hands back.
//   BM_ParseSample   parse_sample_body as the routes call it (fast reader; exact path on refusal).
//   BM_ParseCsv      the same samples as a text/csv body (the wire library's CSV row grammar).
//
// Bodies: magcal/bench/upload_body.hpp, the generator bench_load sends too: a full-sphere
// recording, offset (12, −25, 8) µT, gains 1.06/0.94/1.01, |h| = 50 µT, σ = 0.4 µT, rendered by
// nlohmann dump() (shortest round-trip doubles, ~17 significant digits): ~58 KB per 1,000 samples.
// Time is per body (µs); bytes_per_second counts body bytes. Run:
//   build/<dir>/bench/api/parse_bench --benchmark_repetitions=5
//   --benchmark_report_aggregates_only=true
#include <benchmark/benchmark.h>

#include <cmath>
#include <random>
#include <string>

#include "magcal/api/requests.hpp"
#include "magcal/bench/upload_body.hpp"
#include "magcal/wire.hpp"

namespace {

using magcal::api::Problem;
using magcal::api::SampleInput;

using magcal::bench::upload_body;

template <typename Parse>
void run(benchmark::State& state, Parse parse) {
  const std::string body = upload_body(static_cast<int>(state.range(0)), 1000u);
  std::size_t parsed = 0;
  for (auto _ : state) {
    std::variant<SampleInput, Problem> r = parse(body);
    if (auto* in = std::get_if<SampleInput>(&r))
      parsed = in->samples.size();
    else
      state.SkipWithError(std::get<Problem>(r).detail.c_str());
    benchmark::DoNotOptimize(r);
  }
  if (parsed != static_cast<std::size_t>(state.range(0))) state.SkipWithError("wrong sample count");
  state.SetBytesProcessed(static_cast<int64_t>(state.iterations() * body.size()));
  state.counters["body_bytes"] = static_cast<double>(body.size());
}

void BM_ParseDom(benchmark::State& state) {
  run(state, [](const std::string& body) -> std::variant<SampleInput, Problem> {
    auto doc = magcal::api::parse_json_body(body);
    if (auto* p = std::get_if<Problem>(&doc)) return *p;
    return magcal::api::sample_input_from_json(std::get<nlohmann::json>(doc), true, SampleInput{});
  });
}
BENCHMARK(BM_ParseDom)->Arg(1000)->Arg(3000)->Unit(benchmark::kMicrosecond);

void BM_ParseSample(benchmark::State& state) {
  run(state, [](const std::string& body) {
    return magcal::api::parse_sample_body(magcal::api::BodyKind::json, body, {}, true);
  });
}
BENCHMARK(BM_ParseSample)->Arg(1000)->Arg(3000)->Unit(benchmark::kMicrosecond);

// The same samples as a text/csv body (samples_to_csv: shortest round-trip decimals, ~50 KB per
// 1,000 samples), through parse_sample_body as the routes call it: the wire library's CSV row
// grammar, the one `magcal apply` reads with too.
void BM_ParseCsv(benchmark::State& state) {
  const auto doc = nlohmann::json::parse(upload_body(static_cast<int>(state.range(0)), 1000u));
  const auto samples =
      std::get<std::vector<magcal::Vec3>>(magcal::wire::samples_from_json(doc["samples"]));
  const std::string body = magcal::wire::samples_to_csv(samples);
  std::size_t parsed = 0;
  for (auto _ : state) {
    auto r = magcal::api::parse_sample_body(magcal::api::BodyKind::csv, body, {}, true);
    if (auto* in = std::get_if<SampleInput>(&r)) parsed = in->samples.size();
    benchmark::DoNotOptimize(r);
  }
  if (parsed != samples.size()) state.SkipWithError("wrong sample count");
  state.SetBytesProcessed(static_cast<int64_t>(state.iterations() * body.size()));
  state.SetItemsProcessed(static_cast<int64_t>(state.iterations() * samples.size()));
}
BENCHMARK(BM_ParseCsv)->Arg(1000)->Arg(3000)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
