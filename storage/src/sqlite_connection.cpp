// sqlite_connection.cpp — statement texts, error mapping, Connection and Query.
#include "sqlite_connection.hpp"

#include <cerrno>
#include <cmath>
#include <cstring>
#include <limits>

namespace magcal::storage::detail {
namespace {

// The columns of one CalibrationRow, in the order row readers expect (see read_calibration_row).
#define MAGCAL_CALIBRATION_SELECT                                                            \
  "SELECT c.batch_id, b.device_id, b.recorded_at_us, b.created_at_us, b.temperature_c, "     \
  "c.accepted, c.model, c.rmse, c.reasons_json, c.calibration_json, b.meta_json, b.suit_id " \
  "FROM calibrations AS c "
#define MAGCAL_CALIBRATION_JOIN "JOIN batches AS b ON b.batch_id = c.batch_id "
#define MAGCAL_CALIBRATION_COLUMNS MAGCAL_CALIBRATION_SELECT MAGCAL_CALIBRATION_JOIN
// Accepted-only queries name the partial index: without ANALYZE statistics the planner may
// otherwise walk the all-calibrations index and skip refused rows one by one.
#define MAGCAL_ACCEPTED_COLUMNS \
  MAGCAL_CALIBRATION_SELECT "INDEXED BY calibrations_accepted " MAGCAL_CALIBRATION_JOIN

constexpr std::array<const char*, kSqlCount> kSqlTexts = {
    /* begin_immediate */ "BEGIN IMMEDIATE",
    /* begin_read */ "BEGIN DEFERRED",
    /* commit */ "COMMIT",
    /* rollback */ "ROLLBACK",
    /* savepoint */ "SAVEPOINT request",
    /* release_savepoint */ "RELEASE request",
    /* rollback_to_savepoint */ "ROLLBACK TO request",
    /* upsert_device */
    "INSERT INTO devices(device_id, first_seen_us, batch_count, accepted_count, last_upload_us) "
    "VALUES(?1, ?2, 1, ?3, ?2) ON CONFLICT(device_id) DO UPDATE SET "
    "batch_count = batch_count + 1, accepted_count = accepted_count + excluded.accepted_count, "
    "last_upload_us = max(last_upload_us, excluded.last_upload_us)",
    /* insert_batch */
    "INSERT INTO batches(device_id, recorded_at_us, created_at_us, unit, source_format, "
    "temperature_c, meta_json, suit_id, sample_count, samples, accel, accel_convention) "
    "VALUES(?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12)",
    /* insert_calibration */
    "INSERT INTO calibrations(batch_id, device_id, recorded_at_us, accepted, model, rmse, "
    "reasons_json, calibration_json) VALUES(?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8)",
    /* accepted_after: whether device ?1 has an accepted calibration after (?2 time, ?3 id) */
    "SELECT EXISTS (SELECT 1 FROM calibrations INDEXED BY calibrations_accepted "
    "WHERE device_id = ?1 AND accepted = 1 AND (recorded_at_us, batch_id) > (?2, ?3))",
    /* current_before: ?1 device, ?2 at (INT64_MAX for "latest") */
    MAGCAL_ACCEPTED_COLUMNS
    "WHERE c.device_id = ?1 AND c.accepted = 1 AND c.recorded_at_us <= ?2 "
    "ORDER BY c.recorded_at_us DESC, c.batch_id DESC LIMIT 1",
    /* current_after: the earliest recording time >= at; among ties the latest upload */
    MAGCAL_CALIBRATION_COLUMNS
    "WHERE c.device_id = ?1 AND c.accepted = 1 AND c.recorded_at_us = "
    "(SELECT min(recorded_at_us) FROM calibrations INDEXED BY calibrations_accepted "
    " WHERE device_id = ?1 AND accepted = 1 AND recorded_at_us >= ?2) "
    "ORDER BY c.batch_id DESC LIMIT 1",
    /* history_page: ?2,?3 = cursor position (exclusive), ?4 = limit */
    MAGCAL_CALIBRATION_COLUMNS
    "WHERE c.device_id = ?1 AND (c.recorded_at_us, c.batch_id) < (?2, ?3) "
    "ORDER BY c.recorded_at_us DESC, c.batch_id DESC LIMIT ?4",
    /* accepted_keys: accepted_between's window, newest first (reversed by the caller), ?4 =
       limit or -1; the partial index covers both columns (batch_id is its rowid), so no table
       row is read */
    "SELECT batch_id, recorded_at_us FROM calibrations INDEXED BY calibrations_accepted "
    "WHERE device_id = ?1 AND accepted = 1 AND recorded_at_us BETWEEN ?2 AND ?3 "
    "ORDER BY recorded_at_us DESC, batch_id DESC LIMIT ?4",
    /* calibration_by_id */
    MAGCAL_CALIBRATION_COLUMNS "WHERE c.batch_id = ?1",
    /* batch_samples */
    "SELECT batch_id, device_id, unit, sample_count, samples, accel, accel_convention "
    "FROM batches WHERE batch_id = ?1 AND device_id = ?2",
    /* device_exists */ "SELECT 1 FROM devices WHERE device_id = ?1",
    /* list_devices */
    "SELECT device_id, batch_count, accepted_count, last_upload_us FROM devices "
    "WHERE device_id > ?1 ORDER BY device_id LIMIT ?2",
    /* upsert_suit */
    "INSERT INTO suits(suit_id, updated_at_us) VALUES(?1, ?2) "
    "ON CONFLICT(suit_id) DO UPDATE SET updated_at_us = excluded.updated_at_us",
    /* delete_suit_members */ "DELETE FROM suit_members WHERE suit_id = ?1",
    /* insert_suit_member */
    "INSERT INTO suit_members(suit_id, position, device_id, name) VALUES(?1, ?2, ?3, ?4)",
    /* get_suit */ "SELECT suit_id, updated_at_us FROM suits WHERE suit_id = ?1",
    /* get_suit_members */
    "SELECT device_id, name FROM suit_members WHERE suit_id = ?1 ORDER BY position",
    /* list_suits */ "SELECT suit_id, updated_at_us FROM suits ORDER BY suit_id",
    /* delete_suit */ "DELETE FROM suits WHERE suit_id = ?1",
    /* count_orphan_batches: batches without their calibration (must be 0) */
    "SELECT count(*) FROM batches AS b WHERE NOT EXISTS "
    "(SELECT 1 FROM calibrations AS c WHERE c.batch_id = b.batch_id)",
    /* count_device_mismatches: device counters that disagree with the rows (must be 0) */
    "SELECT count(*) FROM devices AS d WHERE "
    "d.batch_count != (SELECT count(*) FROM batches WHERE device_id = d.device_id) OR "
    "d.accepted_count != (SELECT count(*) FROM calibrations "
    "                     WHERE device_id = d.device_id AND accepted = 1)",
    /* ping */ "SELECT count(*) FROM sqlite_schema",
    /* upsert_idempotency_key: ?1 scope, ?2 key, ?3 fingerprint, ?4 batch ids, ?5 created_at,
       ?6 expired before (an expired row is replaced; an unexpired one changes nothing) */
    "INSERT INTO idempotency_keys(scope, key, fingerprint, batch_ids, created_at_us) "
    "VALUES(?1, ?2, ?3, ?4, ?5) ON CONFLICT(scope, key) DO UPDATE SET "
    "fingerprint = excluded.fingerprint, batch_ids = excluded.batch_ids, "
    "created_at_us = excluded.created_at_us, response_status = NULL, response_location = NULL, "
    "response_body = NULL WHERE idempotency_keys.created_at_us < ?6",
    /* get_idempotency_key: ?3 expired before */
    "SELECT fingerprint, batch_ids, created_at_us, response_status, response_location, "
    "response_body FROM idempotency_keys WHERE scope = ?1 AND key = ?2 AND created_at_us >= ?3",
    /* store_idempotent_response */
    "UPDATE idempotency_keys SET response_status = ?3, response_location = ?4, "
    "response_body = ?5 WHERE scope = ?1 AND key = ?2 AND created_at_us >= ?6",
    /* sweep_idempotency_keys: ?1 expired before, ?2 most rows */
    "DELETE FROM idempotency_keys WHERE (scope, key) IN (SELECT scope, key FROM "
    "idempotency_keys WHERE created_at_us < ?1 ORDER BY created_at_us LIMIT ?2)",
};
#undef MAGCAL_ACCEPTED_COLUMNS
#undef MAGCAL_CALIBRATION_COLUMNS
#undef MAGCAL_CALIBRATION_JOIN
#undef MAGCAL_CALIBRATION_SELECT

// errno values that mean "the file or disk refuses writes" rather than "something broke".
bool is_unwritable_errno(int error_number) {
  return error_number == EROFS || error_number == EACCES || error_number == EPERM ||
         error_number == ENOSPC || error_number == EDQUOT;
}

StatusCode code_for(int rc, int system_errno) {
  switch (rc & 0xff) {
    case SQLITE_OK:
    case SQLITE_ROW:
    case SQLITE_DONE: return StatusCode::ok;
    case SQLITE_READONLY:
    case SQLITE_FULL:
    case SQLITE_PERM:
    case SQLITE_AUTH: return StatusCode::read_only;
    case SQLITE_IOERR:
    case SQLITE_CANTOPEN:
      return is_unwritable_errno(system_errno) ? StatusCode::read_only : StatusCode::io_error;
    case SQLITE_BUSY:
    case SQLITE_LOCKED: return StatusCode::busy;
    case SQLITE_CORRUPT:
    case SQLITE_NOTADB: return StatusCode::corrupt;
    case SQLITE_CONSTRAINT:
      if (rc == SQLITE_CONSTRAINT_UNIQUE || rc == SQLITE_CONSTRAINT_PRIMARYKEY) {
        return StatusCode::conflict;
      }
      return StatusCode::invalid;  // CHECK / NOT NULL / foreign key: the request was malformed
    case SQLITE_TOOBIG:
    case SQLITE_RANGE:
    case SQLITE_MISMATCH: return StatusCode::invalid;
    default: return StatusCode::io_error;
  }
}

}  // namespace

const char* sql_text(Sql id) { return kSqlTexts[static_cast<size_t>(id)]; }

Status status_from_sqlite(sqlite3* db, int rc, std::string_view context) {
  const int system_errno = db != nullptr ? sqlite3_system_errno(db) : 0;
  Status status;
  status.code = code_for(rc, system_errno);
  if (status.ok()) return status;
  status.message = std::string(context) + ": " + sqlite3_errstr(rc);
  if (db != nullptr) {
    const char* detail = sqlite3_errmsg(db);
    if (detail != nullptr && std::strcmp(detail, sqlite3_errstr(rc)) != 0) {
      status.message += " (" + std::string(detail) + ")";
    }
  }
  if (system_errno != 0 && ((rc & 0xff) == SQLITE_IOERR || (rc & 0xff) == SQLITE_CANTOPEN)) {
    status.message += " [" + std::string(std::strerror(system_errno)) + "]";
  }
  return status;
}

bool needs_reopen(const Status& status) {
  return status.code == StatusCode::read_only || status.code == StatusCode::io_error ||
         status.code == StatusCode::corrupt;
}

// ---- Query ----

Query::Query(Connection& connection, sqlite3_stmt* statement)
    : connection_(connection), statement_(statement) {}

Query::~Query() {
  sqlite3_reset(statement_);
  sqlite3_clear_bindings(statement_);
}

Query& Query::bind(int index, int64_t value) {
  const int rc = sqlite3_bind_int64(statement_, index, value);
  if (bind_error_ == SQLITE_OK) bind_error_ = rc;
  return *this;
}

Query& Query::bind(int index, double value) {
  const int rc = sqlite3_bind_double(statement_, index, value);
  if (bind_error_ == SQLITE_OK) bind_error_ = rc;
  return *this;
}

Query& Query::bind(int index, std::string_view text) {
  const int rc =
      sqlite3_bind_text64(statement_, index, text.data(), text.size(), SQLITE_STATIC, SQLITE_UTF8);
  if (bind_error_ == SQLITE_OK) bind_error_ = rc;
  return *this;
}

Query& Query::bind(int index, const std::optional<double>& value) {
  if (value) return bind(index, *value);
  const int rc = sqlite3_bind_null(statement_, index);
  if (bind_error_ == SQLITE_OK) bind_error_ = rc;
  return *this;
}

Query& Query::bind(int index, const std::optional<std::string>& text) {
  if (text) return bind(index, std::string_view(*text));
  const int rc = sqlite3_bind_null(statement_, index);
  if (bind_error_ == SQLITE_OK) bind_error_ = rc;
  return *this;
}

Query& Query::bind_blob(int index, const void* data, size_t size) {
  // A zero-length blob must still be a blob (not NULL): give SQLite a valid pointer.
  static const char kEmpty = 0;
  const int rc =
      sqlite3_bind_blob64(statement_, index, size == 0 ? &kEmpty : data, size, SQLITE_STATIC);
  if (bind_error_ == SQLITE_OK) bind_error_ = rc;
  return *this;
}

int Query::step() {
  if (bind_error_ != SQLITE_OK) return bind_error_;
  return sqlite3_step(statement_);
}

Status Query::run(std::string_view context) {
  const int rc = step();
  if (rc == SQLITE_DONE || rc == SQLITE_ROW) return {};
  return error(rc, context);
}

Status Query::error(int rc, std::string_view context) const {
  return status_from_sqlite(connection_.handle(), rc, context);
}

int64_t Query::int64(int column) const { return sqlite3_column_int64(statement_, column); }
double Query::real(int column) const { return sqlite3_column_double(statement_, column); }
bool Query::is_null(int column) const {
  return sqlite3_column_type(statement_, column) == SQLITE_NULL;
}
std::string Query::text(int column) const {
  const auto* data = reinterpret_cast<const char*>(sqlite3_column_text(statement_, column));
  const int size = sqlite3_column_bytes(statement_, column);
  return data == nullptr ? std::string() : std::string(data, static_cast<size_t>(size));
}
std::optional<double> Query::optional_real(int column) const {
  if (is_null(column)) return std::nullopt;
  return real(column);
}
std::optional<std::string> Query::optional_text(int column) const {
  if (is_null(column)) return std::nullopt;
  return text(column);
}
const void* Query::blob(int column) const { return sqlite3_column_blob(statement_, column); }
size_t Query::bytes(int column) const {
  return static_cast<size_t>(sqlite3_column_bytes(statement_, column));
}

// ---- Connection ----

Result<std::unique_ptr<Connection>> Connection::open(const std::string& path, int flags,
                                                     int busy_timeout_ms) {
  sqlite3* db = nullptr;
  const int rc = sqlite3_open_v2(path.c_str(), &db,
                                 flags | SQLITE_OPEN_NOMUTEX | SQLITE_OPEN_EXRESCODE, nullptr);
  if (rc != SQLITE_OK) {
    Status status = status_from_sqlite(db, rc, "open " + path);
    sqlite3_close(db);
    return {status, std::nullopt};
  }
  std::unique_ptr<Connection> connection(new Connection(db));
  sqlite3_busy_timeout(db, busy_timeout_ms);
  Status status = connection->exec("PRAGMA foreign_keys = ON", "enable foreign keys");
  if (!status.ok()) return {status, std::nullopt};
  return {{}, std::move(connection)};
}

Connection::~Connection() {
  for (sqlite3_stmt* statement : statements_) sqlite3_finalize(statement);
  sqlite3_close(db_);
}

Result<sqlite3_stmt*> Connection::statement(Sql id) {
  sqlite3_stmt*& slot = statements_[static_cast<size_t>(id)];
  if (slot == nullptr) {
    const int rc =
        sqlite3_prepare_v3(db_, sql_text(id), -1, SQLITE_PREPARE_PERSISTENT, &slot, nullptr);
    if (rc != SQLITE_OK) {
      slot = nullptr;
      return {status_from_sqlite(db_, rc, "prepare"), std::nullopt};
    }
  }
  return {{}, slot};
}

Status Connection::exec(const char* sql, std::string_view context) {
  const int rc = sqlite3_exec(db_, sql, nullptr, nullptr, nullptr);
  return status_from_sqlite(db_, rc, context);
}

Result<std::string> Connection::query_text(const char* sql, std::string_view context) {
  sqlite3_stmt* statement = nullptr;
  int rc = sqlite3_prepare_v2(db_, sql, -1, &statement, nullptr);
  if (rc != SQLITE_OK) return {status_from_sqlite(db_, rc, context), std::nullopt};
  rc = sqlite3_step(statement);
  std::string value;
  if (rc == SQLITE_ROW) {
    const auto* text = reinterpret_cast<const char*>(sqlite3_column_text(statement, 0));
    if (text != nullptr) value = text;
  }
  sqlite3_finalize(statement);
  if (rc != SQLITE_ROW && rc != SQLITE_DONE) {
    return {status_from_sqlite(db_, rc, context), std::nullopt};
  }
  return {{}, value};
}

Result<int64_t> Connection::query_int(const char* sql, std::string_view context) {
  Result<std::string> text = query_text(sql, context);
  if (!text.ok()) return {text.status, std::nullopt};
  return {{}, text.value->empty() ? 0 : std::stoll(*text.value)};
}

Status Connection::run(Sql id, std::string_view context) {
  Result<sqlite3_stmt*> statement = this->statement(id);
  if (!statement.ok()) return statement.status;
  Query query(*this, *statement.value);
  return query.run(context);
}

}  // namespace magcal::storage::detail
