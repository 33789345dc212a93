// Fuzz target: the fit engine on arbitrary bytes turned into samples.
//
// Input layout: byte 0 selects the request —
//   bits 0–1 model (offset, diagonal, full, auto), bits 2–4 unit (mod 5), bit 5 robust,
//   bit 6 a reference field follows as 8 raw bytes (a double, may be NaN/negative),
//   bit 7 sample encoding: 0 = little-endian int16 triples × 0.05 (magnetometer-like counts, so the
//   fuzzer can reach real fits), 1 = raw 8-byte doubles (NaN, Inf, subnormals, 1e308 ...).
// At most kMaxSamples samples are used, so one input costs at most a few milliseconds.
//
// Properties (from the contract in fit.hpp, not from the code's own output):
//   * fit() returns for every input (no crash, no UB, no exception other than bad_alloc);
//   * finite samples and a valid option never yield FitError non_finite / invalid_option;
//   * a Calibration reports samples == N, samples_used ≤ N, outlier indices < N,
//     accepted ⇔ reasons empty, coverage.cell_counts sized cell_count;
//   * an accepted calibration has finite offset, soft iron, rmse and a positive finite field,
//     and a symmetric soft-iron matrix; apply() on it gives finite output for a finite sample.
#include <cmath>
#include <cstring>
#include <vector>

#include "fuzz_entry.hpp"
#include "magcal/fit.hpp"

namespace {

constexpr std::size_t kMaxSamples = 600;  // more only slows the fuzzer: the code paths are the same
constexpr double kCountScale = 0.05;  // µT per int16 count: ±1638 µT covers any plausible sensor
// Symmetry tolerance relative to the largest entry: a few ulps of rounding in a symmetrised matrix.
constexpr double kSymmetryTolerance = 1e-9;

bool all_finite(const magcal::Vec3& v) {
  return std::isfinite(v[0]) && std::isfinite(v[1]) && std::isfinite(v[2]);
}

void check_calibration(const magcal::Calibration& c, std::size_t n) {
  FUZZ_CHECK(c.samples == n);
  FUZZ_CHECK(c.samples_used <= n);
  for (std::size_t index : c.outliers) FUZZ_CHECK(index < n);
  FUZZ_CHECK(c.accepted == c.reasons.empty());
  if (c.coverage.cell_count > 0) {
    FUZZ_CHECK(c.coverage.cell_counts.size() == static_cast<std::size_t>(c.coverage.cell_count));
  }
  if (!c.accepted) return;
  FUZZ_CHECK(all_finite(c.offset));
  double largest = 0.0;
  for (const auto& row : c.soft_iron) {
    FUZZ_CHECK(all_finite(row));
    for (double v : row) largest = std::fmax(largest, std::fabs(v));
  }
  for (int r = 0; r < 3; ++r)
    for (int k = 0; k < 3; ++k)
      FUZZ_CHECK(std::fabs(c.soft_iron[r][k] - c.soft_iron[k][r]) <= kSymmetryTolerance * largest);
  FUZZ_CHECK(std::isfinite(c.field_strength) && c.field_strength > 0.0);
  FUZZ_CHECK(std::isfinite(c.rmse) && c.rmse >= 0.0);
  FUZZ_CHECK(all_finite(magcal::apply(c, c.offset)));
}

}  // namespace

extern "C" int MAGCAL_FUZZ_ENTRY(const uint8_t* data, std::size_t size) {
  if (size < 1) return 0;
  const uint8_t selector = data[0];
  ++data;
  --size;
  magcal::FitRequest request;
  request.model = static_cast<magcal::Model>(selector & 0x3);
  request.unit = static_cast<magcal::Unit>(((selector >> 2) & 0x7) % 5);
  request.options.robust = (selector & 0x20) != 0;
  bool valid_option = true;
  if (selector & 0x40) {
    if (size < sizeof(double)) return 0;
    double reference;
    std::memcpy(&reference, data, sizeof reference);
    data += sizeof reference;
    size -= sizeof reference;
    request.options.reference_field = reference;
    valid_option = std::isfinite(reference) && reference > 0.0;
  }

  std::vector<magcal::Vec3> samples;
  bool finite = true;
  if (selector & 0x80) {
    const std::size_t n = std::min(size / (3 * sizeof(double)), kMaxSamples);
    samples.resize(n);
    if (n > 0) std::memcpy(samples.data(), data, n * sizeof(magcal::Vec3));
    for (const auto& s : samples) finite = finite && all_finite(s);
  } else {
    const std::size_t n = std::min(size / (3 * sizeof(int16_t)), kMaxSamples);
    samples.resize(n);
    for (std::size_t i = 0; i < n; ++i) {
      for (std::size_t k = 0; k < 3; ++k) {
        int16_t count;
        std::memcpy(&count, data + (3 * i + k) * sizeof count, sizeof count);
        samples[i][k] = count * kCountScale;
      }
    }
  }
  request.samples = samples;

  const magcal::FitResult result = magcal::fit(request);
  if (const auto* error = std::get_if<magcal::FitError>(&result)) {
    if (finite && valid_option) {
      FUZZ_CHECK(error->code != magcal::FitErrorCode::non_finite);
      FUZZ_CHECK(error->code != magcal::FitErrorCode::invalid_option);
    }
    if (error->index) FUZZ_CHECK(*error->index < samples.size());
    return 0;
  }
  FUZZ_CHECK(finite && valid_option);  // non-finite input must never produce a calibration
  check_calibration(std::get<magcal::Calibration>(result), samples.size());
  return 0;
}
