// pg_statements.cpp — the text of every statement the PostgreSQL backend prepares (PgSql).
//
// Table names are unqualified: they resolve in the connection's current schema (pg_schema.hpp).
// Every parameter carries an explicit cast, so its type never depends on PostgreSQL's inference.
// Each write is a single statement where possible — one round trip, one implicit transaction,
// committed (synchronous_commit=on) before the call returns — and announces itself with
// pg_notify in that same statement: the NOTIFY is delivered if and only if the change commits.
// Text orderings use COLLATE "C" (byte order), the order SQLite gives, whatever the database's
// collation.
#include <array>

#include "pg/pg_connection.hpp"

namespace magcal::storage::detail {
namespace {

// Row queries first pick the batch ids from calibrations alone — through its (partial) index, in
// the order and with the limit asked for — and only then join each picked id to calibrations and
// batches by primary key. Written as one join instead, the planner may hash-join with a scan of
// all of batches whenever its statistics call the table small (a fresh or freshly grown
// database: measured, a cached generic plan did so with a few hundred rows and kept doing it as
// the table grew), making every read O(batches).
//
// The columns of one CalibrationRow, in the order read_calibration_row (pg_database.cpp) expects,
// for the ids that `pick` (a SELECT of batch_id) chose.
#define MAGCAL_PG_ROWS(pick)                                                                 \
  "c.batch_id, b.device_id, b.recorded_at_us, b.created_at_us, b.temperature_c, "            \
  "c.accepted, c.model, c.rmse, c.reasons_json, c.calibration_json, b.meta_json, b.suit_id " \
  "FROM (" pick                                                                              \
  ") AS pick JOIN calibrations AS c ON c.batch_id = pick.batch_id "                          \
  "JOIN batches AS b ON b.batch_id = pick.batch_id "
#define MAGCAL_PG_NEWEST_FIRST "ORDER BY c.recorded_at_us DESC, c.batch_id DESC"
#define MAGCAL_PG_PICK_BEFORE                                                      \
  "SELECT batch_id FROM calibrations WHERE device_id = $1::text AND accepted AND " \
  "recorded_at_us <= $2::bigint ORDER BY recorded_at_us DESC, batch_id DESC LIMIT 1"
// The earliest recording time >= at; among ties the latest upload.
#define MAGCAL_PG_PICK_AFTER                                                       \
  "SELECT batch_id FROM calibrations WHERE device_id = $1::text AND accepted AND " \
  "recorded_at_us = (SELECT min(recorded_at_us) FROM calibrations "                \
  " WHERE device_id = $1::text AND accepted AND recorded_at_us >= $2::bigint) "    \
  "ORDER BY batch_id DESC LIMIT 1"
#define MAGCAL_PG_CHANNEL "'magcald.' || current_schema()"

constexpr std::array<const char*, kPgSqlCount> kTexts = {
    /* insert_batch: $1 device, $2 created_at, $3 accepted (0/1), $4 recorded_at, $5 unit,
       $6 source_format, $7 temperature, $8 meta, $9 suit, $10 sample_count, $11 samples,
       $12 model, $13 rmse, $14 reasons, $15 calibration document, $16 accel (NULL: none),
       $17 accel_convention. Returns the batch id and whether it became the device's current
       calibration (BatchRef::current): accepted, and no accepted calibration of the device
       after it. The statement's snapshot does not hold its own new row, and is taken after
       the group's lock statement, so it holds every committed row of the device: every write
       of a device's rows takes that device's lock first (pg_writer.hpp, "Lock order"). */
    "WITH device AS ("
    " INSERT INTO devices AS d (device_id, first_seen_us, batch_count, accepted_count, "
    "  last_upload_us) VALUES ($1::text, $2::bigint, 1, $3::bigint, $2::bigint) "
    " ON CONFLICT (device_id) DO UPDATE SET batch_count = d.batch_count + 1, "
    "  accepted_count = d.accepted_count + excluded.accepted_count, "
    "  last_upload_us = greatest(d.last_upload_us, excluded.last_upload_us)), "
    "batch AS ("
    " INSERT INTO batches (device_id, recorded_at_us, created_at_us, unit, source_format, "
    "  temperature_c, meta_json, suit_id, sample_count, samples, accel, accel_convention) "
    " VALUES ($1::text, $4::bigint, $2::bigint, $5::text, $6::text, $7::float8, $8::text, "
    "  $9::text, $10::bigint, $11::bytea, $16::bytea, $17::text) RETURNING batch_id), "
    "calibration AS ("
    " INSERT INTO calibrations (batch_id, device_id, recorded_at_us, accepted, model, rmse, "
    "  reasons_json, calibration_json) "
    " SELECT batch_id, $1::text, $4::bigint, $3::bigint = 1, $12::text, $13::float8, "
    "  $14::text, $15::text FROM batch RETURNING batch_id) "
    "SELECT calibration.batch_id, $3::bigint = 1 AND NOT EXISTS ("
    " SELECT 1 FROM calibrations AS later WHERE later.device_id = $1::text AND later.accepted "
    " AND (later.recorded_at_us, later.batch_id) > ($4::bigint, calibration.batch_id)) "
    "FROM calibration, "
    " (SELECT pg_notify(" MAGCAL_PG_CHANNEL ", 'device:' || $1::text)) AS announced",
    /* current_before: $1 device, $2 at (INT64_MAX for "latest") */
    "SELECT " MAGCAL_PG_ROWS(MAGCAL_PG_PICK_BEFORE),
    /* current_after */
    "SELECT " MAGCAL_PG_ROWS(MAGCAL_PG_PICK_AFTER),
    /* current_nearest: both sides in one statement (one snapshot); column 0 says which */
    "SELECT 0::bigint AS side, " MAGCAL_PG_ROWS(MAGCAL_PG_PICK_BEFORE)
    "UNION ALL SELECT 1::bigint AS side, " MAGCAL_PG_ROWS(MAGCAL_PG_PICK_AFTER),
    /* history_page: $2,$3 = cursor position (exclusive), $4 = limit */
    "SELECT " MAGCAL_PG_ROWS(
        "SELECT batch_id FROM calibrations WHERE device_id = $1::text AND "
        "(recorded_at_us, batch_id) < ($2::bigint, $3::bigint) "
        "ORDER BY recorded_at_us DESC, batch_id DESC LIMIT $4::bigint") MAGCAL_PG_NEWEST_FIRST,
    /* accepted_keys: accepted_between's window, newest first (reversed by the caller), $4 =
       limit or NULL (all); calibrations_accepted holds both key columns (index-only scan). The
       newest key comes with its row (columns 2..13; NULL on the other keys), looked up by
       primary key: an upload's window lacks exactly that one row in the common case (the
       calibration of the upload before it), which then needs no second round trip. */
    "SELECT k.batch_id, k.recorded_at_us, r.* FROM ("
    " SELECT batch_id, recorded_at_us, "
    "  row_number() OVER (ORDER BY recorded_at_us DESC, batch_id DESC) AS position "
    " FROM calibrations WHERE device_id = $1::text AND accepted "
    " AND recorded_at_us BETWEEN $2::bigint AND $3::bigint "
    " ORDER BY recorded_at_us DESC, batch_id DESC LIMIT $4::bigint) AS k "
    "LEFT JOIN LATERAL (SELECT " MAGCAL_PG_ROWS(
        "SELECT k.batch_id AS batch_id WHERE k.position = 1") "LIMIT 1) AS r ON true "
    "ORDER BY k.recorded_at_us DESC, k.batch_id DESC",
    /* calibrations_by_id: the rows of an array of batch ids ('{1,2}'), in no particular order.
       Each id is looked up by itself (LATERAL; its LIMIT keeps the planner from flattening it
       into one join): joined directly to the unnest, the planner hash-joins the ids with a scan
       of all of batches (EXPLAIN of the generic plan: 0.46 ms at 1,344 batches and growing with
       the table, against 0.06 ms by primary key), and every upload reads one such row. */
    "SELECT r.* FROM unnest($1::bigint[]) AS ids(id) CROSS JOIN LATERAL (SELECT " MAGCAL_PG_ROWS(
        "SELECT ids.id AS batch_id") "LIMIT 1) AS r",
    /* batch_samples */
    "SELECT batch_id, device_id, unit, sample_count, samples, accel, accel_convention "
    "FROM batches WHERE batch_id = $1::bigint AND device_id = $2::text",
    /* device_exists */ "SELECT device_id FROM devices WHERE device_id = $1::text",
    /* list_devices: a page of devices after $1 in byte order, each with its current calibration
       (columns 4..15, NULL if none); devices_by_id_bytes serves the order */
    "SELECT d.device_id, d.batch_count, d.accepted_count, d.last_upload_us, cur.* "
    "FROM (SELECT * FROM devices WHERE device_id COLLATE \"C\" > $1::text "
    "ORDER BY device_id COLLATE \"C\" LIMIT $2::bigint) AS d "
    "LEFT JOIN LATERAL (SELECT " MAGCAL_PG_ROWS(
        "SELECT batch_id FROM calibrations WHERE device_id = d.device_id AND accepted "
        "ORDER BY recorded_at_us DESC, batch_id DESC LIMIT 1") ") AS cur ON true "
    "ORDER BY d.device_id COLLATE \"C\"",
    /* upsert_suit */
    "INSERT INTO suits (suit_id, updated_at_us) VALUES ($1::text, $2::bigint) "
    "ON CONFLICT (suit_id) DO UPDATE SET updated_at_us = excluded.updated_at_us",
    /* delete_suit_members */ "DELETE FROM suit_members WHERE suit_id = $1::text",
    /* insert_suit_member */
    "INSERT INTO suit_members (suit_id, position, device_id, name) "
    "VALUES ($1::text, $2::integer, $3::text, $4::text)",
    /* announce_suit (inside put_suit's transaction) */
    "SELECT 1::bigint FROM (SELECT pg_notify(" MAGCAL_PG_CHANNEL
    ", 'suit:' || $1::text)) AS announced",
    /* get_suit: the suit and its members in order (member columns NULL for an empty suit) */
    "SELECT s.suit_id, s.updated_at_us, m.device_id, m.name FROM suits AS s "
    "LEFT JOIN suit_members AS m ON m.suit_id = s.suit_id WHERE s.suit_id = $1::text "
    "ORDER BY m.position",
    /* list_suits */
    "SELECT s.suit_id, s.updated_at_us, m.device_id, m.name FROM suits AS s "
    "LEFT JOIN suit_members AS m ON m.suit_id = s.suit_id "
    "ORDER BY s.suit_id COLLATE \"C\", m.position",
    /* delete_suit: how many suits were deleted (0 or 1); members go by ON DELETE CASCADE */
    "WITH gone AS (DELETE FROM suits WHERE suit_id = $1::text RETURNING suit_id) "
    "SELECT count(*) FROM gone, "
    " (SELECT pg_notify(" MAGCAL_PG_CHANNEL ", 'suit:' || $1::text)) AS announced",
    /* count_orphan_batches: batches without their calibration (must be 0) */
    "SELECT count(*) FROM batches AS b WHERE NOT EXISTS "
    "(SELECT 1 FROM calibrations AS c WHERE c.batch_id = b.batch_id)",
    /* count_device_mismatches: device counters that disagree with the rows (must be 0) */
    "SELECT count(*) FROM devices AS d WHERE "
    "d.batch_count <> (SELECT count(*) FROM batches WHERE device_id = d.device_id) OR "
    "d.accepted_count <> (SELECT count(*) FROM calibrations "
    "                     WHERE device_id = d.device_id AND accepted)",
    /* ping */ "SELECT version FROM schema_version",
    /* writable: false on a standby or a read-only session */
    "SELECT NOT pg_is_in_recovery() AND current_setting('transaction_read_only') = 'off'",
    /* upsert_idempotency_key: $1 scope, $2 key, $3 fingerprint, $4 batch ids, $5 created_at,
       $6 expired before. One row back when stored; none when the scope holds the key unexpired
       (a concurrent insert of the same key waits for the other's COMMIT, then sees its row). */
    "INSERT INTO idempotency_keys AS k (scope, key, fingerprint, batch_ids, created_at_us) "
    "VALUES ($1::text, $2::text, $3::text, $4::text, $5::bigint) ON CONFLICT (scope, key) DO "
    "UPDATE SET fingerprint = excluded.fingerprint, batch_ids = excluded.batch_ids, "
    "created_at_us = excluded.created_at_us, response_status = NULL, response_location = NULL, "
    "response_body = NULL WHERE k.created_at_us < $6::bigint RETURNING 1",
    /* get_idempotency_key: $3 expired before */
    "SELECT fingerprint, batch_ids, created_at_us, response_status::bigint, response_location, "
    "response_body FROM idempotency_keys WHERE scope = $1::text AND key = $2::text AND "
    "created_at_us >= $3::bigint",
    /* store_idempotent_response */
    "UPDATE idempotency_keys SET response_status = $3::integer, response_location = $4::text, "
    "response_body = $5::text WHERE scope = $1::text AND key = $2::text AND "
    "created_at_us >= $6::bigint RETURNING 1",
    /* sweep_idempotency_keys: $1 expired before, $2 most rows */
    "WITH old AS (SELECT scope, key FROM idempotency_keys WHERE created_at_us < $1::bigint "
    "ORDER BY created_at_us LIMIT $2::bigint) DELETE FROM idempotency_keys AS k USING old "
    "WHERE k.scope = old.scope AND k.key = old.key RETURNING 1",
    /* lock_writes: $1 the group's lock hashes, sorted (pg_writer.hpp, "Lock order"); the class id
       1835100003 is "magc" in ASCII. unnest yields the array in order, so the locks are taken in
       ascending order. */
    "SELECT pg_advisory_xact_lock(1835100003, k) FROM unnest($1::int4[]) AS k",
    /* import_device */
    "INSERT INTO devices (device_id, first_seen_us, batch_count, accepted_count, last_upload_us) "
    "VALUES ($1::text, $2::bigint, $3::bigint, $4::bigint, $5::bigint)",
    /* import_batch */
    "INSERT INTO batches (batch_id, device_id, recorded_at_us, created_at_us, unit, "
    "source_format, temperature_c, meta_json, suit_id, sample_count, samples, accel, "
    "accel_convention) VALUES "
    "($1::bigint, $2::text, $3::bigint, $4::bigint, $5::text, $6::text, $7::float8, $8::text, "
    "$9::text, $10::bigint, $11::bytea, $12::bytea, $13::text)",
    /* import_calibration */
    "INSERT INTO calibrations (batch_id, device_id, recorded_at_us, accepted, model, rmse, "
    "reasons_json, calibration_json) VALUES ($1::bigint, $2::text, $3::bigint, $4::bigint = 1, "
    "$5::text, $6::float8, $7::text, $8::text)",
    /* import_suit */
    "INSERT INTO suits (suit_id, updated_at_us) VALUES ($1::text, $2::bigint)",
    /* import_suit_member */
    "INSERT INTO suit_members (suit_id, position, device_id, name) "
    "VALUES ($1::text, $2::integer, $3::text, $4::text)",
};
#undef MAGCAL_PG_CHANNEL
#undef MAGCAL_PG_PICK_AFTER
#undef MAGCAL_PG_PICK_BEFORE
#undef MAGCAL_PG_NEWEST_FIRST
#undef MAGCAL_PG_ROWS

}  // namespace

const char* pg_sql_text(PgSql id) { return kTexts[static_cast<size_t>(id)]; }

}  // namespace magcal::storage::detail
