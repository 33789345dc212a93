// service_suits.cpp — drift (issue 4 §1) and suits (issue 4 §2).
//
// Drift: the device's accepted calibrations in the window (since/until, or the last N) are reduced
// to DriftPoints and handed to fit/'s analyse_drift(); this file only renders its report. The
// staleness inputs are the client's: max_age (seconds; default from the server's options) and the
// temperature it is recording at.
//
// Suit upload (POST /v1/suits/{id}/batches): every member batch is parsed first (any client
// mistake refuses the whole upload), then all are fitted in parallel on a few threads, then all
// are stored in one transaction (insert_batches): a suit upload is all or nothing, like a single
// batch. A FitError for any member refuses the whole upload (422 naming the device).
//
// Suit calibration (GET /v1/suits/{id}/calibration): each member's current calibration, one strong
// ETag over the whole rendered answer, `ready` iff every member has an accepted calibration that
// is not stale under the optional max_age / temperature_c parameters.
#include <algorithm>
#include <atomic>
#include <cmath>
#include <set>
#include <thread>

#include "magcal/api/service.hpp"
#include "magcal/wire.hpp"
#include "service_common.hpp"

namespace magcal::api {

using detail::dump;
using detail::json_reply;
using detail::now_us;
using detail::optional_number;
using detail::stored_calibration;
using nlohmann::json;

namespace {

// Most members one suit may have: issue 4 says 7–12, up to 17; 64 leaves room for props.
constexpr std::size_t kMaxSuitMembers = 64;
// Longest member name ("left_forearm"): a label, not a document.
constexpr std::size_t kMaxMemberName = 128;
// Most calibrations a drift window may hold (storage's history bound).
constexpr int64_t kMaxDriftWindow = 1000;

json vec(const Vec3& v) { return json::array({v[0], v[1], v[2]}); }

Reply invalid_id(std::string_view what) {
  return problem_reply({400, "invalid-device-id",
                        std::string(what) + " must be 1-64 characters of A-Z a-z 0-9 . _ : -"});
}

json change_json(const DriftChange& c) {
  return {{"from_batch_id", c.from_batch_id},
          {"to_batch_id", c.to_batch_id},
          {"elapsed_seconds", c.elapsed_s},
          {"offset_delta", vec(c.offset_delta)},
          {"offset_delta_norm", c.offset_delta_norm},
          {"radii_delta", vec(c.radii_delta)},
          {"field_delta", c.field_delta},
          {"mahalanobis", c.mahalanobis},
          {"mahalanobis_squared", c.mahalanobis_squared},
          {"radii_mahalanobis_squared", c.radii_mahalanobis_squared},
          {"covariance_floored", c.covariance_floored},
          {"verdict", std::string(to_string(c.verdict))}};
}

struct Staleness {
  std::optional<double> max_age_s;
  std::optional<double> temperature_c;
};

std::variant<Staleness, Problem> read_staleness(const Query& query,
                                                std::optional<double> default_max_age) {
  Staleness s;
  s.max_age_s = default_max_age;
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

// One member's readiness: its current calibration judged for staleness alone.
struct MemberState {
  bool ready = false;
  std::string reason;
};

MemberState member_state(const std::optional<storage::CalibrationRow>& row,
                         const Staleness& staleness) {
  if (!row) return {false, "no accepted calibration"};
  std::optional<Calibration> c = stored_calibration(*row);
  if (!c) return {false, "stored calibration unreadable"};
  if (!staleness.max_age_s && !staleness.temperature_c) return {true, ""};
  DriftPoint point = drift_point(*c, row->recorded_at_us, row->temperature_c, row->batch_id);
  DriftOptions options;
  options.now_us = now_us();
  options.max_age_s = staleness.max_age_s;
  options.client_temperature_c = staleness.temperature_c;
  DriftReport report = analyse_drift(std::span<const DriftPoint>(&point, 1), options);
  if (!report.stale) return {true, ""};
  std::string reason = "stale";
  for (const std::string& note : report.stale_notes) reason += ": " + note;
  return {false, reason};
}

json suit_json(const storage::Suit& suit) {
  json members = json::array();
  for (const storage::SuitMember& m : suit.members)
    members.push_back({{"device_id", m.device_id}, {"name", m.name}});
  return {{"suit_id", suit.suit_id},
          {"devices", std::move(members)},
          {"updated_at",
           suit.updated_at_us ? json(wire::format_rfc3339(suit.updated_at_us)) : json(nullptr)}};
}

// Runs fit() for every input on up to hardware_concurrency threads.
std::vector<FitResult> fit_all(const std::vector<SampleInput>& inputs) {
  std::vector<std::optional<FitResult>> results(inputs.size());
  std::atomic<std::size_t> next{0};
  auto worker = [&] {
    for (std::size_t i = next++; i < inputs.size(); i = next++) {
      const SampleInput& in = inputs[i];
      results[i] =
          fit(FitRequest{in.samples, in.unit, in.model, FitOptions{true, in.reference_field}});
    }
  };
  const std::size_t threads =
      std::min<std::size_t>(inputs.size(), std::max(1u, std::thread::hardware_concurrency()));
  std::vector<std::thread> pool;
  for (std::size_t t = 1; t < threads; ++t) pool.emplace_back(worker);
  worker();
  for (std::thread& t : pool) t.join();
  std::vector<FitResult> out;
  out.reserve(results.size());
  for (auto& r : results) out.push_back(std::move(*r));
  return out;
}

}  // namespace

namespace detail {

json drift_report_json(const DriftReport& report) {
  json stale_reasons = json::array();
  for (StaleReason r : report.stale_reasons) stale_reasons.push_back(std::string(to_string(r)));
  json out = {
      {"count", report.count},
      {"verdict", std::string(to_string(report.verdict))},
      {"reason", report.reason},
      {"stale", report.stale},
      {"stale_reasons", std::move(stale_reasons)},
      {"stale_notes", report.stale_notes},
      {"age_seconds", optional_number(report.age_s)},
      {"temperature_delta_c", optional_number(report.temperature_delta_c)},
      {"repeatability", nullptr},
      {"latest_change", report.latest_change ? change_json(*report.latest_change) : json(nullptr)},
      {"baseline_change",
       report.baseline_change ? change_json(*report.baseline_change) : json(nullptr)}};
  if (report.repeatability) {
    const Repeatability& r = *report.repeatability;
    out["repeatability"] = {{"count", r.count},
                            {"offset_rmse", vec(r.offset_rmse)},
                            {"radii_rmse", vec(r.radii_rmse)},
                            {"field_rmse", r.field_rmse},
                            {"offset_mean", vec(r.offset_mean)},
                            {"radii_mean", vec(r.radii_mean)},
                            {"field_mean", r.field_mean}};
  }
  return out;
}

}  // namespace detail

Reply Service::drift(const ApiRequest& request) {
  const std::string& device_id = request.params.device_id;
  if (!wire::valid_id(device_id)) return invalid_id("device_id");
  const Query& query = *request.query;
  auto since = query_time(query, "since");
  if (auto* p = std::get_if<Problem>(&since)) return problem_reply(*p);
  auto until = query_time(query, "until");
  if (auto* p = std::get_if<Problem>(&until)) return problem_reply(*p);
  auto last = query_integer(query, "last", 1, kMaxDriftWindow);
  if (auto* p = std::get_if<Problem>(&last)) return problem_reply(*p);
  auto staleness = read_staleness(query, options_.default_max_age_s);
  if (auto* p = std::get_if<Problem>(&staleness)) return problem_reply(*p);
  std::optional<int64_t> since_us, until_us;
  std::optional<int> last_n;
  if (auto* v = std::get_if<int64_t>(&since)) since_us = *v;
  if (auto* v = std::get_if<int64_t>(&until)) until_us = *v;
  if (auto* v = std::get_if<int64_t>(&last)) last_n = static_cast<int>(*v);
  if (since_us && until_us && *since_us > *until_us)
    return problem_reply({400, "invalid-parameter", "since must not be after until"});

  auto rows = db_.accepted_between(device_id, since_us, until_us, last_n);
  if (!rows.ok()) return storage_problem(rows.status, "not-found", "no device '" + device_id + "'");
  if (rows.value->empty()) {
    auto exists = db_.device_exists(device_id);
    if (exists.ok() && !*exists.value)
      return problem_reply({404, "not-found", "no device '" + device_id + "'"});
  }
  std::vector<DriftPoint> points;
  json series = json::array();
  for (const storage::CalibrationRow& row : *rows.value) {
    std::optional<Calibration> c = stored_calibration(row);
    if (!c) continue;
    points.push_back(drift_point(*c, row.recorded_at_us, row.temperature_c, row.batch_id));
    series.push_back({{"batch_id", row.batch_id},
                      {"recorded_at", wire::format_rfc3339(row.recorded_at_us)},
                      {"offset", vec(c->offset)},
                      {"radii", vec(c->radii)},
                      {"field_strength", c->field_strength},
                      {"rmse", c->rmse},
                      {"temperature_c", optional_number(row.temperature_c)},
                      {"offset_std", vec(c->uncertainty.offset_std)},
                      {"radii_std", vec(c->uncertainty.radii_std)},
                      {"unit", std::string(to_string(c->unit))}});
  }
  DriftOptions options;
  options.now_us = now_us();
  options.max_age_s = std::get<Staleness>(staleness).max_age_s;
  options.client_temperature_c = std::get<Staleness>(staleness).temperature_c;
  DriftReport report = analyse_drift(points, options);
  json body = detail::drift_report_json(report);
  body["device_id"] = device_id;
  body["series"] = std::move(series);
  return json_reply(200, dump(body));
}

Reply Service::suits() {
  auto list = db_.suits();
  if (!list.ok()) return storage_problem(list.status, "not-found", "");
  json out = json::array();
  for (const storage::Suit& s : *list.value) out.push_back(suit_json(s));
  return json_reply(200, dump(json{{"suits", std::move(out)}}));
}

Reply Service::suit_put(const ApiRequest& request) {
  const std::string& suit_id = request.params.suit_id;
  if (!wire::valid_id(suit_id)) return invalid_id("suit_id");
  if (!body_kind(request.content_type) || *body_kind(request.content_type) != BodyKind::json)
    return problem_reply({415, "unsupported-media-type", "send application/json"});
  auto doc = parse_json_body(request.body);
  if (auto* p = std::get_if<Problem>(&doc)) return problem_reply(*p);
  const json& body = std::get<json>(doc);
  if (!body.is_object() || !body.contains("devices") || !body["devices"].is_array())
    return problem_reply(
        {400, "malformed-body", "expected {\"devices\": [{\"device_id\": …, \"name\": …}, …]}"});
  const json& list = body["devices"];
  if (list.empty() || list.size() > kMaxSuitMembers)
    return problem_reply({400, "invalid-parameter",
                          "a suit has 1 to " + std::to_string(kMaxSuitMembers) + " devices"});
  storage::Suit suit;
  suit.suit_id = suit_id;
  std::set<std::string> seen;
  for (const json& m : list) {
    storage::SuitMember member;
    if (m.is_string()) {
      member.device_id = m.get<std::string>();
    } else if (m.is_object() && m.contains("device_id") && m["device_id"].is_string()) {
      member.device_id = m["device_id"].get<std::string>();
      if (m.contains("name") && !m["name"].is_null()) {
        if (!m["name"].is_string() ||
            m["name"].get_ref<const std::string&>().size() > kMaxMemberName)
          return problem_reply({400, "invalid-parameter",
                                "a member's name must be a string of at most 128 characters"});
        member.name = m["name"].get<std::string>();
      }
    } else {
      return problem_reply({400, "malformed-body",
                            "each member is a device id string or {\"device_id\", \"name\"}"});
    }
    if (!wire::valid_id(member.device_id))
      return invalid_id("device_id '" + member.device_id.substr(0, 80) + "'");
    if (!seen.insert(member.device_id).second)
      return problem_reply(
          {400, "invalid-parameter", "device '" + member.device_id + "' listed twice"});
    suit.members.push_back(std::move(member));
  }
  auto stored = db_.put_suit(suit);
  if (!stored.ok()) return storage_problem(stored.status, "not-found", "");
  return json_reply(200, dump(suit_json(*stored.value)));
}

Reply Service::suit_get(const ApiRequest& request) {
  const std::string& suit_id = request.params.suit_id;
  if (!wire::valid_id(suit_id)) return invalid_id("suit_id");
  auto suit = db_.get_suit(suit_id);
  if (!suit.ok()) return storage_problem(suit.status, "not-found", "no suit '" + suit_id + "'");
  return json_reply(200, dump(suit_json(*suit.value)));
}

Reply Service::suit_delete(const ApiRequest& request) {
  const std::string& suit_id = request.params.suit_id;
  if (!wire::valid_id(suit_id)) return invalid_id("suit_id");
  auto deleted = db_.delete_suit(suit_id);
  if (!deleted.ok())
    return storage_problem(deleted.status, "not-found", "no suit '" + suit_id + "'");
  Reply r;
  r.status = 204;
  r.content_type.clear();
  return r;
}

Reply Service::suit_calibration(const ApiRequest& request) {
  const std::string& suit_id = request.params.suit_id;
  if (!wire::valid_id(suit_id)) return invalid_id("suit_id");
  auto staleness = read_staleness(*request.query, options_.default_max_age_s);
  if (auto* p = std::get_if<Problem>(&staleness)) return problem_reply(*p);
  auto suit = db_.get_suit(suit_id);
  if (!suit.ok()) return storage_problem(suit.status, "not-found", "no suit '" + suit_id + "'");

  bool ready = true;
  json devices = json::array();
  json not_ready = json::array();
  for (const storage::SuitMember& m : suit.value->members) {
    auto row = db_.current_calibration(m.device_id);
    if (!row.ok() && row.status.code != storage::StatusCode::not_found)
      return storage_problem(row.status, "not-found", "");
    MemberState state =
        member_state(row.ok() ? row.value : std::nullopt, std::get<Staleness>(staleness));
    json entry = {
        {"device_id", m.device_id}, {"name", m.name},
        {"ready", state.ready},     {"reason", state.ready ? json(nullptr) : json(state.reason)},
        {"batch_id", nullptr},      {"recorded_at", nullptr},
        {"calibration", nullptr}};
    if (row.ok()) {
      entry["batch_id"] = row.value->batch_id;
      entry["recorded_at"] = wire::format_rfc3339(row.value->recorded_at_us);
      entry["temperature_c"] = optional_number(row.value->temperature_c);
      json cal = json::parse(row.value->calibration_json, nullptr, false);
      if (!cal.is_discarded()) entry["calibration"] = std::move(cal);
    }
    if (!state.ready) {
      ready = false;
      not_ready.push_back({{"device_id", m.device_id}, {"reason", state.reason}});
    }
    devices.push_back(std::move(entry));
  }
  json body = {{"suit_id", suit_id},
               {"ready", ready},
               {"devices", std::move(devices)},
               {"not_ready", std::move(not_ready)}};
  std::string text = dump(body);
  std::string etag = strong_etag(text);
  Reply reply = json_reply(200, std::move(text));
  reply.headers.emplace_back("ETag", etag);
  reply.headers.emplace_back("Cache-Control", "no-cache");
  if (!request.if_none_match.empty() && etag_matches(request.if_none_match, etag)) {
    reply.status = 304;
    reply.body.clear();
  }
  return reply;
}

Reply Service::suit_upload(const ApiRequest& request) {
  const std::string& suit_id = request.params.suit_id;
  if (!wire::valid_id(suit_id)) return invalid_id("suit_id");
  if (!body_kind(request.content_type) || *body_kind(request.content_type) != BodyKind::json)
    return problem_reply({415, "unsupported-media-type", "send application/json"});
  auto doc = parse_json_body(request.body);
  if (auto* p = std::get_if<Problem>(&doc)) return problem_reply(*p);
  const json& body = std::get<json>(doc);
  if (!body.is_object())
    return problem_reply({400, "malformed-body", "the body must be a JSON object"});
  auto batches_it = body.find("batches");
  if (batches_it == body.end() || !batches_it->is_object() || batches_it->empty())
    return problem_reply(
        {400, "malformed-body", "expected \"batches\": {\"<device_id>\": {\"samples\": […]}, …}"});

  // Suit-level defaults: the same fields as a single upload, minus samples.
  json defaults_doc = body;
  defaults_doc.erase("batches");
  defaults_doc["samples"] = json::array();
  auto defaults = sample_input_from_json(defaults_doc, true, SampleInput{});
  if (auto* p = std::get_if<Problem>(&defaults)) return problem_reply(*p);
  SampleInput& base = std::get<SampleInput>(defaults);

  auto suit = db_.get_suit(suit_id);
  if (!suit.ok()) return storage_problem(suit.status, "not-found", "no suit '" + suit_id + "'");
  std::set<std::string> members;
  for (const storage::SuitMember& m : suit.value->members) members.insert(m.device_id);

  std::vector<std::string> device_ids;
  std::vector<SampleInput> inputs;
  for (auto it = batches_it->begin(); it != batches_it->end(); ++it) {
    const std::string& device_id = it.key();
    if (!wire::valid_id(device_id))
      return invalid_id("device_id '" + device_id.substr(0, 80) + "'");
    if (!members.count(device_id))
      return problem_reply(
          {400, "invalid-parameter",
           "device '" + device_id + "' is not a member of suit '" + suit_id + "'"});
    auto parsed = sample_input_from_json(it.value(), true, base);
    if (auto* p = std::get_if<Problem>(&parsed)) {
      Problem problem = *p;
      problem.detail = "device '" + device_id + "': " + problem.detail;
      return problem_reply(problem);
    }
    device_ids.push_back(device_id);
    inputs.push_back(std::move(std::get<SampleInput>(parsed)));
  }

  std::vector<FitResult> results = fit_all(inputs);
  for (std::size_t i = 0; i < results.size(); ++i) {
    count_fit(results[i]);
    if (auto* e = std::get_if<FitError>(&results[i])) {
      Problem problem = problem_from_fit_error(*e);
      problem.detail = "device '" + device_ids[i] + "': " + problem.detail;
      return problem_reply(problem);
    }
  }

  const int64_t received_us = now_us();
  std::vector<std::optional<storage::CalibrationRow>> previous(inputs.size());
  std::vector<storage::NewBatch> batches(inputs.size());
  std::vector<storage::NewCalibration> stored(inputs.size());
  std::vector<json> docs(inputs.size());
  for (std::size_t i = 0; i < inputs.size(); ++i) {
    auto prev = db_.current_calibration(device_ids[i]);
    if (!prev.ok() && prev.status.code != storage::StatusCode::not_found)
      return storage_problem(prev.status, "not-found", "");
    if (prev.ok()) previous[i] = prev.value;
    const Calibration& c = std::get<Calibration>(results[i]);
    docs[i] = wire::to_json(c);
    batches[i].device_id = device_ids[i];
    batches[i].samples = std::move(inputs[i].samples);
    batches[i].unit = std::string(to_string(inputs[i].unit));
    batches[i].source_format = "json";
    batches[i].recorded_at_us = inputs[i].recorded_at_us.value_or(received_us);
    batches[i].temperature_c = inputs[i].temperature_c;
    batches[i].meta_json = inputs[i].meta_json;
    batches[i].suit_id = suit_id;
    stored[i].accepted = c.accepted;
    stored[i].model = std::string(to_string(c.model));
    stored[i].rmse = c.rmse;
    json reasons = json::array();
    for (Reason r : c.reasons) reasons.push_back(std::string(to_string(r)));
    stored[i].reasons_json = dump(reasons);
    stored[i].calibration_json = dump(docs[i]);
  }
  auto refs = db_.insert_batches(batches, stored);
  for (const std::string& id : device_ids) cache_.invalidate(id);
  if (!refs.ok()) return storage_problem(refs.status, "not-found", "");

  json devices = json::array();
  bool all_accepted = true;
  for (std::size_t i = 0; i < inputs.size(); ++i) {
    const Calibration& c = std::get<Calibration>(results[i]);
    all_accepted = all_accepted && c.accepted;
    json reasons = json::array();
    for (Reason r : c.reasons) reasons.push_back(std::string(to_string(r)));
    devices.push_back({{"device_id", device_ids[i]},
                       {"batch_id", (*refs.value)[i].batch_id},
                       {"accepted", c.accepted},
                       {"reasons", std::move(reasons)},
                       {"drift", detail::upload_drift(previous[i], c, batches[i].recorded_at_us,
                                                      batches[i].temperature_c)},
                       {"calibration", std::move(docs[i])}});
  }
  // Suit readiness after this upload: every member has an accepted current calibration.
  bool ready = true;
  json not_ready = json::array();
  for (const storage::SuitMember& m : suit.value->members) {
    auto row = db_.current_calibration(m.device_id);
    if (!row.ok()) {
      ready = false;
      not_ready.push_back({{"device_id", m.device_id}, {"reason", "no accepted calibration"}});
    }
  }
  json response = {{"suit_id", suit_id},
                   {"ready", ready},
                   {"all_accepted", all_accepted},
                   {"devices", std::move(devices)},
                   {"not_ready", std::move(not_ready)}};
  return json_reply(201, dump(response));
}

}  // namespace magcal::api
