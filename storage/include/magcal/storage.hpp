// magcal/storage.hpp — persistence for batches, calibrations and suits: one interface, two
// backends.
//
// Knows nothing of HTTP and nothing of Eigen. The calibration itself is stored as an opaque JSON
// document (rendered by api/'s codec) next to the few columns storage must query or order by.
//
// Backends (chosen by Database::open from OpenOptions::path; callers never know which they have):
//   - SQLite (a file path; the default): one process owns the file (an exclusive lock next to it
//     refuses a second server). WAL + synchronous=FULL; concurrent inserts are grouped into one
//     transaction by a single writer thread (group commit), each request in its own SAVEPOINT,
//     and none is acknowledged before the commit was fsynced.
//   - PostgreSQL (a `postgresql://` or `postgres://` URI, a libpq connection string): several
//     magcald processes share one server. Concurrent writes are grouped into one transaction by
//     a single writer thread on a connection of its own (group commit, as on SQLite; a request
//     that fails is rolled back alone), committed with synchronous_commit=on before any of them
//     returns. Every committed change is announced with NOTIFY in the same transaction so that
//     the other processes can drop what they cached (set_change_listener).
//
// Times are integer microseconds since the Unix epoch (UTC). Ordering of a device's calibrations
// is by (recorded_at_us, batch_id).
//
// Errors are status values, never exceptions for expected conditions (see Status).
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace magcal::storage {

// Schema version this binary writes (SQLite: PRAGMA user_version; PostgreSQL: the schema_version
// table); a database with a larger one is refused with too_new. SQLite files are marked with
// PRAGMA application_id = kApplicationId ("MAGL"); a file with another non-zero id is refused with
// corrupt and never modified.
inline constexpr int kSchemaVersion = 3;
inline constexpr uint32_t kApplicationId = 0x4D41474Cu;

enum class StatusCode {
  ok,
  not_found,      // no such device / batch / suit / calibration
  conflict,       // e.g. unique constraint
  invalid,        // argument rejected (bad cursor, bad id, malformed connection string)
  read_only,      // database or disk not writable, or a PostgreSQL standby (→ 503, recovers)
  busy,           // database locked past busy_timeout; SQLite file in use by another process
  corrupt,        // quick_check failed / not a database / foreign application_id or tables
  too_new,        // schema version newer than this binary understands
  io_error,       // anything else from SQLite or the file system; PostgreSQL unreachable or
                  // the connection lost (→ 503, reconnects by itself)
  shutting_down,  // writer stopped
};

struct Status {
  StatusCode code = StatusCode::ok;
  std::string message;  // human; never contains sample data
  bool ok() const { return code == StatusCode::ok; }
};

template <class T>
struct Result {
  Status status;
  std::optional<T> value;  // set iff status.ok()
  bool ok() const { return status.ok(); }
};

// True when `path` names a PostgreSQL server (starts with "postgresql://" or "postgres://"),
// false for anything else (a SQLite file path).
bool is_postgres_uri(std::string_view path);

struct OpenOptions {
  // SQLite: the file, created (with its folder) if missing. PostgreSQL: a libpq URI; nothing is
  // created on the local file system.
  std::string path;
  int busy_timeout_ms = 5000;
  int reader_connections = 4;  // SQLite: pool of read-only connections
  int max_group_commit = 64;   // both backends: most requests one transaction may carry
  // PostgreSQL: connections in the read pool (the writer has its own). 0 means
  // kDefaultPoolConnections.
  int pool_connections = 0;
  // SQLite: WAL growth (4 KiB frames) between background checkpoints; the writer's own checkpoint
  // thresholds are multiples of it (see storage/src/checkpointer.hpp). 1,024 frames = 4 MiB
  // (~150 uploads of 1,000 samples): each checkpoint's burst of database writes and its fsync
  // delay the commits queued behind them on the same disk, so short bursts keep the upload tail
  // short without lowering throughput (figures in bench/README.md). Tests shrink it to exercise
  // the WAL restart without writing hundreds of MiB.
  int wal_checkpoint_frames = 1024;
};

// Read pool size when OpenOptions::pool_connections is 0 (the writer has a connection of its
// own besides). A read holds a connection for one query (~0.1 ms of server time) and an upload's
// reads are a small part of its fit, so a few connections keep a replica's reads flowing; more
// only cost the server: every backend maps for itself each shared-buffer page it touches, one
// page fault at a time, and the pages uploads append are touched again by every backend that
// reads them. Measured on the 2-core dev VM (two replicas, 32 uploading connections): 16 pooled
// connections cost PostgreSQL 2.5–3.0 CPU-ms per upload, 4 cost 2.2. A bigger database server
// that runs reads in parallel is given more with --db-pool.
inline constexpr int kDefaultPoolConnections = 4;

using Sample = std::array<double, 3>;

struct NewBatch {
  std::string device_id;
  std::vector<Sample> samples;  // stored losslessly (float64 BLOB, little-endian)
  // Accelerometer samples of the same instants (empty: none), stored like `samples`, and their
  // sign convention's wire name ("specific_force" | "gravity"): set exactly when accel is not
  // empty, and accel then has as many samples as `samples` (else invalid).
  std::vector<Sample> accel;
  std::optional<std::string> accel_convention;
  std::string unit;           // wire name, e.g. "uT"
  std::string source_format;  // "json" | "csv"
  // When the batch was recorded; absent means "now" (its created_at). Every int64 is a real time,
  // 0 included (1970-01-01T00:00:00Z): there is no sentinel value.
  std::optional<int64_t> recorded_at_us;
  std::optional<double> temperature_c;
  std::string meta_json = "{}";        // free-form client object, stored verbatim
  std::optional<std::string> suit_id;  // set when uploaded as part of a suit batch
};

struct NewCalibration {
  bool accepted = false;
  std::string model;  // "offset" | "diagonal" | "full"
  double rmse = 0.0;
  std::string reasons_json = "[]";  // JSON array of reason strings
  std::string calibration_json;     // full wire document (api codec)
};

struct BatchRef {
  int64_t batch_id = 0;
  int64_t created_at_us = 0;  // server receive time
  // insert_batch(es) only (false in an IdempotencyRecord, where it is not known): the batch's
  // calibration is accepted and, when it was stored, no accepted calibration of its device
  // sorted after it by (recorded_at_us, batch_id) — it became the device's current calibration.
  // Exact at that moment: every write of a device's rows is ordered after the ones before it
  // (SQLite: one writer; PostgreSQL: the device's write lock, held to COMMIT), and a later batch
  // of the same insert_batches call counts as stored after it. A later write may replace it.
  // This is what the upload answer's `current` reports, without a read after the insert.
  bool current = false;
};

// How long an idempotency key is kept after the upload that stored it: a client retries within
// seconds to minutes; a day also covers a capture device that was offline overnight. After it the
// key is forgotten (a later upload with it is a new upload) and swept (sweep_idempotency_keys).
inline constexpr int64_t kIdempotencyKeyLifetimeUs = int64_t{24} * 3600 * 1'000'000;

// A client's idempotency key for one upload, stored in the same transaction as its batches.
struct IdempotencyKey {
  std::string scope;        // whose key it is, e.g. "device:imu-07" (keys of scopes never clash)
  std::string key;          // the client's text
  std::string fingerprint;  // digest of the request it was sent with (same key, other request)
};

// The answer an upload got, kept to replay it (see store_idempotent_response).
struct StoredResponse {
  int status = 0;
  std::string location;
  std::string body;
};

// A stored, unexpired key.
struct IdempotencyRecord {
  std::string fingerprint;
  std::vector<BatchRef> batches;  // in upload order
  int64_t created_at_us = 0;
  std::optional<StoredResponse> response;  // absent until stored (or if the server stopped first)
};

// One calibration row as read back.
struct CalibrationRow {
  int64_t batch_id = 0;
  std::string device_id;
  int64_t recorded_at_us = 0;
  int64_t created_at_us = 0;
  std::optional<double> temperature_c;
  bool accepted = false;
  std::string model;
  double rmse = 0.0;
  std::string reasons_json;
  std::string calibration_json;
  std::string meta_json;
  std::optional<std::string> suit_id;
};

// One calibration of accepted_between()'s window: its key, and its row unless the caller knew it.
struct WindowEntry {
  int64_t batch_id = 0;
  int64_t recorded_at_us = 0;
  std::optional<CalibrationRow> row;  // absent exactly when the caller's `known` said true
};

// Says whether the caller already holds what it derives from the stored calibration of a batch.
using KnownBatch = std::function<bool(int64_t batch_id)>;

struct BatchSamples {
  int64_t batch_id = 0;
  std::string device_id;
  std::string unit;
  std::vector<Sample> samples;  // bit-exact as uploaded
  std::vector<Sample> accel;    // bit-exact as uploaded; empty when the batch had none
  std::optional<std::string> accel_convention;  // set exactly when accel is not empty
};

struct DeviceSummary {
  std::string device_id;
  int64_t batch_count = 0;
  int64_t accepted_count = 0;
  int64_t last_upload_us = 0;             // created_at of the newest batch
  std::optional<CalibrationRow> current;  // latest accepted calibration, if any
};

// Cursor pagination: `cursor` is opaque to clients (storage encodes/decodes it).
struct Page {
  std::vector<CalibrationRow> items;
  std::optional<std::string> next_cursor;
};

// One page of devices(), ordered by device_id byte by byte.
struct DevicePage {
  std::vector<DeviceSummary> items;
  std::optional<std::string> next_cursor;
};

// Which accepted calibration applies at a time `at`. Among calibrations with the same
// recorded_at the higher batch_id (the later upload) wins. nearest: the closer of before/after;
// on an exact tie of distances, before (the one that was in force).
enum class TimePolicy { before, after, nearest };

// Counters for tests, /metrics and benchmarks (monotonic since open).
struct StorageStats {
  uint64_t write_requests = 0;         // write requests the writer ran (each in its SAVEPOINT)
  uint64_t write_requests_failed = 0;  // of those, how many were answered with an error
  uint64_t transactions = 0;           // group transactions committed (one fsynced COMMIT each)
  uint64_t transactions_failed = 0;    // groups lost as a whole (BEGIN/COMMIT failed, I/O error)
  uint64_t max_group_size = 0;         // most requests one committed transaction carried
  uint64_t writer_reopens = 0;         // writer connection reopened after a failure
  uint64_t reader_connections = 0;     // size of the reader pool
  uint64_t checkpoints = 0;            // background WAL checkpoints completed
};

// A change committed to the database, by this process or (PostgreSQL) another one. Delivered to
// the change listener (Database::set_change_listener) so that caches can drop what it replaces.
struct Change {
  enum class Kind {
    device,      // a batch was stored for `id` (its current calibration may have changed)
    suit,        // suit `id` was created, replaced or deleted
    everything,  // anything may have changed: drop every cached answer (see `live`)
  };
  Kind kind = Kind::everything;
  std::string id;  // device or suit id; empty for everything
  // everything only. false: changes may go unannounced from now on (PostgreSQL: the LISTEN
  // connection was lost), so nothing read from now on may be cached until a later everything
  // with live = true (listening again; whatever was missed meanwhile is covered by this flush).
  bool live = true;
};
using ChangeListener = std::function<void(const Change&)>;

struct SuitMember {
  std::string device_id;
  std::string name;  // e.g. "left_forearm"; may be empty
};
struct Suit {
  std::string suit_id;
  std::vector<SuitMember> members;
  int64_t updated_at_us = 0;
};

class Database {
 public:
  // Opens the backend `options.path` names: a PostgreSQL URI (is_postgres_uri) or a SQLite file.
  //
  // SQLite: opens (creating the file and its folder if missing), takes the exclusive process
  // lock, migrates via PRAGMA user_version; sets WAL, synchronous=FULL, foreign_keys=ON,
  // busy_timeout on every connection; runs quick_check. Fails with corrupt (not a SQLite file,
  // foreign application_id, quick_check not ok) or too_new, leaving the file untouched.
  //
  // PostgreSQL: connects, checks and migrates the schema (under an advisory lock, so replicas
  // starting together migrate once) and starts listening for other processes' changes. If the
  // server cannot be reached the database is returned anyway and keeps reconnecting with backoff:
  // every call fails with io_error (ping() too, so /readyz says 503) until the server answers.
  //   takes:    options (see OpenOptions)
  //   returns:  the open database
  //   can fail: corrupt, too_new (file untouched / nothing written); read_only (file/folder not
  //             writable — open needs write access even when no migration is due); busy (SQLite
  //             file in use by another process, message names its pid); io_error; invalid (empty
  //             path, malformed URI)
  static Result<std::unique_ptr<Database>> open(const OpenOptions& options);
  // SQLite: stops the writer after draining it; checkpoints (TRUNCATE); closes; releases the
  // lock. PostgreSQL: stops listening, closes the pool (every call has returned by then).
  virtual ~Database() = default;
  Database(const Database&) = delete;
  Database& operator=(const Database&) = delete;

  // Stores the raw batch and its calibration in one transaction. Blocks until committed
  // (SQLite: group commit with other callers). Thread-safe.
  //   takes:    batch.recorded_at_us absent means "now" (the created_at time); the device row is
  //             created on first upload; calibration.rmse NaN is stored as NULL, read as NaN
  //   returns:  batch id, server receive time and whether it became the device's current
  //             calibration (BatchRef::current) — only after the COMMIT was durable (SQLite:
  //             fsynced; PostgreSQL: COMMIT returned with synchronous_commit=on)
  //   can fail: invalid (empty device id, non-finite temperature, meta_json / reasons_json not
  //             valid JSON, too big); read_only (file, folder or disk not writable / full;
  //             PostgreSQL standby); busy (another process holds the write lock past
  //             busy_timeout); io_error (also: PostgreSQL unreachable — whether a batch whose
  //             connection broke during COMMIT was stored is then unknown: never acknowledged);
  //             shutting_down. On failure nothing of the batch is stored.
  virtual Result<BatchRef> insert_batch(const NewBatch& batch,
                                        const NewCalibration& calibration) = 0;
  // Several batches all-or-nothing (suit upload). Same durability; returns refs in order.
  //   can fail: as insert_batch; invalid also for an empty list or mismatched sizes; the
  //             message names the failing index ("batch 3: ..."). Nothing is stored on failure.
  // With `key`: the key is stored in the same transaction as the batches — both or neither.
  //   can fail: conflict (nothing stored) when the key's scope already holds it unexpired.
  virtual Result<std::vector<BatchRef>> insert_batches(
      const std::vector<NewBatch>& batches, const std::vector<NewCalibration>& calibrations,
      const IdempotencyKey* key = nullptr) = 0;

  // The unexpired record of (scope, key), or not_found (never stored, or older than
  // kIdempotencyKeyLifetimeUs). can fail: io_error / corrupt.
  virtual Result<IdempotencyRecord> idempotency_record(const std::string& scope,
                                                       const std::string& key) = 0;
  // Keeps the answer of the upload that stored (scope, key), for replays. Same durability and
  // failures as insert_batch; not_found when the key is not stored (or expired).
  virtual Status store_idempotent_response(const std::string& scope, const std::string& key,
                                           const StoredResponse& response) = 0;
  // Deletes up to `max_rows` expired keys (oldest first) in one short transaction, so uploads
  // queued meanwhile wait for at most that. Returns how many were deleted.
  virtual Result<int64_t> sweep_idempotency_keys(int max_rows) = 0;

  // Latest accepted calibration (by recorded_at). With `at`: the accepted calibration that
  // applies at that time under `policy` (before: recorded ≤ at; after: ≥ at; nearest: either).
  // Ties in recorded_at: the higher batch_id. Refused fits are never returned.
  //   can fail: not_found (no accepted calibration on that side); io_error / corrupt
  virtual Result<CalibrationRow> current_calibration(const std::string& device_id,
                                                     std::optional<int64_t> at_us = std::nullopt,
                                                     TimePolicy policy = TimePolicy::before) = 0;
  // All calibrations (accepted or not), newest first. limit 1..1000; invalid cursor → invalid.
  // Ordered by (recorded_at_us, batch_id) descending; the cursor is the position of the last
  // item, so pages never repeat or skip rows that existed when paging began, whatever is
  // inserted meanwhile. next_cursor is absent on the last page. Unknown device: empty page.
  virtual Result<Page> history(const std::string& device_id, int limit,
                               const std::optional<std::string>& cursor) = 0;
  // Accepted calibrations in [since, until], oldest first, or the last `last_n` accepted.
  // Both may be given: the last `last_n` within the window. No limit without last_n.
  // `known` (empty: nothing is known) is asked once per calibration of the window; where it says
  // true only the key is read, from the index, and not the row (PostgreSQL reads the newest
  // calibration's row along with the keys, in the same round trip, and drops it when known: an
  // upload's window usually lacks exactly that one). A stored calibration never
  // changes — its batch id names the same row for ever, on every backend and replica — so a
  // caller may keep what it derived from one instead of reading it again.
  //   can fail: invalid (since > until, last_n < 1); io_error / corrupt
  virtual Result<std::vector<WindowEntry>> accepted_between(const std::string& device_id,
                                                            std::optional<int64_t> since_us,
                                                            std::optional<int64_t> until_us,
                                                            std::optional<int> last_n,
                                                            const KnownBatch& known) = 0;
  // not_found unless batch_id belongs to device_id.
  virtual Result<BatchSamples> batch_samples(const std::string& device_id, int64_t batch_id) = 0;
  // The devices that have uploaded, ordered by device_id byte by byte (the same order on every
  // backend), each with its latest accepted calibration: at most `limit` (1..1000) after the
  // cursor's position. The cursor names the last device of the previous page, so pages never
  // repeat or skip a device that existed when paging began, whatever is inserted meanwhile.
  // next_cursor is absent on the last page.
  //   can fail: invalid (limit out of range, a cursor storage did not make); io_error / corrupt
  virtual Result<DevicePage> devices(int limit, const std::optional<std::string>& cursor) = 0;
  // True once the device has uploaded at least one batch (accepted or not).
  virtual Result<bool> device_exists(const std::string& device_id) = 0;

  // Create or replace; the member list is replaced atomically and keeps its order. Members
  // may name devices that have not uploaded yet (they are not foreign keys). updated_at_us in
  // the argument is ignored and set to now. Same durability and read_only/busy/io_error
  // failures as insert_batch; invalid for an empty id or a duplicate device.
  virtual Result<Suit> put_suit(const Suit& suit) = 0;
  virtual Result<Suit> get_suit(const std::string& suit_id) = 0;
  // not_found when absent. Batches uploaded with the suit keep their suit_id.
  virtual Result<bool> delete_suit(const std::string& suit_id) = 0;
  virtual Result<std::vector<Suit>> suits() = 0;

  // Readiness: a trivial read (SQLite: on a reader connection; PostgreSQL: on a pooled
  // connection, with the schema checked). io_error while PostgreSQL is unreachable.
  virtual Status ping() = 0;
  // SQLite: online backup (sqlite3_backup_*) of the live database to `out_path`. One consistent
  // snapshot, taken while uploads continue; written to "<out>.partial", integrity_check'ed,
  // fsynced, then renamed over out_path (replacing it). Same contract as backup_file.
  // PostgreSQL: invalid — back up the server with pg_dump or its replication.
  virtual Status backup_to(const std::string& out_path) = 0;

  // Whether writes can currently succeed. SQLite: the database file and its folder are writable
  // (access(2) with the effective ids); the writer makes this same check before every
  // transaction. PostgreSQL: the server answers and is not a read-only standby. ok, read_only
  // (uploads are being refused right now) or io_error (PostgreSQL unreachable).
  virtual Status check_writable() = 0;
  // Full consistency check (slow: O(database)): no batch without its calibration, device
  // counters equal to the rows (SQLite also PRAGMA integrity_check and foreign_key_check;
  // PostgreSQL enforces its foreign keys itself). ok or corrupt.
  virtual Status verify() = 0;
  virtual StorageStats stats() const = 0;

  // Registers the one function told about every committed change (see Change), replacing any
  // earlier one; nullptr unregisters. It is called at once with {everything, live} stating
  // whether changes are announced right now, then after each change: SQLite from the thread
  // whose write committed, PostgreSQL from the listening thread, for this process's writes and
  // other processes' alike, within milliseconds of their COMMIT. When this returns, the previous
  // listener is not running and will not be called again.
  //   takes:    a listener that is quick and never calls back into this Database
  virtual void set_change_listener(ChangeListener listener) = 0;

 protected:
  Database() = default;
};

// Backs up a SQLite database file that another process may be writing (used by `magcald backup`).
//   returns:  ok once out_path holds a complete copy that passed PRAGMA integrity_check
//   can fail: not_found (no db_path); corrupt (not a magcald file, or the copy failed its
//             check); invalid (out_path empty or the database itself; db_path a PostgreSQL URI:
//             the message says to use pg_dump); read_only / io_error (destination not
//             writable); busy. out_path is never left half-written.
Status backup_file(const std::string& db_path, const std::string& out_path);

// What `magcald migrate` copied (and verified) from a SQLite file to PostgreSQL.
struct MigrationReport {
  uint64_t devices = 0;
  uint64_t batches = 0;
  uint64_t calibrations = 0;
  uint64_t suits = 0;
  uint64_t suit_members = 0;
  // FNV-1a 64 over every copied row in a canonical byte form (each field tagged and length-
  // prefixed: ids, times and counters as int64, doubles as their bit patterns, texts and the
  // samples as their bytes, NULLs marked), computed over the rows read from the SQLite file and
  // again over the rows read back from PostgreSQL; the copy is committed only if both agree.
  uint64_t content_hash = 0;
};

// Copies a SQLite database (`from`, a file path) into an empty PostgreSQL database (`to`, a
// URI): devices, batches with their ids, times and bit-exact samples, calibrations with their
// byte-exact documents, suits and members. Holds the SQLite file's process lock (no server may be
// running on it), reads one snapshot, writes everything in one PostgreSQL transaction, then
// verifies row counts and the content hash inside that transaction before COMMIT: the target
// gets all of it or none. The batch id sequence continues after the highest copied id.
//   takes:    replace_existing — false: a target that already has magcald rows is refused;
//             true: its magcald rows are deleted first (in the same transaction)
//   returns:  ok and *report filled
//   can fail: invalid (`to` not a PostgreSQL URI, `from` one); not_found (no file at `from`);
//             conflict (target not empty and !replace_existing); busy (a server holds the file);
//             corrupt / too_new (either side not a magcald database this binary understands, or
//             the verification failed); io_error (PostgreSQL unreachable)
Status migrate_sqlite_to_postgres(const std::string& from, const std::string& to,
                                  bool replace_existing, MigrationReport* report);

std::string_view to_string(StatusCode code);

}  // namespace magcal::storage
