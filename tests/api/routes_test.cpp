// The route table against the OpenAPI document (both directions), and path matching.
#include <gtest/gtest.h>

#include <algorithm>
#include <set>
#include <stdexcept>

#include <nlohmann/json.hpp>

#include "magcal/api/routes.hpp"
#include "magcal/api/service.hpp"

namespace magcal::api {
namespace {

std::string lower(std::string_view s) {
  std::string out(s);
  std::transform(out.begin(), out.end(), out.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return out;
}

TEST(OpenApi, IsOpenApi31) {
  auto doc = nlohmann::json::parse(openapi_document());
  EXPECT_EQ(doc["openapi"], "3.1.0");
  EXPECT_TRUE(doc["paths"].is_object());
}

TEST(OpenApi, EveryRouteIsDocumentedAndEveryDocumentedRouteExists) {
  auto doc = nlohmann::json::parse(openapi_document());
  std::set<std::pair<std::string, std::string>> documented, served;
  for (auto& [path, item] : doc["paths"].items())
    for (auto& [method, op] : item.items())
      if (method == "get" || method == "post" || method == "put" || method == "delete" ||
          method == "patch")
        documented.insert({path, method});
  for (const Route& r : routes()) served.insert({std::string(r.path), lower(r.method)});
  for (const auto& s : served)
    EXPECT_TRUE(documented.count(s)) << "undocumented: " << s.second << " " << s.first;
  for (const auto& d : documented)
    EXPECT_TRUE(served.count(d)) << "documented but not served: " << d.second << " " << d.first;
}

TEST(OpenApi, PathParametersAreDeclared) {
  auto doc = nlohmann::json::parse(openapi_document());
  for (const Route& r : routes()) {
    const auto& op = doc["paths"][std::string(r.path)][lower(r.method)];
    std::string path(r.path);
    for (std::size_t open = path.find('{'); open != std::string::npos;
         open = path.find('{', open + 1)) {
      const std::string name = path.substr(open + 1, path.find('}', open) - open - 1);
      bool declared = false;
      for (const auto& p : op.value("parameters", nlohmann::json::array()))
        declared = declared || (p["in"] == "path" && p["name"] == name);
      EXPECT_TRUE(declared) << r.method << " " << r.path << " lacks " << name;
    }
  }
}

// The query parameters each route accepts are declared once, in the table; the document lists
// the same names (both directions).
TEST(OpenApi, QueryParametersAreTheTablesBothWays) {
  auto doc = nlohmann::json::parse(openapi_document());
  for (const Route& r : routes()) {
    const auto& op = doc["paths"][std::string(r.path)][lower(r.method)];
    std::set<std::string> documented, declared;
    for (const auto& p : op.value("parameters", nlohmann::json::array()))
      if (p["in"] == "query") documented.insert(p["name"].get<std::string>());
    for (const QueryParam& q : r.query) declared.insert(std::string(q.name));
    EXPECT_EQ(declared, documented) << r.method << " " << r.path;
  }
}

const Route& route_of(RouteId id) {
  for (const Route& r : routes())
    if (r.id == id) return r;
  throw std::logic_error("no such route");
}

TEST(Routes, QueryCheckRefusesWhatTheRouteDoesNotDeclare) {
  const Route& upload = route_of(RouteId::device_batches_post);
  EXPECT_FALSE(check_query(upload, {}, BodyKind::csv));
  EXPECT_FALSE(check_query(upload, {{"unit", "counts"}, {"recorded_at", "x"}}, BodyKind::csv));

  std::optional<Problem> p = check_query(upload, {{"units", "counts"}}, BodyKind::csv);
  ASSERT_TRUE(p);
  EXPECT_EQ(p->status, 400);
  EXPECT_EQ(p->slug, "unknown-parameter");
  EXPECT_NE(p->detail.find("'units'"), std::string::npos) << p->detail;
  for (const QueryParam& q : upload.query)
    EXPECT_NE(p->detail.find(q.name), std::string::npos) << p->detail;

  p = check_query(upload, {{"unit", "uT"}, {"unit", "counts"}}, BodyKind::csv);
  ASSERT_TRUE(p);
  EXPECT_EQ(p->slug, "invalid-parameter");
  EXPECT_NE(p->detail.find("twice"), std::string::npos) << p->detail;

  // A JSON body carries the sample settings itself: the query form would be ignored.
  p = check_query(upload, {{"unit", "counts"}}, BodyKind::json);
  ASSERT_TRUE(p);
  EXPECT_EQ(p->slug, "invalid-parameter");

  const Route& history = route_of(RouteId::device_calibrations);
  EXPECT_FALSE(check_query(history, {{"limit", "5"}, {"cursor", "abc"}}, std::nullopt));
  p = check_query(route_of(RouteId::healthz), {{"x", ""}}, std::nullopt);
  ASSERT_TRUE(p);
  EXPECT_EQ(p->slug, "unknown-parameter");
  EXPECT_NE(p->detail.find("takes no query parameters"), std::string::npos) << p->detail;
}

TEST(Routes, MatchTemplates) {
  PathParams p;
  EXPECT_TRUE(match_template("/v1/devices/{device_id}/batches/{batch_id}/samples",
                             "/v1/devices/imu-07/batches/42/samples", &p));
  EXPECT_EQ(p.device_id, "imu-07");
  EXPECT_EQ(p.batch_id, "42");
  EXPECT_TRUE(match_template("/healthz", "/healthz", &p));
  EXPECT_FALSE(match_template("/healthz", "/healthz/", &p));
  EXPECT_FALSE(
      match_template("/v1/devices/{device_id}/calibration", "/v1/devices//calibration", &p));
  EXPECT_FALSE(
      match_template("/v1/devices/{device_id}/calibration", "/v1/devices/a/calibration/x", &p));
  EXPECT_FALSE(match_template("/v1/devices/{device_id}/calibration", "/v1/devices/a", &p));
  EXPECT_FALSE(match_template("/v1/devices", "/", &p));
}

TEST(Routes, MethodMatchingAndAllow) {
  RouteMatch m = match_route("GET", "/v1/suits/s1");
  ASSERT_NE(m.route, nullptr);
  EXPECT_EQ(m.route->id, RouteId::suit_get);
  EXPECT_EQ(m.params.suit_id, "s1");
  m = match_route("POST", "/v1/suits/s1");
  EXPECT_EQ(m.route, nullptr);
  std::set<std::string_view> allowed(m.allowed.begin(), m.allowed.end());
  EXPECT_EQ(allowed, (std::set<std::string_view>{"GET", "PUT", "DELETE"}));
  m = match_route("HEAD", "/v1/devices");
  ASSERT_NE(m.route, nullptr);
  EXPECT_EQ(m.route->id, RouteId::devices);
  m = match_route("GET", "/v1/nothing");
  EXPECT_EQ(m.route, nullptr);
  EXPECT_TRUE(m.allowed.empty());
}

// The role each route requires is declared once, in the table; the document states it as the
// operation's `security` (OpenAPI 3.1 role names): [] for open routes, [{"bearer": [role]}] else.
TEST(OpenApi, SecurityNamesTheRoleEachRouteRequires) {
  auto doc = nlohmann::json::parse(openapi_document());
  ASSERT_TRUE(doc["components"]["securitySchemes"].contains("bearer"));
  for (const Route& r : routes()) {
    const auto& op = doc["paths"][std::string(r.path)][lower(r.method)];
    ASSERT_TRUE(op.contains("security")) << r.method << " " << r.path;
    const nlohmann::json expected =
        r.access == auth::Role::open
            ? nlohmann::json::array()
            : nlohmann::json::array({{{"bearer", {std::string(auth::to_string(r.access))}}}});
    EXPECT_EQ(op["security"], expected) << r.method << " " << r.path;
  }
}

// The refusals the access check makes are documented where it makes them: 401 and 403 on every
// operation whose route requires a role, and on no open one (they never answer 401/403). 431
// (header limits, answered before routing) on every operation; 429 (the nginx front's rate limit,
// which spares /healthz only) on every other.
TEST(OpenApi, ResponsesDocumentTheRefusalsEachRouteCanGet) {
  auto doc = nlohmann::json::parse(openapi_document());
  for (const Route& r : routes()) {
    const auto& responses = doc["paths"][std::string(r.path)][lower(r.method)]["responses"];
    const bool secured = r.access != auth::Role::open;
    EXPECT_EQ(responses.contains("401"), secured) << r.method << " " << r.path;
    EXPECT_EQ(responses.contains("403"), secured) << r.method << " " << r.path;
    EXPECT_TRUE(responses.contains("431")) << r.method << " " << r.path;
    EXPECT_EQ(responses.contains("429"), std::string_view(r.path) != "/healthz")
        << r.method << " " << r.path;
  }
}

TEST(Routes, ApiNamespaceIsTheTemplatesFirstSegments) {
  for (const Route& r : routes()) EXPECT_TRUE(is_api_path(r.path)) << r.path;
  EXPECT_TRUE(is_api_path("/v1"));
  EXPECT_TRUE(is_api_path("/v1/nothing/here"));
  EXPECT_FALSE(is_api_path("/"));
  EXPECT_FALSE(is_api_path("/index.html"));
  EXPECT_FALSE(is_api_path("/assets/app.js"));
  EXPECT_FALSE(is_api_path("/v1x"));
  EXPECT_FALSE(is_api_path(""));
}

}  // namespace
}  // namespace magcal::api
