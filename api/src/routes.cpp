// routes.cpp — the route table and template matching.
#include "magcal/api/routes.hpp"

#include <algorithm>

namespace magcal::api {
namespace {

constexpr Route kRoutes[] = {
    {RouteId::healthz, "GET", "/healthz", Access::open, false},
    {RouteId::readyz, "GET", "/readyz", Access::open, false},
    {RouteId::metrics, "GET", "/metrics", Access::read, false},
    {RouteId::openapi, "GET", "/v1/openapi.json", Access::read, false},
    {RouteId::fit, "POST", "/v1/fit", Access::write, true},
    {RouteId::devices, "GET", "/v1/devices", Access::read, false},
    {RouteId::device_batches_post, "POST", "/v1/devices/{device_id}/batches", Access::write, true},
    {RouteId::device_calibration, "GET", "/v1/devices/{device_id}/calibration", Access::read,
     false},
    {RouteId::device_calibrations, "GET", "/v1/devices/{device_id}/calibrations", Access::read,
     false},
    {RouteId::batch_samples, "GET", "/v1/devices/{device_id}/batches/{batch_id}/samples",
     Access::read, false},
    {RouteId::device_drift, "GET", "/v1/devices/{device_id}/drift", Access::read, false},
    {RouteId::suits, "GET", "/v1/suits", Access::read, false},
    {RouteId::suit_put, "PUT", "/v1/suits/{suit_id}", Access::admin, true},
    {RouteId::suit_get, "GET", "/v1/suits/{suit_id}", Access::read, false},
    {RouteId::suit_delete, "DELETE", "/v1/suits/{suit_id}", Access::admin, false},
    {RouteId::suit_calibration, "GET", "/v1/suits/{suit_id}/calibration", Access::read, false},
    {RouteId::suit_batches_post, "POST", "/v1/suits/{suit_id}/batches", Access::write, true},
};

std::string_view next_segment(std::string_view* rest) {
  std::size_t end = rest->find('/');
  std::string_view seg = rest->substr(0, end);
  *rest = end == std::string_view::npos ? std::string_view{} : rest->substr(end + 1);
  return seg;
}

}  // namespace

std::string_view to_string(Access access) {
  switch (access) {
    case Access::open: return "open";
    case Access::read: return "read";
    case Access::write: return "write";
    case Access::admin: return "admin";
  }
  return "admin";
}

std::span<const Route> routes() { return kRoutes; }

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

}  // namespace magcal::api
