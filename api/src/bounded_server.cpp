// bounded_server.cpp — the connection loop and the counting stream of BoundedServer (see the
// header for why and what). The socket calls mirror httplib's own SocketStream (poll for
// readiness within the read/write timeout, then one recv/send), with two differences: waits are
// cut into short slices so that a drain deadline ends them, and the bytes of a request header are
// counted before httplib gets them.
#include "bounded_server.hpp"

#include <netdb.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cassert>
#include <cerrno>
#include <cstring>
#include <string>

#include "magcal/api/problem.hpp"

namespace magcal::api {
namespace {

using Clock = DrainClock::Clock;

// Longest single poll() while waiting for a socket: how late a drain deadline (or the end of the
// keep-alive wait) may be noticed. 50 ms is invisible next to the deadline's seconds and costs a
// waiting thread 20 wake-ups a second.
constexpr std::chrono::milliseconds kPollSlice{50};
// After a refused header the rest of what the client is still sending is read and discarded for
// at most this long before the socket closes: closing with unread bytes makes the kernel send a
// reset, which destroys the answer before the client reads it. 2 s covers a 14 MB flood over a
// busy loopback; a slower sender loses the answer, not the server's memory (the discard buffer
// is the stream's own).
constexpr std::chrono::milliseconds kLingerTime{2000};
// Read buffer of a connection, like httplib's SocketStream: httplib reads a header one byte per
// call, so every call must not be a system call.
constexpr std::size_t kReadBufferBytes = 4096;

struct Timeouts {
  std::chrono::microseconds read;
  std::chrono::microseconds write;
};

bool address_of(const sockaddr_storage& addr, socklen_t length, std::string& ip, int& port) {
  if (addr.ss_family == AF_INET)
    port = ntohs(reinterpret_cast<const sockaddr_in&>(addr).sin_port);
  else if (addr.ss_family == AF_INET6)
    port = ntohs(reinterpret_cast<const sockaddr_in6&>(addr).sin6_port);
  else
    return false;
  std::array<char, NI_MAXHOST> host{};
  if (getnameinfo(reinterpret_cast<const sockaddr*>(&addr), length, host.data(), host.size(),
                  nullptr, 0, NI_NUMERICHOST) != 0)
    return false;
  ip = host.data();
  return true;
}

// The stream of one connection. Contract: used by one thread (the connection's); every failure
// is a -1 / false as httplib expects, never an exception.
class BoundedStream final : public httplib::Stream {
 public:
  BoundedStream(socket_t fd, Timeouts timeouts, const DrainClock& drain)
      : fd_(fd), timeouts_(timeouts), drain_(drain) {}

  bool is_readable() const override { return buffered() > 0 || wait(POLLIN, timeouts_.read); }
  bool is_writable() const override { return wait(POLLOUT, timeouts_.write); }

  ssize_t read(char* ptr, size_t size) override {
    if (failed_ || (buffered() == 0 && !refill())) return -1;
    std::size_t n = std::min(size, buffered());
    if (in_header_) n = admit_header_bytes(n);
    if (n == 0) return -1;
    std::memcpy(ptr, buffer_.data() + offset_, n);
    offset_ += n;
    return static_cast<ssize_t>(n);
  }

  ssize_t write(const char* ptr, size_t size) override {
    if (!wait(POLLOUT, timeouts_.write)) return -1;
    for (;;) {
      const ssize_t n = ::send(fd_, ptr, size, MSG_NOSIGNAL);
      if (n >= 0 || errno != EINTR) return n;
    }
  }

  void get_remote_ip_and_port(std::string& ip, int& port) const override {
    sockaddr_storage addr{};
    socklen_t length = sizeof addr;
    if (getpeername(fd_, reinterpret_cast<sockaddr*>(&addr), &length) == 0)
      address_of(addr, length, ip, port);
  }
  void get_local_ip_and_port(std::string& ip, int& port) const override {
    sockaddr_storage addr{};
    socklen_t length = sizeof addr;
    if (getsockname(fd_, reinterpret_cast<sockaddr*>(&addr), &length) == 0)
      address_of(addr, length, ip, port);
  }
  socket_t socket() const override { return fd_; }

  // Waits for the first byte of the next request: true when there is one to read. Idle for
  // `keep_alive` → false. Draining: true only if bytes are already there (that request is served,
  // as the last), else false at once.
  bool wait_for_request(std::chrono::seconds keep_alive) const {
    if (buffered() > 0) return true;
    const auto end = Clock::now() + keep_alive;
    for (;;) {
      if (drain_.draining()) return poll_once(POLLIN, std::chrono::milliseconds(0)) > 0;
      const int ready = poll_once(POLLIN, kPollSlice);
      if (ready != 0) return ready > 0;
      if (Clock::now() >= end) return false;
    }
  }

  // A new request: its header is counted from here.
  void begin_request() {
    in_header_ = true;
    failed_ = false;
    header_bytes_ = 0;
    line_bytes_ = 0;
    line_is_cr_ = false;
    lines_ = 0;
    refusal_ = HeaderRefusal::none;
  }
  HeaderRefusal refusal() const { return refusal_; }
  // The budget ran out before the request line ended: httplib gave up without answering.
  bool refused_in_request_line() const { return refusal_ != HeaderRefusal::none && lines_ == 0; }

  // Sends a complete answer of our own (httplib did not answer). Best effort.
  void send_all(std::string_view bytes) {
    while (!bytes.empty()) {
      const ssize_t n = write(bytes.data(), bytes.size());
      if (n <= 0) return;
      bytes.remove_prefix(static_cast<std::size_t>(n));
    }
  }

  // Ends our side, then reads and discards what the client still sends (bounded by kLingerTime
  // and the drain deadline) so that the answer arrives before the close.
  void linger() {
    ::shutdown(fd_, SHUT_WR);
    const auto end = Clock::now() + kLingerTime;
    while (Clock::now() < end && !drain_.past_deadline()) {
      const int ready = poll_once(POLLIN, kPollSlice);
      if (ready < 0) return;
      if (ready == 0) continue;
      const ssize_t n = ::recv(fd_, buffer_.data(), buffer_.size(), 0);
      if (n == 0 || (n < 0 && errno != EINTR && errno != EAGAIN)) return;
    }
  }

 private:
  std::size_t buffered() const { return length_ - offset_; }

  bool refill() {
    if (!wait(POLLIN, timeouts_.read)) return false;
    for (;;) {
      const ssize_t n = ::recv(fd_, buffer_.data(), buffer_.size(), 0);
      if (n > 0) {
        offset_ = 0;
        length_ = static_cast<std::size_t>(n);
        return true;
      }
      if (n == 0 || errno != EINTR) return false;
    }
  }

  // Of the next `n` buffered bytes, how many httplib may read while the header stays within the
  // limits; records the refusal when they do not all fit. The blank line ends the header phase.
  std::size_t admit_header_bytes(std::size_t n) {
    const char* bytes = buffer_.data() + offset_;
    for (std::size_t i = 0; i < n; ++i) {
      if (header_bytes_ == kMaxHeaderBytes) return refuse(HeaderRefusal::too_large, i);
      ++header_bytes_;
      const char byte = bytes[i];
      if (byte != '\n') {
        // A field line with its line end (the '\n' not counted yet) stays within the limit.
        if (++line_bytes_ >= kMaxHeaderFieldBytes && lines_ > 0)
          return refuse(HeaderRefusal::field_too_large, i);
        line_is_cr_ = line_bytes_ == 1 && byte == '\r';
        continue;
      }
      const bool blank_line = lines_ > 0 && (line_bytes_ == 0 || line_is_cr_);
      line_bytes_ = 0;
      line_is_cr_ = false;
      if (blank_line) {
        in_header_ = false;
        return i + 1;
      }
      // lines_ counts the request line and then each field.
      if (++lines_ > kMaxHeaderFields + 1) return refuse(HeaderRefusal::too_many_fields, i);
    }
    return n;
  }

  std::size_t refuse(HeaderRefusal why, std::size_t admitted) {
    refusal_ = why;
    in_header_ = false;
    failed_ = true;  // every read after the `admitted` bytes fails
    return admitted;
  }

  // One poll() of at most `timeout`, never past the drain deadline: > 0 ready, 0 not yet, < 0
  // failed or past the deadline.
  int poll_once(short events, std::chrono::milliseconds timeout) const {
    if (drain_.past_deadline()) return -1;
    pollfd p{fd_, events, 0};
    const int r = ::poll(&p, 1, static_cast<int>(timeout.count()));
    if (r < 0) return errno == EINTR ? 0 : -1;
    if (r > 0 && (p.revents & (POLLERR | POLLNVAL)) != 0) return -1;
    return r;
  }

  // Waits up to `timeout` for `events`, in slices.
  bool wait(short events, std::chrono::microseconds timeout) const {
    const auto end = Clock::now() + timeout;
    for (;;) {
      const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(end - Clock::now());
      const int ready =
          poll_once(events, std::clamp(left, std::chrono::milliseconds(0), kPollSlice));
      if (ready != 0) return ready > 0;
      if (Clock::now() >= end) return false;
    }
  }

  const socket_t fd_;
  const Timeouts timeouts_;
  const DrainClock& drain_;
  std::array<char, kReadBufferBytes> buffer_{};
  std::size_t offset_ = 0;
  std::size_t length_ = 0;
  // Header accounting of the current request.
  bool in_header_ = false;
  bool failed_ = false;
  std::size_t header_bytes_ = 0;
  std::size_t line_bytes_ = 0;  // of the current line, its '\n' not counted
  bool line_is_cr_ = false;     // the current line so far is a lone '\r'
  std::size_t lines_ = 0;
  HeaderRefusal refusal_ = HeaderRefusal::none;
};

// The stream of the connection this pool thread is serving (null between connections).
thread_local const BoundedStream* t_stream = nullptr;

std::string request_line_too_long_answer() {
  Problem problem = problem_for_status(414);
  problem.detail = "the request line is longer than " + std::to_string(kMaxHeaderBytes) + " bytes";
  const std::string body = render_problem(problem, "", "");
  return "HTTP/1.1 414 URI Too Long\r\nContent-Type: application/problem+json\r\n"
         "Connection: close\r\nContent-Length: " +
         std::to_string(body.size()) + "\r\n\r\n" + body;
}

}  // namespace

HeaderRefusal header_refusal() {
  return t_stream != nullptr ? t_stream->refusal() : HeaderRefusal::none;
}

std::string header_refusal_detail(HeaderRefusal refusal) {
  switch (refusal) {
    case HeaderRefusal::too_large:
      return "the request header is larger than " + std::to_string(kMaxHeaderBytes) + " bytes";
    case HeaderRefusal::too_many_fields:
      return "the request has more than " + std::to_string(kMaxHeaderFields) + " header fields";
    case HeaderRefusal::field_too_large:
      return "a request header field is longer than " + std::to_string(kMaxHeaderFieldBytes) +
             " bytes";
    case HeaderRefusal::none: break;
  }
  return "";
}

void DrainClock::start(std::chrono::milliseconds grace) {
  assert(grace.count() >= 0);
  Clock::rep expected = 0;
  const Clock::rep deadline = (Clock::now() + grace).time_since_epoch().count();
  deadline_.compare_exchange_strong(expected, std::max<Clock::rep>(deadline, 1));
  draining_.store(true, std::memory_order_release);
}

bool DrainClock::past_deadline() const {
  return draining() && Clock::now().time_since_epoch().count() >= deadline_.load();
}

void BoundedServer::drain(std::chrono::milliseconds grace) {
  drain_.start(grace);
  stop();
}

bool BoundedServer::process_and_close_socket(socket_t sock) {
  BoundedStream stream(
      sock,
      {std::chrono::seconds(read_timeout_sec_) + std::chrono::microseconds(read_timeout_usec_),
       std::chrono::seconds(write_timeout_sec_) + std::chrono::microseconds(write_timeout_usec_)},
      drain_);
  t_stream = &stream;
  bool served = false;
  for (std::size_t left = keep_alive_max_count_; left > 0; --left) {
    if (!stream.wait_for_request(std::chrono::seconds(keep_alive_timeout_sec_))) break;
    stream.begin_request();
    const bool last = left == 1 || drain_.draining();
    bool client_closes = false;
    served = process_request(stream, last, client_closes, nullptr);
    if (stream.refusal() != HeaderRefusal::none) {
      if (stream.refused_in_request_line()) stream.send_all(request_line_too_long_answer());
      stream.linger();
      break;
    }
    if (!served || client_closes || last) break;
  }
  t_stream = nullptr;
  ::shutdown(sock, SHUT_RDWR);
  ::close(sock);
  return served;
}

}  // namespace magcal::api
