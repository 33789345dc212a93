// pg_listener.hpp — hears every process's committed changes on a dedicated connection (internal).
//
// Each write of the PostgreSQL backend commits a pg_notify on channel "magcald.<schema>" with
// payload "device:<id>" or "suit:<id>" (pg_statements.cpp); PostgreSQL delivers a notification to
// every listening session once its transaction has committed, and never one of a transaction that
// rolled back. This thread LISTENs on that channel on its own connection (not a pooled one: a
// pooled connection is busy running queries and would only see notifications between them) and
// passes each one to the ChangeAnnouncer.
//
// Missed notifications: while the LISTEN connection is down, other replicas' changes go unheard.
// So on losing it the thread announces {everything, live = false} (callers flush their caches and
// cache nothing more), tells the pool that its connections are presumably dead too, and
// reconnects with the pool's backoff; once LISTENing again it announces {everything, live = true}
// (flush again: whatever was cached meanwhile may have missed a change; from now on nothing is
// missed). A silently dropped TCP connection is noticed by libpq's keepalives (pg_connection.cpp).
#pragma once

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <thread>

#include "common.hpp"
#include "pg/pg_connection.hpp"

namespace magcal::storage::detail {

class PgListener {
 public:
  // Tries to connect and LISTEN once before returning (so a reachable server is live at once),
  // then keeps listening on its thread. on_lost runs on that thread whenever the connection is
  // lost.
  PgListener(std::string conninfo, ChangeAnnouncer& announcer, std::function<void()> on_lost);
  ~PgListener();  // stops the thread (wakes it through a pipe) and closes the connection
  PgListener(const PgListener&) = delete;
  PgListener& operator=(const PgListener&) = delete;

  uint64_t reconnects() const { return reconnects_.load(); }

 private:
  bool connect_and_listen();
  void run();
  // Waits until the connection has input or the pipe is written; false once stopping.
  bool wait_for_input();
  void deliver_notifications();
  void lose_connection();

  const std::string conninfo_;
  ChangeAnnouncer& announcer_;
  const std::function<void()> on_lost_;
  std::unique_ptr<PgConnection> connection_;  // touched by the constructor, then the thread
  int wake_pipe_[2] = {-1, -1};

  std::mutex mutex_;
  std::condition_variable stop_requested_;
  bool stopping_ = false;
  std::atomic<uint64_t> reconnects_{0};
  std::thread thread_;
};

}  // namespace magcal::storage::detail
