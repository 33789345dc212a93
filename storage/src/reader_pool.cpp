// reader_pool.cpp — see reader_pool.hpp.
#include "reader_pool.hpp"

#include <algorithm>

#include "schema.hpp"

namespace magcal::storage::detail {

ReaderPool::ReaderPool(std::string path, int busy_timeout_ms, int size)
    : path_(std::move(path)), busy_timeout_ms_(busy_timeout_ms), size_(std::max(1, size)) {
  idle_.resize(static_cast<size_t>(size_));
}

Status ReaderPool::open_all() {
  std::lock_guard lock(mutex_);
  for (std::unique_ptr<Connection>& slot : idle_) {
    Result<std::unique_ptr<Connection>> opened = open_one();
    if (!opened.ok()) return opened.status;
    slot = std::move(*opened.value);
  }
  return {};
}

void ReaderPool::close_all() {
  std::lock_guard lock(mutex_);
  for (std::unique_ptr<Connection>& slot : idle_) slot.reset();
}

Result<std::unique_ptr<Connection>> ReaderPool::open_one() const {
  Result<std::unique_ptr<Connection>> opened =
      Connection::open(path_, SQLITE_OPEN_READONLY, busy_timeout_ms_);
  if (!opened.ok()) return opened;
  Status status = configure_connection(**opened.value);
  if (!status.ok()) return {status, std::nullopt};
  return opened;
}

Status ReaderPool::checkout(std::unique_ptr<Connection>& connection) {
  {
    std::unique_lock lock(mutex_);
    available_.wait(lock, [this] { return !idle_.empty(); });
    connection = std::move(idle_.back());
    idle_.pop_back();
  }
  if (connection) return {};
  Result<std::unique_ptr<Connection>> opened = open_one();  // outside the lock: opening is slow
  if (!opened.ok()) return opened.status;
  connection = std::move(*opened.value);
  return {};
}

void ReaderPool::checkin(std::unique_ptr<Connection> connection, const Status& status) {
  if (connection && sqlite3_get_autocommit(connection->handle()) == 0) {
    connection->run(Sql::rollback, "end read transaction");  // never leave a snapshot pinned
  }
  if (needs_reopen(status)) connection.reset();
  {
    std::lock_guard lock(mutex_);
    idle_.push_back(std::move(connection));
  }
  available_.notify_one();
}

}  // namespace magcal::storage::detail
