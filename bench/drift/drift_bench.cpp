// drift_bench — time of analyse_drift() (unit rule, thermal model from the history, robust and
// pooled repeatability, segmentation, step and trend tests, reason text) and of fit_thermal()
// for windows of N = 10 … 1,000 calibrations (the route's largest window). Data: a stable sensor
// with 0.35 µT session scatter and a quadratic temperature dependence, calibrated daily at
// random temperatures 5–45 °C (seeded). Run: build/<dir>/bench/drift/drift_bench
#include <benchmark/benchmark.h>

#include <random>
#include <vector>

#include "magcal/drift.hpp"
#include "magcal/thermal.hpp"

namespace {

std::vector<magcal::DriftPoint> window(std::size_t n) {
  std::mt19937_64 rng(42);
  std::normal_distribution<double> g(0.0, 1.0);
  std::uniform_real_distribution<double> temperature(5.0, 45.0);
  std::vector<magcal::DriftPoint> pts;
  for (std::size_t i = 0; i < n; ++i) {
    magcal::DriftPoint p;
    const double t = temperature(rng), dt = t - 25.0;
    p.time_us = static_cast<int64_t>(i) * 86'400'000'000;
    p.batch_id = static_cast<int64_t>(i) + 1;
    p.temperature_c = t;
    p.offset = {12.0 + 0.22 * dt + 0.004 * dt * dt + 0.35 * g(rng),
                -25.0 - 0.15 * dt + 0.35 * g(rng), 8.0 + 0.1 * dt + 0.35 * g(rng)};
    for (int k = 0; k < 3; ++k) {
      p.radii[k] = 50.0 + 0.1 * g(rng);
      p.offset_std[k] = p.radii_std[k] = 0.05;
      p.offset_cov[k][k] = 0.0025;
    }
    p.field_strength = 50.0;
    p.field_std = 0.05;
    pts.push_back(p);
  }
  return pts;
}

void BM_AnalyseDrift(benchmark::State& state) {
  const auto pts = window(std::size_t(state.range(0)));
  for (auto _ : state) benchmark::DoNotOptimize(magcal::analyse_drift(pts));
}
BENCHMARK(BM_AnalyseDrift)->Arg(10)->Arg(100)->Arg(1000)->Unit(benchmark::kMicrosecond);

void BM_FitThermal(benchmark::State& state) {
  const auto pts = window(std::size_t(state.range(0)));
  for (auto _ : state) benchmark::DoNotOptimize(magcal::fit_thermal(pts));
}
BENCHMARK(BM_FitThermal)->Arg(15)->Arg(1000)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
