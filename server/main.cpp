// magcald — the calibration service binary.
//
//   magcald [--listen HOST:PORT] [--db PATH|URI] [--db-pool N] [--max-body BYTES] [--threads N]
//           [--web-root DIR] [--tokens FILE] [--insecure-open]      (access control: auth/)
//           [--drain-seconds N]
//   magcald backup --db PATH --out FILE
//   magcald migrate --from PATH --to URI [--force]
//
// Start-up: flags (environment variables as fallback, then built-in defaults) → open the database
// (SQLite: created with its folder; a corrupt or foreign file, or one another magcald holds, is
// refused and left alone. PostgreSQL: a URI; nothing local is created, and an unreachable server
// is retried while /readyz says 503) → bind → print
// exactly one line "listening on http://HOST:PORT" on stdout (the real port when 0 was asked
// for; flushed, since tests and scripts wait for it) → serve.
//
// Shutdown on SIGINT, SIGTERM or SIGHUP: the signals are blocked in every thread (the mask is set
// before any thread exists, and threads inherit it); one thread sigwait()s, flips readiness so
// /readyz answers 503, and starts the drain: httplib stops accepting, idle connections close, and
// requests in flight get --drain-seconds for their socket I/O (a client still sending after that
// is cut off, so a slow client cannot hold the shutdown); handlers already running finish. Then
// the Database destructor drains the writer, checkpoints the WAL and closes, and magcald exits 0.
// stop() called before the listener is running would be lost, so the signal thread repeats it
// until serve() has returned. SIGHUP drains like SIGTERM: the log goes to stderr, so there is no
// file to reopen. SIGUSR1 and SIGUSR2 mean nothing to magcald: logged and ignored (their default
// action would kill it without a drain). SIGPIPE is ignored (a client gone mid-write is a failed
// write, not a reason to die).
#include <pthread.h>
#include <signal.h>

#include <atomic>
#include <charconv>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <optional>
#include <string>
#include <thread>

#include "magcal/api/http_server.hpp"
#include "magcal/api/metrics.hpp"
#include "magcal/api/service.hpp"
#include "magcal/auth.hpp"
#include "magcal/storage.hpp"

#ifndef MAGCAL_DEFAULT_WEB_ROOT
#define MAGCAL_DEFAULT_WEB_ROOT ""
#endif

namespace {

constexpr const char* kDefaultListen = "127.0.0.1:8080";
constexpr const char* kDefaultDb = "./data/magcald.db";
// 8 MiB: a 200,000-sample CSV batch (the most one batch may carry) fits.
constexpr std::size_t kDefaultMaxBody = 8u << 20;
// Pool threads: httplib serves one keep-alive connection per thread for its whole life, so the
// pool must exceed the connections expected at once (the load target is 32) or they queue.
constexpr int kDefaultThreads = 64;
constexpr int kMaxThreads = 1024;
// Grace for connections' I/O after a shutdown signal: 10 s lets an 8 MiB upload still arriving
// over a 10 Mbit/s link (≈ 7 s) finish. compose.yaml gives the whole stop (the drain, handlers
// still running, the database close) 20 s. Largest: an hour.
constexpr int kDefaultDrainSeconds = 10;
constexpr int kMaxDrainSeconds = 3600;
// More pooled connections than this per replica would exhaust a PostgreSQL server's
// max_connections long before it helped (each connection is a server process).
constexpr int kMaxDbPool = 256;

constexpr const char* kUsage =
    "magcald — calibration service for MEMS magnetometers\n"
    "\n"
    "usage: magcald [options]\n"
    "       magcald backup --db PATH --out FILE\n"
    "       magcald migrate --from PATH --to postgresql://... [--force]\n"
    "\n"
    "options (environment variable in brackets):\n"
    "  --listen HOST:PORT   address to serve on; port 0 picks a free one  [MAGCAL_LISTEN]\n"
    "                       default 127.0.0.1:8080\n"
    "  --db PATH|URI        SQLite database file, created with its folder  [MAGCAL_DB]\n"
    "                       (one process per file), or a postgresql:// URI\n"
    "                       shared by several replicas; default ./data/magcald.db\n"
    "  --db-pool N          PostgreSQL read connections per process        [MAGCAL_DB_POOL]\n"
    "                       (besides the writer's own); default 4\n"
    "  --max-body BYTES     largest request body accepted (413 above)     [MAGCAL_MAX_BODY]\n"
    "                       default 8388608 (8 MiB); suffixes K, M allowed\n"
    "  --threads N          HTTP worker threads                            [MAGCAL_THREADS]\n"
    "                       default 64\n"
    "  --web-root DIR       dashboard files served at /                    [MAGCAL_WEB_ROOT]\n"
    "                       default " MAGCAL_DEFAULT_WEB_ROOT
    "\n"
    "  --tokens FILE        bearer tokens with roles (read/write/admin), one role:token a line;\n"
    "                       MAGCAL_TOKENS adds comma-separated role:token entries\n"
    "  --insecure-open      without tokens, allow listening on a non-loopback address\n"
    "  --drain-seconds N    grace for requests in flight at shutdown       [MAGCAL_DRAIN_SECONDS]\n"
    "                       (SIGTERM/SIGINT/SIGHUP), then their connections\n"
    "                       close; default 10, 0 to 3600\n"
    "  --no-access-log      do not write the JSON-lines access log to stderr\n"
    "  -h, --help           this text\n"
    "\n"
    "Once ready, prints one line on stdout: listening on http://HOST:PORT\n"
    "SIGINT/SIGTERM/SIGHUP: stop accepting, drain (bounded by --drain-seconds), close the\n"
    "database, exit 0. SIGUSR1/SIGUSR2 are ignored.\n";

struct Config {
  std::string listen = kDefaultListen;
  std::string db = kDefaultDb;
  int db_pool = 0;  // 0: storage's default (kDefaultPoolConnections)
  std::size_t max_body = kDefaultMaxBody;
  int threads = kDefaultThreads;
  std::string web_root = MAGCAL_DEFAULT_WEB_ROOT;
  bool access_log = true;
  std::string tokens_file;     // --tokens [MAGCAL_TOKENS_FILE]
  bool insecure_open = false;  // --insecure-open
  int drain_seconds = kDefaultDrainSeconds;
};

[[noreturn]] void fail(const std::string& message, int code = 2) {
  std::cerr << "magcald: " << message << "\n";
  std::exit(code);
}

std::optional<std::size_t> parse_size(std::string_view text) {
  std::size_t multiplier = 1;
  if (!text.empty() && (text.back() == 'K' || text.back() == 'k'))
    multiplier = 1024, text.remove_suffix(1);
  else if (!text.empty() && (text.back() == 'M' || text.back() == 'm'))
    multiplier = 1024 * 1024, text.remove_suffix(1);
  std::size_t v = 0;
  auto [ptr, ec] = std::from_chars(text.data(), text.data() + text.size(), v);
  if (text.empty() || ec != std::errc() || ptr != text.data() + text.size() || v == 0)
    return std::nullopt;
  if (v > SIZE_MAX / multiplier) return std::nullopt;
  return v * multiplier;
}

void apply_setting(Config& config, std::string_view name, const std::string& value) {
  if (name == "listen") {
    config.listen = value;
  } else if (name == "db") {
    if (value.empty()) fail("--db needs a path");
    config.db = value;
  } else if (name == "db-pool") {
    auto v = parse_size(value);
    if (!v || *v > static_cast<std::size_t>(kMaxDbPool))
      fail("--db-pool needs a number from 1 to " + std::to_string(kMaxDbPool));
    config.db_pool = static_cast<int>(*v);
  } else if (name == "max-body") {
    auto v = parse_size(value);
    if (!v) fail("--max-body needs a positive number of bytes");
    config.max_body = *v;
  } else if (name == "threads") {
    auto v = parse_size(value);
    if (!v || *v > static_cast<std::size_t>(kMaxThreads))
      fail("--threads needs a number from 1 to 1024");
    config.threads = static_cast<int>(*v);
  } else if (name == "web-root") {
    config.web_root = value;
  } else if (name == "tokens") {
    if (value.empty()) fail("--tokens needs a file");
    config.tokens_file = value;
  } else if (name == "drain-seconds") {
    int v = -1;
    auto [ptr, ec] = std::from_chars(value.data(), value.data() + value.size(), v);
    if (value.empty() || ec != std::errc() || ptr != value.data() + value.size() || v < 0 ||
        v > kMaxDrainSeconds)
      fail("--drain-seconds needs a whole number of seconds from 0 to " +
           std::to_string(kMaxDrainSeconds));
    config.drain_seconds = v;
  }
}

Config parse_config(int argc, char** argv) {
  Config config;
  const std::pair<const char*, const char*> env[] = {
      {"listen", "MAGCAL_LISTEN"},      {"db", "MAGCAL_DB"},
      {"db-pool", "MAGCAL_DB_POOL"},    {"max-body", "MAGCAL_MAX_BODY"},
      {"threads", "MAGCAL_THREADS"},    {"web-root", "MAGCAL_WEB_ROOT"},
      {"tokens", "MAGCAL_TOKENS_FILE"}, {"drain-seconds", "MAGCAL_DRAIN_SECONDS"}};
  for (auto [name, var] : env)
    if (const char* v = std::getenv(var); v && *v) apply_setting(config, name, v);
  for (int i = 1; i < argc; ++i) {
    std::string arg = argv[i];
    if (arg == "-h" || arg == "--help") {
      std::cout << kUsage;
      std::exit(0);
    }
    if (arg == "--no-access-log") {
      config.access_log = false;
      continue;
    }
    if (arg == "--insecure-open") {
      config.insecure_open = true;
      continue;
    }
    if (arg.rfind("--", 0) != 0) fail("unexpected argument '" + arg + "' (see --help)");
    std::string name = arg.substr(2), value;
    const auto eq = name.find('=');
    if (eq != std::string::npos) {
      value = name.substr(eq + 1);
      name = name.substr(0, eq);
    }
    if (name != "listen" && name != "db" && name != "db-pool" && name != "max-body" &&
        name != "threads" && name != "web-root" && name != "tokens" && name != "drain-seconds")
      fail("unknown option '--" + name + "' (see --help)");
    if (eq == std::string::npos) {
      if (i + 1 >= argc) fail("--" + name + " needs a value");
      value = argv[++i];
    }
    apply_setting(config, name, value);
  }
  return config;
}

// "127.0.0.1:8080", "[::1]:0", "localhost:9000" → host (brackets removed) and port.
bool split_listen(const std::string& listen, std::string* host, int* port) {
  const auto colon = listen.rfind(':');
  if (colon == std::string::npos || colon == 0) return false;
  std::string h = listen.substr(0, colon);
  if (h.size() >= 2 && h.front() == '[' && h.back() == ']') h = h.substr(1, h.size() - 2);
  const std::string p = listen.substr(colon + 1);
  int v = -1;
  auto [ptr, ec] = std::from_chars(p.data(), p.data() + p.size(), v);
  if (p.empty() || ec != std::errc() || ptr != p.data() + p.size() || v < 0 || v > 65535)
    return false;
  *host = h;
  *port = v;
  return true;
}

// Access control: tokens from --tokens FILE and/or MAGCAL_TOKENS. Messages name the
// file and line, never a token (magcal_auth guarantees it).
magcal::auth::TokenTable load_tokens(const Config& config) {
  magcal::auth::TokenTable tokens;
  if (!config.tokens_file.empty()) {
    std::string warning;
    auto loaded = magcal::auth::TokenTable::load_file(config.tokens_file, &warning);
    if (auto* error = std::get_if<std::string>(&loaded)) fail(*error);
    if (!warning.empty()) std::cerr << "magcald: warning: " << warning << "\n";
    tokens = std::get<magcal::auth::TokenTable>(loaded);
  }
  if (const char* env = std::getenv("MAGCAL_TOKENS"); env && *env) {
    auto parsed = magcal::auth::TokenTable::parse_env(env);
    if (auto* error = std::get_if<std::string>(&parsed)) fail(*error);
    if (auto error = tokens.merge(std::get<magcal::auth::TokenTable>(parsed))) fail(*error);
  }
  return tokens;
}

// The name of a signal magcald handles, for its log lines.
const char* signal_name(int sig) {
  switch (sig) {
    case SIGINT: return "SIGINT";
    case SIGTERM: return "SIGTERM";
    case SIGHUP: return "SIGHUP";
    case SIGUSR1: return "SIGUSR1";
    case SIGUSR2: return "SIGUSR2";
    default: return "other";
  }
}

bool is_loopback(const std::string& host) {
  return host == "localhost" || host == "::1" || host.rfind("127.", 0) == 0;
}

int run_backup(int argc, char** argv) {
  std::string db, out;
  for (int i = 2; i < argc; ++i) {
    std::string arg = argv[i];
    if ((arg == "--db" || arg == "--out") && i + 1 < argc)
      (arg == "--db" ? db : out) = argv[++i];
    else if (arg == "-h" || arg == "--help") {
      std::cout << kUsage;
      return 0;
    } else
      fail("backup: unexpected argument '" + arg + "'");
  }
  if (db.empty() || out.empty()) fail("backup needs --db PATH and --out FILE");
  if (magcal::storage::is_postgres_uri(db)) {
    fail("backup: " + db +
             " is a PostgreSQL database: back it up with pg_dump (or the server's replication / "
             "point-in-time recovery); magcald backup copies SQLite files",
         1);
  }
  magcal::storage::Status status = magcal::storage::backup_file(db, out);
  if (!status.ok()) fail("backup failed: " + status.message, 1);
  std::cout << "backed up " << db << " to " << out << "\n";
  return 0;
}

// The database location for messages: a URI's password (postgresql://user:secret@host/db) is
// replaced by "***" so that it never reaches a log.
std::string shown_location(const std::string& location) {
  const auto scheme = location.find("://");
  if (!magcal::storage::is_postgres_uri(location) || scheme == std::string::npos) return location;
  const auto authority = scheme + 3;
  const auto at = location.find('@', authority);
  const auto slash = location.find('/', authority);
  if (at == std::string::npos || (slash != std::string::npos && slash < at)) return location;
  const auto colon = location.find(':', authority);
  if (colon == std::string::npos || colon > at) return location;
  return location.substr(0, colon + 1) + "***" + location.substr(at);
}

// magcald migrate --from PATH --to URI [--force]: SQLite file → PostgreSQL, verified.
int run_migrate(int argc, char** argv) {
  std::string from, to;
  bool force = false;
  for (int i = 2; i < argc; ++i) {
    std::string arg = argv[i];
    if ((arg == "--from" || arg == "--to") && i + 1 < argc)
      (arg == "--from" ? from : to) = argv[++i];
    else if (arg == "--force")
      force = true;
    else if (arg == "-h" || arg == "--help") {
      std::cout << kUsage;
      return 0;
    } else
      fail("migrate: unexpected argument '" + arg + "'");
  }
  if (from.empty() || to.empty()) fail("migrate needs --from PATH and --to postgresql://...");
  magcal::storage::MigrationReport report;
  magcal::storage::Status status =
      magcal::storage::migrate_sqlite_to_postgres(from, to, force, &report);
  if (!status.ok()) {
    fail("migrate to " + shown_location(to) + " failed (" +
             std::string(magcal::storage::to_string(status.code)) + "): " + status.message +
             "; the PostgreSQL database was left as it was",
         1);
  }
  char hash[17];
  std::snprintf(hash, sizeof hash, "%016llx", static_cast<unsigned long long>(report.content_hash));
  std::cout << "migrated " << from << ": " << report.devices << " devices, " << report.batches
            << " batches, " << report.calibrations << " calibrations, " << report.suits
            << " suits (" << report.suit_members << " members); verified counts and content hash "
            << hash << "\n";
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc >= 2 && std::string_view(argv[1]) == "backup") return run_backup(argc, argv);
  if (argc >= 2 && std::string_view(argv[1]) == "migrate") return run_migrate(argc, argv);
  Config config = parse_config(argc, argv);
  std::string host;
  int port = 0;
  if (!split_listen(config.listen, &host, &port))
    fail("--listen needs HOST:PORT, got '" + config.listen + "'");
  const magcal::auth::TokenTable tokens = load_tokens(config);
  if (tokens.empty() && !is_loopback(host) && !config.insecure_open) {
    fail("no tokens configured (--tokens / MAGCAL_TOKENS): refusing to listen on " + host +
         " open to the network; listen on 127.0.0.1, configure tokens, or pass --insecure-open");
  }

  // Block the handled signals before any thread starts: every thread inherits the mask, so only
  // the sigwait() thread below ever sees them (what each one does: the top of this file).
  sigset_t handled_signals;
  sigemptyset(&handled_signals);
  for (int sig : {SIGINT, SIGTERM, SIGHUP, SIGUSR1, SIGUSR2}) sigaddset(&handled_signals, sig);
  pthread_sigmask(SIG_BLOCK, &handled_signals, nullptr);
  signal(SIGPIPE, SIG_IGN);

  // The SQLite backend creates the file's folder itself; a PostgreSQL URI creates nothing here.
  magcal::storage::OpenOptions open_options;
  open_options.path = config.db;
  open_options.pool_connections = config.db_pool;
  auto opened = magcal::storage::Database::open(open_options);
  if (!opened.ok()) {
    fail("cannot open database " + shown_location(config.db) + " (" +
             std::string(magcal::storage::to_string(opened.status.code)) +
             "): " + opened.status.message,
         1);
  }
  std::unique_ptr<magcal::storage::Database> db = std::move(*opened.value);
  if (magcal::storage::Status ping = db->ping(); !ping.ok()) {
    std::cerr << "magcald: database not reachable yet, retrying in the background (/readyz "
                 "answers 503 until it is): "
              << ping.message << "\n";
  }

  int exit_code = 0;
  {
    magcal::api::Metrics metrics;
    magcal::api::Service service(*db, metrics);
    magcal::api::HttpOptions http_options;
    http_options.max_body_bytes = config.max_body;
    http_options.threads = config.threads;
    http_options.web_root = config.web_root;
    http_options.access_log = config.access_log;
    http_options.tokens = tokens;
    magcal::api::HttpServer server(service, metrics, http_options);

    std::string error;
    std::optional<int> bound = server.bind(host, port, &error);
    if (!bound) fail(error, 1);

    std::atomic<bool> serving_done{false};
    std::atomic<bool> signalled{false};
    const std::chrono::milliseconds drain_grace = std::chrono::seconds(config.drain_seconds);
    std::thread signal_thread([&] {
      int sig = 0;
      for (;;) {
        sigwait(&handled_signals, &sig);
        if (serving_done.load()) return;  // woken by main after serve() failed
        if (sig != SIGUSR1 && sig != SIGUSR2) break;
        std::fprintf(stderr, "{\"event\":\"signal_ignored\",\"signal\":\"%s\"}\n",
                     signal_name(sig));
      }
      signalled = true;
      std::fprintf(stderr, "{\"event\":\"shutdown\",\"signal\":\"%s\",\"drain_seconds\":%d}\n",
                   signal_name(sig), config.drain_seconds);
      service.set_ready(false);
      while (!serving_done.load()) {
        server.stop(drain_grace);
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
      }
    });

    service.set_ready(true);
    const std::string shown_host = host.find(':') != std::string::npos ? "[" + host + "]" : host;
    std::printf("listening on http://%s:%d\n", shown_host.c_str(), *bound);
    std::fflush(stdout);

    const bool served = server.serve();
    serving_done = true;
    if (!signalled.load()) pthread_kill(signal_thread.native_handle(), SIGTERM);
    signal_thread.join();
    service.set_ready(false);
    if (!served && !signalled.load()) {
      std::fprintf(stderr, "magcald: the listener failed\n");
      exit_code = 1;
    }
  }
  db.reset();  // drains the writer, checkpoints (TRUNCATE), closes
  std::fprintf(stderr, "{\"event\":\"stopped\"}\n");
  return exit_code;
}
