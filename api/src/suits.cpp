// suits.cpp — the suit routes: definitions (list, PUT, GET, DELETE), the suit calibration and the
// suit upload.
//
// A suit is ready when every member has a usable current calibration: one accepted, readable, and
// not stale under the staleness settings (drift.hpp) — member_readiness() below is that one
// definition, used by GET …/calibration (settings from the query) and after a suit upload
// (the server's default settings).
//
// Suit upload (POST /v1/suits/{id}/batches): every member batch is parsed first (any client
// mistake refuses the whole upload), then the upload pipeline (upload.hpp) fits them in parallel
// and stores all in one transaction: all or nothing, like a single batch.
#include <set>

#include "drift.hpp"
#include "handlers.hpp"
#include "magcal/wire.hpp"
#include "magcal/wire/responses.hpp"
#include "upload.hpp"

namespace magcal::api::suits {
namespace {

using nlohmann::json;

// Most members one suit may have: a motion-capture suit carries 7–12 IMUs, up to 17; 64 leaves
// room for props.
constexpr std::size_t kMaxSuitMembers = 64;
// Longest member name ("left_forearm"): a label, not a document.
constexpr std::size_t kMaxMemberName = 128;

wire::SuitBody suit_body(const storage::Suit& suit) {
  wire::SuitBody body;
  body.suit_id = suit.suit_id;
  for (const storage::SuitMember& m : suit.members) body.devices.push_back({m.device_id, m.name});
  if (suit.updated_at_us) body.updated_at_us = suit.updated_at_us;
  return body;
}

// A storage failure of a route about one suit: not_found means there is no such suit.
Reply suit_failure(ServiceContext& context, const storage::Status& status,
                   const std::string& suit_id) {
  return problem_reply(storage_failure(context, status, "not-found", "no suit '" + suit_id + "'"));
}

// 415 unless the body is JSON (suit routes take no CSV).
std::optional<Reply> require_json(const ApiRequest& request) {
  if (body_kind(request.content_type) != BodyKind::json)
    return problem_reply({415, "unsupported-media-type", "send application/json"});
  return std::nullopt;
}

// One member's state: its current calibration (if any) and whether it is usable. A storage
// failure other than "none accepted" is returned as the status; a stored document that does not
// read back as read_stored_document's 503 (a server-side fault, never a member silently without
// its alignment).
std::variant<wire::SuitMemberCalibration, storage::Status, Problem> member_readiness(
    ServiceContext& context, const storage::SuitMember& member, const drift::Staleness& staleness) {
  auto row = context.db.current_calibration(member.device_id);
  if (!row.ok() && row.status.code != storage::StatusCode::not_found) return row.status;
  wire::SuitMemberCalibration state;
  state.device_id = member.device_id;
  state.name = member.name;
  if (row.ok()) {
    auto document = read_stored_document(*row.value);
    if (auto* p = std::get_if<Problem>(&document)) return *p;
    StoredDocument& read = std::get<StoredDocument>(document);
    state.batch_id = row.value->batch_id;
    state.recorded_at_us = row.value->recorded_at_us;
    state.temperature_c = row.value->temperature_c;
    state.calibration = std::move(read.calibration);
    state.alignment = std::move(read.alignment);
  }
  state.reason =
      drift::not_ready_reason(row.ok() ? &*row.value : nullptr,
                              state.calibration ? &*state.calibration : nullptr, staleness);
  state.ready = !state.reason;
  return state;
}

// Parses one member of a PUT body: a device id string, or {"device_id", "name"?}.
std::variant<storage::SuitMember, Reply> parse_member(const json& m) {
  storage::SuitMember member;
  if (m.is_string()) {
    member.device_id = m.get<std::string>();
  } else if (m.is_object() && m.contains("device_id") && m["device_id"].is_string()) {
    member.device_id = m["device_id"].get<std::string>();
    if (m.contains("name") && !m["name"].is_null()) {
      if (!m["name"].is_string() || m["name"].get_ref<const std::string&>().size() > kMaxMemberName)
        return problem_reply({400, "invalid-parameter",
                              "a member's name must be a string of at most " +
                                  std::to_string(kMaxMemberName) + " characters"});
      member.name = m["name"].get<std::string>();
    }
  } else {
    return problem_reply(
        {400, "malformed-body", "each member is a device id string or {\"device_id\", \"name\"}"});
  }
  if (!wire::valid_id(member.device_id))
    return invalid_id("device_id '" + member.device_id.substr(0, 80) + "'");
  return member;
}

}  // namespace

Reply list(ServiceContext& context) {
  auto listed = context.db.suits();
  if (!listed.ok()) return problem_reply(storage_failure(context, listed.status));
  wire::SuitList body;
  for (const storage::Suit& s : *listed.value) body.suits.push_back(suit_body(s));
  return json_reply(200, dump(wire::to_json(body)));
}

Reply put(ServiceContext& context, const ApiRequest& request) {
  const std::string& suit_id = request.params.suit_id;
  if (!wire::valid_id(suit_id)) return invalid_id("suit_id");
  if (auto refused = require_json(request)) return *refused;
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
    auto member = parse_member(m);
    if (auto* refused = std::get_if<Reply>(&member)) return *refused;
    storage::SuitMember& parsed = std::get<storage::SuitMember>(member);
    if (!seen.insert(parsed.device_id).second)
      return problem_reply(
          {400, "invalid-parameter", "device '" + parsed.device_id + "' listed twice"});
    suit.members.push_back(std::move(parsed));
  }
  auto stored = context.db.put_suit(suit);
  if (!stored.ok()) return problem_reply(storage_failure(context, stored.status));
  return json_reply(200, dump(wire::to_json(suit_body(*stored.value))));
}

Reply get(ServiceContext& context, const ApiRequest& request) {
  const std::string& suit_id = request.params.suit_id;
  if (!wire::valid_id(suit_id)) return invalid_id("suit_id");
  auto suit = context.db.get_suit(suit_id);
  if (!suit.ok()) return suit_failure(context, suit.status, suit_id);
  return json_reply(200, dump(wire::to_json(suit_body(*suit.value))));
}

Reply remove(ServiceContext& context, const ApiRequest& request) {
  const std::string& suit_id = request.params.suit_id;
  if (!wire::valid_id(suit_id)) return invalid_id("suit_id");
  auto deleted = context.db.delete_suit(suit_id);
  if (!deleted.ok()) return suit_failure(context, deleted.status, suit_id);
  Reply r;
  r.status = 204;
  r.content_type.clear();
  return r;
}

Reply calibration(ServiceContext& context, const ApiRequest& request) {
  const std::string& suit_id = request.params.suit_id;
  if (!wire::valid_id(suit_id)) return invalid_id("suit_id");
  auto staleness = drift::read_staleness(*request.query, context.options.default_max_age_s);
  if (auto* p = std::get_if<Problem>(&staleness)) return problem_reply(*p);
  auto suit = context.db.get_suit(suit_id);
  if (!suit.ok()) return suit_failure(context, suit.status, suit_id);
  wire::SuitCalibration body;
  body.suit_id = suit_id;
  body.ready = true;
  for (const storage::SuitMember& m : suit.value->members) {
    auto state = member_readiness(context, m, std::get<drift::Staleness>(staleness));
    if (auto* failed = std::get_if<storage::Status>(&state))
      return problem_reply(storage_failure(context, *failed));
    if (auto* unreadable = std::get_if<Problem>(&state)) return problem_reply(*unreadable);
    wire::SuitMemberCalibration& member = std::get<wire::SuitMemberCalibration>(state);
    if (!member.ready) {
      body.ready = false;
      body.not_ready.push_back({member.device_id, *member.reason});
    }
    body.devices.push_back(std::move(member));
  }
  std::string text = dump(wire::to_json(body));
  std::string etag = strong_etag(text);
  return with_etag(json_reply(200, std::move(text)), etag, request.if_none_match);
}

namespace {

// The suit upload itself (parse, pipeline, readiness), under `keyed` (idempotency.hpp).
Reply keyed_upload(ServiceContext& context, const ApiRequest& request, const KeyedUpload& keyed) {
  const std::string& suit_id = request.params.suit_id;
  if (auto refused = require_json(request)) return *refused;
  auto doc = parse_json_body(request.body);
  if (auto* p = std::get_if<Problem>(&doc)) return problem_reply(*p);
  const json& body = std::get<json>(doc);
  if (!body.is_object())
    return problem_reply({400, "malformed-body", "the body must be a JSON object"});
  auto batches_it = body.find("batches");
  if (batches_it == body.end() || !batches_it->is_object() || batches_it->empty())
    return problem_reply(
        {400, "malformed-body", "expected \"batches\": {\"<device_id>\": {\"samples\": […]}, …}"});

  // Suit-level defaults: the same fields as a single upload, minus samples (and accel: the
  // accelerometer samples belong to one member's batch, like its magnetometer samples).
  if (body.contains("accel"))
    return problem_reply(
        {400, "malformed-body", "'accel' goes in each member's batch, beside its 'samples'"});
  json defaults_doc = body;
  defaults_doc.erase("batches");
  defaults_doc["samples"] = json::array();
  auto defaults = sample_input_from_json(defaults_doc, true, SampleInput{});
  if (auto* p = std::get_if<Problem>(&defaults)) return problem_reply(*p);
  const SampleInput& base = std::get<SampleInput>(defaults);

  auto suit = context.db.get_suit(suit_id);
  if (!suit.ok()) return suit_failure(context, suit.status, suit_id);
  std::set<std::string> members;
  for (const storage::SuitMember& m : suit.value->members) members.insert(m.device_id);

  Upload batch;
  batch.suit_id = suit_id;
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
    batch.items.push_back({device_id, std::move(std::get<SampleInput>(parsed))});
  }

  batch.keyed = keyed;
  auto stored = run_upload(context, std::move(batch));
  if (auto* p = std::get_if<Problem>(&stored)) return problem_reply(*p);
  wire::SuitUploadAnswer answer;
  answer.suit_id = suit_id;
  answer.devices = std::move(std::get<std::vector<wire::UploadResult>>(stored));
  answer.all_accepted = true;
  for (const wire::UploadResult& r : answer.devices)
    answer.all_accepted = answer.all_accepted && r.calibration.accepted;
  // Readiness after this upload, under the server's default staleness settings.
  const drift::Staleness defaults_only{context.options.default_max_age_s, std::nullopt};
  answer.ready = true;
  for (const storage::SuitMember& m : suit.value->members) {
    auto state = member_readiness(context, m, defaults_only);
    std::optional<std::string> reason;
    if (auto* failed = std::get_if<storage::Status>(&state)) {
      storage_failure(context, *failed);  // counted and logged; the upload itself is stored
      reason = "unknown: the database did not answer";
    } else if (auto* unreadable = std::get_if<Problem>(&state)) {
      reason = "unknown: " + unreadable->detail;  // logged by read_stored_document
    } else {
      reason = std::get<wire::SuitMemberCalibration>(state).reason;
    }
    if (reason) {
      answer.ready = false;
      answer.not_ready.push_back({m.device_id, *reason});
    }
  }
  return json_reply(201, dump(wire::to_json(answer)));
}

}  // namespace

Reply upload(ServiceContext& context, const ApiRequest& request) {
  const std::string& suit_id = request.params.suit_id;
  if (!wire::valid_id(suit_id)) return invalid_id("suit_id");
  return with_idempotency(context, request, "suit:" + suit_id, [&](const KeyedUpload& keyed) {
    return keyed_upload(context, request, keyed);
  });
}

}  // namespace magcal::api::suits
