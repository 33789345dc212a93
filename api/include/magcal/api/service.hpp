// magcal/api/service.hpp — what each route does, free of any HTTP library.
//
// The HTTP glue (http_server.cpp) matches the route, checks access and the query parameters, and
// hands an ApiRequest to Service::handle(); the Reply it gets back is written as is. Handlers never
// throw for client mistakes: they return a Reply built from a Problem. Nothing here serialises
// requests: the only shared state is the caches and the metrics (all briefly locked),
// and storage does its own group commit.
//
// The handlers live in one file per job (api/src): devices.cpp (fit, device upload, current
// calibration, history, samples, device list), suits.cpp (suit definitions, suit calibration,
// suit upload), drift.cpp (the drift report and the drift verdict of an upload), operations.cpp
// (health, readiness, metrics, the OpenAPI document); both uploads run the one pipeline of
// upload.hpp.
#pragma once

#include <atomic>
#include <cstdint>
#include <mutex>
#include <optional>
#include <set>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "magcal/api/calibration_cache.hpp"
#include "magcal/api/drift_point_cache.hpp"
#include "magcal/api/metrics.hpp"
#include "magcal/api/problem.hpp"
#include "magcal/api/requests.hpp"
#include "magcal/api/routes.hpp"
#include "magcal/storage.hpp"

namespace magcal::api {

struct ApiRequest {
  std::string_view method;
  std::string_view path;
  const Query* query = nullptr;
  std::string_view body;
  std::string_view content_type;
  std::string_view accept;
  std::string_view if_none_match;
  std::vector<std::string_view> idempotency_keys;  // every Idempotency-Key header value
  PathParams params;
};

struct Reply {
  int status = 200;
  std::string content_type = "application/json";
  std::string body;
  std::vector<std::pair<std::string, std::string>> headers;
  std::optional<Problem> problem;  // set for error replies: the glue renders it with the request id
};

Reply problem_reply(Problem problem);

struct ServiceOptions {
  // Default staleness age for the drift route when the client gives no max_age (unset: none).
  std::optional<double> default_max_age_s;
};

// What the route handlers share: the database, the metrics, the current-calibration cache, the
// drift points of stored calibrations and the options. One per Service; the handlers (devices,
// suits, drift, operations) take it by reference.
struct ServiceContext {
  ServiceContext(storage::Database& database, Metrics& counters, ServiceOptions service_options)
      : db(database), metrics(counters), options(std::move(service_options)) {}
  storage::Database& db;
  Metrics& metrics;
  ServiceOptions options;
  CalibrationCache cache;
  DriftPointCache drift_points;  // of stored calibrations: immutable, never invalidated
  std::atomic<bool> ready{false};
  // Idempotency keys whose first upload is running in this process (scope + '\n' + key), and
  // when expired keys were last swept (api/src/idempotency.cpp).
  std::mutex keys_mutex;
  std::set<std::string> keys_in_flight;
  std::atomic<int64_t> last_key_sweep_us{0};
};

class Service {
 public:
  // Registers with db's change listener (the calibration cache hears of every process's
  // writes); the destructor unregisters, so db may outlive the service.
  Service(storage::Database& db, Metrics& metrics, ServiceOptions options = {});
  ~Service();
  Service(const Service&) = delete;
  Service& operator=(const Service&) = delete;

  // Runs the route's handler. Takes the matched route and the request; returns the reply.
  // Throws only std::bad_alloc (the glue maps any exception to a 500 problem).
  Reply handle(const Route& route, const ApiRequest& request);

  // Readiness (GET /readyz): false before the database is open and once shutdown has begun.
  void set_ready(bool ready) { context_.ready.store(ready); }
  bool ready() const { return context_.ready.load(); }

 private:
  ServiceContext context_;
};

// The embedded api/openapi.json (generated at build time).
std::string_view openapi_document();

}  // namespace magcal::api
