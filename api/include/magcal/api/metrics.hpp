// magcal/api/metrics.hpp — Prometheus counters and histograms, rendered as text at /metrics.
//
// Labels are route templates, methods and statuses — bounded sets — never device ids or raw
// paths (an unknown path is counted under route="unmatched"). Counters live in maps behind one
// mutex; a request takes it once, for well under a microsecond, so it is no point of contention
// at tens of thousands of requests per second.
#pragma once

#include <array>
#include <cstdint>
#include <map>
#include <mutex>
#include <string>
#include <string_view>
#include <tuple>

namespace magcal::api {

class Metrics {
 public:
  // Upper bounds (seconds) of the request-duration histogram buckets: 0.5 ms … 10 s, covering a
  // cached fetch (~0.1 ms) up to a large fit behind a group commit.
  static constexpr std::array<double, 12> kBuckets = {0.0005, 0.001, 0.0025, 0.005, 0.01, 0.025,
                                                      0.05,   0.1,   0.25,   0.5,   1.0,  10.0};

  void observe_request(std::string_view route, std::string_view method, int status, double seconds);
  void count_fit(std::string_view verdict);  // "accepted" | "refused" | "error"
  void count_db_error();
  std::string render() const;

 private:
  struct Histogram {
    std::array<uint64_t, kBuckets.size()> counts{};
    uint64_t count = 0;
    double sum = 0.0;
  };
  mutable std::mutex mutex_;
  std::map<std::tuple<std::string, std::string, int>, uint64_t> requests_;
  std::map<std::string, Histogram> durations_;
  std::map<std::string, uint64_t> fits_;
  uint64_t db_errors_ = 0;
};

}  // namespace magcal::api
