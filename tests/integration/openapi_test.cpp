// openapi_test.cpp — /v1/openapi.json matches the routes the server answers, both ways:
//   * every path + method in the document answers something other than a route-level 404
//     (problem type not-found) or a 405, and never a 5xx;
//   * every route magcald ships (the list below, written independently of the route table) is
//     answered and is in the document — a route that disappears fails here, it is not skipped;
//   * on documented paths, the methods the document does not list answer 405.
// Path parameters are filled with real resources (a device with a batch, a defined suit) so that
// a documented route cannot hide behind a resource-level 404.
#include <algorithm>
#include <regex>
#include <set>

#include "integration_support.hpp"

namespace magcal::itest {
namespace {

// "/v1/devices/{device_id}/batches" → "/v1/devices/{}/batches": parameter names may differ.
std::string normalise(const std::string& templ) {
  static const std::regex param(R"(\{[^}]*\})");
  return std::regex_replace(templ, param, "{}");
}

struct Route {
  std::string method;
  std::string path;  // template
};

const std::vector<Route>& known_routes() {
  static const std::vector<Route> routes = {
      {"GET", "/healthz"},
      {"GET", "/readyz"},
      {"GET", "/metrics"},
      {"GET", "/v1/openapi.json"},
      {"POST", "/v1/fit"},
      {"GET", "/v1/devices"},
      {"POST", "/v1/devices/{device_id}/batches"},
      {"GET", "/v1/devices/{device_id}/calibration"},
      {"GET", "/v1/devices/{device_id}/calibration/export"},
      {"GET", "/v1/devices/{device_id}/calibrations"},
      {"GET", "/v1/devices/{device_id}/batches/{batch_id}/samples"},
      {"GET", "/v1/devices/{device_id}/drift"},
      {"GET", "/v1/suits"},
      {"PUT", "/v1/suits/{suit_id}"},
      {"GET", "/v1/suits/{suit_id}"},
      {"GET", "/v1/suits/{suit_id}/calibration"},
      {"GET", "/v1/suits/{suit_id}/calibration/export"},
      {"POST", "/v1/suits/{suit_id}/batches"},
      {"DELETE", "/v1/suits/{suit_id}"},
  };
  return routes;
}

class OpenApi : public ServerTest {
 protected:
  void SetUp() override {
    ServerTest::SetUp();
    if (HasFatalFailure()) return;
    json up = upload("oa-dev", good_samples(1201));
    ASSERT_TRUE(up.is_object());
    batch_id_ = std::to_string(up["batch_id"].get<long long>());
  }

  std::string concrete(const std::string& templ) {
    std::string path = templ;
    auto fill = [&](const std::string& pattern, const std::string& value) {
      path = std::regex_replace(path, std::regex(pattern), value);
    };
    fill(R"(\{(device_id|id|device)\})", "oa-dev");
    fill(R"(\{(batch_id|batch)\})", batch_id_);
    fill(R"(\{(suit_id|suit)\})", "oa-suit");
    fill(R"(\{[^}]*\})", "oa-x");  // any other parameter
    return path;
  }

  // A plausible body per route, so that writes reach their handler.
  std::string body_for(const std::string& method, const std::string& templ) {
    if (method == "PUT" && normalise(templ) == "/v1/suits/{}") return R"({"devices": ["oa-dev"]})";
    if (method == "POST" && normalise(templ) == "/v1/suits/{}/batches")
      return json{{"batches", {{"oa-dev", {{"samples", samples_array(good_samples(1202))}}}}}}
          .dump();
    if (method == "POST") return body_json(good_samples(1203));
    return "{}";
  }

  httplib::Result send(const std::string& method, const std::string& templ) {
    const std::string path = concrete(templ);
    const std::string body = body_for(method, templ);
    if (method == "GET") return http().Get(path);
    if (method == "POST") return http().Post(path, body, kJson);
    if (method == "PUT") return http().Put(path, body, kJson);
    if (method == "DELETE") return http().Delete(path);
    if (method == "PATCH") return http().Patch(path, body, kJson);
    return http().Options(path);
  }

  // The route exists and takes this method: anything but a route-level 404, a 405 or a 5xx.
  static ::testing::AssertionResult answered(const httplib::Result& r) {
    if (!r) return ::testing::AssertionFailure() << describe(r);
    if (r->status == 405 || r->status >= 500) return ::testing::AssertionFailure() << describe(r);
    if (r->status == 404) {
      json p = body_of(r);
      std::string type = p.is_object() ? p.value("type", "") : "";
      if (type.size() < 10 || type.compare(type.size() - 10, 10, "/not-found") == 0)
        return ::testing::AssertionFailure() << describe(r);
    }
    return ::testing::AssertionSuccess();
  }

  std::string batch_id_;
};

// Write methods first so that GETs find what PUT created; DELETE last.
int method_order(const std::string& m) {
  static const std::vector<std::string> order = {"PUT", "POST", "GET", "PATCH", "DELETE"};
  return static_cast<int>(std::find(order.begin(), order.end(), m) - order.begin());
}

TEST_F(OpenApi, DocumentAndRoutesMatchBothWays) {
  auto r = http().Get("/v1/openapi.json");
  ASSERT_TRUE(r && r->status == 200) << describe(r);
  EXPECT_EQ(media_type(r->get_header_value("Content-Type")), kJson);
  json doc = body_of(r);
  ASSERT_TRUE(doc.is_object()) << r->body.substr(0, 300);
  ASSERT_TRUE(doc.contains("openapi") && doc["openapi"].is_string());
  EXPECT_EQ(doc["openapi"].get<std::string>().rfind("3.1", 0), 0u) << doc["openapi"];
  ASSERT_TRUE(doc.contains("paths") && doc["paths"].is_object());
  EXPECT_TRUE(doc.contains("info") && doc["info"].contains("title") &&
              doc["info"].contains("version"));

  static const std::set<std::string> kHttpMethods = {"get",     "put",  "post",  "delete",
                                                     "options", "head", "patch", "trace"};
  std::set<std::pair<std::string, std::string>> documented;     // (METHOD, normalised path)
  std::vector<std::pair<std::string, std::string>> operations;  // (METHOD, template)
  std::set<std::string> documented_paths;
  for (auto it = doc["paths"].begin(); it != doc["paths"].end(); ++it) {
    documented_paths.insert(it.key());
    for (auto op = it.value().begin(); op != it.value().end(); ++op) {
      if (!kHttpMethods.count(op.key())) continue;  // "parameters", "summary", …
      std::string method = op.key();
      std::transform(method.begin(), method.end(), method.begin(), ::toupper);
      documented.insert({method, normalise(it.key())});
      operations.emplace_back(method, it.key());
      EXPECT_TRUE(op.value().contains("responses"))
          << method << " " << it.key() << " has no responses";
    }
  }
  ASSERT_FALSE(operations.empty());

  // 1. Every documented operation is answered.
  std::stable_sort(operations.begin(), operations.end(), [](const auto& a, const auto& b) {
    return method_order(a.first) < method_order(b.first);
  });
  for (const auto& [method, templ] : operations) {
    if (method == "HEAD" || method == "OPTIONS" || method == "TRACE") continue;
    EXPECT_TRUE(answered(send(method, templ)))
        << "documented but not served: " << method << " " << templ;
  }

  // 2. Every shipped route is answered and documented.
  //    (Re-create the suit in case the document's DELETE ran above.)
  http().Put(concrete("/v1/suits/{suit_id}"), body_for("PUT", "/v1/suits/{suit_id}"), kJson);
  auto routes = known_routes();
  std::stable_sort(routes.begin(), routes.end(), [](const Route& a, const Route& b) {
    return method_order(a.method) < method_order(b.method);
  });
  for (const auto& route : routes) {
    auto res = send(route.method, route.path);
    EXPECT_TRUE(answered(res)) << "shipped route not served: " << route.method << " " << route.path
                               << ": " << describe(res);
    EXPECT_TRUE(documented.count({route.method, normalise(route.path)}))
        << "shipped route not in /v1/openapi.json: " << route.method << " " << route.path;
  }

  // 3. On documented paths, undocumented methods are 405 (not 404, not handled).
  for (const auto& path : documented_paths) {
    for (const std::string method : {"GET", "POST", "PUT", "DELETE", "PATCH"}) {
      if (documented.count({method, normalise(path)})) continue;
      auto res = send(method, path);
      ASSERT_TRUE(res) << method << " " << path;
      EXPECT_TRUE(is_problem(res, 405, "method-not-allowed")) << method << " " << path;
    }
  }
}

}  // namespace
}  // namespace magcal::itest
