// bench_storage.cpp — durable insert throughput of magcal::storage (group commit).
//
// Each iteration is one insert_batch() of a 1,000-sample batch with a ~1 KiB calibration
// document, exactly what one upload stores; it returns only after its COMMIT (WAL fsync,
// synchronous=FULL). Threads(N) runs N callers at once against one Database, which is how
// the HTTP worker pool calls it; the writer thread groups whatever is queued into one
// transaction. Reported: items_per_second = durable inserts/s (real time), and
// commits_per_insert = transactions committed / inserts (1.0 = no grouping).
//
// BM_CurrentCalibration measures the read side the same way (fetches/s).
//
// The database lives in MAGCAL_BENCH_DIR (default: a folder under the current directory, so it
// is on the same disk as a real deployment — not /dev/shm) and is removed afterwards.
//
//   bench_storage --benchmark_min_time=3
#include <benchmark/benchmark.h>

#include <unistd.h>
#include <atomic>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <random>
#include <string>

#include "magcal/storage.hpp"

namespace {

using namespace magcal::storage;

constexpr size_t kSamplesPerBatch = 1000;
constexpr int kDevices = 64;

std::unique_ptr<Database> g_database;
std::atomic<uint64_t> g_sequence{0};

NewBatch make_batch(int device) {
  NewBatch batch;
  batch.device_id = "bench-" + std::to_string(device);
  std::mt19937_64 random(static_cast<uint64_t>(device));
  std::normal_distribution<double> noise(0.0, 30.0);
  batch.samples.resize(kSamplesPerBatch);
  for (Sample& sample : batch.samples) sample = {noise(random), noise(random), noise(random)};
  batch.unit = "uT";
  batch.source_format = "json";
  batch.temperature_c = 21.5;
  batch.meta_json = R"({"operator":"bench"})";
  return batch;
}

NewCalibration make_calibration() {
  NewCalibration calibration;
  calibration.accepted = true;
  calibration.model = "full";
  calibration.rmse = 0.41;
  calibration.calibration_json = "{\"model\":\"full\",\"pad\":\"" + std::string(1000, 'x') + "\"}";
  return calibration;
}

void BM_InsertBatch(benchmark::State& state) {
  const int device = static_cast<int>(state.thread_index() % kDevices);
  NewBatch batch = make_batch(device);
  const NewCalibration calibration = make_calibration();
  const StorageStats before = g_database->stats();
  for (auto _ : state) {
    batch.recorded_at_us = static_cast<int64_t>(++g_sequence);
    Result<BatchRef> ref = g_database->insert_batch(batch, calibration);
    if (!ref.ok()) {
      state.SkipWithError(ref.status.message.c_str());
      break;
    }
  }
  state.SetItemsProcessed(state.iterations());
  if (state.thread_index() == 0) {
    const StorageStats after = g_database->stats();
    const double inserts = static_cast<double>(after.write_requests - before.write_requests);
    const double commits = static_cast<double>(after.transactions - before.transactions);
    state.counters["commits_per_insert"] = inserts > 0 ? commits / inserts : 0.0;
    state.counters["max_group"] = static_cast<double>(after.max_group_size);
  }
}
BENCHMARK(BM_InsertBatch)->Threads(1)->Threads(8)->Threads(32)->UseRealTime();

// GET /v1/devices/{id}/calibration's storage part: the latest accepted calibration of one of
// kDevices devices (each with the history the insert benchmark left), from N threads sharing
// the reader pool (OpenOptions default size, 4 connections).
void BM_CurrentCalibration(benchmark::State& state) {
  int device = static_cast<int>(state.thread_index());
  for (auto _ : state) {
    Result<CalibrationRow> row =
        g_database->current_calibration("bench-" + std::to_string(device++ % kDevices));
    if (!row.ok() && row.status.code != StatusCode::not_found) {
      state.SkipWithError(row.status.message.c_str());
      break;
    }
    benchmark::DoNotOptimize(row);
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_CurrentCalibration)->Threads(1)->Threads(8)->Threads(32)->UseRealTime();

}  // namespace

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  const char* dir_env = std::getenv("MAGCAL_BENCH_DIR");
  const std::filesystem::path dir =
      dir_env ? std::filesystem::path(dir_env)
              : std::filesystem::current_path() / ("bench_storage." + std::to_string(getpid()));
  OpenOptions options;
  options.path = (dir / "bench.db").string();
  Result<std::unique_ptr<Database>> opened = Database::open(options);
  if (!opened.ok()) {
    fprintf(stderr, "open failed: %s\n", opened.status.message.c_str());
    return 1;
  }
  g_database = std::move(*opened.value);
  benchmark::RunSpecifiedBenchmarks();
  g_database.reset();
  benchmark::Shutdown();
  std::filesystem::remove_all(dir);
  return 0;
}
