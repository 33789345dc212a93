// service.cpp — the device routes: fit, upload, current calibration, history, samples, devices,
// and the operational routes (healthz, readyz, metrics, openapi).
//
// Upload, step by step (POST /v1/devices/{id}/batches):
//   1. validate the id, the Content-Type and the body (requests.cpp) — any client mistake is a
//      4xx before anything is written;
//   2. fit; a FitError (input that cannot be fitted at all) is a 422 and nothing is stored;
//      a refused calibration (accepted == false) is stored with its reasons, so history shows
//      failed attempts, but storage never makes it current;
//   3. read the device's current calibration (for the drift verdict), then insert the batch and
//      its calibration in one transaction (storage group-commits concurrent uploads and returns
//      only after the commit is durable);
//   4. drop the device's cached current-calibration answer; say whether this batch is current.
//
// Current calibration (GET …/calibration): the rendered answer is cached per device (see
// calibration_cache.hpp). Its ETag is a hash of the exact body bytes, so it is strong. age_seconds
// is present only with ?at= (age relative to that time): a "now"-relative age would change the
// body every second and make the strong ETag useless.
#include "magcal/api/service.hpp"

#include <unistd.h>

#include <algorithm>
#include <cmath>

#include "magcal/wire.hpp"
#include "service_common.hpp"

namespace magcal::api {

using detail::dump;
using detail::json_reply;
using nlohmann::json;

Reply problem_reply(Problem problem) {
  Reply r;
  r.status = problem.status;
  r.content_type = "application/problem+json";
  r.problem = std::move(problem);
  return r;
}

namespace detail {

void log_event(std::string_view event, std::string_view message) {
  json line = {{"time", wire::format_rfc3339(now_us())},
               {"event", std::string(event)},
               {"message", std::string(message)}};
  std::string text = dump(line) + "\n";
  ssize_t ignored = ::write(STDERR_FILENO, text.data(), text.size());
  (void)ignored;
}

std::optional<Calibration> stored_calibration(const storage::CalibrationRow& row) {
  json doc = json::parse(row.calibration_json, nullptr, false);
  if (doc.is_discarded()) return std::nullopt;
  return wire::calibration_from_json(doc, nullptr);
}

json optional_number(const std::optional<double>& v) { return v ? json(*v) : json(nullptr); }

json upload_drift(const std::optional<storage::CalibrationRow>& previous, const Calibration& fitted,
                  int64_t recorded_at_us, std::optional<double> temperature_c) {
  if (!fitted.accepted) return nullptr;  // a refused fit's numbers say nothing about drift
  std::optional<Calibration> before = previous ? stored_calibration(*previous) : std::nullopt;
  if (!before) {
    return {{"verdict", "stable"},
            {"reason", "no previous calibration to compare with"},
            {"mahalanobis", nullptr},
            {"against_batch_id", nullptr}};
  }
  DriftPoint old_point =
      drift_point(*before, previous->recorded_at_us, previous->temperature_c, previous->batch_id);
  DriftPoint new_point = drift_point(fitted, recorded_at_us, temperature_c, 0);
  std::vector<DriftPoint> points = {old_point, new_point};
  if (new_point.time_us < old_point.time_us) std::swap(points[0], points[1]);
  DriftReport report = analyse_drift(points);
  json out = {{"verdict", std::string(to_string(report.verdict))},
              {"reason", report.reason},
              {"mahalanobis", nullptr},
              {"against_batch_id", previous->batch_id}};
  if (report.latest_change) out["mahalanobis"] = report.latest_change->mahalanobis;
  return out;
}

}  // namespace detail

namespace {

using detail::now_us;
using detail::optional_number;
using detail::stored_calibration;

// Retry-After on a 503 caused by the database: storage reconnects with a backoff of at most a
// second (PostgreSQL) and a read-only SQLite file recovers as soon as it is writable, so clients
// may try again after one second.
constexpr const char* kRetryAfterSeconds = "1";

Reply invalid_id(std::string_view what) {
  return problem_reply({400, "invalid-device-id",
                        std::string(what) + " must be 1-64 characters of A-Z a-z 0-9 . _ : -"});
}

std::optional<Reply> check_body_kind(const ApiRequest& request, BodyKind* kind) {
  std::optional<BodyKind> k = body_kind(request.content_type);
  if (!k) {
    return problem_reply({415, "unsupported-media-type",
                          "send application/json or text/csv (got '" +
                              std::string(request.content_type.substr(0, 100)) + "')"});
  }
  *kind = *k;
  return std::nullopt;
}

json reasons_array(const std::vector<Reason>& reasons) {
  json out = json::array();
  for (Reason r : reasons) out.push_back(std::string(to_string(r)));
  return out;
}

// {"device_id", "batch_id", …, "calibration": <stored document>} — the stored document is spliced
// in verbatim (it was rendered by wire::to_json at upload), saving a parse and a dump per fetch.
std::string render_current(const storage::CalibrationRow& row, std::optional<int64_t> at_us,
                           std::optional<std::string_view> policy) {
  json head = {{"device_id", row.device_id},
               {"batch_id", row.batch_id},
               {"recorded_at", wire::format_rfc3339(row.recorded_at_us)},
               {"created_at", wire::format_rfc3339(row.created_at_us)},
               {"temperature_c", optional_number(row.temperature_c)},
               {"accepted", row.accepted}};
  if (at_us) {
    head["at"] = wire::format_rfc3339(*at_us);
    head["policy"] = std::string(policy.value_or("before"));
    head["age_seconds"] = static_cast<double>(*at_us - row.recorded_at_us) / 1e6;
  }
  if (row.suit_id) head["suit_id"] = *row.suit_id;
  std::string text = dump(head);
  text.pop_back();  // '}'
  text += ",\"calibration\":";
  text += row.calibration_json.empty() ? "null" : row.calibration_json;
  text += '}';
  return text;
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

json history_item(const storage::CalibrationRow& row) {
  json item = {{"batch_id", row.batch_id},
               {"recorded_at", wire::format_rfc3339(row.recorded_at_us)},
               {"created_at", wire::format_rfc3339(row.created_at_us)},
               {"accepted", row.accepted},
               {"model", row.model},
               {"rmse", row.rmse},
               {"temperature_c", optional_number(row.temperature_c)}};
  json reasons = json::parse(row.reasons_json, nullptr, false);
  item["reasons"] = reasons.is_array() ? reasons : json::array();
  if (std::optional<Calibration> c = stored_calibration(row)) {
    item["offset"] = {c->offset[0], c->offset[1], c->offset[2]};
    item["radii"] = {c->radii[0], c->radii[1], c->radii[2]};
    item["field_strength"] = c->field_strength;
    item["rmse_pct"] = c->rmse_pct;
    const Vec3& os = c->uncertainty.offset_std;
    const Vec3& rs = c->uncertainty.radii_std;
    item["offset_std"] = {os[0], os[1], os[2]};
    item["radii_std"] = {rs[0], rs[1], rs[2]};
    item["coverage_fraction"] = c->coverage.fraction;
    item["unit"] = std::string(to_string(c->unit));
  }
  if (row.suit_id) item["suit_id"] = *row.suit_id;
  return item;
}

json device_current(const storage::CalibrationRow& row) {
  json cur = {{"batch_id", row.batch_id},
              {"recorded_at", wire::format_rfc3339(row.recorded_at_us)},
              {"created_at", wire::format_rfc3339(row.created_at_us)},
              {"rmse", row.rmse},
              {"model", row.model},
              {"temperature_c", optional_number(row.temperature_c)}};
  if (std::optional<Calibration> c = stored_calibration(row)) {
    cur["offset"] = {c->offset[0], c->offset[1], c->offset[2]};
    const Vec3& os = c->uncertainty.offset_std;
    cur["offset_std"] = {os[0], os[1], os[2]};
    cur["field_strength"] = c->field_strength;
    cur["rmse_pct"] = c->rmse_pct;
    cur["unit"] = std::string(to_string(c->unit));
  }
  return cur;
}

}  // namespace

Service::Service(storage::Database& db, Metrics& metrics, ServiceOptions options)
    : db_(db), metrics_(metrics), options_(std::move(options)) {
  db_.set_change_listener([this](const storage::Change& change) {
    if (change.kind == storage::Change::Kind::device) cache_.invalidate(change.id);
    if (change.kind == storage::Change::Kind::everything) cache_.set_enabled(change.live);
  });
}

Service::~Service() { db_.set_change_listener(nullptr); }

Reply Service::handle(const Route& route, const ApiRequest& request) {
  switch (route.id) {
    case RouteId::healthz: return healthz();
    case RouteId::readyz: return readyz();
    case RouteId::metrics: return metrics_text();
    case RouteId::openapi: return openapi();
    case RouteId::fit: return fit(request);
    case RouteId::devices: return devices();
    case RouteId::device_batches_post: return upload_batch(request);
    case RouteId::device_calibration: return calibration(request);
    case RouteId::device_calibrations: return calibrations(request);
    case RouteId::batch_samples: return batch_samples(request);
    case RouteId::device_drift: return drift(request);
    case RouteId::suits: return suits();
    case RouteId::suit_put: return suit_put(request);
    case RouteId::suit_get: return suit_get(request);
    case RouteId::suit_delete: return suit_delete(request);
    case RouteId::suit_calibration: return suit_calibration(request);
    case RouteId::suit_batches_post: return suit_upload(request);
  }
  return problem_reply({404, "not-found", "no such resource"});
}

Reply Service::storage_problem(const storage::Status& status, std::string_view not_found_slug,
                               std::string not_found_detail) {
  if (is_database_error(status.code) || status.code == storage::StatusCode::shutting_down) {
    if (is_database_error(status.code)) metrics_.count_db_error();
    detail::log_event("storage_error",
                      std::string(storage::to_string(status.code)) + ": " + status.message);
  }
  Reply reply = problem_reply(problem_from_storage(status, not_found_slug, not_found_detail));
  if (reply.status == 503) reply.headers.emplace_back("Retry-After", kRetryAfterSeconds);
  return reply;
}

void Service::count_fit(const FitResult& result) {
  if (const Calibration* c = std::get_if<Calibration>(&result))
    metrics_.count_fit(c->accepted ? "accepted" : "refused");
  else
    metrics_.count_fit("error");
}

Reply Service::healthz() { return json_reply(200, R"({"status":"ok"})"); }

Reply Service::readyz() {
  if (!ready()) return problem_reply({503, "unavailable", "not ready (starting or shutting down)"});
  storage::Status ping = db_.ping();
  if (!ping.ok()) return storage_problem(ping, "unavailable", "database not answering");
  return json_reply(200, R"({"status":"ready"})");
}

Reply Service::metrics_text() {
  Reply r = json_reply(200, metrics_.render());
  r.content_type = "text/plain; version=0.0.4; charset=utf-8";
  return r;
}

Reply Service::openapi() { return json_reply(200, std::string(openapi_document())); }

Reply Service::fit(const ApiRequest& request) {
  BodyKind kind;
  if (auto bad = check_body_kind(request, &kind)) return *bad;
  auto parsed = parse_sample_body(kind, request.body, *request.query, /*batch_fields=*/false);
  if (auto* p = std::get_if<Problem>(&parsed)) return problem_reply(*p);
  SampleInput& input = std::get<SampleInput>(parsed);
  FitRequest fit_request{input.samples, input.unit, input.model,
                         FitOptions{true, input.reference_field}};
  FitResult result = magcal::fit(fit_request);
  count_fit(result);
  if (auto* e = std::get_if<FitError>(&result)) return problem_reply(problem_from_fit_error(*e));
  return json_reply(200, dump(wire::to_json(std::get<Calibration>(result))));
}

Reply Service::upload_batch(const ApiRequest& request) {
  const std::string& device_id = request.params.device_id;
  if (!wire::valid_id(device_id)) return invalid_id("device_id");
  BodyKind kind;
  if (auto bad = check_body_kind(request, &kind)) return *bad;
  auto parsed = parse_sample_body(kind, request.body, *request.query, /*batch_fields=*/true);
  if (auto* p = std::get_if<Problem>(&parsed)) return problem_reply(*p);
  SampleInput& input = std::get<SampleInput>(parsed);

  FitRequest fit_request{input.samples, input.unit, input.model,
                         FitOptions{true, input.reference_field}};
  FitResult result = magcal::fit(fit_request);
  count_fit(result);
  if (auto* e = std::get_if<FitError>(&result)) return problem_reply(problem_from_fit_error(*e));
  const Calibration& calibration = std::get<Calibration>(result);

  auto previous = db_.current_calibration(device_id);
  if (!previous.ok() && previous.status.code != storage::StatusCode::not_found)
    return storage_problem(previous.status, "not-found", "");

  const int64_t received_us = now_us();
  const int64_t recorded_at_us = input.recorded_at_us.value_or(received_us);
  json calibration_doc = wire::to_json(calibration);

  storage::NewBatch batch;
  batch.device_id = device_id;
  batch.samples = std::move(input.samples);
  batch.unit = std::string(to_string(input.unit));
  batch.source_format = kind == BodyKind::json ? "json" : "csv";
  batch.recorded_at_us = recorded_at_us;
  batch.temperature_c = input.temperature_c;
  batch.meta_json = input.meta_json;
  storage::NewCalibration stored;
  stored.accepted = calibration.accepted;
  stored.model = std::string(to_string(calibration.model));
  stored.rmse = calibration.rmse;
  stored.reasons_json = dump(reasons_array(calibration.reasons));
  stored.calibration_json = dump(calibration_doc);

  auto inserted = db_.insert_batch(batch, stored);
  cache_.invalidate(device_id);  // also on failure: cheap, and never leaves a stale answer
  if (!inserted.ok()) return storage_problem(inserted.status, "not-found", "");
  const storage::BatchRef& ref = *inserted.value;

  bool current = false;
  if (calibration.accepted) {
    auto now_current = db_.current_calibration(device_id);
    current = now_current.ok() && now_current.value->batch_id == ref.batch_id;
  }
  json response = {
      {"batch_id", ref.batch_id},
      {"device_id", device_id},
      {"recorded_at", wire::format_rfc3339(recorded_at_us)},
      {"created_at", wire::format_rfc3339(ref.created_at_us)},
      {"temperature_c", optional_number(input.temperature_c)},
      {"current", current},
      {"drift", detail::upload_drift(previous.ok() ? previous.value : std::nullopt, calibration,
                                     recorded_at_us, input.temperature_c)},
      {"calibration", std::move(calibration_doc)}};
  Reply reply = json_reply(201, dump(response));
  reply.headers.emplace_back("Location", "/v1/devices/" + device_id + "/batches/" +
                                             std::to_string(ref.batch_id) + "/samples");
  return reply;
}

Reply Service::calibration(const ApiRequest& request) {
  const std::string& device_id = request.params.device_id;
  if (!wire::valid_id(device_id)) return invalid_id("device_id");
  auto at = query_time(*request.query, "at");
  if (auto* p = std::get_if<Problem>(&at)) return problem_reply(*p);
  std::optional<int64_t> at_us;
  if (auto* t = std::get_if<int64_t>(&at)) at_us = *t;
  std::optional<std::string> policy_text = query_value(*request.query, "policy");
  storage::TimePolicy policy = storage::TimePolicy::before;
  if (policy_text) {
    if (!at_us) return problem_reply({400, "invalid-parameter", "policy needs at=RFC3339"});
    if (*policy_text == "before")
      policy = storage::TimePolicy::before;
    else if (*policy_text == "after")
      policy = storage::TimePolicy::after;
    else if (*policy_text == "nearest")
      policy = storage::TimePolicy::nearest;
    else
      return problem_reply({400, "invalid-parameter", "policy must be before, after or nearest"});
  }

  if (!at_us) {
    if (auto cached = cache_.get(device_id)) {
      return with_etag(json_reply(200, cached->body), cached->etag, request.if_none_match);
    }
  }
  const uint64_t generation = cache_.generation(device_id);
  auto row = db_.current_calibration(device_id, at_us, policy);
  if (!row.ok()) {
    std::string detail = "device '" + device_id + "' has no accepted calibration";
    if (at_us) {
      const char* side = policy == storage::TimePolicy::before  ? " recorded at or before "
                         : policy == storage::TimePolicy::after ? " recorded at or after "
                                                                : " near ";
      detail += side + wire::format_rfc3339(*at_us);
    }
    return storage_problem(row.status, "no-calibration", detail);
  }
  std::string body = render_current(*row.value, at_us, policy_text);
  std::string etag = strong_etag(body);
  if (!at_us) cache_.put(device_id, generation, CalibrationCache::Entry{etag, body});
  return with_etag(json_reply(200, std::move(body)), etag, request.if_none_match);
}

Reply Service::calibrations(const ApiRequest& request) {
  const std::string& device_id = request.params.device_id;
  if (!wire::valid_id(device_id)) return invalid_id("device_id");
  constexpr int64_t kDefaultLimit = 50;  // one screen of history
  constexpr int64_t kMaxLimit = 1000;    // storage's bound
  auto limit = query_integer(*request.query, "limit", 1, kMaxLimit);
  if (auto* p = std::get_if<Problem>(&limit)) return problem_reply(*p);
  const int64_t n =
      std::holds_alternative<int64_t>(limit) ? std::get<int64_t>(limit) : kDefaultLimit;
  std::optional<std::string> cursor = query_value(*request.query, "cursor");
  auto page = db_.history(device_id, static_cast<int>(n), cursor);
  if (!page.ok()) return storage_problem(page.status, "not-found", "no device '" + device_id + "'");
  if (page.value->items.empty() && !cursor) {
    auto exists = db_.device_exists(device_id);
    if (exists.ok() && !*exists.value)
      return problem_reply({404, "not-found", "no device '" + device_id + "'"});
  }
  json items = json::array();
  for (const storage::CalibrationRow& row : page.value->items) items.push_back(history_item(row));
  json body = {
      {"device_id", device_id},
      {"items", std::move(items)},
      {"next_cursor", page.value->next_cursor ? json(*page.value->next_cursor) : json(nullptr)}};
  return json_reply(200, dump(body));
}

Reply Service::batch_samples(const ApiRequest& request) {
  const std::string& device_id = request.params.device_id;
  if (!wire::valid_id(device_id)) return invalid_id("device_id");
  std::optional<int64_t> batch_id = parse_integer(request.params.batch_id);
  if (!batch_id || *batch_id <= 0)
    return problem_reply({400, "invalid-parameter", "batch_id must be a positive integer"});
  std::optional<std::size_t> chosen = negotiate(request.accept, {"application/json", "text/csv"});
  if (!chosen)
    return problem_reply(
        {406, "not-acceptable", "samples are available as application/json or text/csv"});
  auto batch = db_.batch_samples(device_id, *batch_id);
  if (!batch.ok())
    return storage_problem(
        batch.status, "not-found",
        "no batch " + std::to_string(*batch_id) + " for device '" + device_id + "'");
  Reply reply;
  if (*chosen == 1) {
    reply = json_reply(200, wire::samples_to_csv(batch.value->samples));
    reply.content_type = "text/csv; charset=utf-8";
  } else {
    json samples = json::array();
    for (const storage::Sample& s : batch.value->samples) samples.push_back({s[0], s[1], s[2]});
    json body = {{"device_id", device_id},
                 {"batch_id", *batch_id},
                 {"unit", batch.value->unit},
                 {"count", batch.value->samples.size()},
                 {"samples", std::move(samples)}};
    reply = json_reply(200, dump(body));
  }
  reply.headers.emplace_back("Vary", "Accept");
  return reply;
}

Reply Service::devices() {
  auto list = db_.devices();
  if (!list.ok()) return storage_problem(list.status, "not-found", "");
  json devices = json::array();
  for (const storage::DeviceSummary& d : *list.value) {
    devices.push_back(
        {{"device_id", d.device_id},
         {"batches", d.batch_count},
         {"accepted_batches", d.accepted_count},
         {"last_upload",
          d.last_upload_us ? json(wire::format_rfc3339(d.last_upload_us)) : json(nullptr)},
         {"current", d.current ? device_current(*d.current) : json(nullptr)}});
  }
  return json_reply(200, dump(json{{"devices", std::move(devices)}}));
}

}  // namespace magcal::api
