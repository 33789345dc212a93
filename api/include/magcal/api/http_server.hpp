// magcal/api/http_server.hpp — the HTTP front of magcald (cpp-httplib behind a pimpl, so this
// header can be included next to Eigen-free code without dragging httplib.h along).
//
// What it adds on top of Service:
//   * request headers bounded in count and size (431 problem), connections' I/O bounded during a
//     drain (api/src/bounded_server.hpp);
//   * a pre-routing check that refuses request bodies httplib 0.11 would not bound
//     (Transfer-Encoding → 411, Content-Encoding → 415, POST/PUT without Content-Length → 411,
//     Content-Length over the limit → 413) and closes those connections;
//   * routing by the table in routes.hpp: 404 unknown path, 405 with Allow, the access check;
//   * the dashboard's static files from web_root for GET paths that are not API routes;
//   * request ids (X-Request-ID honoured when sane, else generated; echoed), the JSON-lines
//     access log on stderr, metrics per route template;
//   * an exception handler (500 problem, no internals anywhere) and an error handler that gives
//     every bodyless 4xx/5xx a problem body.
#pragma once

#include <chrono>
#include <cstddef>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "magcal/auth.hpp"

namespace magcal::api {

class Service;
class Metrics;

struct HttpOptions {
  std::size_t max_body_bytes = 8u << 20;  // 8 MiB: a 200,000-sample CSV batch fits
  int threads = 64;  // pool size: ≥ the concurrent keep-alive connections served
  int read_timeout_s = 5;
  int write_timeout_s = 5;
  int keep_alive_timeout_s = 2;  // short: an idle keep-alive holds a pool thread
  int keep_alive_max_count = 100;
  std::string web_root;  // dashboard files; empty or missing → placeholder page
  bool access_log = true;
  // Bearer tokens with their roles; empty: open mode (every route allowed). Each request that
  // matches a route is checked against the route's declared access (access.hpp) before any body
  // byte is read.
  auth::TokenTable tokens;
};

class HttpServer {
 public:
  HttpServer(Service& service, Metrics& metrics, HttpOptions options);
  ~HttpServer();
  HttpServer(const HttpServer&) = delete;
  HttpServer& operator=(const HttpServer&) = delete;

  // Binds host:port (port 0 → a free port). Returns the bound port, or nullopt + *error.
  std::optional<int> bind(const std::string& host, int port, std::string* error);
  // Serves until stop(); blocks. Returns false if the listener failed.
  bool serve();
  bool is_running() const;
  // Stops accepting and drains: idle connections close at once; requests being received or
  // answered get until now + `grace` for their socket I/O, then their connections close; running
  // handlers finish. serve() then returns. Thread-safe; repeating it keeps the first deadline.
  void stop(std::chrono::milliseconds grace);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace magcal::api
