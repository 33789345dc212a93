// migrate.cpp — `magcald migrate`: copy a SQLite database into PostgreSQL, verified.
//
// Both schemas have the same tables and columns (schema.cpp, pg/pg_schema.cpp), so the copy is
// driven by one table list: for each table its columns and their kinds, the order both sides
// are read in (ids, or names in byte order — SQLite's BINARY collation is PostgreSQL's "C"), and
// the PostgreSQL insert. Sequence:
//   1. source: take the file's process lock (no server may write while we copy), open read-only,
//      check it is a current magcald file, BEGIN (one snapshot);
//   2. target: connect, check / create the schema, BEGIN; refuse existing rows (conflict) unless
//      asked to replace them (DELETE, same transaction);
//   3. copy table by table, row by row (streamed: nothing holds the whole database in memory),
//      hashing every row as read from SQLite;
//   4. read everything back from PostgreSQL in single-row mode, in the same order, hashing it the
//      same way; compare counts and hashes; continue the batch id sequence after the last id;
//      announce "everything changed" to any listening replica; COMMIT.
// A failure anywhere rolls the target back: it holds all of the copy or none of it.
#include <sqlite3.h>

#include <array>
#include <cstring>
#include <filesystem>
#include <functional>
#include <vector>

#include "common.hpp"
#include "magcal/storage.hpp"
#include "pg/pg_connection.hpp"
#include "pg/pg_schema.hpp"
#include "process_lock.hpp"
#include "schema.hpp"
#include "sqlite_connection.hpp"

namespace magcal::storage {
namespace {

using detail::PgConnection;
using detail::PgParams;
using detail::PgResult;
using detail::PgRow;
using detail::PgSql;

enum class Kind { integer, real, text, bytes, flag };  // flag: SQLite 0/1, PostgreSQL boolean

struct Column {
  const char* name;
  Kind kind;
};

struct Table {
  const char* name;
  std::vector<Column> columns;
  const char* sqlite_order;
  const char* postgres_order;
  PgSql insert;
  uint64_t MigrationReport::*count;
};

const std::array<Table, 5>& tables() {
  static const std::array<Table, 5> list = {{
      {"devices",
       {{"device_id", Kind::text},
        {"first_seen_us", Kind::integer},
        {"batch_count", Kind::integer},
        {"accepted_count", Kind::integer},
        {"last_upload_us", Kind::integer}},
       "device_id",
       "device_id COLLATE \"C\"",
       PgSql::import_device,
       &MigrationReport::devices},
      {"batches",
       {{"batch_id", Kind::integer},
        {"device_id", Kind::text},
        {"recorded_at_us", Kind::integer},
        {"created_at_us", Kind::integer},
        {"unit", Kind::text},
        {"source_format", Kind::text},
        {"temperature_c", Kind::real},
        {"meta_json", Kind::text},
        {"suit_id", Kind::text},
        {"sample_count", Kind::integer},
        {"samples", Kind::bytes},
        {"accel", Kind::bytes},
        {"accel_convention", Kind::text}},
       "batch_id",
       "batch_id",
       PgSql::import_batch,
       &MigrationReport::batches},
      {"calibrations",
       {{"batch_id", Kind::integer},
        {"device_id", Kind::text},
        {"recorded_at_us", Kind::integer},
        {"accepted", Kind::flag},
        {"model", Kind::text},
        {"rmse", Kind::real},
        {"reasons_json", Kind::text},
        {"calibration_json", Kind::text}},
       "batch_id",
       "batch_id",
       PgSql::import_calibration,
       &MigrationReport::calibrations},
      {"suits",
       {{"suit_id", Kind::text}, {"updated_at_us", Kind::integer}},
       "suit_id",
       "suit_id COLLATE \"C\"",
       PgSql::import_suit,
       &MigrationReport::suits},
      {"suit_members",
       {{"suit_id", Kind::text},
        {"position", Kind::integer},
        {"device_id", Kind::text},
        {"name", Kind::text}},
       "suit_id, position",
       "suit_id COLLATE \"C\", position",
       PgSql::import_suit_member,
       &MigrationReport::suit_members},
  }};
  return list;
}

// One field as read from either side.
struct Field {
  bool null = false;
  int64_t integer = 0;
  double real = 0.0;
  std::string bytes;  // text and bytea
};

// FNV-1a 64 over tagged, length-prefixed fields (see MigrationReport::content_hash).
class ContentHash {
 public:
  void add(const Field& field, Kind kind) {
    if (field.null) return tag(0);
    switch (kind) {
      case Kind::integer:
      case Kind::flag: tag(1), word(static_cast<uint64_t>(field.integer)); break;
      case Kind::real: {
        uint64_t bits = 0;
        std::memcpy(&bits, &field.real, sizeof bits);
        tag(2), word(bits);
        break;
      }
      case Kind::text:
      case Kind::bytes:
        tag(3), word(field.bytes.size());
        for (char c : field.bytes) byte(static_cast<uint8_t>(c));
        break;
    }
  }
  void add_name(std::string_view name) {
    for (char c : name) byte(static_cast<uint8_t>(c));
  }
  uint64_t value() const { return hash_; }

 private:
  static constexpr uint64_t kOffsetBasis = 14695981039346656037ull;
  static constexpr uint64_t kPrime = 1099511628211ull;
  void byte(uint8_t b) { hash_ = (hash_ ^ b) * kPrime; }
  void tag(uint8_t t) { byte(t); }
  void word(uint64_t w) {
    for (int i = 0; i < 8; ++i, w >>= 8) byte(static_cast<uint8_t>(w & 0xffu));
  }
  uint64_t hash_ = kOffsetBasis;
};

std::string column_list(const Table& table, bool for_postgres) {
  std::string list;
  for (const Column& column : table.columns) {
    if (!list.empty()) list += ", ";
    list += column.name;
    // Read back as int8 whatever the column's width (suit_members.position is an integer).
    if (for_postgres && column.kind == Kind::flag) list += "::integer::bigint";
    if (for_postgres && column.kind == Kind::integer) list += "::bigint";
  }
  return list;
}

Field sqlite_field(sqlite3_stmt* statement, int index, Kind kind) {
  Field field;
  field.null = sqlite3_column_type(statement, index) == SQLITE_NULL;
  if (field.null) return field;
  switch (kind) {
    case Kind::integer:
    case Kind::flag: field.integer = sqlite3_column_int64(statement, index); break;
    case Kind::real: field.real = sqlite3_column_double(statement, index); break;
    case Kind::text:
    case Kind::bytes: {
      const void* data = kind == Kind::text
                             ? static_cast<const void*>(sqlite3_column_text(statement, index))
                             : sqlite3_column_blob(statement, index);
      const int size = sqlite3_column_bytes(statement, index);
      if (data != nullptr) field.bytes.assign(static_cast<const char*>(data), size);
      break;
    }
  }
  return field;
}

Field postgres_field(const PgRow& row, int index, Kind kind) {
  Field field;
  field.null = row.is_null(index);
  if (field.null) return field;
  switch (kind) {
    case Kind::integer:
    case Kind::flag: field.integer = row.int64(index); break;
    case Kind::real: field.real = row.real(index); break;
    case Kind::text:
    case Kind::bytes: field.bytes = std::string(row.bytes(index)); break;
  }
  return field;
}

void add_param(PgParams& params, const Field& field, Kind kind) {
  if (field.null) {
    params.optional_text(std::nullopt);
    return;
  }
  switch (kind) {
    case Kind::integer:
    case Kind::flag: params.int64(field.integer); break;
    case Kind::real: params.real(field.real); break;
    case Kind::text: params.text(field.bytes); break;
    case Kind::bytes: params.bytes(field.bytes); break;
  }
}

Status open_source(const std::string& path, detail::Connection*& out,
                   std::unique_ptr<detail::Connection>& holder) {
  if (!std::filesystem::exists(path)) return {StatusCode::not_found, "no database at " + path};
  Status status = detail::check_file_is_sqlite(path);
  if (!status.ok()) return status;
  Result<std::unique_ptr<detail::Connection>> opened =
      detail::Connection::open(path, SQLITE_OPEN_READONLY, 5000);
  if (!opened.ok()) return opened.status;
  detail::Connection& connection = **opened.value;
  Result<int64_t> application = connection.query_int("PRAGMA application_id", "application_id");
  if (!application.ok()) return application.status;
  if (*application.value != static_cast<int32_t>(kApplicationId)) {
    return {StatusCode::corrupt, "not a magcald database: " + path};
  }
  Result<int64_t> version = connection.query_int("PRAGMA user_version", "user_version");
  if (!version.ok()) return version.status;
  if (*version.value != kSchemaVersion) {
    return {*version.value > kSchemaVersion ? StatusCode::too_new : StatusCode::corrupt,
            "SQLite schema version " + std::to_string(*version.value) + ", this magcald copies " +
                std::to_string(kSchemaVersion) + " (open it once with this magcald first)"};
  }
  status = connection.exec("BEGIN", "begin snapshot");
  if (!status.ok()) return status;
  holder = std::move(*opened.value);
  out = holder.get();
  return {};
}

Status prepare_target(PgConnection& target, bool replace_existing) {
  Status status = detail::check_and_migrate_pg(target);
  if (status.ok()) status = target.exec("BEGIN", "begin copy");
  if (!status.ok()) return status;
  Result<PgResult> rows = target.query(
      "SELECT (SELECT count(*) FROM devices) + (SELECT count(*) FROM suits)", {}, "count rows");
  if (!rows.ok()) return rows.status;
  if (PgRow(rows.value->get(), 0).int64(0) == 0) return {};
  if (!replace_existing) {
    return {StatusCode::conflict,
            "the PostgreSQL database already holds magcald data; refusing to mix (pass --force "
            "to delete it first)"};
  }
  return target.exec(
      "DELETE FROM suit_members; DELETE FROM suits; DELETE FROM calibrations; "
      "DELETE FROM batches; DELETE FROM devices",
      "delete existing rows");
}

Status copy_table(detail::Connection& source, PgConnection& target, const Table& table,
                  ContentHash& hash, uint64_t& count) {
  const std::string sql = "SELECT " + column_list(table, false) + " FROM " + table.name +
                          " ORDER BY " + table.sqlite_order;
  sqlite3_stmt* statement = nullptr;
  int rc = sqlite3_prepare_v2(source.handle(), sql.c_str(), -1, &statement, nullptr);
  if (rc != SQLITE_OK) return detail::status_from_sqlite(source.handle(), rc, "read source");
  hash.add_name(table.name);
  Status status;
  while (status.ok() && (rc = sqlite3_step(statement)) == SQLITE_ROW) {
    std::vector<Field> fields;
    for (size_t i = 0; i < table.columns.size(); ++i) {
      fields.push_back(sqlite_field(statement, static_cast<int>(i), table.columns[i].kind));
      hash.add(fields.back(), table.columns[i].kind);
    }
    PgParams params;
    for (size_t i = 0; i < fields.size(); ++i) add_param(params, fields[i], table.columns[i].kind);
    status = target.run(table.insert, params, std::string("copy ") + table.name).status;
    ++count;
  }
  if (status.ok() && rc != SQLITE_DONE) {
    status = detail::status_from_sqlite(source.handle(), rc, "read source");
  }
  sqlite3_finalize(statement);
  return status;
}

// Reads `table` back from PostgreSQL one row at a time (single-row mode), hashing it.
Status hash_target_table(PgConnection& target, const Table& table, ContentHash& hash,
                         uint64_t& count) {
  const std::string sql = "SELECT " + column_list(table, true) + " FROM " + table.name +
                          " ORDER BY " + table.postgres_order;
  PGconn* connection = target.handle();
  if (PQsendQueryParams(connection, sql.c_str(), 0, nullptr, nullptr, nullptr, nullptr, 1) == 0 ||
      PQsetSingleRowMode(connection) == 0) {
    return detail::status_from_pg(connection, nullptr, "read back");
  }
  hash.add_name(table.name);
  Status status;
  while (PGresult* raw = PQgetResult(connection)) {
    PgResult result(raw);
    if (PQresultStatus(raw) == PGRES_SINGLE_TUPLE) {
      const PgRow row(raw, 0);
      for (size_t i = 0; i < table.columns.size(); ++i) {
        hash.add(postgres_field(row, static_cast<int>(i), table.columns[i].kind),
                 table.columns[i].kind);
      }
      ++count;
    } else if (status.ok()) {
      status = detail::status_from_pg(connection, raw, "read back");
    }
  }
  return status;
}

Status verify_and_finish(PgConnection& target, const ContentHash& source_hash,
                         const MigrationReport& copied) {
  ContentHash target_hash;
  MigrationReport read_back;
  for (const Table& table : tables()) {
    Status status = hash_target_table(target, table, target_hash, read_back.*table.count);
    if (!status.ok()) return status;
    if (read_back.*table.count != copied.*table.count) {
      return {StatusCode::corrupt, std::string("verification failed: ") + table.name + " has " +
                                       std::to_string(read_back.*table.count) + " rows, copied " +
                                       std::to_string(copied.*table.count)};
    }
  }
  if (target_hash.value() != source_hash.value()) {
    return {StatusCode::corrupt, "verification failed: content hash differs"};
  }
  Status status = target.exec(
      "SELECT setval(pg_get_serial_sequence('batches', 'batch_id'), "
      "coalesce((SELECT max(batch_id) FROM batches), 1), "
      "(SELECT max(batch_id) FROM batches) IS NOT NULL); "
      "SELECT pg_notify('magcald.' || current_schema(), 'everything')",
      "continue the batch id sequence");
  if (!status.ok()) return status;
  return target.exec("COMMIT", "commit copy");
}

}  // namespace

Status migrate_sqlite_to_postgres(const std::string& from, const std::string& to,
                                  bool replace_existing, MigrationReport* report) {
  if (!is_postgres_uri(to)) {
    return {StatusCode::invalid, "--to must be a postgresql:// or postgres:// URI"};
  }
  if (is_postgres_uri(from)) return {StatusCode::invalid, "--from must be a SQLite file"};
  Status status = detail::PgConnection::check_conninfo(to);
  if (!status.ok()) return status;
  if (!std::filesystem::exists(from)) return {StatusCode::not_found, "no database at " + from};
  Result<detail::ProcessLock> lock = detail::ProcessLock::acquire(from);
  if (!lock.ok()) return lock.status;
  detail::Connection* source = nullptr;
  std::unique_ptr<detail::Connection> source_holder;
  status = open_source(from, source, source_holder);
  if (!status.ok()) return status;
  Result<std::unique_ptr<PgConnection>> target = PgConnection::connect(to, 0);
  if (!target.ok()) return target.status;
  status = prepare_target(**target.value, replace_existing);

  MigrationReport copied;
  ContentHash source_hash;
  for (const Table& table : tables()) {
    if (status.ok()) {
      status = copy_table(*source, **target.value, table, source_hash, copied.*table.count);
    }
  }
  if (status.ok()) status = verify_and_finish(**target.value, source_hash, copied);
  if (!status.ok()) {
    if (!(*target.value)->broken()) (*target.value)->exec("ROLLBACK", "roll the copy back");
    return status;
  }
  copied.content_hash = source_hash.value();
  if (report != nullptr) *report = copied;
  return {};
}

}  // namespace magcal::storage
