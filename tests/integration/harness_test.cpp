// harness_test.cpp — the process harness itself (magcal/test_server.hpp), with stand-in
// programs instead of magcald so that its failure paths are exercised too: a binary that does not
// exist, one that exits at once, one that never says it is listening, one that ignores SIGTERM,
// and the Prometheus text parser. Needs no magcald.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/stat.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>

#include "magcal/test_server.hpp"

namespace magcal::test {
namespace {

// Writes an executable /bin/sh script into a fresh directory; removed by the fixture.
class Harness : public ::testing::Test {
 protected:
  void SetUp() override {
    char templ[] = "/tmp/magcald-harness-XXXXXX";
    ASSERT_NE(::mkdtemp(templ), nullptr);
    dir_ = templ;
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }
  std::string script(const std::string& name, const std::string& body) {
    const auto path = dir_ / name;
    std::ofstream(path) << "#!/bin/sh\n" << body << "\n";
    ::chmod(path.c_str(), 0755);
    return path.string();
  }
  std::filesystem::path dir_;
};

TEST_F(Harness, MissingBinaryIsAClearError) {
  ServerOptions o;
  o.binary = (dir_ / "no-such-magcald").string();
  TestServer s(o);
  std::string error;
  EXPECT_FALSE(s.start(&error));
  EXPECT_NE(error.find("no-such-magcald"), std::string::npos) << error;
  EXPECT_FALSE(s.running());
}

TEST_F(Harness, EarlyExitQuotesStderrAndStatus) {
  ServerOptions o;
  o.binary = script("dies", "echo 'magcald: database is corrupt' >&2; exit 3");
  TestServer s(o);
  std::string error;
  EXPECT_FALSE(s.start(&error));
  EXPECT_NE(error.find("exited (exit 3)"), std::string::npos) << error;
  EXPECT_NE(error.find("database is corrupt"), std::string::npos) << error;
  EXPECT_NE(error.find("--listen 127.0.0.1:0 --db"), std::string::npos)
      << "command line quoted: " << error;
}

TEST_F(Harness, NoListeningLineTimesOutBoundedAndKills) {
  ServerOptions o;
  o.binary = script("silent", "echo starting; exec sleep 60");
  o.start_timeout = std::chrono::milliseconds(300);
  TestServer s(o);
  std::string error;
  const auto t0 = std::chrono::steady_clock::now();
  EXPECT_FALSE(s.start(&error));
  EXPECT_LT(std::chrono::steady_clock::now() - t0, std::chrono::seconds(5));
  EXPECT_NE(error.find("did not print"), std::string::npos) << error;
  EXPECT_FALSE(s.running());
}

TEST_F(Harness, ParsesListeningLineStopsAndRestarts) {
  ServerOptions o;
  // Prints the line, logs its arguments to stderr, exits 0 on SIGTERM.
  o.binary = script(
      "fake",
      "echo \"args: $*\" >&2\ntrap 'exit 0' TERM\necho 'listening on http://127.0.0.1:4321'\n"
      "while :; do sleep 0.05; done");
  o.args = {"--max-body", "100"};
  o.env["MAGCAL_HARNESS_PROBE"] = "yes";
  TestServer s(o);
  std::string error;
  ASSERT_TRUE(s.start(&error)) << error;
  EXPECT_EQ(s.port(), 4321);
  EXPECT_EQ(s.host(), "127.0.0.1");
  EXPECT_EQ(s.base_url(), "http://127.0.0.1:4321");
  EXPECT_TRUE(std::filesystem::is_directory(s.dir()));
  EXPECT_EQ(s.db_path(), s.dir() / "magcald.db");
  EXPECT_TRUE(s.peak_rss_kib().has_value());
  auto status = s.stop();
  ASSERT_TRUE(status.has_value());
  EXPECT_TRUE(status->exited && status->code == 0) << status->describe();
  EXPECT_NE(
      s.stderr_text().find("--listen 127.0.0.1:0 --db " + s.db_path().string() + " --max-body 100"),
      std::string::npos)
      << s.stderr_text();
  const auto dir = s.dir();
  ASSERT_TRUE(s.restart(&error)) << error;
  EXPECT_EQ(s.dir(), dir) << "restart keeps the database directory";
  auto killed = s.kill();
  ASSERT_TRUE(killed.has_value());
  EXPECT_TRUE(killed->signaled && killed->signal == SIGKILL) << killed->describe();
}

TEST_F(Harness, StopEscalatesToSigkillWhenSigtermIsIgnored) {
  ServerOptions o;
  o.binary =
      script("stubborn",
             "trap '' TERM\necho 'listening on http://127.0.0.1:1'\nwhile :; do sleep 0.05; done");
  TestServer s(o);
  std::string error;
  ASSERT_TRUE(s.start(&error)) << error;
  bool timed_out = false;
  auto status = s.stop(std::chrono::milliseconds(300), &timed_out);
  EXPECT_TRUE(timed_out);
  ASSERT_TRUE(status.has_value());
  EXPECT_TRUE(status->signaled && status->signal == SIGKILL) << status->describe();
}

TEST_F(Harness, TempDirIsRemoved) {
  std::filesystem::path dir;
  {
    ServerOptions o;
    o.binary = script("fake2", "echo 'listening on http://127.0.0.1:9'\nexec sleep 60");
    TestServer s(o);
    std::string error;
    ASSERT_TRUE(s.start(&error)) << error;
    dir = s.dir();
    ASSERT_TRUE(std::filesystem::exists(dir));
  }
  EXPECT_FALSE(std::filesystem::exists(dir));
}

TEST(PrometheusText, ParsesTheExpositionFormat) {
  const std::string text =
      "# HELP magcald_http_requests_total Requests.\n"
      "# TYPE magcald_http_requests_total counter\n"
      "magcald_http_requests_total{route=\"/v1/fit\",status=\"200\"} 7\n"
      "magcald_http_request_duration_seconds_bucket{le=\"+Inf\"} 3\n"
      "magcald_up 1e0\n"
      "magcald_label_escape{x=\"a\\\"b\"} 2.5 1700000000000\n";
  std::string error;
  auto samples = parse_prometheus_text(text, &error);
  ASSERT_TRUE(samples.has_value()) << error;
  ASSERT_EQ(samples->size(), 4u);
  EXPECT_EQ((*samples)[0].labels.at("route"), "/v1/fit");
  EXPECT_EQ((*samples)[0].value, 7);
  EXPECT_EQ((*samples)[1].labels.at("le"), "+Inf");
  EXPECT_EQ((*samples)[3].labels.at("x"), "a\"b");
  EXPECT_EQ((*samples)[3].value, 2.5);
  for (const char* bad : {"magcald_x{route=\"a\" 1\n", "magcald_x\n", "9bad 1\n", "magcald_x one\n",
                          "# TYPE magcald_x countr\n"}) {
    EXPECT_FALSE(parse_prometheus_text(bad, &error).has_value()) << bad;
  }
}

}  // namespace
}  // namespace magcal::test
