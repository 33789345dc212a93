// The route table against the OpenAPI document (both directions), and path matching.
#include <gtest/gtest.h>

#include <algorithm>
#include <set>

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

TEST(Routes, AccessIsDeclaredPerRoute) {
  for (const Route& r : routes()) {
    if (r.path == "/healthz" || r.path == "/readyz")
      EXPECT_EQ(r.access, Access::open) << r.path;
    else if (r.method == "GET")
      EXPECT_EQ(r.access, Access::read) << r.path;
    else if (r.method == "POST")
      EXPECT_EQ(r.access, Access::write) << r.path;
    else
      EXPECT_EQ(r.access, Access::admin) << r.method << " " << r.path;
  }
}

}  // namespace
}  // namespace magcal::api
