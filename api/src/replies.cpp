// replies.cpp — the reply helpers every handler shares (see handlers.hpp).
#include <unistd.h>

#include "handlers.hpp"
#include "magcal/wire.hpp"

namespace magcal::api {

using nlohmann::json;

Reply problem_reply(Problem problem) {
  Reply r;
  r.status = problem.status;
  r.content_type = "application/problem+json";
  r.problem = std::move(problem);
  return r;
}

std::string dump(const json& doc) {
  return doc.dump(-1, ' ', false, json::error_handler_t::replace);
}

Reply json_reply(int status, std::string body) {
  Reply r;
  r.status = status;
  r.body = std::move(body);
  return r;
}

Reply invalid_id(std::string_view what) {
  return problem_reply(
      {400, "invalid-device-id",
       std::string(what) + " must be 1-64 characters of A-Z a-z 0-9 . _ : -, not only dots"});
}

Reply with_etag(Reply reply, const std::string& etag, std::string_view if_none_match) {
  reply.headers.emplace_back("ETag", etag);
  reply.headers.emplace_back("Cache-Control", "no-cache");
  if (!if_none_match.empty() && etag_matches(if_none_match, etag)) {
    reply.status = 304;
    reply.body.clear();
  }
  return reply;
}

void log_event(std::string_view event, std::string_view message) {
  json line = {{"time", wire::format_rfc3339(now_us())},
               {"event", std::string(event)},
               {"message", std::string(message)}};
  std::string text = dump(line) + "\n";
  ssize_t ignored = ::write(STDERR_FILENO, text.data(), text.size());
  (void)ignored;
}

Problem storage_failure(ServiceContext& context, const storage::Status& status,
                        std::string_view not_found_slug, std::string not_found_detail) {
  if (is_database_error(status.code) || status.code == storage::StatusCode::shutting_down) {
    if (is_database_error(status.code)) context.metrics.count_db_error();
    log_event("storage_error",
              std::string(storage::to_string(status.code)) + ": " + status.message);
  }
  return problem_from_storage(status, not_found_slug, not_found_detail);
}

std::optional<Reply> unknown_device(ServiceContext& context, const std::string& device_id) {
  auto exists = context.db.device_exists(device_id);
  if (exists.ok() && !*exists.value)
    return problem_reply(
        {404, "unknown-device", "no device '" + device_id + "': it has never uploaded a batch"});
  return std::nullopt;
}

void count_fit(ServiceContext& context, const Calibration* calibration) {
  if (calibration)
    context.metrics.count_fit(calibration->accepted ? "accepted" : "refused");
  else
    context.metrics.count_fit("error");
}

std::optional<Calibration> stored_calibration(const storage::CalibrationRow& row) {
  json doc = json::parse(row.calibration_json, nullptr, false);
  if (doc.is_discarded()) return std::nullopt;
  return wire::calibration_from_json(doc, nullptr);
}

std::variant<StoredDocument, Problem> read_stored_document(const storage::CalibrationRow& row) {
  const json doc = json::parse(row.calibration_json, nullptr, false);
  std::string error = "not JSON";
  std::optional<Calibration> calibration;
  std::optional<Alignment> alignment;
  if (!doc.is_discarded()) calibration = wire::calibration_from_json(doc, &error);
  if (calibration && wire::alignment_of_document(doc, &alignment, &error))
    return StoredDocument{std::move(*calibration), std::move(alignment)};
  log_event("stored_document_unreadable",
            "device '" + row.device_id + "' batch " + std::to_string(row.batch_id) + ": " + error);
  return Problem{503, "unavailable",
                 "the stored calibration of device '" + row.device_id + "' (batch " +
                     std::to_string(row.batch_id) + ") cannot be read"};
}

}  // namespace magcal::api
