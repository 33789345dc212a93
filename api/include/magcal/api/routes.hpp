// magcal/api/routes.hpp — the route table: every route magcald serves, in one place.
//
// The dispatcher (http_server.cpp) matches a request path against these templates, answers 405
// with Allow when the path exists under another method, and checks `access` before calling the
// handler — the single place where a route declares the role it needs (issue 5 plugs its token
// check in there; see HttpOptions::authorize). tests/api compares this table with
// api/openapi.json in both directions.
#pragma once

#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

namespace magcal::api {

// Who may call a route once tokens are configured (ordered: open < read < write < admin).
enum class Access { open, read, write, admin };
std::string_view to_string(Access access);

enum class RouteId {
  healthz,
  readyz,
  metrics,
  openapi,
  fit,
  devices,
  device_batches_post,
  device_calibration,
  device_calibrations,
  batch_samples,
  device_drift,
  suits,
  suit_put,
  suit_get,
  suit_delete,
  suit_calibration,
  suit_batches_post,
};

struct Route {
  RouteId id;
  std::string_view method;  // "GET", "POST", "PUT", "DELETE" (GET also answers HEAD)
  std::string_view path;    // template, e.g. "/v1/devices/{device_id}/calibration"
  Access access;
  bool has_body;  // POST/PUT with a JSON (or CSV) body
};

std::span<const Route> routes();

struct PathParams {
  std::string device_id, suit_id, batch_id;
};

// Matches a concrete path against one template; fills the {placeholders}. Segments must be
// non-empty; placeholders match any one segment (validated by the handler, so a bad id is a 400,
// not a 404).
bool match_template(std::string_view templ, std::string_view path, PathParams* params);

struct RouteMatch {
  const Route* route = nullptr;  // set when path and method match
  PathParams params;
  std::string_view path_template;         // the template the path matched (any method), else empty
  std::vector<std::string_view> allowed;  // methods the path answers to (for 405 Allow)
};
// `method` HEAD is treated as GET.
RouteMatch match_route(std::string_view method, std::string_view path);

}  // namespace magcal::api
