// http_server.cpp — cpp-httplib 0.11.4 glue. The only translation unit that includes httplib.h
// (and it includes nothing of Eigen: see the top CMakeLists for why the two must stay apart).
//
// Request life on one pool thread:
//   pre-routing   request id; the matched route's access check (401/403); refuse bodies
//                 httplib would not bound (chunked, compressed, length missing or over the
//                 limit) before a byte of body is read, and close that connection (the unread
//                 body would otherwise be parsed as the next request);
//   dispatch      one catch-all handler per method: route table match → 404 / 405 + Allow /
//                 the query parameters the route declares (400) / Service::handle(); GET paths
//                 outside the API → dashboard files;
//   error handler gives every bodyless ≥ 400 response (httplib's own, too) a problem body;
//   exception     500 problem, headers reset: nothing of the exception reaches the client;
//   logger        one JSON line on stderr, and the metrics — after the response is written.
// Per-request state that httplib has no slot for (start time, id, route template) lives in a
// thread_local: httplib runs a request's pre-routing, handler and logger on the same thread.
#include "magcal/api/http_server.hpp"

#include <httplib.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cassert>
#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <deque>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <random>
#include <sstream>
#include <thread>

#include "bounded_server.hpp"
#include "magcal/api/access.hpp"
#include "magcal/api/metrics.hpp"
#include "magcal/api/requests.hpp"
#include "magcal/api/service.hpp"
#include "magcal/wire.hpp"

namespace magcal::api {
namespace {

namespace fs = std::filesystem;

// How far the worker pool may grow past its configured size while every worker is busy.
// cpp-httplib 0.11 gives a connection one thread for its whole keep-alive life, has no
// connection cap and no whole-request deadline: with a fixed pool, slow clients that send a byte
// a second (never tripping the per-recv timeout) hold every worker and normal requests queue
// forever. Growing to 4× keeps them answered until 4× the pool is held by slow connections; past
// that, connections queue. Untrusted networks go through docker/nginx, which buffers requests.
constexpr std::size_t kPoolGrowthFactor = 4;

// Elastic replacement of httplib::ThreadPool: `core` workers, more (up to `max`) spawned when a
// connection arrives and no worker is idle. Extra workers stay (bounded by `max`). shutdown()
// lets queued and running connections finish, like httplib's own pool.
class ElasticPool final : public httplib::TaskQueue {
 public:
  ElasticPool(std::size_t core, std::size_t max) : max_(std::max(core, max)) {
    std::lock_guard lock(mutex_);
    for (std::size_t i = 0; i < core; ++i) spawn_locked();
  }
  ~ElasticPool() override { shutdown(); }

  void enqueue(std::function<void()> job) override {
    std::lock_guard lock(mutex_);
    jobs_.push_back(std::move(job));
    if (jobs_.size() > idle_ && workers_.size() < max_) spawn_locked();
    ready_.notify_one();
  }

  void shutdown() override {
    {
      std::lock_guard lock(mutex_);
      if (stopping_) return;
      stopping_ = true;
    }
    ready_.notify_all();
    // Workers are only added under the lock, and never once stopping_ is set.
    for (auto& worker : workers_) worker.join();
  }

 private:
  void spawn_locked() {
    workers_.emplace_back([this] { work(); });
  }

  void work() {
    for (;;) {
      std::function<void()> job;
      {
        std::unique_lock lock(mutex_);
        ++idle_;
        ready_.wait(lock, [this] { return stopping_ || !jobs_.empty(); });
        --idle_;
        if (jobs_.empty()) return;  // stopping and drained
        job = std::move(jobs_.front());
        jobs_.pop_front();
      }
      job();
    }
  }

  const std::size_t max_;
  std::mutex mutex_;
  std::condition_variable ready_;
  std::deque<std::function<void()>> jobs_;
  std::vector<std::thread> workers_;
  std::size_t idle_ = 0;
  bool stopping_ = false;
};

// Accept-queue length asked for once httplib has bound. cpp-httplib 0.11.4 listens with a
// hard-coded backlog of 5: when a suit's dozen clients (or a load test's 32) connect at once,
// the SYNs past the queue are dropped and each of those clients waits for its TCP retransmission
// (1 s, then 3 s) before its first request. SOMAXCONN (4096 on Linux ≥ 5.4) is then capped by
// net.core.somaxconn.
constexpr int kListenBacklog = SOMAXCONN;

// Longest X-Request-ID honoured; longer (or odd characters) → a generated id instead, so log
// lines and headers never carry client junk.
constexpr std::size_t kMaxRequestIdLength = 128;
// Largest static file served: the dashboard bundle is well under 1 MB, so anything near this is
// not one of its files.
constexpr std::uintmax_t kMaxStaticFileBytes = 16u << 20;

struct RequestContext {
  bool active = false;
  std::chrono::steady_clock::time_point start;
  std::string request_id;
  std::string_view route = "unmatched";
};
thread_local RequestContext g_context;

bool sane_request_id(std::string_view id) {
  if (id.empty() || id.size() > kMaxRequestIdLength) return false;
  for (char c : id) {
    const bool ok = (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') ||
                    c == '-' || c == '_' || c == '.' || c == ':' || c == '/' || c == '+' ||
                    c == '=';
    if (!ok) return false;
  }
  return true;
}

std::string generate_request_id() {
  thread_local std::mt19937_64 rng{std::random_device{}() ^
                                   std::hash<std::thread::id>{}(std::this_thread::get_id())};
  char buf[17];
  std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(rng()));
  return buf;
}

void begin_request(const httplib::Request& req) {
  g_context.active = true;
  g_context.start = std::chrono::steady_clock::now();
  g_context.route = "unmatched";
  std::string given = req.get_header_value("X-Request-ID");
  g_context.request_id = sane_request_id(given) ? given : generate_request_id();
}

// Retry-After on every 503 — a handler's, a refusal before routing and httplib's own alike: storage
// reconnects with a backoff of at most a second (PostgreSQL), a read-only SQLite file or a full
// disk recovers as soon as it is writable again, and a replica that is starting or shutting down
// is replaced behind the load balancer within a second, so clients may try again after one second.
constexpr const char* kRetryAfterSeconds = "1";

// Every problem answer is written here, whoever produced it.
void set_problem(httplib::Response& res, const Problem& problem, const httplib::Request& req) {
  res.status = problem.status;
  if (problem.status == 503) res.set_header("Retry-After", kRetryAfterSeconds);
  res.set_content(render_problem(problem, req.path, g_context.request_id),
                  "application/problem+json");
}

std::string allow_header(const RouteMatch& match) {
  std::string allow;
  for (std::string_view m : match.allowed) {
    if (!allow.empty()) allow += ", ";
    allow += m;
    if (m == "GET") allow += ", HEAD";
  }
  return allow;
}

std::string content_type_for(const fs::path& file) {
  const std::string ext = file.extension().string();
  if (ext == ".html") return "text/html; charset=utf-8";
  if (ext == ".js" || ext == ".mjs") return "text/javascript; charset=utf-8";
  if (ext == ".css") return "text/css; charset=utf-8";
  if (ext == ".json" || ext == ".map") return "application/json";
  if (ext == ".svg") return "image/svg+xml";
  if (ext == ".png") return "image/png";
  if (ext == ".jpg" || ext == ".jpeg") return "image/jpeg";
  if (ext == ".ico") return "image/x-icon";
  if (ext == ".woff2") return "font/woff2";
  if (ext == ".woff") return "font/woff";
  if (ext == ".txt") return "text/plain; charset=utf-8";
  if (ext == ".wasm") return "application/wasm";
  return "application/octet-stream";
}

constexpr const char* kNoDashboardPage =
    "<!doctype html>\n<html lang=\"en\"><head><meta "
    "charset=\"utf-8\"><title>magcald</title></head>\n"
    "<body><h1>magcald</h1><p>The dashboard is not built (no index.html under the web root). "
    "Build it into web/dist, or point <code>--web-root</code> / <code>MAGCAL_WEB_ROOT</code> at "
    "it.</p>\n"
    "<p>The API is at <a href=\"/v1/openapi.json\">/v1/openapi.json</a>.</p></body></html>\n";

}  // namespace

struct HttpServer::Impl {
  Impl(Service& s, Metrics& m, HttpOptions o) : service(s), metrics(m), options(std::move(o)) {}

  Service& service;
  Metrics& metrics;
  HttpOptions options;
  // httplib's Server with the request header bounded and a drain deadline (bounded_server.hpp).
  BoundedServer server;
  // The listening socket httplib created last (its socket-options hook sees every socket it
  // makes for bind; the one that bound is the last). Only read after a successful bind.
  int listen_fd = -1;

  void configure();
  void raise_backlog() const;
  httplib::Server::HandlerResponse pre_routing(const httplib::Request& req, httplib::Response& res);
  void dispatch(const httplib::Request& req, httplib::Response& res);
  void serve_static(const httplib::Request& req, httplib::Response& res);
  void write_reply(const httplib::Request& req, httplib::Response& res, Reply reply);
  void log(const httplib::Request& req, const httplib::Response& res);
};

void HttpServer::Impl::configure() {
  const int threads = std::max(1, options.threads);
  server.new_task_queue = [threads] {
    const auto core = static_cast<std::size_t>(threads);
    return new ElasticPool(core, core * kPoolGrowthFactor);
  };
  server.set_read_timeout(options.read_timeout_s, 0);
  server.set_write_timeout(options.write_timeout_s, 0);
  server.set_keep_alive_timeout(options.keep_alive_timeout_s);
  server.set_keep_alive_max_count(static_cast<size_t>(std::max(1, options.keep_alive_max_count)));
  server.set_payload_max_length(options.max_body_bytes);
  // Headers and body go out in separate writes: without TCP_NODELAY, Nagle + delayed ACK add
  // ~40 ms to every keep-alive response.
  server.set_tcp_nodelay(true);
  server.set_socket_options([this](socket_t sock) {
    httplib::default_socket_options(sock);
    listen_fd = sock;
  });

  server.set_pre_routing_handler([this](const httplib::Request& req, httplib::Response& res) {
    return pre_routing(req, res);
  });
  auto handler = [this](const httplib::Request& req, httplib::Response& res) {
    dispatch(req, res);
  };
  server.Get(".*", handler);
  server.Post(".*", handler);
  server.Put(".*", handler);
  server.Patch(".*", handler);
  server.Delete(".*", handler);
  server.Options(".*", handler);

  server.set_exception_handler([](const httplib::Request& req, httplib::Response& res,
                                  std::exception_ptr ep) {
    std::string what = "unknown exception";
    try {
      if (ep) std::rethrow_exception(ep);
    } catch (const std::exception& e) {
      what = e.what();
    } catch (...) {}
    // Internal log only; the client gets a fixed sentence and no extra headers.
    std::string line = "{\"event\":\"exception\",\"request_id\":\"" + g_context.request_id +
                       "\",\"type\":\"handler\"}\n";
    ssize_t ignored = ::write(STDERR_FILENO, line.data(), line.size());
    (void)ignored;
    (void)what;
    res.headers.clear();
    res.set_header("X-Request-ID", g_context.request_id);
    set_problem(res,
                {500, "internal", "internal error; the request id identifies it in the server log"},
                req);
  });

  server.set_error_handler(
      httplib::Server::HandlerWithResponse([](const httplib::Request& req, httplib::Response& res) {
        if (!g_context.active)
          begin_request(req);  // httplib refused the request before pre-routing
        if (!res.has_header("X-Request-ID")) res.set_header("X-Request-ID", g_context.request_id);
        // httplib answers 400 when the stream cut a header off at its limits: say which.
        if (const HeaderRefusal refusal = header_refusal(); refusal != HeaderRefusal::none) {
          res.set_header("Connection", "close");
          set_problem(res, {431, "header-too-large", header_refusal_detail(refusal)}, req);
          return httplib::Server::HandlerResponse::Handled;
        }
        if (!res.body.empty()) return httplib::Server::HandlerResponse::Unhandled;
        set_problem(res, problem_for_status(res.status), req);
        return httplib::Server::HandlerResponse::Handled;
      }));

  server.set_logger(
      [this](const httplib::Request& req, const httplib::Response& res) { log(req, res); });
}

httplib::Server::HandlerResponse HttpServer::Impl::pre_routing(const httplib::Request& req,
                                                               httplib::Response& res) {
  begin_request(req);
  res.set_header("X-Request-ID", g_context.request_id);
  // Label refusals below with the route they were aimed at (a bounded set), not "unmatched".
  const RouteMatch match = match_route(req.method, req.path);
  if (!match.path_template.empty()) g_context.route = match.path_template;
  auto refuse = [&](Problem problem) {
    set_problem(res, problem, req);
    // The body was not read. httplib 0.11 cannot close the connection from here (it decides
    // before routing), so this asks the client to: a well-behaved one does, and an idle one is
    // dropped after the keep-alive timeout.
    res.set_header("Connection", "close");
    return httplib::Server::HandlerResponse::Handled;
  };
  // Requests that no route takes are answered before httplib reads (and, for form bodies,
  // parses) anything; GET/HEAD go on to the dashboard files.
  if (match.route == nullptr && req.method != "GET" && req.method != "HEAD") {
    if (!match.allowed.empty()) {
      if (req.method == "OPTIONS")
        return httplib::Server::HandlerResponse::Unhandled;  // 204 + Allow
      res.set_header("Allow", allow_header(match));
      return refuse({405, "method-not-allowed",
                     req.method + " is not allowed here; allowed: " + allow_header(match)});
    }
    return refuse({404, "not-found", "no such route"});
  }
  // Access control before anything else about the request is judged or read.
  if (match.route != nullptr) {
    // Straight from the header map: get_header_value() would cut a value at a NUL byte.
    std::vector<std::string_view> authorization;
    const auto [first, last] = req.headers.equal_range("Authorization");
    for (auto it = first; it != last; ++it) authorization.emplace_back(it->second);
    if (std::optional<AccessRefusal> refused =
            check_access(options.tokens, *match.route, authorization)) {
      for (const auto& [name, value] : refused->headers) res.set_header(name, value);
      return refuse(refused->problem);
    }
  }
  // httplib parses url-encoded and multipart bodies itself (with an 8 KiB cap of its own, giving
  // a misleading 413): refuse media types no route takes before it gets the chance.
  if (match.route != nullptr && match.route->has_body && req.has_header("Content-Type") &&
      !body_kind(req.get_header_value("Content-Type"))) {
    return refuse({415, "unsupported-media-type", "send application/json or text/csv"});
  }
  if (req.has_header("Transfer-Encoding"))
    return refuse({411, "length-required",
                   "chunked or other transfer encodings are not accepted; send a Content-Length"});
  if (req.has_header("Content-Encoding")) {
    const std::string enc = req.get_header_value("Content-Encoding");
    if (enc != "identity")
      return refuse({415, "unsupported-encoding",
                     "compressed request bodies (Content-Encoding) are not accepted"});
  }
  const bool body_method = req.method == "POST" || req.method == "PUT" || req.method == "PATCH";
  if (!req.has_header("Content-Length")) {
    if (body_method)
      return refuse({411, "length-required", "a request body needs a Content-Length"});
    return httplib::Server::HandlerResponse::Unhandled;
  }
  std::optional<int64_t> length = parse_integer(req.get_header_value("Content-Length"));
  if (!length || *length < 0 || req.get_header_value_count("Content-Length") != 1)
    return refuse({400, "malformed-body", "Content-Length is not a single non-negative integer"});
  if (static_cast<uint64_t>(*length) > options.max_body_bytes)
    return refuse({413, "payload-too-large",
                   "the body is larger than the limit of " +
                       std::to_string(options.max_body_bytes) + " bytes"});
  return httplib::Server::HandlerResponse::Unhandled;
}

void HttpServer::Impl::dispatch(const httplib::Request& req, httplib::Response& res) {
  RouteMatch match = match_route(req.method, req.path);
  if (match.route == nullptr) {
    if (!match.allowed.empty()) {
      g_context.route = match.path_template;
      const std::string allow = allow_header(match);
      res.set_header("Allow", allow);
      if (req.method == "OPTIONS") {
        res.status = 204;
        return;
      }
      set_problem(
          res, {405, "method-not-allowed", req.method + " is not allowed here; allowed: " + allow},
          req);
      return;
    }
    if ((req.method == "GET" || req.method == "HEAD") && !is_api_path(req.path)) {
      g_context.route = "static";
      serve_static(req, res);
      return;
    }
    set_problem(res, {404, "not-found", "no such route"}, req);
    return;
  }
  g_context.route = match.route->path;  // access was checked in pre_routing()
  const std::string content_type = req.get_header_value("Content-Type");
  const std::optional<BodyKind> kind =
      match.route->has_body ? body_kind(content_type) : std::nullopt;
  if (std::optional<Problem> refused = check_query(*match.route, req.params, kind)) {
    set_problem(res, *refused, req);
    return;
  }
  const std::string accept = req.get_header_value("Accept");
  const std::string if_none_match = req.get_header_value("If-None-Match");
  ApiRequest request;
  request.method = req.method;
  request.path = req.path;
  request.query = &req.params;
  request.body = req.body;
  request.content_type = content_type;
  request.accept = accept;
  request.if_none_match = if_none_match;
  const auto [first_key, last_key] = req.headers.equal_range("Idempotency-Key");
  for (auto it = first_key; it != last_key; ++it) request.idempotency_keys.emplace_back(it->second);
  request.params = std::move(match.params);
  write_reply(req, res, service.handle(*match.route, request));
}

void HttpServer::Impl::write_reply(const httplib::Request& req, httplib::Response& res,
                                   Reply reply) {
  for (auto& [name, value] : reply.headers) res.set_header(name, value);
  if (reply.problem) {
    set_problem(res, *reply.problem, req);
    return;
  }
  res.status = reply.status;
  if (reply.status == 204 || reply.status == 304) return;
  res.set_content(std::move(reply.body), reply.content_type.c_str());
}

void HttpServer::Impl::serve_static(const httplib::Request& req, httplib::Response& res) {
  const fs::path root = options.web_root;
  std::error_code ec;
  const bool have_dashboard = !root.empty() && fs::is_regular_file(root / "index.html", ec);
  if (!have_dashboard) {
    if (req.path == "/" || req.path == "/index.html") {
      res.set_header("Cache-Control", "no-cache");
      res.set_content(kNoDashboardPage, "text/html; charset=utf-8");
      return;
    }
    set_problem(res, {404, "not-found", "no such route"}, req);
    return;
  }
  std::string rel = req.path == "/" ? "/index.html" : req.path;
  // Refuse anything that could step outside the web root before touching the file system.
  if (rel.find("..") != std::string::npos || rel.find('\\') != std::string::npos ||
      rel.find('\0') != std::string::npos || rel.find("//") != std::string::npos) {
    set_problem(res, {404, "not-found", "no such file"}, req);
    return;
  }
  fs::path file = root / fs::path(rel.substr(1));
  if (fs::is_directory(file, ec)) file /= "index.html";
  const fs::path canonical_root = fs::weakly_canonical(root, ec);
  const fs::path canonical_file = fs::weakly_canonical(file, ec);
  const std::string prefix = canonical_root.string() + "/";
  if (ec || canonical_file.string().rfind(prefix, 0) != 0 ||
      !fs::is_regular_file(canonical_file, ec) ||
      fs::file_size(canonical_file, ec) > kMaxStaticFileBytes) {
    set_problem(res, {404, "not-found", "no such file"}, req);
    return;
  }
  std::ifstream in(canonical_file, std::ios::binary);
  std::ostringstream content;
  content << in.rdbuf();
  // index.html is revalidated every time; the bundler's hashed assets never change under one name.
  const bool hashed_asset = rel.rfind("/assets/", 0) == 0;
  res.set_header("Cache-Control",
                 hashed_asset ? "public, max-age=31536000, immutable" : "no-cache");
  res.set_header("X-Content-Type-Options", "nosniff");
  res.set_content(content.str(), content_type_for(canonical_file).c_str());
}

void HttpServer::Impl::log(const httplib::Request& req, const httplib::Response& res) {
  if (!g_context.active) begin_request(req);
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - g_context.start).count();
  // Route templates and method names are bounded sets: safe as metric labels.
  // Only the methods httplib serves become labels; anything a client invents is "other".
  std::string_view method = "other";
  for (std::string_view known : {"GET", "HEAD", "POST", "PUT", "PATCH", "DELETE", "OPTIONS"})
    if (req.method == known) method = known;
  metrics.observe_request(g_context.route, method, res.status, seconds);
  if (options.access_log) {
    const std::string time =
        wire::format_rfc3339(std::chrono::duration_cast<std::chrono::microseconds>(
                                 std::chrono::system_clock::now().time_since_epoch())
                                 .count());
    // Every interpolated string is from a safe alphabet (request ids are checked, methods are
    // httplib's fixed set, routes are our templates, remote is an IP): no escaping needed.
    char line[512];
    const int n = std::snprintf(line, sizeof line,
                                "{\"time\":\"%s\",\"request_id\":\"%s\",\"remote\":\"%s\","
                                "\"method\":\"%.*s\",\"route\":\"%.*s\","
                                "\"status\":%d,\"duration_ms\":%.3f,\"bytes\":%zu}\n",
                                time.c_str(), g_context.request_id.c_str(),
                                sane_request_id(req.remote_addr) ? req.remote_addr.c_str() : "-",
                                static_cast<int>(std::min<std::size_t>(method.size(), 8)),
                                method.data(), static_cast<int>(g_context.route.size()),
                                g_context.route.data(), res.status, seconds * 1e3, res.body.size());
    if (n > 0) {
      ssize_t ignored =
          ::write(STDERR_FILENO, line, static_cast<std::size_t>(std::min<int>(n, sizeof line - 1)));
      (void)ignored;
    }
  }
  g_context.active = false;
}

// Linux lets listen() on a listening socket change its backlog. If it fails the socket keeps
// httplib's backlog of 5: slower bursts of connections, nothing wrong.
void HttpServer::Impl::raise_backlog() const {
  if (listen_fd >= 0) (void)::listen(listen_fd, kListenBacklog);
}

HttpServer::HttpServer(Service& service, Metrics& metrics, HttpOptions options)
    : impl_(std::make_unique<Impl>(service, metrics, std::move(options))) {
  impl_->configure();
}

HttpServer::~HttpServer() = default;

std::optional<int> HttpServer::bind(const std::string& host, int port, std::string* error) {
  assert(error != nullptr && port >= 0 && port <= 65535);
  int bound = port;
  if (port == 0)
    bound = impl_->server.bind_to_any_port(host);
  else if (!impl_->server.bind_to_port(host, port))
    bound = 0;
  if (bound <= 0) {
    *error = port == 0 ? "cannot bind " + host + " on any port"
                       : "cannot bind " + host + ":" + std::to_string(port) +
                             " (in use, or not a local address)";
    return std::nullopt;
  }
  impl_->raise_backlog();
  return bound;
}

bool HttpServer::serve() { return impl_->server.listen_after_bind(); }
bool HttpServer::is_running() const { return impl_->server.is_running(); }
void HttpServer::stop(std::chrono::milliseconds grace) { impl_->server.drain(grace); }

}  // namespace magcal::api
