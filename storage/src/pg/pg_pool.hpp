// pg_pool.hpp — a fixed pool of PostgreSQL connections that reconnects by itself (internal).
//
// Reads and writes alike check a connection out, run, and check it back in; one thread per
// connection at a time. Slots start empty and connect on first use; a connection that broke
// (the server restarted, the network failed) is dropped at check-in and its slot reconnects on
// its next use. Every new connection runs `setup` (the schema check) before it is used.
//
// Backoff: after a failed connect, further connects wait kMinBackoff, doubling up to kMaxBackoff;
// meanwhile check-outs that would need a connection fail at once with io_error naming the last
// error (an outage answers 503 immediately instead of queueing requests behind connect
// timeouts). The first success resets it.
//
// Staleness: when one connection broke, or the LISTEN connection saw the server go
// (discard_idle), every connection made before is presumed dead too and is replaced before its
// next use — so a server restart costs at most the requests already in flight, not one failed
// request per pooled connection.
#pragma once

#include <libpq-fe.h>

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "magcal/storage.hpp"
#include "pg/pg_connection.hpp"

namespace magcal::storage::detail {

class PgPool {
 public:
  using Setup = std::function<Status(PgConnection&)>;
  // Connect retries start at 50 ms and double up to 1 s: a replica is serving again within about
  // a second of the server coming back, without hammering a server that is starting up.
  static constexpr std::chrono::milliseconds kMinBackoff{50};
  static constexpr std::chrono::milliseconds kMaxBackoff{1000};

  PgPool(std::string conninfo, int size, int lock_timeout_ms, Setup setup);
  ~PgPool();
  PgPool(const PgPool&) = delete;
  PgPool& operator=(const PgPool&) = delete;

  // Runs fn(PgConnection&) -> Status on a checked-out connection and returns its status.
  // retry_once (idempotent reads only): if the connection turned out to be broken, run fn once
  // more on a fresh connection — a read that met a connection the server had already closed
  // then succeeds. Writes never retry: a write whose connection broke may have committed.
  template <class Fn>
  Status with_connection(Fn&& fn, bool retry_once) {
    for (int attempt = 0;; ++attempt) {
      Lease lease;
      Status status = checkout(lease);
      if (status.ok()) status = fn(*lease.connection);
      const bool broken = lease.connection != nullptr && lease.connection->broken();
      checkin(std::move(lease));
      if (!broken || !retry_once || attempt > 0) return status;
    }
  }

  // Every connection made before this call is replaced before its next use.
  void discard_idle();
  // Another pool on the same server: when one of our connections broke, every connection of
  // `other` made before is presumed dead too (see Staleness). One direction; link both ways for
  // two pools that condemn each other.
  void share_staleness_with(PgPool& other) { sibling_.store(&other); }
  // Closes every idle connection; later check-outs fail with shutting_down.
  void close();
  int size() const { return size_; }
  uint64_t connects() const { return connects_.load(); }

 private:
  struct Lease {
    std::unique_ptr<PgConnection> connection;
    uint64_t epoch = 0;
  };
  Status checkout(Lease& lease);
  void checkin(Lease lease);
  Status connect(Lease& lease);

  const std::string conninfo_;
  const int size_;
  const int lock_timeout_ms_;
  const Setup setup_;

  std::mutex mutex_;
  std::condition_variable available_;
  std::vector<Lease> idle_;  // empty connection = a slot to connect
  bool closed_ = false;
  std::atomic<uint64_t> epoch_{0};
  std::atomic<PgPool*> sibling_{nullptr};
  std::atomic<uint64_t> connects_{0};

  std::mutex backoff_mutex_;
  std::chrono::steady_clock::time_point next_connect_{};
  std::chrono::milliseconds backoff_{kMinBackoff};
  std::string last_error_;
};

}  // namespace magcal::storage::detail
