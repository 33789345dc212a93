// checkpointer.cpp — see checkpointer.hpp.
#include "checkpointer.hpp"

#include <algorithm>

#include "schema.hpp"

namespace magcal::storage::detail {

CheckpointPolicy CheckpointPolicy::every(int background_frames) {
  const int b = std::max(8, background_frames);
  return {b, 4 * b, std::max(1, b / 64), 16 * b};
}

Checkpointer::Checkpointer(std::string path, int busy_timeout_ms, CheckpointPolicy policy)
    : path_(std::move(path)),
      busy_timeout_ms_(busy_timeout_ms),
      policy_(policy),
      thread_([this] { run(); }) {}

Checkpointer::~Checkpointer() { stop(); }

void Checkpointer::attach(Connection& writer) {
  sqlite3_wal_hook(writer.handle(), &Checkpointer::on_commit, this);
}

void Checkpointer::stop() {
  {
    std::lock_guard lock(mutex_);
    stopping_ = true;
  }
  wake_.notify_one();
  if (thread_.joinable()) thread_.join();
  connection_.reset();
}

int Checkpointer::on_commit(void* self_ptr, sqlite3* db, const char* schema, int wal_frames) {
  auto* self = static_cast<Checkpointer*>(self_ptr);
  self->note_wal_length(wal_frames);
  if (self->should_checkpoint_inline(wal_frames)) {
    // SQLite lets one checkpoint run at a time and a PASSIVE one that finds another running
    // does nothing. Below the hard cap that is fine (the next commit tries again, with even less
    // left); at the cap the writer waits for the background pass so the cap holds.
    std::unique_lock pass(self->pass_mutex_, std::defer_lock);
    if (wal_frames >= self->policy_.hard_cap_frames)
      pass.lock();
    else if (!pass.try_lock())
      return SQLITE_OK;
    // Errors are not the commit's (it is durable already): ignore; the next commit retries.
    sqlite3_wal_checkpoint_v2(db, schema, SQLITE_CHECKPOINT_PASSIVE, nullptr, nullptr);
  } else {
    self->request(wal_frames);
  }
  return SQLITE_OK;
}

void Checkpointer::note_wal_length(int wal_frames) {
  if (wal_frames < last_wal_frames_) {  // the WAL restarted
    wal_generation_.fetch_add(1);
    requested_at_frames_ = 0;
  }
  last_wal_frames_ = wal_frames;
}

bool Checkpointer::should_checkpoint_inline(int wal_frames) const {
  if (wal_frames < policy_.writer_frames) return false;
  if (wal_frames >= policy_.hard_cap_frames) return true;
  const uint64_t last = backfilled_.load();
  if (static_cast<uint32_t>(last >> 32) != wal_generation_.load()) return false;
  const int backfilled = std::min(wal_frames, static_cast<int>(last & 0xffffffffu));
  return wal_frames - backfilled <= policy_.inline_max_backlog;
}

void Checkpointer::request(int wal_frames) {
  // Below writer_frames: one pass per background_frames of growth. Past it: a pass after every
  // commit (the chase), each copying what the previous one left.
  const bool chasing = wal_frames >= policy_.writer_frames;
  if (!chasing && wal_frames - requested_at_frames_ < policy_.background_frames) return;
  requested_at_frames_ = wal_frames;
  {
    std::lock_guard lock(mutex_);
    requested_ = true;
  }
  wake_.notify_one();
}

void Checkpointer::run() {
  for (;;) {
    {
      std::unique_lock lock(mutex_);
      wake_.wait(lock, [this] { return stopping_ || requested_; });
      if (stopping_) return;
      requested_ = false;
    }
    checkpoint_once();
  }
}

void Checkpointer::checkpoint_once() {
  if (!connection_) {
    Result<std::unique_ptr<Connection>> opened =
        Connection::open(path_, SQLITE_OPEN_READWRITE, busy_timeout_ms_);
    if (!opened.ok() || !configure_connection(**opened.value).ok()) return;  // retry next time
    connection_ = std::move(*opened.value);
  }
  std::lock_guard pass(pass_mutex_);
  const uint64_t generation = wal_generation_.load();
  int wal_frames = 0;
  int copied_frames = 0;
  const int rc = sqlite3_wal_checkpoint_v2(connection_->handle(), "main", SQLITE_CHECKPOINT_PASSIVE,
                                           &wal_frames, &copied_frames);
  if (rc == SQLITE_OK) {
    ++checkpoints_;
    backfilled_.store(generation << 32 | static_cast<uint32_t>(std::max(0, copied_frames)));
  } else if (needs_reopen(status_from_sqlite(connection_->handle(), rc, "checkpoint"))) {
    connection_.reset();  // e.g. the file became read-only: reopen on the next request
  }
}

}  // namespace magcal::storage::detail
