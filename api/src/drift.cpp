// drift.cpp — GET /v1/devices/{id}/drift and the drift judgements other routes need (drift.hpp).
//
// The device's accepted calibrations in the window (since/until, or the last N) are reduced to
// DriftPoints and handed to fit/'s analyse_drift(); this file only chooses the points and renders
// the report. The staleness inputs are the client's: max_age (seconds; default from the server's
// options) and the temperature it is recording at.
#include "drift.hpp"

#include "handlers.hpp"
#include "magcal/wire.hpp"
#include "magcal/wire/responses.hpp"

namespace magcal::api::drift {

std::variant<Staleness, Problem> read_staleness(const Query& query,
                                                std::optional<double> default_max_age_s) {
  Staleness s;
  s.max_age_s = default_max_age_s;
  auto age = query_number(query, "max_age");
  if (auto* p = std::get_if<Problem>(&age)) return *p;
  if (auto* v = std::get_if<double>(&age)) {
    if (*v <= 0)
      return Problem{400, "invalid-parameter", "max_age must be a positive number of seconds"};
    s.max_age_s = *v;
  }
  auto t = query_number(query, "temperature_c");
  if (auto* p = std::get_if<Problem>(&t)) return *p;
  if (auto* v = std::get_if<double>(&t)) s.temperature_c = *v;
  return s;
}

std::optional<std::string> not_ready_reason(const std::optional<storage::CalibrationRow>& current,
                                            const Staleness& staleness) {
  if (!current) return "no accepted calibration";
  std::optional<Calibration> c = stored_calibration(*current);
  if (!c) return "stored calibration unreadable";
  if (!staleness.max_age_s && !staleness.temperature_c) return std::nullopt;
  DriftPoint point =
      drift_point(*c, current->recorded_at_us, current->temperature_c, current->batch_id);
  DriftOptions options;
  options.now_us = now_us();
  options.max_age_s = staleness.max_age_s;
  options.client_temperature_c = staleness.temperature_c;
  DriftReport report = analyse_drift(std::span<const DriftPoint>(&point, 1), options);
  if (!report.stale) return std::nullopt;
  std::string reason = "stale";
  for (const std::string& note : report.stale_notes) reason += ": " + note;
  return reason;
}

std::optional<wire::UploadDrift> upload_drift(
    const std::optional<storage::CalibrationRow>& previous, const Calibration& fitted,
    int64_t recorded_at_us, std::optional<double> temperature_c) {
  if (!fitted.accepted) return std::nullopt;
  std::optional<Calibration> before = previous ? stored_calibration(*previous) : std::nullopt;
  wire::UploadDrift drift;
  if (!before) {
    drift.verdict = DriftVerdict::stable;
    drift.reason = "no previous calibration to compare with";
    return drift;
  }
  DriftPoint old_point =
      drift_point(*before, previous->recorded_at_us, previous->temperature_c, previous->batch_id);
  DriftPoint new_point = drift_point(fitted, recorded_at_us, temperature_c, 0);
  std::vector<DriftPoint> points = {old_point, new_point};
  if (new_point.time_us < old_point.time_us) std::swap(points[0], points[1]);
  DriftReport report = analyse_drift(points);
  drift.verdict = report.verdict;
  drift.reason = report.reason;
  drift.against_batch_id = previous->batch_id;
  if (report.latest_change) drift.mahalanobis = report.latest_change->mahalanobis;
  return drift;
}

Reply report(ServiceContext& context, const ApiRequest& request) {
  const std::string& device_id = request.params.device_id;
  if (!wire::valid_id(device_id)) return invalid_id("device_id");
  const Query& query = *request.query;
  auto since = query_time(query, "since");
  if (auto* p = std::get_if<Problem>(&since)) return problem_reply(*p);
  auto until = query_time(query, "until");
  if (auto* p = std::get_if<Problem>(&until)) return problem_reply(*p);
  auto last = query_integer(query, "last", 1, wire::kMaxPageSize);
  if (auto* p = std::get_if<Problem>(&last)) return problem_reply(*p);
  auto staleness = read_staleness(query, context.options.default_max_age_s);
  if (auto* p = std::get_if<Problem>(&staleness)) return problem_reply(*p);
  std::optional<int64_t> since_us, until_us;
  std::optional<int> last_n;
  if (auto* v = std::get_if<int64_t>(&since)) since_us = *v;
  if (auto* v = std::get_if<int64_t>(&until)) until_us = *v;
  if (auto* v = std::get_if<int64_t>(&last)) last_n = static_cast<int>(*v);
  if (since_us && until_us && *since_us > *until_us)
    return problem_reply({400, "invalid-parameter", "since must not be after until"});

  auto rows = context.db.accepted_between(device_id, since_us, until_us, last_n);
  if (!rows.ok())
    return problem_reply(
        storage_failure(context, rows.status, "not-found", "no device '" + device_id + "'"));
  if (rows.value->empty())
    if (auto missing = unknown_device(context, device_id)) return *missing;
  wire::DriftAnswer answer;
  answer.device_id = device_id;
  std::vector<DriftPoint> points;
  for (const storage::CalibrationRow& row : *rows.value) {
    std::optional<Calibration> c = stored_calibration(row);
    if (!c) continue;
    points.push_back(drift_point(*c, row.recorded_at_us, row.temperature_c, row.batch_id));
    answer.series.push_back({row.batch_id, row.recorded_at_us, c->offset, c->radii,
                             c->field_strength, c->rmse, row.temperature_c,
                             c->uncertainty.offset_std, c->uncertainty.radii_std, c->unit});
  }
  DriftOptions options;
  options.now_us = now_us();
  options.max_age_s = std::get<Staleness>(staleness).max_age_s;
  options.client_temperature_c = std::get<Staleness>(staleness).temperature_c;
  answer.report = analyse_drift(points, options);
  return json_reply(200, dump(wire::to_json(answer)));
}

}  // namespace magcal::api::drift
