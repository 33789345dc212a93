// common.cpp — see common.hpp.
#include "common.hpp"

#include <charconv>
#include <chrono>
#include <cmath>
#include <set>

#include "codec.hpp"

namespace magcal::storage::detail {
namespace {

// |a - b| without overflow (times may be anywhere in int64).
uint64_t distance(int64_t a, int64_t b) {
  return a > b ? static_cast<uint64_t>(a) - static_cast<uint64_t>(b)
               : static_cast<uint64_t>(b) - static_cast<uint64_t>(a);
}

}  // namespace

int64_t now_us() {
  return std::chrono::duration_cast<std::chrono::microseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

Status check_id(std::string_view what, const std::string& id) {
  if (id.empty()) return invalid(std::string(what) + " is empty");
  if (id.size() > kMaxIdLength) return invalid(std::string(what) + " is too long");
  return {};
}

Status check_new_batch(const NewBatch& batch) {
  Status status = check_id("device_id", batch.device_id);
  if (!status.ok()) return status;
  if (batch.temperature_c && !std::isfinite(*batch.temperature_c)) {
    return invalid("temperature_c is not finite");
  }
  if (!batch.accel.empty() && batch.accel.size() != batch.samples.size()) {
    return invalid("accel has " + std::to_string(batch.accel.size()) + " samples, samples " +
                   std::to_string(batch.samples.size()));
  }
  if (batch.accel.empty() != !batch.accel_convention) {
    return invalid("accel_convention is set exactly when accel is given");
  }
  if (batch.accel_convention && *batch.accel_convention != "specific_force" &&
      *batch.accel_convention != "gravity") {
    return invalid("accel_convention must be specific_force or gravity");
  }
  return {};
}

Status check_new_batches(const std::vector<NewBatch>& batches,
                         const std::vector<NewCalibration>& calibrations) {
  if (batches.empty()) return invalid("no batches");
  if (batches.size() != calibrations.size()) {
    return invalid("batches and calibrations differ in number");
  }
  for (const NewBatch& batch : batches) {
    Status status = check_new_batch(batch);
    if (!status.ok()) return status;
  }
  return {};
}

void replaced_within_call(const std::vector<NewBatch>& batches,
                          const std::vector<NewCalibration>& calibrations, int64_t created_at_us,
                          std::vector<BatchRef>& refs) {
  for (size_t i = 0; i < refs.size(); ++i) {
    if (!refs[i].current) continue;
    const int64_t recorded_i = batches[i].recorded_at_us.value_or(created_at_us);
    for (size_t j = i + 1; j < refs.size() && refs[i].current; ++j) {
      if (batches[j].device_id == batches[i].device_id && calibrations[j].accepted &&
          batches[j].recorded_at_us.value_or(created_at_us) >= recorded_i)
        refs[i].current = false;
    }
  }
}

Status check_suit(const Suit& suit) {
  Status status = check_id("suit_id", suit.suit_id);
  std::set<std::string_view> seen;
  for (const SuitMember& member : suit.members) {
    if (!status.ok()) break;
    status = check_id("member device_id", member.device_id);
    if (status.ok() && !seen.insert(member.device_id).second) {
      status = invalid("device " + member.device_id + " is listed twice in suit " + suit.suit_id);
    }
  }
  return status;
}

Status check_history_request(int limit, const std::optional<std::string>& cursor,
                             int64_t& position_recorded_at_us, int64_t& position_batch_id) {
  if (limit < kMinPageLimit || limit > kMaxPageLimit) return invalid("limit must be 1..1000");
  position_recorded_at_us = kLatest;
  position_batch_id = kLatest;
  if (cursor) {
    std::optional<CursorPosition> decoded = decode_cursor(*cursor);
    if (!decoded) return invalid("invalid cursor");
    position_recorded_at_us = decoded->recorded_at_us;
    position_batch_id = decoded->batch_id;
  }
  return {};
}

Status check_device_page_request(int limit, const std::optional<std::string>& cursor,
                                 std::string& after) {
  if (limit < kMinPageLimit || limit > kMaxPageLimit) return invalid("limit must be 1..1000");
  after.clear();
  if (cursor) {
    std::optional<std::string> decoded = decode_device_cursor(*cursor);
    if (!decoded) return invalid("invalid cursor");
    after = std::move(*decoded);
  }
  return {};
}

void finish_device_page(DevicePage& page, int limit) {
  if (page.items.size() <= static_cast<size_t>(limit)) return;
  page.items.resize(static_cast<size_t>(limit));
  page.next_cursor = encode_device_cursor(page.items.back().device_id);
}

Status check_window(int64_t since_us, int64_t until_us, std::optional<int> last_n) {
  if (since_us > until_us) return invalid("since is after until");
  if (last_n && *last_n < 1) return invalid("last must be at least 1");
  return {};
}

void finish_history_page(Page& page, int limit) {
  if (page.items.size() <= static_cast<size_t>(limit)) return;
  page.items.resize(static_cast<size_t>(limit));
  const CalibrationRow& last = page.items.back();
  page.next_cursor = encode_cursor({last.recorded_at_us, last.batch_id});
}

std::optional<CalibrationRow> pick_nearest(std::optional<CalibrationRow> before,
                                           std::optional<CalibrationRow> after, int64_t at_us) {
  if (before && after) {
    const bool after_is_closer =
        distance(after->recorded_at_us, at_us) < distance(at_us, before->recorded_at_us);
    return after_is_closer ? std::move(after) : std::move(before);
  }
  return before ? std::move(before) : std::move(after);
}

void ChangeAnnouncer::set(ChangeListener listener) {
  std::lock_guard lock(mutex_);
  listener_ = std::move(listener);
  if (listener_) listener_(Change{Change::Kind::everything, {}, live_});
}

void ChangeAnnouncer::set_live(bool live) {
  std::lock_guard lock(mutex_);
  live_ = live;
  if (listener_) listener_(Change{Change::Kind::everything, {}, live_});
}

void ChangeAnnouncer::announce(const Change& change) {
  std::lock_guard lock(mutex_);
  if (listener_) listener_(change);
}

void ChangeAnnouncer::devices(const std::vector<NewBatch>& batches) {
  std::set<std::string_view> seen;
  for (const NewBatch& batch : batches) {
    if (seen.insert(batch.device_id).second) device(batch.device_id);
  }
}

void ChangeAnnouncer::device(const std::string& device_id) {
  announce(Change{Change::Kind::device, device_id, true});
}

void ChangeAnnouncer::suit(const std::string& suit_id) {
  announce(Change{Change::Kind::suit, suit_id, true});
}

Status check_idempotency_key(const IdempotencyKey& key) {
  Status status = check_id("idempotency scope", key.scope);
  if (status.ok()) status = check_id("idempotency key", key.key);
  if (status.ok()) status = check_id("idempotency fingerprint", key.fingerprint);
  return status;
}

std::string encode_batch_ids(const std::vector<BatchRef>& refs) {
  std::string text = "[";
  for (size_t i = 0; i < refs.size(); ++i) {
    if (i > 0) text += ',';
    text += std::to_string(refs[i].batch_id);
  }
  return text + "]";
}

std::optional<std::vector<int64_t>> decode_batch_ids(std::string_view text) {
  if (text.size() < 2 || text.front() != '[' || text.back() != ']') return std::nullopt;
  text = text.substr(1, text.size() - 2);
  std::vector<int64_t> ids;
  while (!text.empty()) {
    int64_t id = 0;
    const auto [end, error] = std::from_chars(text.data(), text.data() + text.size(), id);
    if (error != std::errc{}) return std::nullopt;
    ids.push_back(id);
    text.remove_prefix(static_cast<size_t>(end - text.data()));
    if (!text.empty()) {
      if (text.front() != ',') return std::nullopt;
      text.remove_prefix(1);
    }
  }
  return ids;
}

Status idempotency_key_taken(const IdempotencyKey& key) {
  return {StatusCode::conflict, "idempotency key already stored in " + key.scope};
}

}  // namespace magcal::storage::detail
