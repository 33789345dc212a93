// schema.cpp — the magcald schema and its migrations.
//
// Layout (version 1). All tables STRICT; foreign keys are enforced on every connection.
//
//   devices       one row per device that has uploaded; created on demand by the first upload.
//                 Carries running counters (batch_count, accepted_count, last_upload_us) so
//                 GET /v1/devices does not count every batch; verify() checks them against rows.
//   batches       the raw upload. samples = sample_count × 3 float64, little-endian, x y z per
//                 sample (CHECK on the length). suit_id records the suit upload the batch came
//                 with; it is deliberately not a foreign key (deleting a suit keeps its history).
//   calibrations  exactly one per batch (batch_id is both its key and a foreign key). device_id and
//                 recorded_at_us are copied from the batch so the "current accepted calibration"
//                 index can be a partial index; a composite foreign key pins the copies to the
//                 batch's values.
//   suits, suit_members
//                 a suit's member list (position keeps the client's order). Members name device
//                 ids that need not have uploaded yet, so they are not foreign keys to devices.
//
// Version 2 adds
//   idempotency_keys  one row per (scope, key) an upload was sent with: the request's fingerprint,
//                 the batch ids it stored (a JSON array, upload order; they share the key's
//                 created_at), and — once the answer was sent — that answer for replays. Written
//                 in the transaction of its batches. Expired rows (older than
//                 kIdempotencyKeyLifetimeUs) are ignored, replaced by a new upload with the key,
//                 and swept oldest first through the created_at index.
//
// Version 3 adds to batches
//   accel, accel_convention  the accelerometer samples of the batch (same encoding and length as
//                 samples: CHECK) and their sign convention; both NULL for a magnetometer-only
//                 batch, both set otherwise (CHECK). Batches stored before keep NULL in both.
//
// "No batch without its calibration" is structural: batches.batch_id is also a DEFERRED foreign
// key to calibrations.batch_id, so a transaction that inserts a batch but not its calibration
// cannot commit (and PRAGMA foreign_key_check finds any that slipped in by other means).
#include "schema.hpp"

#include <array>
#include <cstring>
#include <fstream>

namespace magcal::storage::detail {
namespace {

// The first 16 bytes of every SQLite 3 database file (fileformat2.html §1.3).
constexpr char kSqliteHeader[] = "SQLite format 3";  // + its terminating NUL = 16 bytes
constexpr size_t kSqliteHeaderSize = 16;

constexpr const char* kSchemaV1 = R"sql(
CREATE TABLE devices (
  device_id      TEXT PRIMARY KEY NOT NULL,
  first_seen_us  INTEGER NOT NULL,
  batch_count    INTEGER NOT NULL CHECK (batch_count >= 0),
  accepted_count INTEGER NOT NULL CHECK (accepted_count >= 0),
  last_upload_us INTEGER NOT NULL
) STRICT, WITHOUT ROWID;

CREATE TABLE batches (
  batch_id       INTEGER PRIMARY KEY,
  device_id      TEXT NOT NULL REFERENCES devices (device_id),
  recorded_at_us INTEGER NOT NULL,
  created_at_us  INTEGER NOT NULL,
  unit           TEXT NOT NULL,
  source_format  TEXT NOT NULL,
  temperature_c  REAL,
  meta_json      TEXT NOT NULL CHECK (json_valid(meta_json)),
  suit_id        TEXT,
  sample_count   INTEGER NOT NULL CHECK (sample_count >= 0),
  samples        BLOB NOT NULL CHECK (length(samples) = sample_count * 24),
  UNIQUE (device_id, recorded_at_us, batch_id),
  FOREIGN KEY (batch_id) REFERENCES calibrations (batch_id) DEFERRABLE INITIALLY DEFERRED
) STRICT;

CREATE TABLE calibrations (
  batch_id         INTEGER PRIMARY KEY,
  device_id        TEXT NOT NULL,
  recorded_at_us   INTEGER NOT NULL,
  accepted         INTEGER NOT NULL CHECK (accepted IN (0, 1)),
  model            TEXT NOT NULL,
  rmse             REAL,
  reasons_json     TEXT NOT NULL CHECK (json_valid(reasons_json)),
  calibration_json TEXT NOT NULL,
  FOREIGN KEY (device_id, recorded_at_us, batch_id)
    REFERENCES batches (device_id, recorded_at_us, batch_id)
) STRICT;

-- Current / at-time lookups and accepted_between: accepted only, ordered by (time, id).
CREATE INDEX calibrations_accepted ON calibrations (device_id, recorded_at_us, batch_id)
  WHERE accepted = 1;
-- History pages: every calibration of a device, ordered by (time, id).
CREATE INDEX calibrations_history ON calibrations (device_id, recorded_at_us, batch_id);

CREATE TABLE suits (
  suit_id       TEXT PRIMARY KEY NOT NULL,
  updated_at_us INTEGER NOT NULL
) STRICT, WITHOUT ROWID;

CREATE TABLE suit_members (
  suit_id   TEXT NOT NULL REFERENCES suits (suit_id) ON DELETE CASCADE,
  position  INTEGER NOT NULL,
  device_id TEXT NOT NULL,
  name      TEXT NOT NULL,
  PRIMARY KEY (suit_id, position),
  UNIQUE (suit_id, device_id)
) STRICT, WITHOUT ROWID;
)sql";

constexpr const char* kSchemaV2 = R"sql(
CREATE TABLE idempotency_keys (
  scope             TEXT NOT NULL,
  key               TEXT NOT NULL,
  fingerprint       TEXT NOT NULL,
  batch_ids         TEXT NOT NULL CHECK (json_valid(batch_ids)),
  created_at_us     INTEGER NOT NULL,
  response_status   INTEGER,
  response_location TEXT,
  response_body     TEXT,
  PRIMARY KEY (scope, key)
) STRICT, WITHOUT ROWID;
CREATE INDEX idempotency_keys_expiry ON idempotency_keys (created_at_us);
)sql";

constexpr const char* kSchemaV3 = R"sql(
ALTER TABLE batches ADD COLUMN accel BLOB
  CHECK (accel IS NULL OR length(accel) = sample_count * 24);
ALTER TABLE batches ADD COLUMN accel_convention TEXT
  CHECK ((accel IS NULL) = (accel_convention IS NULL) AND
         (accel_convention IS NULL OR accel_convention IN ('specific_force', 'gravity')));
)sql";

// migrations[v] takes a database from user_version v to v + 1.
constexpr std::array<const char*, kSchemaVersion> kMigrations = {kSchemaV1, kSchemaV2, kSchemaV3};

Status corrupt(std::string message) { return {StatusCode::corrupt, std::move(message)}; }

Status check_application_id(Connection& connection) {
  Result<int64_t> application_id = connection.query_int("PRAGMA application_id", "application_id");
  if (!application_id.ok()) return application_id.status;
  const auto ours = static_cast<int64_t>(static_cast<int32_t>(kApplicationId));
  if (*application_id.value == ours) return {};
  if (*application_id.value != 0) {
    return corrupt("not a magcald database: application_id is " +
                   std::to_string(*application_id.value) + ", expected " + std::to_string(ours) +
                   "; refusing to touch it");
  }
  // application_id 0: acceptable only for a database with nothing in it yet.
  Result<int64_t> objects = connection.query_int("SELECT count(*) FROM sqlite_schema", "schema");
  if (!objects.ok()) return objects.status;
  if (*objects.value != 0) {
    return corrupt("not a magcald database: it has " + std::to_string(*objects.value) +
                   " schema objects but no magcald application_id; refusing to touch it");
  }
  return {};
}

Status check_version(Connection& connection, int64_t& version) {
  Result<int64_t> user_version = connection.query_int("PRAGMA user_version", "user_version");
  if (!user_version.ok()) return user_version.status;
  version = *user_version.value;
  if (version > kSchemaVersion) {
    return {StatusCode::too_new, "database schema version " + std::to_string(version) +
                                     " is newer than this magcald understands (" +
                                     std::to_string(kSchemaVersion) + "); upgrade magcald"};
  }
  if (version < 0) return corrupt("negative user_version " + std::to_string(version));
  return {};
}

Status quick_check(Connection& connection) {
  Result<std::string> verdict = connection.query_text("PRAGMA quick_check", "quick_check");
  if (!verdict.ok()) return verdict.status;
  if (*verdict.value != "ok") return corrupt("quick_check failed: " + *verdict.value);
  return {};
}

Status migrate(Connection& connection) {
  Status status = connection.exec("BEGIN IMMEDIATE", "begin migration");
  if (!status.ok()) return status;
  int64_t version = 0;
  status = check_version(connection, version);  // again, inside the lock: another process may
  for (int64_t v = version; status.ok() && v < kSchemaVersion; ++v) {  // have migrated meanwhile
    status = connection.exec(kMigrations[static_cast<size_t>(v)], "migrate schema");
  }
  if (status.ok() && version < kSchemaVersion) {
    const std::string stamp =
        "PRAGMA application_id = " + std::to_string(static_cast<int32_t>(kApplicationId)) +
        "; PRAGMA user_version = " + std::to_string(kSchemaVersion);
    status = connection.exec(stamp.c_str(), "stamp schema version");
  }
  if (!status.ok()) {
    connection.exec("ROLLBACK", "rollback migration");
    return status;
  }
  return connection.exec("COMMIT", "commit migration");
}

}  // namespace

Status check_file_is_sqlite(const std::string& path) {
  std::ifstream file(path, std::ios::binary);
  if (!file) return {};  // absent (or unreadable: SQLite's open reports that precisely)
  std::array<char, kSqliteHeaderSize> header{};
  file.read(header.data(), header.size());
  const auto got = static_cast<size_t>(file.gcount());
  if (got == 0) return {};  // an empty file is an empty database
  if (got < kSqliteHeaderSize ||
      std::memcmp(header.data(), kSqliteHeader, kSqliteHeaderSize) != 0) {
    return corrupt("not a SQLite database: " + path + " (file left untouched)");
  }
  return {};
}

Status configure_connection(Connection& connection) {
  Result<std::string> mode = connection.query_text("PRAGMA journal_mode = WAL", "journal_mode");
  if (!mode.ok()) return mode.status;
  if (*mode.value != "wal") {
    return {StatusCode::io_error, "could not switch to WAL (journal_mode is " + *mode.value + ")"};
  }
  return connection.exec("PRAGMA synchronous = FULL", "synchronous");
}

Status check_and_migrate(Connection& connection) {
  Status status = check_application_id(connection);
  int64_t version = 0;
  if (status.ok()) status = check_version(connection, version);
  if (status.ok()) status = quick_check(connection);
  if (status.ok()) status = configure_connection(connection);
  if (status.ok() && version < kSchemaVersion) status = migrate(connection);
  return status;
}

}  // namespace magcal::storage::detail
