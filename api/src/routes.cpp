// routes.cpp — the route table, the API namespace derived from it, and template matching.
#include "magcal/api/routes.hpp"

#include <algorithm>

namespace magcal::api {
namespace {

using auth::Role;

// The sample settings of a text/csv body; a JSON body carries them as fields.
constexpr QueryParam kFitQuery[] = {
    {"unit", true}, {"model", true}, {"reference_field", true}, {"accel_convention", true}};
constexpr QueryParam kUploadQuery[] = {{"unit", true},
                                       {"model", true},
                                       {"reference_field", true},
                                       {"accel_convention", true},
                                       {"recorded_at", true},
                                       {"temperature_c", true}};
constexpr QueryParam kCalibrationQuery[] = {{"at"}, {"policy"}, {"temperature_c"}};
constexpr QueryParam kPageQuery[] = {{"limit"}, {"cursor"}};
constexpr QueryParam kDriftQuery[] = {
    {"since"}, {"until"}, {"last"}, {"max_age"}, {"temperature_c"}};
// The exporter's options (magcal/export.hpp ExportOptions), the frame and, for one device, the
// selection of GET …/calibration.
constexpr QueryParam kDeviceExportQuery[] = {{"target"},
                                             {"frame"},
                                             {"at"},
                                             {"policy"},
                                             {"temperature_c"},
                                             {"instance"},
                                             {"device_id_param"},
                                             {"counts_per_ut"},
                                             {"mavlink_system_id"},
                                             {"mavlink_component_id"}};
constexpr QueryParam kSuitExportQuery[] = {{"target"},
                                           {"frame"},
                                           {"instance"},
                                           {"counts_per_ut"},
                                           {"mavlink_system_id"},
                                           {"mavlink_component_id"},
                                           {"skip_uncalibrated"}};
constexpr QueryParam kSuitCalibrationQuery[] = {{"max_age"}, {"temperature_c"}};

constexpr Route kRoutes[] = {
    {RouteId::healthz, "GET", "/healthz", Role::open, false, {}},
    {RouteId::readyz, "GET", "/readyz", Role::open, false, {}},
    {RouteId::metrics, "GET", "/metrics", Role::read, false, {}},
    {RouteId::openapi, "GET", "/v1/openapi.json", Role::read, false, {}},
    {RouteId::fit, "POST", "/v1/fit", Role::write, true, kFitQuery},
    {RouteId::devices, "GET", "/v1/devices", Role::read, false, kPageQuery},
    {RouteId::device_batches_post, "POST", "/v1/devices/{device_id}/batches", Role::write, true,
     kUploadQuery},
    {RouteId::device_calibration, "GET", "/v1/devices/{device_id}/calibration", Role::read, false,
     kCalibrationQuery},
    {RouteId::device_calibration_export, "GET", "/v1/devices/{device_id}/calibration/export",
     Role::read, false, kDeviceExportQuery},
    {RouteId::device_calibrations, "GET", "/v1/devices/{device_id}/calibrations", Role::read, false,
     kPageQuery},
    {RouteId::batch_samples,
     "GET",
     "/v1/devices/{device_id}/batches/{batch_id}/samples",
     Role::read,
     false,
     {}},
    {RouteId::device_drift, "GET", "/v1/devices/{device_id}/drift", Role::read, false, kDriftQuery},
    {RouteId::device_thermal, "GET", "/v1/devices/{device_id}/thermal", Role::read, false, {}},
    {RouteId::suits, "GET", "/v1/suits", Role::read, false, {}},
    {RouteId::suit_put, "PUT", "/v1/suits/{suit_id}", Role::admin, true, {}},
    {RouteId::suit_get, "GET", "/v1/suits/{suit_id}", Role::read, false, {}},
    {RouteId::suit_delete, "DELETE", "/v1/suits/{suit_id}", Role::admin, false, {}},
    {RouteId::suit_calibration, "GET", "/v1/suits/{suit_id}/calibration", Role::read, false,
     kSuitCalibrationQuery},
    {RouteId::suit_calibration_export, "GET", "/v1/suits/{suit_id}/calibration/export", Role::read,
     false, kSuitExportQuery},
    {RouteId::suit_batches_post, "POST", "/v1/suits/{suit_id}/batches", Role::write, true, {}},
};

// Longest stretch of a client's parameter name quoted back in a problem detail.
constexpr std::size_t kMaxQuotedName = 64;

std::string accepted_list(const Route& route) {
  if (route.query.empty()) return "this route takes no query parameters";
  std::string list = "accepted: ";
  for (std::size_t i = 0; i < route.query.size(); ++i) {
    if (i > 0) list += ", ";
    list += route.query[i].name;
  }
  return list;
}

std::string_view next_segment(std::string_view* rest) {
  std::size_t end = rest->find('/');
  std::string_view seg = rest->substr(0, end);
  *rest = end == std::string_view::npos ? std::string_view{} : rest->substr(end + 1);
  return seg;
}

}  // namespace

std::span<const Route> routes() { return kRoutes; }

bool is_api_path(std::string_view path) {
  if (path.empty() || path[0] != '/') return false;
  path.remove_prefix(1);
  const std::string_view first = next_segment(&path);
  for (const Route& route : kRoutes) {
    std::string_view templ = route.path.substr(1);
    if (next_segment(&templ) == first) return true;
  }
  return false;
}

bool match_template(std::string_view templ, std::string_view path, PathParams* params) {
  if (templ.empty() || path.empty() || templ[0] != '/' || path[0] != '/') return false;
  templ.remove_prefix(1);
  path.remove_prefix(1);
  PathParams found;
  while (!templ.empty() && !path.empty()) {
    const bool path_has_more = path.find('/') != std::string_view::npos;
    std::string_view t = next_segment(&templ);
    std::string_view p = next_segment(&path);
    if (p.empty()) return false;                      // "//"
    if (path_has_more && path.empty()) return false;  // trailing '/'
    if (t.size() > 2 && t.front() == '{' && t.back() == '}') {
      std::string_view name = t.substr(1, t.size() - 2);
      if (name == "device_id")
        found.device_id = p;
      else if (name == "suit_id")
        found.suit_id = p;
      else if (name == "batch_id")
        found.batch_id = p;
    } else if (t != p) {
      return false;
    }
  }
  if (!templ.empty() || !path.empty()) return false;
  *params = std::move(found);
  return true;
}

RouteMatch match_route(std::string_view method, std::string_view path) {
  if (method == "HEAD") method = "GET";
  RouteMatch match;
  for (const Route& route : kRoutes) {
    PathParams params;
    if (!match_template(route.path, path, &params)) continue;
    if (match.path_template.empty()) match.path_template = route.path;
    if (std::find(match.allowed.begin(), match.allowed.end(), route.method) == match.allowed.end())
      match.allowed.push_back(route.method);
    if (route.method == method && match.route == nullptr) {
      match.route = &route;
      match.params = std::move(params);
    }
  }
  return match;
}

std::optional<Problem> check_query(const Route& route, const Query& query,
                                   std::optional<BodyKind> body) {
  for (auto it = query.begin(); it != query.end(); it = query.upper_bound(it->first)) {
    const std::string& name = it->first;
    std::string quoted(1, '\'');  // built by appends: GCC 12 misreports "'" + s (-Wrestrict)
    quoted.append(name, 0, kMaxQuotedName).push_back('\'');
    const auto declared = std::find_if(route.query.begin(), route.query.end(),
                                       [&](const QueryParam& p) { return p.name == name; });
    if (declared == route.query.end())
      return Problem{400, "unknown-parameter",
                     "unknown query parameter " + quoted + "; " + accepted_list(route)};
    if (query.count(name) > 1)
      return Problem{400, "invalid-parameter", "query parameter " + quoted + " is given twice"};
    if (declared->csv_body_only && body == BodyKind::json)
      return Problem{400, "invalid-parameter",
                     "query parameter " + quoted +
                         " is for text/csv bodies; a JSON body carries it as a field"};
  }
  return std::nullopt;
}

}  // namespace magcal::api
