// Access control through the real magcald: tokens from a file and from MAGCAL_TOKENS, 401/403
// problem+json, every route of the table enforcing its declared access, loopback-only without
// tokens.
#include <gtest/gtest.h>
#include <sys/stat.h>

#include <fstream>

#include "integration_support.hpp"
#include "magcal/api/routes.hpp"

namespace magcal::itest {
namespace {

const std::string kRead = "read-token-for-tests-0001";
const std::string kWrite = "write-token-for-tests-0002";
const std::string kAdmin = "admin-token-for-tests-0003";

httplib::Headers bearer(const std::string& token) { return {{"Authorization", "Bearer " + token}}; }

class AuthServerTest : public ServerTest {
 protected:
  test::ServerOptions options() override {
    // The file lives next to the database in a directory made for it; the admin token comes
    // from the environment so both sources are exercised.
    token_dir_ =
        std::filesystem::temp_directory_path() / ("magcal-auth-" + std::to_string(::getpid()));
    std::filesystem::create_directories(token_dir_);
    const auto file = token_dir_ / "tokens";
    std::ofstream(file) << "# test tokens\nread:" << kRead << " dashboard\nwrite:" << kWrite
                        << "\n";
    ::chmod(file.c_str(), 0600);
    test::ServerOptions o;
    o.args = {"--tokens", file.string()};
    o.env = {{"MAGCAL_TOKENS", "admin:" + kAdmin}};
    return o;
  }
  void TearDown() override {
    ServerTest::TearDown();
    std::filesystem::remove_all(token_dir_);
  }
  std::filesystem::path token_dir_;
};

TEST_F(AuthServerTest, MissingOrUnknownTokenIs401Problem) {
  auto none = http().Get("/v1/devices");
  EXPECT_TRUE(is_problem(none, 401, "unauthorized"));
  ASSERT_TRUE(none);
  EXPECT_EQ(none->get_header_value("WWW-Authenticate").rfind("Bearer realm=", 0), 0u);
  EXPECT_TRUE(is_problem(http().Get("/v1/devices", bearer("unknown-token-000000000")), 401,
                         "unauthorized"));
  EXPECT_TRUE(is_problem(http().Get("/v1/devices", {{"Authorization", "Basic " + kAdmin}}), 401,
                         "unauthorized"));
  EXPECT_TRUE(is_problem(http().Post(batches_path("a"), body_json(good_samples(1)), kJson), 401,
                         "unauthorized"));
}

// Raw bytes, so that the request carries exactly the header lines written here.
std::optional<test::RawResponse> get_with_headers(const test::TestServer& server,
                                                  const std::string& header_lines) {
  const std::string request = "GET /v1/devices HTTP/1.1\r\nHost: 127.0.0.1\r\n" + header_lines +
                              "Connection: close\r\n\r\n";
  std::string error;
  auto r =
      test::raw_exchange(server.host(), server.port(), request, std::chrono::seconds(10), &error);
  EXPECT_TRUE(r.has_value()) << error;
  return r;
}

// Two Authorization headers: which one counts would be a guess (and a proxy may pick the other),
// so the request is refused, even when both are good. A token is judged whole: bytes after a NUL
// or another control character are not dropped.
TEST_F(AuthServerTest, DuplicateAuthorizationOrControlCharactersAreRefused) {
  const std::string good = "Authorization: Bearer " + kRead + "\r\n";
  auto single = get_with_headers(*server_, good);
  ASSERT_TRUE(single);
  EXPECT_EQ(single->status, 200) << single->body;
  auto twice = get_with_headers(*server_, good + good);
  ASSERT_TRUE(twice);
  EXPECT_TRUE(is_problem(*twice, 400, "invalid-authorization")) << twice->body;
  auto mixed =
      get_with_headers(*server_, good + "Authorization: Bearer unknown-token-000000000\r\n");
  ASSERT_TRUE(mixed);
  EXPECT_TRUE(is_problem(*mixed, 400, "invalid-authorization")) << mixed->body;
  for (const std::string& tail :
       {std::string("\0junk", 5), std::string("\x01"), std::string("\x7f")}) {
    auto r = get_with_headers(*server_, "Authorization: Bearer " + kRead + tail + "\r\n");
    ASSERT_TRUE(r);
    EXPECT_TRUE(is_problem(*r, 401, "unauthorized")) << r->status << " " << r->body;
  }
}

TEST_F(AuthServerTest, RolesAreEnforced) {
  const std::string body = body_json(good_samples(2));
  auto denied = http().Post(batches_path("auth-1"), bearer(kRead), body, kJson);
  EXPECT_TRUE(is_problem(denied, 403, "forbidden"));
  ASSERT_TRUE(denied);
  EXPECT_NE(denied->get_header_value("WWW-Authenticate").find("insufficient_scope"),
            std::string::npos);
  auto nothing = http().Get("/v1/devices/auth-1/calibrations", bearer(kRead));
  EXPECT_TRUE(nothing && nothing->status == 404)
      << "a refused upload must leave nothing: " << describe(nothing);
  auto up = http().Post(batches_path("auth-1"), bearer(kWrite), body, kJson);
  ASSERT_TRUE(up && up->status == 201) << describe(up);
  auto get = http().Get("/v1/devices/auth-1/calibration", bearer(kRead));
  EXPECT_TRUE(get && get->status == 200) << describe(get);
  EXPECT_TRUE(
      is_problem(http().Put("/v1/suits/s1", bearer(kWrite), R"({"devices":["auth-1"]})", kJson),
                 403, "forbidden"));
  auto put = http().Put("/v1/suits/s1", bearer(kAdmin), R"({"devices":["auth-1"]})", kJson);
  EXPECT_TRUE(put && put->status < 300) << describe(put);
  auto admin_upload = http().Post(batches_path("auth-1"), bearer(kAdmin), body, kJson);
  EXPECT_TRUE(admin_upload && admin_upload->status == 201) << describe(admin_upload);
}

TEST_F(AuthServerTest, HealthOpenMetricsNeedRead) {
  auto h = http().Get("/healthz");
  EXPECT_TRUE(h && h->status == 200) << describe(h);
  auto r = http().Get("/readyz");
  EXPECT_TRUE(r && r->status == 200) << describe(r);
  EXPECT_TRUE(is_problem(http().Get("/metrics"), 401, "unauthorized"));
  auto m = http().Get("/metrics", bearer(kRead));
  EXPECT_TRUE(m && m->status == 200) << describe(m);
}

// Every route of the table, asked by no token and by each role: the server refuses exactly what
// the route's declared access says (401 without a token, 403 below the role) and nothing more.
TEST_F(AuthServerTest, EveryRouteEnforcesItsDeclaredAccess) {
  using auth::Role;
  const std::pair<std::optional<Role>, std::string> callers[] = {
      {std::nullopt, ""}, {Role::read, kRead}, {Role::write, kWrite}, {Role::admin, kAdmin}};
  for (const api::Route& route : api::routes()) {
    std::string path;  // the template with every {placeholder} filled with "1"
    for (std::size_t i = 0; i < route.path.size(); ++i) {
      if (route.path[i] != '{') {
        path.push_back(route.path[i]);
        continue;
      }
      i = route.path.find('}', i);
      path.push_back('1');
    }
    for (const auto& [role, token] : callers) {
      httplib::Headers headers;
      if (role) headers = bearer(token);
      httplib::Result r = route.method == "GET"    ? http().Get(path, headers)
                          : route.method == "POST" ? http().Post(path, headers, "{}", kJson)
                          : route.method == "PUT"  ? http().Put(path, headers, "{}", kJson)
                                                   : http().Delete(path, headers);
      ASSERT_TRUE(r) << route.method << " " << path;
      const std::string who = role ? std::string(auth::to_string(*role)) : "anonymous";
      if (route.access != Role::open && !role)
        EXPECT_TRUE(is_problem(r, 401, "unauthorized")) << route.method << " " << path;
      else if (role && *role < route.access)
        EXPECT_TRUE(is_problem(r, 403, "forbidden")) << who << " " << route.method << " " << path;
      else
        EXPECT_TRUE(r->status != 401 && r->status != 403)
            << who << " " << route.method << " " << path << ": " << describe(r);
    }
  }
}

TEST_F(AuthServerTest, TokensNeverLogged) {
  http().Get("/v1/devices", bearer(kRead));
  http().Get("/v1/devices", bearer("unknown-token-000000000"));
  http().Post(batches_path("auth-2"), bearer(kWrite), body_json(good_samples(3)), kJson);
  server_->stop();
  const std::string log = server_->stderr_text() + server_->stdout_text();
  for (const std::string& t : {kRead, kWrite, kAdmin, std::string("unknown-token-000000000")}) {
    EXPECT_EQ(log.find(t), std::string::npos) << "a token appears in magcald's output";
  }
}

TEST(AuthStartup, NoTokensRefusesNonLoopbackUnlessInsecureOpen) {
  test::ServerOptions o;
  o.listen = "0.0.0.0:0";
  TestServer refused(o);
  std::string error;
  EXPECT_FALSE(refused.start(&error));
  EXPECT_NE(error.find("insecure-open"), std::string::npos) << error;

  o.args = {"--insecure-open"};
  TestServer open(o);
  EXPECT_TRUE(open.start(&error)) << error;
}

TEST(AuthStartup, BadTokenFileRefusedWithoutEchoingSecrets) {
  const auto dir =
      std::filesystem::temp_directory_path() / ("magcal-auth-bad-" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  std::ofstream(dir / "tokens") << "reader:a-secret-that-is-long-enough\n";
  test::ServerOptions o;
  o.args = {"--tokens", (dir / "tokens").string()};
  TestServer s(o);
  std::string error;
  EXPECT_FALSE(s.start(&error));
  EXPECT_NE(error.find("unknown role"), std::string::npos) << error;
  EXPECT_EQ(error.find("a-secret-that-is-long-enough"), std::string::npos) << error;
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace magcal::itest
