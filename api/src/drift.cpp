// drift.cpp — GET /v1/devices/{id}/drift, GET /v1/devices/{id}/thermal and the drift judgements
// other routes need (drift.hpp).
//
// The device's accepted calibrations in the window (since/until, or the last N; by default the
// newest kDefaultWindowCalibrations) are reduced to DriftPoints (window_points, the one reader,
// which reads only the rows of calibrations the context's DriftPointCache does not hold) and
// handed to fit/'s analyse_drift() or fit_thermal(); this file only chooses the points and renders
// the answers. The staleness inputs are the client's: max_age (seconds; default from the server's
// options) and the temperature it is recording at. The report's series is the unit-rule series
// (magcal/series.hpp): the calibrations comparable with the newest, converted to its unit — the
// numbers the report's figures are about; the others are listed by batch id.
#include "drift.hpp"

#include <algorithm>
#include <cassert>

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
  auto t = query_temperature(query);
  if (auto* p = std::get_if<Problem>(&t)) return *p;
  if (auto* v = std::get_if<double>(&t)) s.temperature_c = *v;
  return s;
}

std::optional<std::string> not_ready_reason(const storage::CalibrationRow* current,
                                            const Calibration* calibration,
                                            const Staleness& staleness) {
  assert((current == nullptr) == (calibration == nullptr));
  if (!current) return "no accepted calibration";
  if (!staleness.max_age_s && !staleness.temperature_c) return std::nullopt;
  DriftPoint point =
      drift_point(*calibration, current->recorded_at_us, current->temperature_c, current->batch_id);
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

std::variant<std::vector<DriftPoint>, Problem> window_points(ServiceContext& context,
                                                             const std::string& device_id,
                                                             const Window& window,
                                                             std::optional<int64_t>* newest) {
  const bool unbounded = !window.since_us && !window.until_us && !window.last_n;
  const DriftPointCache::Points held = context.drift_points.points_of(device_id);
  auto entries = context.db.accepted_between(
      device_id, window.since_us, window.until_us,
      unbounded ? std::optional<int>(kDefaultWindowCalibrations) : window.last_n,
      [&held](int64_t batch_id) { return held.contains(batch_id); });
  if (!entries.ok())
    return storage_failure(context, entries.status, "unknown-device",
                           "no device '" + device_id + "'");
  std::vector<DriftPoint> points, read;
  points.reserve(entries.value->size());
  for (const storage::WindowEntry& entry : *entries.value) {
    if (!entry.row) {
      points.push_back(held.at(entry.batch_id));
    } else if (std::optional<Calibration> c = stored_calibration(*entry.row)) {
      points.push_back(drift_point(*c, entry.row->recorded_at_us, entry.row->temperature_c,
                                   entry.row->batch_id));
      read.push_back(points.back());
    }
  }
  context.drift_points.add(device_id, read);
  if (newest) {
    *newest = entries.value->empty() ? std::nullopt
                                     : std::optional<int64_t>(entries.value->back().batch_id);
  }
  return points;
}

std::variant<ThermalModel, Problem> device_thermal_model(ServiceContext& context,
                                                         const std::string& device_id) {
  auto points = window_points(context, device_id);
  if (auto* p = std::get_if<Problem>(&points)) return *p;
  return fit_thermal(std::get<std::vector<DriftPoint>>(points));
}

std::optional<wire::UploadDrift> upload_drift(std::span<const DriftPoint> history,
                                              std::optional<int64_t> previous_batch_id,
                                              const Calibration& fitted, int64_t recorded_at_us,
                                              std::optional<double> temperature_c) {
  if (!fitted.accepted) return std::nullopt;
  wire::UploadDrift drift;
  if (history.empty()) {
    drift.verdict = DriftVerdict::stable;
    drift.reason = "no previous calibration to compare with";
    drift.compared = 1;
    return drift;
  }
  // In time order as storage lists the window (recorded_at, then batch id: the new batch's id is
  // the largest, so it goes after every calibration recorded at the same time).
  std::vector<DriftPoint> points(history.begin(), history.end());
  const DriftPoint fresh = drift_point(fitted, recorded_at_us, temperature_c, 0);
  auto after = std::upper_bound(points.begin(), points.end(), fresh.time_us,
                                [](int64_t t, const DriftPoint& p) { return t < p.time_us; });
  points.insert(after, fresh);
  const DriftReport report = analyse_drift(points);
  drift.verdict = report.verdict;
  drift.reason = report.reason;
  drift.against_batch_id = previous_batch_id;
  drift.compared = report.count;
  if (report.latest_change) drift.mahalanobis = report.latest_change->mahalanobis;
  drift.alignment = report.alignment;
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

  auto read = window_points(context, device_id, Window{since_us, until_us, last_n});
  if (auto* p = std::get_if<Problem>(&read)) return problem_reply(*p);
  const std::vector<DriftPoint>& points = std::get<std::vector<DriftPoint>>(read);
  if (points.empty())
    if (auto missing = unknown_device(context, device_id)) return *missing;
  wire::DriftAnswer answer;
  answer.device_id = device_id;
  DriftOptions options;
  options.now_us = now_us();
  options.max_age_s = std::get<Staleness>(staleness).max_age_s;
  options.client_temperature_c = std::get<Staleness>(staleness).temperature_c;
  answer.report = analyse_drift(points, options);
  const UnitSeries series = one_unit_series(points);
  for (const DriftPoint& p : series.points)
    answer.series.push_back({p.batch_id, p.time_us, p.offset, p.radii, p.field_strength, p.rmse,
                             p.temperature_c, p.offset_std, p.radii_std, p.unit, p.alignment});
  answer.left_out_batch_ids = series.left_out_batch_ids;
  return json_reply(200, dump(wire::to_json(answer)));
}

Reply thermal(ServiceContext& context, const ApiRequest& request) {
  const std::string& device_id = request.params.device_id;
  if (!wire::valid_id(device_id)) return invalid_id("device_id");
  auto points = window_points(context, device_id);
  if (auto* p = std::get_if<Problem>(&points)) return problem_reply(*p);
  if (std::get<std::vector<DriftPoint>>(points).empty())
    if (auto missing = unknown_device(context, device_id)) return *missing;
  wire::ThermalAnswer answer;
  answer.device_id = device_id;
  answer.model = fit_thermal(std::get<std::vector<DriftPoint>>(points));
  return json_reply(200, dump(wire::to_json(answer)));
}

}  // namespace magcal::api::drift
