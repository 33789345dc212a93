// devices.cpp — the device routes: the stateless fit, the device upload, the current calibration,
// history, raw samples and the device list.
//
// Current calibration (GET …/calibration): selected by selection.hpp (at, policy, temperature_c);
// the plain answer (none of them) is cached per device (see calibration_cache.hpp). Its ETag is a
// hash of the exact body bytes, so it is strong. age_seconds is present only with ?at= (age
// relative to that time): a "now"-relative age would change the body every second and make the
// strong ETag useless.
#include "handlers.hpp"
#include "magcal/wire.hpp"
#include "magcal/wire/responses.hpp"
#include "selection.hpp"
#include "upload.hpp"

namespace magcal::api::devices {
namespace {

// The body of a sample route (fit, upload): its media type and the parsed input, or the problem.
std::variant<SampleInput, Problem> parse_samples(const ApiRequest& request, bool batch_fields) {
  std::optional<BodyKind> kind = body_kind(request.content_type);
  if (!kind) {
    return Problem{415, "unsupported-media-type",
                   "send application/json or text/csv (got '" +
                       std::string(request.content_type.substr(0, 100)) + "')"};
  }
  return parse_sample_body(*kind, request.body, *request.query, batch_fields);
}

// One stored calibration as history and the device list show it.
wire::CalibrationSummary summary_of(const storage::CalibrationRow& row) {
  wire::CalibrationSummary s;
  s.batch_id = row.batch_id;
  s.recorded_at_us = row.recorded_at_us;
  s.created_at_us = row.created_at_us;
  s.accepted = row.accepted;
  s.model = row.model;
  s.rmse = row.rmse;
  s.temperature_c = row.temperature_c;
  std::string ignored;
  if (!wire::from_json(nlohmann::json::parse(row.reasons_json, nullptr, false), &s.reasons,
                       &ignored))
    s.reasons.clear();  // a damaged column: the row is still listed
  if (std::optional<Calibration> c = stored_calibration(row)) s.numbers = wire::summary_numbers(*c);
  s.suit_id = row.suit_id;
  return s;
}

}  // namespace

Reply fit(ServiceContext& context, const ApiRequest& request) {
  auto parsed = parse_samples(request, /*batch_fields=*/false);
  if (auto* p = std::get_if<Problem>(&parsed)) return problem_reply(*p);
  BatchFitResult result = fit_batch(std::get<SampleInput>(parsed));
  count_fit(context, result);
  if (auto* e = std::get_if<FitError>(&result)) return problem_reply(problem_from_fit_error(*e));
  const BatchFit& fitted = std::get<BatchFit>(result);
  return json_reply(200, dump(wire::to_json(fitted.calibration, fitted.alignment)));
}

Reply upload(ServiceContext& context, const ApiRequest& request) {
  const std::string& device_id = request.params.device_id;
  if (!wire::valid_id(device_id)) return invalid_id("device_id");
  return with_idempotency(context, request, "device:" + device_id, [&](const KeyedUpload& keyed) {
    auto parsed = parse_samples(request, /*batch_fields=*/true);
    if (auto* p = std::get_if<Problem>(&parsed)) return problem_reply(*p);
    Upload batch;
    batch.items.push_back({device_id, std::move(std::get<SampleInput>(parsed))});
    batch.keyed = keyed;
    auto stored = run_upload(context, std::move(batch));
    if (auto* p = std::get_if<Problem>(&stored)) return problem_reply(*p);
    const wire::UploadResult& result = std::get<std::vector<wire::UploadResult>>(stored).front();
    Reply reply = json_reply(201, dump(wire::to_json(result)));
    reply.headers.emplace_back("Location", "/v1/devices/" + device_id + "/batches/" +
                                               std::to_string(result.batch_id) + "/samples");
    return reply;
  });
}

Reply calibration(ServiceContext& context, const ApiRequest& request) {
  const std::string& device_id = request.params.device_id;
  if (!wire::valid_id(device_id)) return invalid_id("device_id");
  auto parsed = parse_calibration_selector(*request.query);
  if (auto* p = std::get_if<Problem>(&parsed)) return problem_reply(*p);
  const CalibrationSelector& selector = std::get<CalibrationSelector>(parsed);
  // Only the plain answer is cached: ?at= and ?temperature_c= answers are other representations
  // (each with the strong ETag of its own bytes).
  if (selector.plain())
    if (auto cached = context.cache.get(device_id))
      return with_etag(json_reply(200, cached->body), cached->etag, request.if_none_match);
  const uint64_t generation = context.cache.generation(device_id);
  auto selected = select_calibration(context, device_id, selector);
  if (auto* p = std::get_if<Problem>(&selected)) return problem_reply(*p);
  std::string body = render_selected(std::get<SelectedCalibration>(selected));
  std::string etag = strong_etag(body);
  if (selector.plain())
    context.cache.put(device_id, generation, CalibrationCache::Entry{etag, body});
  return with_etag(json_reply(200, std::move(body)), etag, request.if_none_match);
}

Reply history(ServiceContext& context, const ApiRequest& request) {
  const std::string& device_id = request.params.device_id;
  if (!wire::valid_id(device_id)) return invalid_id("device_id");
  constexpr int kDefaultLimit = 50;  // one screen of history
  auto limit = page_limit(*request.query, kDefaultLimit);
  if (auto* p = std::get_if<Problem>(&limit)) return problem_reply(*p);
  std::optional<std::string> cursor = query_value(*request.query, "cursor");
  auto page = context.db.history(device_id, std::get<int>(limit), cursor);
  if (!page.ok())
    return problem_reply(
        storage_failure(context, page.status, "unknown-device", "no device '" + device_id + "'"));
  if (page.value->items.empty() && !cursor)
    if (auto missing = unknown_device(context, device_id)) return *missing;
  wire::HistoryPage body;
  body.device_id = device_id;
  for (const storage::CalibrationRow& row : page.value->items) {
    body.items.push_back(summary_of(row));
    body.items.back().meta = stored_meta(row);
  }
  body.next_cursor = page.value->next_cursor;
  return json_reply(200, dump(wire::to_json(body)));
}

Reply samples(ServiceContext& context, const ApiRequest& request) {
  const std::string& device_id = request.params.device_id;
  if (!wire::valid_id(device_id)) return invalid_id("device_id");
  std::optional<int64_t> batch_id = parse_integer(request.params.batch_id);
  if (!batch_id || *batch_id <= 0)
    return problem_reply({400, "invalid-parameter", "batch_id must be a positive integer"});
  std::optional<std::size_t> chosen = negotiate(request.accept, {"application/json", "text/csv"});
  if (!chosen)
    return problem_reply(
        {406, "not-acceptable", "samples are available as application/json or text/csv"});
  auto batch = context.db.batch_samples(device_id, *batch_id);
  if (!batch.ok())
    return problem_reply(storage_failure(
        context, batch.status, "not-found",
        "no batch " + std::to_string(*batch_id) + " for device '" + device_id + "'"));
  Reply reply;
  if (*chosen == 1) {
    reply = json_reply(200, wire::recording_to_csv(batch.value->samples, batch.value->accel));
    reply.content_type = "text/csv; charset=utf-8";
  } else {
    wire::BatchSamplesBody body;
    body.device_id = device_id;
    body.batch_id = *batch_id;
    body.unit = batch.value->unit;
    body.samples = std::move(batch.value->samples);
    body.accel = std::move(batch.value->accel);
    body.accel_convention = std::move(batch.value->accel_convention);
    reply = json_reply(200, dump(wire::to_json(body)));
  }
  reply.headers.emplace_back("Vary", "Accept");
  return reply;
}

Reply list(ServiceContext& context, const ApiRequest& request) {
  // A studio's suits fit in one page; a fleet pages with the cursor.
  constexpr int kDefaultLimit = 100;
  auto limit = page_limit(*request.query, kDefaultLimit);
  if (auto* p = std::get_if<Problem>(&limit)) return problem_reply(*p);
  auto listed = context.db.devices(std::get<int>(limit), query_value(*request.query, "cursor"));
  if (!listed.ok()) return problem_reply(storage_failure(context, listed.status));
  wire::DeviceList body;
  body.next_cursor = listed.value->next_cursor;
  for (const storage::DeviceSummary& d : listed.value->items) {
    wire::DeviceEntry& entry = body.devices.emplace_back();
    entry.device_id = d.device_id;
    entry.batches = d.batch_count;
    entry.accepted_batches = d.accepted_count;
    if (d.last_upload_us) entry.last_upload_us = d.last_upload_us;
    if (d.current) entry.current = summary_of(*d.current);
  }
  return json_reply(200, dump(wire::to_json(body)));
}

}  // namespace magcal::api::devices
