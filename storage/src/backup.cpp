// backup.cpp — online backup with SQLite's backup API.
//
// The source is opened read-only (it may be the live database of a running magcald, or of
// another process). sqlite3_backup_step(-1) copies every page inside one read transaction, so
// the copy is one consistent snapshot even while a writer keeps committing (WAL readers never
// block writers). Stepping in chunks instead would restart the copy each time another connection
// writes, possibly forever under steady load.
//
// The copy is written to "<out>.partial", checked with PRAGMA integrity_check, fsynced, and only
// then renamed over <out> (and the folder fsynced), so <out> is either the old file or a complete
// verified backup — never a torn one.
#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <memory>
#include <thread>

#include "common.hpp"
#include "magcal/storage.hpp"
#include "schema.hpp"
#include "sqlite_connection.hpp"

namespace magcal::storage {
namespace {

using detail::Connection;

// How long to keep retrying a backup step that found the source locked (e.g. during WAL
// recovery by another process), and how long to sleep between tries.
constexpr int kBackupBusyTimeoutMs = 10'000;
constexpr int kBackupRetrySleepMs = 20;

Status errno_status(const std::string& what) {
  const int error_number = errno;
  const bool refused = error_number == EACCES || error_number == EROFS || error_number == EPERM ||
                       error_number == ENOSPC;
  return {refused ? StatusCode::read_only : StatusCode::io_error,
          what + ": " + std::strerror(error_number)};
}

Status fsync_path(const std::string& path, int flags) {
  const int fd = ::open(path.c_str(), flags | O_CLOEXEC);
  if (fd < 0) return errno_status("open " + path + " for fsync");
  const int rc = ::fsync(fd);
  Status status = rc == 0 ? Status{} : errno_status("fsync " + path);
  ::close(fd);
  return status;
}

Status copy_pages(Connection& source, Connection& destination) {
  sqlite3_backup* backup =
      sqlite3_backup_init(destination.handle(), "main", source.handle(), "main");
  if (backup == nullptr) {
    return detail::status_from_sqlite(destination.handle(), sqlite3_errcode(destination.handle()),
                                      "backup init");
  }
  int rc = SQLITE_OK;
  for (int waited_ms = 0;; waited_ms += kBackupRetrySleepMs) {
    rc = sqlite3_backup_step(backup, -1);
    const bool locked = rc == SQLITE_BUSY || rc == SQLITE_LOCKED;
    if (!locked || waited_ms >= kBackupBusyTimeoutMs) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(kBackupRetrySleepMs));
  }
  const int finish_rc = sqlite3_backup_finish(backup);
  if (rc != SQLITE_DONE) return detail::status_from_sqlite(nullptr, rc, "backup step");
  return detail::status_from_sqlite(destination.handle(), finish_rc, "backup finish");
}

Status check_copy(Connection& destination) {
  Result<std::string> verdict =
      destination.query_text("PRAGMA integrity_check", "backup integrity_check");
  if (!verdict.ok()) return verdict.status;
  if (*verdict.value != "ok") {
    return {StatusCode::corrupt, "backup failed integrity_check: " + *verdict.value};
  }
  return {};
}

Status open_source(const std::string& db_path, std::unique_ptr<Connection>& source) {
  if (!std::filesystem::exists(db_path)) {
    return {StatusCode::not_found, "no database at " + db_path};
  }
  Status status = detail::check_file_is_sqlite(db_path);
  if (!status.ok()) return status;
  Result<std::unique_ptr<Connection>> opened =
      Connection::open(db_path, SQLITE_OPEN_READONLY, kBackupBusyTimeoutMs);
  if (!opened.ok()) return opened.status;
  Result<int64_t> application_id =
      (*opened.value)->query_int("PRAGMA application_id", "application_id");
  if (!application_id.ok()) return application_id.status;
  if (*application_id.value != static_cast<int32_t>(kApplicationId)) {
    return {StatusCode::corrupt, "not a magcald database: " + db_path};
  }
  source = std::move(*opened.value);
  return {};
}

Status write_copy(Connection& source, const std::string& partial_path) {
  std::error_code ignored;
  std::filesystem::remove(partial_path, ignored);
  std::filesystem::remove(partial_path + "-journal", ignored);
  Result<std::unique_ptr<Connection>> destination = Connection::open(
      partial_path, SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE, kBackupBusyTimeoutMs);
  if (!destination.ok()) return destination.status;
  Status status = (*destination.value)->exec("PRAGMA synchronous = FULL", "synchronous");
  if (status.ok()) status = copy_pages(source, **destination.value);
  if (status.ok()) status = check_copy(**destination.value);
  return status;
}

}  // namespace

Status backup_file(const std::string& db_path, const std::string& out_path) {
  if (is_postgres_uri(db_path)) return {StatusCode::invalid, std::string(detail::kUsePgDump)};
  if (out_path.empty()) return {StatusCode::invalid, "empty backup path"};
  std::error_code error;
  if (std::filesystem::equivalent(db_path, out_path, error)) {
    return {StatusCode::invalid, "backup path is the database itself"};
  }
  std::unique_ptr<Connection> source;
  Status status = open_source(db_path, source);
  if (!status.ok()) return status;

  const std::string partial_path = out_path + ".partial";
  status = write_copy(*source, partial_path);  // destination closed when this returns
  source.reset();
  if (status.ok()) status = fsync_path(partial_path, O_RDONLY);
  // A WAL or journal left next to an older <out> would be replayed onto the new copy when it is
  // opened: remove them before the new file takes the name.
  for (const char* suffix : {"-wal", "-shm", "-journal"}) {
    if (status.ok()) std::filesystem::remove(out_path + suffix, error);
  }
  if (status.ok() && std::rename(partial_path.c_str(), out_path.c_str()) != 0) {
    status = errno_status("rename " + partial_path + " to " + out_path);
  }
  if (!status.ok()) {
    std::filesystem::remove(partial_path, error);
    return status;
  }
  std::filesystem::path folder = std::filesystem::absolute(out_path).parent_path();
  return fsync_path(folder.string(), O_RDONLY | O_DIRECTORY);
}

}  // namespace magcal::storage
