// magcal/api/drift_point_cache.hpp — the drift points of stored calibrations, per device.
//
// Every upload judges drift over its device's window (the newest 200 accepted calibrations), and
// so do GET …/drift and …/thermal. Turning a stored calibration into a DriftPoint means reading
// its row and parsing its whole document (coverage cells, covariances, residuals). A stored
// calibration never changes — its batch id names the same row for ever, on every replica — so a
// point derived from it stays right for ever and the cache needs no invalidation at all: with it
// a window read costs one index range scan (storage reads only the keys of the points held here,
// Database::accepted_between's `known`) plus the rows of the calibrations stored since.
//
// Points are only ever derived from stored rows (never from the in-memory fit an upload made),
// so a window read through the cache gives exactly the points a cold read gives.
//
// Bound: the points of at most kDevices devices, least recently used first out, and per device
// the kPointsPerDevice newest (by recording time, then batch id) — more than the default window,
// so a device's window fits whole. At ~410 bytes a point (368 of DriftPoint, the rest its map
// node) that is at most ~13 MB, reached only with more than kDevices busy devices; a studio's
// suits (17 devices each) stay far below.
#pragma once

#include <cstddef>
#include <cstdint>
#include <list>
#include <mutex>
#include <span>
#include <string>
#include <unordered_map>

#include "magcal/series.hpp"

namespace magcal::api {

class DriftPointCache {
 public:
  // Devices whose points are held: a few studios' suits, or the bench's 64 devices, whole.
  static constexpr std::size_t kDevices = 128;
  // Newest points held per device: the default window (200) and a margin for back-dated uploads.
  static constexpr std::size_t kPointsPerDevice = 256;

  using Points = std::unordered_map<int64_t, DriftPoint>;  // by batch id

  // A copy of the points held for device_id (empty if none); marks the device recently used.
  Points points_of(const std::string& device_id);

  // Keeps `points` for device_id. Takes points derived from that device's stored calibrations
  // (each batch_id set); a point already held is kept as it is. Then drops the oldest points
  // beyond kPointsPerDevice and the least recently used device beyond kDevices.
  void add(const std::string& device_id, std::span<const DriftPoint> points);

  // How many points are held, over all devices.
  std::size_t size() const;

 private:
  struct Device {
    Points points;
    std::list<std::string>::iterator recency;  // its place in recency_
  };
  Device& touch(const std::string& device_id);  // with mutex_ held

  mutable std::mutex mutex_;
  std::unordered_map<std::string, Device> devices_;
  std::list<std::string> recency_;  // most recently used first
  std::size_t size_ = 0;
};

}  // namespace magcal::api
