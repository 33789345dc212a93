// pg_database.cpp — the PostgreSQL backend (see pg_database.hpp).
//
// Every argument rule, limit and the nearest choice come from common.hpp, shared with SQLite; the
// statements are in pg_statements.cpp. Reads that need one snapshot (nearest, devices, suits)
// are single statements on a pooled connection. Writes go through the PgWriter (group commit):
// each call is one request, run in its own SAVEPOINT of the group's transaction — so
// insert_batches (all its batches in one request) and put_suit (suit row, members, NOTIFY) are
// all-or-nothing.
#include "pg/pg_database.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>
#include <unordered_map>

#include "codec.hpp"
#include "pg/pg_schema.hpp"

namespace magcal::storage::detail {
namespace {

// The writer's lock names (pg_writer.hpp, "Lock order"): one per row group a write touches.
std::string device_lock(const std::string& device_id) { return "device:" + device_id; }
std::string suit_lock(const std::string& suit_id) { return "suit:" + suit_id; }
std::string key_lock(const std::string& scope) { return "key:" + scope; }

// Columns of one CalibrationRow from `first` on (see MAGCAL_PG_CALIBRATION_COLUMNS).
CalibrationRow read_calibration_row(const PgRow& row, int first) {
  CalibrationRow out;
  out.batch_id = row.int64(first + 0);
  out.device_id = row.text(first + 1);
  out.recorded_at_us = row.int64(first + 2);
  out.created_at_us = row.int64(first + 3);
  out.temperature_c = row.optional_real(first + 4);
  out.accepted = row.boolean(first + 5);
  out.model = row.text(first + 6);
  // As in SQLite, NaN (a refused fit without a finite rmse) is stored as NULL and read as NaN.
  out.rmse =
      row.is_null(first + 7) ? std::numeric_limits<double>::quiet_NaN() : row.real(first + 7);
  out.reasons_json = row.text(first + 8);
  out.calibration_json = row.text(first + 9);
  out.meta_json = row.text(first + 10);
  out.suit_id = row.optional_text(first + 11);
  return out;
}

Status collect_rows(PgConnection& connection, PgSql id, const PgParams& params,
                    std::vector<CalibrationRow>& rows, std::string_view context) {
  Result<PgResult> result = connection.run(id, params, context);
  if (!result.ok()) return result.status;
  const int count = PQntuples(result.value->get());
  for (int i = 0; i < count; ++i) rows.push_back(read_calibration_row({result.value->get(), i}, 0));
  return {};
}

Status one_row(PgConnection& connection, PgSql id, const PgParams& params,
               std::optional<CalibrationRow>& row, std::string_view context) {
  std::vector<CalibrationRow> rows;
  Status status = collect_rows(connection, id, params, rows, context);
  if (status.ok() && !rows.empty()) row = std::move(rows.front());
  return status;
}

// accepted_between()'s keys, newest first, appended to `entries`; the newest with its row (the
// statement reads that one along, see accepted_keys).
Status window_keys(PgConnection& connection, const std::string& device_id, int64_t since,
                   int64_t until, std::optional<int64_t> limit, std::vector<WindowEntry>& entries) {
  Result<PgResult> result =
      connection.run(PgSql::accepted_keys,
                     PgParams().text(device_id).int64(since).int64(until).optional_int64(limit),
                     "accepted calibrations");
  if (!result.ok()) return result.status;
  for (int i = 0; i < PQntuples(result.value->get()); ++i) {
    const PgRow row(result.value->get(), i);
    WindowEntry& entry = entries.emplace_back(WindowEntry{row.int64(0), row.int64(1), {}});
    if (!row.is_null(2)) entry.row = read_calibration_row(row, 2);
  }
  return {};
}

// Asks `known` once per entry: drops the row of a known entry that came with the keys, and reads,
// in one statement, the row of every other entry it does not know. corrupt when a row is missing
// (a key was read, so it exists).
Status read_unknown_rows(PgConnection& connection, const KnownBatch& known,
                         std::vector<WindowEntry>& entries) {
  std::unordered_map<int64_t, WindowEntry*> wanted;
  std::string ids = "{";
  for (WindowEntry& entry : entries) {
    if (known && known(entry.batch_id)) {
      entry.row.reset();
      continue;
    }
    if (entry.row) continue;
    if (!wanted.empty()) ids += ',';
    ids += std::to_string(entry.batch_id);
    wanted.emplace(entry.batch_id, &entry);
  }
  ids += '}';
  if (wanted.empty()) return {};
  std::vector<CalibrationRow> rows;
  Status status = collect_rows(connection, PgSql::calibrations_by_id, PgParams().text(ids), rows,
                               "accepted calibrations");
  if (!status.ok()) return status;
  for (CalibrationRow& row : rows)
    if (auto it = wanted.find(row.batch_id); it != wanted.end()) it->second->row = std::move(row);
  for (const auto& [batch_id, entry] : wanted)
    if (!entry->row)
      return Status{StatusCode::corrupt,
                    "calibration of batch " + std::to_string(batch_id) + " has no batch row"};
  return {};
}

Status current_nearest(PgConnection& connection, const std::string& device_id, int64_t at_us,
                       std::optional<CalibrationRow>& row) {
  Result<PgResult> result = connection.run(
      PgSql::current_nearest, PgParams().text(device_id).int64(at_us), "nearest calibration");
  if (!result.ok()) return result.status;
  std::optional<CalibrationRow> before, after;
  for (int i = 0; i < PQntuples(result.value->get()); ++i) {
    const PgRow pg_row(result.value->get(), i);
    (pg_row.int64(0) == 0 ? before : after) = read_calibration_row(pg_row, 1);
  }
  row = pick_nearest(std::move(before), std::move(after), at_us);
  return {};
}

// The parameters of PgSql::insert_batch; they borrow from the arguments, `samples` and `accel`
// (the encoded samples), which must outlive them.
void batch_params(PgParams& params, const NewBatch& batch, const NewCalibration& calibration,
                  int64_t created_at_us, const std::string& samples, const std::string& accel) {
  const int64_t recorded_at_us = batch.recorded_at_us.value_or(created_at_us);
  params.text(batch.device_id)
      .int64(created_at_us)
      .int64(calibration.accepted ? 1 : 0)
      .int64(recorded_at_us)
      .text(batch.unit)
      .text(batch.source_format)
      .real(batch.temperature_c)
      .text(batch.meta_json)
      .optional_text(batch.suit_id)
      .int64(static_cast<int64_t>(batch.samples.size()))
      .bytes(samples)
      .text(calibration.model)
      .real(calibration.rmse)
      .text(calibration.reasons_json)
      .text(calibration.calibration_json);
  if (batch.accel.empty())
    params.optional_text(std::nullopt);  // NULL: no accelerometer
  else
    params.bytes(accel);
  params.optional_text(batch.accel_convention);
}

Status read_batch_id(const PGresult* result, int64_t created_at_us, BatchRef& ref) {
  if (PQntuples(result) != 1) return {StatusCode::io_error, "insert gave no batch id"};
  const PgRow row(result, 0);
  ref = BatchRef{row.int64(0), created_at_us, row.boolean(1)};
  return {};
}

Status write_one_batch(PgConnection& connection, const NewBatch& batch,
                       const NewCalibration& calibration, int64_t created_at_us, BatchRef& ref) {
  const std::string samples = encode_samples(batch.samples);
  const std::string accel = encode_samples(batch.accel);
  PgParams params;
  batch_params(params, batch, calibration, created_at_us, samples, accel);
  Result<PgResult> result = connection.run(PgSql::insert_batch, params, "insert batch");
  if (!result.ok()) return result.status;
  return read_batch_id(result.value->get(), created_at_us, ref);
}

// Stores `key` for the batches just written (same transaction). conflict when the scope holds the
// key unexpired: the request then rolls back as a whole.
Status write_idempotency_key(PgConnection& connection, const IdempotencyKey& key,
                             const std::vector<BatchRef>& refs, int64_t created_at_us) {
  Result<PgResult> result = connection.run(PgSql::upsert_idempotency_key,
                                           PgParams()
                                               .text(key.scope)
                                               .text(key.key)
                                               .text(key.fingerprint)
                                               .text(encode_batch_ids(refs))
                                               .int64(created_at_us)
                                               .int64(created_at_us - kIdempotencyKeyLifetimeUs),
                                           "store idempotency key");
  if (!result.ok()) return result.status;
  if (PQntuples(result.value->get()) == 0) return idempotency_key_taken(key);
  return {};
}

Status write_suit(PgConnection& connection, const Suit& suit) {
  Result<PgResult> done = connection.run(
      PgSql::upsert_suit, PgParams().text(suit.suit_id).int64(suit.updated_at_us), "store suit");
  if (done.ok()) {
    done = connection.run(PgSql::delete_suit_members, PgParams().text(suit.suit_id),
                          "clear suit members");
  }
  for (size_t position = 0; position < suit.members.size() && done.ok(); ++position) {
    const SuitMember& member = suit.members[position];
    done = connection.run(PgSql::insert_suit_member,
                          PgParams()
                              .text(suit.suit_id)
                              .int64(static_cast<int64_t>(position))
                              .text(member.device_id)
                              .text(member.name),
                          "store suit member");
  }
  if (done.ok()) {
    done = connection.run(PgSql::announce_suit, PgParams().text(suit.suit_id), "announce suit");
  }
  return done.status;
}

// Rows of get_suit / list_suits (suit_id, updated_at_us, member device_id, member name) grouped
// into suits; an empty suit has one row with NULL member columns.
std::vector<Suit> suits_from(const PGresult* result) {
  std::vector<Suit> suits;
  for (int i = 0; i < PQntuples(result); ++i) {
    const PgRow row(result, i);
    const std::string suit_id = row.text(0);
    if (suits.empty() || suits.back().suit_id != suit_id) {
      suits.push_back(Suit{suit_id, {}, row.int64(1)});
    }
    if (!row.is_null(2)) suits.back().members.push_back(SuitMember{row.text(2), row.text(3)});
  }
  return suits;
}

Status count_is_zero(PgConnection& connection, PgSql id, std::string_view what) {
  Result<PgResult> result = connection.run(id, {}, what);
  if (!result.ok()) return result.status;
  const int64_t count = PgRow(result.value->get(), 0).int64(0);
  if (count != 0) return {StatusCode::corrupt, std::string(what) + ": " + std::to_string(count)};
  return {};
}

}  // namespace

PgDatabase::PgDatabase(const OpenOptions& options)
    : pool_(options.path,
            options.pool_connections > 0 ? options.pool_connections : kDefaultPoolConnections,
            options.busy_timeout_ms,
            [](PgConnection& connection) { return check_and_migrate_pg(connection); }),
      write_pool_(options.path, kWriterConnections, options.busy_timeout_ms,
                  [](PgConnection& connection) { return check_and_migrate_pg(connection); }) {
  pool_.share_staleness_with(write_pool_);
  write_pool_.share_staleness_with(pool_);
  // Not live until the listener has connected (it says so itself, just below).
  changes_.set_live(false);
  listener_ = std::make_unique<PgListener>(options.path, changes_, [this] {
    pool_.discard_idle();
    write_pool_.discard_idle();
  });
  writer_ = std::make_unique<PgWriter>(write_pool_, options.max_group_commit);
}

PgDatabase::~PgDatabase() {
  writer_.reset();  // drains: every queued request is answered
  listener_.reset();
  pool_.close();
  write_pool_.close();
}

Result<std::unique_ptr<Database>> PgDatabase::open(const OpenOptions& options) {
  Status status = PgConnection::check_conninfo(options.path);
  if (!status.ok()) return failure<std::unique_ptr<Database>>(status);
  std::unique_ptr<PgDatabase> database(new PgDatabase(options));
  // One connection now: a schema that is not ours, or too new, refuses the start. An unreachable
  // server does not: the pool keeps reconnecting and ping() reports io_error meanwhile.
  status = database->ping();
  const bool refuse = status.code == StatusCode::corrupt || status.code == StatusCode::too_new ||
                      status.code == StatusCode::invalid || status.code == StatusCode::read_only;
  if (refuse) return failure<std::unique_ptr<Database>>(status);
  return success(std::unique_ptr<Database>(std::move(database)));
}

Status PgDatabase::submit_one_batch(const NewBatch& batch, const NewCalibration& calibration,
                                    int64_t created_at_us, BatchRef& ref,
                                    std::string_view failure_prefix) {
  const std::string samples = encode_samples(batch.samples);
  const std::string accel = encode_samples(batch.accel);
  PgParams params;
  batch_params(params, batch, calibration, created_at_us, samples, accel);
  auto on_result = [&](const PGresult* result) {
    return read_batch_id(result, created_at_us, ref);
  };
  const PgWriter::Single single{PgSql::insert_batch, &params, on_result};
  return writer_->submit(
      [&](PgConnection& connection) {
        Result<PgResult> result = connection.run(PgSql::insert_batch, params, "insert batch");
        Status status = result.ok() ? on_result(result.value->get()) : result.status;
        if (!status.ok()) status.message.insert(0, failure_prefix);
        return status;
      },
      {device_lock(batch.device_id)}, &single);
}

Result<BatchRef> PgDatabase::insert_batch(const NewBatch& batch,
                                          const NewCalibration& calibration) {
  Status status = check_new_batch(batch);
  if (!status.ok()) return failure<BatchRef>(status);
  BatchRef ref;
  status = submit_one_batch(batch, calibration, now_us(), ref, "");
  if (!status.ok()) return failure<BatchRef>(status);
  return success(ref);
}

Result<std::vector<BatchRef>> PgDatabase::insert_batches(
    const std::vector<NewBatch>& batches, const std::vector<NewCalibration>& calibrations,
    const IdempotencyKey* key) {
  using Refs = std::vector<BatchRef>;
  Status status = check_new_batches(batches, calibrations);
  if (status.ok() && key) status = check_idempotency_key(*key);
  if (!status.ok()) return failure<Refs>(status);
  const int64_t created_at_us = now_us();
  Refs refs(batches.size());
  if (batches.size() == 1 && !key) {
    // One batch is one statement: the writer may pipeline it with the rest of its group (the
    // device upload route's case).
    status = submit_one_batch(batches[0], calibrations[0], created_at_us, refs[0], "batch 0: ");
    if (!status.ok()) return failure<Refs>(status);
    return success(std::move(refs));
  }
  std::vector<std::string> locks;
  for (const NewBatch& batch : batches) locks.push_back(device_lock(batch.device_id));
  if (key) locks.push_back(key_lock(key->scope));
  // One request = one SAVEPOINT: if any batch fails, all of them roll back together.
  status = writer_->submit(
      [&](PgConnection& connection) {
        Status written;
        for (size_t i = 0; i < batches.size() && written.ok(); ++i) {
          written =
              write_one_batch(connection, batches[i], calibrations[i], created_at_us, refs[i]);
          if (!written.ok())
            written.message = "batch " + std::to_string(i) + ": " + written.message;
        }
        if (written.ok() && key)
          written = write_idempotency_key(connection, *key, refs, created_at_us);
        return written;
      },
      std::move(locks));
  if (!status.ok()) return failure<Refs>(status);
  replaced_within_call(batches, calibrations, created_at_us, refs);
  return success(std::move(refs));
}

Result<IdempotencyRecord> PgDatabase::idempotency_record(const std::string& scope,
                                                         const std::string& key) {
  std::optional<IdempotencyRecord> record;
  Status status = read([&](PgConnection& connection) {
    record.reset();
    Result<PgResult> result =
        connection.run(PgSql::get_idempotency_key,
                       PgParams().text(scope).text(key).int64(now_us() - kIdempotencyKeyLifetimeUs),
                       "read idempotency key");
    if (!result.ok() || PQntuples(result.value->get()) == 0) return result.status;
    const PgRow row(result.value->get(), 0);
    std::optional<std::vector<int64_t>> ids = decode_batch_ids(row.text(1));
    if (!ids) return Status{StatusCode::corrupt, "idempotency key with unreadable batch ids"};
    IdempotencyRecord& found = record.emplace();
    found.fingerprint = row.text(0);
    found.created_at_us = row.int64(2);
    for (int64_t id : *ids) found.batches.push_back(BatchRef{id, found.created_at_us});
    if (!row.is_null(3))
      found.response =
          StoredResponse{static_cast<int>(row.int64(3)), row.optional_text(4).value_or(""),
                         row.optional_text(5).value_or("")};
    return Status{};
  });
  if (status.ok() && !record) status = not_found("no idempotency key " + key + " in " + scope);
  if (!status.ok()) return failure<IdempotencyRecord>(status);
  return success(std::move(*record));
}

Status PgDatabase::store_idempotent_response(const std::string& scope, const std::string& key,
                                             const StoredResponse& response) {
  const int64_t expired_before = now_us() - kIdempotencyKeyLifetimeUs;
  return writer_->submit(
      [&](PgConnection& connection) {
        Result<PgResult> result = connection.run(PgSql::store_idempotent_response,
                                                 PgParams()
                                                     .text(scope)
                                                     .text(key)
                                                     .int64(response.status)
                                                     .text(response.location)
                                                     .text(response.body)
                                                     .int64(expired_before),
                                                 "store idempotent response");
        if (!result.ok()) return result.status;
        if (PQntuples(result.value->get()) == 0)
          return not_found("no idempotency key " + key + " in " + scope);
        return Status{};
      },
      {key_lock(scope)});
}

Result<int64_t> PgDatabase::sweep_idempotency_keys(int max_rows) {
  if (max_rows < 1) return failure<int64_t>(invalid("max_rows must be at least 1"));
  const int64_t expired_before = now_us() - kIdempotencyKeyLifetimeUs;
  int64_t deleted = 0;
  // No lock names: it deletes only keys past their lifetime, which no other write touches.
  Status status = writer_->submit(
      [&](PgConnection& connection) {
        Result<PgResult> result = connection.run(PgSql::sweep_idempotency_keys,
                                                 PgParams().int64(expired_before).int64(max_rows),
                                                 "sweep idempotency keys");
        if (result.ok()) deleted = PQntuples(result.value->get());
        return result.status;
      },
      {});
  if (!status.ok()) return failure<int64_t>(status);
  return success(deleted);
}

Result<CalibrationRow> PgDatabase::current_calibration(const std::string& device_id,
                                                       std::optional<int64_t> at_us,
                                                       TimePolicy policy) {
  std::optional<CalibrationRow> row;
  Status status = read([&](PgConnection& connection) {
    row.reset();
    if (at_us && policy == TimePolicy::nearest) {
      return current_nearest(connection, device_id, *at_us, row);
    }
    const bool after = at_us && policy == TimePolicy::after;
    return one_row(connection, after ? PgSql::current_after : PgSql::current_before,
                   PgParams().text(device_id).int64(at_us.value_or(kLatest)), row,
                   "current calibration");
  });
  if (status.ok() && !row) status = not_found("no accepted calibration for device " + device_id);
  if (!status.ok()) return failure<CalibrationRow>(status);
  return success(std::move(*row));
}

Result<Page> PgDatabase::history(const std::string& device_id, int limit,
                                 const std::optional<std::string>& cursor) {
  int64_t recorded_at_us = 0, batch_id = 0;
  Status status = check_history_request(limit, cursor, recorded_at_us, batch_id);
  if (!status.ok()) return failure<Page>(status);
  Page page;
  status = read([&](PgConnection& connection) {
    page.items.clear();
    // One extra row tells whether a next page exists.
    return collect_rows(
        connection, PgSql::history_page,
        PgParams().text(device_id).int64(recorded_at_us).int64(batch_id).int64(limit + 1),
        page.items, "history");
  });
  if (!status.ok()) return failure<Page>(status);
  finish_history_page(page, limit);
  return success(std::move(page));
}

Result<std::vector<WindowEntry>> PgDatabase::accepted_between(const std::string& device_id,
                                                              std::optional<int64_t> since_us,
                                                              std::optional<int64_t> until_us,
                                                              std::optional<int> last_n,
                                                              const KnownBatch& known) {
  using Entries = std::vector<WindowEntry>;
  const int64_t since = since_us.value_or(kEarliest);
  const int64_t until = until_us.value_or(kLatest);
  Status status = check_window(since, until, last_n);
  if (!status.ok()) return failure<Entries>(status);
  Entries entries;
  status = read([&](PgConnection& connection) {
    entries.clear();
    const std::optional<int64_t> limit =
        last_n ? std::optional<int64_t>(*last_n) : std::nullopt;  // NULL: no limit
    Status keys = window_keys(connection, device_id, since, until, limit, entries);
    // Two statements, two snapshots: harmless, since a calibration is never changed or deleted
    // once stored, so every key read first still names its row.
    return keys.ok() ? read_unknown_rows(connection, known, entries) : keys;
  });
  if (!status.ok()) return failure<Entries>(status);
  std::reverse(entries.begin(), entries.end());  // the query walks newest first (for last_n)
  return success(std::move(entries));
}

Result<BatchSamples> PgDatabase::batch_samples(const std::string& device_id, int64_t batch_id) {
  std::optional<BatchSamples> found;
  Status status = read([&](PgConnection& connection) {
    Result<PgResult> result = connection.run(
        PgSql::batch_samples, PgParams().int64(batch_id).text(device_id), "read samples");
    if (!result.ok()) return result.status;
    if (PQntuples(result.value->get()) == 0) return Status{};
    const PgRow row(result.value->get(), 0);
    const std::string_view bytes = row.bytes(4);
    std::optional<std::vector<Sample>> samples = decode_samples(bytes.data(), bytes.size());
    if (!samples || samples->size() != static_cast<size_t>(row.int64(3))) {
      return Status{StatusCode::corrupt,
                    "samples of batch " + std::to_string(batch_id) + " have an impossible length"};
    }
    std::optional<std::vector<Sample>> accel;
    if (!row.is_null(5)) {
      const std::string_view accel_bytes = row.bytes(5);
      accel = decode_samples(accel_bytes.data(), accel_bytes.size());
      if (!accel || accel->size() != samples->size())
        return Status{StatusCode::corrupt, "accelerometer samples of batch " +
                                               std::to_string(batch_id) +
                                               " have an impossible length"};
    }
    found = BatchSamples{row.int64(0),
                         row.text(1),
                         row.text(2),
                         std::move(*samples),
                         accel ? std::move(*accel) : std::vector<Sample>{},
                         row.optional_text(6)};
    return Status{};
  });
  if (status.ok() && !found) {
    status = not_found("no batch " + std::to_string(batch_id) + " for device " + device_id);
  }
  if (!status.ok()) return failure<BatchSamples>(status);
  return success(std::move(*found));
}

Result<DevicePage> PgDatabase::devices(int limit, const std::optional<std::string>& cursor) {
  std::string after;
  Status status = check_device_page_request(limit, cursor, after);
  if (!status.ok()) return failure<DevicePage>(status);
  DevicePage page;
  status = read([&](PgConnection& connection) {
    page = DevicePage{};
    Result<PgResult> result = connection.run(
        PgSql::list_devices, PgParams().text(after).int64(int64_t{limit} + 1), "list devices");
    if (!result.ok()) return result.status;
    for (int i = 0; i < PQntuples(result.value->get()); ++i) {
      const PgRow row(result.value->get(), i);
      DeviceSummary summary{row.text(0), row.int64(1), row.int64(2), row.int64(3), {}};
      if (!row.is_null(4)) summary.current = read_calibration_row(row, 4);
      page.items.push_back(std::move(summary));
    }
    finish_device_page(page, limit);
    return Status{};
  });
  if (!status.ok()) return failure<DevicePage>(status);
  return success(std::move(page));
}

Result<bool> PgDatabase::device_exists(const std::string& device_id) {
  bool exists = false;
  Status status = read([&](PgConnection& connection) {
    Result<PgResult> result =
        connection.run(PgSql::device_exists, PgParams().text(device_id), "device exists");
    if (result.ok()) exists = PQntuples(result.value->get()) > 0;
    return result.status;
  });
  if (!status.ok()) return failure<bool>(status);
  return success(exists);
}

Result<Suit> PgDatabase::put_suit(const Suit& suit) {
  Status status = check_suit(suit);
  if (!status.ok()) return failure<Suit>(status);
  Suit stored = suit;
  stored.updated_at_us = now_us();
  status = writer_->submit([&](PgConnection& connection) { return write_suit(connection, stored); },
                           {suit_lock(stored.suit_id)});
  if (!status.ok()) return failure<Suit>(status);
  return success(std::move(stored));
}

Result<Suit> PgDatabase::get_suit(const std::string& suit_id) {
  std::vector<Suit> found;
  Status status = read([&](PgConnection& connection) {
    Result<PgResult> result = connection.run(PgSql::get_suit, PgParams().text(suit_id), "get suit");
    if (result.ok()) found = suits_from(result.value->get());
    return result.status;
  });
  if (status.ok() && found.empty()) status = not_found("no suit " + suit_id);
  if (!status.ok()) return failure<Suit>(status);
  return success(std::move(found.front()));
}

Result<bool> PgDatabase::delete_suit(const std::string& suit_id) {
  int64_t deleted = 0;
  Status status = writer_->submit(
      [&](PgConnection& connection) {
        Result<PgResult> result =
            connection.run(PgSql::delete_suit, PgParams().text(suit_id), "delete suit");
        if (result.ok()) deleted = PgRow(result.value->get(), 0).int64(0);
        return result.status;
      },
      {suit_lock(suit_id)});
  if (status.ok() && deleted == 0) status = not_found("no suit " + suit_id);
  if (!status.ok()) return failure<bool>(status);
  return success(true);
}

Result<std::vector<Suit>> PgDatabase::suits() {
  std::vector<Suit> list;
  Status status = read([&](PgConnection& connection) {
    Result<PgResult> result = connection.run(PgSql::list_suits, {}, "list suits");
    if (result.ok()) list = suits_from(result.value->get());
    return result.status;
  });
  if (!status.ok()) return failure<std::vector<Suit>>(status);
  return success(std::move(list));
}

Status PgDatabase::ping() {
  return read(
      [](PgConnection& connection) { return connection.run(PgSql::ping, {}, "ping").status; });
}

Status PgDatabase::backup_to(const std::string&) { return invalid(std::string(kUsePgDump)); }

Status PgDatabase::check_writable() {
  bool writable = false;
  Status status = read([&](PgConnection& connection) {
    Result<PgResult> result = connection.run(PgSql::writable, {}, "check writable");
    if (result.ok()) writable = PgRow(result.value->get(), 0).boolean(0);
    return result.status;
  });
  if (status.ok() && !writable) {
    return {StatusCode::read_only, "the PostgreSQL server is read-only (a standby?)"};
  }
  return status;
}

Status PgDatabase::verify() {
  return read([](PgConnection& connection) {
    Status status =
        count_is_zero(connection, PgSql::count_orphan_batches, "batches without their calibration");
    if (!status.ok()) return status;
    return count_is_zero(connection, PgSql::count_device_mismatches,
                         "device counters that disagree with their rows");
  });
}

StorageStats PgDatabase::stats() const {
  StorageStats stats;
  writer_->add_stats(stats);
  stats.writer_reopens = write_pool_.connects();
  stats.reader_connections = static_cast<uint64_t>(pool_.size());
  return stats;
}

void PgDatabase::set_change_listener(ChangeListener listener) { changes_.set(std::move(listener)); }

}  // namespace magcal::storage::detail
