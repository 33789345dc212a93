// metrics.cpp — Prometheus text exposition (version 0.0.4) of magcald's counters.
#include "magcal/api/metrics.hpp"

#include <charconv>

namespace magcal::api {
namespace {

// The shortest fixed-point text that reads back as the same double ("0.0005", not %.17g's
// "0.00050000000000000001" nor "5e-04"): bucket labels are matched as text by dashboards and
// alerts. A value too long for fixed notation (never a bucket or a duration sum) falls back to the
// shortest general form.
std::string format_double(double v) {
  char buf[64];
  std::to_chars_result written = std::to_chars(buf, buf + sizeof buf, v, std::chars_format::fixed);
  if (written.ec != std::errc{}) written = std::to_chars(buf, buf + sizeof buf, v);
  return std::string(buf, written.ptr);
}

}  // namespace

void Metrics::observe_request(std::string_view route, std::string_view method, int status,
                              double seconds) {
  std::lock_guard lock(mutex_);
  ++requests_[{std::string(route), std::string(method), status}];
  Histogram& h = durations_[std::string(route)];
  for (std::size_t i = 0; i < kBuckets.size(); ++i)
    if (seconds <= kBuckets[i]) ++h.counts[i];
  ++h.count;
  h.sum += seconds;
}

void Metrics::count_fit(std::string_view verdict) {
  std::lock_guard lock(mutex_);
  ++fits_[std::string(verdict)];
}

void Metrics::count_db_error() {
  std::lock_guard lock(mutex_);
  ++db_errors_;
}

std::string Metrics::render() const {
  std::lock_guard lock(mutex_);
  std::string out;
  out += "# HELP magcald_requests_total HTTP requests by route template, method and status.\n";
  out += "# TYPE magcald_requests_total counter\n";
  for (const auto& [key, count] : requests_) {
    const auto& [route, method, status] = key;
    out += "magcald_requests_total{route=\"" + route + "\",method=\"" + method + "\",status=\"" +
           std::to_string(status) + "\"} " + std::to_string(count) + "\n";
  }
  out +=
      "# HELP magcald_request_duration_seconds Time from request headers read to response "
      "written.\n";
  out += "# TYPE magcald_request_duration_seconds histogram\n";
  for (const auto& [route, h] : durations_) {
    for (std::size_t i = 0; i < kBuckets.size(); ++i) {
      out += "magcald_request_duration_seconds_bucket{route=\"" + route + "\",le=\"" +
             format_double(kBuckets[i]) + "\"} " + std::to_string(h.counts[i]) + "\n";
    }
    out += "magcald_request_duration_seconds_bucket{route=\"" + route + "\",le=\"+Inf\"} " +
           std::to_string(h.count) + "\n";
    out += "magcald_request_duration_seconds_sum{route=\"" + route + "\"} " + format_double(h.sum) +
           "\n";
    out += "magcald_request_duration_seconds_count{route=\"" + route + "\"} " +
           std::to_string(h.count) + "\n";
  }
  out += "# HELP magcald_fits_total Fits run, by verdict (accepted, refused, error).\n";
  out += "# TYPE magcald_fits_total counter\n";
  for (const char* verdict : {"accepted", "refused", "error"}) {
    auto it = fits_.find(verdict);
    out += std::string("magcald_fits_total{verdict=\"") + verdict + "\"} " +
           std::to_string(it == fits_.end() ? 0 : it->second) + "\n";
  }
  out += "# HELP magcald_db_errors_total Database failures (read-only, busy, I/O, corrupt).\n";
  out += "# TYPE magcald_db_errors_total counter\n";
  out += "magcald_db_errors_total " + std::to_string(db_errors_) + "\n";
  return out;
}

}  // namespace magcal::api
