// apply_bench — throughput of `magcal apply` (cli/src/apply_stream.cpp): CSV rows read from a
// file, parsed by the wire library's CSV row grammar, calibrated by magcal::apply, written to
// /dev/null. What a capture operator waits for when calibrating a long take.
//
// Input: kRows rows of a full-sphere recording (magcal/bench/upload_body.hpp's sensor model),
// each value printed with 17 significant digits (the longest a client writes: ~60 bytes a row),
// in a temporary file read from the page cache. Each iteration runs apply_stream() over the whole
// file (the fd is rewound), so the (CPU) time includes read(2), parsing, the matrix product,
// to_chars formatting and write(2) — everything but process start. `items_per_second` is rows per
// second on one core (apply is single-threaded). Target: ≥ 2.5 M rows/s/core. Run:
// build/<dir>/bench/cli/apply_bench --benchmark_repetitions=5
//      --benchmark_report_aggregates_only=true
#include <benchmark/benchmark.h>
#include <fcntl.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <string>

#include "apply_stream.hpp"

namespace {

constexpr std::size_t kRows = 1'000'000;  // ~60 MB: far beyond every buffer, quick to write

// A temporary CSV file of `rows` rows (header first), removed when the program ends.
class InputFile {
 public:
  explicit InputFile(std::size_t rows) {
    char path[] = "/tmp/magcal-apply-bench-XXXXXX";
    fd_ = ::mkstemp(path);
    if (fd_ < 0) std::abort();
    ::unlink(path);
    std::mt19937_64 rng(20261214);
    std::normal_distribution<double> gauss(0.0, 1.0);
    std::string text = "x,y,z\n";
    char line[128];
    for (std::size_t i = 0; i < rows; ++i) {
      double x = gauss(rng), y = gauss(rng), z = gauss(rng);
      const double n = std::sqrt(x * x + y * y + z * z);
      std::snprintf(line, sizeof line, "%.17g,%.17g,%.17g\n",
                    1.06 * 50.0 * x / n + 12.0 + 0.4 * gauss(rng),
                    0.94 * 50.0 * y / n - 25.0 + 0.4 * gauss(rng),
                    1.01 * 50.0 * z / n + 8.0 + 0.4 * gauss(rng));
      text += line;
    }
    bytes_ = text.size();
    if (::write(fd_, text.data(), text.size()) != static_cast<ssize_t>(text.size())) std::abort();
  }
  ~InputFile() { ::close(fd_); }
  int fd() const { return fd_; }
  std::size_t bytes() const { return bytes_; }

 private:
  int fd_ = -1;
  std::size_t bytes_ = 0;
};

void BM_Apply(benchmark::State& state) {
  static const InputFile input(kRows);
  const int out = ::open("/dev/null", O_WRONLY | O_CLOEXEC);
  const magcal::Mat3 soft_iron = {{{0.95, 0.01, 0.0}, {0.01, 1.05, 0.02}, {0.0, 0.02, 1.0}}};
  const magcal::Vec3 offset = {12.0, -25.0, 8.0};
  magcal::cli::ApplyOptions options;
  if (state.range(0) > 0) options.digits = static_cast<int>(state.range(0));
  std::uint64_t rows = 0;
  for (auto _ : state) {
    if (::lseek(input.fd(), 0, SEEK_SET) != 0) state.SkipWithError("cannot rewind the input");
    auto result = magcal::cli::apply_stream(input.fd(), out, soft_iron, offset, options);
    if (auto* e = std::get_if<magcal::cli::ApplyError>(&result)) {
      state.SkipWithError(e->message.c_str());
      break;
    }
    rows = std::get<magcal::cli::ApplyStats>(result).rows;
  }
  ::close(out);
  if (rows != kRows) state.SkipWithError("wrong row count");
  state.SetItemsProcessed(static_cast<int64_t>(state.iterations() * rows));
  state.SetBytesProcessed(static_cast<int64_t>(state.iterations() * input.bytes()));
}
// Arg: output digits (0: shortest round-trip, the default; 6: --digits 6).
BENCHMARK(BM_Apply)->Arg(0)->Arg(6)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
