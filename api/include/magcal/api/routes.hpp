// magcal/api/routes.hpp — the route table: every route magcald serves, in one place.
//
// Each row declares a route's method, path template, the access level it requires (the one
// place that says which token role a route needs: the dispatcher's access check in access.hpp
// reads it, and nothing else decides) and the query parameters it accepts (the dispatcher refuses
// any other with 400 unknown-parameter before the handler runs: a misspelt `?units=` is a
// mistake, never silently ignored). The dispatcher (http_server.cpp) matches a request path
// against these templates, answers 405 with Allow when the path exists under another method, and
// checks access before calling the handler. The paths outside the API namespace (the first
// segments of these templates) are the dashboard's static files.
//
// tests/api compares this table with api/openapi.json in both directions: routes, path and query
// parameters, and the required role (the document's `security`).
#pragma once

#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "magcal/api/problem.hpp"
#include "magcal/api/requests.hpp"
#include "magcal/auth.hpp"

namespace magcal::api {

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
  device_thermal,
  suits,
  suit_put,
  suit_get,
  suit_delete,
  suit_calibration,
  suit_batches_post,
  device_calibration_export,
  suit_calibration_export,
};

// A query parameter a route accepts. `csv_body_only`: a setting that a text/csv body cannot carry
// itself (unit, model, …); a JSON body carries it as a field, so on a JSON body the parameter
// would be ignored and is refused instead.
struct QueryParam {
  std::string_view name;
  bool csv_body_only = false;
};

struct Route {
  RouteId id;
  std::string_view method;            // "GET", "POST", "PUT", "DELETE" (GET also answers HEAD)
  std::string_view path;              // template, e.g. "/v1/devices/{device_id}/calibration"
  auth::Role access;                  // open: no token needed even when tokens are configured
  bool has_body;                      // POST/PUT with a JSON (or CSV) body
  std::span<const QueryParam> query;  // every query parameter the route accepts; others → 400
};

std::span<const Route> routes();

// True for paths in the API's namespace: the first segment is the first segment of some route
// template ("/v1/…", "/healthz", …). GET paths outside it are the dashboard's static files; a
// path inside it that matches no route is a 404 problem, never a file.
bool is_api_path(std::string_view path);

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

// The query-string check of one request to `route`.
//   takes    the route, the parsed query parameters and the kind of body (nullopt: none or not
//            one the route reads);
//   returns  nullopt when every parameter is declared by the route and given once; else the 400
//            problem naming the parameter — `unknown-parameter` (with the accepted ones listed)
//            for a name the route does not declare, `invalid-parameter` for one given twice or a
//            text/csv-only setting sent with a JSON body.
std::optional<Problem> check_query(const Route& route, const Query& query,
                                   std::optional<BodyKind> body);

}  // namespace magcal::api
