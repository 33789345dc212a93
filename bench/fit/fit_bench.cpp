// fit_bench — time of the whole fit() (validation, auto model choice over offset/diagonal/full,
// Huber + Tukey IRLS, full-data polish, covariance, coverage, verdict) for N = 300 … 1,000,000,
// and of fit_aligned() (the same fit plus the accelerometer alignment and the joint step) on the
// same magnetometer samples with their accelerometer samples (BM_FitAligned; BM_FitAlignedAccel
// also fits the accelerometer's offset and scale).
// Data: seeded simulator, random orientations, σ = 0.4 µT, 5 % disturbances of 30–90 µT; the
// accelerometer of sim_imu.hpp (MPU-9250 axis map with a 1–3° mounting error, σ 3 mg).
// The 1M set is generated in chunks of 10,000 so the simulator's own per-sample state never
// inflates the peak; `peak_rss_MB` is the process's ru_maxrss after the run (includes the 24 MB
// of samples). Run: build/<dir>/bench/fit/fit_bench --benchmark_repetitions=3
#include <benchmark/benchmark.h>
#include <sys/resource.h>

#include "magcal/alignment.hpp"
#include "magcal/fit.hpp"
#include "magcal/sim.hpp"
#include "magcal/sim_imu.hpp"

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

// The same magnetometer samples as samples(n) (simulate_imu runs simulate with these options),
// with the accelerometer's.
struct ImuSamples {
  std::vector<magcal::Vec3> mag, accel;
};
ImuSamples imu_samples(std::size_t n) {
  ImuSamples out;
  out.mag.reserve(n);
  out.accel.reserve(n);
  constexpr std::size_t kChunk = 10000;
  for (std::size_t start = 0, seed = 1; start < n; start += kChunk, ++seed) {
    magcal::sim::ImuOptions o;
    o.mag.samples = std::min(kChunk, n - start);
    o.mag.noise = 0.4;
    o.mag.outlier_fraction = 0.05;
    o.mag.seed = seed;
    o.accel.mag_to_accel = magcal::sim::mounted(magcal::sim::mpu9250_axis_map(), 1);
    const auto d = magcal::sim::simulate_imu(magcal::sim::Device{}, o);
    out.mag.insert(out.mag.end(), d.mag.raw.begin(), d.mag.raw.end());
    out.accel.insert(out.accel.end(), d.accel.begin(), d.accel.end());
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

void fit_aligned_bench(benchmark::State& state, bool calibrate_accelerometer) {
  const ImuSamples data = imu_samples(std::size_t(state.range(0)));
  magcal::FitRequest rq;
  rq.samples = data.mag;
  magcal::AlignmentOptions options;
  options.calibrate_accelerometer = calibrate_accelerometer;
  bool identified = false;
  for (auto _ : state) {
    auto r = magcal::fit_aligned(rq, data.accel, options);
    identified = std::get<magcal::AlignedCalibration>(r).alignment.identified;
    benchmark::DoNotOptimize(r);
  }
  state.counters["identified"] = identified;
  state.counters["peak_rss_MB"] = peak_rss_mb();
  state.SetComplexityN(state.range(0));
}
void BM_FitAligned(benchmark::State& state) { fit_aligned_bench(state, false); }
void BM_FitAlignedAccel(benchmark::State& state) { fit_aligned_bench(state, true); }
BENCHMARK(BM_FitAligned)->Arg(300)->Arg(3000)->Arg(30000)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_FitAlignedAccel)->Arg(3000)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
