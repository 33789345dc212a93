// pg_connection.cpp — see pg_connection.hpp.
#include "pg/pg_connection.hpp"

#include <endian.h>

#include <charconv>
#include <cmath>
#include <cstring>

namespace magcal::storage::detail {
namespace {

// libpq connection defaults, applied only where the operator's conninfo says nothing.
//   connect_timeout 3 s: an unreachable server fails an upload within seconds instead of
//     hanging it; long enough for a loaded server to accept.
//   keepalives: a silently dropped TCP connection (a network partition, a server host gone) is
//     noticed after 5 + 3 × 1 s instead of the kernel's two hours — that bounds how long the
//     LISTEN connection can miss notifications unnoticed.
constexpr const char* kDefaultKeywords[] = {"connect_timeout",  "keepalives",
                                            "keepalives_idle",  "keepalives_interval",
                                            "keepalives_count", "application_name"};
constexpr const char* kDefaultValues[] = {"3", "1", "5", "1", "3", "magcald"};
constexpr size_t kDefaultCount = std::size(kDefaultKeywords);

// Binary sizes of the types PgRow reads.
constexpr int kInt8Bytes = 8;
constexpr int kInt4Bytes = 4;
constexpr int kFloat8Bytes = 8;

// Server notices (e.g. "terminating connection due to immediate shutdown") would go to stderr
// through libpq's default processor, as lines that are not JSON; what matters reaches us as
// errors anyway.
void ignore_notice(void*, const char*) {}

std::string trimmed(const char* message) {
  std::string text = message != nullptr ? message : "";
  while (!text.empty() && (text.back() == '\n' || text.back() == ' ')) text.pop_back();
  return text;
}

StatusCode code_for_sqlstate(std::string_view state) {
  if (state.size() != 5) return StatusCode::io_error;
  const std::string_view cls = state.substr(0, 2);
  if (state == "23505") return StatusCode::conflict;
  if (cls == "23" || cls == "22") return StatusCode::invalid;
  if (state == "25006" || state == "53100") return StatusCode::read_only;
  if (cls == "40" || state == "55P03" || state == "57014" || state == "53300") {
    return StatusCode::busy;
  }
  if (cls == "42") return StatusCode::corrupt;
  return StatusCode::io_error;  // 08 connection exceptions, 57P0x shutdown, everything else
}

uint64_t big_endian_64(const char* data) {
  uint64_t bits = 0;
  std::memcpy(&bits, data, sizeof bits);
  return be64toh(bits);
}

}  // namespace

// ---- PgParams ----

PgParams& PgParams::add(const char* value, int length, int format) {
  values_.push_back(value);
  lengths_.push_back(length);
  formats_.push_back(format);
  return *this;
}

PgParams& PgParams::text(const std::string& value) { return add(value.c_str(), 0, 0); }

PgParams& PgParams::optional_text(const std::optional<std::string>& value) {
  return value ? text(*value) : add(nullptr, 0, 0);
}

PgParams& PgParams::int64(int64_t value) {
  owned_.push_back(std::to_string(value));
  return add(owned_.back().c_str(), 0, 0);
}

PgParams& PgParams::optional_int64(std::optional<int64_t> value) {
  return value ? int64(*value) : add(nullptr, 0, 0);
}

PgParams& PgParams::real(std::optional<double> value) {
  if (!value || std::isnan(*value)) return add(nullptr, 0, 0);
  if (std::isinf(*value)) {
    owned_.push_back(*value > 0 ? "Infinity" : "-Infinity");
  } else {
    char buffer[32];  // the shortest round-trip spelling of a double is at most 24 characters
    const auto [end, error] = std::to_chars(buffer, buffer + sizeof buffer, *value);
    owned_.emplace_back(buffer, error == std::errc() ? end : buffer);
  }
  return add(owned_.back().c_str(), 0, 0);
}

PgParams& PgParams::bytes(const std::string& value) {
  // A zero-length bytea must still be a value, not NULL: libpq sends length 0 with any pointer.
  return add(value.data(), static_cast<int>(value.size()), 1);
}

// ---- PgRow ----

bool PgRow::is_null(int column) const { return PQgetisnull(result_, row_, column) != 0; }

int64_t PgRow::int64(int column) const {
  if (is_null(column)) return 0;
  const char* data = PQgetvalue(result_, row_, column);
  switch (PQgetlength(result_, row_, column)) {
    case kInt8Bytes: return static_cast<int64_t>(big_endian_64(data));
    case kInt4Bytes: {
      uint32_t bits = 0;
      std::memcpy(&bits, data, sizeof bits);
      return static_cast<int32_t>(be32toh(bits));
    }
    default: return 0;
  }
}

double PgRow::real(int column) const {
  if (is_null(column) || PQgetlength(result_, row_, column) != kFloat8Bytes) return 0.0;
  const uint64_t bits = big_endian_64(PQgetvalue(result_, row_, column));
  double value = 0.0;
  std::memcpy(&value, &bits, sizeof value);
  return value;
}

bool PgRow::boolean(int column) const {
  return !is_null(column) && PQgetlength(result_, row_, column) == 1 &&
         PQgetvalue(result_, row_, column)[0] != 0;
}

std::string PgRow::text(int column) const { return std::string(bytes(column)); }

std::optional<std::string> PgRow::optional_text(int column) const {
  if (is_null(column)) return std::nullopt;
  return text(column);
}

std::optional<double> PgRow::optional_real(int column) const {
  if (is_null(column)) return std::nullopt;
  return real(column);
}

std::string_view PgRow::bytes(int column) const {
  if (is_null(column)) return {};
  return std::string_view(PQgetvalue(result_, row_, column),
                          static_cast<size_t>(PQgetlength(result_, row_, column)));
}

// ---- errors ----

Status status_from_pg(const PGconn* connection, const PGresult* result, std::string_view context) {
  const ExecStatusType state = result != nullptr ? PQresultStatus(result) : PGRES_FATAL_ERROR;
  if (state == PGRES_COMMAND_OK || state == PGRES_TUPLES_OK) return {};
  const char* sqlstate = result != nullptr ? PQresultErrorField(result, PG_DIAG_SQLSTATE) : nullptr;
  std::string message = result != nullptr ? trimmed(PQresultErrorMessage(result)) : std::string();
  if (message.empty() && connection != nullptr) message = trimmed(PQerrorMessage(connection));
  Status status;
  status.code = sqlstate != nullptr ? code_for_sqlstate(sqlstate) : StatusCode::io_error;
  status.message = std::string(context) + ": " + (message.empty() ? "PostgreSQL error" : message);
  return status;
}

// ---- PgConnection ----

Status PgConnection::check_conninfo(const std::string& conninfo) {
  char* error = nullptr;
  PQconninfoOption* options = PQconninfoParse(conninfo.c_str(), &error);
  if (options == nullptr) {
    Status status{StatusCode::invalid, "malformed PostgreSQL connection string: " +
                                           trimmed(error != nullptr ? error : "out of memory")};
    PQfreemem(error);
    return status;
  }
  PQconninfoFree(options);
  return {};
}

Result<std::unique_ptr<PgConnection>> PgConnection::connect(const std::string& conninfo,
                                                            int lock_timeout_ms) {
  // Defaults first, then the expanded conninfo ("dbname" = the whole string): later entries win,
  // so whatever the operator wrote overrides our defaults.
  std::array<const char*, kDefaultCount + 2> keywords{};
  std::array<const char*, kDefaultCount + 2> values{};
  for (size_t i = 0; i < kDefaultCount; ++i) {
    keywords[i] = kDefaultKeywords[i];
    values[i] = kDefaultValues[i];
  }
  keywords[kDefaultCount] = "dbname";
  values[kDefaultCount] = conninfo.c_str();
  PGconn* raw = PQconnectdbParams(keywords.data(), values.data(), /*expand_dbname=*/1);
  std::unique_ptr<PgConnection> connection(new PgConnection(raw));
  if (raw == nullptr || PQstatus(raw) != CONNECTION_OK) {
    return {{StatusCode::io_error,
             "cannot connect to PostgreSQL: " +
                 (raw != nullptr ? trimmed(PQerrorMessage(raw)) : std::string("out of memory"))},
            std::nullopt};
  }
  PQsetNoticeProcessor(raw, ignore_notice, nullptr);
  const std::string session =
      "SET synchronous_commit TO on; SET client_encoding TO 'UTF8'; "
      "SET lock_timeout TO " +
      std::to_string(lock_timeout_ms);
  Status status = connection->exec(session.c_str(), "session settings");
  if (!status.ok()) return {status, std::nullopt};
  return {{}, std::move(connection)};
}

PgConnection::~PgConnection() {
  if (connection_ != nullptr) PQfinish(connection_);
}

bool PgConnection::broken() const {
  return connection_ == nullptr || PQstatus(connection_) != CONNECTION_OK;
}

Result<PgResult> PgConnection::checked(PGresult* raw, std::string_view context) {
  PgResult result(raw);
  Status status = status_from_pg(connection_, result.get(), context);
  if (!status.ok()) return {status, std::nullopt};
  return {{}, std::move(result)};
}

std::string PgConnection::statement_name(PgSql id) {
  return "magcald_" + std::to_string(static_cast<int>(id));
}

Status PgConnection::prepare(PgSql id) {
  bool& prepared = prepared_[static_cast<size_t>(id)];
  if (prepared) return {};
  Result<PgResult> made =
      checked(PQprepare(connection_, statement_name(id).c_str(), pg_sql_text(id), 0, nullptr),
              "prepare statement");
  if (made.ok()) prepared = true;
  return made.status;
}

Result<PgResult> PgConnection::run(PgSql id, const PgParams& params, std::string_view context) {
  Status status = prepare(id);
  if (!status.ok()) return {status, std::nullopt};
  return checked(PQexecPrepared(connection_, statement_name(id).c_str(), params.size(),
                                params.values(), params.lengths(), params.formats(),
                                /*resultFormat=*/1),
                 context);
}

Status PgConnection::pipeline(const std::vector<Pipelined>& statements) {
  for (const Pipelined& statement : statements) {
    Status status = prepare(statement.id);
    if (!status.ok()) return status;
  }
  if (PQenterPipelineMode(connection_) == 0)
    return status_from_pg(connection_, nullptr, "pipeline");
  // Sent: BEGIN, every statement, COMMIT, one Sync — a single round trip.
  bool sent = PQsendQueryParams(connection_, "BEGIN", 0, nullptr, nullptr, nullptr, nullptr, 1);
  for (const Pipelined& statement : statements) {
    sent = sent &&
           PQsendQueryPrepared(connection_, statement_name(statement.id).c_str(),
                               statement.params->size(), statement.params->values(),
                               statement.params->lengths(), statement.params->formats(), 1) != 0;
  }
  sent = sent && PQsendQueryParams(connection_, "COMMIT", 0, nullptr, nullptr, nullptr, nullptr, 1);
  sent = sent && PQpipelineSync(connection_) != 0;
  Status status = sent ? Status{} : status_from_pg(connection_, nullptr, "send pipeline");
  // Results, in order: one per command (each followed by a NULL), then the Sync. After an error
  // the server skips the rest (PGRES_PIPELINE_ABORTED) up to the Sync.
  const size_t commands = statements.size() + 2;
  for (size_t i = 0; sent && i < commands; ++i) {
    PgResult result(PQgetResult(connection_));
    if (result == nullptr) break;
    const bool is_statement = i >= 1 && i <= statements.size();
    Status step = status_from_pg(connection_, result.get(), "pipelined statement");
    if (PQresultStatus(result.get()) == PGRES_PIPELINE_ABORTED) {
      step = {StatusCode::io_error, "skipped after an earlier error"};
    } else if (step.ok() && is_statement) {
      step = statements[i - 1].on_result(result.get());
    }
    if (status.ok() && !step.ok()) status = step;
    while (PGresult* extra = PQgetResult(connection_)) PQclear(extra);  // up to this one's NULL
  }
  while (sent && !broken()) {  // the Sync
    PgResult result(PQgetResult(connection_));
    if (result == nullptr || PQresultStatus(result.get()) == PGRES_PIPELINE_SYNC) break;
  }
  if (PQexitPipelineMode(connection_) == 0 && status.ok()) {
    status = status_from_pg(connection_, nullptr, "leave pipeline");
  }
  return status;
}

Result<PgResult> PgConnection::query(const char* sql, const PgParams& params,
                                     std::string_view context) {
  return checked(PQexecParams(connection_, sql, params.size(), nullptr, params.values(),
                              params.lengths(), params.formats(), /*resultFormat=*/1),
                 context);
}

Status PgConnection::exec(const char* sql, std::string_view context) {
  PgResult result(PQexec(connection_, sql));
  return status_from_pg(connection_, result.get(), context);
}

}  // namespace magcal::storage::detail
