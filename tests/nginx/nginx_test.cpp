// Debian's nginx, configured with the shipped docker/nginx/templates/magcald.conf.template, in
// front of a real magcald. Nothing is mocked: a self-signed certificate is made with
// the openssl CLI, the template is rendered the way the nginx image's envsubst does, nginx runs
// as a real process on free loopback ports, and the client speaks TLS to it.
//
// Checked through the proxy:
//   * API round trip over TLS (certificate verified against the generated CA): upload → 201,
//     calibration with ETag → 304 on If-None-Match, raw samples bit-exact, X-Request-ID kept;
//   * plain HTTP redirects to HTTPS (308);
//   * a body over client_max_body_size → 413 problem+json from nginx, magcald never sees it;
//   * a chunked upload (which magcald refuses when spoken to directly) arrives as a normal
//     request, because nginx buffers the body and forwards it with a Content-Length;
//   * slow clients: kSlowHeaderClients TLS connections trickling header bytes plus
//     kSlowBodyClients trickling a body — more than magcald's 64 worker threads — do not delay
//     normal requests beyond kNormalDeadline (nginx holds them; magcald never sees them);
//   * the rate limit answers 429 problem+json and never a 5xx;
//   * a header flood (1,000,000 fields, 14 MB) is refused by nginx with a 431 problem+json and
//     magcald's memory does not move (it never sees the request);
//   * two replicas on one PostgreSQL server behind the template's upstream (least_conn): one
//     replica is SIGKILLed and requests keep succeeding through the other.
// Skips with a message when nginx or openssl is not installed (scripts/deps installs both with
// MAGCAL_DEPS_TEST=1).
#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <openssl/err.h>
#include <openssl/ssl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <fstream>
#include <sstream>
#include <thread>

#include "integration_support.hpp"
#include "magcal/pg_cluster.hpp"

extern char** environ;

namespace magcal::itest {
namespace {

using Clock = std::chrono::steady_clock;

constexpr int kSlowHeaderClients = 80;
constexpr int kSlowBodyClients = 20;
constexpr std::chrono::milliseconds kTrickleInterval{500};
constexpr std::chrono::milliseconds kNormalDeadline{1000};
constexpr std::chrono::seconds kNginxStartTimeout{10};

int free_port() {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  socklen_t len = sizeof addr;
  int port = 0;
  if (::bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr) == 0 &&
      ::getsockname(fd, reinterpret_cast<sockaddr*>(&addr), &len) == 0) {
    port = ntohs(addr.sin_port);
  }
  ::close(fd);
  return port;
}

bool can_connect(int port) {
  test::RawConnection c;
  std::string error;
  return c.connect("127.0.0.1", port, &error);
}

std::string read_file(const std::filesystem::path& p) {
  std::ifstream in(p);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

std::string replace_all(std::string text, const std::string& from, const std::string& to) {
  for (std::size_t pos = 0; (pos = text.find(from, pos)) != std::string::npos; pos += to.size()) {
    text.replace(pos, from.size(), to);
  }
  return text;
}

// A TLS connection driven byte by byte (for slow clients): OpenSSL directly, no verification.
class TlsTrickle {
 public:
  explicit TlsTrickle(SSL_CTX* ctx) : ctx_(ctx) {}
  ~TlsTrickle() {
    if (ssl_) SSL_free(ssl_);
    if (fd_ >= 0) ::close(fd_);
  }
  bool connect(int port) {
    fd_ = ::socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in addr{};
    addr.sin_family = AF_INET;
    addr.sin_port = htons(static_cast<uint16_t>(port));
    addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    if (::connect(fd_, reinterpret_cast<sockaddr*>(&addr), sizeof addr) != 0) return false;
    ssl_ = SSL_new(ctx_);
    SSL_set_fd(ssl_, fd_);
    return SSL_connect(ssl_) == 1;
  }
  bool send(std::string_view bytes) {
    return ssl_ && SSL_write(ssl_, bytes.data(), static_cast<int>(bytes.size())) > 0;
  }
  // Reads until the peer closes (the request said Connection: close) or `seconds` pass.
  std::string read_until_close(int seconds) {
    timeval tv{seconds, 0};
    ::setsockopt(fd_, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
    std::string out;
    char buf[4096];
    int n;
    while (ssl_ && (n = SSL_read(ssl_, buf, sizeof buf)) > 0)
      out.append(buf, static_cast<std::size_t>(n));
    return out;
  }

 private:
  SSL_CTX* ctx_;
  SSL* ssl_ = nullptr;
  int fd_ = -1;
};

class NginxTest : public ServerTest {
 protected:
  void SetUp() override {
    const bool have_nginx = std::filesystem::exists("/usr/sbin/nginx") ||
                            std::system("command -v nginx >/dev/null 2>&1") == 0;
    if (!have_nginx || std::system("command -v openssl >/dev/null 2>&1") != 0) {
      GTEST_SKIP()
          << "nginx or openssl not installed (MAGCAL_DEPS_TEST=1 scripts/deps installs them)";
    }
    ServerTest::SetUp();
    if (HasFatalFailure()) return;
    dir_ = server_->dir() / "nginx";
    std::filesystem::create_directories(dir_);
    const std::string cmd =
        "openssl req -x509 -newkey ec -pkeyopt ec_paramgen_curve:prime256v1 -nodes "
        "-keyout '" +
        (dir_ / "key.pem").string() + "' -out '" + (dir_ / "cert.pem").string() +
        "' -days 1 -subj /CN=localhost "
        "-addext subjectAltName=DNS:localhost,IP:127.0.0.1 >/dev/null 2>&1";
    ASSERT_EQ(std::system(cmd.c_str()), 0) << "openssl could not make a certificate";
    ASSERT_NO_FATAL_FAILURE(start_nginx());
  }

  void TearDown() override {
    if (nginx_pid_ > 0) {
      ::kill(nginx_pid_, SIGTERM);
      int status = 0;
      ::waitpid(nginx_pid_, &status, 0);
    }
    ServerTest::TearDown();
  }

  // The upstream group: the one magcald of ServerTest (NginxReplicasTest: its replicas).
  virtual std::vector<int> upstream_ports() { return {server_->port()}; }

  void start_nginx() {
    const std::string tmpl = read_file(std::filesystem::path(MAGCAL_SOURCE_DIR) /
                                       "docker/nginx/templates/magcald.conf.template");
    ASSERT_FALSE(tmpl.empty());
    for (int attempt = 0; attempt < 3; ++attempt) {
      https_port_ = free_port();
      http_port_ = free_port();
      std::string conf = tmpl;
      // Several replicas: the variable's one server line becomes one line per replica, with the
      // template's parameters repeated (what a name resolving to several addresses gives).
      std::string upstream;
      for (int port : upstream_ports()) {
        if (!upstream.empty()) upstream += " max_fails=0;\n    server ";
        upstream += "127.0.0.1:" + std::to_string(port);
      }
      conf = replace_all(conf, "${MAGCALD_UPSTREAM}", upstream);
      conf = replace_all(conf, "${NGINX_HTTPS_LISTEN}", "127.0.0.1:" + std::to_string(https_port_));
      conf = replace_all(conf, "${NGINX_HTTP_LISTEN}", "127.0.0.1:" + std::to_string(http_port_));
      conf = replace_all(conf, "${NGINX_SERVER_NAME}", "localhost");
      conf = replace_all(conf, "${TLS_CERT}", (dir_ / "cert.pem").string());
      conf = replace_all(conf, "${TLS_KEY}", (dir_ / "key.pem").string());
      ASSERT_EQ(conf.find("${"), std::string::npos)
          << "template has a variable the test does not set";
      std::ofstream(dir_ / "magcald.conf") << conf;
      const std::string d = dir_.string();
      // Test-only main file: temp paths inside the test dir; root workers so they can use them.
      std::ofstream(dir_ / "nginx.conf")
          << "user root;\nworker_processes 1;\ndaemon off;\npid " << d << "/nginx.pid;\n"
          << "error_log " << d << "/error.log info;\nevents { worker_connections 1024; }\n"
          << "http {\n  access_log " << d << "/access.log;\n  client_body_temp_path " << d
          << "/body;\n  proxy_temp_path " << d << "/proxy;\n  fastcgi_temp_path " << d
          << "/fcgi;\n  uwsgi_temp_path " << d << "/uwsgi;\n  scgi_temp_path " << d
          << "/scgi;\n  include " << d << "/magcald.conf;\n}\n";
      std::vector<std::string> args = {"nginx",         "-p", d, "-c", d + "/nginx.conf", "-e",
                                       d + "/error.log"};
      std::vector<char*> argv;
      for (auto& a : args) argv.push_back(a.data());
      argv.push_back(nullptr);
      const char* binary = std::filesystem::exists("/usr/sbin/nginx") ? "/usr/sbin/nginx" : "nginx";
      ASSERT_EQ(::posix_spawnp(&nginx_pid_, binary, nullptr, nullptr, argv.data(), environ), 0);
      const auto deadline = Clock::now() + kNginxStartTimeout;
      while (Clock::now() < deadline) {
        int status = 0;
        if (::waitpid(nginx_pid_, &status, WNOHANG) == nginx_pid_) {
          nginx_pid_ = -1;
          break;  // exited: port taken? try again
        }
        if (can_connect(https_port_) && can_connect(http_port_)) return;
        std::this_thread::sleep_for(std::chrono::milliseconds(50));
      }
      if (nginx_pid_ > 0) break;
    }
    FAIL() << "nginx did not start: " << read_file(dir_ / "error.log");
  }

  std::unique_ptr<httplib::SSLClient> tls_client() {
    auto c = std::make_unique<httplib::SSLClient>("127.0.0.1", https_port_);
    c->set_ca_cert_path((dir_ / "cert.pem").c_str());
    c->enable_server_certificate_verification(true);
    c->set_read_timeout(15, 0);
    c->set_connection_timeout(5, 0);
    return c;
  }

  std::filesystem::path dir_;
  pid_t nginx_pid_ = -1;
  int https_port_ = 0;
  int http_port_ = 0;
};

TEST_F(NginxTest, ApiRoundTripOverTls) {
  auto c = tls_client();
  const auto samples = good_samples(31);
  auto up = c->Post("/v1/devices/nginx-1/batches", {{"X-Request-ID", "nginx-test-42"}},
                    body_json(samples), kJson);
  ASSERT_TRUE(up) << "TLS request failed: " << httplib::to_string(up.error()) << " "
                  << read_file(dir_ / "error.log");
  ASSERT_EQ(up->status, 201) << describe(up);
  EXPECT_EQ(up->get_header_value("X-Request-ID"), "nginx-test-42");
  EXPECT_NE(up->get_header_value("Strict-Transport-Security"), "");
  const int64_t batch_id = body_of(up).value("batch_id", int64_t{0});

  auto cal = c->Get("/v1/devices/nginx-1/calibration");
  ASSERT_TRUE(cal && cal->status == 200) << describe(cal);
  const std::string etag = cal->get_header_value("ETag");
  ASSERT_FALSE(etag.empty());
  auto again = c->Get("/v1/devices/nginx-1/calibration", {{"If-None-Match", etag}});
  ASSERT_TRUE(again);
  EXPECT_EQ(again->status, 304);
  EXPECT_EQ(again->get_header_value("ETag"), etag);

  auto raw = c->Get("/v1/devices/nginx-1/batches/" + std::to_string(batch_id) + "/samples",
                    {{"Accept", kJson}});
  ASSERT_TRUE(raw && raw->status == 200) << describe(raw);
  const json back = body_of(raw)["samples"];
  ASSERT_EQ(back.size(), samples.size());
  for (std::size_t i = 0; i < samples.size(); ++i)
    for (std::size_t k = 0; k < 3; ++k)
      ASSERT_TRUE(same_bits(back[i][k].get<double>(), samples[i][k]));

  auto health = c->Get("/healthz");
  EXPECT_TRUE(health && health->status == 200) << describe(health);
  // magcald's own problems pass through unchanged.
  EXPECT_TRUE(is_problem(c->Get("/v1/devices/bad%20id/calibration"), 400, "invalid-device-id"));
}

TEST_F(NginxTest, PlainHttpRedirects) {
  httplib::Client c("127.0.0.1", http_port_);
  auto r = c.Get("/v1/devices");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 308);
  EXPECT_EQ(r->get_header_value("Location").rfind("https://", 0), 0u);
}

TEST_F(NginxTest, OversizedBodyRefusedByTheProxy) {
  auto c = tls_client();
  const std::string big(9u << 20, ' ');  // 9 MiB > client_max_body_size 8m
  auto r = c->Post("/v1/devices/nginx-big/batches", big, kJson);
  ASSERT_TRUE(r) << httplib::to_string(r.error());
  EXPECT_TRUE(is_problem(r, 413, "payload-too-large"));
  auto h = c->Get("/v1/devices/nginx-big/calibrations");
  EXPECT_TRUE(h && h->status == 404) << "nothing stored: " << describe(h);
}

TEST_F(NginxTest, ChunkedUploadIsBufferedIntoAPlainRequest) {
  SSL_CTX* ctx = SSL_CTX_new(TLS_client_method());
  {
    TlsTrickle conn(ctx);
    ASSERT_TRUE(conn.connect(https_port_));
    const std::string body = body_json(good_samples(32));
    std::ostringstream req;
    req << "POST /v1/devices/nginx-chunked/batches HTTP/1.1\r\nHost: localhost\r\n"
        << "Content-Type: application/json\r\nTransfer-Encoding: chunked\r\nConnection: "
           "close\r\n\r\n";
    for (std::size_t pos = 0; pos < body.size(); pos += 4096) {
      const std::string part = body.substr(pos, 4096);
      req << std::hex << part.size() << "\r\n" << part << "\r\n";
    }
    req << "0\r\n\r\n";
    ASSERT_TRUE(conn.send(req.str()));
    const std::string response = conn.read_until_close(15);
    EXPECT_EQ(response.rfind("HTTP/1.1 201", 0), 0u) << response.substr(0, 500);
  }
  SSL_CTX_free(ctx);
  auto c = tls_client();
  auto h = c->Get("/v1/devices/nginx-chunked/calibrations");
  ASSERT_TRUE(h && h->status == 200) << describe(h);
  EXPECT_EQ(body_of(h)["items"].size(), 1u);
}

TEST_F(NginxTest, SlowClientsDoNotStarveNormalRequests) {
  SSL_CTX* ctx = SSL_CTX_new(TLS_client_method());
  std::vector<std::unique_ptr<TlsTrickle>> slow;
  for (int i = 0; i < kSlowHeaderClients + kSlowBodyClients; ++i) {
    auto t = std::make_unique<TlsTrickle>(ctx);
    if (!t->connect(https_port_)) continue;
    const bool body = i >= kSlowHeaderClients;
    t->send(body ? "POST /v1/devices/slow/batches HTTP/1.1\r\nHost: localhost\r\n"
                   "Content-Type: application/json\r\nContent-Length: 100000\r\n\r\n{\"samples\":["
                 : "GET /v1/devices HTTP/1.1\r\nHost: localhost\r\n");
    slow.push_back(std::move(t));
  }
  ASSERT_EQ(slow.size(), static_cast<std::size_t>(kSlowHeaderClients + kSlowBodyClients));
  std::atomic<bool> stop{false};
  std::thread trickler([&] {
    for (int n = 0; !stop.load(); ++n) {
      for (std::size_t i = 0; i < slow.size(); ++i)
        slow[i]->send(i < kSlowHeaderClients ? "X" : "[");
      std::this_thread::sleep_for(kTrickleInterval);
    }
  });
  std::this_thread::sleep_for(std::chrono::milliseconds(500));

  const auto samples = good_samples(33);
  double worst = 0.0;
  for (int i = 0; i < 6; ++i) {
    auto c = tls_client();  // a new client each time: new TCP + TLS handshake
    const auto t0 = Clock::now();
    auto r = i % 2 ? c->Get("/v1/devices")
                   : c->Post("/v1/devices/nginx-normal/batches", body_json(samples), kJson);
    const double ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
    worst = std::max(worst, ms);
    EXPECT_TRUE(r && r->status < 300) << describe(r);
    EXPECT_LT(ms, kNormalDeadline.count()) << "normal request " << i << " took " << ms << " ms";
  }
  stop = true;
  trickler.join();
  slow.clear();
  SSL_CTX_free(ctx);
  std::printf(
      "[ nginx    ] %d slow-header + %d slow-body TLS clients: normal requests max %.1f ms\n",
      kSlowHeaderClients, kSlowBodyClients, worst);
}

TEST_F(NginxTest, RateLimitAnswers429Problems) {
  auto c = tls_client();
  int ok = 0, limited = 0, other = 0;
  for (int i = 0; i < 300; ++i) {
    auto r = c->Get("/v1/devices");
    ASSERT_TRUE(r) << httplib::to_string(r.error());
    if (r->status == 200)
      ++ok;
    else if (r->status == 429) {
      if (limited++ == 0) {
        EXPECT_TRUE(is_problem(r, 429, "rate-limited"));
        EXPECT_EQ(r->get_header_value("Retry-After"), "1");
      }
    } else {
      ++other;
      ADD_FAILURE() << describe(r);
    }
  }
  EXPECT_GE(ok, 100) << "the burst of 100 must pass";
  EXPECT_GT(limited, 0) << "300 back-to-back requests must meet the 50 r/s limit";
  EXPECT_EQ(other, 0);
  std::printf("[ nginx    ] rate limit: %d passed, %d limited of 300 back-to-back\n", ok, limited);
}

TEST_F(NginxTest, HeaderFloodRefusedByTheProxyWith431) {
  signal(SIGPIPE, SIG_IGN);  // nginx may close before the whole flood is written
  constexpr std::size_t kFields = 1'000'000;
  // magcald never sees the request: its peak resident memory may move only by noise (the
  // allocator, the access log of the few requests the fixture makes), far below the 14 MB sent.
  constexpr long kPeakGrowthBoundKib = 4 * 1024;
  std::string flood = "GET /v1/devices HTTP/1.1\r\nHost: localhost\r\nConnection: close\r\n";
  flood.reserve(kFields * 14 + 64);
  for (std::size_t i = 0; i < kFields; ++i) flood += "X-A: 1234567\r\n";
  flood += "\r\n";
  const std::optional<long> before = server_->peak_rss_kib();
  ASSERT_TRUE(before.has_value());

  SSL_CTX* ctx = SSL_CTX_new(TLS_client_method());
  std::string response;
  {
    TlsTrickle conn(ctx);
    ASSERT_TRUE(conn.connect(https_port_));
    conn.send(flood);
    response = conn.read_until_close(15);
  }
  SSL_CTX_free(ctx);
  EXPECT_EQ(response.rfind("HTTP/1.1 431", 0), 0u) << response.substr(0, 500);
  EXPECT_NE(response.find("application/problem+json"), std::string::npos) << response;
  EXPECT_NE(response.find("/problems/header-too-large"), std::string::npos) << response;

  const std::optional<long> after = server_->peak_rss_kib();
  ASSERT_TRUE(after.has_value());
  EXPECT_LT(*after - *before, kPeakGrowthBoundKib)
      << "magcald peak RSS " << *before << " → " << *after << " KiB";
  auto c = tls_client();
  auto r = c->Get("/healthz");
  EXPECT_TRUE(r && r->status == 200) << describe(r);
}

// Two replicas on one PostgreSQL schema behind nginx; the SQLite magcald of ServerTest is unused.
class NginxReplicasTest : public NginxTest {
 protected:
  void SetUp() override {
    std::string error;
    std::optional<std::string> uri = test::PgCluster::shared_database_uri(&error);
    if (!uri && test::PgCluster::not_installed(error)) GTEST_SKIP() << error;
    ASSERT_TRUE(uri) << error;
    for (auto& replica : replicas_) {
      test::ServerOptions options;
      options.pass_db = false;
      options.args = {"--db", *uri};
      replica = std::make_unique<TestServer>(options);
      ASSERT_TRUE(replica->start(&error)) << error;
    }
    NginxTest::SetUp();
  }
  std::vector<int> upstream_ports() override {
    return {replicas_[0]->port(), replicas_[1]->port()};
  }
  std::unique_ptr<TestServer> replicas_[2];
};

TEST_F(NginxReplicasTest, OneReplicaKilledRequestsKeepSucceedingThroughTheOther) {
  // Within the template's per-address limits (writes: 10/s, burst 20; all: 50/s, burst 100).
  constexpr int kUploadsEachPhase = 5, kFetchesEachPhase = 20;
  auto c = tls_client();
  auto phase = [&](const std::string& device, int seed) {
    for (int i = 0; i < kUploadsEachPhase; ++i) {
      auto up =
          c->Post("/v1/devices/" + device + "/batches", body_json(good_samples(seed + i)), kJson);
      ASSERT_TRUE(up && up->status == 201) << describe(up) << read_file(dir_ / "error.log");
    }
    for (int i = 0; i < kFetchesEachPhase; ++i) {
      auto cal = c->Get("/v1/devices/" + device + "/calibration");
      ASSERT_TRUE(cal && cal->status == 200) << describe(cal);
    }
  };
  ASSERT_NO_FATAL_FAILURE(phase("before-kill", 100));
  replicas_[0]->kill();
  ASSERT_NO_FATAL_FAILURE(phase("after-kill", 200));
  // What was written before the kill is still served (by the survivor).
  auto cal = c->Get("/v1/devices/before-kill/calibration");
  EXPECT_TRUE(cal && cal->status == 200) << describe(cal);
}

}  // namespace
}  // namespace magcal::itest
