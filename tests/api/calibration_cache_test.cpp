// CalibrationCache: what the change listener relies on — invalidate() drops an entry and makes an
// in-flight read's put() a no-op; set_enabled(false) empties the cache and refuses to store or
// serve until set_enabled(true) (storage could not promise to announce every change meanwhile);
// slots kept for announced devices stay bounded.
#include <gtest/gtest.h>

#include "magcal/api/calibration_cache.hpp"

namespace magcal::api {
namespace {

TEST(CalibrationCache, InvalidateDropsTheEntryAndAnInFlightPut) {
  CalibrationCache cache;
  cache.put("d", cache.generation("d"), {"\"1\"", "one"});
  ASSERT_NE(cache.get("d"), nullptr);
  const uint64_t before_read = cache.generation("d");
  cache.invalidate("d");  // another replica committed meanwhile
  EXPECT_EQ(cache.get("d"), nullptr);
  cache.put("d", before_read, {"\"1\"", "stale"});
  EXPECT_EQ(cache.get("d"), nullptr) << "a read begun before the change must not be stored";
}

TEST(CalibrationCache, DisabledStoresAndServesNothingUntilEnabled) {
  CalibrationCache cache;
  cache.put("d", cache.generation("d"), {"\"1\"", "one"});
  cache.set_enabled(false);
  EXPECT_EQ(cache.get("d"), nullptr);
  cache.put("d", cache.generation("d"), {"\"2\"", "two"});
  EXPECT_EQ(cache.get("d"), nullptr);
  const uint64_t before_read = cache.generation("d");
  cache.set_enabled(true);
  cache.put("d", before_read, {"\"2\"", "read while not listening"});
  EXPECT_EQ(cache.get("d"), nullptr) << "enabling flushes what was read while disabled";
  cache.put("d", cache.generation("d"), {"\"3\"", "three"});
  ASSERT_NE(cache.get("d"), nullptr);
  EXPECT_EQ(cache.get("d")->body, "three");
}

TEST(CalibrationCache, AnnouncedDevicesDoNotGrowItWithoutBound) {
  CalibrationCache cache;
  cache.put("kept", cache.generation("kept"), {"\"k\"", "kept"});
  for (std::size_t i = 0; i < 3 * CalibrationCache::kMaxEntries; ++i) {
    cache.invalidate("other-" + std::to_string(i));
  }
  // Bounded by clearing (which also drops entries: they are refetched, never stale).
  EXPECT_EQ(cache.get("kept"), nullptr);
  cache.put("kept", cache.generation("kept"), {"\"k\"", "kept"});
  EXPECT_NE(cache.get("kept"), nullptr);
}

}  // namespace
}  // namespace magcal::api
