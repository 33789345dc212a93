// writer.hpp — the single writer connection and its group-commit thread (internal).
//
// Every write goes through Writer::submit(), which queues the work and blocks the caller until
// the transaction carrying it has committed (or failed); the queue, the thread and the rule for
// answering a group are group_commit.hpp's, shared with the PostgreSQL writer. The writer thread
// repeatedly:
//
//   1. takes up to max_group_commit queued requests (all there are, never waiting for more: a
//      lone request is committed at once, and requests arriving during a commit's fsync form the
//      next group — that is what makes grouping automatic under load);
//   2. checks that the database file and its folder are still writable (two access(2) calls),
//      reopening its connection if an earlier failure closed it;
//   3. BEGIN IMMEDIATE; runs each request inside its own SAVEPOINT — a request that fails is
//      rolled back to its savepoint alone and gets its own error, the others carry on;
//   4. COMMIT (synchronous=FULL: the WAL is fsynced before COMMIT returns);
//   5. only then completes every request of the group.
//
// If the transaction as a whole is lost (an I/O error makes SQLite roll it back, or COMMIT fails)
// every request in it gets that error: nothing is ever acknowledged without its COMMIT.
// After read_only / io_error / corrupt the connection is closed; the next group reopens it, so a
// database that becomes writable again recovers without restarting the process.
#pragma once

#include <atomic>
#include <functional>
#include <future>
#include <memory>
#include <string>
#include <vector>

#include "checkpointer.hpp"
#include "group_commit.hpp"
#include "magcal/storage.hpp"
#include "sqlite_connection.hpp"

namespace magcal::storage::detail {

class Writer {
 public:
  using Work = std::function<Status(Connection&)>;

  // Takes over `connection` (already checked and migrated) and starts the writer thread.
  Writer(std::string path, std::string folder, int busy_timeout_ms, int max_group_commit,
         CheckpointPolicy checkpoints, std::unique_ptr<Connection> connection);
  ~Writer();
  Writer(const Writer&) = delete;
  Writer& operator=(const Writer&) = delete;

  // Runs `work` inside a write transaction. Blocks until committed.
  //   returns: work's own status if it failed; else the transaction's (ok once committed);
  //            shutting_down after stop().
  Status submit(Work work);
  // Refuses new work, completes everything already queued, joins the thread.
  void stop();
  // After stop(): wal_checkpoint(TRUNCATE) and close the connection.
  void checkpoint_and_close();
  // The same check the writer makes before each transaction.
  Status probe_writable() const;

  void add_stats(StorageStats& stats) const;

 private:
  struct Request {
    Work work;
    std::promise<Status> done;
  };

  void run_group(const std::vector<Request*>& group);
  Status begin_transaction();
  Status ensure_connection();
  Status apply_in_savepoint(Request& request);
  void finish_transaction(const std::vector<Request*>& group, std::vector<Status>& results);
  void drop_connection_after(const Status& status);

  const std::string path_;
  const std::string folder_;
  const int busy_timeout_ms_;
  std::unique_ptr<Connection> connection_;  // touched only by the writer thread while it runs
  Checkpointer checkpointer_;

  std::atomic<uint64_t> reopens_{0};
  GroupCommit<Request> group_commit_;  // last: its thread stops before the members above go
};

}  // namespace magcal::storage::detail
