// checkpointer.cpp — see checkpointer.hpp.
#include "checkpointer.hpp"

#include "schema.hpp"

namespace magcal::storage::detail {

Checkpointer::Checkpointer(std::string path, int busy_timeout_ms)
    : path_(std::move(path)), busy_timeout_ms_(busy_timeout_ms), thread_([this] { run(); }) {}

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

int Checkpointer::on_commit(void* self, sqlite3* db, const char* schema, int wal_frames) {
  if (wal_frames >= kWriterCheckpointFrames) {
    // Falling behind: checkpoint inline on the writer (errors are not the commit's: ignore).
    sqlite3_wal_checkpoint_v2(db, schema, SQLITE_CHECKPOINT_PASSIVE, nullptr, nullptr);
  } else {
    static_cast<Checkpointer*>(self)->request(wal_frames);
  }
  return SQLITE_OK;
}

void Checkpointer::request(int wal_frames) {
  if (wal_frames < requested_at_frames_) requested_at_frames_ = 0;  // the WAL restarted
  if (wal_frames - requested_at_frames_ < kCheckpointFrames) return;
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
  const int rc = sqlite3_wal_checkpoint_v2(connection_->handle(), "main",
                                           SQLITE_CHECKPOINT_PASSIVE, nullptr, nullptr);
  if (rc == SQLITE_OK) {
    ++checkpoints_;
  } else if (needs_reopen(status_from_sqlite(connection_->handle(), rc, "checkpoint"))) {
    connection_.reset();  // e.g. the file became read-only: reopen on the next request
  }
}

}  // namespace magcal::storage::detail
