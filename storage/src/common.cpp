// common.cpp — see common.hpp.
#include "common.hpp"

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

}  // namespace magcal::storage::detail
