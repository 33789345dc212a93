// Accelerometer samples stored with their batch, on both backends: bit-exact round trip with the
// convention, the rules of NewBatch (parallel rows, convention exactly with accel), the schema's
// own CHECKs, and the migration that adds the columns to a database of the previous version.
#include <bit>
#include <cstring>
#include <limits>

#include "storage_test_support.hpp"

namespace magcal::storage::testing {
namespace {

using AccelStorageTest = StorageTest;

// Doubles whose bits a conversion would lose: signed zero, subnormals, extremes, a NaN payload.
std::vector<Sample> awkward_accel() {
  using L = std::numeric_limits<double>;
  const double nan_with_payload = std::bit_cast<double>(uint64_t{0x7ff8dead'beef0002});
  return {{-0.0, 0.0, 9.80665},
          {L::denorm_min(), -L::denorm_min(), L::max()},
          {L::lowest(), L::min(), nan_with_payload},
          {0.1, 1.0 / 3.0, -9.7},
          {6.02214076e23, -1.602176634e-19, 2.2250738585072009e-308}};
}

NewBatch batch_with_accel(const std::string& device, int64_t recorded_at_us,
                          const std::string& convention) {
  NewBatch batch = make_batch(device, recorded_at_us, 5);
  batch.accel = awkward_accel();
  batch.accel_convention = convention;
  return batch;
}

bool same_bits(const std::vector<Sample>& a, const std::vector<Sample>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(Sample)) == 0;
}

TEST_P(AccelStorageTest, AccelRoundTripsBitExactWithItsConvention) {
  auto db = open_db();
  ASSERT_TRUE(db);
  const NewBatch with = batch_with_accel("imu-a", 1'000, "gravity");
  Result<BatchRef> a = db->insert_batch(with, make_calibration(true));
  ASSERT_TRUE(a.ok()) << a.status.message;
  Result<BatchRef> b = db->insert_batch(make_batch("imu-a", 2'000, 5), make_calibration(true));
  ASSERT_TRUE(b.ok()) << b.status.message;
  // Through insert_batches (suit uploads) too.
  Result<std::vector<BatchRef>> c = db->insert_batches(
      {batch_with_accel("imu-b", 3'000, "specific_force")}, {make_calibration(false)});
  ASSERT_TRUE(c.ok()) << c.status.message;

  Result<BatchSamples> back = db->batch_samples("imu-a", a.value->batch_id);
  ASSERT_TRUE(back.ok()) << back.status.message;
  EXPECT_TRUE(same_bits(back.value->accel, with.accel));
  EXPECT_TRUE(same_bits(back.value->samples, with.samples));
  EXPECT_EQ(back.value->accel_convention, "gravity");

  Result<BatchSamples> plain = db->batch_samples("imu-a", b.value->batch_id);
  ASSERT_TRUE(plain.ok()) << plain.status.message;
  EXPECT_TRUE(plain.value->accel.empty());
  EXPECT_FALSE(plain.value->accel_convention);

  Result<BatchSamples> suit = db->batch_samples("imu-b", (*c.value)[0].batch_id);
  ASSERT_TRUE(suit.ok()) << suit.status.message;
  EXPECT_TRUE(same_bits(suit.value->accel, awkward_accel()));
  EXPECT_EQ(suit.value->accel_convention, "specific_force");
}

TEST_P(AccelStorageTest, RefusesAccelThatIsNotParallelOrHasNoConvention) {
  auto db = open_db();
  ASSERT_TRUE(db);
  NewBatch short_accel = batch_with_accel("d", 1, "gravity");
  short_accel.accel.pop_back();
  NewBatch no_convention = batch_with_accel("d", 2, "gravity");
  no_convention.accel_convention.reset();
  NewBatch convention_alone = make_batch("d", 3, 5);
  convention_alone.accel_convention = "gravity";
  NewBatch unknown_convention = batch_with_accel("d", 4, "upside_down");
  for (const NewBatch* bad :
       {&short_accel, &no_convention, &convention_alone, &unknown_convention}) {
    EXPECT_EQ(db->insert_batch(*bad, make_calibration(true)).status.code, StatusCode::invalid);
    EXPECT_EQ(db->insert_batches({make_batch("d", 9, 5), *bad},
                                 {make_calibration(true), make_calibration(true)})
                  .status.code,
              StatusCode::invalid);
  }
  EXPECT_EQ(raw()->scalar("SELECT count(*) FROM batches"), 0);
}

// The schema holds the rules itself, whatever writes to it.
TEST_P(AccelStorageTest, SchemaRefusesAccelOfTheWrongLengthOrWithoutConvention) {
  auto db = open_db();
  ASSERT_TRUE(db);
  ASSERT_TRUE(db->insert_batch(batch_with_accel("d", 1, "gravity"), make_calibration(true)).ok());
  ASSERT_TRUE(db->insert_batch(make_batch("d", 2, 5), make_calibration(true)).ok());
  std::unique_ptr<RawBackend> raw = this->raw();
  const std::string one_byte = is_sqlite() ? "x'00'" : "'\\x00'::bytea";
  EXPECT_FALSE(raw->exec("UPDATE batches SET accel = " + one_byte + " WHERE recorded_at_us = 1"));
  EXPECT_FALSE(raw->exec("UPDATE batches SET accel_convention = NULL WHERE recorded_at_us = 1"));
  EXPECT_FALSE(raw->exec("UPDATE batches SET accel_convention = 'up' WHERE recorded_at_us = 1"));
  EXPECT_FALSE(
      raw->exec("UPDATE batches SET accel_convention = 'gravity' WHERE recorded_at_us = 2"));
  EXPECT_TRUE(
      raw->exec("UPDATE batches SET accel_convention = 'specific_force' "
                "WHERE recorded_at_us = 1"));  // the raw connection does work
}

// A database of the previous version (no accel columns) is migrated on open; its batches read
// back without accelerometer samples, and new ones store theirs.
TEST_P(AccelStorageTest, MigratesADatabaseOfThePreviousVersion) {
  int64_t old_batch = 0;
  {
    auto db = open_db();
    ASSERT_TRUE(db);
    Result<BatchRef> ref = db->insert_batch(make_batch("old", 1, 5), make_calibration(true));
    ASSERT_TRUE(ref.ok());
    old_batch = ref.value->batch_id;
  }
  {
    // Back to the previous version's layout: without the two columns, stamped kSchemaVersion − 1.
    std::unique_ptr<RawBackend> raw = this->raw();
    const std::string previous = std::to_string(kSchemaVersion - 1);
    ASSERT_TRUE(raw->exec("ALTER TABLE batches DROP COLUMN accel_convention"));
    ASSERT_TRUE(raw->exec("ALTER TABLE batches DROP COLUMN accel"));
    ASSERT_TRUE(raw->exec(is_sqlite() ? "PRAGMA user_version = " + previous
                                      : "UPDATE schema_version SET version = " + previous));
  }
  auto db = open_db();
  ASSERT_TRUE(db);
  Result<BatchSamples> old = db->batch_samples("old", old_batch);
  ASSERT_TRUE(old.ok()) << old.status.message;
  EXPECT_TRUE(old.value->accel.empty());
  EXPECT_FALSE(old.value->accel_convention);
  Result<BatchRef> ref =
      db->insert_batch(batch_with_accel("old", 2, "gravity"), make_calibration(true));
  ASSERT_TRUE(ref.ok()) << ref.status.message;
  Result<BatchSamples> back = db->batch_samples("old", ref.value->batch_id);
  ASSERT_TRUE(back.ok()) << back.status.message;
  EXPECT_TRUE(same_bits(back.value->accel, awkward_accel()));
  const std::string version_query =
      is_sqlite() ? "PRAGMA user_version" : "SELECT version FROM schema_version";
  EXPECT_EQ(raw()->scalar(version_query), kSchemaVersion);
}

MAGCAL_BOTH_BACKENDS(AccelStorageTest);

}  // namespace
}  // namespace magcal::storage::testing
