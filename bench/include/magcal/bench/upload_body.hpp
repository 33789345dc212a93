// magcal/bench/upload_body.hpp — the upload body both HTTP-side benchmarks send or parse.
//
// A full-sphere recording of a plausible sensor: offset (12, −25, 8) µT, axis gains
// 1.06/0.94/1.01, |h| = 50 µT, σ = 0.4 µT — the kind of batch a capture client uploads —
// rendered by nlohmann dump() (shortest round-trip doubles): ≈ 58 KB per 1,000 samples.
// Seeded: the same (samples, seed) always gives the same bytes.
#pragma once

#include <cmath>
#include <random>
#include <string>

#include <nlohmann/json.hpp>

namespace magcal::bench {

inline std::string upload_body(int samples, unsigned seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> gauss(0.0, 1.0);
  nlohmann::json arr = nlohmann::json::array();
  for (int i = 0; i < samples; ++i) {
    double x = gauss(rng), y = gauss(rng), z = gauss(rng);
    const double n = std::sqrt(x * x + y * y + z * z);
    x = 50.0 * x / n;
    y = 50.0 * y / n;
    z = 50.0 * z / n;
    arr.push_back({1.06 * x + 12.0 + 0.4 * gauss(rng), 0.94 * y - 25.0 + 0.4 * gauss(rng),
                   1.01 * z + 8.0 + 0.4 * gauss(rng)});
  }
  return nlohmann::json{{"unit", "uT"}, {"samples", arr}}.dump();
}

}  // namespace magcal::bench
