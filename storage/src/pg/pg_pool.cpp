// pg_pool.cpp — see pg_pool.hpp.
#include "pg/pg_pool.hpp"

#include <algorithm>

namespace magcal::storage::detail {

PgPool::PgPool(std::string conninfo, int size, int lock_timeout_ms, Setup setup)
    : conninfo_(std::move(conninfo)),
      size_(std::max(1, size)),
      lock_timeout_ms_(lock_timeout_ms),
      setup_(std::move(setup)) {
  idle_.resize(static_cast<size_t>(size_));
}

PgPool::~PgPool() { close(); }

void PgPool::discard_idle() { ++epoch_; }

void PgPool::close() {
  std::vector<Lease> closing;
  {
    std::lock_guard lock(mutex_);
    closed_ = true;
    closing.swap(idle_);
  }
  available_.notify_all();
}

Status PgPool::checkout(Lease& lease) {
  {
    std::unique_lock lock(mutex_);
    available_.wait(lock, [this] { return closed_ || !idle_.empty(); });
    if (closed_) return {StatusCode::shutting_down, "database is shutting down"};
    lease = std::move(idle_.back());
    idle_.pop_back();
  }
  if (lease.connection != nullptr && lease.epoch != epoch_.load()) lease.connection.reset();
  if (lease.connection != nullptr) return {};
  return connect(lease);
}

void PgPool::checkin(Lease lease) {
  if (lease.connection != nullptr) {
    if (lease.connection->broken()) {
      lease.connection.reset();
      discard_idle();  // the server went away: the other connections are dead too
      if (PgPool* sibling = sibling_.load()) sibling->discard_idle();
    } else if (PQtransactionStatus(lease.connection->handle()) != PQTRANS_IDLE) {
      // A call that failed inside its transaction: end it, or drop the connection.
      if (!lease.connection->exec("ROLLBACK", "rollback at check-in").ok()) {
        lease.connection.reset();
      }
    }
  }
  {
    std::lock_guard lock(mutex_);
    if (closed_) return;  // the connection closes with the lease
    idle_.push_back(std::move(lease));
  }
  available_.notify_one();
}

Status PgPool::connect(Lease& lease) {
  const auto now = std::chrono::steady_clock::now();
  {
    std::lock_guard lock(backoff_mutex_);
    if (now < next_connect_) {
      return {StatusCode::io_error, "PostgreSQL unreachable, reconnecting (" + last_error_ + ")"};
    }
  }
  const uint64_t epoch = epoch_.load();
  Result<std::unique_ptr<PgConnection>> made = PgConnection::connect(conninfo_, lock_timeout_ms_);
  Status status = made.ok() ? setup_(**made.value) : made.status;
  std::lock_guard lock(backoff_mutex_);
  if (!status.ok()) {
    last_error_ = status.message;
    next_connect_ = std::chrono::steady_clock::now() + backoff_;
    backoff_ = std::min(backoff_ * 2, kMaxBackoff);
    return status;
  }
  backoff_ = kMinBackoff;
  next_connect_ = {};
  ++connects_;
  lease.connection = std::move(*made.value);
  lease.epoch = epoch;
  return {};
}

}  // namespace magcal::storage::detail
