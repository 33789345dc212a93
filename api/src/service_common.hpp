// service_common.hpp — helpers shared by the service's translation units (private to api/src).
#pragma once

#include <chrono>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>

#include <nlohmann/json.hpp>

#include "magcal/api/service.hpp"
#include "magcal/drift.hpp"
#include "magcal/storage.hpp"

namespace magcal::api::detail {

inline int64_t now_us() {
  return std::chrono::duration_cast<std::chrono::microseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

// Compact JSON text; invalid UTF-8 in client strings is replaced, never thrown about.
inline std::string dump(const nlohmann::json& doc) {
  return doc.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
}

inline Reply json_reply(int status, std::string body) {
  Reply r;
  r.status = status;
  r.body = std::move(body);
  return r;
}

// One JSON line on stderr for events that are not requests (storage failures). One write(2).
void log_event(std::string_view event, std::string_view message);

// The stored calibration document (written by us; a parse failure means a damaged row).
std::optional<Calibration> stored_calibration(const storage::CalibrationRow& row);

nlohmann::json optional_number(const std::optional<double>& v);

// Drift of a new accepted calibration against the device's current one (`previous`, may be
// absent). Returns the "drift" member of an upload response.
nlohmann::json upload_drift(const std::optional<storage::CalibrationRow>& previous,
                            const Calibration& fitted, int64_t recorded_at_us,
                            std::optional<double> temperature_c);

nlohmann::json drift_report_json(const DriftReport& report);

}  // namespace magcal::api::detail
