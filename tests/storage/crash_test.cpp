// Process-level crash safety of the storage layer: a child process uploads from 4 threads and
// reports each acknowledged batch id through a pipe; the parent SIGKILLs it at a random moment,
// reopens the file and checks that every acknowledged batch is there with its calibration and
// bit-exact samples, and that the file passes verify() (integrity_check, foreign keys, no batch
// without its calibration). Repeated for several rounds on the same file.
//
// The fork happens while this test process has no other threads (no Database is open), so the
// child starts clean.
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <random>
#include <thread>

#include "storage_test_support.hpp"

namespace magcal::storage::testing {
namespace {

// SIGKILL rounds per backend: on PostgreSQL at least 10 (the replica acknowledges only after a
// COMMIT the server made durable; the server itself survives the kill of its client).
constexpr int kSqliteRounds = 6;
constexpr int kPostgresRounds = 10;
constexpr int kChildThreads = 4;
constexpr int kSamples = 300;

NewBatch crash_batch(int thread, int64_t sequence) {
  NewBatch batch = make_batch("crash-" + std::to_string(thread), sequence, kSamples);
  for (Sample& sample : batch.samples) sample[2] = static_cast<double>(sequence) * 1e-3;
  return batch;
}

[[noreturn]] void run_child(const std::string& path, int write_fd, int round) {
  OpenOptions options;
  options.path = path;
  Result<std::unique_ptr<Database>> opened = Database::open(options);
  if (!opened.ok()) _exit(3);
  Database& db = **opened.value;
  std::vector<std::thread> threads;
  for (int t = 0; t < kChildThreads; ++t) {
    threads.emplace_back([&, t] {
      for (int64_t i = 1;; ++i) {
        const int64_t sequence = round * 1'000'000 + i;
        Result<BatchRef> ref = db.insert_batch(crash_batch(t, sequence), make_calibration(true));
        if (!ref.ok()) _exit(4);
        const int64_t record[3] = {ref.value->batch_id, t, sequence};
        if (write(write_fd, record, sizeof record) != sizeof record) _exit(5);
      }
    });
  }
  for (std::thread& thread : threads) thread.join();
  _exit(0);
}

using CrashTest = StorageTest;
using SqliteCrashTest = SqliteTest;

TEST_P(CrashTest, SigkillNeverLosesAnAcknowledgedUpload) {
  {
    auto db = open_db();
    ASSERT_TRUE(db);
  }  // create the file / schema up front
  const int kRounds = is_sqlite() ? kSqliteRounds : kPostgresRounds;
  std::mt19937 random(12345);
  std::uniform_int_distribution<int> kill_after_ms(30, 250);
  std::vector<std::array<int64_t, 3>> acknowledged;
  for (int round = 0; round < kRounds; ++round) {
    int fds[2];
    ASSERT_EQ(pipe(fds), 0);
    const pid_t child = fork();
    ASSERT_GE(child, 0);
    if (child == 0) {
      close(fds[0]);
      run_child(location(), fds[1], round);
    }
    close(fds[1]);
    // Kill at a random moment once uploads are flowing (a slow start, e.g. under a sanitizer,
    // must not turn the round into a kill before the first upload).
    std::array<int64_t, 3> record;
    if (read(fds[0], record.data(), sizeof record) == sizeof record) acknowledged.push_back(record);
    std::this_thread::sleep_for(std::chrono::milliseconds(kill_after_ms(random)));
    kill(child, SIGKILL);
    int wait_status = 0;
    waitpid(child, &wait_status, 0);
    EXPECT_TRUE(WIFSIGNALED(wait_status)) << "child exited early with " << WEXITSTATUS(wait_status);
    while (read(fds[0], record.data(), sizeof record) == sizeof record)
      acknowledged.push_back(record);
    close(fds[0]);

    auto db = open_db();  // recovery happens here
    ASSERT_TRUE(db);
    ASSERT_TRUE(db->verify().ok()) << db->verify().message;
    for (const auto& [batch_id, thread, sequence] : acknowledged) {
      const std::string device = "crash-" + std::to_string(thread);
      Result<BatchSamples> samples = db->batch_samples(device, batch_id);
      ASSERT_TRUE(samples.ok()) << "acknowledged batch " << batch_id << " lost in round " << round;
      ASSERT_EQ(samples.value->samples, crash_batch(static_cast<int>(thread), sequence).samples);
    }
  }
  EXPECT_GT(acknowledged.size(), static_cast<size_t>(kRounds));  // the child did get work done
}

// `magcald backup` runs in its own process while the server writes: back up while a child
// process uploads, then check the copy is clean and holds everything acknowledged before the
// backup began.
TEST_F(SqliteCrashTest, BackupFileWhileAnotherProcessWrites) {
  {
    auto db = open_db();
    ASSERT_TRUE(db);
  }
  int fds[2];
  ASSERT_EQ(pipe(fds), 0);
  const pid_t child = fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    close(fds[0]);
    run_child(db_path(), fds[1], 0);
  }
  close(fds[1]);
  std::vector<std::array<int64_t, 3>> before_backup;
  std::array<int64_t, 3> record;
  while (before_backup.size() < 40 && read(fds[0], record.data(), sizeof record) == sizeof record) {
    before_backup.push_back(record);
  }
  const std::string copy = (dir() / "copy.db").string();
  const Status backed_up = backup_file(db_path(), copy);
  size_t after_backup = 0;
  for (; after_backup < 10 && read(fds[0], record.data(), sizeof record) == sizeof record;)
    ++after_backup;
  kill(child, SIGKILL);
  waitpid(child, nullptr, 0);
  close(fds[0]);
  ASSERT_TRUE(backed_up.ok()) << backed_up.message;
  EXPECT_EQ(after_backup, 10u) << "the writing process kept working through the backup";

  Result<std::unique_ptr<Database>> restored = Database::open({.path = copy});
  ASSERT_TRUE(restored.ok()) << restored.status.message;
  EXPECT_TRUE((*restored.value)->verify().ok());
  for (const auto& [batch_id, thread, sequence] : before_backup) {
    Result<BatchSamples> samples =
        (*restored.value)->batch_samples("crash-" + std::to_string(thread), batch_id);
    ASSERT_TRUE(samples.ok()) << "batch " << batch_id << " missing from the backup";
    EXPECT_EQ(samples.value->samples, crash_batch(static_cast<int>(thread), sequence).samples);
  }
}

MAGCAL_BOTH_BACKENDS(CrashTest);

}  // namespace
}  // namespace magcal::storage::testing
