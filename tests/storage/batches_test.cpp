// Batch storage: bit-exact samples, batch + calibration atomicity, refused fits.
#include <bit>
#include <cmath>
#include <cstring>
#include <limits>

#include "storage_test_support.hpp"

namespace magcal::storage::testing {
namespace {

using BatchesTest = StorageTest;

TEST_P(BatchesTest, SamplesRoundTripBitExact) {
  using L = std::numeric_limits<double>;
  const double nan_with_payload = std::bit_cast<double>(uint64_t{0x7ff8dead'beef0001});
  NewBatch batch = make_batch("imu-07", 1'000'000, 0);
  batch.samples = {{-0.0, 0.0, L::denorm_min()},
                   {L::max(), L::lowest(), L::min()},
                   {-L::denorm_min(), L::infinity(), -L::infinity()},
                   {nan_with_payload, 0.1, 1.0 / 3.0},
                   {6.02214076e23, -1.602176634e-19, 2.2250738585072009e-308}};
  auto db = open_db();
  ASSERT_TRUE(db);
  Result<BatchRef> ref = db->insert_batch(batch, make_calibration(true));
  ASSERT_TRUE(ref.ok()) << ref.status.message;

  Result<BatchSamples> back = db->batch_samples("imu-07", ref.value->batch_id);
  ASSERT_TRUE(back.ok()) << back.status.message;
  EXPECT_EQ(back.value->unit, "uT");
  EXPECT_EQ(back.value->device_id, "imu-07");
  ASSERT_EQ(back.value->samples.size(), batch.samples.size());
  EXPECT_EQ(std::memcmp(back.value->samples.data(), batch.samples.data(),
                        batch.samples.size() * sizeof(Sample)),
            0);
  EXPECT_TRUE(std::signbit(back.value->samples[0][0]));
}

TEST_P(BatchesTest, LargeBatchRoundTrips) {
  NewBatch batch = make_batch("big", 5, 0);
  for (int i = 0; i < 100'000; ++i) {
    batch.samples.push_back({std::sin(i * 1e-3), std::cos(i * 1e-3) * 1e300, i * 1e-310});
  }
  auto db = open_db();
  ASSERT_TRUE(db);
  Result<BatchRef> ref = db->insert_batch(batch, make_calibration(true));
  ASSERT_TRUE(ref.ok());
  Result<BatchSamples> back = db->batch_samples("big", ref.value->batch_id);
  ASSERT_TRUE(back.ok());
  EXPECT_EQ(std::memcmp(back.value->samples.data(), batch.samples.data(),
                        batch.samples.size() * sizeof(Sample)),
            0);
}

TEST_P(BatchesTest, SamplesOfAnotherDeviceOrUnknownBatchAreNotFound) {
  auto db = open_db();
  ASSERT_TRUE(db);
  Result<BatchRef> ref = db->insert_batch(make_batch("a", 1), make_calibration(true));
  ASSERT_TRUE(ref.ok());
  EXPECT_EQ(db->batch_samples("b", ref.value->batch_id).status.code, StatusCode::not_found);
  EXPECT_EQ(db->batch_samples("a", ref.value->batch_id + 1).status.code, StatusCode::not_found);
}

TEST_P(BatchesTest, StoredFieldsReadBack) {
  auto db = open_db();
  ASSERT_TRUE(db);
  NewBatch batch = make_batch("dev", 1'700'000'000'000'000);
  batch.temperature_c = -12.25;
  batch.meta_json = R"({"operator":"ana","take":3})";
  batch.suit_id = "suit-1";
  NewCalibration calibration = make_calibration(true, 0.125);
  calibration.model = "diagonal";
  Result<BatchRef> ref = db->insert_batch(batch, calibration);
  ASSERT_TRUE(ref.ok());
  Result<CalibrationRow> row = db->current_calibration("dev");
  ASSERT_TRUE(row.ok()) << row.status.message;
  EXPECT_EQ(row.value->batch_id, ref.value->batch_id);
  EXPECT_EQ(row.value->created_at_us, ref.value->created_at_us);
  EXPECT_EQ(row.value->recorded_at_us, 1'700'000'000'000'000);
  EXPECT_EQ(row.value->temperature_c, -12.25);
  EXPECT_EQ(row.value->meta_json, batch.meta_json);
  EXPECT_EQ(row.value->suit_id, "suit-1");
  EXPECT_EQ(row.value->model, "diagonal");
  EXPECT_EQ(row.value->rmse, 0.125);
  EXPECT_EQ(row.value->calibration_json, calibration.calibration_json);
  EXPECT_TRUE(row.value->accepted);
}

TEST_P(BatchesTest, RecordedAtDefaultsToUploadTime) {
  auto db = open_db();
  ASSERT_TRUE(db);
  NewBatch batch = make_batch("dev", 0);
  batch.recorded_at_us.reset();
  Result<BatchRef> ref = db->insert_batch(batch, make_calibration(true));
  ASSERT_TRUE(ref.ok());
  EXPECT_GT(ref.value->created_at_us, 1'600'000'000'000'000);  // a real clock reading
  EXPECT_EQ(db->current_calibration("dev").value->recorded_at_us, ref.value->created_at_us);
}

TEST_P(BatchesTest, RecordedAtTheEpochIsStoredAsGiven) {
  // 1970-01-01T00:00:00Z is a time like any other, not "now".
  auto db = open_db();
  ASSERT_TRUE(db);
  ASSERT_TRUE(db->insert_batch(make_batch("dev", 0), make_calibration(true)).ok());
  EXPECT_EQ(db->current_calibration("dev").value->recorded_at_us, 0);
  EXPECT_TRUE(db->current_calibration("dev", 0, TimePolicy::before).ok());
}

TEST_P(BatchesTest, NanRmseOfARefusedFitIsStoredAsNan) {
  auto db = open_db();
  ASSERT_TRUE(db);
  ASSERT_TRUE(db->insert_batch(make_batch("dev", 1), make_calibration(false, std::nan(""))).ok());
  Result<Page> page = db->history("dev", 10, std::nullopt);
  ASSERT_TRUE(page.ok());
  ASSERT_EQ(page.value->items.size(), 1u);
  EXPECT_TRUE(std::isnan(page.value->items[0].rmse));
}

TEST_P(BatchesTest, FailedCalibrationInsertLeavesNoBatch) {
  auto db = open_db();
  ASSERT_TRUE(db);
  NewCalibration broken = make_calibration(true);
  broken.reasons_json =
      "[not json";  // violates CHECK(json_valid(reasons_json)) after the batch row
  Result<BatchRef> ref = db->insert_batch(make_batch("dev", 1), broken);
  EXPECT_EQ(ref.status.code, StatusCode::invalid) << ref.status.message;
  EXPECT_FALSE(*db->device_exists("dev").value);
  EXPECT_TRUE(db->verify().ok());
  EXPECT_EQ(raw()->scalar("SELECT count(*) FROM batches"), 0);
  EXPECT_EQ(raw()->scalar("SELECT count(*) FROM devices"), 0);
}

TEST_P(BatchesTest, SchemaRefusesABatchWithoutItsCalibration) {
  {
    auto db = open_db();
    ASSERT_TRUE(db);
  }
  std::unique_ptr<RawBackend> raw = this->raw();
  const std::string empty_samples = is_sqlite() ? "x''" : "''::bytea";
  std::string error;
  ASSERT_TRUE(
      raw->exec("BEGIN; INSERT INTO devices VALUES ('d', 1, 1, 0, 1); "
                "INSERT INTO batches(device_id, recorded_at_us, created_at_us, unit, "
                "source_format, meta_json, sample_count, samples) "
                "VALUES ('d', 1, 1, 'uT', 'json', '{}', 0, " +
                    empty_samples + ")",
                &error))
      << error;
  EXPECT_FALSE(raw->exec("COMMIT"));  // deferred FK batches → calibrations
  raw->exec("ROLLBACK");
  EXPECT_EQ(raw->scalar("SELECT count(*) FROM batches"), 0);
}

TEST_P(BatchesTest, SchemaRefusesACalibrationThatDisagreesWithItsBatch) {
  auto db = open_db();
  ASSERT_TRUE(db);
  ASSERT_TRUE(db->insert_batch(make_batch("d", 5), make_calibration(true)).ok());
  std::unique_ptr<RawBackend> raw = this->raw();
  EXPECT_FALSE(raw->exec("UPDATE calibrations SET recorded_at_us = 6"));  // composite FK
  EXPECT_FALSE(raw->exec("UPDATE batches SET sample_count = 3"));         // samples length
  EXPECT_TRUE(raw->exec("UPDATE batches SET unit = 'nT'"));  // the raw connection does work
}

TEST_P(BatchesTest, RefusedFitIsStoredButNeverCurrent) {
  auto db = open_db();
  ASSERT_TRUE(db);
  Result<BatchRef> good = db->insert_batch(make_batch("dev", 100), make_calibration(true));
  Result<BatchRef> bad = db->insert_batch(make_batch("dev", 200), make_calibration(false));
  ASSERT_TRUE(good.ok() && bad.ok());
  EXPECT_EQ(db->current_calibration("dev").value->batch_id, good.value->batch_id);
  EXPECT_EQ(db->current_calibration("dev", 250, TimePolicy::before).value->batch_id,
            good.value->batch_id);
  EXPECT_EQ(db->current_calibration("dev", 150, TimePolicy::after).status.code,
            StatusCode::not_found);
  Result<Page> page = db->history("dev", 10, std::nullopt);
  ASSERT_EQ(page.value->items.size(), 2u);
  EXPECT_EQ(page.value->items[0].batch_id, bad.value->batch_id);
  EXPECT_FALSE(page.value->items[0].accepted);
  EXPECT_EQ(page.value->items[0].reasons_json, R"(["insufficient_coverage"])");
  EXPECT_TRUE(db->batch_samples("dev", bad.value->batch_id).ok());  // raw data kept for a refit

  Result<DevicePage> devices = db->devices(10, std::nullopt);
  ASSERT_EQ(devices.value->items.size(), 1u);
  EXPECT_EQ(devices.value->items.at(0).batch_count, 2);
  EXPECT_EQ(devices.value->items.at(0).accepted_count, 1);
  EXPECT_EQ(devices.value->items.at(0).current->batch_id, good.value->batch_id);
}

// BatchRef::current: accepted, and nothing stored before it sorts after it by (recorded_at, id).
TEST_P(BatchesTest, InsertSaysWhetherTheBatchBecameCurrent) {
  auto db = open_db();
  ASSERT_TRUE(db);
  auto current = [&](const std::string& device, int64_t recorded_at_us, bool accepted) {
    Result<BatchRef> ref =
        db->insert_batch(make_batch(device, recorded_at_us), make_calibration(accepted));
    EXPECT_TRUE(ref.ok()) << ref.status.message;
    if (!ref.ok()) return false;
    // The answer agrees with a read made afterwards (nothing else writes here).
    Result<CalibrationRow> now = db->current_calibration(device);
    EXPECT_EQ(ref.value->current, now.ok() && now.value->batch_id == ref.value->batch_id);
    return ref.value->current;
  };
  EXPECT_FALSE(current("dev", 300, false));  // refused: never current
  EXPECT_TRUE(current("dev", 300, true));
  EXPECT_FALSE(current("dev", 100, true));  // recorded earlier than the current one
  EXPECT_TRUE(current("dev", 300, true));   // same time, later upload: wins the tie
  EXPECT_FALSE(current("dev", 400, false));
  EXPECT_TRUE(current("other", 1, true));  // per device
  EXPECT_TRUE(current("dev", 301, true));

  // insert_batches: one batch (the device route), and several where a later batch of the same
  // call replaces an earlier one.
  auto currents = [&](std::vector<NewBatch> batches, std::vector<bool> accepted) {
    std::vector<NewCalibration> calibrations;
    for (bool a : accepted) calibrations.push_back(make_calibration(a));
    Result<std::vector<BatchRef>> refs = db->insert_batches(batches, calibrations);
    EXPECT_TRUE(refs.ok()) << refs.status.message;
    std::vector<bool> out;
    if (refs.ok())
      for (const BatchRef& ref : *refs.value) out.push_back(ref.current);
    return out;
  };
  using Flags = std::vector<bool>;
  EXPECT_EQ(currents({make_batch("dev", 500)}, {true}), Flags({true}));
  EXPECT_EQ(currents({make_batch("dev", 50)}, {true}), Flags({false}));
  EXPECT_EQ(currents({make_batch("dev", 600), make_batch("dev", 700)}, {true, true}),
            Flags({false, true}));
  EXPECT_EQ(currents({make_batch("dev", 900), make_batch("dev", 800)}, {true, true}),
            Flags({true, false}));
  EXPECT_EQ(currents({make_batch("dev", 1000), make_batch("dev", 1000)}, {true, false}),
            Flags({true, false}));  // a refused later batch replaces nothing
  EXPECT_EQ(currents({make_batch("dev", 1100), make_batch("dev", 1100)}, {true, true}),
            Flags({false, true}));  // a tie goes to the later batch
  EXPECT_EQ(currents({make_batch("a", 5), make_batch("b", 5)}, {true, true}), Flags({true, true}));
  EXPECT_EQ(db->current_calibration("dev").value->recorded_at_us, 1100);
}

TEST_P(BatchesTest, OnlyRefusedFitsMeansNoCurrentCalibration) {
  auto db = open_db();
  ASSERT_TRUE(db);
  ASSERT_TRUE(db->insert_batch(make_batch("dev", 1), make_calibration(false)).ok());
  EXPECT_EQ(db->current_calibration("dev").status.code, StatusCode::not_found);
  EXPECT_TRUE(*db->device_exists("dev").value);
  EXPECT_FALSE(db->devices(10, std::nullopt).value->items.at(0).current.has_value());
}

TEST_P(BatchesTest, RejectsEmptyDeviceAndNonFiniteTemperature) {
  auto db = open_db();
  ASSERT_TRUE(db);
  EXPECT_EQ(db->insert_batch(make_batch("", 1), make_calibration(true)).status.code,
            StatusCode::invalid);
  NewBatch hot = make_batch("d", 1);
  hot.temperature_c = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(db->insert_batch(hot, make_calibration(true)).status.code, StatusCode::invalid);
  NewBatch bad_meta = make_batch("d", 1);
  bad_meta.meta_json = "{oops";
  EXPECT_EQ(db->insert_batch(bad_meta, make_calibration(true)).status.code, StatusCode::invalid);
  EXPECT_FALSE(*db->device_exists("d").value);
}

TEST_P(BatchesTest, InsertBatchesIsAllOrNothing) {
  auto db = open_db();
  ASSERT_TRUE(db);
  std::vector<NewBatch> batches = {make_batch("s-1", 10), make_batch("s-2", 10),
                                   make_batch("s-3", 10)};
  for (NewBatch& batch : batches) batch.suit_id = "suit";
  std::vector<NewCalibration> calibrations(3, make_calibration(true));
  calibrations[2].reasons_json = "not json";  // the last one fails after two succeeded
  Result<std::vector<BatchRef>> refs = db->insert_batches(batches, calibrations);
  EXPECT_EQ(refs.status.code, StatusCode::invalid);
  EXPECT_NE(refs.status.message.find("batch 2"), std::string::npos) << refs.status.message;
  for (const char* device : {"s-1", "s-2", "s-3"}) EXPECT_FALSE(*db->device_exists(device).value);

  calibrations[2] = make_calibration(false);
  refs = db->insert_batches(batches, calibrations);
  ASSERT_TRUE(refs.ok()) << refs.status.message;
  ASSERT_EQ(refs.value->size(), 3u);
  EXPECT_LT(refs.value->at(0).batch_id, refs.value->at(1).batch_id);
  EXPECT_LT(refs.value->at(1).batch_id, refs.value->at(2).batch_id);
  EXPECT_EQ(db->current_calibration("s-2").value->suit_id, "suit");
  EXPECT_EQ(db->current_calibration("s-3").status.code, StatusCode::not_found);
  EXPECT_EQ(db->insert_batches({}, {}).status.code, StatusCode::invalid);
  EXPECT_EQ(db->insert_batches(batches, {}).status.code, StatusCode::invalid);
  EXPECT_TRUE(db->verify().ok());
}

// An idempotency key is stored with its batches or not at all; an unexpired key refuses a second
// upload whole; the answer kept with it reads back; expired keys are forgotten and swept.
TEST_P(BatchesTest, IdempotencyKeyIsStoredWithItsBatchesOnce) {
  auto db = open_db();
  ASSERT_TRUE(db);
  const IdempotencyKey key{"device:k-1", "key-1", "fingerprint-1"};
  EXPECT_EQ(db->idempotency_record(key.scope, key.key).status.code, StatusCode::not_found);
  std::vector<NewBatch> batches = {make_batch("k-1", 10), make_batch("k-1", 20)};
  std::vector<NewCalibration> calibrations(2, make_calibration(true));
  auto refs = db->insert_batches(batches, calibrations, &key);
  ASSERT_TRUE(refs.ok()) << refs.status.message;
  auto record = db->idempotency_record(key.scope, key.key);
  ASSERT_TRUE(record.ok()) << record.status.message;
  EXPECT_EQ(record.value->fingerprint, "fingerprint-1");
  ASSERT_EQ(record.value->batches.size(), 2u);
  EXPECT_EQ(record.value->batches[0].batch_id, refs.value->at(0).batch_id);
  EXPECT_EQ(record.value->batches[1].batch_id, refs.value->at(1).batch_id);
  EXPECT_EQ(record.value->batches[1].created_at_us, refs.value->at(1).created_at_us);
  EXPECT_FALSE(record.value->response);

  // The same key again: conflict, and nothing of the second upload is stored.
  auto again = db->insert_batches(batches, calibrations, &key);
  EXPECT_EQ(again.status.code, StatusCode::conflict) << again.status.message;
  EXPECT_EQ(db->history("k-1", 10, std::nullopt).value->items.size(), 2u);
  // The same key in another scope is another key.
  const IdempotencyKey other{"device:k-2", "key-1", "fingerprint-2"};
  EXPECT_TRUE(db->insert_batches({make_batch("k-2", 1)}, {make_calibration(true)}, &other).ok());

  const StoredResponse answer{201, "/v1/devices/k-1/batches/1/samples", R"({"batch_id":1})"};
  ASSERT_TRUE(db->store_idempotent_response(key.scope, key.key, answer).ok());
  record = db->idempotency_record(key.scope, key.key);
  ASSERT_TRUE(record.ok() && record.value->response);
  EXPECT_EQ(record.value->response->status, 201);
  EXPECT_EQ(record.value->response->location, answer.location);
  EXPECT_EQ(record.value->response->body, answer.body);
  EXPECT_EQ(db->store_idempotent_response("device:k-1", "never", answer).code,
            StatusCode::not_found);

  // A key older than its lifetime: invisible, replaced by a new upload, swept.
  std::unique_ptr<RawBackend> raw = this->raw();
  ASSERT_TRUE(raw->exec("UPDATE idempotency_keys SET created_at_us = 5 WHERE key = 'key-1'"));
  EXPECT_EQ(db->idempotency_record(key.scope, key.key).status.code, StatusCode::not_found);
  EXPECT_TRUE(db->insert_batches({make_batch("k-1", 30)}, {make_calibration(true)}, &key).ok());
  ASSERT_TRUE(db->idempotency_record(key.scope, key.key).ok());
  EXPECT_EQ(*db->sweep_idempotency_keys(100).value, 1);  // device:k-2's, still old
  EXPECT_EQ(*db->sweep_idempotency_keys(100).value, 0);
  EXPECT_TRUE(db->idempotency_record(key.scope, key.key).ok());
  EXPECT_TRUE(db->verify().ok());
}

MAGCAL_BOTH_BACKENDS(BatchesTest);

}  // namespace
}  // namespace magcal::storage::testing
