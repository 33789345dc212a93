// sqlite_connection.hpp — one SQLite connection with its cache of prepared statements (internal).
//
// Every statement storage runs is listed once in the Sql enum and its text in sql_text(). A
// Connection prepares each statement the first time it is used (SQLITE_PREPARE_PERSISTENT) and
// keeps it until the connection closes; a Query borrows one, binds parameters (always bound,
// never spliced into the text) and on destruction resets it and clears its bindings, so the next
// user starts clean.
//
// A Connection is used by one thread at a time (the writer thread, or whoever checked it out of
// the reader pool); it is opened with SQLITE_OPEN_NOMUTEX for that reason.
#pragma once

#include <sqlite3.h>

#include <array>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <string_view>

#include "magcal/storage.hpp"

namespace magcal::storage::detail {

enum class Sql : int {
  begin_immediate,
  begin_read,
  commit,
  rollback,
  savepoint,
  release_savepoint,
  rollback_to_savepoint,
  upsert_device,
  insert_batch,
  insert_calibration,
  accepted_after,
  current_before,
  current_after,
  history_page,
  accepted_keys,
  calibration_by_id,
  batch_samples,
  device_exists,
  list_devices,
  upsert_suit,
  delete_suit_members,
  insert_suit_member,
  get_suit,
  get_suit_members,
  list_suits,
  delete_suit,
  count_orphan_batches,
  count_device_mismatches,
  ping,
  upsert_idempotency_key,
  get_idempotency_key,
  store_idempotent_response,
  sweep_idempotency_keys,
  count_,  // number of statements; keep last
};
inline constexpr int kSqlCount = static_cast<int>(Sql::count_);

const char* sql_text(Sql id);

// Maps a SQLite result code (with the connection's errno for I/O errors) to a Status.
Status status_from_sqlite(sqlite3* db, int rc, std::string_view context);

// True for statuses after which a connection should be closed and reopened (its file or disk
// misbehaved; a fresh connection sees the file as it is now).
bool needs_reopen(const Status& status);

class Connection;

// A borrowed prepared statement. Bind with 1-based indexes; step(); read columns 0-based.
class Query {
 public:
  Query(Connection& connection, sqlite3_stmt* statement);
  ~Query();
  Query(const Query&) = delete;
  Query& operator=(const Query&) = delete;

  // The bound memory (text, blobs) must outlive the Query: bound with SQLITE_STATIC.
  Query& bind(int index, int64_t value);
  Query& bind(int index, double value);
  Query& bind(int index, std::string_view text);
  Query& bind(int index, const std::optional<double>& value);
  Query& bind(int index, const std::optional<std::string>& text);
  Query& bind_blob(int index, const void* data, size_t size);

  // SQLITE_ROW, SQLITE_DONE or an error code (a failed bind is reported here).
  int step();
  // Steps a statement that returns no rows; ok or the mapped error.
  Status run(std::string_view context);
  Status error(int rc, std::string_view context) const;

  int64_t int64(int column) const;
  double real(int column) const;
  bool is_null(int column) const;
  std::string text(int column) const;
  std::optional<double> optional_real(int column) const;
  std::optional<std::string> optional_text(int column) const;
  const void* blob(int column) const;
  size_t bytes(int column) const;

 private:
  Connection& connection_;
  sqlite3_stmt* statement_;
  int bind_error_ = SQLITE_OK;
};

class Connection {
 public:
  // Opens `path` with SQLITE_OPEN_* `flags` (NOMUTEX and EXRESCODE are added) and sets
  // busy_timeout and foreign_keys. journal_mode/synchronous are set by the caller once the file
  // is known to be ours (setting WAL writes to the file).
  //   returns: the connection, or read_only / io_error / corrupt.
  static Result<std::unique_ptr<Connection>> open(const std::string& path, int flags,
                                                  int busy_timeout_ms);
  ~Connection();
  Connection(const Connection&) = delete;
  Connection& operator=(const Connection&) = delete;

  sqlite3* handle() const { return db_; }
  // The cached statement for `id`, prepared on first use. Fails only if preparing fails.
  Result<sqlite3_stmt*> statement(Sql id);
  // Runs constant SQL without parameters (pragmas at open time, schema scripts).
  Status exec(const char* sql, std::string_view context);
  // Runs a constant single-value pragma/query and returns its first column as text.
  Result<std::string> query_text(const char* sql, std::string_view context);
  Result<int64_t> query_int(const char* sql, std::string_view context);
  // Runs a cached statement that returns no rows (BEGIN, COMMIT, SAVEPOINT ...).
  Status run(Sql id, std::string_view context);

 private:
  explicit Connection(sqlite3* db) : db_(db) {}
  sqlite3* db_;
  std::array<sqlite3_stmt*, kSqlCount> statements_{};
};

}  // namespace magcal::storage::detail
