// handlers.hpp — the route handlers and the reply helpers they share (private to api/src).
//
// One handler per route, grouped by job: operations.cpp, devices.cpp, suits.cpp, drift.cpp,
// exports.cpp. Each
// takes the ServiceContext and the request and returns the Reply; Service::handle (service.cpp)
// picks the handler by RouteId. The helpers below are the one place for what every handler
// shares: JSON replies, the invalid-id problem, ETag + 304, storage failures → problems.

#pragma once

#include <chrono>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <variant>

#include <nlohmann/json.hpp>

#include "magcal/api/service.hpp"
#include "magcal/storage.hpp"

namespace magcal::api {

// ---- shared reply helpers (replies.cpp)
// ----------------------------------------------------------

inline int64_t now_us() {
  return std::chrono::duration_cast<std::chrono::microseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

// Compact JSON text; invalid UTF-8 in client strings is replaced, never thrown about.
std::string dump(const nlohmann::json& doc);

// A 2xx reply with a JSON body.
Reply json_reply(int status, std::string body);

// 400 invalid-device-id for a device or suit id outside wire::valid_id's alphabet; `what` names
// the id ("device_id", "suit_id", "device_id 'x'").
Reply invalid_id(std::string_view what);

// Adds the strong ETag (and Cache-Control: no-cache) to a 200 reply, and turns it into a bodiless
// 304 when If-None-Match lists that ETag.
Reply with_etag(Reply reply, const std::string& etag, std::string_view if_none_match);

// A storage failure → its problem (problem_from_storage); database errors are counted in
// /metrics and logged on stderr with storage's message, which never reaches the client.
Problem storage_failure(ServiceContext& context, const storage::Status& status,
                        std::string_view not_found_slug = "not-found",
                        std::string not_found_detail = "");

// 404 unknown-device for a device that never uploaded (asked when a first page or window came back
// empty, so an unknown device is told apart from one with nothing in the window); else nullopt.
std::optional<Reply> unknown_device(ServiceContext& context, const std::string& device_id);

// Counts one fit outcome in /metrics: accepted / refused by the calibration's verdict, error when
// there is no calibration (nullptr: the fit failed).
void count_fit(ServiceContext& context, const Calibration* calibration);

// One JSON line on stderr for events that are not requests (storage failures). One write(2).
void log_event(std::string_view event, std::string_view message);

// The stored calibration document (written by us; nullopt means a damaged row). For the routes
// that need the calibration's numbers only (summaries, drift points).
std::optional<Calibration> stored_calibration(const storage::CalibrationRow& row);

// The whole stored document read back: the calibration and its alignment block (nullopt for a
// magnetometer-only batch).
struct StoredDocument {
  Calibration calibration;
  std::optional<Alignment> alignment;
};
// Reads `row`'s document whole, for every route that serves or applies it together with its
// alignment (the suit calibration, the exports, a compensated fetch).
//   returns  the document, or — when the calibration or its alignment block does not read back —
//            503 unavailable naming the device. We wrote the document, so a part that does not
//            parse is a server-side fault: it is logged (event stored_document_unreadable, with the
//            parser's message) and never silently dropped, since an answer without the alignment
//            would read as a magnetometer-only batch.
std::variant<StoredDocument, Problem> read_stored_document(const storage::CalibrationRow& row);

// ---- handlers
// ------------------------------------------------------------------------------------

namespace operations {
Reply healthz();
Reply readyz(ServiceContext& context);
Reply metrics(ServiceContext& context);
Reply openapi();
}  // namespace operations

namespace devices {
Reply fit(ServiceContext& context, const ApiRequest& request);
Reply upload(ServiceContext& context, const ApiRequest& request);
Reply calibration(ServiceContext& context, const ApiRequest& request);
Reply history(ServiceContext& context, const ApiRequest& request);
Reply samples(ServiceContext& context, const ApiRequest& request);
Reply list(ServiceContext& context, const ApiRequest& request);
}  // namespace devices

namespace suits {
Reply list(ServiceContext& context);
Reply put(ServiceContext& context, const ApiRequest& request);
Reply get(ServiceContext& context, const ApiRequest& request);
Reply remove(ServiceContext& context, const ApiRequest& request);
Reply calibration(ServiceContext& context, const ApiRequest& request);
Reply upload(ServiceContext& context, const ApiRequest& request);
}  // namespace suits

namespace drift {
Reply report(ServiceContext& context, const ApiRequest& request);
Reply thermal(ServiceContext& context, const ApiRequest& request);
}  // namespace drift

namespace exports {
Reply device(ServiceContext& context, const ApiRequest& request);
Reply suit(ServiceContext& context, const ApiRequest& request);
}  // namespace exports

}  // namespace magcal::api
