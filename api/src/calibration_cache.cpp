// calibration_cache.cpp — see calibration_cache.hpp for the generation protocol.
#include "magcal/api/calibration_cache.hpp"

namespace magcal::api {

std::shared_ptr<const CalibrationCache::Entry> CalibrationCache::get(
    const std::string& device_id) const {
  std::lock_guard lock(mutex_);
  auto it = slots_.find(device_id);
  return it == slots_.end() || !enabled_ ? nullptr : it->second.entry;
}

uint64_t CalibrationCache::generation(const std::string& device_id) const {
  std::lock_guard lock(mutex_);
  auto it = slots_.find(device_id);
  return (global_generation_ << 32) ^ (it == slots_.end() ? 0 : it->second.generation);
}

void CalibrationCache::put(const std::string& device_id, uint64_t generation_before_read,
                           Entry entry) {
  std::lock_guard lock(mutex_);
  auto it = slots_.find(device_id);
  const uint64_t now =
      (global_generation_ << 32) ^ (it == slots_.end() ? 0 : it->second.generation);
  if (now != generation_before_read) return;  // an upload invalidated meanwhile: don't store stale
  if (!enabled_) return;
  if (it == slots_.end()) {
    if (slots_.size() >= kMaxEntries) {
      slots_.clear();
      ++global_generation_;
      return;
    }
    it = slots_.emplace(device_id, Slot{}).first;
  }
  it->second.entry = std::make_shared<const Entry>(std::move(entry));
}

void CalibrationCache::invalidate(const std::string& device_id) {
  std::lock_guard lock(mutex_);
  // Other replicas announce every device they write to, cached here or not: the slots kept for
  // their generations are bounded like the entries (clearing bumps every generation).
  if (slots_.size() >= kMaxEntries && slots_.find(device_id) == slots_.end()) {
    slots_.clear();
    ++global_generation_;
    return;
  }
  Slot& slot = slots_[device_id];  // keeps the slot (its generation) even for a new device
  ++slot.generation;
  slot.entry.reset();
}

void CalibrationCache::clear() {
  std::lock_guard lock(mutex_);
  slots_.clear();
  ++global_generation_;
}

void CalibrationCache::set_enabled(bool enabled) {
  std::lock_guard lock(mutex_);
  slots_.clear();
  ++global_generation_;
  enabled_ = enabled;
}

}  // namespace magcal::api
