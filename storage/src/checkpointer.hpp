// checkpointer.hpp — WAL checkpoints off the writer's critical path (internal).
//
// With SQLite's automatic checkpoint, the connection whose COMMIT pushes the WAL past the
// threshold copies the WAL back into the database and fsyncs it before that COMMIT returns — the
// writer thread stalls for tens of milliseconds every few hundred uploads, and every request
// queued behind it waits too. Measured on the 2-core dev VM with 1,000-sample batches from 32
// threads: 1.3k inserts/s with auto-checkpoints vs 3.6k/s with none.
//
// So the writer connection gets a WAL hook instead: after each commit it reports the WAL size
// here, and when the WAL holds kCheckpointFrames frames this thread runs a PASSIVE checkpoint on
// its own connection (synchronous=FULL, so the database file is fsynced). A PASSIVE checkpoint
// takes no lock the writer needs: the writer keeps appending to the WAL meanwhile.
//
// If checkpoints cannot keep up (a WAL that passes kWriterCheckpointFrames), the writer hook
// checkpoints inline, as SQLite would have; that also lets the WAL restart from its beginning,
// bounding its size.
#pragma once

#include <atomic>
#include <condition_variable>
#include <memory>
#include <mutex>
#include <string>
#include <thread>

#include "sqlite_connection.hpp"

namespace magcal::storage::detail {

// 4,096 frames of 4 KiB pages = 16 MiB of WAL (~600 uploads of 1,000 samples) between
// checkpoints: pages rewritten by many transactions (index and table leaves) are copied once
// per checkpoint rather than once per 1,000 frames as with SQLite's default.
inline constexpr int kCheckpointFrames = 4096;
// Backstop: 64 MiB of WAL means the background checkpoint is falling behind; the writer then
// checkpoints inline (bounding the WAL and read cost of a long WAL).
inline constexpr int kWriterCheckpointFrames = 16384;

class Checkpointer {
 public:
  Checkpointer(std::string path, int busy_timeout_ms);
  ~Checkpointer();
  Checkpointer(const Checkpointer&) = delete;
  Checkpointer& operator=(const Checkpointer&) = delete;

  // Installs the WAL hook on the writer connection (again after every reopen).
  void attach(Connection& writer);
  // Stops the thread (an in-progress checkpoint finishes first) and closes its connection.
  void stop();
  uint64_t checkpoints() const { return checkpoints_.load(); }

 private:
  static int on_commit(void* self, sqlite3* db, const char* schema, int wal_frames);
  void request(int wal_frames);
  void run();
  void checkpoint_once();

  const std::string path_;
  const int busy_timeout_ms_;
  // WAL size (frames) at the last request; touched only by the writer thread (in the hook).
  // Under steady load the WAL does not restart while a checkpoint runs, so without this every
  // commit past the threshold would ask for another (tiny, fsyncing) checkpoint.
  int requested_at_frames_ = 0;
  std::unique_ptr<Connection> connection_;  // only touched by the thread
  std::mutex mutex_;
  std::condition_variable wake_;
  bool requested_ = false;
  bool stopping_ = false;
  std::atomic<uint64_t> checkpoints_{0};
  std::thread thread_;
};

}  // namespace magcal::storage::detail
