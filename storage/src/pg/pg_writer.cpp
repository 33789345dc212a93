// pg_writer.cpp — group commit for PostgreSQL (see pg_writer.hpp).
#include "pg/pg_writer.hpp"

#include <algorithm>
#include <exception>

namespace magcal::storage::detail {

PgWriter::PgWriter(PgPool& pool, int max_group_commit)
    : pool_(pool), group_commit_(max_group_commit) {
  group_commit_.start([this](const std::vector<Request*>& group) { run_group(group); });
}

PgWriter::~PgWriter() { stop(); }

Status PgWriter::submit(Work work, const Single* single) {
  Request request{std::move(work), single, {}};
  return group_commit_.submit(request);
}

void PgWriter::stop() { group_commit_.stop(); }

void PgWriter::add_stats(StorageStats& stats) const { group_commit_.add_stats(stats); }

void PgWriter::run_group(const std::vector<Request*>& group) {
  std::vector<Status> results(group.size());
  // Never retried: a transaction whose connection broke during COMMIT may have committed.
  const Status transaction = pool_.with_connection(
      [&](PgConnection& connection) { return run_transaction(connection, group, results); },
      /*retry_once=*/false);
  group_commit_.complete(group, std::move(results), transaction);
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
