// magcal/latency.hpp — the one latency summary of the load test (tests/load) and the load
// benchmark (bench/load), so that their figures mean the same and can be compared.
//
// Percentile: the nearest-rank definition — the p-quantile of n samples is the smallest sample
// with at least ⌈p·n⌉ samples at or below it, i.e. sorted[⌈p·n⌉ − 1] (p in (0, 1]). It is always
// a latency that was observed (no interpolation), p = 1 is the maximum, and p99 of 100 samples is
// the 99th smallest. For p·n < 1 it is the minimum.
#pragma once

#include <algorithm>
#include <cassert>
#include <cmath>
#include <cstddef>
#include <vector>

namespace magcal::test {

// Takes samples sorted ascending (not empty) and p in (0, 1]; returns the nearest-rank quantile.
inline double percentile(const std::vector<double>& sorted, double p) {
  assert(!sorted.empty() && p > 0.0 && p <= 1.0);
  assert(std::is_sorted(sorted.begin(), sorted.end()));
  const auto rank = static_cast<std::size_t>(std::ceil(p * static_cast<double>(sorted.size())));
  return sorted[std::clamp<std::size_t>(rank, 1, sorted.size()) - 1];
}

struct LatencySummary {
  std::size_t count = 0;
  double p50_ms = 0.0;
  double p99_ms = 0.0;
  double max_ms = 0.0;
};

// Summarises latencies in milliseconds (any order; copied and sorted). All zero when empty.
inline LatencySummary summarize(std::vector<double> ms) {
  LatencySummary s;
  s.count = ms.size();
  if (ms.empty()) return s;
  std::sort(ms.begin(), ms.end());
  s.p50_ms = percentile(ms, 0.50);
  s.p99_ms = percentile(ms, 0.99);
  s.max_ms = ms.back();
  return s;
}

}  // namespace magcal::test
