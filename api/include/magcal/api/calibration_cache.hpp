// magcal/api/calibration_cache.hpp — the rendered current-calibration response per device.
//
// GET /v1/devices/{id}/calibration is the hot read path (target ≥ 20,000/s). Its answer only
// changes when the device gets an upload, so the rendered body and its ETag are kept in memory
// and dropped by every upload to that device.
//
// Other writers: the cache only hears of uploads made through this process, so the service also
// registers with storage's change listener (Database::set_change_listener), which invalidates a
// device when any process committed a batch for it. While storage cannot promise to announce
// every change (PostgreSQL's LISTEN connection is down) the cache is disabled: it is emptied and
// stores nothing, so nothing it serves can have missed a change.
//
// Race: a reader may load from the database, an upload may commit and invalidate, and only then
// the reader stores its (now stale) answer. A per-device generation prevents that: the reader
// notes the generation before reading, and put() stores only if no invalidation happened since.
#pragma once

#include <cstdint>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <unordered_map>

namespace magcal::api {

class CalibrationCache {
 public:
  struct Entry {
    std::string etag;
    std::string body;
  };
  // Most devices cached; beyond it the cache is cleared (a crude bound on memory, ~2–8 KB each).
  static constexpr std::size_t kMaxEntries = 10'000;

  std::shared_ptr<const Entry> get(const std::string& device_id) const;
  uint64_t generation(const std::string& device_id) const;
  void put(const std::string& device_id, uint64_t generation_before_read, Entry entry);
  void invalidate(const std::string& device_id);
  void clear();
  // Empties the cache either way; while disabled, get() finds nothing and put() stores nothing.
  void set_enabled(bool enabled);

 private:
  struct Slot {
    uint64_t generation = 0;
    std::shared_ptr<const Entry> entry;
  };
  mutable std::mutex mutex_;
  std::unordered_map<std::string, Slot> slots_;
  uint64_t global_generation_ = 0;  // bumped by clear(); part of every generation
  bool enabled_ = true;
};

}  // namespace magcal::api
