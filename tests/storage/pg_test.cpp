// PostgreSQL backend specifics, against the real server (the run's shared one; a private one where
// the server is stopped):
//   - changes committed through one Database reach another's change listener (two replicas in
//     one process), and killing the listener's connection announces live=false, then live=true;
//   - two replicas writing the same devices in opposite orders never deadlock;
//   - schema refusals: a newer schema_version (too_new), someone else's tables (corrupt), nothing
//     written; replicas opening a fresh schema at once migrate it once, and one that finds a
//     migration in progress waits for its lock; the sample columns (also one added by a
//     migration) are stored out of line, uncompressed;
//   - an unreachable server: open succeeds, calls fail with io_error, and recover by themselves;
//   - `magcald migrate`'s copy: bit-exact, ids, times and documents kept, verified, refuses a
//     non-empty target unless asked, and the copy keeps working as a database.
#include <algorithm>
#include <atomic>
#include <bit>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstring>
#include <limits>
#include <mutex>
#include <thread>

#include "magcal/pg_cluster.hpp"
#include "storage_test_support.hpp"

namespace magcal::storage::testing {
namespace {

using Clock = std::chrono::steady_clock;

// How long a test waits for a notification or a reconnect before failing: they take milliseconds
// (the listener's reconnect backoff starts at 50 ms); a loaded 2-core machine gets 5 s.
constexpr std::chrono::seconds kWait{5};

class PgTest : public ::testing::Test, protected StorageFixture {
 protected:
  void SetUp() override { set_up(Backend::postgres); }
  void TearDown() override { tear_down(); }
};

// Collects what a change listener is told.
struct Heard {
  std::mutex mutex;
  std::condition_variable changed;
  std::vector<Change> changes;

  ChangeListener listener() {
    return [this](const Change& change) {
      std::lock_guard lock(mutex);
      changes.push_back(change);
      changed.notify_all();
    };
  }
  // Waits until some change satisfies `match`.
  template <class Match>
  bool wait_for(Match match) {
    std::unique_lock lock(mutex);
    return changed.wait_for(lock, kWait,
                            [&] { return std::any_of(changes.begin(), changes.end(), match); });
  }
  void clear() {
    std::lock_guard lock(mutex);
    changes.clear();
  }
};

TEST_F(PgTest, ChangesThroughOneReplicaReachTheOthersListener) {
  auto a = open_db(), b = open_db();
  ASSERT_TRUE(a && b);
  Heard heard;
  b->set_change_listener(heard.listener());
  ASSERT_TRUE(heard.wait_for([](const Change& c) {
    return c.kind == Change::Kind::everything && c.live;
  })) << "registration must say at once that changes are announced";
  ASSERT_TRUE(a->insert_batch(make_batch("imu-9", 5), make_calibration(true)).ok());
  EXPECT_TRUE(heard.wait_for(
      [](const Change& c) { return c.kind == Change::Kind::device && c.id == "imu-9"; }));
  ASSERT_TRUE(a->put_suit({"rig", {{"imu-9", "head"}}, 0}).ok());
  EXPECT_TRUE(heard.wait_for(
      [](const Change& c) { return c.kind == Change::Kind::suit && c.id == "rig"; }));
  // A write that fails announces nothing (the NOTIFY is part of the rolled-back statement).
  heard.clear();
  NewCalibration broken = make_calibration(true);
  broken.reasons_json = "[not json";
  EXPECT_EQ(a->insert_batch(make_batch("imu-broken", 5), broken).status.code, StatusCode::invalid);
  ASSERT_TRUE(a->insert_batch(make_batch("imu-after", 5), make_calibration(true)).ok());
  ASSERT_TRUE(heard.wait_for([](const Change& c) { return c.id == "imu-after"; }));
  {
    std::lock_guard lock(heard.mutex);
    for (const Change& change : heard.changes) EXPECT_NE(change.id, "imu-broken");
  }
  b->set_change_listener(nullptr);
}

// Two replicas whose suit uploads write the same two devices in opposite orders, many at once:
// without an order on the writers' locks their group transactions deadlock (PostgreSQL detects
// it after deadlock_timeout and fails one). The writer takes its advisory locks in one order, so
// the database (this test's own) counts no deadlock, and every write succeeds. The count is read
// once every backend of the replicas has exited: a backend flushes its statistics before it
// leaves pg_stat_activity.
TEST_F(PgTest, ReplicasWritingDevicesInOppositeOrdersNeverDeadlock) {
  auto raw_db = raw();
  const int64_t deadlocks_before =
      raw_db->scalar("SELECT deadlocks FROM pg_stat_database WHERE datname = current_database()");
  {
    auto a = open_db(), b = open_db();
    ASSERT_TRUE(a && b);
    constexpr int kThreadsPerReplica = 4;
    constexpr int kRounds = 60;
    std::atomic<int> failures{0};
    std::string first_failure;
    std::mutex failure_mutex;
    std::vector<std::thread> threads;
    for (int t = 0; t < 2 * kThreadsPerReplica; ++t) {
      const bool forward = t % 2 == 0;
      Database* db = forward ? a.get() : b.get();
      threads.emplace_back([&, db, forward, t] {
        for (int round = 0; round < kRounds; ++round) {
          const int64_t at = int64_t{1000} * (t * kRounds + round + 1);
          std::vector<NewBatch> batches = {make_batch(forward ? "dl-x" : "dl-y", at),
                                           make_batch(forward ? "dl-y" : "dl-x", at)};
          auto written = db->insert_batches(
              batches, {make_calibration(true), make_calibration(true)}, nullptr);
          if (!written.ok()) {
            std::lock_guard lock(failure_mutex);
            if (failures++ == 0) first_failure = written.status.message;
          }
        }
      });
    }
    for (std::thread& thread : threads) thread.join();
    EXPECT_EQ(failures.load(), 0) << first_failure;
  }
  const auto deadline = Clock::now() + kWait;
  while (raw_db->scalar("SELECT count(*) FROM pg_stat_activity WHERE datname = current_database() "
                        "AND pid <> pg_backend_pid()") > 0 &&
         Clock::now() < deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  EXPECT_EQ(raw_db->scalar("SELECT deadlocks FROM pg_stat_database WHERE datname = "
                           "current_database()") -
                deadlocks_before,
            0);
}

TEST_F(PgTest, LosingTheListenConnectionAnnouncesNotLiveThenLiveAgain) {
  auto db = open_db();
  ASSERT_TRUE(db);
  Heard heard;
  db->set_change_listener(heard.listener());
  heard.clear();
  // The server ends the LISTEN session (what a restart or a network failure looks like).
  std::unique_ptr<RawBackend> raw = this->raw();
  ASSERT_EQ(raw->scalar("SELECT count(*) FROM (SELECT pg_terminate_backend(pid) FROM "
                        "pg_stat_activity WHERE query LIKE 'LISTEN%' AND datname = "
                        "current_database() AND pid <> pg_backend_pid() AND "
                        "query LIKE '%" +
                        location().substr(location().rfind("%3D") + 3) + "%') AS killed"),
            1);
  EXPECT_TRUE(heard.wait_for([](const Change& c) {
    return c.kind == Change::Kind::everything && !c.live;
  })) << "a lost LISTEN connection must be announced (missed notifications)";
  EXPECT_TRUE(heard.wait_for([](const Change& c) {
    return c.kind == Change::Kind::everything && c.live;
  })) << "the listener reconnects by itself";
  // Listening again: changes are heard again.
  ASSERT_TRUE(db->insert_batch(make_batch("after-loss", 5), make_calibration(true)).ok());
  EXPECT_TRUE(heard.wait_for([](const Change& c) { return c.id == "after-loss"; }));
  db->set_change_listener(nullptr);
}

TEST_F(PgTest, NewerSchemaIsRefusedWithoutWriting) {
  { ASSERT_TRUE(open_db()); }
  std::unique_ptr<RawBackend> raw = this->raw();
  ASSERT_TRUE(
      raw->exec("UPDATE schema_version SET version = " + std::to_string(kSchemaVersion + 1)));
  Result<std::unique_ptr<Database>> opened = Database::open({.path = location()});
  EXPECT_EQ(opened.status.code, StatusCode::too_new) << opened.status.message;
  EXPECT_EQ(raw->scalar("SELECT version FROM schema_version"), kSchemaVersion + 1);
}

// The raw samples are stored out of line without a compression attempt (STORAGE EXTERNAL):
// float64 noise barely compresses, so pglz would only spend server CPU on every upload.
constexpr const char* kUncompressedSampleColumns =
    "SELECT count(*) FROM pg_attribute WHERE attrelid = 'batches'::regclass AND "
    "attname IN ('samples', 'accel') AND attstorage = 'e'";

TEST_F(PgTest, SamplesAreStoredOutOfLineWithoutCompression) {
  { ASSERT_TRUE(open_db()); }
  EXPECT_EQ(raw()->scalar(kUncompressedSampleColumns), 2);
}

// The accelerometer column a migration adds gets the same storage (its reading back after the
// migration is AccelStorageTest.MigratesADatabaseOfThePreviousVersion's, on both backends).
TEST_F(PgTest, AMigratedAccelColumnIsStoredOutOfLineWithoutCompression) {
  { ASSERT_TRUE(open_db()); }
  std::unique_ptr<RawBackend> raw = this->raw();
  ASSERT_TRUE(
      raw->exec("ALTER TABLE batches DROP COLUMN accel, DROP COLUMN accel_convention; "
                "UPDATE schema_version SET version = " +
                std::to_string(kSchemaVersion - 1)));
  ASSERT_EQ(raw->scalar(kUncompressedSampleColumns), 1);
  { ASSERT_TRUE(open_db()); }
  EXPECT_EQ(raw->scalar("SELECT version FROM schema_version"), kSchemaVersion);
  EXPECT_EQ(raw->scalar(kUncompressedSampleColumns), 2);
}

TEST_F(PgTest, SomeoneElsesTablesAreRefusedWithoutWriting) {
  std::unique_ptr<RawBackend> raw = this->raw();
  ASSERT_TRUE(raw->exec("CREATE TABLE invoices (id integer)"));
  Result<std::unique_ptr<Database>> opened = Database::open({.path = location()});
  EXPECT_EQ(opened.status.code, StatusCode::corrupt) << opened.status.message;
  EXPECT_EQ(raw->scalar("SELECT count(*) FROM pg_tables WHERE schemaname = current_schema()"), 1);
}

TEST_F(PgTest, ReplicasOpeningAFreshSchemaAtOnceMigrateItOnce) {
  constexpr int kReplicas = 4;
  std::vector<std::thread> threads;
  std::atomic<int> opened{0};
  for (int i = 0; i < kReplicas; ++i) {
    threads.emplace_back([&] {
      Result<std::unique_ptr<Database>> db = Database::open({.path = location()});
      if (db.ok() && (*db.value)->insert_batch(make_batch("m", 1), make_calibration(true)).ok()) {
        ++opened;
      }
    });
  }
  for (std::thread& thread : threads) thread.join();
  EXPECT_EQ(opened.load(), kReplicas);
  EXPECT_EQ(raw()->scalar("SELECT count(*) FROM schema_version"), 1);
  EXPECT_EQ(raw()->scalar("SELECT count(*) FROM batches"), kReplicas);
}

// The lock itself, not only its effect: a replica that finds a migration in progress (here a
// session holding the schema's migration lock, as a migrating replica does until it commits)
// must wait for it, then find the schema to migrate itself. Without the lock both would create
// the tables and one would fail; the test above sees that only when the race happens.
TEST_F(PgTest, AReplicaWaitsForAMigrationInProgress) {
  constexpr const char* kMigrationLock = "hashtext('magcald.' || current_schema())";
  std::unique_ptr<RawBackend> migrating = raw();
  ASSERT_TRUE(migrating->exec("BEGIN"));
  ASSERT_TRUE(migrating->exec(std::string("SELECT pg_advisory_xact_lock(") + kMigrationLock + ")"));

  std::atomic<bool> returned{false};
  Result<std::unique_ptr<Database>> opened;
  std::thread replica([&] {
    opened = Database::open({.path = location()});
    returned = true;
  });
  // A one-key advisory lock on a bigint key is (classid, objid) = (high, low 32 bits), objsubid 1.
  const std::string waiting_for_it =
      std::string(
          "SELECT count(*) FROM pg_locks WHERE locktype = 'advisory' AND NOT granted "
          "AND objsubid = 1 AND objid = ((") +
      kMigrationLock + ")::bigint & 4294967295)::oid";
  std::unique_ptr<RawBackend> observer = raw();
  bool waiting = false;
  for (const auto deadline = Clock::now() + kWait;
       !waiting && !returned && Clock::now() < deadline;) {
    waiting = observer->scalar(waiting_for_it) > 0;
    if (!waiting) std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  EXPECT_TRUE(waiting) << "the replica never waited for the migration lock";
  EXPECT_FALSE(returned) << "the replica opened while another session held the migration lock";

  ASSERT_TRUE(migrating->exec("ROLLBACK"));  // the other "replica" gave up: this one migrates
  replica.join();
  ASSERT_TRUE(opened.ok()) << opened.status.message;
  EXPECT_EQ(observer->scalar("SELECT version FROM schema_version"), kSchemaVersion);
  EXPECT_TRUE((*opened.value)->insert_batch(make_batch("m", 1), make_calibration(true)).ok());
}

TEST_F(PgTest, MalformedUriIsInvalid) {
  EXPECT_EQ(Database::open({.path = "postgresql://[broken"}).status.code, StatusCode::invalid);
  EXPECT_EQ(Database::open({.path = "postgresql://h/db?no_such_option=1"}).status.code,
            StatusCode::invalid);
}

TEST_F(PgTest, BackupSaysToUsePgDump) {
  auto db = open_db();
  ASSERT_TRUE(db);
  const Status status = db->backup_to((dir() / "copy.db").string());
  EXPECT_EQ(status.code, StatusCode::invalid);
  EXPECT_NE(status.message.find("pg_dump"), std::string::npos);
  EXPECT_NE(backup_file(location(), (dir() / "copy.db").string()).message.find("pg_dump"),
            std::string::npos);
}

TEST(PgServerDownTest, UnreachableServerFailsCallsThenRecoversByItself) {
  std::string error;
  std::unique_ptr<test::PgCluster> cluster = test::PgCluster::start(&error);
  if (!cluster && test::PgCluster::not_installed(error)) GTEST_SKIP() << error;
  ASSERT_TRUE(cluster) << error;
  std::optional<std::string> uri = cluster->new_database_uri(&error);
  ASSERT_TRUE(uri) << error;
  ASSERT_TRUE(cluster->stop_immediate(&error)) << error;

  Result<std::unique_ptr<Database>> opened = Database::open({.path = *uri});
  ASSERT_TRUE(opened.ok()) << "an unreachable server must not refuse the start: "
                           << opened.status.message;
  Database& db = **opened.value;
  Heard heard;
  db.set_change_listener(heard.listener());
  EXPECT_TRUE(heard.wait_for([](const Change& c) { return !c.live; }));
  EXPECT_EQ(db.ping().code, StatusCode::io_error);
  EXPECT_EQ(db.insert_batch(make_batch("d", 1), make_calibration(true)).status.code,
            StatusCode::io_error);
  EXPECT_EQ(db.current_calibration("d").status.code, StatusCode::io_error);

  ASSERT_TRUE(cluster->start_again(&error)) << error;
  const auto deadline = Clock::now() + 3 * kWait;
  while (!db.ping().ok() && Clock::now() < deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  ASSERT_TRUE(db.ping().ok()) << db.ping().message;
  EXPECT_TRUE(heard.wait_for([](const Change& c) { return c.live; }));
  Result<BatchRef> stored = db.insert_batch(make_batch("d", 1), make_calibration(true));
  ASSERT_TRUE(stored.ok()) << stored.status.message;

  // A crash-restart of the server: calls fail meanwhile, then work again without a reopen.
  ASSERT_TRUE(cluster->restart_immediate(&error)) << error;
  Result<CalibrationRow> row = db.current_calibration("d");
  for (const auto until = Clock::now() + 3 * kWait; !row.ok() && Clock::now() < until;) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    row = db.current_calibration("d");
  }
  ASSERT_TRUE(row.ok()) << row.status.message;
  EXPECT_EQ(row.value->batch_id, stored.value->batch_id);
  db.set_change_listener(nullptr);
}

// ---- magcald migrate ----

using MigrateTest = PgTest;

TEST_F(MigrateTest, CopiesEverythingBitExactAndVerified) {
  using L = std::numeric_limits<double>;
  const std::string sqlite_path = (dir() / "old" / "magcal.db").string();
  std::vector<BatchRef> refs;
  NewBatch odd = make_batch("imu-1", 1'700'000'000'000'000, 0);
  odd.samples = {{-0.0, L::denorm_min(), L::max()},
                 {std::bit_cast<double>(uint64_t{0x7ff8dead'beef0001}), L::infinity(), 1.0 / 3}};
  odd.temperature_c = -3.25;
  odd.meta_json = R"({"operator":"ana","note":"\u00e9\u0000"})";
  NewCalibration refused = make_calibration(false, std::nan(""));
  {
    Result<std::unique_ptr<Database>> old = Database::open({.path = sqlite_path});
    ASSERT_TRUE(old.ok()) << old.status.message;
    refs.push_back(*(*old.value)->insert_batch(odd, make_calibration(true, 0.25)).value);
    refs.push_back(*(*old.value)->insert_batch(make_batch("imu-2", 7, 300), refused).value);
    refs.push_back(
        *(*old.value)->insert_batch(make_batch("imu-1", 9), make_calibration(true)).value);
    ASSERT_TRUE((*old.value)->put_suit({"rig", {{"imu-2", "left"}, {"imu-1", ""}}, 0}).ok());
  }
  MigrationReport report;
  const Status migrated = migrate_sqlite_to_postgres(sqlite_path, location(), false, &report);
  ASSERT_TRUE(migrated.ok()) << migrated.message;
  EXPECT_EQ(report.devices, 2u);
  EXPECT_EQ(report.batches, 3u);
  EXPECT_EQ(report.calibrations, 3u);
  EXPECT_EQ(report.suits, 1u);
  EXPECT_EQ(report.suit_members, 2u);
  EXPECT_NE(report.content_hash, 0u);

  auto copy = open_db();
  ASSERT_TRUE(copy);
  Result<BatchSamples> samples = copy->batch_samples("imu-1", refs[0].batch_id);
  ASSERT_TRUE(samples.ok()) << samples.status.message;
  ASSERT_EQ(samples.value->samples.size(), odd.samples.size());
  EXPECT_EQ(std::memcmp(samples.value->samples.data(), odd.samples.data(),
                        odd.samples.size() * sizeof(Sample)),
            0);
  Result<Page> history = copy->history("imu-1", 10, std::nullopt);
  ASSERT_EQ(history.value->items.size(), 2u);
  const CalibrationRow& first = history.value->items[0];
  EXPECT_EQ(first.batch_id, refs[0].batch_id);  // recorded later, so newest
  EXPECT_EQ(first.created_at_us, refs[0].created_at_us);
  EXPECT_EQ(first.meta_json, odd.meta_json);
  EXPECT_EQ(first.temperature_c, -3.25);
  EXPECT_EQ(first.calibration_json, make_calibration(true).calibration_json);
  EXPECT_TRUE(std::isnan(copy->history("imu-2", 1, std::nullopt).value->items[0].rmse));
  EXPECT_EQ(copy->current_calibration("imu-2").status.code, StatusCode::not_found);
  EXPECT_EQ(copy->get_suit("rig").value->members.size(), 2u);
  EXPECT_EQ(copy->get_suit("rig").value->members[0].device_id, "imu-2");
  EXPECT_TRUE(copy->verify().ok());
  // New uploads continue the ids after the copied ones.
  Result<BatchRef> next = copy->insert_batch(make_batch("imu-3", 1), make_calibration(true));
  ASSERT_TRUE(next.ok()) << next.status.message;
  EXPECT_GT(next.value->batch_id, refs.back().batch_id);
  copy.reset();

  // A second run is refused (the target is not empty) and changes nothing; --force replaces.
  const Status again = migrate_sqlite_to_postgres(sqlite_path, location(), false, &report);
  EXPECT_EQ(again.code, StatusCode::conflict) << again.message;
  EXPECT_EQ(raw()->scalar("SELECT count(*) FROM batches"), 4);
  const Status forced = migrate_sqlite_to_postgres(sqlite_path, location(), true, &report);
  ASSERT_TRUE(forced.ok()) << forced.message;
  EXPECT_EQ(raw()->scalar("SELECT count(*) FROM batches"), 3);
}

TEST_F(MigrateTest, RefusesASourceAServerHoldsAndBadArguments) {
  const std::string sqlite_path = (dir() / "live.db").string();
  Result<std::unique_ptr<Database>> live = Database::open({.path = sqlite_path});
  ASSERT_TRUE(live.ok());
  MigrationReport report;
  EXPECT_EQ(migrate_sqlite_to_postgres(sqlite_path, location(), false, &report).code,
            StatusCode::busy);
  live.value->reset();
  EXPECT_EQ(migrate_sqlite_to_postgres(sqlite_path, sqlite_path, false, &report).code,
            StatusCode::invalid);
  EXPECT_EQ(
      migrate_sqlite_to_postgres((dir() / "none.db").string(), location(), false, &report).code,
      StatusCode::not_found);
  EXPECT_EQ(raw()->scalar("SELECT count(*) FROM pg_tables WHERE schemaname = current_schema()"), 0)
      << "a refused migration writes nothing";
}

}  // namespace
}  // namespace magcal::storage::testing
