// bounded_server.hpp — cpp-httplib's Server with a bounded request header and a bounded drain.
//
// cpp-httplib 0.11.4 reads a request header with no limit on the number of fields or their total
// size (detail::read_headers grows its line buffer and the header map until the client stops): a
// client sending a million fields makes the server hold them all, about 100 bytes of memory per
// field, and the pre-routing handler only runs once every field has been parsed. Its macros
// (CPPHTTPLIB_*) are compiled into Debian's shared library and change nothing from here.
//
// What it does offer: Server::process_and_close_socket, the function each pool thread runs for one
// accepted connection, is a (private) virtual function, and the function that serves one request
// on a Stream, process_request, is protected. BoundedServer overrides the first — exactly as
// httplib's own SSLServer does — and serves each request through its own Stream, which counts the
// bytes and lines httplib consumes while it reads the header:
//
//   * past kMaxHeaderBytes in all, past kMaxHeaderFields fields, or a field line longer than
//     kMaxHeaderFieldBytes, the stream reports a read failure; httplib then answers 400 through
//     the error handler, which turns it into a 431 problem (header_refusal() says why), and the
//     connection is closed after a bounded lingering read so that the client receives the answer
//     instead of a reset. A request line alone over the budget gets a fixed 414 answer;
//   * the header phase ends with the blank line after the last field: the body is bounded by the
//     pre-routing handler's Content-Length checks, not here.
//
// Drain: drain(grace) stops accepting (httplib's stop()) and gives every connection until
// now + grace for its socket I/O. Idle keep-alive connections close at once; a request being
// received or answered after the deadline fails its read or write and its connection closes. A
// handler already running is not interrupted (its work is CPU and database time, bounded by the
// request limits), so serve() returns at most `grace` plus the longest running handler later.
//
// This header includes httplib.h: only the HTTP translation units may include it (never next to
// Eigen, whose code breaks under resolv.h's `_res` macro).
#pragma once

#include <httplib.h>

#include <atomic>
#include <chrono>
#include <cstddef>
#include <string>

namespace magcal::api {

// Header limits. A browser sends well under 2 KiB of header and magcal's clients a few hundred
// bytes; nginx's default large_client_header_buffers (4 × 8 KiB) allows the same total, and
// Apache's LimitRequestFields has allowed 100 fields for decades. Per field: httplib's own line
// limit (CPPHTTPLIB_HEADER_MAX_LENGTH, 8192 in Debian's build), enforced here before the line is
// buffered instead of after.
inline constexpr std::size_t kMaxHeaderBytes = 32u << 10;
inline constexpr std::size_t kMaxHeaderFields = 100;
inline constexpr std::size_t kMaxHeaderFieldBytes = 8192;

// Why the request being read on this thread was cut off in its header, if it was.
enum class HeaderRefusal { none, too_large, too_many_fields, field_too_large };

// The refusal of the request whose header this thread is reading (none outside BoundedServer's
// threads). Read by the error handler to answer 431 instead of httplib's 400.
HeaderRefusal header_refusal();
// A sentence for the problem's detail, naming the limit that was passed.
std::string header_refusal_detail(HeaderRefusal refusal);

// The drain deadline shared by a server and its connections.
class DrainClock {
 public:
  using Clock = std::chrono::steady_clock;
  // Sets the deadline to now + grace, once; later calls keep the first deadline.
  void start(std::chrono::milliseconds grace);
  bool draining() const { return draining_.load(std::memory_order_acquire); }
  bool past_deadline() const;

 private:
  std::atomic<bool> draining_{false};
  std::atomic<Clock::rep> deadline_{0};
};

class BoundedServer final : public httplib::Server {
 public:
  // Contract: takes the grace period for connections' I/O (≥ 0); returns at once; safe from any
  // thread and more than once (the first deadline stays). serve() (listen_after_bind) returns
  // once every connection has closed.
  void drain(std::chrono::milliseconds grace);

 private:
  // One accepted connection, on a pool thread: its keep-alive loop of requests, then close.
  bool process_and_close_socket(socket_t sock) override;

  DrainClock drain_;
};

}  // namespace magcal::api
