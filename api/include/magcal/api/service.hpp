// magcal/api/service.hpp — what each route does, free of any HTTP library.
//
// The HTTP glue (http_server.cpp) matches the route, checks access, and hands an ApiRequest to
// Service::handle(); the Reply it gets back is written as is. Handlers never throw for client
// mistakes: they return a Reply built from a Problem. Nothing here serialises requests: the only
// shared state is the calibration cache and the metrics (both briefly locked), and storage does
// its own group commit.
#pragma once

#include <atomic>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "magcal/api/calibration_cache.hpp"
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
  void set_ready(bool ready) { ready_.store(ready); }
  bool ready() const { return ready_.load(); }

 private:
  Reply healthz();
  Reply readyz();
  Reply metrics_text();
  Reply openapi();
  Reply fit(const ApiRequest& request);
  Reply devices();
  Reply upload_batch(const ApiRequest& request);
  Reply calibration(const ApiRequest& request);
  Reply calibrations(const ApiRequest& request);
  Reply batch_samples(const ApiRequest& request);
  Reply drift(const ApiRequest& request);
  Reply suits();
  Reply suit_put(const ApiRequest& request);
  Reply suit_get(const ApiRequest& request);
  Reply suit_delete(const ApiRequest& request);
  Reply suit_calibration(const ApiRequest& request);
  Reply suit_upload(const ApiRequest& request);

  Reply storage_problem(const storage::Status& status, std::string_view not_found_slug,
                        std::string not_found_detail);
  void count_fit(const FitResult& result);

  storage::Database& db_;
  Metrics& metrics_;
  ServiceOptions options_;
  CalibrationCache cache_;
  std::atomic<bool> ready_{false};
};

// The embedded api/openapi.json (generated at build time).
std::string_view openapi_document();

}  // namespace magcal::api
