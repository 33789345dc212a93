// checkpointer.hpp — WAL checkpoints off the writer's critical path (internal).
//
// With SQLite's automatic checkpoint, the connection whose COMMIT pushes the WAL past the
// threshold copies the WAL back into the database and fsyncs it before that COMMIT returns — the
// writer thread stalls for tens of milliseconds every few hundred uploads, and every request
// queued behind it waits too (bench/README.md has the figures).
//
// So the writer connection gets a WAL hook instead: after each commit it reports the WAL size
// here, and every CheckpointPolicy::background_frames of WAL growth this thread runs a PASSIVE
// checkpoint on its own connection (synchronous=FULL, so the database file is fsynced). A PASSIVE
// checkpoint takes no lock the writer needs: the writer keeps appending to the WAL meanwhile.
//
// A PASSIVE checkpoint copies frames but never restarts the WAL: the WAL only starts again from
// its beginning when a write transaction begins while every frame is already copied back. Under
// continuous uploads that moment never comes by itself, so once the WAL is long
// (CheckpointPolicy::writer_frames) the writer takes part:
//   - the background thread chases (a pass after every commit) so that few frames are left;
//   - the writer's hook checkpoints inline as soon as at most inline_max_backlog frames are left
//     to copy: a short copy and fsync on the writer, and the next transaction restarts the WAL;
//   - at hard_cap_frames it checkpoints inline whatever is left (readers that pin old snapshots,
//     or a disk slower than the uploads): the WAL never grows past that.
// Why these steps and thresholds (measured with bench_load): bench/README.md.
#pragma once

#include <atomic>
#include <condition_variable>
#include <memory>
#include <mutex>
#include <string>
#include <thread>

#include "sqlite_connection.hpp"

namespace magcal::storage::detail {

// WAL lengths (in frames) at which each step above starts; all follow from the background
// interval (OpenOptions::wal_checkpoint_frames, 1,024 frames = 4 MiB by default, and why) so
// tests can shrink them together.
struct CheckpointPolicy {
  int background_frames;   // WAL growth that wakes the background checkpoint
  int writer_frames;       // WAL length from which the writer helps the WAL restart (4×: 16 MiB)
  int inline_max_backlog;  // frames left to copy that the writer checkpoints inline (1/64:
                           // 64 KiB; measured ≤ 5 ms on the writer, vs 5–87 ms at 1/8)
  int hard_cap_frames;     // WAL length at which the writer checkpoints inline regardless (16×:
                           // 64 MiB — also what a reader may have to search in the WAL index)

  static CheckpointPolicy every(int background_frames);
};

class Checkpointer {
 public:
  Checkpointer(std::string path, int busy_timeout_ms, CheckpointPolicy policy);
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
  // Writer thread (the hook), every commit: notices a WAL restart (a shorter WAL than last time).
  void note_wal_length(int wal_frames);
  // Writer thread (the hook): whether this commit should checkpoint inline.
  bool should_checkpoint_inline(int wal_frames) const;
  void request(int wal_frames);
  void run();
  void checkpoint_once();

  const std::string path_;
  const int busy_timeout_ms_;
  const CheckpointPolicy policy_;
  // WAL size (frames) at the last request; touched only by the writer thread (in the hook).
  // Under steady load the WAL does not restart while a checkpoint runs, so without this every
  // commit past the threshold would ask for another (tiny, fsyncing) checkpoint.
  int requested_at_frames_ = 0;
  // Writer thread only: WAL length at the previous commit, and how often it restarted (seen as
  // a shorter WAL), so that a background result about an older WAL is not believed.
  int last_wal_frames_ = 0;
  std::atomic<uint32_t> wal_generation_{0};
  // Last background result: (WAL generation when the pass began) << 32 | frames copied back.
  std::atomic<uint64_t> backfilled_{0};
  // Held for every checkpoint call, background or inline (see on_commit).
  std::mutex pass_mutex_;
  std::unique_ptr<Connection> connection_;  // only touched by the thread
  std::mutex mutex_;
  std::condition_variable wake_;
  bool requested_ = false;
  bool stopping_ = false;
  std::atomic<uint64_t> checkpoints_{0};
  std::thread thread_;
};

}  // namespace magcal::storage::detail
