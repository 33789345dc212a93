// DriftPointCache: what it keeps, per device and in all, and what it drops first.
#include "magcal/api/drift_point_cache.hpp"

#include <gtest/gtest.h>

#include <string>
#include <vector>

namespace magcal::api {
namespace {

DriftPoint point(int64_t batch_id, int64_t time_us) {
  DriftPoint p;
  p.batch_id = batch_id;
  p.time_us = time_us;
  p.field_strength = 50.0 + static_cast<double>(batch_id);
  return p;
}

TEST(DriftPointCache, KeepsThePointsItWasGivenPerDevice) {
  DriftPointCache cache;
  EXPECT_TRUE(cache.points_of("a").empty());
  const std::vector<DriftPoint> a = {point(1, 10), point(2, 20)};
  cache.add("a", a);
  cache.add("b", std::vector<DriftPoint>{point(3, 5)});
  DriftPointCache::Points held = cache.points_of("a");
  ASSERT_EQ(held.size(), 2u);
  EXPECT_EQ(held.at(2).field_strength, 52.0);
  EXPECT_FALSE(held.contains(3)) << "another device's point";
  // A point already held stays as it was (it was derived from the same immutable row).
  DriftPoint other = point(1, 10);
  other.field_strength = -1.0;
  cache.add("a", std::vector<DriftPoint>{other});
  EXPECT_EQ(cache.points_of("a").at(1).field_strength, 51.0);
  EXPECT_EQ(cache.size(), 3u);
}

TEST(DriftPointCache, KeepsTheNewestPointsOfADevice) {
  DriftPointCache cache;
  std::vector<DriftPoint> points;
  const int64_t n = DriftPointCache::kPointsPerDevice + 10;
  // Added newest first, so that the ones dropped are not simply the first added.
  for (int64_t i = n; i >= 1; --i) points.push_back(point(i, 1000 * i));
  cache.add("a", points);
  DriftPointCache::Points held = cache.points_of("a");
  EXPECT_EQ(held.size(), DriftPointCache::kPointsPerDevice);
  for (int64_t i = 1; i <= 10; ++i) EXPECT_FALSE(held.contains(i)) << i;
  EXPECT_TRUE(held.contains(11));
  EXPECT_TRUE(held.contains(n));
  EXPECT_EQ(cache.size(), DriftPointCache::kPointsPerDevice);
}

TEST(DriftPointCache, DropsTheLeastRecentlyUsedDevice) {
  DriftPointCache cache;
  for (std::size_t i = 0; i < DriftPointCache::kDevices; ++i) {
    std::string device = "d";  // (not "d" + to_string: GCC 12 warns falsely, -Wrestrict)
    device += std::to_string(i);
    cache.add(device, std::vector<DriftPoint>{point(int64_t(i) + 1, 0)});
  }
  EXPECT_FALSE(cache.points_of("d0").empty());  // now the most recently used
  cache.add("new", std::vector<DriftPoint>{point(100000, 0)});
  EXPECT_FALSE(cache.points_of("d0").empty());
  EXPECT_TRUE(cache.points_of("d1").empty()) << "the least recently used device goes first";
  EXPECT_FALSE(cache.points_of("new").empty());
  EXPECT_EQ(cache.size(), DriftPointCache::kDevices);
}

}  // namespace
}  // namespace magcal::api
