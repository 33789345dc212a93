// pg_writer.cpp — group commit for PostgreSQL (see pg_writer.hpp).
#include "pg/pg_writer.hpp"

#include <algorithm>
#include <cstdint>
#include <exception>
#include <string_view>

namespace magcal::storage::detail {
namespace {

// FNV-1a, 32 bits: the same name hashes alike in every replica and every build.
int32_t lock_hash(std::string_view name) {
  uint32_t hash = 2166136261u;
  for (unsigned char c : name) hash = (hash ^ c) * 16777619u;
  return static_cast<int32_t>(hash);
}

}  // namespace

PgWriter::PgWriter(PgPool& pool, int max_group_commit)
    : pool_(pool), group_commit_(max_group_commit) {
  group_commit_.start([this](const std::vector<Request*>& group) { run_group(group); });
}

PgWriter::~PgWriter() { stop(); }

Status PgWriter::submit(Work work, std::vector<std::string> locks, const Single* single) {
  Request request{std::move(work), single, std::move(locks), {}};
  return group_commit_.submit(request);
}

std::string PgWriter::lock_keys(const std::vector<Request*>& group) {
  std::vector<int32_t> keys;
  for (const Request* request : group)
    for (const std::string& name : request->locks) keys.push_back(lock_hash(name));
  std::sort(keys.begin(), keys.end());
  keys.erase(std::unique(keys.begin(), keys.end()), keys.end());
  std::string literal = "{";
  for (size_t i = 0; i < keys.size(); ++i) {
    if (i > 0) literal += ',';
    literal += std::to_string(keys[i]);
  }
  return literal + "}";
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
  const std::string keys = lock_keys(group);  // PgParams::text keeps a pointer, not a copy
  PgParams locks;
  locks.text(keys);
  // Optimistic first: no savepoints (two round trips less per request). Requests almost never
  // fail (the api validates first); if one does, the transaction is aborted, rolled back, and the
  // group runs again with a savepoint per request. Requests are re-runnable: they only write
  // their results.
  const bool all_single = std::all_of(group.begin(), group.end(),
                                      [](const Request* request) { return request->single; });
  if (all_single) {
    std::vector<PgConnection::Pipelined> statements;
    statements.push_back({PgSql::lock_writes, &locks, [](const PGresult*) { return Status{}; }});
    for (const Request* request : group) statements.push_back(*request->single);
    const Status pipelined = connection.pipeline(statements);
    if (pipelined.ok()) return {};              // committed; every request succeeded
    if (connection.broken()) return pipelined;  // lost with the connection (maybe committed)
    connection.exec("ROLLBACK", "rollback");
    return run_with_savepoints(connection, group, locks, results);
  }
  Status status = run_all(connection, group, locks, results, /*savepoints=*/false);
  const bool all_ok =
      std::all_of(results.begin(), results.end(), [](const Status& s) { return s.ok(); });
  if (status.ok() && all_ok) return connection.exec("COMMIT", "commit");
  if (connection.broken())
    return status.ok() ? Status{StatusCode::io_error, "connection lost"} : status;
  connection.exec("ROLLBACK", "rollback");
  if (!status.ok()) return status;
  return run_with_savepoints(connection, group, locks, results);
}

Status PgWriter::run_with_savepoints(PgConnection& connection, const std::vector<Request*>& group,
                                     const PgParams& locks, std::vector<Status>& results) {
  Status status = run_all(connection, group, locks, results, /*savepoints=*/true);
  const bool any_ok =
      std::any_of(results.begin(), results.end(), [](const Status& s) { return s.ok(); });
  if (status.ok()) {
    return connection.exec(any_ok ? "COMMIT" : "ROLLBACK", any_ok ? "commit" : "rollback");
  }
  if (!connection.broken()) connection.exec("ROLLBACK", "rollback");
  return status;
}

Status PgWriter::run_all(PgConnection& connection, const std::vector<Request*>& group,
                         const PgParams& locks, std::vector<Status>& results, bool savepoints) {
  Status status = connection.exec("BEGIN", "begin write transaction");
  if (status.ok()) status = connection.run(PgSql::lock_writes, locks, "lock write order").status;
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
