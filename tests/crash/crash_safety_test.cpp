// Crash safety of magcald, against the real binary and a real database: a SQLite file, and a
// fresh schema on the test run's real PostgreSQL server (magcal/pg_cluster.hpp).
//
// The SIGKILL rounds are one test body each, run on both backends (TEST_P, suffix /Sqlite and
// /Postgres). On PostgreSQL the kill hits a client of the database: the server itself survives,
// so what is checked is that magcald answers 201 only after the COMMIT it waited for (with
// synchronous_commit=on) and that a killed process leaves no half-written group behind.
//
// SigkillDuringUploads — the process-level version of SQLite's own crash testing: interrupt writes
// at random, then check each transaction is all or nothing. Each round:
//   1. kUploaders threads upload simulated batches (a fresh seed each, so every upload's samples
//      are distinct full-precision doubles; every kAccelEvery-th one with accelerometer samples)
//      to their own devices as fast as the server takes them, each with a distinct recorded_at
//      that is not in upload order (so "current" is decided by recorded_at, not by arrival);
//   2. after a random delay (kMinKillDelay–kMaxKillDelay) the server gets SIGKILL — no shutdown
//      path runs, the SQLite WAL or the PostgreSQL transaction is left as it was mid-commit;
//   3. the uploaders stop at the first failed request; the server is restarted on the same
//      database and waited for until /readyz says 200;
//   4. checks, on a separate connection while the restarted server runs: no batch without its
//      calibration row and no calibration without its batch, device counters equal to the rows
//      (and on SQLite PRAGMA integrity_check "ok", foreign_key_check empty); every upload that
//      got a 201 — in this round and all earlier ones — is there: samples (and accelerometer
//      samples where sent) bit-exact over GET …/samples.
//   After the last round: every acknowledged upload's history entry has the batch id, accepted
//   flag and rmse the 201 said; every stored batch, acknowledged or not, is one that was sent,
//   complete and bit-exact (no half-batch); the current calibration of each device is the
//   accepted stored batch with the latest recorded_at (then the highest batch id), and so never
//   older than the latest acknowledged accepted one.
// Rounds: kDefaultRounds (20 on SQLite, the crash contract's minimum; 10 on PostgreSQL, the
// minimum for the replicas).
//
// SigkilledKeyedUploadsAreStoredOnceWhenRetried — the same kill, with Idempotency-Key uploads
// retried after the restart (see the test). Rounds: kKeyedRounds (5 on SQLite, 10 on PostgreSQL).
// MAGCAL_CRASH_ROUNDS, when set, is the round count of both tests on both backends.
//
// ReadOnlyDatabaseGives503AndRecovers (SQLite only: it makes the file immutable) — the database
// file, its WAL and its folder are made immutable (chattr +i: as root this makes even writes
// through already-open descriptors fail with EPERM, which a read-only remount of a busy mount
// cannot do). Uploads must get 503 problem+json, the process must stay up, reads must keep
// working; after chattr -i uploads succeed again and everything acknowledged is still there.
// Skips with a message where chattr is unavailable or the file system refuses it (not root,
// tmpfs, overlay without support).
#include <gtest/gtest.h>
#include <sqlite3.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdlib>
#include <ctime>
#include <map>
#include <mutex>
#include <optional>
#include <random>
#include <string>
#include <thread>
#include <tuple>
#include <vector>

#include "integration_support.hpp"
#include "magcal/pg_cluster.hpp"
#include "magcal/sim_imu.hpp"

namespace magcal::itest {
namespace {

enum class Backend { sqlite, postgres };

struct BackendRounds {
  int sqlite = 0, postgres = 0;
  int on(Backend backend) const { return backend == Backend::sqlite ? sqlite : postgres; }
};
// SigkillDuringUploads: the crash contract asks for at least 20 kill rounds of the embedded
// default; the replicas' contract for at least 10 on PostgreSQL.
constexpr BackendRounds kDefaultRounds{20, 10};
// SigkilledKeyedUploadsAreStoredOnceWhenRetried: each round kills during a few dozen keyed
// uploads; at least 10 on PostgreSQL as above.
constexpr BackendRounds kKeyedRounds{5, 10};
constexpr int kUploaders = 4;  // > 1 so group commit carries several requests per transaction
// Kill window: long enough for several commits (a 200-sample upload takes a few ms), short enough
// that the rounds stay within ~1 s each. Uniform in between, so kills land in fits, in database
// writes, in fsyncs / COMMITs and between requests.
constexpr std::chrono::milliseconds kMinKillDelay{30};
constexpr std::chrono::milliseconds kMaxKillDelay{400};
// The restarted server must be ready (its database open or connected) within this; a PostgreSQL
// pool connects in milliseconds, so this only covers a loaded 2-core machine or a sanitizer.
constexpr std::chrono::seconds kReadyTimeout{20};
// Samples per upload: varying sizes move the commit's page boundaries around.
constexpr std::size_t kMinSamples = 120, kMaxSamples = 600;
// Every 7th upload is a refused recording (level only): refused fits are stored too (history
// shows them) and must never become current.
constexpr int kRefusedEvery = 7;
// Every 3rd upload (of the accepted kind) carries accelerometer samples: they are stored in their
// own column, which must be as all-or-nothing and bit-exact as the magnetometer's.
constexpr int kAccelEvery = 3;
// recorded_at of upload `seed`: kRecordedBase + (seed · kRecordedStride mod kRecordedSpan) s.
// kRecordedSpan is prime and larger than any seed a run uses, so the map is one-to-one (a batch
// is found again by its device and recorded_at) and scrambles the order (a later upload is often
// recorded earlier). 2026-01-01T00:00:00Z plus at most 11.6 days: always in the past.
constexpr std::time_t kRecordedBase = 1767225600;
constexpr uint64_t kRecordedSpan = 1'000'003, kRecordedStride = 7919;

void PrintTo(Backend backend, std::ostream* out) {
  *out << (backend == Backend::sqlite ? "sqlite" : "postgres");
}
std::string backend_name(const ::testing::TestParamInfo<Backend>& info) {
  return info.param == Backend::sqlite ? "Sqlite" : "Postgres";
}

int rounds(Backend backend, BackendRounds defaults) {
  const char* v = std::getenv("MAGCAL_CRASH_ROUNDS");
  const int n = v ? std::atoi(v) : 0;
  return n > 0 ? n : defaults.on(backend);
}

std::string recorded_at(uint64_t seed) {
  const std::time_t t =
      kRecordedBase + static_cast<std::time_t>(seed * kRecordedStride % kRecordedSpan);
  std::tm utc{};
  gmtime_r(&t, &utc);
  char text[32];
  std::strftime(text, sizeof text, "%Y-%m-%dT%H:%M:%SZ", &utc);
  return text;
}

// Runs one SQL statement on a read-only connection; returns the rows as "a|b|…" strings.
std::vector<std::string> sql_rows(const std::filesystem::path& db, const std::string& sql) {
  sqlite3* conn = nullptr;
  std::vector<std::string> rows;
  if (sqlite3_open_v2(db.c_str(), &conn, SQLITE_OPEN_READONLY, nullptr) != SQLITE_OK) {
    ADD_FAILURE() << "cannot open " << db << ": " << sqlite3_errmsg(conn);
    sqlite3_close(conn);
    return rows;
  }
  sqlite3_busy_timeout(conn, 5000);
  sqlite3_stmt* stmt = nullptr;
  if (sqlite3_prepare_v2(conn, sql.c_str(), -1, &stmt, nullptr) != SQLITE_OK) {
    ADD_FAILURE() << sql << ": " << sqlite3_errmsg(conn);
  } else {
    int rc;
    while ((rc = sqlite3_step(stmt)) == SQLITE_ROW) {
      std::string row;
      for (int i = 0; i < sqlite3_column_count(stmt); ++i) {
        if (i) row += '|';
        const unsigned char* text = sqlite3_column_text(stmt, i);
        row += text ? reinterpret_cast<const char*>(text) : "NULL";
      }
      rows.push_back(row);
    }
    if (rc != SQLITE_DONE) ADD_FAILURE() << sql << ": " << sqlite3_errmsg(conn);
  }
  sqlite3_finalize(stmt);
  sqlite3_close(conn);
  return rows;
}

std::string sql_value(const std::filesystem::path& db, const std::string& sql) {
  auto rows = sql_rows(db, sql);
  if (rows.size() == 1) return rows[0];
  std::string out = std::to_string(rows.size());  // (GCC 12 -Wrestrict misfires on "<" + to_string)
  out.append(" rows");
  return out;
}

// The cross-table invariants both schemas share, each a query that counts the rows breaking it
// (the same SQL on SQLite and PostgreSQL).
struct Invariant {
  const char* what;
  const char* violations_sql;
};
constexpr Invariant kInvariants[] = {
    {"a batch without its calibration",
     "SELECT count(*) FROM batches b WHERE NOT EXISTS "
     "(SELECT 1 FROM calibrations c WHERE c.batch_id = b.batch_id)"},
    {"a calibration without its batch",
     "SELECT count(*) FROM calibrations c WHERE NOT EXISTS "
     "(SELECT 1 FROM batches b WHERE b.batch_id = c.batch_id)"},
    // The per-device counters are updated in the same transaction as the rows they count.
    {"device counters disagree with the rows",
     "SELECT count(*) FROM devices d WHERE d.batch_count != "
     "(SELECT count(*) FROM batches b WHERE b.device_id = d.device_id) OR "
     "d.accepted_count != (SELECT count(*) FROM calibrations c WHERE "
     "c.device_id = d.device_id AND c.accepted)"},
};

// Raw SQL on the database a server runs on, over a connection of its own: the SQLite file
// (read-only) or the PostgreSQL URI (its schema).
struct DatabaseProbe {
  std::filesystem::path sqlite_file;  // empty for PostgreSQL
  std::string pg_uri;

  // First column of the only row of `sql`.
  std::string value(const std::string& sql) const {
    if (!sqlite_file.empty()) return sql_value(sqlite_file, sql);
    std::string error;
    std::optional<std::string> value = test::PgCluster::query(pg_uri, sql, &error);
    if (!value) ADD_FAILURE() << error;
    return value.value_or("(error)");
  }

  void check_consistent(int round) const {
    SCOPED_TRACE("round " + std::to_string(round));
    if (!sqlite_file.empty()) {  // PostgreSQL checks its own pages and foreign keys
      EXPECT_EQ(sql_value(sqlite_file, "PRAGMA integrity_check"), "ok");
      EXPECT_TRUE(sql_rows(sqlite_file, "PRAGMA foreign_key_check").empty());
    }
    for (const Invariant& invariant : kInvariants) {
      EXPECT_EQ(value(invariant.violations_sql), "0") << invariant.what;
    }
  }
};

struct Upload {
  std::string device, recorded_at;
  std::vector<Vec3> samples, accel;  // accel empty: a magnetometer-only upload
  std::string body;
};

struct Acked {
  Upload upload;
  int64_t batch_id = 0;
  bool accepted = false;
  double rmse = 0.0;
};

// A magcald on either backend, SIGKILLed and restarted on the same database.
class CrashTest : public ServerTest, public ::testing::WithParamInterface<Backend> {
 protected:
  void SetUp() override {
    if (GetParam() == Backend::postgres) {
      ASSERT_NO_FATAL_FAILURE(use_fresh_postgres_schema());
      if (IsSkipped()) return;
    }
    ServerTest::SetUp();
  }

  // A fresh schema on the run's shared server. Skips when PostgreSQL is not installed (scripts
  // report the skip, and fail under MAGCAL_REQUIRE_ALL=1); fails when it is but no server could
  // be had.
  void use_fresh_postgres_schema() {
    std::string error;
    std::optional<std::string> uri = test::PgCluster::shared_database_uri(&error);
    if (!uri && test::PgCluster::not_installed(error)) GTEST_SKIP() << error;
    ASSERT_TRUE(uri) << error;
    pg_uri_ = *uri;
  }

  test::ServerOptions options() override {
    test::ServerOptions o;
    o.args = {"--no-access-log"};
    if (GetParam() == Backend::postgres) {
      o.pass_db = false;
      o.args.insert(o.args.end(), {"--db", pg_uri_});
    }
    return o;
  }

  DatabaseProbe probe() const {
    return GetParam() == Backend::sqlite ? DatabaseProbe{server_->db_path(), ""}
                                         : DatabaseProbe{{}, pg_uri_};
  }

  // SIGKILL, wait for the uploaders (each stops at its first failed request), then start again on
  // the same database and wait until it is ready for uploads. The uploaders are joined before the
  // restart because start() rewrites the server's address, which they read.
  void kill_and_restart(int round, std::vector<std::thread>& uploaders) {
    ASSERT_TRUE(server_->kill().has_value());
    for (auto& th : uploaders) th.join();
    uploaders.clear();
    std::string error;
    ASSERT_TRUE(server_->start(&error))
        << "restart after SIGKILL, round " << round << ": " << error;
    client_ = server_->make_client();
    const auto deadline = std::chrono::steady_clock::now() + kReadyTimeout;
    for (;;) {
      auto r = http().Get("/readyz");
      if (r && r->status == 200) return;
      ASSERT_LT(std::chrono::steady_clock::now(), deadline)
          << "not ready after the restart of round " << round << ": " << describe(r);
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
  }

  static Upload upload_for(const std::string& device, uint64_t seed, int round) {
    std::mt19937_64 rng(seed);
    const std::size_t n = kMinSamples + rng() % (kMaxSamples - kMinSamples + 1);
    Upload u{device, recorded_at(seed), {}, {}, {}};
    json extra = {{"recorded_at", u.recorded_at}, {"meta", {{"round", round}}}};
    if (seed % kRefusedEvery == 0) {
      u.samples = refused_samples(seed, n);
    } else if (seed % kAccelEvery == 0) {
      sim::ImuOptions o;
      o.mag.samples = n;
      o.mag.seed = seed;
      o.mag.record_truth = false;
      sim::ImuData imu = sim::simulate_imu(sim::Device{}, o);
      u.samples = std::move(imu.mag.raw);
      u.accel = std::move(imu.accel);
      extra["accel"] = samples_array(u.accel);
    } else {
      u.samples = good_samples(seed, n);
    }
    u.body = body_json(u.samples, std::move(extra));
    return u;
  }

  // Uploads until a request fails (the server was killed); records every upload it sends in
  // `sent` before sending it, and each 201 in `acked`.
  void uploader(int thread, int round, std::atomic<uint64_t>* next_seed, std::vector<Upload>* sent,
                std::vector<Acked>* acked, std::mutex* mutex) {
    auto client = server_->make_client();
    const std::string device = "crash-" + std::to_string(thread);
    for (;;) {
      Upload upload = upload_for(device, next_seed->fetch_add(1), round);
      {
        std::lock_guard<std::mutex> lock(*mutex);
        sent->push_back(upload);
      }
      auto r = client->Post(batches_path(device), upload.body, kJson);
      if (!r) return;  // killed mid-request (or before connect): not acknowledged
      if (r->status != 201) {
        // 503 is legitimate while the server is being killed; anything else is a bug.
        if (r->status != 503) ADD_FAILURE() << "upload: " << describe(r);
        return;
      }
      json body = body_of(r);
      Acked a{std::move(upload), body.value("batch_id", int64_t{0}),
              body["calibration"].value("accepted", false),
              body["calibration"].value("rmse", -1.0)};
      if (a.batch_id <= 0) ADD_FAILURE() << "201 without batch_id: " << r->body.substr(0, 300);
      std::lock_guard<std::mutex> lock(*mutex);
      acked->push_back(std::move(a));
    }
  }

  // The stored batch is exactly `upload`: magnetometer samples and accelerometer samples (or
  // none) bit-exact.
  void check_stored(const Upload& upload, int64_t batch_id) {
    SCOPED_TRACE(upload.device + " batch " + std::to_string(batch_id));
    auto r = http().Get(
        "/v1/devices/" + upload.device + "/batches/" + std::to_string(batch_id) + "/samples",
        {{"Accept", kJson}});
    ASSERT_TRUE(r && r->status == 200) << describe(r);
    json body = body_of(r);
    ASSERT_TRUE(body.contains("samples") && body["samples"].is_array()) << r->body.substr(0, 300);
    ASSERT_NO_FATAL_FAILURE(expect_same_bits(body["samples"], upload.samples, "sample"));
    if (upload.accel.empty()) {
      EXPECT_FALSE(body.contains("accel")) << "accelerometer samples on a batch sent without";
    } else {
      ASSERT_TRUE(body.contains("accel")) << "accelerometer samples lost";
      ASSERT_NO_FATAL_FAILURE(expect_same_bits(body["accel"], upload.accel, "accel sample"));
    }
  }

  static void expect_same_bits(const json& stored, const std::vector<Vec3>& sent,
                               const char* what) {
    ASSERT_EQ(stored.size(), sent.size()) << what << "s";
    for (std::size_t i = 0; i < sent.size(); ++i) {
      for (std::size_t k = 0; k < 3; ++k) {
        ASSERT_TRUE(same_bits(stored[i][k].get<double>(), sent[i][k]))
            << what << " " << i << " axis " << k << " not bit-exact";
      }
    }
  }

  // After the last restart: the history against everything sent and acknowledged, and the
  // current calibration of each device.
  void check_history(const std::vector<Upload>& sent, const std::vector<Acked>& acked) {
    std::map<std::pair<std::string, std::string>, const Upload*> sent_by_time;
    for (const Upload& u : sent) sent_by_time[{u.device, u.recorded_at}] = &u;
    std::map<std::string, std::map<int64_t, json>> stored;  // device → batch id → history item
    for (const Upload& u : sent) stored[u.device];
    for (auto& [device, items] : stored) {
      for (json& item : history(device, 200)) items[item.value("batch_id", int64_t{0})] = item;
    }
    std::map<int64_t, const Acked*> acked_by_id;
    for (const Acked& a : acked) {
      SCOPED_TRACE(a.upload.device + " batch " + std::to_string(a.batch_id));
      acked_by_id[a.batch_id] = &a;
      auto it = stored[a.upload.device].find(a.batch_id);
      ASSERT_NE(it, stored[a.upload.device].end()) << "acknowledged batch missing from history";
      EXPECT_EQ(it->second.value("accepted", !a.accepted), a.accepted);
      EXPECT_TRUE(same_bits(it->second.value("rmse", -2.0), a.rmse));
      EXPECT_EQ(it->second.value("recorded_at", ""), a.upload.recorded_at);
    }
    std::size_t unacknowledged = 0;
    for (const auto& [device, items] : stored) {
      // The current calibration: the accepted batch with the latest (recorded_at, batch_id).
      std::optional<std::pair<std::string, int64_t>> latest;
      for (const auto& [batch_id, item] : items) {
        SCOPED_TRACE(device + " batch " + std::to_string(batch_id));
        const std::string time = item.value("recorded_at", "");
        auto it = sent_by_time.find({device, time});
        ASSERT_NE(it, sent_by_time.end())
            << "a stored batch nobody sent (recorded_at " << time << ")";
        if (acked_by_id.count(batch_id) == 0) {  // committed, killed before its 201 went out
          ++unacknowledged;
          ASSERT_NO_FATAL_FAILURE(check_stored(*it->second, batch_id));
        }
        if (item.value("accepted", false) && (!latest || std::pair(time, batch_id) > *latest)) {
          latest = std::pair(time, batch_id);
        }
      }
      if (!latest) continue;
      auto r = http().Get("/v1/devices/" + device + "/calibration");
      ASSERT_TRUE(r && r->status == 200) << describe(r);
      EXPECT_EQ(body_of(r).value("batch_id", int64_t{0}), latest->second)
          << device << ": current is not the latest recorded_at (" << latest->first << ")";
    }
    std::printf("[ crash    ] %zu batches committed without their 201, each complete\n",
                unacknowledged);
  }

  std::string pg_uri_;  // the /Postgres instance's fresh schema
};

TEST_P(CrashTest, SigkillDuringUploads) {
  const int n_rounds = rounds(GetParam(), kDefaultRounds);
  std::mt19937_64 rng(20261214);
  std::uniform_int_distribution<int> delay_ms(static_cast<int>(kMinKillDelay.count()),
                                              static_cast<int>(kMaxKillDelay.count()));
  std::atomic<uint64_t> next_seed{1};
  std::vector<Upload> sent;
  std::vector<Acked> all;
  const auto started = std::chrono::steady_clock::now();

  for (int round = 1; round <= n_rounds; ++round) {
    std::vector<Acked> acked;
    std::mutex mutex;
    std::vector<std::thread> threads;
    for (int t = 0; t < kUploaders; ++t) {
      threads.emplace_back([&, t] { uploader(t, round, &next_seed, &sent, &acked, &mutex); });
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(delay_ms(rng)));
    ASSERT_NO_FATAL_FAILURE(kill_and_restart(round, threads));
    probe().check_consistent(round);
    for (const Acked& a : acked) check_stored(a.upload, a.batch_id);
    for (Acked& a : acked) all.push_back(std::move(a));
    if (HasFatalFailure()) return;
  }
  // After the last restart: everything acknowledged in any round, and the history/current views.
  check_history(sent, all);
  for (std::size_t i = 0; i < all.size(); i += 5) check_stored(all[i].upload, all[i].batch_id);
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
  std::printf("[ crash    ] %d rounds, %zu acknowledged uploads, %s batches stored, %.1f s\n",
              n_rounds, all.size(), probe().value("SELECT count(*) FROM batches").c_str(), seconds);
  EXPECT_GT(all.size(), static_cast<std::size_t>(n_rounds)) << "too few uploads to mean anything";
}

// SIGKILL while uploads with an Idempotency-Key run, then every request sent — answered, cut off
// in flight, or never started on the server — is retried with its key after the restart: each
// retry gets a 201 (the acknowledged ones their first batch id), and each device holds exactly
// one batch per key sent: never a duplicate, never a lost one.
TEST_P(CrashTest, SigkilledKeyedUploadsAreStoredOnceWhenRetried) {
  struct Sent {
    std::string device, key, body;
    int64_t acked_batch_id = 0;  // 0: no 201 arrived before the kill
  };
  const int n_rounds = rounds(GetParam(), kKeyedRounds);
  std::mt19937_64 rng(20261215);
  std::uniform_int_distribution<int> delay_ms(static_cast<int>(kMinKillDelay.count()),
                                              static_cast<int>(kMaxKillDelay.count()));
  std::vector<Sent> sent;
  std::mutex mutex;
  std::atomic<uint64_t> seed{50'000};
  const auto started = std::chrono::steady_clock::now();
  for (int round = 1; round <= n_rounds; ++round) {
    std::vector<std::thread> threads;
    for (int t = 0; t < kUploaders; ++t) {
      threads.emplace_back([&, t] {
        auto client = server_->make_client();
        for (int n = 0;; ++n) {
          Sent s;
          s.device = "crash-key-" + std::to_string(t);
          char key[64];  // formatted, not concatenated: GCC 12 warns falsely (-Wrestrict)
          std::snprintf(key, sizeof key, "r%d-t%d-%d", round, t, n);
          s.key = key;
          s.body = body_json(good_samples(seed.fetch_add(1), kMinSamples));
          std::size_t index = 0;
          {
            std::lock_guard lock(mutex);
            index = sent.size();
            sent.push_back(s);
          }
          auto r = client->Post("/v1/devices/" + s.device + "/batches",
                                {{"Idempotency-Key", s.key}}, s.body, kJson);
          if (!r || r->status != 201) return;
          std::lock_guard lock(mutex);
          sent[index].acked_batch_id = body_of(r).value("batch_id", int64_t{0});
        }
      });
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(delay_ms(rng)));
    ASSERT_NO_FATAL_FAILURE(kill_and_restart(round, threads));
    probe().check_consistent(round);
    for (const Sent& s : sent) {
      auto retry = http().Post("/v1/devices/" + s.device + "/batches", {{"Idempotency-Key", s.key}},
                               s.body, kJson);
      ASSERT_TRUE(retry && retry->status == 201) << s.key << ": " << describe(retry);
      if (s.acked_batch_id != 0) {
        EXPECT_EQ(body_of(retry).value("batch_id", int64_t{0}), s.acked_batch_id) << s.key;
      }
    }
  }
  std::map<std::string, long> keys_per_device;
  for (const Sent& s : sent) ++keys_per_device[s.device];
  std::size_t unacked = 0;
  for (const Sent& s : sent) unacked += s.acked_batch_id == 0 ? 1 : 0;
  for (const auto& [device, keys] : keys_per_device)
    EXPECT_EQ(static_cast<long>(history(device, 1000).size()), keys) << device;
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
  std::printf(
      "[ crash    ] %d rounds, %zu keyed uploads (%zu without their 201) each stored once, "
      "%.1f s\n",
      n_rounds, sent.size(), unacked, seconds);
}

INSTANTIATE_TEST_SUITE_P(Backends, CrashTest, ::testing::Values(Backend::sqlite, Backend::postgres),
                         backend_name);

bool chattr(const std::string& flag, const std::vector<std::filesystem::path>& paths) {
  std::string cmd = "chattr " + flag;
  for (const auto& p : paths) {
    if (std::filesystem::exists(p)) cmd += " '" + p.string() + "'";
  }
  cmd += " 2>/dev/null";
  return std::system(cmd.c_str()) == 0;
}

class SqliteCrashTest : public ServerTest {
 protected:
  test::ServerOptions options() override {
    test::ServerOptions o;
    o.args = {"--no-access-log"};
    return o;
  }
};

TEST_F(SqliteCrashTest, ReadOnlyDatabaseGives503AndRecovers) {
  if (::geteuid() != 0 || std::system("command -v chattr >/dev/null 2>&1") != 0) {
    GTEST_SKIP() << "needs root and chattr to make the database immutable";
  }
  const json first = upload("ro-dev", good_samples(1));
  ASSERT_TRUE(first.contains("batch_id"));
  const std::filesystem::path db = server_->db_path();
  const std::vector<std::filesystem::path> paths = {db, db.string() + "-wal",
                                                    db.string() + "-journal", db.parent_path()};
  if (!chattr("+i", paths)) {
    chattr("-i", paths);
    GTEST_SKIP() << "chattr +i refused on " << db.parent_path() << " (file system or privileges)";
  }
  struct Restore {
    const std::vector<std::filesystem::path>& paths;
    ~Restore() { chattr("-i", paths); }
  } restore{paths};

  int refused = 0;
  for (int i = 0; i < 5; ++i) {
    auto r = http().Post(batches_path("ro-dev"), body_json(good_samples(100 + i)), kJson);
    ASSERT_TRUE(r) << "no response while read-only (crash?): " << describe(r);
    EXPECT_TRUE(is_problem(r, 503, "unavailable")) << "upload " << i;
    refused += r->status == 503;
  }
  EXPECT_EQ(refused, 5);
  EXPECT_TRUE(server_->running()) << server_->stderr_text();
  auto health = http().Get("/healthz");
  EXPECT_TRUE(health && health->status == 200) << describe(health);
  auto read = http().Get("/v1/devices/ro-dev/calibration");
  EXPECT_TRUE(read && read->status == 200) << "reads while read-only: " << describe(read);

  ASSERT_TRUE(chattr("-i", paths));
  // Recovery: the next upload may still meet the writer's back-off; allow a short bounded wait.
  json second;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(10);
  for (;;) {
    auto r = http().Post(batches_path("ro-dev"), body_json(good_samples(200)), kJson);
    ASSERT_TRUE(r) << describe(r);
    if (r->status == 201) {
      second = body_of(r);
      break;
    }
    ASSERT_LT(std::chrono::steady_clock::now(), deadline) << "no recovery: " << describe(r);
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
  }
  EXPECT_GT(second.value("batch_id", int64_t{0}), first.value("batch_id", int64_t{0}));
  const auto items = history("ro-dev");
  EXPECT_EQ(items.size(), 2u) << "the refused uploads must have left nothing behind";
  DatabaseProbe{db, ""}.check_consistent(0);
}

}  // namespace
}  // namespace magcal::itest
