// writer.cpp — group commit (see writer.hpp for the algorithm).
#include "writer.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <exception>

#include "schema.hpp"

namespace magcal::storage::detail {
namespace {

Status unwritable(const std::string& what, const std::string& path, int error_number) {
  return {StatusCode::read_only,
          what + " is not writable (" + path + ": " + std::strerror(error_number) + ")"};
}

}  // namespace

Writer::Writer(std::string path, std::string folder, int busy_timeout_ms, int max_group_commit,
               CheckpointPolicy checkpoints, std::unique_ptr<Connection> connection)
    : path_(std::move(path)),
      folder_(std::move(folder)),
      busy_timeout_ms_(busy_timeout_ms),
      connection_(std::move(connection)),
      checkpointer_(path_, busy_timeout_ms, checkpoints),
      group_commit_(max_group_commit) {
  checkpointer_.attach(*connection_);
  group_commit_.start([this](const std::vector<Request*>& group) { run_group(group); });
}

Writer::~Writer() {
  stop();
  checkpoint_and_close();
}

Status Writer::submit(Work work) {
  Request request{std::move(work), {}};
  return group_commit_.submit(request);
}

void Writer::stop() { group_commit_.stop(); }

void Writer::checkpoint_and_close() {
  checkpointer_.stop();
  if (!connection_) return;
  // Best effort: a failure leaves a WAL that the next open replays; nothing is lost.
  connection_->exec("PRAGMA wal_checkpoint(TRUNCATE)", "checkpoint");
  connection_.reset();
}

Status Writer::probe_writable() const {
  if (faccessat(AT_FDCWD, path_.c_str(), W_OK, AT_EACCESS) != 0) {
    return unwritable("database file", path_, errno);
  }
  if (faccessat(AT_FDCWD, folder_.c_str(), W_OK, AT_EACCESS) != 0) {
    return unwritable("database folder", folder_, errno);
  }
  return {};
}

void Writer::add_stats(StorageStats& stats) const {
  group_commit_.add_stats(stats);
  stats.writer_reopens += reopens_.load();
  stats.checkpoints += checkpointer_.checkpoints();
}

void Writer::run_group(const std::vector<Request*>& group) {
  Status begun = begin_transaction();
  if (!begun.ok()) {
    group_commit_.fail(group, begun);
    return;
  }
  std::vector<Status> results(group.size());
  for (size_t i = 0; i < group.size(); ++i) {
    results[i] = apply_in_savepoint(*group[i]);
    if (sqlite3_get_autocommit(connection_->handle()) != 0) {
      // SQLite rolled the whole transaction back (I/O error, disk full): every request in it,
      // including the ones that had succeeded, is lost.
      Status lost =
          results[i].ok() ? Status{StatusCode::io_error, "transaction rolled back"} : results[i];
      drop_connection_after(lost);
      group_commit_.fail(group, lost);
      return;
    }
  }
  finish_transaction(group, results);
}

Status Writer::begin_transaction() {
  Status status = probe_writable();
  if (status.ok()) status = ensure_connection();
  if (status.ok()) status = connection_->run(Sql::begin_immediate, "begin write transaction");
  if (!status.ok()) drop_connection_after(status);
  return status;
}

Status Writer::ensure_connection() {
  if (connection_) return {};
  Result<std::unique_ptr<Connection>> opened =
      Connection::open(path_, SQLITE_OPEN_READWRITE, busy_timeout_ms_);
  if (!opened.ok()) return opened.status;
  Connection& connection = **opened.value;
  if (sqlite3_db_readonly(connection.handle(), "main") == 1) {
    return {StatusCode::read_only, "database file opened read-only: " + path_};
  }
  Status status = configure_connection(connection);
  if (!status.ok()) return status;
  Result<int64_t> version = connection.query_int("PRAGMA user_version", "user_version");
  if (!version.ok()) return version.status;
  if (*version.value != kSchemaVersion) {
    return {StatusCode::corrupt,
            "database file was replaced (user_version " + std::to_string(*version.value) + ")"};
  }
  connection_ = std::move(*opened.value);
  checkpointer_.attach(*connection_);
  ++reopens_;
  return {};
}

Status Writer::apply_in_savepoint(Request& request) {
  Status status = connection_->run(Sql::savepoint, "savepoint");
  if (!status.ok()) return status;
  try {
    status = request.work(*connection_);
  } catch (const std::exception& error) {  // e.g. bad_alloc: fail this request, keep the thread
    status = {StatusCode::io_error, std::string("write failed: ") + error.what()};
  }
  if (!status.ok()) connection_->run(Sql::rollback_to_savepoint, "rollback to savepoint");
  Status released = connection_->run(Sql::release_savepoint, "release savepoint");
  return status.ok() ? released : status;
}

void Writer::finish_transaction(const std::vector<Request*>& group, std::vector<Status>& results) {
  const bool any_ok =
      std::any_of(results.begin(), results.end(), [](const Status& s) { return s.ok(); });
  Status end =
      connection_->run(any_ok ? Sql::commit : Sql::rollback, any_ok ? "commit" : "rollback");
  if (!end.ok()) {
    if (sqlite3_get_autocommit(connection_->handle()) == 0) {
      connection_->run(Sql::rollback, "rollback after failed commit");
    }
    drop_connection_after(end);
  }
  group_commit_.complete(group, std::move(results), end);
}

void Writer::drop_connection_after(const Status& status) {
  if (!needs_reopen(status) || !connection_) return;
  if (sqlite3_get_autocommit(connection_->handle()) == 0) {
    connection_->run(Sql::rollback, "rollback before reopen");
  }
  connection_.reset();
}

}  // namespace magcal::storage::detail
