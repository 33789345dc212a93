// database.cpp — magcal::storage::Database: open, writes through the Writer, reads from the pool.
//
// Open sequence (nothing is written until the file is known to be ours):
//   1. create the parent folder if missing;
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
#include "magcal/storage.hpp"
#include "reader_pool.hpp"
#include "schema.hpp"
#include "sqlite_connection.hpp"
#include "writer.hpp"

namespace magcal::storage {

using detail::Connection;
using detail::Query;
using detail::Sql;

namespace {

// history() page size bounds (the API documents limit 1..1000).
constexpr int kMinPageLimit = 1;
constexpr int kMaxPageLimit = 1000;
// Longest id storage accepts. The API allows 64 characters; this only stops pathological input
// reaching the database if a caller forgets to validate.
constexpr size_t kMaxIdLength = 256;
constexpr int64_t kEarliest = std::numeric_limits<int64_t>::min();
constexpr int64_t kLatest = std::numeric_limits<int64_t>::max();

int64_t now_us() {
  return std::chrono::duration_cast<std::chrono::microseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

Status invalid(std::string message) { return {StatusCode::invalid, std::move(message)}; }
Status not_found(std::string message) { return {StatusCode::not_found, std::move(message)}; }

template <class T>
Result<T> failure(Status status) {
  return {std::move(status), std::nullopt};
}
template <class T>
Result<T> success(T value) {
  return {{}, std::move(value)};
}

Status check_id(std::string_view what, const std::string& id) {
  if (id.empty()) return invalid(std::string(what) + " is empty");
  if (id.size() > kMaxIdLength) return invalid(std::string(what) + " is too long");
  return {};
}

Status check_new_batch(const NewBatch& batch) {
  Status status = check_id("device_id", batch.device_id);
  if (!status.ok()) return status;
  if (batch.temperature_c && !std::isfinite(*batch.temperature_c)) {
    return invalid("temperature_c is not finite");
  }
  return {};
}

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

// |a - b| without overflow (times may be anywhere in int64).
uint64_t distance(int64_t a, int64_t b) {
  return a > b ? static_cast<uint64_t>(a) - static_cast<uint64_t>(b)
               : static_cast<uint64_t>(b) - static_cast<uint64_t>(a);
}

Status current_nearest(Connection& connection, const std::string& device_id, int64_t at_us,
                       std::optional<CalibrationRow>& row) {
  std::optional<CalibrationRow> before, after;
  Status status = current_before(connection, device_id, at_us, before);
  if (status.ok()) status = current_after(connection, device_id, at_us, after);
  if (!status.ok()) return status;
  if (before && after) {
    const bool after_is_closer =
        distance(after->recorded_at_us, at_us) < distance(at_us, before->recorded_at_us);
    row = after_is_closer ? std::move(after) : std::move(before);
  } else {
    row = before ? std::move(before) : std::move(after);
  }
  return {};
}

// Starts a read transaction on a pooled reader; the pool ends it at check-in.
Status begin_read(Connection& connection) {
  return connection.run(Sql::begin_read, "begin read transaction");
}

Status write_one_batch(Connection& connection, const NewBatch& batch,
                       const NewCalibration& calibration, int64_t created_at_us, BatchRef& ref) {
  const int64_t recorded_at_us = batch.recorded_at_us != 0 ? batch.recorded_at_us : created_at_us;
  const std::string samples = detail::encode_samples(batch.samples);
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
      .bind_blob(10, samples.data(), samples.size());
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
  return {};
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

Status check_suit(const Suit& suit) {
  Status status = check_id("suit_id", suit.suit_id);
  std::set<std::string_view> seen;
  for (const SuitMember& member : suit.members) {
    if (!status.ok()) break;
    status = check_id("member device_id", member.device_id);
    if (status.ok() && !seen.insert(member.device_id).second) {
      status = invalid("device " + member.device_id + " is listed twice in suit " + suit.suit_id);
    }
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

struct Database::Impl {
  Impl(const OpenOptions& options, std::string folder)
      : options(options),
        readers(options.path, options.busy_timeout_ms, options.reader_connections),
        folder(std::move(folder)) {}

  OpenOptions options;
  detail::ReaderPool readers;
  std::string folder;
  std::unique_ptr<detail::Writer> writer;
};

Result<std::unique_ptr<Database>> Database::open(const OpenOptions& options) {
  if (options.path.empty()) return failure<std::unique_ptr<Database>>(invalid("empty path"));
  const std::string folder = parent_folder(options.path);
  Status status = create_folder(folder);
  if (status.ok()) status = detail::check_file_is_sqlite(options.path);
  if (!status.ok()) return failure<std::unique_ptr<Database>>(status);

  Result<std::unique_ptr<Connection>> writer = Connection::open(
      options.path, SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE, options.busy_timeout_ms);
  if (!writer.ok()) return failure<std::unique_ptr<Database>>(writer.status);
  if (sqlite3_db_readonly((*writer.value)->handle(), "main") == 1) {
    return failure<std::unique_ptr<Database>>(
        {StatusCode::read_only, "database file is not writable: " + options.path});
  }
  status = detail::check_and_migrate(**writer.value);
  if (!status.ok()) return failure<std::unique_ptr<Database>>(status);

  auto impl = std::make_unique<Impl>(options, folder);
  status = impl->readers.open_all();
  if (!status.ok()) return failure<std::unique_ptr<Database>>(status);
  impl->writer = std::make_unique<detail::Writer>(
      options.path, folder, options.busy_timeout_ms, options.max_group_commit,
      detail::CheckpointPolicy::every(options.wal_checkpoint_frames), std::move(*writer.value));
  return success(std::unique_ptr<Database>(new Database(std::move(impl))));
}

Database::Database(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}

Database::~Database() {
  impl_->writer->stop();  // drains: every queued request is answered
  impl_->readers.close_all();
  impl_->writer->checkpoint_and_close();
}

Result<BatchRef> Database::insert_batch(const NewBatch& batch, const NewCalibration& calibration) {
  Status status = check_new_batch(batch);
  if (!status.ok()) return failure<BatchRef>(status);
  const int64_t created_at_us = now_us();
  BatchRef ref;
  status = impl_->writer->submit([&](Connection& connection) {
    return write_one_batch(connection, batch, calibration, created_at_us, ref);
  });
  if (!status.ok()) return failure<BatchRef>(status);
  return success(ref);
}

Result<std::vector<BatchRef>> Database::insert_batches(
    const std::vector<NewBatch>& batches, const std::vector<NewCalibration>& calibrations) {
  using Refs = std::vector<BatchRef>;
  if (batches.empty()) return failure<Refs>(invalid("no batches"));
  if (batches.size() != calibrations.size()) {
    return failure<Refs>(invalid("batches and calibrations differ in number"));
  }
  for (const NewBatch& batch : batches) {
    Status status = check_new_batch(batch);
    if (!status.ok()) return failure<Refs>(status);
  }
  const int64_t created_at_us = now_us();
  Refs refs(batches.size());
  // One request = one SAVEPOINT: if any batch fails, all of them roll back together.
  Status status = impl_->writer->submit([&](Connection& connection) {
    Status written;
    for (size_t i = 0; i < batches.size() && written.ok(); ++i) {
      written = write_one_batch(connection, batches[i], calibrations[i], created_at_us, refs[i]);
      if (!written.ok()) written.message = "batch " + std::to_string(i) + ": " + written.message;
    }
    return written;
  });
  if (!status.ok()) return failure<Refs>(status);
  return success(std::move(refs));
}

Result<CalibrationRow> Database::current_calibration(const std::string& device_id,
                                                     std::optional<int64_t> at_us,
                                                     TimePolicy policy) {
  std::optional<CalibrationRow> row;
  Status status = impl_->readers.with_connection([&](Connection& connection) {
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

Result<Page> Database::history(const std::string& device_id, int limit,
                               const std::optional<std::string>& cursor) {
  if (limit < kMinPageLimit || limit > kMaxPageLimit) {
    return failure<Page>(invalid("limit must be 1..1000"));
  }
  detail::CursorPosition position{kLatest, kLatest};
  if (cursor) {
    std::optional<detail::CursorPosition> decoded = detail::decode_cursor(*cursor);
    if (!decoded) return failure<Page>(invalid("invalid cursor"));
    position = *decoded;
  }
  Page page;
  Status status = impl_->readers.with_connection([&](Connection& connection) {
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
  if (page.items.size() > static_cast<size_t>(limit)) {
    page.items.resize(static_cast<size_t>(limit));
    const CalibrationRow& last = page.items.back();
    page.next_cursor = detail::encode_cursor({last.recorded_at_us, last.batch_id});
  }
  return success(std::move(page));
}

Result<std::vector<CalibrationRow>> Database::accepted_between(const std::string& device_id,
                                                               std::optional<int64_t> since_us,
                                                               std::optional<int64_t> until_us,
                                                               std::optional<int> last_n) {
  using Rows = std::vector<CalibrationRow>;
  const int64_t since = since_us.value_or(kEarliest);
  const int64_t until = until_us.value_or(kLatest);
  if (since > until) return failure<Rows>(invalid("since is after until"));
  if (last_n && *last_n < 1) return failure<Rows>(invalid("last must be at least 1"));
  Rows rows;
  Status status = impl_->readers.with_connection([&](Connection& connection) {
    Result<sqlite3_stmt*> statement = connection.statement(Sql::accepted_between);
    if (!statement.ok()) return statement.status;
    Query query(connection, *statement.value);
    query.bind(1, std::string_view(device_id))
        .bind(2, since)
        .bind(3, until)
        .bind(4, last_n ? static_cast<int64_t>(*last_n) : int64_t{-1});  // -1: no limit
    return collect_rows(query, rows, "accepted calibrations");
  });
  if (!status.ok()) return failure<Rows>(status);
  std::reverse(rows.begin(), rows.end());  // the query walks newest first (for last_n)
  return success(std::move(rows));
}

Result<BatchSamples> Database::batch_samples(const std::string& device_id, int64_t batch_id) {
  std::optional<BatchSamples> found;
  Status status = impl_->readers.with_connection([&](Connection& connection) {
    Result<sqlite3_stmt*> statement = connection.statement(Sql::batch_samples);
    if (!statement.ok()) return statement.status;
    Query query(connection, *statement.value);
    query.bind(1, batch_id).bind(2, std::string_view(device_id));
    const int rc = query.step();
    if (rc == SQLITE_DONE) return Status{};
    if (rc != SQLITE_ROW) return query.error(rc, "read samples");
    std::optional<std::vector<Sample>> samples =
        detail::decode_samples(query.blob(4), query.bytes(4));
    if (!samples || samples->size() != static_cast<size_t>(query.int64(3))) {
      return Status{StatusCode::corrupt,
                    "samples of batch " + std::to_string(batch_id) + " have an impossible length"};
    }
    found = BatchSamples{query.int64(0), query.text(1), query.text(2), std::move(*samples)};
    return Status{};
  });
  if (status.ok() && !found) {
    status = not_found("no batch " + std::to_string(batch_id) + " for device " + device_id);
  }
  if (!status.ok()) return failure<BatchSamples>(status);
  return success(std::move(*found));
}

Result<std::vector<DeviceSummary>> Database::devices() {
  using Summaries = std::vector<DeviceSummary>;
  Summaries summaries;
  Status status = impl_->readers.with_connection([&](Connection& connection) {
    Status begun = begin_read(connection);
    if (!begun.ok()) return begun;
    Result<sqlite3_stmt*> statement = connection.statement(Sql::list_devices);
    if (!statement.ok()) return statement.status;
    {
      Query query(connection, *statement.value);
      for (int rc = query.step(); rc != SQLITE_DONE; rc = query.step()) {
        if (rc != SQLITE_ROW) return query.error(rc, "list devices");
        summaries.push_back(
            DeviceSummary{query.text(0), query.int64(1), query.int64(2), query.int64(3), {}});
      }
    }
    for (DeviceSummary& summary : summaries) {
      Status found = current_before(connection, summary.device_id, kLatest, summary.current);
      if (!found.ok()) return found;
    }
    return Status{};
  });
  if (!status.ok()) return failure<Summaries>(status);
  return success(std::move(summaries));
}

Result<bool> Database::device_exists(const std::string& device_id) {
  bool exists = false;
  Status status = impl_->readers.with_connection([&](Connection& connection) {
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

Result<Suit> Database::put_suit(const Suit& suit) {
  Status status = check_suit(suit);
  if (!status.ok()) return failure<Suit>(status);
  Suit stored = suit;
  stored.updated_at_us = now_us();
  status =
      impl_->writer->submit([&](Connection& connection) { return write_suit(connection, stored); });
  if (!status.ok()) return failure<Suit>(status);
  return success(std::move(stored));
}

Result<Suit> Database::get_suit(const std::string& suit_id) {
  std::optional<Suit> suit;
  Status status = impl_->readers.with_connection([&](Connection& connection) {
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

Result<bool> Database::delete_suit(const std::string& suit_id) {
  Status status = impl_->writer->submit([&](Connection& connection) {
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
  return success(true);
}

Result<std::vector<Suit>> Database::suits() {
  std::vector<Suit> list;
  Status status = impl_->readers.with_connection([&](Connection& connection) {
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

Status Database::ping() {
  return impl_->readers.with_connection(
      [](Connection& connection) { return connection.run(Sql::ping, "ping"); });
}

Status Database::backup_to(const std::string& out_path) {
  return backup_file(impl_->options.path, out_path);
}

Status Database::check_writable() { return impl_->writer->probe_writable(); }

Status Database::verify() {
  return impl_->readers.with_connection([](Connection& connection) {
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

StorageStats Database::stats() const {
  StorageStats stats;
  impl_->writer->add_stats(stats);
  stats.reader_connections = static_cast<uint64_t>(impl_->readers.size());
  return stats;
}

std::string_view to_string(StatusCode code) {
  switch (code) {
    case StatusCode::ok: return "ok";
    case StatusCode::not_found: return "not_found";
    case StatusCode::conflict: return "conflict";
    case StatusCode::invalid: return "invalid";
    case StatusCode::read_only: return "read_only";
    case StatusCode::busy: return "busy";
    case StatusCode::corrupt: return "corrupt";
    case StatusCode::too_new: return "too_new";
    case StatusCode::io_error: return "io_error";
    case StatusCode::shutting_down: return "shutting_down";
  }
  return "unknown";
}

}  // namespace magcal::storage
