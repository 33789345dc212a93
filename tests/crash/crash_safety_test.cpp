// Crash safety of magcald, against the real binary and a real SQLite file.
//
// SigkillDuringUploads — the process-level version of SQLite's own crash testing: interrupt writes
// at random, then check each transaction is all or nothing. Each round:
//   1. kUploaders threads upload simulated batches (a fresh seed each, so every upload's samples
//   are
//      distinct full-precision doubles) to their own devices as fast as the server takes them;
//   2. after a random delay (kMinKillDelay–kMaxKillDelay) the server gets SIGKILL — no shutdown
//      path runs, the WAL is left as it was mid-commit;
//   3. the uploaders stop at the first failed request; the server is restarted on the same file;
//   4. checks: PRAGMA integrity_check is "ok" and foreign_key_check empty (a separate read-only
//      connection while the restarted server runs); no batch without its calibration row and no
//      calibration without its batch; every upload that got a 201 — in this round and all earlier
//      ones — is there: samples bit-exact over GET …/samples, history entry with the same batch
//      id, accepted flag and rmse as the 201 said, and the current calibration of its device is
//      the newest accepted acknowledged batch or a newer (unacknowledged but committed) one.
// Rounds: MAGCAL_CRASH_ROUNDS (default kDefaultRounds = 20, the contract's minimum).
//
// ReadOnlyDatabaseGives503AndRecovers — the database file, its WAL and its folder are made
// immutable (chattr +i: as root this makes even writes through already-open descriptors fail with
// EPERM, which a read-only remount of a busy mount cannot do). Uploads must get 503
// problem+json, the process must stay up, reads must keep working; after chattr -i uploads
// succeed again and everything acknowledged is still there. Skips with a message where chattr is
// unavailable or the file system refuses it (not root, tmpfs, overlay without support).
#include <gtest/gtest.h>
#include <sqlite3.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdlib>
#include <map>
#include <mutex>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "integration_support.hpp"

namespace magcal::itest {
namespace {

constexpr int kDefaultRounds = 20;  // the crash contract asks for at least 20 kill rounds
constexpr int kUploaders = 4;       // > 1 so group commit carries several requests per transaction
// Kill window: long enough for several commits (a 200-sample upload takes a few ms), short enough
// that 20 rounds stay well under the 90 s budget. Uniform in between, so kills land in fits,
// in SQLite writes, in fsyncs and between requests.
constexpr std::chrono::milliseconds kMinKillDelay{30};
constexpr std::chrono::milliseconds kMaxKillDelay{400};
// Samples per upload: varying sizes move the commit's page boundaries around.
constexpr std::size_t kMinSamples = 120, kMaxSamples = 600;
// Every 7th upload is a refused recording (level only): refused fits are stored too (history
// shows them) and must never become current.
constexpr int kRefusedEvery = 7;

struct Acked {
  std::string device;
  int64_t batch_id = 0;
  std::vector<Vec3> samples;
  bool accepted = false;
  double rmse = 0.0;
};

int rounds() {
  const char* v = std::getenv("MAGCAL_CRASH_ROUNDS");
  const int n = v ? std::atoi(v) : kDefaultRounds;
  return n > 0 ? n : kDefaultRounds;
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

void check_database_consistent(const std::filesystem::path& db, int round) {
  SCOPED_TRACE("round " + std::to_string(round));
  EXPECT_EQ(sql_value(db, "PRAGMA integrity_check"), "ok");
  EXPECT_TRUE(sql_rows(db, "PRAGMA foreign_key_check").empty());
  EXPECT_EQ(sql_value(db,
                      "SELECT count(*) FROM batches b WHERE NOT EXISTS "
                      "(SELECT 1 FROM calibrations c WHERE c.batch_id = b.batch_id)"),
            "0")
      << "a batch without its calibration";
  EXPECT_EQ(sql_value(db,
                      "SELECT count(*) FROM calibrations c WHERE NOT EXISTS "
                      "(SELECT 1 FROM batches b WHERE b.batch_id = c.batch_id)"),
            "0")
      << "a calibration without its batch";
  // The per-device counters are updated in the same transaction as the rows they count.
  EXPECT_EQ(sql_value(db,
                      "SELECT count(*) FROM devices d WHERE d.batch_count != "
                      "(SELECT count(*) FROM batches b WHERE b.device_id = d.device_id) OR "
                      "d.accepted_count != (SELECT count(*) FROM calibrations c WHERE "
                      "c.device_id = d.device_id AND c.accepted = 1)"),
            "0")
      << "device counters disagree with the rows";
}

class CrashTest : public ServerTest {
 protected:
  test::ServerOptions options() override {
    test::ServerOptions o;
    o.args = {"--no-access-log"};
    return o;
  }

  std::vector<Vec3> samples_for(uint64_t seed, bool refused) {
    std::mt19937_64 rng(seed);
    const std::size_t n = kMinSamples + rng() % (kMaxSamples - kMinSamples + 1);
    return refused ? refused_samples(seed, n) : good_samples(seed, n);
  }

  // Uploads until a request fails (the server was killed); appends each 201 to `acked`.
  void uploader(int thread, int round, std::atomic<uint64_t>* next_seed, std::vector<Acked>* acked,
                std::mutex* mutex) {
    auto client = server_->make_client();
    const std::string device = "crash-" + std::to_string(thread);
    for (;;) {
      const uint64_t seed = next_seed->fetch_add(1);
      const bool refused = seed % kRefusedEvery == 0;
      std::vector<Vec3> samples = samples_for(seed, refused);
      auto r = client->Post(batches_path(device),
                            body_json(samples, {{"meta", {{"round", round}}}}), kJson);
      if (!r) return;  // killed mid-request (or before connect): not acknowledged
      if (r->status != 201) {
        // 503 is legitimate while the server is being killed; anything else is a bug.
        if (r->status != 503) ADD_FAILURE() << "upload: " << describe(r);
        return;
      }
      json body = body_of(r);
      Acked a{device, body.value("batch_id", int64_t{0}), std::move(samples),
              body["calibration"].value("accepted", false),
              body["calibration"].value("rmse", -1.0)};
      if (a.batch_id <= 0) ADD_FAILURE() << "201 without batch_id: " << r->body.substr(0, 300);
      std::lock_guard<std::mutex> lock(*mutex);
      acked->push_back(std::move(a));
    }
  }

  void check_acked(const Acked& a) {
    SCOPED_TRACE(a.device + " batch " + std::to_string(a.batch_id));
    auto r = http().Get(
        "/v1/devices/" + a.device + "/batches/" + std::to_string(a.batch_id) + "/samples",
        {{"Accept", kJson}});
    ASSERT_TRUE(r && r->status == 200) << describe(r);
    json body = body_of(r);
    ASSERT_TRUE(body.contains("samples") && body["samples"].is_array()) << r->body.substr(0, 300);
    ASSERT_EQ(body["samples"].size(), a.samples.size());
    for (std::size_t i = 0; i < a.samples.size(); ++i) {
      for (std::size_t k = 0; k < 3; ++k) {
        ASSERT_TRUE(same_bits(body["samples"][i][k].get<double>(), a.samples[i][k]))
            << "sample " << i << " axis " << k << " not bit-exact";
      }
    }
  }

  void check_history(const std::vector<Acked>& all) {
    std::map<std::string, std::map<int64_t, json>> by_device;
    for (const Acked& a : all) by_device[a.device];
    for (auto& [device, items] : by_device) {
      for (json& item : history(device, 200)) items[item.value("batch_id", int64_t{0})] = item;
    }
    std::map<std::string, int64_t> newest_accepted;  // batch ids grow with commit order
    for (const Acked& a : all) {
      SCOPED_TRACE(a.device + " batch " + std::to_string(a.batch_id));
      auto it = by_device[a.device].find(a.batch_id);
      ASSERT_NE(it, by_device[a.device].end()) << "acknowledged batch missing from history";
      EXPECT_EQ(it->second.value("accepted", !a.accepted), a.accepted);
      EXPECT_TRUE(same_bits(it->second.value("rmse", -2.0), a.rmse));
      if (a.accepted) newest_accepted[a.device] = std::max(newest_accepted[a.device], a.batch_id);
    }
    for (const auto& [device, batch_id] : newest_accepted) {
      auto r = http().Get("/v1/devices/" + device + "/calibration");
      ASSERT_TRUE(r && r->status == 200) << describe(r);
      // Uploads carry no recorded_at, so "current" is the newest accepted upload; a batch
      // committed just before the kill without its 201 arriving may be newer still.
      EXPECT_GE(body_of(r).value("batch_id", int64_t{0}), batch_id) << device;
    }
  }
};

TEST_F(CrashTest, SigkillDuringUploads) {
  const int n_rounds = rounds();
  std::mt19937_64 rng(20261214);
  std::uniform_int_distribution<int> delay_ms(static_cast<int>(kMinKillDelay.count()),
                                              static_cast<int>(kMaxKillDelay.count()));
  std::atomic<uint64_t> next_seed{1};
  std::vector<Acked> all;
  std::size_t total_acked = 0;
  const auto started = std::chrono::steady_clock::now();

  for (int round = 1; round <= n_rounds; ++round) {
    std::vector<Acked> acked;
    std::mutex mutex;
    std::vector<std::thread> threads;
    for (int t = 0; t < kUploaders; ++t) {
      threads.emplace_back([&, t] { uploader(t, round, &next_seed, &acked, &mutex); });
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(delay_ms(rng)));
    auto status = server_->kill();
    ASSERT_TRUE(status.has_value());
    for (auto& th : threads) th.join();

    std::string error;
    ASSERT_TRUE(server_->start(&error))
        << "restart after SIGKILL, round " << round << ": " << error;
    client_ = server_->make_client();
    check_database_consistent(server_->db_path(), round);
    for (const Acked& a : acked) check_acked(a);
    total_acked += acked.size();
    for (Acked& a : acked) all.push_back(std::move(a));
    if (HasFatalFailure()) return;
  }
  // After the last restart: everything acknowledged in any round, and the history/current views.
  check_history(all);
  for (std::size_t i = 0; i < all.size(); i += 5) check_acked(all[i]);  // earlier rounds again
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
  std::printf("[ crash    ] %d rounds, %zu acknowledged uploads, %s batches stored, %.1f s\n",
              n_rounds, total_acked,
              sql_value(server_->db_path(), "SELECT count(*) FROM batches").c_str(), seconds);
  EXPECT_GT(total_acked, static_cast<std::size_t>(n_rounds)) << "too few uploads to mean anything";
}

// SIGKILL while uploads with an Idempotency-Key run, then every request sent — answered, cut off
// in flight, or never started on the server — is retried with its key after the restart: each
// retry gets a 201 (the acknowledged ones their first batch id), and each device holds exactly
// one batch per key sent: never a duplicate, never a lost one.
TEST_F(CrashTest, SigkilledKeyedUploadsAreStoredOnceWhenRetried) {
  struct Sent {
    std::string device, key, body;
    int64_t acked_batch_id = 0;  // 0: no 201 arrived before the kill
  };
  constexpr int kRounds = 5;  // each round kills during a few dozen keyed uploads
  std::mt19937_64 rng(20261215);
  std::uniform_int_distribution<int> delay_ms(static_cast<int>(kMinKillDelay.count()),
                                              static_cast<int>(kMaxKillDelay.count()));
  std::vector<Sent> sent;
  std::mutex mutex;
  std::atomic<uint64_t> seed{50'000};
  for (int round = 1; round <= kRounds; ++round) {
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
    ASSERT_TRUE(server_->kill().has_value());
    for (auto& th : threads) th.join();
    std::string error;
    ASSERT_TRUE(server_->start(&error))
        << "restart after SIGKILL, round " << round << ": " << error;
    client_ = server_->make_client();
    check_database_consistent(server_->db_path(), round);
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
  std::printf(
      "[ crash    ] %d rounds, %zu keyed uploads (%zu without their 201) each stored once\n",
      kRounds, sent.size(), unacked);
}

bool chattr(const std::string& flag, const std::vector<std::filesystem::path>& paths) {
  std::string cmd = "chattr " + flag;
  for (const auto& p : paths) {
    if (std::filesystem::exists(p)) cmd += " '" + p.string() + "'";
  }
  cmd += " 2>/dev/null";
  return std::system(cmd.c_str()) == 0;
}

TEST_F(CrashTest, ReadOnlyDatabaseGives503AndRecovers) {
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
  check_database_consistent(db, 0);
}

}  // namespace
}  // namespace magcal::itest
