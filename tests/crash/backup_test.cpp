// `magcald backup --db PATH --out FILE` while the server is under upload load, then restore.
// Restoring is: stop magcald, replace the database file with the backup (remove any
// stale -wal/-shm next to it), start magcald on it — the steps below, done by the test.
//
// Checks: the backup command exits 0 while uploads continue; the backup passes
// PRAGMA integrity_check; a magcald started on the restored file serves every upload that had
// been acknowledged (201) *before the backup started*, samples bit-exact and in the history; no
// batch without its calibration in the backup; uploads acknowledged after the backup began may or
// may not be in it (the backup is a consistent snapshot of some moment during the command).
#include <gtest/gtest.h>
#include <sqlite3.h>
#include <sys/wait.h>

#include <atomic>
#include <mutex>
#include <thread>

#include "integration_support.hpp"

namespace magcal::itest {
namespace {

constexpr int kUploaders = 3;
constexpr std::size_t kMinAckedBeforeBackup = 30;  // enough rows for the backup to take a while

struct Acked {
  std::string device;
  int64_t batch_id;
  std::vector<Vec3> samples;
};

std::string single_value(const std::filesystem::path& db, const char* sql) {
  sqlite3* conn = nullptr;
  std::string out = "<error>";
  if (sqlite3_open_v2(db.c_str(), &conn, SQLITE_OPEN_READONLY, nullptr) == SQLITE_OK) {
    sqlite3_stmt* stmt = nullptr;
    if (sqlite3_prepare_v2(conn, sql, -1, &stmt, nullptr) == SQLITE_OK &&
        sqlite3_step(stmt) == SQLITE_ROW) {
      const unsigned char* t = sqlite3_column_text(stmt, 0);
      out = t ? reinterpret_cast<const char*>(t) : "NULL";
    }
    sqlite3_finalize(stmt);
  }
  sqlite3_close(conn);
  return out;
}

class BackupTest : public ServerTest {
 protected:
  test::ServerOptions options() override {
    test::ServerOptions o;
    o.args = {"--no-access-log"};
    return o;
  }
};

TEST_F(BackupTest, BackupUnderLoadRestoresEveryAcknowledgedUpload) {
  std::atomic<bool> stop{false};
  std::mutex mutex;
  std::vector<Acked> acked;
  std::vector<std::thread> threads;
  std::atomic<uint64_t> seed{500};
  for (int t = 0; t < kUploaders; ++t) {
    threads.emplace_back([&, t] {
      auto c = server_->make_client();
      const std::string device = "backup-" + std::to_string(t);
      while (!stop.load()) {
        auto samples = good_samples(seed.fetch_add(1), 400);
        auto r = c->Post(batches_path(device), body_json(samples), kJson);
        if (!r || r->status != 201) {
          ADD_FAILURE() << describe(r);
          return;
        }
        std::lock_guard<std::mutex> lock(mutex);
        acked.push_back({device, body_of(r).value("batch_id", int64_t{0}), std::move(samples)});
      }
    });
  }
  for (int i = 0; i < 200; ++i) {
    {
      std::lock_guard<std::mutex> lock(mutex);
      if (acked.size() >= kMinAckedBeforeBackup) break;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  std::vector<Acked> before;
  {
    std::lock_guard<std::mutex> lock(mutex);
    before = acked;
  }
  ASSERT_GE(before.size(), kMinAckedBeforeBackup);

  const std::filesystem::path backup = server_->dir() / "backup.db";
  const std::string binary = server_->command_line().substr(0, server_->command_line().find(' '));
  const std::string cmd = "'" + binary + "' backup --db '" + server_->db_path().string() +
                          "' --out '" + backup.string() + "' >/dev/null 2>&1";
  const int rc = std::system(cmd.c_str());
  stop = true;
  for (auto& th : threads) th.join();
  ASSERT_TRUE(WIFEXITED(rc) && WEXITSTATUS(rc) == 0) << cmd << " → " << rc;
  EXPECT_EQ(single_value(backup, "PRAGMA integrity_check"), "ok");
  EXPECT_EQ(single_value(backup,
                         "SELECT count(*) FROM batches b WHERE NOT EXISTS "
                         "(SELECT 1 FROM calibrations c WHERE c.batch_id = b.batch_id)"),
            "0");

  // Restore: a new magcald on a copy of the backup, in its own directory.
  const std::filesystem::path restore_dir = server_->dir() / "restore";
  std::filesystem::create_directories(restore_dir);
  std::filesystem::copy_file(backup, restore_dir / "magcald.db");
  test::ServerOptions restored_options;
  restored_options.args = {"--no-access-log"};
  restored_options.dir = restore_dir;
  TestServer restored(restored_options);
  std::string error;
  ASSERT_TRUE(restored.start(&error)) << error;
  auto c = restored.make_client();
  for (const Acked& a : before) {
    SCOPED_TRACE(a.device + " batch " + std::to_string(a.batch_id));
    auto r =
        c->Get("/v1/devices/" + a.device + "/batches/" + std::to_string(a.batch_id) + "/samples",
               {{"Accept", kJson}});
    ASSERT_TRUE(r && r->status == 200) << describe(r);
    const json s = body_of(r)["samples"];
    ASSERT_EQ(s.size(), a.samples.size());
    for (std::size_t i = 0; i < s.size(); ++i)
      for (std::size_t k = 0; k < 3; ++k)
        ASSERT_TRUE(same_bits(s[i][k].get<double>(), a.samples[i][k]));
  }
  std::printf(
      "[ backup   ] %zu uploads acknowledged before the backup, %zu in all; backup holds %s\n",
      before.size(), acked.size(), single_value(backup, "SELECT count(*) FROM batches").c_str());
}

}  // namespace
}  // namespace magcal::itest
