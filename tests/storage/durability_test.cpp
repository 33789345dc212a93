// "Nothing is acknowledged before a durable commit", tested on every machine, root or not: the
// real storage code on a real SQLite file, with I/O faults injected below SQLite by a forwarding
// VFS (failing_vfs.hpp) instead of a full tmpfs or a failing disk.
//
//   * the writer connection runs with PRAGMA synchronous = FULL (and WAL): asked on the live
//     connection itself;
//   * every acknowledged insert has fsynced the WAL before insert_batch returned;
//   * a COMMIT whose WAL fsync fails acknowledges none of the requests it carried, alone or in a
//     group, and the next commit works again (the writer reopens its connection);
//   * a full disk (SQLITE_FULL from the WAL write) is read_only, refuses the upload, keeps reads
//     working and recovers once writes succeed again.
#include <atomic>
#include <thread>

#include "failing_vfs.hpp"
#include "storage_test_support.hpp"

namespace magcal::storage::testing {
namespace {

class DurabilityTest : public SqliteTest {
 protected:
  void SetUp() override {
    SqliteTest::SetUp();
    FailingVfs::install();
    ConnectionSpy::install();
  }
  void TearDown() override {
    ConnectionSpy::uninstall();
    FailingVfs::uninstall();
    SqliteTest::TearDown();
  }
};

size_t stored(Database& db, const std::string& device) {
  Result<Page> page = db.history(device, 1000, std::nullopt);
  EXPECT_TRUE(page.ok()) << page.status.message;
  return page.ok() ? page.value->items.size() : 0;
}

TEST_F(DurabilityTest, WriterConnectionIsSynchronousFullInWalMode) {
  auto db = open_db();
  ASSERT_TRUE(db);
  ASSERT_TRUE(db->insert_batch(make_batch("dev", 1), make_calibration(true)).ok());
  // The writer is idle now (its request has been answered) and the background checkpointer only
  // wakes after 1,024 new WAL frames, so asking their connections from this thread is safe.
  int writable = 0;
  for (sqlite3* connection : ConnectionSpy::live()) {
    if (sqlite3_db_readonly(connection, "main") != 0) continue;  // the reader pool
    ++writable;
    EXPECT_EQ(ConnectionSpy::query(connection, "PRAGMA synchronous"), "2")  // 2 = FULL
        << "a writable connection does not fsync its commits";
    EXPECT_EQ(ConnectionSpy::query(connection, "PRAGMA journal_mode"), "wal");
    EXPECT_EQ(ConnectionSpy::query(connection, "PRAGMA foreign_keys"), "1");
  }
  EXPECT_GE(writable, 1) << "no writable connection found (the writer's must be among them)";
}

TEST_F(DurabilityTest, EveryAcknowledgedInsertFsyncedTheWalFirst) {
  auto db = open_db();
  ASSERT_TRUE(db);
  for (int i = 0; i < 5; ++i) {
    const uint64_t before = FailingVfs::syncs(FileKind::wal);
    Result<BatchRef> ref = db->insert_batch(make_batch("dev", 10 + i), make_calibration(true));
    ASSERT_TRUE(ref.ok()) << ref.status.message;
    EXPECT_GT(FailingVfs::syncs(FileKind::wal), before)
        << "insert " << i << " was acknowledged without an fsync of the WAL";
  }
}

TEST_F(DurabilityTest, FailedWalFsyncIsNeverAcknowledgedAndTheNextCommitWorks) {
  auto db = open_db();
  ASSERT_TRUE(db);
  ASSERT_TRUE(db->insert_batch(make_batch("dev", 1), make_calibration(true)).ok());

  FailingVfs::fail_syncs(FileKind::wal, SQLITE_IOERR_FSYNC);
  Result<BatchRef> lost = db->insert_batch(make_batch("dev", 2), make_calibration(true));
  FailingVfs::clear();
  EXPECT_FALSE(lost.ok()) << "acknowledged although its COMMIT could not be made durable";
  EXPECT_FALSE(lost.value.has_value());
  EXPECT_EQ(lost.status.code, StatusCode::io_error) << lost.status.message;
  EXPECT_GE(FailingVfs::failed_calls(), 1u) << "the fault was never reached";
  EXPECT_GE(db->stats().transactions_failed, 1u);

  Result<BatchRef> after = db->insert_batch(make_batch("dev", 3), make_calibration(true));
  ASSERT_TRUE(after.ok()) << after.status.message;
  EXPECT_GE(db->stats().writer_reopens, 1u);
  EXPECT_EQ(stored(*db, "dev"), 2u) << "the batch whose commit failed must not be there";
  EXPECT_EQ(db->current_calibration("dev").value->batch_id, after.value->batch_id);
  EXPECT_TRUE(db->verify().ok());
}

// Requests that share a group transaction share its fate: with every WAL fsync failing, no
// caller of any group may be told ok; once fsync works again they all succeed.
TEST_F(DurabilityTest, AFailedCommitAcknowledgesNoRequestOfItsGroup) {
  auto db = open_db();
  ASSERT_TRUE(db);
  constexpr int kThreads = 8;
  std::atomic<int> acknowledged{0}, refused{0};
  FailingVfs::fail_syncs(FileKind::wal, SQLITE_IOERR_FSYNC);
  {
    std::vector<std::thread> threads;
    for (int t = 0; t < kThreads; ++t) {
      threads.emplace_back([&, t] {
        Result<BatchRef> r =
            db->insert_batch(make_batch("dev" + std::to_string(t), 1 + t), make_calibration(true));
        (r.ok() ? acknowledged : refused)++;
      });
    }
    for (std::thread& thread : threads) thread.join();
  }
  FailingVfs::clear();
  EXPECT_EQ(acknowledged.load(), 0);
  EXPECT_EQ(refused.load(), kThreads);
  for (int t = 0; t < kThreads; ++t) EXPECT_EQ(stored(*db, "dev" + std::to_string(t)), 0u);

  for (int t = 0; t < kThreads; ++t)
    ASSERT_TRUE(
        db->insert_batch(make_batch("dev" + std::to_string(t), 100 + t), make_calibration(true))
            .ok());
  for (int t = 0; t < kThreads; ++t) EXPECT_EQ(stored(*db, "dev" + std::to_string(t)), 1u);
  EXPECT_TRUE(db->verify().ok());
}

// The full-disk case without a tmpfs: the WAL write itself fails with SQLITE_FULL (what the unix
// VFS returns for ENOSPC).
TEST_F(DurabilityTest, FullDiskIsReadOnlyRefusesUploadsKeepsReadsAndRecovers) {
  auto db = open_db();
  ASSERT_TRUE(db);
  ASSERT_TRUE(db->insert_batch(make_batch("dev", 1, 1000), make_calibration(true)).ok());

  FailingVfs::fail_writes(FileKind::wal, SQLITE_FULL);
  Result<BatchRef> refused = db->insert_batch(make_batch("dev", 2, 1000), make_calibration(true));
  Result<std::vector<BatchRef>> suit_refused = db->insert_batches(
      {make_batch("a", 1), make_batch("b", 1)}, {make_calibration(true), make_calibration(true)});
  // Reads answer from what is stored while writes fail.
  EXPECT_TRUE(db->ping().ok());
  EXPECT_EQ(stored(*db, "dev"), 1u);
  FailingVfs::clear();

  EXPECT_FALSE(refused.ok());
  EXPECT_EQ(refused.status.code, StatusCode::read_only) << refused.status.message;
  EXPECT_NE(refused.status.message.find("full"), std::string::npos) << refused.status.message;
  EXPECT_FALSE(suit_refused.ok());
  EXPECT_EQ(stored(*db, "a") + stored(*db, "b"), 0u) << "a suit upload is all or nothing";

  ASSERT_TRUE(db->insert_batch(make_batch("dev", 3, 1000), make_calibration(true)).ok());
  EXPECT_EQ(stored(*db, "dev"), 2u);
  EXPECT_TRUE(db->verify().ok());
}

}  // namespace
}  // namespace magcal::storage::testing
