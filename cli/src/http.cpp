// http.cpp — the only CLI translation unit that includes httplib.h (never Eigen here).
#include "http.hpp"

#include <algorithm>
#include <cctype>

#include <httplib.h>

namespace magcal::cli {
namespace {

// Request bodies are handed to the socket in pieces of this size so that progress can be shown
// for large uploads; 64 KiB is a few TCP windows, small enough for smooth progress.
constexpr std::size_t kUploadChunkBytes = 64 * 1024;

struct ParsedUrl {
  std::string scheme_host_port;  // "http://host:port"
  std::string prefix;            // "" or "/magcal" (no trailing slash)
};

std::optional<ParsedUrl> parse_url(const std::string& url) {
  const auto scheme_end = url.find("://");
  if (scheme_end == std::string::npos) return std::nullopt;
  const std::string scheme = url.substr(0, scheme_end);
  if (scheme != "http" && scheme != "https") return std::nullopt;
  const auto host_begin = scheme_end + 3;
  const auto path_begin = url.find('/', host_begin);
  ParsedUrl parsed;
  parsed.scheme_host_port = url.substr(0, path_begin);
  if (parsed.scheme_host_port.size() <= host_begin) return std::nullopt;  // no host
  if (path_begin != std::string::npos) {
    parsed.prefix = url.substr(path_begin);
    while (!parsed.prefix.empty() && parsed.prefix.back() == '/') parsed.prefix.pop_back();
  }
  return parsed;
}

// A transport failure in words a user can act on. httplib's own names ("Connection", "Read") are
// enum labels, not sentences; every error of 0.11.4's enum is spelled out here.
std::string transport_words(httplib::Error error) {
  switch (error) {
    case httplib::Error::Connection:
      return "no connection (nothing listens there, or the host is unreachable; is magcald "
             "running?)";
    case httplib::Error::ConnectionTimeout:
      return "no connection within the timeout (--timeout); the host may be down or filtered";
    case httplib::Error::Read:
      return "the connection broke, or no answer arrived within the timeout (--timeout)";
    case httplib::Error::Write: return "the connection broke while the request was sent";
    case httplib::Error::BindIPAddress: return "cannot bind the local address for the connection";
    case httplib::Error::ExceedRedirectCount: return "too many redirects";
    case httplib::Error::Canceled: return "the request was cancelled";
    case httplib::Error::SSLConnection: return "the TLS handshake failed";
    case httplib::Error::SSLLoadingCerts:
      return "cannot load the CA certificates to check the server's TLS certificate";
    case httplib::Error::SSLServerVerification:
      return "the server's TLS certificate could not be verified";
    case httplib::Error::UnsupportedMultipartBoundaryChars:
      return "the request's multipart boundary is not supported";
    case httplib::Error::Compression: return "the answer could not be decompressed";
    case httplib::Error::Success:
    case httplib::Error::Unknown: break;
  }
  return "the request failed for an unknown reason (" + httplib::to_string(error) + ")";
}

HttpResult to_result(const httplib::Result& r) {
  HttpResult out;
  if (!r) {
    out.transport_error = transport_words(r.error());
    return out;
  }
  out.status = r->status;
  out.body = r->body;
  out.content_type = r->get_header_value("Content-Type");
  out.etag = r->get_header_value("ETag");
  const std::size_t lost = r->get_header_value_count("Magcal-Export-Lost");
  for (std::size_t i = 0; i < lost; ++i)
    out.export_lost.push_back(r->get_header_value("Magcal-Export-Lost", i));
  return out;
}

}  // namespace

struct HttpClient::Impl {
  explicit Impl(const std::string& scheme_host_port) : client(scheme_host_port) {}
  httplib::Client client;
  std::string prefix;
  httplib::Headers headers;
};

std::unique_ptr<HttpClient> HttpClient::create(const ServerConfig& config, std::string* error) {
  const auto parsed = parse_url(config.url);
  if (!parsed) {
    *error = "invalid server URL '" + config.url + "' (expected http://HOST[:PORT][/PREFIX])";
    return nullptr;
  }
  auto impl = std::make_unique<Impl>(parsed->scheme_host_port);
  if (!impl->client.is_valid()) {
    *error = "cannot use server URL '" + config.url + "'";
    return nullptr;
  }
  impl->prefix = parsed->prefix;
  // httplib writes the headers and the body separately: with Nagle on, a batch body waits for
  // the ACK of the headers, which the server delays by ~40 ms (curl sets TCP_NODELAY too).
  impl->client.set_tcp_nodelay(true);
  const auto whole = static_cast<time_t>(config.timeout_s);
  const auto micros = static_cast<time_t>((config.timeout_s - static_cast<double>(whole)) * 1e6);
  impl->client.set_connection_timeout(whole, micros);
  impl->client.set_read_timeout(whole, micros);
  impl->client.set_write_timeout(whole, micros);
  impl->client.set_keep_alive(true);
  if (config.token) impl->client.set_bearer_token_auth(*config.token);
  impl->headers.emplace("User-Agent", "magcal/0.1");
  impl->headers.emplace("Accept", "application/json, application/problem+json");
  return std::unique_ptr<HttpClient>(new HttpClient(std::move(impl), config.url));
}

HttpClient::HttpClient(std::unique_ptr<Impl> impl, std::string url)
    : impl_(std::move(impl)), url_(std::move(url)) {}
HttpClient::~HttpClient() = default;

HttpResult HttpClient::get(const std::string& target) {
  return to_result(impl_->client.Get(impl_->prefix + target, impl_->headers));
}

HttpResult HttpClient::del(const std::string& target) {
  return to_result(impl_->client.Delete(impl_->prefix + target, impl_->headers));
}

HttpResult HttpClient::put(const std::string& target, const std::string& body,
                           const std::string& content_type) {
  return to_result(impl_->client.Put(impl_->prefix + target, impl_->headers, body, content_type));
}

HttpResult HttpClient::post(const std::string& target, std::string_view body,
                            const std::string& content_type, const Progress& progress,
                            const std::optional<std::string>& idempotency_key) {
  // A content provider with a known length: the request carries Content-Length (magcald refuses
  // chunked bodies) and we learn how far the upload has got.
  auto provider = [body, &progress](std::size_t offset, std::size_t length,
                                    httplib::DataSink& sink) {
    const std::size_t n = std::min({length, kUploadChunkBytes, body.size() - offset});
    if (!sink.write(body.data() + offset, n)) return false;
    if (progress) progress(offset + n, body.size());
    return true;
  };
  httplib::Headers headers = impl_->headers;
  if (idempotency_key) headers.emplace("Idempotency-Key", *idempotency_key);
  return to_result(
      impl_->client.Post(impl_->prefix + target, headers, body.size(), provider, content_type));
}

std::string url_encode(std::string_view value) {
  static constexpr char kHex[] = "0123456789ABCDEF";
  std::string out;
  out.reserve(value.size());
  for (unsigned char c : value) {
    if (std::isalnum(c) || c == '-' || c == '.' || c == '_' || c == '~') {
      out.push_back(static_cast<char>(c));
    } else {
      out.push_back('%');
      out.push_back(kHex[c >> 4]);
      out.push_back(kHex[c & 15]);
    }
  }
  return out;
}

}  // namespace magcal::cli
