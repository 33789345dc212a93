// idempotency.cpp — Idempotency-Key on the upload routes (see idempotency.hpp for the rules).
#include "idempotency.hpp"

#include <cassert>
#include <variant>

#include "magcal/auth.hpp"

namespace magcal::api {
namespace {

// Longest key taken: the draft sets no limit; 255 holds a UUID or a SHA-256 hex digest many times
// over and bounds what one request makes the database keep.
constexpr std::size_t kMaxKeyLength = 255;
// Expired keys are swept at most this often (µs), and at most kSweepRows per transaction, so the
// sweep's one short write is rare and bounded next to the uploads it shares the writer with.
constexpr int64_t kSweepIntervalUs = 60 * 1'000'000;
constexpr int kSweepRows = 1000;

Problem invalid_key(std::string detail) {
  return {400, "invalid-idempotency-key", std::move(detail)};
}

// The key's text: a bare value, or the draft's Structured Field string "…" (with \" and \\).
std::variant<std::string, Problem> read_key(std::string_view value) {
  std::string key;
  if (!value.empty() && value.front() == '"') {
    if (value.size() < 2 || value.back() != '"')
      return invalid_key("a quoted Idempotency-Key must end with '\"'");
    for (std::size_t i = 1; i + 1 < value.size(); ++i) {
      char c = value[i];
      if (c == '\\') {
        if (i + 2 >= value.size() || (value[i + 1] != '"' && value[i + 1] != '\\'))
          return invalid_key("a quoted Idempotency-Key escapes only \\\" and \\\\");
        c = value[++i];
      } else if (c == '"') {
        return invalid_key("a quoted Idempotency-Key has an unescaped '\"' inside");
      }
      key += c;
    }
  } else {
    key = std::string(value);
  }
  if (key.empty() || key.size() > kMaxKeyLength)
    return invalid_key("Idempotency-Key must be 1-" + std::to_string(kMaxKeyLength) +
                       " characters");
  for (unsigned char c : key)
    if (c < 0x20 || c > 0x7e)
      return invalid_key("Idempotency-Key must be printable ASCII (no control characters)");
  return key;
}

// SHA-256 over every part of the request that shapes what is stored, each part length-prefixed
// so that no two different requests give the same bytes.
std::string fingerprint(const ApiRequest& request) {
  std::string bytes;
  auto part = [&bytes](std::string_view text) {
    bytes += std::to_string(text.size());
    bytes += ':';
    bytes += text;
  };
  part(request.method);
  part(request.path);
  for (const auto& [name, value] : *request.query) {  // a multimap: sorted by name
    part(name);
    part(value);
  }
  part(request.content_type);
  part(request.body);
  return auth::to_hex(auth::sha256(bytes));
}

Reply replay(const storage::StoredResponse& response) {
  Reply reply = json_reply(response.status, response.body);
  if (!response.location.empty()) reply.headers.emplace_back("Location", response.location);
  reply.headers.emplace_back("Idempotent-Replayed", "true");
  return reply;
}

Problem reused() {
  return {422, "idempotency-key-reused",
          "this Idempotency-Key was sent with another request (method, path, query or body "
          "differ); use a new key for a new upload"};
}

Problem in_flight() {
  return {409, "idempotency-key-in-flight",
          "the first request with this Idempotency-Key is still running; retry after it ends"};
}

// Holds (scope, key) as running in this process for the lifetime of the claim.
class Claim {
 public:
  Claim(ServiceContext& context, std::string id) : context_(context), id_(std::move(id)) {
    std::lock_guard lock(context_.keys_mutex);
    held_ = context_.keys_in_flight.insert(id_).second;
  }
  ~Claim() {
    if (!held_) return;
    std::lock_guard lock(context_.keys_mutex);
    context_.keys_in_flight.erase(id_);
  }
  Claim(const Claim&) = delete;
  Claim& operator=(const Claim&) = delete;
  bool held() const { return held_; }

 private:
  ServiceContext& context_;
  std::string id_;
  bool held_ = false;
};

// Keeps a 201 with its key; a failure only costs a rebuilt answer on a later replay.
void keep_answer(ServiceContext& context, const storage::IdempotencyKey& key, const Reply& reply) {
  if (reply.status != 201 || reply.problem) return;
  storage::StoredResponse response{reply.status, "", reply.body};
  for (const auto& [name, value] : reply.headers)
    if (name == "Location") response.location = value;
  storage::Status kept = context.db.store_idempotent_response(key.scope, key.key, response);
  if (!kept.ok()) storage_failure(context, kept);  // counted and logged; the upload is stored
}

void sweep_now_and_then(ServiceContext& context) {
  const int64_t now = now_us();
  int64_t last = context.last_key_sweep_us.load();
  if (now - last < kSweepIntervalUs) return;
  if (!context.last_key_sweep_us.compare_exchange_strong(last, now)) return;  // another thread
  auto swept = context.db.sweep_idempotency_keys(kSweepRows);
  if (!swept.ok()) storage_failure(context, swept.status);
}

// The answer for a key already stored: replay, rebuild a lost answer, or refuse.
Reply answer_stored(ServiceContext& context, const storage::IdempotencyKey& key,
                    const storage::IdempotencyRecord& record,
                    const std::function<Reply(const KeyedUpload&)>& upload) {
  if (record.fingerprint != key.fingerprint) return problem_reply(reused());
  if (record.response) return replay(*record.response);
  Claim claim(context, key.scope + '\n' + key.key);
  if (!claim.held()) return problem_reply(in_flight());
  KeyedUpload rebuild;
  rebuild.already_stored = &record.batches;
  Reply reply = upload(rebuild);
  keep_answer(context, key, reply);
  if (reply.status == 201) reply.headers.emplace_back("Idempotent-Replayed", "true");
  return reply;
}

}  // namespace

Reply with_idempotency(ServiceContext& context, const ApiRequest& request, std::string scope,
                       const std::function<Reply(const KeyedUpload&)>& upload) {
  assert(request.query != nullptr && "the dispatcher always passes the query");
  if (request.idempotency_keys.empty()) return upload(KeyedUpload{});
  if (request.idempotency_keys.size() > 1)
    return problem_reply(invalid_key("send one Idempotency-Key header, not " +
                                     std::to_string(request.idempotency_keys.size())));
  auto text = read_key(request.idempotency_keys.front());
  if (auto* p = std::get_if<Problem>(&text)) return problem_reply(*p);
  const storage::IdempotencyKey key{std::move(scope), std::get<std::string>(std::move(text)),
                                    fingerprint(request)};
  sweep_now_and_then(context);

  auto record = context.db.idempotency_record(key.scope, key.key);
  if (record.ok()) return answer_stored(context, key, *record.value, upload);
  if (record.status.code != storage::StatusCode::not_found)
    return problem_reply(storage_failure(context, record.status));

  Reply reply;
  {
    Claim claim(context, key.scope + '\n' + key.key);
    if (!claim.held()) return problem_reply(in_flight());
    KeyedUpload first;
    first.store = &key;
    reply = upload(first);
    keep_answer(context, key, reply);
  }
  // Another replica stored the key first (the insert was refused whole): answer as for a key
  // found stored.
  if (reply.problem && reply.problem->slug == "idempotency-key-in-flight") {
    auto raced = context.db.idempotency_record(key.scope, key.key);
    if (raced.ok() && (raced.value->fingerprint != key.fingerprint || raced.value->response))
      return answer_stored(context, key, *raced.value, upload);
  }
  return reply;
}

}  // namespace magcal::api
