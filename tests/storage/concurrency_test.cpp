// Concurrency and durability: many writers, group commit, reopen, busy mapping, backup.
#include <algorithm>
#include <atomic>
#include <limits>
#include <set>
#include <thread>

#include "storage_test_support.hpp"

namespace magcal::storage::testing {
namespace {

using ConcurrencyTest = StorageTest;
using SqliteConcurrencyTest = SqliteTest;

constexpr int kThreads = 8;
constexpr int kPerThread = 25;

TEST_P(ConcurrencyTest, EightThreadsInsertAllPresentIdsUniqueAndGroupCommitGroups) {
  auto db = open_db();
  ASSERT_TRUE(db);
  std::vector<std::vector<int64_t>> ids(kThreads);
  std::vector<std::thread> threads;
  for (int t = 0; t < kThreads; ++t) {
    threads.emplace_back([&, t] {
      for (int i = 0; i < kPerThread; ++i) {
        Result<BatchRef> ref = db->insert_batch(make_batch("dev-" + std::to_string(t), i + 1, 1000),
                                                make_calibration(true));
        if (ref.ok()) ids[t].push_back(ref.value->batch_id);
      }
    });
  }
  for (std::thread& thread : threads) thread.join();
  std::set<int64_t> unique;
  for (const auto& list : ids) {
    EXPECT_EQ(list.size(), static_cast<size_t>(kPerThread));
    unique.insert(list.begin(), list.end());
  }
  EXPECT_EQ(unique.size(), static_cast<size_t>(kThreads * kPerThread));
  for (int t = 0; t < kThreads; ++t) {
    Result<Page> page = db->history("dev-" + std::to_string(t), 1000, std::nullopt);
    EXPECT_EQ(page.value->items.size(), static_cast<size_t>(kPerThread));
  }
  const StorageStats stats = db->stats();
  EXPECT_EQ(stats.write_requests, static_cast<uint64_t>(kThreads * kPerThread));
  EXPECT_EQ(stats.write_requests_failed, 0u);
  // With 8 callers blocked on fsync-bound commits, requests queue up behind each COMMIT and are
  // carried by the next transaction: strictly fewer transactions than requests.
  EXPECT_LT(stats.transactions, stats.write_requests);
  EXPECT_GT(stats.max_group_size, 1u);
  EXPECT_LE(stats.max_group_size, static_cast<uint64_t>(kThreads));
  EXPECT_TRUE(db->verify().ok());
}

// BatchRef::current stays exact when writers race for one device: on PostgreSQL also across two
// Database instances (two replicas) writing the same device. A device's batch ids are in the
// order its batches were stored, so a batch became current exactly when it is accepted and no
// accepted batch with a smaller id was recorded later.
TEST_P(ConcurrencyTest, CurrentFlagIsExactUnderConcurrentWritersOfOneDevice) {
  auto db = open_db();
  ASSERT_TRUE(db);
  std::unique_ptr<Database> second = is_sqlite() ? nullptr : open_db();
  struct Stored {
    int64_t batch_id;
    int64_t recorded_at_us;
    bool accepted;
    bool current;
  };
  std::vector<std::vector<Stored>> stored(kThreads);
  std::vector<std::thread> threads;
  for (int t = 0; t < kThreads; ++t) {
    threads.emplace_back([&, t] {
      Database& target = (second && t % 2 == 1) ? *second : *db;
      uint32_t state = 12345u + static_cast<uint32_t>(t);
      for (int i = 0; i < kPerThread; ++i) {
        state = state * 1664525u + 1013904223u;
        const int64_t recorded_at_us = static_cast<int64_t>(state >> 8) % 1000;  // many ties
        const bool accepted = (state >> 4) % 5 != 0;
        Result<BatchRef> ref =
            target.insert_batch(make_batch("shared", recorded_at_us), make_calibration(accepted));
        if (ref.ok())
          stored[t].push_back({ref.value->batch_id, recorded_at_us, accepted, ref.value->current});
      }
    });
  }
  for (std::thread& thread : threads) thread.join();
  std::vector<Stored> all;
  for (const auto& list : stored) all.insert(all.end(), list.begin(), list.end());
  ASSERT_EQ(all.size(), static_cast<size_t>(kThreads * kPerThread));
  std::sort(all.begin(), all.end(),
            [](const Stored& a, const Stored& b) { return a.batch_id < b.batch_id; });
  int64_t latest_accepted = std::numeric_limits<int64_t>::min();
  int currents = 0;
  for (const Stored& s : all) {
    const bool expected = s.accepted && s.recorded_at_us >= latest_accepted;
    EXPECT_EQ(s.current, expected) << "batch " << s.batch_id << " recorded at " << s.recorded_at_us
                                   << ", latest before " << latest_accepted;
    if (s.accepted) latest_accepted = std::max(latest_accepted, s.recorded_at_us);
    currents += s.current ? 1 : 0;
  }
  EXPECT_GT(currents, 1);  // the check above saw both answers
  EXPECT_LT(currents, kThreads * kPerThread);
}

TEST_P(ConcurrencyTest, AFailingRequestInAGroupFailsAlone) {
  OpenOptions options;
  auto db = open_db(options);
  ASSERT_TRUE(db);
  std::atomic<int> ok{0}, refused{0};
  std::vector<std::thread> threads;
  for (int t = 0; t < kThreads; ++t) {
    threads.emplace_back([&, t] {
      for (int i = 0; i < 10; ++i) {
        NewCalibration calibration = make_calibration(true);
        const bool poison = (t + i) % 3 == 0;
        if (poison) calibration.reasons_json = "{broken";
        Result<BatchRef> ref = db->insert_batch(
            make_batch(std::string("dev-").append(std::to_string(t)), i + 1), calibration);
        (ref.ok() ? ok : refused)++;
        if (ref.ok() == poison)
          ADD_FAILURE() << "request " << t << "/" << i << ": " << ref.status.message;
      }
    });
  }
  for (std::thread& thread : threads) thread.join();
  EXPECT_EQ(raw()->scalar("SELECT count(*) FROM batches"), ok.load());
  EXPECT_GT(refused.load(), 0);
  EXPECT_TRUE(db->verify().ok());
}

// Continuous writes never leave the WAL fully copied back by themselves, so it only restarts
// because the writer takes part (storage/src/checkpointer.hpp). Thresholds shrunk to 64 frames
// (writer helps from 256, hard cap 1,024) and ~10,000 frames written: without the restart the WAL
// file would hold them all.
TEST_F(SqliteConcurrencyTest, ContinuousWritesKeepTheWalBounded) {
  constexpr int kBackgroundFrames = 64;
  constexpr int kHardCapFrames = 16 * kBackgroundFrames;
  constexpr int kWriters = 8;
  constexpr int kBatchesPerWriter = 160;             // 1,000 samples: 24 KB, ~7 frames per batch
  constexpr std::uintmax_t kFrameBytes = 4096 + 24;  // page + WAL frame header
  constexpr std::uintmax_t kWalHeaderBytes = 32;
  OpenOptions options;
  options.wal_checkpoint_frames = kBackgroundFrames;
  auto db = open_db(options);
  ASSERT_TRUE(db);
  std::atomic<int> stored{0};
  std::vector<std::thread> threads;
  for (int t = 0; t < kWriters; ++t) {
    threads.emplace_back([&, t] {
      for (int i = 0; i < kBatchesPerWriter; ++i) {
        if (db->insert_batch(make_batch("wal-" + std::to_string(t), i + 1, 1000),
                             make_calibration(true))
                .ok())
          ++stored;
      }
    });
  }
  for (std::thread& thread : threads) thread.join();
  ASSERT_EQ(stored.load(), kWriters * kBatchesPerWriter);
  const std::uintmax_t database_bytes = std::filesystem::file_size(db_path());
  const std::uintmax_t wal_frames =
      (std::filesystem::file_size(db_path() + "-wal") - kWalHeaderBytes) / kFrameBytes;
  // The data really went through the WAL many times over ...
  ASSERT_GT(database_bytes / 4096, static_cast<std::uintmax_t>(4 * kHardCapFrames));
  // ... yet the file never grew past the hard cap plus the last group's transaction (at most
  // max_group_commit batches of ~8 frames).
  EXPECT_LE(wal_frames, static_cast<std::uintmax_t>(kHardCapFrames + 64 * 8))
      << "WAL of " << wal_frames << " frames";
  EXPECT_GT(db->stats().checkpoints, 0u);
  EXPECT_TRUE(db->verify().ok());
}

TEST_P(ConcurrencyTest, ReopenKeepsEverything) {
  std::vector<int64_t> ids;
  {
    auto db = open_db();
    ASSERT_TRUE(db);
    for (int i = 0; i < 20; ++i) {
      ids.push_back(db->insert_batch(make_batch("dev", 100 + i, 50), make_calibration(i % 4 != 0))
                        .value->batch_id);
    }
    ASSERT_TRUE(db->put_suit({"suit", {{"dev", "left_forearm"}, {"other", ""}}, 0}).ok());
  }
  if (is_sqlite()) {
    EXPECT_FALSE(std::filesystem::exists(db_path() + "-wal") &&
                 std::filesystem::file_size(db_path() + "-wal") > 0)
        << "close should checkpoint(TRUNCATE) the WAL";
  }
  auto db = open_db();
  ASSERT_TRUE(db);
  Result<Page> page = db->history("dev", 100, std::nullopt);
  ASSERT_EQ(page.value->items.size(), ids.size());
  for (size_t i = 0; i < ids.size(); ++i) {
    EXPECT_EQ(page.value->items[i].batch_id, ids[ids.size() - 1 - i]);
  }
  EXPECT_EQ(db->current_calibration("dev").value->batch_id, ids.back());
  EXPECT_EQ(db->batch_samples("dev", ids[3]).value->samples, make_batch("dev", 0, 50).samples);
  EXPECT_EQ(db->get_suit("suit").value->members.size(), 2u);
  // New ids continue after the old ones.
  EXPECT_GT(db->insert_batch(make_batch("dev", 1), make_calibration(true)).value->batch_id,
            ids.back());
  EXPECT_TRUE(db->verify().ok());
}

TEST_P(ConcurrencyTest, WriterLockedByAnotherConnectionGivesBusyThenRecovers) {
  OpenOptions options;
  options.busy_timeout_ms = 100;
  auto db = open_db(options);
  ASSERT_TRUE(db);
  // Another process holding the write lock (PostgreSQL: a lock on the table uploads write,
  // which still lets readers read).
  std::unique_ptr<RawBackend> other = raw();
  ASSERT_TRUE(
      other->exec(is_sqlite() ? "BEGIN IMMEDIATE" : "BEGIN; LOCK TABLE devices IN EXCLUSIVE MODE"));
  Result<BatchRef> blocked = db->insert_batch(make_batch("dev", 1), make_calibration(true));
  EXPECT_EQ(blocked.status.code, StatusCode::busy) << blocked.status.message;
  EXPECT_TRUE(db->history("dev", 10, std::nullopt).ok());  // readers are not blocked by writers
  ASSERT_TRUE(other->exec("COMMIT"));
  EXPECT_TRUE(db->insert_batch(make_batch("dev", 1), make_calibration(true)).ok());
}

TEST_P(ConcurrencyTest, ManyReadersAndWritersAtOnce) {
  OpenOptions options;
  options.reader_connections = 2;
  auto db = open_db(options);
  ASSERT_TRUE(db);
  std::atomic<bool> stop{false};
  std::atomic<int> read_failures{0};
  std::vector<std::thread> readers;
  for (int r = 0; r < 6; ++r) {  // more readers than pooled connections: they must take turns
    readers.emplace_back([&] {
      while (!stop) {
        if (!db->devices(10, std::nullopt).ok() || !db->history("dev-0", 10, std::nullopt).ok())
          ++read_failures;
        Result<CalibrationRow> current = db->current_calibration("dev-0", 5, TimePolicy::nearest);
        if (!current.ok() && current.status.code != StatusCode::not_found) ++read_failures;
      }
    });
  }
  std::vector<std::thread> writers;
  for (int t = 0; t < 4; ++t) {
    writers.emplace_back([&, t] {
      for (int i = 0; i < 20; ++i) {
        EXPECT_TRUE(
            db->insert_batch(make_batch("dev-" + std::to_string(t), i), make_calibration(true))
                .ok());
      }
    });
  }
  for (std::thread& thread : writers) thread.join();
  stop = true;
  for (std::thread& thread : readers) thread.join();
  EXPECT_EQ(read_failures.load(), 0);
  EXPECT_EQ(db->devices(10, std::nullopt).value->items.size(), 4u);
}

TEST_F(SqliteConcurrencyTest, BackupWhileWritingOpensCleanWithEveryAcknowledgedUpload) {
  auto db = open_db();
  ASSERT_TRUE(db);
  std::atomic<int> acknowledged{0};
  for (int i = 0; i < 20; ++i) {
    ASSERT_TRUE(db->insert_batch(make_batch("dev", i, 500), make_calibration(true)).ok());
    ++acknowledged;
  }
  std::atomic<bool> stop{false};
  std::thread writer([&] {
    for (int i = 0; !stop; ++i) {
      if (db->insert_batch(make_batch("dev", 1000 + i, 500), make_calibration(true)).ok())
        ++acknowledged;
    }
  });
  while (acknowledged < 30) std::this_thread::yield();
  const int acknowledged_before_backup = acknowledged.load();
  const std::string copy = (dir() / "backups" / "copy.db").string();
  std::filesystem::create_directories(dir() / "backups");
  Status backed_up = db->backup_to(copy);
  // A second backup of the same file from "another process" (a separate connection path).
  const std::string copy2 = (dir() / "backups" / "copy2.db").string();
  Status backed_up_file = backup_file(db_path(), copy2);
  stop = true;
  writer.join();
  ASSERT_TRUE(backed_up.ok()) << backed_up.message;
  ASSERT_TRUE(backed_up_file.ok()) << backed_up_file.message;
  EXPECT_FALSE(std::filesystem::exists(copy + ".partial"));

  for (const std::string& path : {copy, copy2}) {
    Result<std::unique_ptr<Database>> restored = Database::open({.path = path});
    ASSERT_TRUE(restored.ok()) << restored.status.message;
    EXPECT_TRUE((*restored.value)->verify().ok());
    Result<Page> page = (*restored.value)->history("dev", 1000, std::nullopt);
    EXPECT_GE(page.value->items.size(), static_cast<size_t>(acknowledged_before_backup));
    EXPECT_LE(page.value->items.size(), static_cast<size_t>(acknowledged.load()));
  }
  EXPECT_EQ(backup_file((dir() / "missing.db").string(), copy).code, StatusCode::not_found);
  EXPECT_EQ(backup_file(db_path(), db_path()).code, StatusCode::invalid);
}

MAGCAL_BOTH_BACKENDS(ConcurrencyTest);

}  // namespace
}  // namespace magcal::storage::testing
