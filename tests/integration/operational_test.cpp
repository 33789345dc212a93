// operational_test.cpp — /healthz, /readyz, /metrics, X-Request-ID, the JSON access log, the
// stdout/flag contract. Against the real magcald (see integration_support.hpp).
#include <arpa/inet.h>
#include <fcntl.h>
#include <linux/fs.h>
#include <netinet/in.h>
#include <poll.h>
#include <signal.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstring>
#include <map>
#include <set>
#include <thread>

#include "integration_support.hpp"
#include "magcal/immutable_file.hpp"

namespace magcal::itest {
namespace {

class Operational : public ServerTest {};

TEST_F(Operational, HealthzAndReadyz) {
  auto h = http().Get("/healthz");
  ASSERT_TRUE(h && h->status == 200) << describe(h);
  EXPECT_EQ(media_type(h->get_header_value("Content-Type")), kJson);
  EXPECT_EQ(body_of(h), json({{"status", "ok"}}));
  auto r = http().Get("/readyz");
  ASSERT_TRUE(r && r->status == 200) << describe(r);
  EXPECT_EQ(body_of(r)["status"], "ready");
}

using test::set_immutable;

// A database that refuses writes (here: its file and folder made immutable, as a full disk or a
// read-only remount would) keeps /readyz at 200 — reads still work — with "writable": false;
// uploads get 503 with Retry-After; once writable again, readiness says so.
TEST_F(Operational, ReadyzSaysWhenWritesAreRefused) {
  json first = upload("ro-01", good_samples(61));
  ASSERT_TRUE(first.is_object());
  auto r = http().Get("/readyz");
  ASSERT_TRUE(r && r->status == 200) << describe(r);
  EXPECT_EQ(body_of(r)["writable"], true);

  const std::filesystem::path file = server_->db_path(), folder = file.parent_path();
  if (geteuid() != 0 || !set_immutable(file, true) || !set_immutable(folder, true)) {
    set_immutable(file, false);
    GTEST_SKIP() << "needs root and FS_IOC_SETFLAGS to make the database unwritable";
  }
  struct Restore {
    std::filesystem::path file, folder;
    ~Restore() {
      set_immutable(folder, false);
      set_immutable(file, false);
    }
  } restore{file, folder};

  auto refused_ready = http().Get("/readyz");
  ASSERT_TRUE(refused_ready && refused_ready->status == 200) << describe(refused_ready);
  EXPECT_EQ(body_of(refused_ready)["status"], "ready");
  EXPECT_EQ(body_of(refused_ready)["writable"], false);
  auto up = http().Post("/v1/devices/ro-01/batches", body_json(good_samples(62)), kJson);
  ASSERT_TRUE(is_problem(up, 503, "unavailable")) << describe(up);
  EXPECT_EQ(up->get_header_value("Retry-After"), "1");
  auto read = http().Get("/v1/devices/ro-01/calibration");
  ASSERT_TRUE(read && read->status == 200) << describe(read);

  set_immutable(folder, false);
  set_immutable(file, false);
  auto again = http().Get("/readyz");
  ASSERT_TRUE(again && again->status == 200) << describe(again);
  EXPECT_EQ(body_of(again)["writable"], true);
}

// Sum of a counter family (all label sets) in a scrape.
double family_sum(const std::vector<test::MetricSample>& samples, const std::string& name) {
  double sum = 0;
  for (const auto& s : samples)
    if (s.name == name) sum += s.value;
  return sum;
}

std::vector<test::MetricSample> scrape(httplib::Client& http) {
  auto r = http.Get("/metrics");
  EXPECT_TRUE(r && r->status == 200) << describe(r);
  if (!r) return {};
  EXPECT_EQ(media_type(r->get_header_value("Content-Type")), "text/plain");
  std::string error;
  auto parsed = test::parse_prometheus_text(r->body, &error);
  EXPECT_TRUE(parsed.has_value()) << "not Prometheus text: " << error;
  return parsed.value_or(std::vector<test::MetricSample>{});
}

TEST_F(Operational, MetricsParseMoveAndNeverNameDevices) {
  const std::string secret_device = "secret-device-7q";
  upload(secret_device, good_samples(801));
  upload(secret_device, refused_samples(802));
  http().Get("/v1/devices/" + secret_device + "/calibration");
  http().Get("/v1/nope");

  auto r = http().Get("/metrics");
  ASSERT_TRUE(r && r->status == 200) << describe(r);
  EXPECT_EQ(r->body.find(secret_device), std::string::npos) << "a device id appears in /metrics";
  EXPECT_EQ(r->body.find("7q"), std::string::npos);
  // Bucket bounds are written as their shortest text, as Prometheus clients do.
  EXPECT_NE(r->body.find("le=\"0.0005\""), std::string::npos) << r->body.substr(0, 2000);
  EXPECT_NE(r->body.find("le=\"10\""), std::string::npos);
  for (std::size_t at = r->body.find("le=\""); at != std::string::npos;
       at = r->body.find("le=\"", at + 1)) {
    const std::size_t end = r->body.find('"', at + 4);
    ASSERT_NE(end, std::string::npos);
    EXPECT_LE(end - (at + 4), 6u) << "a long bucket label: " << r->body.substr(at, end - at + 1);
  }
  std::string error;
  auto first = test::parse_prometheus_text(r->body, &error);
  ASSERT_TRUE(first.has_value()) << error;
  ASSERT_FALSE(first->empty());

  std::set<std::string> families;
  for (const auto& s : *first) {
    EXPECT_EQ(s.name.rfind("magcald_", 0), 0u) << "metric without the magcald_ prefix: " << s.name;
    families.insert(s.name);
    for (const auto& [label, value] : s.labels) {
      EXPECT_EQ(value.find(secret_device), std::string::npos) << s.name << " " << label;
      if (label == "route") {
        // Route templates, not paths: a label value never has a concrete device id in it.
        EXPECT_EQ(value.find("secret"), std::string::npos) << value;
      }
    }
  }
  // Requests by route and status, a latency histogram, fits by verdict, db errors.
  auto has_prefix = [&](const std::string& prefix, const std::string& suffix) {
    for (const auto& f : families)
      if (f.rfind(prefix, 0) == 0 && f.size() >= suffix.size() &&
          f.compare(f.size() - suffix.size(), suffix.size(), suffix) == 0)
        return true;
    return false;
  };
  // The contract fixes the prefix and the _total suffix, not the name:
  // magcald_[http_]requests_total.
  const bool has_request_counter = families.count("magcald_requests_total") > 0 ||
                                   families.count("magcald_http_requests_total") > 0;
  EXPECT_TRUE(has_request_counter) << "no request counter";
  EXPECT_TRUE(has_prefix("magcald_", "_seconds_bucket")) << "no latency histogram";
  EXPECT_TRUE(has_prefix("magcald_fit", "_total")) << "no fit counter";
  EXPECT_TRUE(has_prefix("magcald_db", "_total")) << "no database error counter";

  // Labels: the request counter carries route and status.
  const std::string request_family = families.count("magcald_requests_total")
                                         ? "magcald_requests_total"
                                         : "magcald_http_requests_total";
  bool labelled = false;
  for (const auto& s : *first)
    if (s.name == request_family && s.labels.count("route") && s.labels.count("status"))
      labelled = true;
  EXPECT_TRUE(labelled) << request_family << " without route and status labels";

  // Counters move.
  const double requests_before = family_sum(*first, request_family);
  for (int i = 0; i < 5; ++i) http().Get("/healthz");
  upload("metrics-02", good_samples(803));
  auto second = scrape(http());
  EXPECT_GE(family_sum(second, request_family), requests_before + 6);
  // The fit counter family moved by at least the one upload.
  double fits_before = 0, fits_after = 0;
  for (const auto& s : *first)
    if (s.name.rfind("magcald_fit", 0) == 0 && s.name.find("_total") != std::string::npos)
      fits_before += s.value;
  for (const auto& s : second)
    if (s.name.rfind("magcald_fit", 0) == 0 && s.name.find("_total") != std::string::npos)
      fits_after += s.value;
  EXPECT_GE(fits_after, fits_before + 1);
}

TEST_F(Operational, RequestIdIsEchoedOrGenerated) {
  auto r = http().Get("/healthz", {{"X-Request-ID", "trace-abc-123"}});
  ASSERT_TRUE(r);
  EXPECT_EQ(r->get_header_value("X-Request-ID"), "trace-abc-123");

  auto a = http().Get("/healthz");
  auto b = http().Get("/healthz");
  ASSERT_TRUE(a && b);
  const auto id_a = a->get_header_value("X-Request-ID");
  const auto id_b = b->get_header_value("X-Request-ID");
  EXPECT_FALSE(id_a.empty()) << "no generated X-Request-ID";
  EXPECT_NE(id_a, id_b) << "generated request ids must differ";

  // Problems carry it too.
  auto p = http().Get("/v1/nope", {{"X-Request-ID", "trace-404"}});
  ASSERT_TRUE(p);
  EXPECT_EQ(p->get_header_value("X-Request-ID"), "trace-404");
  EXPECT_EQ(body_of(p).value("request_id", ""), "trace-404");
}

// One JSON object per line on stderr per request: time, request_id, method, route, status,
// duration.
TEST_F(Operational, AccessLogHasOneJsonLinePerRequest) {
  upload("log-01", good_samples(811));
  std::vector<std::pair<std::string, int>> sent;  // request id, expected status
  for (int i = 0; i < 5; ++i) {
    const std::string id = "log-req-" + std::to_string(i);
    http().Get("/v1/devices/log-01/calibration", {{"X-Request-ID", id}});
    sent.emplace_back(id, 200);
  }
  http().Get("/v1/nope", {{"X-Request-ID", "log-req-404"}});
  sent.emplace_back("log-req-404", 404);

  // The log line is written after the response; allow the server a moment.
  std::map<std::string, std::vector<json>> by_id;
  for (int attempt = 0; attempt < 100; ++attempt) {
    by_id.clear();
    for (const auto& line : server_->stderr_lines()) {
      json j = json::parse(line, nullptr, false);
      if (j.is_object() && j.contains("request_id") && j["request_id"].is_string())
        by_id[j["request_id"]].push_back(j);
    }
    if (by_id.count("log-req-404")) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  for (const auto& [id, status] : sent) {
    SCOPED_TRACE(id);
    ASSERT_EQ(by_id[id].size(), 1u)
        << "want exactly one access-log line; stderr tail:\n"
        << server_->stderr_text().substr(
               server_->stderr_text().size() > 2000 ? server_->stderr_text().size() - 2000 : 0);
    const json& j = by_id[id][0];
    EXPECT_EQ(j.value("method", ""), "GET") << j.dump();
    EXPECT_EQ(j.value("status", 0), status) << j.dump();
    EXPECT_TRUE(j.contains("time") && j["time"].is_string()) << j.dump();
    EXPECT_TRUE(j.contains("route") && j["route"].is_string()) << j.dump();
    bool has_duration = false;
    for (auto it = j.begin(); it != j.end(); ++it)
      if (it.key().rfind("duration", 0) == 0 && it.value().is_number()) has_duration = true;
    EXPECT_TRUE(has_duration) << "no duration* number: " << j.dump();
  }
  // Route is the template, not the path with the device id.
  EXPECT_EQ(by_id["log-req-0"][0].value("route", "").find("log-01"), std::string::npos)
      << by_id["log-req-0"][0].dump();
  // Every non-empty stderr line is a JSON object (one object per line).
  for (const auto& line : server_->stderr_lines()) {
    if (line.empty()) continue;
    json j = json::parse(line, nullptr, false);
    EXPECT_TRUE(j.is_object()) << "stderr line is not a JSON object: " << line;
  }
}

TEST_F(Operational, PrintsExactlyOneListeningLineWithTheRealPort) {
  EXPECT_GT(server_->port(), 0);
  const std::string out = server_->stdout_text();
  const std::string want =
      "listening on http://127.0.0.1:" + std::to_string(server_->port()) + "\n";
  EXPECT_NE(out.find(want), std::string::npos) << out;
  EXPECT_EQ(out.find("listening on"), out.rfind("listening on")) << out;
}

// A suit's clients connect at once. cpp-httplib listens with a backlog of 5; magcald raises it
// (http_server.cpp). With the server stopped (SIGSTOP: nothing is accepted), the kernel still
// completes as many handshakes as the backlog holds; past it SYNs are dropped and those clients
// wait 1 s for a retransmission. So all 32 connects must complete within 0.5 s while stopped.
TEST_F(Operational, ThirtyTwoSimultaneousConnectsAllCompleteWhileTheServerAcceptsNothing) {
  constexpr int kClients = 32;
  constexpr int kWaitMs = 500;  // loopback handshakes take microseconds; a retransmit takes 1 s
  ASSERT_EQ(::kill(server_->pid(), SIGSTOP), 0);
  std::vector<int> fds;
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_port = htons(static_cast<uint16_t>(server_->port()));
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  for (int i = 0; i < kClients; ++i) {
    const int fd = ::socket(AF_INET, SOCK_STREAM | SOCK_NONBLOCK, 0);
    ASSERT_GE(fd, 0);
    fds.push_back(fd);
    const int rc = ::connect(fd, reinterpret_cast<const sockaddr*>(&addr), sizeof addr);
    ASSERT_TRUE(rc == 0 || errno == EINPROGRESS) << std::strerror(errno);
  }
  int connected = 0;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::milliseconds(kWaitMs);
  for (int fd : fds) {
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(
        deadline - std::chrono::steady_clock::now());
    pollfd p{fd, POLLOUT, 0};
    int error = 0;
    socklen_t len = sizeof error;
    if (::poll(&p, 1, static_cast<int>(std::max<long>(0, left.count()))) == 1 &&
        ::getsockopt(fd, SOL_SOCKET, SO_ERROR, &error, &len) == 0 && error == 0)
      ++connected;
  }
  ASSERT_EQ(::kill(server_->pid(), SIGCONT), 0);
  for (int fd : fds) ::close(fd);
  EXPECT_EQ(connected, kClients)
      << "connections beyond the listen backlog wait for a SYN retransmission";
  auto r = http().Get("/healthz");  // and the server carries on
  EXPECT_TRUE(r && r->status == 200) << describe(r);
}

// The database path from the environment and the folder created when missing.
TEST(OperationalFlags, DatabaseFolderIsCreatedAndEnvironmentIsHonoured) {
  test::ServerOptions o;
  o.pass_db = false;
  std::string error;
  // A nested folder that does not exist yet.
  char dir_template[] = "/tmp/magcald-envdb-XXXXXX";
  ASSERT_NE(::mkdtemp(dir_template), nullptr);
  const std::filesystem::path root = dir_template;
  const auto db = root / "nested" / "deeper" / "m.db";
  o.env["MAGCAL_DB"] = db.string();
  o.dir = root;
  TestServer server(o);
  const bool started = server.start(&error);
  if (started) {
    auto client = server.make_client();
    auto r = client->Get("/readyz");
    EXPECT_TRUE(r && r->status == 200);
    EXPECT_TRUE(std::filesystem::exists(db)) << "MAGCAL_DB=" << db << " was not used";
    server.stop();
  }
  std::filesystem::remove_all(root);
  ASSERT_TRUE(started) << error;
}

TEST(OperationalFlags, BadFlagsFailWithAMessageNotACrash) {
  for (const std::vector<std::string>& args :
       {std::vector<std::string>{"--listen", "not-an-address"},
        std::vector<std::string>{"--no-such-flag"}}) {
    test::ServerOptions o;
    o.args = args;
    o.start_timeout = std::chrono::milliseconds(5000);
    TestServer server(o);
    std::string error;
    EXPECT_FALSE(server.start(&error)) << "magcald accepted " << args[0];
    EXPECT_NE(error.find("exited (exit "), std::string::npos)
        << "want a normal non-zero exit, not a signal or a hang: " << error;
  }
}

// A database file that is not ours is refused with a clear message and left untouched.
TEST(OperationalFlags, ForeignDatabaseFileIsRefusedAndNotOverwritten) {
  char dir_template[] = "/tmp/magcald-foreign-XXXXXX";
  ASSERT_NE(::mkdtemp(dir_template), nullptr);
  const std::filesystem::path root = dir_template;
  const std::string garbage = "this is not an SQLite database, it is someone's notes\n";
  {
    FILE* f = std::fopen((root / "magcald.db").c_str(), "w");
    ASSERT_NE(f, nullptr);
    std::fputs(garbage.c_str(), f);
    std::fclose(f);
  }
  test::ServerOptions o;
  o.dir = root;
  o.start_timeout = std::chrono::milliseconds(5000);
  TestServer server(o);
  std::string error;
  EXPECT_FALSE(server.start(&error));
  EXPECT_NE(error.find("exited (exit "), std::string::npos) << error;
  std::string content;
  {
    FILE* f = std::fopen((root / "magcald.db").c_str(), "r");
    char buf[256];
    std::size_t n = f ? std::fread(buf, 1, sizeof buf, f) : 0;
    if (f) std::fclose(f);
    content.assign(buf, n);
  }
  EXPECT_EQ(content, garbage) << "the foreign file was modified";
  std::filesystem::remove_all(root);
}

}  // namespace
}  // namespace magcal::itest
