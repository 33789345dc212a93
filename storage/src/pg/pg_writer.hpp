// pg_writer.hpp — group commit for the PostgreSQL backend (internal).
//
// Why: every write NOTIFYs in its own transaction, and PostgreSQL serialises the commits of
// NOTIFYing transactions (PreCommit_Notify takes one database-wide lock and holds it until the
// commit's WAL flush is done, so that notifications queue in commit order). One transaction per
// upload therefore pays one WAL flush per upload, one after the other — measured on the 2-core
// dev VM: 85 uploads/s from 32 connections, with 28 of 32 backends waiting on that lock. Grouping
// the uploads that arrive together into one transaction pays one flush, and one hold of that
// lock, per group.
//
// How (the queue and the acknowledgement rule are the SQLite writer's, group_commit.hpp): the
// writer thread takes the queued requests as one group, checks a connection out of the pool, BEGIN,
// runs the requests — optimistically without savepoints, and when every request is one statement
// (uploads are) all of them in libpq's pipeline mode: BEGIN, the statements and COMMIT in one round
// trip. If one fails, the group is rolled back and run again statement by statement with one
// SAVEPOINT per request, so that a request that fails is rolled back alone — its NOTIFY with it —
// and gets its own error. Then COMMIT (synchronous_commit=on: durable when it returns), and only
// then completes every request. If the transaction as a whole is lost (the connection broke, COMMIT
// failed) every request in it gets that error: nothing is acknowledged without its COMMIT.
//
// Lock order: replicas run their groups at the same time, and a group writes the rows of several
// devices (the devices row, idempotency keys, suit rows) in the order its requests arrived. Two
// groups that write devices x and y in opposite orders would deadlock; PostgreSQL breaks that only
// after deadlock_timeout (1 s by default) by failing one of them. So every request names what it
// writes (its lock names: "device:<id>", "suit:<id>", "key:<scope>"), and the first statement of
// every group transaction takes one transaction-scoped advisory lock per name of the group, in
// ascending order of the names' 32-bit hashes (pg_advisory_xact_lock(kWriteLockClass, hash)).
// Two groups that write a common row therefore queue on their smallest common hash before either
// touches a row, and no cycle can form. Two names with the same hash share a lock: that only
// serialises two groups that need not be. The two-key advisory lock space is distinct from the
// one-key space that schema migrations lock.
#pragma once

#include <functional>
#include <future>
#include <string>
#include <vector>

#include "group_commit.hpp"
#include "magcal/storage.hpp"
#include "pg/pg_connection.hpp"
#include "pg/pg_pool.hpp"

namespace magcal::storage::detail {

class PgWriter {
 public:
  using Work = std::function<Status(PgConnection&)>;
  // A write that is a single prepared statement, which the writer may send pipelined with the
  // rest of its group (one round trip for the whole group instead of one per request).
  using Single = PgConnection::Pipelined;

  PgWriter(PgPool& pool, int max_group_commit);
  ~PgWriter();  // stop()
  PgWriter(const PgWriter&) = delete;
  PgWriter& operator=(const PgWriter&) = delete;

  // Runs `work` inside the next group transaction. Blocks until committed.
  //   returns: work's own status if it failed; else the transaction's (ok once committed);
  //            shutting_down after stop().
  // `locks` names every row group the write touches (see "Lock order" above; may be empty for a
  // write no other write conflicts with). `single`, if given, is the same write as `work` as one
  // statement (both must outlive the call, which they do: submit blocks).
  Status submit(Work work, std::vector<std::string> locks, const Single* single = nullptr);
  // Refuses new work, completes everything already queued, joins the thread.
  void stop();
  void add_stats(StorageStats& stats) const;

 private:
  struct Request {
    Work work;
    const Single* single = nullptr;
    std::vector<std::string> locks;
    std::promise<Status> done;
  };
  // The group's lock statement parameter: its lock names' hashes, sorted, distinct, as an int4[]
  // literal ("{-5,3,17}").
  static std::string lock_keys(const std::vector<Request*>& group);
  void run_group(const std::vector<Request*>& group);
  Status run_transaction(PgConnection& connection, const std::vector<Request*>& group,
                         std::vector<Status>& results);
  // BEGIN and every request (each in its SAVEPOINT if asked); leaves the transaction open. Not
  // ok when the transaction as a whole failed; without savepoints it stops at the first failed
  // request (whose status is in results).
  // The careful way: every request in its own SAVEPOINT; COMMIT if any succeeded.
  Status run_with_savepoints(PgConnection& connection, const std::vector<Request*>& group,
                             const PgParams& locks, std::vector<Status>& results);
  Status run_all(PgConnection& connection, const std::vector<Request*>& group,
                 const PgParams& locks, std::vector<Status>& results, bool savepoints);

  PgPool& pool_;
  GroupCommit<Request> group_commit_;  // last: its thread stops before the members above go
};

}  // namespace magcal::storage::detail
