// magcal/test_server.hpp — runs the real magcald binary for the tests that talk to it
// (integration, auth, CLI, crash, load, nginx) and for the load benchmark (bench/load).
//
// What it does, in order:
//   1. creates a private temporary directory (mkdtemp) that holds the SQLite file
//      <dir>/magcald.db and anything else a test wants to put there;
//   2. starts magcald with posix_spawn — `--listen 127.0.0.1:0 --db <dir>/magcald.db` plus the
//      caller's extra arguments and environment — with stdout and stderr on pipes;
//   3. drains both pipes on two reader threads for the whole life of the process (a full pipe
//      would block the server's access log and stall it), keeping stderr for the tests to read;
//   4. waits, bounded, for the stdout line `listening on http://HOST:PORT` and takes the real port
//      from it (port 0 picks a free one); if the process exits or the wait times out, start()
//      returns false with a message that quotes the captured stderr;
//   5. stop() sends SIGTERM and waits, bounded, for the exit status; kill() sends SIGKILL (crash
//      tests); restart() starts again on the same database; the destructor stops the process and
//      removes the directory (set MAGCAL_KEEP_TEST_DIR=1 to keep it for a post-mortem).
//
// Why a process and not an in-process httplib::Server: the tests must see what an operator sees —
// the flags, the stdout/stderr contract, signal handling, the exit status, and a database that
// outlives the process. No mocks of what we own.
//
// This library includes cpp-httplib and must never include Eigen (resolv.h `_res` macro).
#pragma once

#include <sys/types.h>

#include <chrono>
#include <cstddef>
#include <filesystem>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <httplib.h>

namespace magcal::test {

// Bounded wait for the `listening on` line. magcald opens (and quick_checks) the database before
// it listens; 20 s covers a cold start on a loaded 2-core machine with other builds running.
inline constexpr std::chrono::milliseconds kDefaultStartTimeout{20'000};
// Bounded wait for the exit after SIGTERM: idle keep-alive connections close at once, in-flight
// requests get magcald's drain grace (--drain-seconds, 10 s by default) for their I/O, so 15 s.
inline constexpr std::chrono::milliseconds kDefaultStopTimeout{15'000};
// Stderr kept in memory per process. The access log writes ~200 bytes per request; 8 MiB holds
// ~40,000 requests — more than any functional test makes. Beyond it the oldest half is dropped
// (load benchmarks turn capture off instead).
inline constexpr std::size_t kDefaultStderrCap = 8u << 20;

struct ServerOptions {
  // Path of the magcald binary. Empty: the environment variable MAGCALD_BINARY, else the path
  // CMake compiled in (MAGCALD_BINARY_PATH, i.e. $<TARGET_FILE:magcald>).
  std::string binary;
  std::string listen = "127.0.0.1:0";
  // Extra command-line arguments, appended after --listen and --db.
  std::vector<std::string> args;
  // Environment added to (or overriding) the test process's own environment.
  std::map<std::string, std::string> env;
  // Existing directory to use instead of a fresh temporary one (not removed by the destructor).
  std::optional<std::filesystem::path> dir;
  // Pass --db <dir>/magcald.db. Off for tests of the default / environment-variable database path.
  bool pass_db = true;
  std::chrono::milliseconds start_timeout = kDefaultStartTimeout;
  // false: stderr goes to /dev/null (load benchmarks: the access log would cost memory and CPU).
  bool capture_stderr = true;
  std::size_t stderr_cap = kDefaultStderrCap;
};

// How a magcald process ended.
struct ExitStatus {
  bool exited = false;  // exited normally (then `code` is the exit code)
  int code = -1;
  bool signaled = false;  // killed by a signal (then `signal` is its number)
  int signal = 0;
  std::string describe() const;  // "exit 0", "signal 9 (Killed)"
};

// Contract:
//   takes   ServerOptions; nothing happens until start().
//   returns start(): true once the server printed its listening line; false with *error set (the
//           reason, the command line and the captured stderr) otherwise — the process is then
//           reaped and nothing is left running.
//   can fail never throws except std::bad_alloc; all failures are status values.
//   threads one TestServer is driven by one test thread; the accessors (port, stderr_text, …) and
//           make_client() are safe to call from any thread while it runs.
class TestServer {
 public:
  explicit TestServer(ServerOptions options = {});
  ~TestServer();
  TestServer(const TestServer&) = delete;
  TestServer& operator=(const TestServer&) = delete;

  bool start(std::string* error);
  // SIGTERM and a bounded wait; SIGKILL if the wait runs out (then the status says signal 9 and
  // `timed_out` is set). Returns the exit status; nullopt if no process was running.
  std::optional<ExitStatus> stop(std::chrono::milliseconds timeout = kDefaultStopTimeout,
                                 bool* timed_out = nullptr);
  // SIGKILL and reap. For crash-safety tests.
  std::optional<ExitStatus> kill();
  // Sends `signo` without waiting (e.g. SIGTERM while requests are in flight; then wait_exit).
  bool send_signal(int signo);
  // Waits, bounded, for the process to exit on its own. nullopt on timeout (still running).
  std::optional<ExitStatus> wait_exit(std::chrono::milliseconds timeout);
  // stop() (if running) then start() on the same directory and database.
  bool restart(std::string* error);

  bool running() const;
  pid_t pid() const;
  const std::string& host() const { return host_; }
  int port() const { return port_; }
  std::string base_url() const;  // "http://127.0.0.1:PORT"
  const std::filesystem::path& dir() const { return dir_; }
  std::filesystem::path db_path() const { return dir_ / "magcald.db"; }
  std::string command_line() const;

  // A fresh keep-alive client for this server (read/write timeouts 10 s: a hung server fails the
  // test with an error instead of hanging ctest).
  std::unique_ptr<httplib::Client> make_client() const;

  // Everything the process wrote to stderr / stdout so far (stderr possibly trimmed, see cap).
  std::string stderr_text() const;
  std::string stdout_text() const;
  // Complete lines of stderr so far.
  std::vector<std::string> stderr_lines() const;

  // Memory of the running process from /proc/<pid>/status, in KiB: VmHWM (peak resident) and
  // VmRSS (current). nullopt when not running or unreadable.
  std::optional<long> peak_rss_kib() const;
  std::optional<long> rss_kib() const;

 private:
  struct Pipes;
  void reap(int status);
  ServerOptions options_;
  std::filesystem::path dir_;
  bool own_dir_ = false;
  std::string host_;
  int port_ = 0;
  std::vector<std::string> argv_;
  std::shared_ptr<Pipes> pipes_;
  pid_t pid_ = -1;
};

// ---- raw HTTP --------------------------------------------------------------------------------
// For requests cpp-httplib's client will not send as-is (chunked bodies with a Content-Length,
// wrong framing, partial bodies, slow clients) and for reading exactly what the server answers.

struct RawResponse {
  int status = 0;
  std::string reason;
  std::multimap<std::string, std::string> headers;  // names lower-cased
  std::string body;
  std::string header(const std::string& lowercase_name) const;  // first value or ""
};

// A TCP connection to 127.0.0.1:port driven byte by byte.
// Contract: every call returns a status (false / nullopt) instead of throwing; a closed or reset
// connection is a status, not a signal (MSG_NOSIGNAL).
class RawConnection {
 public:
  RawConnection() = default;
  ~RawConnection();
  RawConnection(const RawConnection&) = delete;
  RawConnection& operator=(const RawConnection&) = delete;

  bool connect(const std::string& host, int port, std::string* error);
  // Writes all of `bytes`; false if the peer closed or reset (the server may legitimately answer
  // and close before reading an oversized body).
  bool send(std::string_view bytes);
  // Reads one response (status line, headers, Content-Length or chunked body; or until close).
  std::optional<RawResponse> read_response(std::chrono::milliseconds timeout);
  // True once the peer has closed (reads EOF within `timeout`).
  bool wait_closed(std::chrono::milliseconds timeout);
  void close();
  int fd() const { return fd_; }

 private:
  bool fill(std::chrono::steady_clock::time_point deadline);
  int fd_ = -1;
  std::string buffer_;
};

// One-shot: connect, send `request`, read one response.
std::optional<RawResponse> raw_exchange(const std::string& host, int port, std::string_view request,
                                        std::chrono::milliseconds timeout, std::string* error);

// Prometheus text exposition parsed into samples: "name{labels}" → value.
struct MetricSample {
  std::string name;
  std::map<std::string, std::string> labels;
  double value = 0;
};
// Parses the text format (version 0.0.4). Returns nullopt + *error naming the first bad line.
std::optional<std::vector<MetricSample>> parse_prometheus_text(std::string_view text,
                                                               std::string* error);

}  // namespace magcal::test
