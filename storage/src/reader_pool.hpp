// reader_pool.hpp — a fixed pool of read-only connections, one thread per connection at a time.
//
// Readers are opened SQLITE_OPEN_READONLY: a reader can never write, whatever a bug asks of it.
// In WAL mode they never block the writer and the writer never blocks them. A connection whose
// query failed with read_only / io_error / corrupt is closed and reopened on its next checkout,
// so a reader recovers the same way the writer does.
#pragma once

#include <condition_variable>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "magcal/storage.hpp"
#include "sqlite_connection.hpp"

namespace magcal::storage::detail {

class ReaderPool {
 public:
  ReaderPool(std::string path, int busy_timeout_ms, int size);
  // Opens every connection now (so a bad file is reported by open, not by the first GET).
  Status open_all();
  void close_all();
  int size() const { return size_; }

  // Runs fn(Connection&) -> Status on a checked-out connection and returns its status.
  template <class Fn>
  Status with_connection(Fn&& fn) {
    std::unique_ptr<Connection> connection;
    Status status = checkout(connection);
    if (status.ok()) status = fn(*connection);
    checkin(std::move(connection), status);
    return status;
  }

 private:
  Status checkout(std::unique_ptr<Connection>& connection);
  void checkin(std::unique_ptr<Connection> connection, const Status& status);
  Result<std::unique_ptr<Connection>> open_one() const;

  const std::string path_;
  const int busy_timeout_ms_;
  const int size_;
  std::mutex mutex_;
  std::condition_variable available_;
  std::vector<std::unique_ptr<Connection>> idle_;  // nullptr = slot to (re)open
};

}  // namespace magcal::storage::detail
