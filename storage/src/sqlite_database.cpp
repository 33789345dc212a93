// sqlite_database.cpp — the SQLite backend: open, writes through the Writer, reads from the pool.
//
// Open sequence (nothing is written until the file is known to be ours):
//   1. create the parent folder if missing; take the process lock (process_lock.hpp);
//   2. an existing non-empty file must start with the SQLite header (else corrupt, untouched);
//   3. open the writer connection; refuse it if SQLite opened it read-only;
//   4. application_id ours (or an empty database), user_version ≤ kSchemaVersion, quick_check ok;
//   5. journal_mode=WAL, synchronous=FULL, migrate inside BEGIN IMMEDIATE;
//   6. open the reader pool, start the writer thread.
//
// Reads that need more than one statement (nearest, devices, suits) run inside one short read
// transaction so they see a single snapshot.
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <limits>
#include <set>
#include <system_error>

#include "codec.hpp"
#include "common.hpp"
#include "sqlite_database.hpp"

#include "magcal/storage.hpp"
#include "schema.hpp"
#include "sqlite_connection.hpp"

namespace magcal::storage::detail {
namespace {

// Column order: see MAGCAL_CALIBRATION_COLUMNS in sqlite_connection.cpp.
CalibrationRow read_calibration_row(const Query& query) {
  CalibrationRow row;
  row.batch_id = query.int64(0);
  row.device_id = query.text(1);
  row.recorded_at_us = query.int64(2);
  row.created_at_us = query.int64(3);
  row.temperature_c = query.optional_real(4);
  row.accepted = query.int64(5) != 0;
  row.model = query.text(6);
  // A refused fit may have no finite rmse; SQLite stores NaN as NULL, so NULL reads back as NaN.
  row.rmse = query.is_null(7) ? std::numeric_limits<double>::quiet_NaN() : query.real(7);
  row.reasons_json = query.text(8);
  row.calibration_json = query.text(9);
  row.meta_json = query.text(10);
  row.suit_id = query.optional_text(11);
  return row;
}

// Steps `query` to the end, appending each row. ok or the mapped error.
Status collect_rows(Query& query, std::vector<CalibrationRow>& rows, std::string_view context) {
  for (;;) {
    const int rc = query.step();
    if (rc == SQLITE_DONE) return {};
    if (rc != SQLITE_ROW) return query.error(rc, context);
    rows.push_back(read_calibration_row(query));
  }
}

// Runs a calibration query expected to give at most one row.
Status one_row(Query& query, std::optional<CalibrationRow>& row, std::string_view context) {
  std::vector<CalibrationRow> rows;
  Status status = collect_rows(query, rows, context);
  if (status.ok() && !rows.empty()) row = std::move(rows.front());
  return status;
}

Status current_before(Connection& connection, const std::string& device_id, int64_t at_us,
                      std::optional<CalibrationRow>& row) {
  Result<sqlite3_stmt*> statement = connection.statement(Sql::current_before);
  if (!statement.ok()) return statement.status;
  Query query(connection, *statement.value);
  query.bind(1, std::string_view(device_id)).bind(2, at_us);
  return one_row(query, row, "current calibration");
}

Status current_after(Connection& connection, const std::string& device_id, int64_t at_us,
                     std::optional<CalibrationRow>& row) {
  Result<sqlite3_stmt*> statement = connection.statement(Sql::current_after);
  if (!statement.ok()) return statement.status;
  Query query(connection, *statement.value);
  query.bind(1, std::string_view(device_id)).bind(2, at_us);
  return one_row(query, row, "calibration after");
}

Status current_nearest(Connection& connection, const std::string& device_id, int64_t at_us,
                       std::optional<CalibrationRow>& row) {
  std::optional<CalibrationRow> before, after;
  Status status = current_before(connection, device_id, at_us, before);
  if (status.ok()) status = current_after(connection, device_id, at_us, after);
  if (status.ok()) row = pick_nearest(std::move(before), std::move(after), at_us);
  return status;
}

// Starts a read transaction on a pooled reader; the pool ends it at check-in.
Status begin_read(Connection& connection) {
  return connection.run(Sql::begin_read, "begin read transaction");
}

// accepted_between()'s keys, newest first, appended to `entries` (rows not read).
Status window_keys(Connection& connection, const std::string& device_id, int64_t since,
                   int64_t until, std::optional<int> last_n, std::vector<WindowEntry>& entries) {
  Result<sqlite3_stmt*> statement = connection.statement(Sql::accepted_keys);
  if (!statement.ok()) return statement.status;
  Query query(connection, *statement.value);
  query.bind(1, std::string_view(device_id))
      .bind(2, since)
      .bind(3, until)
      .bind(4, last_n ? static_cast<int64_t>(*last_n) : int64_t{-1});  // -1: no limit
  for (;;) {
    const int rc = query.step();
    if (rc == SQLITE_DONE) return {};
    if (rc != SQLITE_ROW) return query.error(rc, "accepted calibrations");
    entries.push_back(WindowEntry{query.int64(0), query.int64(1), std::nullopt});
  }
}

// The row of the calibration of batch_id, which the caller knows exists: corrupt if it does not.
Status calibration_by_id(Connection& connection, int64_t batch_id,
                         std::optional<CalibrationRow>& row) {
  Result<sqlite3_stmt*> statement = connection.statement(Sql::calibration_by_id);
  if (!statement.ok()) return statement.status;
  Query query(connection, *statement.value);
  query.bind(1, batch_id);
  Status status = one_row(query, row, "accepted calibration");
  if (status.ok() && !row)
    status = {StatusCode::corrupt,
              "calibration of batch " + std::to_string(batch_id) + " has no batch row"};
  return status;
}

Status write_one_batch(Connection& connection, const NewBatch& batch,
                       const NewCalibration& calibration, int64_t created_at_us, BatchRef& ref) {
  const int64_t recorded_at_us = batch.recorded_at_us.value_or(created_at_us);
  const std::string samples = encode_samples(batch.samples);
  const std::string accel = encode_samples(batch.accel);
  const int64_t accepted = calibration.accepted ? 1 : 0;

  Result<sqlite3_stmt*> device = connection.statement(Sql::upsert_device);
  if (!device.ok()) return device.status;
  Query upsert(connection, *device.value);
  upsert.bind(1, std::string_view(batch.device_id)).bind(2, created_at_us).bind(3, accepted);
  Status status = upsert.run("record device");
  if (!status.ok()) return status;

  Result<sqlite3_stmt*> batch_statement = connection.statement(Sql::insert_batch);
  if (!batch_statement.ok()) return batch_statement.status;
  Query insert_batch(connection, *batch_statement.value);
  insert_batch.bind(1, std::string_view(batch.device_id))
      .bind(2, recorded_at_us)
      .bind(3, created_at_us)
      .bind(4, std::string_view(batch.unit))
      .bind(5, std::string_view(batch.source_format))
      .bind(6, batch.temperature_c)
      .bind(7, std::string_view(batch.meta_json))
      .bind(8, batch.suit_id)
      .bind(9, static_cast<int64_t>(batch.samples.size()))
      .bind_blob(10, samples.data(), samples.size())
      .bind(12, batch.accel_convention);
  if (batch.accel.empty())
    insert_batch.bind(11, std::optional<std::string>());  // NULL: no accelerometer
  else
    insert_batch.bind_blob(11, accel.data(), accel.size());
  status = insert_batch.run("insert batch");
  if (!status.ok()) return status;
  const int64_t batch_id = sqlite3_last_insert_rowid(connection.handle());

  Result<sqlite3_stmt*> calibration_statement = connection.statement(Sql::insert_calibration);
  if (!calibration_statement.ok()) return calibration_statement.status;
  Query insert_calibration(connection, *calibration_statement.value);
  insert_calibration.bind(1, batch_id)
      .bind(2, std::string_view(batch.device_id))
      .bind(3, recorded_at_us)
      .bind(4, accepted)
      .bind(5, std::string_view(calibration.model))
      .bind(6, std::isnan(calibration.rmse) ? std::optional<double>() : calibration.rmse)
      .bind(7, std::string_view(calibration.reasons_json))
      .bind(8, std::string_view(calibration.calibration_json));
  status = insert_calibration.run("insert calibration");
  if (!status.ok()) return status;
  ref = BatchRef{batch_id, created_at_us};
  if (!calibration.accepted) return {};
  // Inside the writer's transaction: no other write can come between the insert and this.
  Result<sqlite3_stmt*> after_statement = connection.statement(Sql::accepted_after);
  if (!after_statement.ok()) return after_statement.status;
  Query after(connection, *after_statement.value);
  after.bind(1, std::string_view(batch.device_id)).bind(2, recorded_at_us).bind(3, batch_id);
  const int rc = after.step();
  if (rc != SQLITE_ROW) return after.error(rc, "check current calibration");
  ref.current = after.int64(0) == 0;
  return {};
}

// Stores `key` for the batches just written (same SAVEPOINT). conflict when the scope holds the key
// unexpired: the caller's request then rolls back as a whole.
Status write_idempotency_key(Connection& connection, const IdempotencyKey& key,
                             const std::vector<BatchRef>& refs, int64_t created_at_us) {
  Result<sqlite3_stmt*> statement = connection.statement(Sql::upsert_idempotency_key);
  if (!statement.ok()) return statement.status;
  const std::string ids = encode_batch_ids(refs);
  Status status = Query(connection, *statement.value)
                      .bind(1, std::string_view(key.scope))
                      .bind(2, std::string_view(key.key))
                      .bind(3, std::string_view(key.fingerprint))
                      .bind(4, std::string_view(ids))
                      .bind(5, created_at_us)
                      .bind(6, created_at_us - kIdempotencyKeyLifetimeUs)
                      .run("store idempotency key");
  if (status.ok() && sqlite3_changes(connection.handle()) == 0) status = idempotency_key_taken(key);
  return status;
}

Status read_members(Connection& connection, Suit& suit) {
  Result<sqlite3_stmt*> statement = connection.statement(Sql::get_suit_members);
  if (!statement.ok()) return statement.status;
  Query query(connection, *statement.value);
  query.bind(1, std::string_view(suit.suit_id));
  for (;;) {
    const int rc = query.step();
    if (rc == SQLITE_DONE) return {};
    if (rc != SQLITE_ROW) return query.error(rc, "read suit members");
    suit.members.push_back(SuitMember{query.text(0), query.text(1)});
  }
}

Status write_suit(Connection& connection, const Suit& suit) {
  Result<sqlite3_stmt*> upsert = connection.statement(Sql::upsert_suit);
  if (!upsert.ok()) return upsert.status;
  Status status = Query(connection, *upsert.value)
                      .bind(1, std::string_view(suit.suit_id))
                      .bind(2, suit.updated_at_us)
                      .run("store suit");
  if (!status.ok()) return status;
  Result<sqlite3_stmt*> clear = connection.statement(Sql::delete_suit_members);
  if (!clear.ok()) return clear.status;
  status = Query(connection, *clear.value).bind(1, std::string_view(suit.suit_id)).run("clear");
  if (!status.ok()) return status;
  Result<sqlite3_stmt*> insert = connection.statement(Sql::insert_suit_member);
  if (!insert.ok()) return insert.status;
  for (size_t position = 0; position < suit.members.size() && status.ok(); ++position) {
    const SuitMember& member = suit.members[position];
    status = Query(connection, *insert.value)
                 .bind(1, std::string_view(suit.suit_id))
                 .bind(2, static_cast<int64_t>(position))
                 .bind(3, std::string_view(member.device_id))
                 .bind(4, std::string_view(member.name))
                 .run("store suit member");
  }
  return status;
}

Status single_count_is_zero(Connection& connection, Sql id, std::string_view what) {
  Result<sqlite3_stmt*> statement = connection.statement(id);
  if (!statement.ok()) return statement.status;
  Query query(connection, *statement.value);
  const int rc = query.step();
  if (rc != SQLITE_ROW) return query.error(rc, what);
  const int64_t count = query.int64(0);
  if (count != 0) return {StatusCode::corrupt, std::string(what) + ": " + std::to_string(count)};
  return {};
}

std::string parent_folder(const std::string& path) {
  std::filesystem::path parent = std::filesystem::absolute(path).parent_path();
  return parent.empty() ? std::string(".") : parent.string();
}

Status create_folder(const std::string& folder) {
  std::error_code error;
  std::filesystem::create_directories(folder, error);
  if (!error) return {};
  const bool refused = error == std::errc::permission_denied ||
                       error == std::errc::read_only_file_system ||
                       error == std::errc::operation_not_permitted;
  return {refused ? StatusCode::read_only : StatusCode::io_error,
          "cannot create database folder " + folder + ": " + error.message()};
}

}  // namespace

Result<std::unique_ptr<Database>> SqliteDatabase::open(const OpenOptions& options) {
  if (options.path.empty()) return failure<std::unique_ptr<Database>>(invalid("empty path"));
  const std::string folder = parent_folder(options.path);
  Status status = create_folder(folder);
  Result<ProcessLock> lock =
      status.ok() ? ProcessLock::acquire(options.path) : Result<ProcessLock>{status, std::nullopt};
  if (lock.ok()) status = check_file_is_sqlite(options.path);
  if (!lock.ok()) status = lock.status;
  if (!status.ok()) return failure<std::unique_ptr<Database>>(status);

  Result<std::unique_ptr<Connection>> writer = Connection::open(
      options.path, SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE, options.busy_timeout_ms);
  if (!writer.ok()) return failure<std::unique_ptr<Database>>(writer.status);
  if (sqlite3_db_readonly((*writer.value)->handle(), "main") == 1) {
    return failure<std::unique_ptr<Database>>(
        {StatusCode::read_only, "database file is not writable: " + options.path});
  }
  status = check_and_migrate(**writer.value);
  if (!status.ok()) return failure<std::unique_ptr<Database>>(status);

  std::unique_ptr<SqliteDatabase> database(
      new SqliteDatabase(options, folder, std::move(*lock.value)));
  status = database->readers_.open_all();
  if (!status.ok()) return failure<std::unique_ptr<Database>>(status);
  database->writer_ = std::make_unique<Writer>(
      options.path, folder, options.busy_timeout_ms, options.max_group_commit,
      CheckpointPolicy::every(options.wal_checkpoint_frames), std::move(*writer.value));
  return success(std::unique_ptr<Database>(std::move(database)));
}

SqliteDatabase::SqliteDatabase(const OpenOptions& options, std::string folder, ProcessLock lock)
    : options_(options),
      folder_(std::move(folder)),
      lock_(std::move(lock)),
      readers_(options.path, options.busy_timeout_ms, options.reader_connections) {}

SqliteDatabase::~SqliteDatabase() {
  if (writer_) writer_->stop();  // drains: every queued request is answered
  readers_.close_all();
  if (writer_) writer_->checkpoint_and_close();
}

Result<BatchRef> SqliteDatabase::insert_batch(const NewBatch& batch,
                                              const NewCalibration& calibration) {
  Status status = check_new_batch(batch);
  if (!status.ok()) return failure<BatchRef>(status);
  const int64_t created_at_us = now_us();
  BatchRef ref;
  status = writer_->submit([&](Connection& connection) {
    return write_one_batch(connection, batch, calibration, created_at_us, ref);
  });
  if (!status.ok()) return failure<BatchRef>(status);
  changes_.device(batch.device_id);
  return success(ref);
}

Result<std::vector<BatchRef>> SqliteDatabase::insert_batches(
    const std::vector<NewBatch>& batches, const std::vector<NewCalibration>& calibrations,
    const IdempotencyKey* key) {
  using Refs = std::vector<BatchRef>;
  Status checked = check_new_batches(batches, calibrations);
  if (checked.ok() && key) checked = check_idempotency_key(*key);
  if (!checked.ok()) return failure<Refs>(checked);
  const int64_t created_at_us = now_us();
  Refs refs(batches.size());
  // One request = one SAVEPOINT: if any batch fails, all of them roll back together.
  Status status = writer_->submit([&](Connection& connection) {
    Status written;
    for (size_t i = 0; i < batches.size() && written.ok(); ++i) {
      written = write_one_batch(connection, batches[i], calibrations[i], created_at_us, refs[i]);
      if (!written.ok()) written.message = "batch " + std::to_string(i) + ": " + written.message;
    }
    if (written.ok() && key) written = write_idempotency_key(connection, *key, refs, created_at_us);
    return written;
  });
  if (!status.ok()) return failure<Refs>(status);
  replaced_within_call(batches, calibrations, created_at_us, refs);
  changes_.devices(batches);
  return success(std::move(refs));
}

Result<IdempotencyRecord> SqliteDatabase::idempotency_record(const std::string& scope,
                                                             const std::string& key) {
  std::optional<IdempotencyRecord> record;
  Status status = readers_.with_connection([&](Connection& connection) {
    Result<sqlite3_stmt*> statement = connection.statement(Sql::get_idempotency_key);
    if (!statement.ok()) return statement.status;
    Query query(connection, *statement.value);
    query.bind(1, std::string_view(scope))
        .bind(2, std::string_view(key))
        .bind(3, now_us() - kIdempotencyKeyLifetimeUs);
    const int rc = query.step();
    if (rc == SQLITE_DONE) return Status{};
    if (rc != SQLITE_ROW) return query.error(rc, "read idempotency key");
    std::optional<std::vector<int64_t>> ids = decode_batch_ids(query.text(1));
    if (!ids) return Status{StatusCode::corrupt, "idempotency key with unreadable batch ids"};
    IdempotencyRecord& found = record.emplace();
    found.fingerprint = query.text(0);
    found.created_at_us = query.int64(2);
    for (int64_t id : *ids) found.batches.push_back(BatchRef{id, found.created_at_us});
    if (!query.is_null(3))
      found.response =
          StoredResponse{static_cast<int>(query.int64(3)), query.optional_text(4).value_or(""),
                         query.optional_text(5).value_or("")};
    return Status{};
  });
  if (status.ok() && !record) status = not_found("no idempotency key " + key + " in " + scope);
  if (!status.ok()) return failure<IdempotencyRecord>(status);
  return success(std::move(*record));
}

Status SqliteDatabase::store_idempotent_response(const std::string& scope, const std::string& key,
                                                 const StoredResponse& response) {
  const int64_t expired_before = now_us() - kIdempotencyKeyLifetimeUs;
  return writer_->submit([&](Connection& connection) {
    Result<sqlite3_stmt*> statement = connection.statement(Sql::store_idempotent_response);
    if (!statement.ok()) return statement.status;
    Status stored = Query(connection, *statement.value)
                        .bind(1, std::string_view(scope))
                        .bind(2, std::string_view(key))
                        .bind(3, static_cast<int64_t>(response.status))
                        .bind(4, std::string_view(response.location))
                        .bind(5, std::string_view(response.body))
                        .bind(6, expired_before)
                        .run("store idempotent response");
    if (stored.ok() && sqlite3_changes(connection.handle()) == 0)
      stored = not_found("no idempotency key " + key + " in " + scope);
    return stored;
  });
}

Result<int64_t> SqliteDatabase::sweep_idempotency_keys(int max_rows) {
  if (max_rows < 1) return failure<int64_t>(invalid("max_rows must be at least 1"));
  const int64_t expired_before = now_us() - kIdempotencyKeyLifetimeUs;
  int64_t deleted = 0;
  Status status = writer_->submit([&](Connection& connection) {
    Result<sqlite3_stmt*> statement = connection.statement(Sql::sweep_idempotency_keys);
    if (!statement.ok()) return statement.status;
    Status swept = Query(connection, *statement.value)
                       .bind(1, expired_before)
                       .bind(2, static_cast<int64_t>(max_rows))
                       .run("sweep idempotency keys");
    if (swept.ok()) deleted = sqlite3_changes(connection.handle());
    return swept;
  });
  if (!status.ok()) return failure<int64_t>(status);
  return success(deleted);
}

Result<CalibrationRow> SqliteDatabase::current_calibration(const std::string& device_id,
                                                           std::optional<int64_t> at_us,
                                                           TimePolicy policy) {
  std::optional<CalibrationRow> row;
  Status status = readers_.with_connection([&](Connection& connection) {
    if (!at_us) return current_before(connection, device_id, kLatest, row);
    switch (policy) {
      case TimePolicy::before: return current_before(connection, device_id, *at_us, row);
      case TimePolicy::after: return current_after(connection, device_id, *at_us, row);
      case TimePolicy::nearest: break;
    }
    Status begun = begin_read(connection);
    return begun.ok() ? current_nearest(connection, device_id, *at_us, row) : begun;
  });
  if (status.ok() && !row) status = not_found("no accepted calibration for device " + device_id);
  if (!status.ok()) return failure<CalibrationRow>(status);
  return success(std::move(*row));
}

Result<Page> SqliteDatabase::history(const std::string& device_id, int limit,
                                     const std::optional<std::string>& cursor) {
  CursorPosition position;
  Status checked = check_history_request(limit, cursor, position.recorded_at_us, position.batch_id);
  if (!checked.ok()) return failure<Page>(checked);
  Page page;
  Status status = readers_.with_connection([&](Connection& connection) {
    Result<sqlite3_stmt*> statement = connection.statement(Sql::history_page);
    if (!statement.ok()) return statement.status;
    Query query(connection, *statement.value);
    query.bind(1, std::string_view(device_id))
        .bind(2, position.recorded_at_us)
        .bind(3, position.batch_id)
        .bind(4, static_cast<int64_t>(limit) + 1);  // one extra row tells whether a next exists
    return collect_rows(query, page.items, "history");
  });
  if (!status.ok()) return failure<Page>(status);
  finish_history_page(page, limit);
  return success(std::move(page));
}

Result<std::vector<WindowEntry>> SqliteDatabase::accepted_between(const std::string& device_id,
                                                                  std::optional<int64_t> since_us,
                                                                  std::optional<int64_t> until_us,
                                                                  std::optional<int> last_n,
                                                                  const KnownBatch& known) {
  using Entries = std::vector<WindowEntry>;
  const int64_t since = since_us.value_or(kEarliest);
  const int64_t until = until_us.value_or(kLatest);
  Status checked = check_window(since, until, last_n);
  if (!checked.ok()) return failure<Entries>(checked);
  Entries entries;
  Status status = readers_.with_connection([&](Connection& connection) {
    Status begun = begin_read(connection);  // keys and rows from one snapshot
    if (!begun.ok()) return begun;
    Status keys = window_keys(connection, device_id, since, until, last_n, entries);
    if (!keys.ok()) return keys;
    for (WindowEntry& entry : entries) {
      if (known && known(entry.batch_id)) continue;
      Status row = calibration_by_id(connection, entry.batch_id, entry.row);
      if (!row.ok()) return row;
    }
    return Status{};
  });
  if (!status.ok()) return failure<Entries>(status);
  std::reverse(entries.begin(), entries.end());  // the query walks newest first (for last_n)
  return success(std::move(entries));
}

Result<BatchSamples> SqliteDatabase::batch_samples(const std::string& device_id, int64_t batch_id) {
  std::optional<BatchSamples> found;
  Status status = readers_.with_connection([&](Connection& connection) {
    Result<sqlite3_stmt*> statement = connection.statement(Sql::batch_samples);
    if (!statement.ok()) return statement.status;
    Query query(connection, *statement.value);
    query.bind(1, batch_id).bind(2, std::string_view(device_id));
    const int rc = query.step();
    if (rc == SQLITE_DONE) return Status{};
    if (rc != SQLITE_ROW) return query.error(rc, "read samples");
    std::optional<std::vector<Sample>> samples = decode_samples(query.blob(4), query.bytes(4));
    if (!samples || samples->size() != static_cast<size_t>(query.int64(3))) {
      return Status{StatusCode::corrupt,
                    "samples of batch " + std::to_string(batch_id) + " have an impossible length"};
    }
    std::optional<std::vector<Sample>> accel;
    if (!query.is_null(5)) {
      accel = decode_samples(query.blob(5), query.bytes(5));
      if (!accel || accel->size() != samples->size())
        return Status{StatusCode::corrupt, "accelerometer samples of batch " +
                                               std::to_string(batch_id) +
                                               " have an impossible length"};
    }
    found = BatchSamples{query.int64(0),
                         query.text(1),
                         query.text(2),
                         std::move(*samples),
                         accel ? std::move(*accel) : std::vector<Sample>{},
                         query.optional_text(6)};
    return Status{};
  });
  if (status.ok() && !found) {
    status = not_found("no batch " + std::to_string(batch_id) + " for device " + device_id);
  }
  if (!status.ok()) return failure<BatchSamples>(status);
  return success(std::move(*found));
}

Result<DevicePage> SqliteDatabase::devices(int limit, const std::optional<std::string>& cursor) {
  std::string after;
  Status status = check_device_page_request(limit, cursor, after);
  if (!status.ok()) return failure<DevicePage>(status);
  DevicePage page;
  status = readers_.with_connection([&](Connection& connection) {
    Status begun = begin_read(connection);
    if (!begun.ok()) return begun;
    Result<sqlite3_stmt*> statement = connection.statement(Sql::list_devices);
    if (!statement.ok()) return statement.status;
    {
      Query query(connection, *statement.value);
      query.bind(1, std::string_view(after));
      query.bind(2, static_cast<int64_t>(limit) + 1);
      for (int rc = query.step(); rc != SQLITE_DONE; rc = query.step()) {
        if (rc != SQLITE_ROW) return query.error(rc, "list devices");
        page.items.push_back(
            DeviceSummary{query.text(0), query.int64(1), query.int64(2), query.int64(3), {}});
      }
    }
    finish_device_page(page, limit);
    for (DeviceSummary& summary : page.items) {
      Status found = current_before(connection, summary.device_id, kLatest, summary.current);
      if (!found.ok()) return found;
    }
    return Status{};
  });
  if (!status.ok()) return failure<DevicePage>(status);
  return success(std::move(page));
}

Result<bool> SqliteDatabase::device_exists(const std::string& device_id) {
  bool exists = false;
  Status status = readers_.with_connection([&](Connection& connection) {
    Result<sqlite3_stmt*> statement = connection.statement(Sql::device_exists);
    if (!statement.ok()) return statement.status;
    Query query(connection, *statement.value);
    query.bind(1, std::string_view(device_id));
    const int rc = query.step();
    if (rc != SQLITE_ROW && rc != SQLITE_DONE) return query.error(rc, "device exists");
    exists = rc == SQLITE_ROW;
    return Status{};
  });
  if (!status.ok()) return failure<bool>(status);
  return success(exists);
}

Result<Suit> SqliteDatabase::put_suit(const Suit& suit) {
  Status status = check_suit(suit);
  if (!status.ok()) return failure<Suit>(status);
  Suit stored = suit;
  stored.updated_at_us = now_us();
  status = writer_->submit([&](Connection& connection) { return write_suit(connection, stored); });
  if (!status.ok()) return failure<Suit>(status);
  changes_.suit(stored.suit_id);
  return success(std::move(stored));
}

Result<Suit> SqliteDatabase::get_suit(const std::string& suit_id) {
  std::optional<Suit> suit;
  Status status = readers_.with_connection([&](Connection& connection) {
    Status begun = begin_read(connection);
    if (!begun.ok()) return begun;
    Result<sqlite3_stmt*> statement = connection.statement(Sql::get_suit);
    if (!statement.ok()) return statement.status;
    {
      Query query(connection, *statement.value);
      query.bind(1, std::string_view(suit_id));
      const int rc = query.step();
      if (rc == SQLITE_DONE) return Status{};
      if (rc != SQLITE_ROW) return query.error(rc, "get suit");
      suit = Suit{query.text(0), {}, query.int64(1)};
    }
    return read_members(connection, *suit);
  });
  if (status.ok() && !suit) status = not_found("no suit " + suit_id);
  if (!status.ok()) return failure<Suit>(status);
  return success(std::move(*suit));
}

Result<bool> SqliteDatabase::delete_suit(const std::string& suit_id) {
  Status status = writer_->submit([&](Connection& connection) {
    Result<sqlite3_stmt*> statement = connection.statement(Sql::delete_suit);
    if (!statement.ok()) return statement.status;
    Status deleted =
        Query(connection, *statement.value).bind(1, std::string_view(suit_id)).run("delete suit");
    if (deleted.ok() && sqlite3_changes(connection.handle()) == 0) {
      deleted = not_found("no suit " + suit_id);
    }
    return deleted;
  });
  if (!status.ok()) return failure<bool>(status);
  changes_.suit(suit_id);
  return success(true);
}

Result<std::vector<Suit>> SqliteDatabase::suits() {
  std::vector<Suit> list;
  Status status = readers_.with_connection([&](Connection& connection) {
    Status begun = begin_read(connection);
    if (!begun.ok()) return begun;
    Result<sqlite3_stmt*> statement = connection.statement(Sql::list_suits);
    if (!statement.ok()) return statement.status;
    {
      Query query(connection, *statement.value);
      for (int rc = query.step(); rc != SQLITE_DONE; rc = query.step()) {
        if (rc != SQLITE_ROW) return query.error(rc, "list suits");
        list.push_back(Suit{query.text(0), {}, query.int64(1)});
      }
    }
    for (Suit& suit : list) {
      Status read = read_members(connection, suit);
      if (!read.ok()) return read;
    }
    return Status{};
  });
  if (!status.ok()) return failure<std::vector<Suit>>(status);
  return success(std::move(list));
}

Status SqliteDatabase::ping() {
  return readers_.with_connection(
      [](Connection& connection) { return connection.run(Sql::ping, "ping"); });
}

Status SqliteDatabase::backup_to(const std::string& out_path) {
  return backup_file(options_.path, out_path);
}

Status SqliteDatabase::check_writable() { return writer_->probe_writable(); }

Status SqliteDatabase::verify() {
  return readers_.with_connection([](Connection& connection) {
    Status status = begin_read(connection);
    if (!status.ok()) return status;
    Result<std::string> integrity = connection.query_text("PRAGMA integrity_check", "integrity");
    if (!integrity.ok()) return integrity.status;
    if (*integrity.value != "ok") {
      return Status{StatusCode::corrupt, "integrity_check: " + *integrity.value};
    }
    Result<std::string> foreign = connection.query_text("PRAGMA foreign_key_check", "fk check");
    if (!foreign.ok()) return foreign.status;
    if (!foreign.value->empty()) {
      return Status{StatusCode::corrupt, "foreign_key_check: violation in " + *foreign.value};
    }
    status = single_count_is_zero(connection, Sql::count_orphan_batches,
                                  "batches without their calibration");
    if (!status.ok()) return status;
    return single_count_is_zero(connection, Sql::count_device_mismatches,
                                "device counters that disagree with their rows");
  });
}

void SqliteDatabase::set_change_listener(ChangeListener listener) {
  // This process is the only one writing the file (ProcessLock), so every change is its own
  // and is announced by the call that committed it: always live.
  changes_.set(std::move(listener));
}

StorageStats SqliteDatabase::stats() const {
  StorageStats stats;
  writer_->add_stats(stats);
  stats.reader_connections = static_cast<uint64_t>(readers_.size());
  return stats;
}

}  // namespace magcal::storage::detail
