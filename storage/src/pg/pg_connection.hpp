// pg_connection.hpp — one libpq connection behind a small RAII wrapper (internal).
//
// libpq's C API, not libpqxx: Debian's libpqxx 6.4 is old, and the few calls needed here
// (connect, prepare, execute with parameters, LISTEN/notifies) are simple to own.
//
//   PgResult      a PGresult*, cleared on destruction.
//   PgParams      the parameters of one statement. Numbers and strings go as text (doubles in
//                 their shortest round-trip spelling, so float8 gets the exact bits back); the
//                 samples go as binary bytea (the bytes, no escaping). Text values are borrowed:
//                 they must outlive the call.
//   PgRow         one row of a result in binary format: int8 and float8 are read as the
//                 big-endian bytes the server sends (exact, no text round trip), text and bytea
//                 as raw bytes.
//   PgConnection  a PGconn*. Every statement of PgSql is prepared on first use on this
//                 connection and executed by name afterwards (parse and plan once per connection).
//
// A connection is used by one thread at a time (whoever checked it out of the pool).
//
// Error mapping (SQLSTATE class → StatusCode): 08 connection, 57P0x shutdown, and any failure
// without a SQLSTATE (libpq's own: the socket closed) → io_error, and the connection is broken;
// 23505 → conflict; other 23 (not null, check, foreign key) and 22 (bad data) → invalid;
// 25006 read-only transaction, 53100 disk full → read_only; 40 (serialization, deadlock),
// 55P03 lock timeout, 57014 statement timeout, 53300 too many connections → busy; 42 (undefined
// table or column: the schema was changed under us) → corrupt; anything else → io_error.
#pragma once

#include <libpq-fe.h>

#include <array>
#include <cstdint>
#include <deque>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "magcal/storage.hpp"

namespace magcal::storage::detail {

struct PgResultClear {
  void operator()(PGresult* result) const { PQclear(result); }
};
using PgResult = std::unique_ptr<PGresult, PgResultClear>;

// Every statement the PostgreSQL backend prepares; texts in pg_statements.cpp.
enum class PgSql : int {
  insert_batch,
  current_before,
  current_after,
  current_nearest,
  history_page,
  accepted_keys,
  calibrations_by_id,
  batch_samples,
  device_exists,
  list_devices,
  upsert_suit,
  delete_suit_members,
  insert_suit_member,
  announce_suit,
  get_suit,
  list_suits,
  delete_suit,
  count_orphan_batches,
  count_device_mismatches,
  ping,
  writable,
  upsert_idempotency_key,
  get_idempotency_key,
  store_idempotent_response,
  sweep_idempotency_keys,
  lock_writes,  // first statement of every write transaction (pg_writer.hpp, "Lock order")
  // `magcald migrate` (migrate.cpp): rows copied with their own ids and times.
  import_device,
  import_batch,
  import_calibration,
  import_suit,
  import_suit_member,
  count_,  // number of statements; keep last
};
inline constexpr int kPgSqlCount = static_cast<int>(PgSql::count_);
const char* pg_sql_text(PgSql id);

class PgParams {
 public:
  PgParams() = default;
  // Not copyable: values() points into owned_.
  PgParams(const PgParams&) = delete;
  PgParams& operator=(const PgParams&) = delete;

  PgParams& text(const std::string& value);
  PgParams& optional_text(const std::optional<std::string>& value);
  PgParams& int64(int64_t value);
  PgParams& optional_int64(std::optional<int64_t> value);
  // NaN and nullopt are sent as NULL.
  PgParams& real(std::optional<double> value);
  PgParams& bytes(const std::string& value);

  int size() const { return static_cast<int>(values_.size()); }
  const char* const* values() const { return values_.data(); }
  const int* lengths() const { return lengths_.data(); }
  const int* formats() const { return formats_.data(); }

 private:
  PgParams& add(const char* value, int length, int format);
  std::deque<std::string> owned_;  // spelled-out numbers (stable addresses)
  std::vector<const char*> values_;
  std::vector<int> lengths_;
  std::vector<int> formats_;
};

// A row of a binary-format result. Columns are 0-based; types as the statement selects them.
class PgRow {
 public:
  PgRow(const PGresult* result, int row) : result_(result), row_(row) {}
  bool is_null(int column) const;
  int64_t int64(int column) const;  // int8 or int4 (0 for NULL or another width)
  double real(int column) const;    // float8
  bool boolean(int column) const;
  std::string text(int column) const;
  std::optional<std::string> optional_text(int column) const;
  std::optional<double> optional_real(int column) const;
  std::string_view bytes(int column) const;

 private:
  const PGresult* result_;
  int row_;
};

Status status_from_pg(const PGconn* connection, const PGresult* result, std::string_view context);

class PgConnection {
 public:
  // Connects with `conninfo` (a URI or key=value string; libpq parses it) plus our defaults:
  // connect_timeout, TCP keepalives, application_name — each only where conninfo does not set
  // it. Then sets synchronous_commit=on (an upload is acknowledged only after a durable COMMIT,
  // whatever the server's default), lock_timeout = lock_timeout_ms (a row lock held longer
  // gives busy), and client_encoding UTF8.
  //   returns:  the connection; can fail: io_error (unreachable, refused, authentication) with
  //             libpq's message
  static Result<std::unique_ptr<PgConnection>> connect(const std::string& conninfo,
                                                       int lock_timeout_ms);
  // invalid when libpq cannot parse `conninfo` (checked before any connection is tried).
  static Status check_conninfo(const std::string& conninfo);
  ~PgConnection();
  PgConnection(const PgConnection&) = delete;
  PgConnection& operator=(const PgConnection&) = delete;

  PGconn* handle() const { return connection_; }
  // The connection was lost (or never made it): the pool must not hand it out again.
  bool broken() const;

  // Runs prepared statement `id` (prepared on first use) with binary results.
  //   returns:  the result (PGRES_TUPLES_OK or PGRES_COMMAND_OK); can fail: as mapped above
  Result<PgResult> run(PgSql id, const PgParams& params, std::string_view context);
  // One statement of pipeline(): its parameters (must outlive the call) and what to do with its
  // result (called only for a statement that succeeded).
  struct Pipelined {
    PgSql id;
    const PgParams* params;
    std::function<Status(const PGresult*)> on_result;
  };
  // BEGIN, `statements`, COMMIT in libpq's pipeline mode: one round trip for the whole group.
  //   returns:  ok once COMMIT returned; the first failure otherwise (a statement's own error,
  //             or the connection's) — the server then skipped the rest, the transaction is
  //             aborted (the caller rolls back) and nothing was committed
  Status pipeline(const std::vector<Pipelined>& statements);
  // Runs SQL text with parameters (unprepared), binary results. For one-off statements
  // (schema checks, migrations, the SQLite import).
  Result<PgResult> query(const char* sql, const PgParams& params, std::string_view context);
  // Runs parameterless SQL text, possibly several statements (schema scripts, BEGIN, COMMIT).
  Status exec(const char* sql, std::string_view context);

 private:
  explicit PgConnection(PGconn* connection) : connection_(connection) {}
  static std::string statement_name(PgSql id);
  Status prepare(PgSql id);
  Result<PgResult> checked(PGresult* result, std::string_view context);
  PGconn* connection_;
  std::array<bool, kPgSqlCount> prepared_{};
};

}  // namespace magcal::storage::detail
