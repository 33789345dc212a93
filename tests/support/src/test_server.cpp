// test_server.cpp — see magcal/test_server.hpp for what this does and why.
//
// Process plumbing notes:
//   * pipes are created O_CLOEXEC so that a magcald started by one test thread never inherits the
//     pipe ends of another (a leaked write end would keep a reader from ever seeing EOF);
//     posix_spawn's dup2 onto 0/1/2 clears the flag on the copies the child needs;
//   * the child gets an empty signal mask and default dispositions for SIGTERM, SIGINT and SIGPIPE
//     whatever the test process did (gtest or httplib may ignore SIGPIPE; ignored dispositions
//     survive exec);
//   * the child is reaped with waitpid(WNOHANG) polling so every wait is bounded.
#include "magcal/test_server.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <signal.h>
#include <spawn.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <condition_variable>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <mutex>
#include <sstream>
#include <thread>

extern char** environ;

namespace magcal::test {
namespace {

constexpr std::string_view kListeningPrefix = "listening on http://";
// Poll period while waiting for the child to exit: short enough not to slow tests down, long
// enough not to spin a core.
constexpr std::chrono::milliseconds kReapPoll{5};
// How much of stderr a start-up failure message quotes (the tail is where the reason is).
constexpr std::size_t kStartErrorStderrTail = 4000;
// Client timeouts: generous for a loaded machine, bounded so a hung server fails a test.
constexpr int kClientTimeoutSeconds = 10;

std::string errno_text(const char* what) { return std::string(what) + ": " + std::strerror(errno); }

std::string default_binary() {
  if (const char* env = std::getenv("MAGCALD_BINARY"); env != nullptr && *env != '\0') return env;
#ifdef MAGCALD_BINARY_PATH
  return MAGCALD_BINARY_PATH;
#else
  return "magcald";
#endif
}

std::string tail(const std::string& text, std::size_t n) {
  return text.size() <= n ? text : "…" + text.substr(text.size() - n);
}

}  // namespace

std::string ExitStatus::describe() const {
  if (exited) return "exit " + std::to_string(code);
  if (signaled) return "signal " + std::to_string(signal) + " (" + strsignal(signal) + ")";
  return "unknown";
}

// ---- output capture ----------------------------------------------------------------------------
// Shared between the TestServer and its two reader threads (shared_ptr: the threads may outlive
// a moved-from or destroyed server only until they are joined in ~Pipes).
struct TestServer::Pipes {
  std::mutex mutex;
  std::condition_variable changed;
  std::string out;
  std::string err;
  bool out_eof = false;
  bool err_eof = false;
  std::size_t err_cap = kDefaultStderrCap;
  std::thread out_reader;
  std::thread err_reader;

  void read_loop(int fd, bool is_err) {
    char chunk[16384];
    for (;;) {
      ssize_t n = ::read(fd, chunk, sizeof chunk);
      if (n < 0 && errno == EINTR) continue;
      std::lock_guard lock(mutex);
      if (n <= 0) {
        (is_err ? err_eof : out_eof) = true;
        changed.notify_all();
        break;
      }
      std::string& buffer = is_err ? err : out;
      buffer.append(chunk, static_cast<std::size_t>(n));
      if (is_err && buffer.size() > err_cap) buffer.erase(0, buffer.size() - err_cap / 2);
      changed.notify_all();
    }
    ::close(fd);
  }

  ~Pipes() {
    if (out_reader.joinable()) out_reader.join();
    if (err_reader.joinable()) err_reader.join();
  }
};

TestServer::TestServer(ServerOptions options) : options_(std::move(options)) {
  if (options_.binary.empty()) options_.binary = default_binary();
}

TestServer::~TestServer() {
  if (running()) stop();
  pipes_.reset();
  const char* keep = std::getenv("MAGCAL_KEEP_TEST_DIR");
  if (own_dir_ && !(keep != nullptr && std::string(keep) == "1")) {
    std::error_code ec;
    std::filesystem::remove_all(dir_, ec);
  }
}

std::string TestServer::command_line() const {
  std::string line;
  for (const auto& a : argv_) line += (line.empty() ? "" : " ") + a;
  return line;
}

bool TestServer::start(std::string* error) {
  auto fail = [&](std::string why) {
    if (error) *error = std::move(why);
    return false;
  };
  if (running()) return fail("TestServer::start: already running");
  if (dir_.empty()) {
    if (options_.dir) {
      dir_ = *options_.dir;
    } else {
      const char* tmp = std::getenv("TMPDIR");
      std::string templ = std::string(tmp && *tmp ? tmp : "/tmp") + "/magcald-test-XXXXXX";
      if (::mkdtemp(templ.data()) == nullptr) return fail(errno_text("mkdtemp"));
      dir_ = templ;
      own_dir_ = true;
    }
  }

  argv_ = {options_.binary, "--listen", options_.listen};
  if (options_.pass_db) {
    argv_.push_back("--db");
    argv_.push_back(db_path().string());
  }
  argv_.insert(argv_.end(), options_.args.begin(), options_.args.end());

  // Environment: ours, with the caller's overrides.
  std::map<std::string, std::string> env_map;
  for (char** e = environ; *e != nullptr; ++e) {
    std::string_view kv(*e);
    auto eq = kv.find('=');
    if (eq == std::string_view::npos) continue;
    env_map[std::string(kv.substr(0, eq))] = std::string(kv.substr(eq + 1));
  }
  for (const auto& [k, v] : options_.env) env_map[k] = v;
  std::vector<std::string> env_strings;
  for (const auto& [k, v] : env_map) env_strings.push_back(k + "=" + v);
  std::vector<char*> envp;
  for (auto& s : env_strings) envp.push_back(s.data());
  envp.push_back(nullptr);
  std::vector<char*> argv;
  for (auto& a : argv_) argv.push_back(a.data());
  argv.push_back(nullptr);

  int out_pipe[2];
  int err_pipe[2] = {-1, -1};
  if (::pipe2(out_pipe, O_CLOEXEC) != 0) return fail(errno_text("pipe2"));
  if (options_.capture_stderr && ::pipe2(err_pipe, O_CLOEXEC) != 0) {
    ::close(out_pipe[0]);
    ::close(out_pipe[1]);
    return fail(errno_text("pipe2"));
  }

  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, 0, "/dev/null", O_RDONLY, 0);
  posix_spawn_file_actions_adddup2(&actions, out_pipe[1], 1);
  if (options_.capture_stderr) {
    posix_spawn_file_actions_adddup2(&actions, err_pipe[1], 2);
  } else {
    posix_spawn_file_actions_addopen(&actions, 2, "/dev/null", O_WRONLY, 0);
  }
  posix_spawnattr_t attr;
  posix_spawnattr_init(&attr);
  sigset_t empty;
  sigemptyset(&empty);
  posix_spawnattr_setsigmask(&attr, &empty);
  sigset_t defaults;
  sigemptyset(&defaults);
  sigaddset(&defaults, SIGTERM);
  sigaddset(&defaults, SIGINT);
  sigaddset(&defaults, SIGPIPE);
  sigaddset(&defaults, SIGHUP);
  posix_spawnattr_setsigdefault(&attr, &defaults);
  posix_spawnattr_setflags(&attr, POSIX_SPAWN_SETSIGMASK | POSIX_SPAWN_SETSIGDEF);

  pid_t child = -1;
  int rc = ::posix_spawn(&child, argv_[0].c_str(), &actions, &attr, argv.data(), envp.data());
  posix_spawn_file_actions_destroy(&actions);
  posix_spawnattr_destroy(&attr);
  ::close(out_pipe[1]);
  if (err_pipe[1] >= 0) ::close(err_pipe[1]);
  if (rc != 0) {
    ::close(out_pipe[0]);
    if (err_pipe[0] >= 0) ::close(err_pipe[0]);
    return fail("posix_spawn " + argv_[0] + ": " + std::strerror(rc));
  }
  pid_ = child;

  auto pipes = std::make_shared<Pipes>();
  pipes->err_cap = options_.stderr_cap;
  pipes->err_eof = !options_.capture_stderr;
  pipes->out_reader = std::thread([p = pipes.get(), fd = out_pipe[0]] { p->read_loop(fd, false); });
  if (options_.capture_stderr) {
    pipes->err_reader =
        std::thread([p = pipes.get(), fd = err_pipe[0]] { p->read_loop(fd, true); });
  }
  pipes_ = pipes;

  // Wait for the listening line (or EOF = the process died, or the deadline).
  std::string line;
  bool found = false;
  {
    std::unique_lock lock(pipes->mutex);
    const auto deadline = std::chrono::steady_clock::now() + options_.start_timeout;
    for (;;) {
      auto pos = pipes->out.find(kListeningPrefix);
      if (pos != std::string::npos) {
        auto end = pipes->out.find('\n', pos);
        if (end != std::string::npos) {
          line =
              pipes->out.substr(pos + kListeningPrefix.size(), end - pos - kListeningPrefix.size());
          found = true;
          break;
        }
      }
      if (pipes->out_eof) break;
      if (pipes->changed.wait_until(lock, deadline) == std::cv_status::timeout) break;
    }
  }
  if (found) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    auto colon = line.rfind(':');
    int port = 0;
    if (colon != std::string::npos) {
      std::from_chars(line.data() + colon + 1, line.data() + line.size(), port);
      host_ = line.substr(0, colon);
      if (host_.size() >= 2 && host_.front() == '[') host_ = host_.substr(1, host_.size() - 2);
    }
    if (port > 0 && port < 65536) {
      port_ = port;
      // A server listening on 0.0.0.0 / :: is reached through loopback.
      if (host_ == "0.0.0.0" || host_ == "::") host_ = "127.0.0.1";
      return true;
    }
    kill();
    return fail("magcald printed an unparsable listening line 'listening on http://" + line +
                "'\ncommand: " + command_line() + "\nstderr:\n" +
                tail(stderr_text(), kStartErrorStderrTail));
  }
  // Not ready: collect the reason, kill (if still alive) and reap.
  auto status = wait_exit(std::chrono::milliseconds(200));
  std::string how = status ? "magcald exited (" + status->describe() + ") before listening"
                           : "magcald did not print 'listening on http://HOST:PORT' within " +
                                 std::to_string(options_.start_timeout.count()) + " ms";
  if (!status) kill();
  // The process is gone, so both pipes reach EOF: join the readers to have all of its output.
  if (pipes->out_reader.joinable()) pipes->out_reader.join();
  if (pipes->err_reader.joinable()) pipes->err_reader.join();
  pipes_.reset();
  std::string err_text;
  std::string out_text;
  {
    std::lock_guard lock(pipes->mutex);
    err_text = pipes->err;
    out_text = pipes->out;
  }
  return fail(how + "\ncommand: " + command_line() + "\nstdout:\n" +
              tail(out_text, kStartErrorStderrTail) + "\nstderr:\n" +
              tail(err_text, kStartErrorStderrTail));
}

void TestServer::reap(int) { pid_ = -1; }

std::optional<ExitStatus> TestServer::wait_exit(std::chrono::milliseconds timeout) {
  if (pid_ <= 0) return std::nullopt;
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  for (;;) {
    int status = 0;
    pid_t r = ::waitpid(pid_, &status, WNOHANG);
    if (r == pid_) {
      ExitStatus s;
      if (WIFEXITED(status)) {
        s.exited = true;
        s.code = WEXITSTATUS(status);
      } else if (WIFSIGNALED(status)) {
        s.signaled = true;
        s.signal = WTERMSIG(status);
      }
      reap(status);
      return s;
    }
    if (r < 0 && errno != EINTR) {
      pid_ = -1;
      return std::nullopt;
    }
    if (std::chrono::steady_clock::now() >= deadline) return std::nullopt;
    std::this_thread::sleep_for(kReapPoll);
  }
}

bool TestServer::send_signal(int signo) { return pid_ > 0 && ::kill(pid_, signo) == 0; }

std::optional<ExitStatus> TestServer::stop(std::chrono::milliseconds timeout, bool* timed_out) {
  if (timed_out) *timed_out = false;
  if (pid_ <= 0) return std::nullopt;
  send_signal(SIGTERM);
  auto status = wait_exit(timeout);
  if (!status) {
    if (timed_out) *timed_out = true;
    status = kill();
  }
  return status;
}

std::optional<ExitStatus> TestServer::kill() {
  if (pid_ <= 0) return std::nullopt;
  send_signal(SIGKILL);
  // SIGKILL cannot be caught; the kernel reaps quickly. The bound only guards against a bug here.
  return wait_exit(std::chrono::milliseconds(10'000));
}

bool TestServer::restart(std::string* error) {
  if (running()) stop();
  pipes_.reset();
  port_ = 0;
  return start(error);
}

bool TestServer::running() const { return pid_ > 0; }
pid_t TestServer::pid() const { return pid_; }

std::string TestServer::base_url() const { return "http://" + host_ + ":" + std::to_string(port_); }

std::unique_ptr<httplib::Client> TestServer::make_client() const {
  auto client = std::make_unique<httplib::Client>(host_, port_);
  client->set_keep_alive(true);
  // Like curl and real capture clients: without it every request with a body waits ~40 ms
  // (Nagle holds the body until the server's delayed ACK of the headers).
  client->set_tcp_nodelay(true);
  client->set_connection_timeout(kClientTimeoutSeconds, 0);
  client->set_read_timeout(kClientTimeoutSeconds, 0);
  client->set_write_timeout(kClientTimeoutSeconds, 0);
  return client;
}

std::string TestServer::stderr_text() const {
  auto p = pipes_;
  if (!p) return {};
  std::lock_guard lock(p->mutex);
  return p->err;
}

std::string TestServer::stdout_text() const {
  auto p = pipes_;
  if (!p) return {};
  std::lock_guard lock(p->mutex);
  return p->out;
}

std::vector<std::string> TestServer::stderr_lines() const {
  std::vector<std::string> lines;
  std::string text = stderr_text();
  std::size_t start = 0;
  for (;;) {
    auto nl = text.find('\n', start);
    if (nl == std::string::npos) break;
    lines.push_back(text.substr(start, nl - start));
    start = nl + 1;
  }
  return lines;
}

namespace {
std::optional<long> proc_status_kib(pid_t pid, std::string_view key) {
  if (pid <= 0) return std::nullopt;
  std::ifstream in("/proc/" + std::to_string(pid) + "/status");
  std::string line;
  while (std::getline(in, line)) {
    if (line.compare(0, key.size(), key) == 0 && line.size() > key.size() &&
        line[key.size()] == ':') {
      std::istringstream fields(line.substr(key.size() + 1));
      long value = 0;
      if (fields >> value) return value;
    }
  }
  return std::nullopt;
}
}  // namespace

std::optional<long> TestServer::peak_rss_kib() const { return proc_status_kib(pid_, "VmHWM"); }
std::optional<long> TestServer::rss_kib() const { return proc_status_kib(pid_, "VmRSS"); }

// ---- raw HTTP ----------------------------------------------------------------------------------

std::string RawResponse::header(const std::string& lowercase_name) const {
  auto it = headers.find(lowercase_name);
  return it == headers.end() ? std::string() : it->second;
}

RawConnection::~RawConnection() { close(); }

void RawConnection::close() {
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
  buffer_.clear();
}

bool RawConnection::connect(const std::string& host, int port, std::string* error) {
  close();
  fd_ = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
  if (fd_ < 0) {
    if (error) *error = errno_text("socket");
    return false;
  }
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_port = htons(static_cast<uint16_t>(port));
  if (::inet_pton(AF_INET, host.c_str(), &addr.sin_addr) != 1) {
    if (error) *error = "not an IPv4 address: " + host;
    close();
    return false;
  }
  if (::connect(fd_, reinterpret_cast<sockaddr*>(&addr), sizeof addr) != 0) {
    if (error) *error = errno_text("connect");
    close();
    return false;
  }
  int one = 1;
  ::setsockopt(fd_, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
  return true;
}

bool RawConnection::send(std::string_view bytes) {
  while (!bytes.empty()) {
    ssize_t n = ::send(fd_, bytes.data(), bytes.size(), MSG_NOSIGNAL);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) return false;
    bytes.remove_prefix(static_cast<std::size_t>(n));
  }
  return true;
}

// Reads more bytes into buffer_; false on EOF, error or deadline.
bool RawConnection::fill(std::chrono::steady_clock::time_point deadline) {
  for (;;) {
    auto left = std::chrono::duration_cast<std::chrono::milliseconds>(
        deadline - std::chrono::steady_clock::now());
    if (left.count() <= 0) return false;
    pollfd p{fd_, POLLIN, 0};
    int r = ::poll(&p, 1, static_cast<int>(left.count()));
    if (r < 0 && errno == EINTR) continue;
    if (r <= 0) return false;
    char chunk[16384];
    ssize_t n = ::recv(fd_, chunk, sizeof chunk, 0);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) return false;
    buffer_.append(chunk, static_cast<std::size_t>(n));
    return true;
  }
}

std::optional<RawResponse> RawConnection::read_response(std::chrono::milliseconds timeout) {
  if (fd_ < 0) return std::nullopt;
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  std::size_t head_end;
  while ((head_end = buffer_.find("\r\n\r\n")) == std::string::npos) {
    if (!fill(deadline)) return std::nullopt;
  }
  RawResponse res;
  std::istringstream head(buffer_.substr(0, head_end));
  std::string line;
  std::getline(head, line);
  if (!line.empty() && line.back() == '\r') line.pop_back();
  {
    std::istringstream status_line(line);
    std::string version;
    status_line >> version >> res.status;
    std::getline(status_line, res.reason);
    if (!res.reason.empty() && res.reason.front() == ' ') res.reason.erase(0, 1);
  }
  while (std::getline(head, line)) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    auto colon = line.find(':');
    if (colon == std::string::npos) continue;
    std::string name = line.substr(0, colon);
    std::transform(name.begin(), name.end(), name.begin(),
                   [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
    std::string value = line.substr(colon + 1);
    value.erase(0, value.find_first_not_of(" \t"));
    res.headers.emplace(std::move(name), std::move(value));
  }
  buffer_.erase(0, head_end + 4);

  const bool no_body =
      res.status == 204 || res.status == 304 || (res.status >= 100 && res.status < 200);
  if (no_body) return res;
  if (auto te = res.header("transfer-encoding"); te.find("chunked") != std::string::npos) {
    for (;;) {
      std::size_t eol;
      while ((eol = buffer_.find("\r\n")) == std::string::npos) {
        if (!fill(deadline)) return std::nullopt;
      }
      std::size_t size = std::strtoul(buffer_.substr(0, eol).c_str(), nullptr, 16);
      while (buffer_.size() < eol + 2 + size + 2) {
        if (!fill(deadline)) return std::nullopt;
      }
      res.body.append(buffer_, eol + 2, size);
      buffer_.erase(0, eol + 2 + size + 2);
      if (size == 0) return res;
    }
  }
  if (auto cl = res.header("content-length"); !cl.empty()) {
    std::size_t length = std::strtoull(cl.c_str(), nullptr, 10);
    while (buffer_.size() < length) {
      if (!fill(deadline)) return std::nullopt;
    }
    res.body = buffer_.substr(0, length);
    buffer_.erase(0, length);
    return res;
  }
  while (fill(deadline)) {}
  res.body = std::move(buffer_);
  buffer_.clear();
  return res;
}

bool RawConnection::wait_closed(std::chrono::milliseconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  for (;;) {
    auto left = std::chrono::duration_cast<std::chrono::milliseconds>(
        deadline - std::chrono::steady_clock::now());
    if (left.count() <= 0) return false;
    pollfd p{fd_, POLLIN, 0};
    int r = ::poll(&p, 1, static_cast<int>(left.count()));
    if (r < 0 && errno == EINTR) continue;
    if (r <= 0) return false;
    char chunk[4096];
    ssize_t n = ::recv(fd_, chunk, sizeof chunk, 0);
    if (n == 0 || (n < 0 && errno != EINTR && errno != EAGAIN)) return true;
  }
}

std::optional<RawResponse> raw_exchange(const std::string& host, int port, std::string_view request,
                                        std::chrono::milliseconds timeout, std::string* error) {
  RawConnection conn;
  if (!conn.connect(host, port, error)) return std::nullopt;
  conn.send(request);  // a refused oversized body may be cut short by the server: read anyway
  auto res = conn.read_response(timeout);
  if (!res && error)
    *error = "no (complete) response within " + std::to_string(timeout.count()) + " ms";
  return res;
}

// ---- Prometheus text format
// -----------------------------------------------------------------------

std::optional<std::vector<MetricSample>> parse_prometheus_text(std::string_view text,
                                                               std::string* error) {
  std::vector<MetricSample> samples;
  std::size_t line_no = 0;
  auto fail = [&](const std::string& why, std::string_view line) {
    if (error) *error = "line " + std::to_string(line_no) + ": " + why + ": " + std::string(line);
    return std::nullopt;
  };
  auto is_name_start = [](char c) {
    return std::isalpha(static_cast<unsigned char>(c)) || c == '_' || c == ':';
  };
  auto is_name_char = [&](char c) {
    return is_name_start(c) || std::isdigit(static_cast<unsigned char>(c));
  };
  while (!text.empty()) {
    ++line_no;
    auto nl = text.find('\n');
    std::string_view line = text.substr(0, nl);
    text = nl == std::string_view::npos ? std::string_view() : text.substr(nl + 1);
    if (line.empty()) continue;
    if (line.front() == '#') {
      // "# HELP name text" / "# TYPE name counter|gauge|histogram|summary|untyped" / comment.
      if (line.rfind("# TYPE ", 0) == 0) {
        std::istringstream f{std::string(line.substr(7))};
        std::string name, type;
        f >> name >> type;
        static const char* kTypes[] = {"counter", "gauge", "histogram", "summary", "untyped"};
        if (std::find(std::begin(kTypes), std::end(kTypes), type) == std::end(kTypes))
          return fail("unknown metric type '" + type + "'", line);
      }
      continue;
    }
    MetricSample s;
    std::size_t i = 0;
    if (!is_name_start(line[0])) return fail("bad metric name", line);
    while (i < line.size() && is_name_char(line[i])) ++i;
    s.name = std::string(line.substr(0, i));
    if (i < line.size() && line[i] == '{') {
      ++i;
      for (;;) {
        while (i < line.size() && (line[i] == ' ' || line[i] == ',')) ++i;
        if (i < line.size() && line[i] == '}') {
          ++i;
          break;
        }
        std::size_t ns = i;
        if (i >= line.size() || !is_name_start(line[i])) return fail("bad label name", line);
        while (i < line.size() && is_name_char(line[i])) ++i;
        std::string label(line.substr(ns, i - ns));
        if (i + 1 >= line.size() || line[i] != '=' || line[i + 1] != '"')
          return fail("label without =\"value\"", line);
        i += 2;
        std::string value;
        while (i < line.size() && line[i] != '"') {
          if (line[i] == '\\' && i + 1 < line.size()) {
            char e = line[i + 1];
            value += e == 'n' ? '\n' : e;
            i += 2;
          } else {
            value += line[i++];
          }
        }
        if (i >= line.size()) return fail("unterminated label value", line);
        ++i;  // closing quote
        s.labels[label] = value;
      }
    }
    if (i >= line.size() || (line[i] != ' ' && line[i] != '\t')) return fail("no value", line);
    while (i < line.size() && (line[i] == ' ' || line[i] == '\t')) ++i;
    std::string_view rest = line.substr(i);
    std::string value_text(rest.substr(0, rest.find(' ')));
    if (value_text == "+Inf") {
      s.value = HUGE_VAL;
    } else if (value_text == "-Inf") {
      s.value = -HUGE_VAL;
    } else if (value_text == "NaN") {
      s.value = NAN;
    } else {
      auto [p, ec] =
          std::from_chars(value_text.data(), value_text.data() + value_text.size(), s.value);
      if (ec != std::errc() || p != value_text.data() + value_text.size())
        return fail("bad value '" + value_text + "'", line);
    }
    samples.push_back(std::move(s));
  }
  return samples;
}

}  // namespace magcal::test
