// fit_bench — time of the whole fit() (validation, auto model choice over offset/diagonal/full,
// Huber + Tukey IRLS, full-data polish, covariance, coverage, verdict) for N = 300 … 1,000,000.
// Data: seeded simulator, random orientations, σ = 0.4 µT, 5 % disturbances of 30–90 µT.
// The 1M set is generated in chunks of 10,000 so the simulator's own per-sample state never
// inflates the peak; `peak_rss_MB` is the process's ru_maxrss after the run (includes the 24 MB
// of samples). Run: build/<dir>/bench/fit/fit_bench --benchmark_repetitions=3
#include <benchmark/benchmark.h>
#include <sys/resource.h>

#include "magcal/fit.hpp"
#include "magcal/sim.hpp"

namespace {

std::vector<magcal::Vec3> samples(std::size_t n) {
  std::vector<magcal::Vec3> out;
  out.reserve(n);
  constexpr std::size_t kChunk = 10000;
  for (std::size_t start = 0, seed = 1; start < n; start += kChunk, ++seed) {
    magcal::sim::Options o;
    o.samples = std::min(kChunk, n - start);
    o.noise = 0.4;
    o.outlier_fraction = 0.05;
    o.seed = seed;
    o.record_truth = false;
    const auto d = magcal::sim::simulate(magcal::sim::Device{}, o);
    out.insert(out.end(), d.raw.begin(), d.raw.end());
  }
  return out;
}

double peak_rss_mb() {
  rusage ru{};
  getrusage(RUSAGE_SELF, &ru);
  return double(ru.ru_maxrss) / 1024.0;  // Linux: kilobytes
}

void BM_Fit(benchmark::State& state) {
  const auto data = samples(std::size_t(state.range(0)));
  magcal::FitRequest rq;
  rq.samples = data;
  bool accepted = false;
  for (auto _ : state) {
    auto r = magcal::fit(rq);
    accepted = std::get<magcal::Calibration>(r).accepted;
    benchmark::DoNotOptimize(r);
  }
  state.counters["accepted"] = accepted;
  state.counters["peak_rss_MB"] = peak_rss_mb();
  state.SetComplexityN(state.range(0));
}
BENCHMARK(BM_Fit)
    ->Arg(300)
    ->Arg(3000)
    ->Arg(30000)
    ->Arg(1000000)
    ->Unit(benchmark::kMillisecond)
    ->Complexity(benchmark::oN);

}  // namespace

BENCHMARK_MAIN();
