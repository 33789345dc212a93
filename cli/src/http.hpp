// http.hpp — the CLI's HTTP client, free of httplib in its interface so that command files need
// not include httplib.h (only http.cpp does; it never includes Eigen: resolv.h `_res` macro).
//
// Contract:
//   takes   a server URL (http:// or https://, optional path prefix, e.g.
//           "http://10.0.0.5:8080/magcal"), an optional bearer token and a timeout;
//   returns for each request an HttpResult: a transport failure (connection refused, timeout,
//           TLS error…) is `transport_error` non-empty with status 0; any HTTP answer, including
//           4xx/5xx, is a status + body (the caller maps problems to messages);
//   never   throws for network errors.
#pragma once

#include <cstddef>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace magcal::cli {

struct ServerConfig {
  std::string url = "http://127.0.0.1:8080";
  std::optional<std::string> token;  // sent as Authorization: Bearer …
  double timeout_s = 60.0;           // connect and per-read timeout
};

struct HttpResult {
  int status = 0;  // 0 when the request never got an answer
  std::string body;
  std::string content_type;
  std::string etag;
  // Magcal-Export-Lost headers, decoded: httplib 0.11.4's client percent-decodes every header
  // value it reads, which is exactly wire::encode_header_text's inverse.
  std::vector<std::string> export_lost;
  std::string transport_error;  // set iff status == 0: a whole sentence ("no connection (…)")
};

// Upload progress: bytes sent so far, total.
using Progress = std::function<void(std::size_t sent, std::size_t total)>;

class HttpClient {
 public:
  // Fails (nullptr + *error) on a URL that is not http(s)://host[:port][/prefix].
  static std::unique_ptr<HttpClient> create(const ServerConfig& config, std::string* error);
  ~HttpClient();
  HttpClient(const HttpClient&) = delete;
  HttpClient& operator=(const HttpClient&) = delete;

  // `target` is the path below the prefix plus query, e.g. "/v1/devices/imu-1/calibration?at=…".
  HttpResult get(const std::string& target);
  HttpResult del(const std::string& target);
  HttpResult put(const std::string& target, const std::string& body,
                 const std::string& content_type);
  // Sends `body` in 64 KiB pieces, calling `progress` after each (when set), with an
  // Idempotency-Key header when `idempotency_key` is set.
  HttpResult post(const std::string& target, std::string_view body, const std::string& content_type,
                  const Progress& progress = {},
                  const std::optional<std::string>& idempotency_key = std::nullopt);

  const std::string& url() const { return url_; }

 private:
  struct Impl;
  HttpClient(std::unique_ptr<Impl> impl, std::string url);
  std::unique_ptr<Impl> impl_;
  std::string url_;
};

// Percent-encodes a query parameter value (RFC 3986 unreserved characters kept).
std::string url_encode(std::string_view value);

}  // namespace magcal::cli
