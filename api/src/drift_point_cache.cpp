// drift_point_cache.cpp — DriftPointCache (magcal/api/drift_point_cache.hpp).
#include "magcal/api/drift_point_cache.hpp"

#include <algorithm>
#include <cassert>
#include <tuple>

namespace magcal::api {

DriftPointCache::Device& DriftPointCache::touch(const std::string& device_id) {
  auto it = devices_.find(device_id);
  if (it != devices_.end()) {
    recency_.splice(recency_.begin(), recency_, it->second.recency);
    return it->second;
  }
  if (devices_.size() >= kDevices) {
    auto oldest = devices_.find(recency_.back());
    size_ -= oldest->second.points.size();
    devices_.erase(oldest);
    recency_.pop_back();
  }
  recency_.push_front(device_id);
  Device& device = devices_[device_id];
  device.recency = recency_.begin();
  return device;
}

DriftPointCache::Points DriftPointCache::points_of(const std::string& device_id) {
  std::lock_guard lock(mutex_);
  auto it = devices_.find(device_id);
  if (it == devices_.end()) return {};
  recency_.splice(recency_.begin(), recency_, it->second.recency);
  return it->second.points;
}

void DriftPointCache::add(const std::string& device_id, std::span<const DriftPoint> points) {
  if (points.empty()) return;
  std::lock_guard lock(mutex_);
  Points& held = touch(device_id).points;
  for (const DriftPoint& point : points) {
    assert(point.batch_id != 0 && "a cached point names its stored calibration");
    if (held.emplace(point.batch_id, point).second) ++size_;
  }
  while (held.size() > kPointsPerDevice) {
    auto oldest = std::min_element(held.begin(), held.end(), [](const auto& a, const auto& b) {
      return std::tie(a.second.time_us, a.first) < std::tie(b.second.time_us, b.first);
    });
    held.erase(oldest);
    --size_;
  }
}

std::size_t DriftPointCache::size() const {
  std::lock_guard lock(mutex_);
  return size_;
}

}  // namespace magcal::api
