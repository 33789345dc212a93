// pg_writer.cpp — group commit for PostgreSQL (see pg_writer.hpp).
#include "pg/pg_writer.hpp"

#include <algorithm>
#include <exception>

namespace magcal::storage::detail {

PgWriter::PgWriter(PgPool& pool, int max_group_commit)
    : pool_(pool), max_group_commit_(static_cast<size_t>(std::max(1, max_group_commit))) {
  thread_ = std::thread([this] { run(); });
}

PgWriter::~PgWriter() { stop(); }

Status PgWriter::submit(Work work, const Single* single) {
  Request request{std::move(work), single, {}};
  std::future<Status> done = request.done.get_future();
  {
    std::lock_guard lock(mutex_);
    if (stopping_) return {StatusCode::shutting_down, "database is shutting down"};
    queue_.push_back(&request);
  }
  wake_.notify_one();
  return done.get();
}

void PgWriter::stop() {
  {
    std::lock_guard lock(mutex_);
    stopping_ = true;
  }
  wake_.notify_one();
  if (thread_.joinable()) thread_.join();
}

void PgWriter::add_stats(StorageStats& stats) const {
  stats.write_requests += requests_.load();
  stats.write_requests_failed += requests_failed_.load();
  stats.transactions += transactions_.load();
  stats.transactions_failed += transactions_failed_.load();
  stats.max_group_size = std::max<uint64_t>(stats.max_group_size, max_group_.load());
}

void PgWriter::run() {
  for (;;) {
    std::vector<Request*> group = take_group();
    if (group.empty()) return;  // stopping and drained
    run_group(group);
  }
}

std::vector<PgWriter::Request*> PgWriter::take_group() {
  std::unique_lock lock(mutex_);
  wake_.wait(lock, [this] { return stopping_ || !queue_.empty(); });
  std::vector<Request*> group;
  while (!queue_.empty() && group.size() < max_group_commit_) {
    group.push_back(queue_.front());
    queue_.pop_front();
  }
  return group;
}

void PgWriter::run_group(const std::vector<Request*>& group) {
  requests_ += group.size();
  std::vector<Status> results(group.size());
  // Never retried: a transaction whose connection broke during COMMIT may have committed.
  const Status transaction = pool_.with_connection(
      [&](PgConnection& connection) { return run_transaction(connection, group, results); },
      /*retry_once=*/false);
  if (!transaction.ok()) {
    ++transactions_failed_;
    for (Status& result : results) {
      if (result.ok()) result = transaction;  // lost with the transaction
    }
  } else if (std::any_of(results.begin(), results.end(), [](const Status& s) { return s.ok(); })) {
    ++transactions_;
    uint64_t seen = max_group_.load();
    while (group.size() > seen && !max_group_.compare_exchange_weak(seen, group.size())) {}
  }
  for (size_t i = 0; i < group.size(); ++i) {
    if (!results[i].ok()) ++requests_failed_;
    group[i]->done.set_value(std::move(results[i]));
  }
}

Status PgWriter::run_transaction(PgConnection& connection, const std::vector<Request*>& group,
                                 std::vector<Status>& results) {
  // Optimistic first: no savepoints (two round trips less per request). Requests almost never
  // fail (the api validates first); if one does, the transaction is aborted, rolled back, and the
  // group runs again with a savepoint per request. Requests are re-runnable: they only write
  // their results.
  const bool all_single = std::all_of(group.begin(), group.end(),
                                      [](const Request* request) { return request->single; });
  if (all_single) {
    std::vector<PgConnection::Pipelined> statements;
    for (const Request* request : group) statements.push_back(*request->single);
    const Status pipelined = connection.pipeline(statements);
    if (pipelined.ok()) return {};              // committed; every request succeeded
    if (connection.broken()) return pipelined;  // lost with the connection (maybe committed)
    connection.exec("ROLLBACK", "rollback");
    return run_with_savepoints(connection, group, results);
  }
  Status status = run_all(connection, group, results, /*savepoints=*/false);
  const bool all_ok =
      std::all_of(results.begin(), results.end(), [](const Status& s) { return s.ok(); });
  if (status.ok() && all_ok) return connection.exec("COMMIT", "commit");
  if (connection.broken())
    return status.ok() ? Status{StatusCode::io_error, "connection lost"} : status;
  connection.exec("ROLLBACK", "rollback");
  if (!status.ok()) return status;
  return run_with_savepoints(connection, group, results);
}

Status PgWriter::run_with_savepoints(PgConnection& connection, const std::vector<Request*>& group,
                                     std::vector<Status>& results) {
  Status status = run_all(connection, group, results, /*savepoints=*/true);
  const bool any_ok =
      std::any_of(results.begin(), results.end(), [](const Status& s) { return s.ok(); });
  if (status.ok()) {
    return connection.exec(any_ok ? "COMMIT" : "ROLLBACK", any_ok ? "commit" : "rollback");
  }
  if (!connection.broken()) connection.exec("ROLLBACK", "rollback");
  return status;
}

Status PgWriter::run_all(PgConnection& connection, const std::vector<Request*>& group,
                         std::vector<Status>& results, bool savepoints) {
  Status status = connection.exec("BEGIN", "begin write transaction");
  for (size_t i = 0; status.ok() && i < group.size(); ++i) {
    if (savepoints) status = connection.exec("SAVEPOINT request", "savepoint");
    if (!status.ok()) break;
    try {
      results[i] = group[i]->work(connection);
    } catch (const std::exception& error) {  // e.g. bad_alloc: fail this request, keep the thread
      results[i] = {StatusCode::io_error, std::string("write failed: ") + error.what()};
    }
    if (connection.broken()) {
      return results[i].ok() ? Status{StatusCode::io_error, "connection lost"} : results[i];
    }
    if (!savepoints) {
      if (!results[i].ok()) return {};  // the transaction is aborted: the caller rolls back
      continue;
    }
    status = connection.exec(
        results[i].ok() ? "RELEASE request" : "ROLLBACK TO request; RELEASE request",
        "end savepoint");
  }
  return status;
}

}  // namespace magcal::storage::detail
