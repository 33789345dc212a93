// pg_cluster.cpp — see magcal/pg_cluster.hpp.
#include "magcal/pg_cluster.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <libpq-fe.h>
#include <netinet/in.h>
#include <pwd.h>
#include <spawn.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <vector>

extern char** environ;

namespace magcal::test {
namespace {

constexpr const char* kDefaultBin = "/usr/lib/postgresql/15/bin";
// Enough for several test processes at once, each with a pool of 16 per open database, two
// replicas per integration test and the listeners (the server's default is 100).
constexpr int kMaxConnections = 300;
// pg_ctl -w waits at most this long for start / stop (a loaded 2-core machine starts in ~1 s).
constexpr const char* kPgCtlWaitSeconds = "60";

std::string bin_dir() {
  const char* custom = std::getenv("MAGCAL_PG_BIN");
  return custom != nullptr && *custom != '\0' ? custom : kDefaultBin;
}

std::string read_file(const std::string& path) {
  std::ifstream file(path);
  std::stringstream text;
  text << file.rdbuf();
  return text.str();
}

// Runs argv with stdout and stderr appended to `log`; true on exit status 0.
bool run(const std::vector<std::string>& argv, const std::string& log, std::string* error) {
  std::vector<char*> args;
  for (const std::string& arg : argv) args.push_back(const_cast<char*>(arg.c_str()));
  args.push_back(nullptr);
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, STDIN_FILENO, "/dev/null", O_RDONLY, 0);
  posix_spawn_file_actions_addopen(&actions, STDOUT_FILENO, log.c_str(),
                                   O_WRONLY | O_CREAT | O_APPEND, 0644);
  posix_spawn_file_actions_adddup2(&actions, STDOUT_FILENO, STDERR_FILENO);
  pid_t pid = -1;
  const int spawned = posix_spawnp(&pid, args[0], &actions, nullptr, args.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  std::string command;
  for (const std::string& arg : argv) command += (command.empty() ? "" : " ") + arg;
  if (spawned != 0) {
    if (error) *error = "cannot run " + command + ": " + std::strerror(spawned);
    return false;
  }
  int status = 0;
  while (waitpid(pid, &status, 0) < 0 && errno == EINTR) {}
  if (WIFEXITED(status) && WEXITSTATUS(status) == 0) return true;
  if (error) *error = command + " failed; its log:\n" + read_file(log);
  return false;
}

// Server commands run as `postgres` when we are root (the server refuses root).
std::vector<std::string> as_server_user(std::vector<std::string> argv) {
  if (geteuid() != 0) return argv;
  std::vector<std::string> wrapped = {"runuser", "-u", "postgres", "--"};
  wrapped.insert(wrapped.end(), argv.begin(), argv.end());
  return wrapped;
}

int free_port() {
  const int fd = socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
  if (fd < 0) return -1;
  sockaddr_in address{};
  address.sin_family = AF_INET;
  address.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  socklen_t length = sizeof address;
  int port = -1;
  if (bind(fd, reinterpret_cast<sockaddr*>(&address), sizeof address) == 0 &&
      getsockname(fd, reinterpret_cast<sockaddr*>(&address), &length) == 0) {
    port = ntohs(address.sin_port);
  }
  close(fd);
  return port;
}

std::string random_suffix() {
  static std::mt19937_64 random(std::random_device{}() ^ static_cast<uint64_t>(getpid()));
  static const char kHex[] = "0123456789abcdef";
  std::string text;
  uint64_t bits = random();
  for (int i = 0; i < 12; ++i, bits >>= 4) text += kHex[bits & 0xf];
  return text;
}

constexpr char kNotInstalled[] = "PostgreSQL is not installed";

}  // namespace

bool PgCluster::not_installed(const std::string& error) {
  return error.find(kNotInstalled) != std::string::npos;
}

std::optional<std::string> PgCluster::shared_database_uri(std::string* error) {
  PgCluster* cluster = shared(error);
  return cluster ? cluster->new_database_uri(error) : std::nullopt;
}

std::unique_ptr<PgCluster> PgCluster::start(std::string* error) {
  if (!std::filesystem::exists(bin_dir() + "/initdb")) {
    if (error) *error = std::string(kNotInstalled) + " (no " + bin_dir() + "/initdb)";
    return nullptr;
  }
  std::string pattern = "/tmp/magcal-pg-XXXXXX";
  if (mkdtemp(pattern.data()) == nullptr) {
    if (error) *error = std::string("mkdtemp: ") + std::strerror(errno);
    return nullptr;
  }
  std::unique_ptr<PgCluster> cluster(new PgCluster(pattern, free_port(), /*owned=*/true));
  if (geteuid() == 0) {
    const passwd* user = getpwnam("postgres");
    if (user == nullptr || chown(pattern.c_str(), user->pw_uid, user->pw_gid) != 0) {
      if (error) *error = "no postgres user to run the server as (is postgresql installed?)";
      return nullptr;
    }
  }
  const std::string log = pattern + "/initdb.log";
  if (!run(as_server_user({bin_dir() + "/initdb", "-D", pattern + "/data", "-E", "UTF8",
                           "--locale=C", "-A", "trust", "-U", "postgres", "--no-sync"}),
           log, error)) {
    return nullptr;
  }
  if (!cluster->start_again(error)) return nullptr;
  return cluster;
}

PgCluster* PgCluster::shared(std::string* error) {
  static std::unique_ptr<PgCluster> cluster;
  static std::string failure;
  static bool tried = false;
  if (!tried) {
    tried = true;
    const char* coordinates = std::getenv("MAGCAL_TEST_PG_CLUSTER");
    if (coordinates != nullptr && *coordinates != '\0') {
      const std::string text = read_file(coordinates);
      if (text.rfind("unavailable", 0) == 0) {
        failure = "the ctest fixture could not start PostgreSQL: " + text;
      } else {
        cluster = attach(text, /*owned=*/false);
        if (!cluster)
          failure = "cannot read the cluster coordinates in " + std::string(coordinates);
      }
    } else {
      cluster = start(&failure);
    }
  }
  if (!cluster && error) *error = failure;
  return cluster.get();
}

std::string PgCluster::coordinates() const { return folder_ + " " + std::to_string(port_); }

std::unique_ptr<PgCluster> PgCluster::attach(const std::string& coordinates, bool owned) {
  std::istringstream in(coordinates);
  std::string folder;
  int port = 0;
  if (!(in >> folder >> port) || port <= 0) return nullptr;
  return std::unique_ptr<PgCluster>(new PgCluster(folder, port, owned));
}

PgCluster::~PgCluster() {
  if (!owned_) return;
  std::string ignored;
  pg_ctl("stop", &ignored);
  std::error_code error;
  std::filesystem::remove_all(folder_, error);
}

bool PgCluster::pg_ctl(const std::string& action, std::string* error) {
  std::vector<std::string> argv = {bin_dir() + "/pg_ctl", "-D", folder_ + "/data", "-w", "-t",
                                   kPgCtlWaitSeconds};
  if (action == "stop" || action == "restart") {
    argv.insert(argv.end(), {"-m", "immediate"});
  }
  if (action == "start" || action == "restart") {
    argv.insert(argv.end(), {"-l", folder_ + "/server.log", "-o",
                             "-c listen_addresses=127.0.0.1 -c port=" + std::to_string(port_) +
                                 " -c unix_socket_directories=" + folder_ +
                                 " -c fsync=on -c synchronous_commit=on -c max_connections=" +
                                 std::to_string(kMaxConnections)});
  }
  argv.push_back(action);
  return run(as_server_user(argv), folder_ + "/pg_ctl.log", error);
}

bool PgCluster::stop_immediate(std::string* error) { return pg_ctl("stop", error); }
bool PgCluster::start_again(std::string* error) { return pg_ctl("start", error); }
bool PgCluster::restart_immediate(std::string* error) { return pg_ctl("restart", error); }

std::string PgCluster::base_uri() const {
  // No TLS or GSSAPI negotiation on loopback: the test server offers neither, and skipping them
  // keeps Kerberos / OpenSSL initialisation (and their one-time allocations, which
  // LeakSanitizer would report) out of every test process.
  return "postgresql://postgres@127.0.0.1:" + std::to_string(port_) +
         "/postgres?sslmode=disable&gssencmode=disable";
}

std::optional<std::string> PgCluster::new_database_uri(std::string* error) {
  const std::string schema = "t_" + random_suffix();
  if (!query(base_uri(), "CREATE SCHEMA " + schema, error)) return std::nullopt;
  return base_uri() + "&options=-csearch_path%3D" + schema;
}

std::optional<std::string> PgCluster::query(const std::string& uri, const std::string& sql,
                                            std::string* error) {
  PGconn* connection = PQconnectdb(uri.c_str());
  std::optional<std::string> value;
  if (PQstatus(connection) != CONNECTION_OK) {
    if (error) *error = "cannot connect to " + uri + ": " + PQerrorMessage(connection);
    PQfinish(connection);
    return value;
  }
  PGresult* result = PQexec(connection, sql.c_str());
  const ExecStatusType status = PQresultStatus(result);
  if (status == PGRES_TUPLES_OK || status == PGRES_COMMAND_OK) {
    value = PQntuples(result) > 0 && PQnfields(result) > 0 ? PQgetvalue(result, 0, 0) : "";
  } else if (error) {
    *error = sql + ": " + PQresultErrorMessage(result);
  }
  PQclear(result);
  PQfinish(connection);
  return value;
}

}  // namespace magcal::test
