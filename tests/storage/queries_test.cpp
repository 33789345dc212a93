// Read queries: current/at/policy semantics (incl. ties), history pages and cursors,
// accepted_between, devices().
#include <algorithm>
#include <set>

#include "storage_test_support.hpp"

namespace magcal::storage::testing {
namespace {

class QueriesTest : public StorageTest {
 protected:
  void SetUp() override {
    StorageTest::SetUp();
    if (IsSkipped() || HasFatalFailure()) return;
    db_ = open_db();
    ASSERT_TRUE(db_);
  }
  void TearDown() override {
    db_.reset();
    StorageTest::TearDown();
  }
  int64_t insert(const std::string& device, int64_t recorded_at_us, bool accepted = true) {
    Result<BatchRef> ref =
        db_->insert_batch(make_batch(device, recorded_at_us), make_calibration(accepted));
    EXPECT_TRUE(ref.ok()) << ref.status.message;
    return ref.ok() ? ref.value->batch_id : -1;
  }
  int64_t at(int64_t time, TimePolicy policy) {
    Result<CalibrationRow> row = db_->current_calibration("dev", time, policy);
    return row.ok() ? row.value->batch_id : -static_cast<int64_t>(row.status.code);
  }
  std::unique_ptr<Database> db_;
};

constexpr int64_t kNotFound = -static_cast<int64_t>(StatusCode::not_found);

TEST_P(QueriesTest, CurrentIsLatestAcceptedByRecordedTimeNotUploadOrder) {
  const int64_t late = insert("dev", 300);
  insert("dev", 100);  // uploaded later, recorded earlier: not current
  EXPECT_EQ(db_->current_calibration("dev").value->batch_id, late);
  EXPECT_EQ(db_->current_calibration("nobody").status.code, StatusCode::not_found);
}

TEST_P(QueriesTest, AtTimePoliciesIncludingTies) {
  const int64_t b100 = insert("dev", 100);
  const int64_t b200_first = insert("dev", 200);
  const int64_t b200_second = insert("dev", 200);  // same recorded time: the later upload wins
  insert("dev", 250, /*accepted=*/false);          // refused: invisible to every policy
  const int64_t b300 = insert("dev", 300);
  ASSERT_LT(b200_first, b200_second);

  EXPECT_EQ(at(50, TimePolicy::before), kNotFound);
  EXPECT_EQ(at(50, TimePolicy::after), b100);
  EXPECT_EQ(at(50, TimePolicy::nearest), b100);
  EXPECT_EQ(at(100, TimePolicy::before), b100);  // inclusive on both sides
  EXPECT_EQ(at(100, TimePolicy::after), b100);
  EXPECT_EQ(at(199, TimePolicy::before), b100);
  EXPECT_EQ(at(200, TimePolicy::before), b200_second);
  EXPECT_EQ(at(200, TimePolicy::after), b200_second);
  EXPECT_EQ(at(150, TimePolicy::after), b200_second);
  EXPECT_EQ(at(150, TimePolicy::nearest), b100);  // equidistant: the one in force (before)
  EXPECT_EQ(at(151, TimePolicy::nearest), b200_second);
  EXPECT_EQ(at(260, TimePolicy::before), b200_second);  // the refused 250 is skipped
  EXPECT_EQ(at(260, TimePolicy::after), b300);
  EXPECT_EQ(at(260, TimePolicy::nearest), b300);
  EXPECT_EQ(at(1000, TimePolicy::before), b300);
  EXPECT_EQ(at(1000, TimePolicy::after), kNotFound);
  EXPECT_EQ(at(1000, TimePolicy::nearest), b300);
}

TEST_P(QueriesTest, AtTimeHandlesExtremeTimesWithoutOverflow) {
  const int64_t low = insert("dev", std::numeric_limits<int64_t>::min() + 1);
  const int64_t high = insert("dev", std::numeric_limits<int64_t>::max() - 1);
  // From 0: low is 2^63 - 1 away, high 2^63 - 2. From -1: low 2^63 - 2, high 2^63 - 1.
  EXPECT_EQ(at(0, TimePolicy::nearest), high);
  EXPECT_EQ(at(-1, TimePolicy::nearest), low);
}

TEST_P(QueriesTest, HistoryIsNewestFirstWithStableCursorPages) {
  std::vector<int64_t> expected;  // newest first
  for (int i = 0; i < 23; ++i)
    expected.insert(expected.begin(), insert("dev", 1000 + i / 2, i % 3 != 0));
  // Ties in recorded time are ordered by batch_id, so "newest first" is still total.
  std::vector<int64_t> seen;
  std::optional<std::string> cursor;
  int pages = 0;
  do {
    Result<Page> page = db_->history("dev", 5, cursor);
    ASSERT_TRUE(page.ok()) << page.status.message;
    for (const CalibrationRow& row : page.value->items) seen.push_back(row.batch_id);
    cursor = page.value->next_cursor;
    ++pages;
  } while (cursor && pages < 100);
  EXPECT_EQ(pages, 5);
  EXPECT_EQ(seen, expected);
  EXPECT_EQ(db_->history("other", 5, std::nullopt).value->items.size(), 0u);
}

TEST_P(QueriesTest, ExactlyFullLastPageHasNoCursor) {
  for (int i = 0; i < 10; ++i) insert("dev", i + 1);
  Result<Page> first = db_->history("dev", 5, std::nullopt);
  ASSERT_TRUE(first.value->next_cursor);
  Result<Page> second = db_->history("dev", 5, first.value->next_cursor);
  EXPECT_EQ(second.value->items.size(), 5u);
  EXPECT_FALSE(second.value->next_cursor);
}

TEST_P(QueriesTest, PaginationIsStableUnderConcurrentInserts) {
  std::vector<int64_t> before;  // what existed when paging started, newest first
  for (int i = 0; i < 30; ++i) before.insert(before.begin(), insert("dev", 1000 + i));
  std::atomic<bool> stop{false};
  std::thread writer([&] {
    for (int i = 0; !stop && i < 200; ++i) {
      // Newer recordings (land before the cursor) and back-dated ones (land after it).
      db_->insert_batch(make_batch("dev", i % 2 == 0 ? 5000 + i : 10 + i), make_calibration(true));
    }
  });
  std::vector<int64_t> seen;
  std::optional<std::string> cursor;
  Result<Page> page = db_->history("dev", 4, cursor);
  for (int guard = 0; guard < 1000; ++guard) {
    ASSERT_TRUE(page.ok());
    for (const CalibrationRow& row : page.value->items) seen.push_back(row.batch_id);
    if (!page.value->next_cursor) break;
    page = db_->history("dev", 4, page.value->next_cursor);
  }
  stop = true;
  writer.join();
  // No duplicates, and every row that existed at the start appears, in order.
  EXPECT_EQ(std::set<int64_t>(seen.begin(), seen.end()).size(), seen.size());
  std::vector<int64_t> old_rows_in_order;
  const std::set<int64_t> old_set(before.begin(), before.end());
  for (int64_t id : seen) {
    if (old_set.count(id)) old_rows_in_order.push_back(id);
  }
  EXPECT_EQ(old_rows_in_order, before);
}

TEST_P(QueriesTest, InvalidCursorsAndLimitsAreRefused) {
  insert("dev", 1);
  for (const std::string& cursor :
       {std::string(""), std::string("not a cursor!"), std::string("YWJj") /* "abc" */,
        std::string("MTow") /* "1:0" batch 0 */, std::string("MDE6MQ") /* "01:1" */,
        std::string(200, 'A'), std::string("MToxx")}) {
    EXPECT_EQ(db_->history("dev", 10, cursor).status.code, StatusCode::invalid) << cursor;
  }
  EXPECT_EQ(db_->history("dev", 0, std::nullopt).status.code, StatusCode::invalid);
  EXPECT_EQ(db_->history("dev", 1001, std::nullopt).status.code, StatusCode::invalid);
  EXPECT_TRUE(db_->history("dev", 1000, std::nullopt).ok());
}

TEST_P(QueriesTest, AcceptedBetweenIsOldestFirstAndHonoursWindowAndLastN) {
  std::vector<int64_t> accepted;
  for (int i = 1; i <= 10; ++i) {
    const int64_t id = insert("dev", i * 100, i != 5);
    if (i != 5) accepted.push_back(id);
  }
  auto ids = [this](std::optional<int64_t> since, std::optional<int64_t> until,
                    std::optional<int> last_n) {
    Result<std::vector<WindowEntry>> entries =
        db_->accepted_between("dev", since, until, last_n, {});
    std::vector<int64_t> out;
    for (const WindowEntry& entry : *entries.value) {
      EXPECT_TRUE(entry.row && entry.row->batch_id == entry.batch_id &&
                  entry.row->recorded_at_us == entry.recorded_at_us && entry.row->accepted);
      out.push_back(entry.batch_id);
    }
    return out;
  };
  EXPECT_EQ(ids(std::nullopt, std::nullopt, std::nullopt), accepted);
  EXPECT_EQ(ids(300, 700, std::nullopt),
            (std::vector<int64_t>{accepted[2], accepted[3], accepted[4], accepted[5]}));
  EXPECT_EQ(ids(std::nullopt, std::nullopt, 3),
            (std::vector<int64_t>{accepted[6], accepted[7], accepted[8]}));
  EXPECT_EQ(ids(std::nullopt, 400, 2), (std::vector<int64_t>{accepted[2], accepted[3]}));
  EXPECT_EQ(db_->accepted_between("dev", 500, 400, std::nullopt, {}).status.code,
            StatusCode::invalid);
  EXPECT_EQ(db_->accepted_between("dev", std::nullopt, std::nullopt, 0, {}).status.code,
            StatusCode::invalid);
}

// The rows of the calibrations the caller says it knows are not read; every other row is, whole,
// and the keys are those of the rows.
TEST_P(QueriesTest, AcceptedBetweenReadsOnlyTheRowsTheCallerDoesNotKnow) {
  std::vector<int64_t> ids;
  for (int i = 1; i <= 6; ++i) ids.push_back(insert("dev", i * 100));
  std::vector<int64_t> asked;
  auto known = [&](int64_t batch_id) {
    asked.push_back(batch_id);
    return batch_id % 2 == 0;
  };
  Result<std::vector<WindowEntry>> entries =
      db_->accepted_between("dev", std::nullopt, std::nullopt, std::nullopt, known);
  ASSERT_TRUE(entries.ok()) << entries.status.message;
  ASSERT_EQ(entries.value->size(), ids.size());
  std::sort(asked.begin(), asked.end());
  EXPECT_EQ(asked, ids) << "known is asked once per calibration of the window";
  for (std::size_t i = 0; i < ids.size(); ++i) {
    const WindowEntry& entry = (*entries.value)[i];
    EXPECT_EQ(entry.batch_id, ids[i]);
    EXPECT_EQ(entry.recorded_at_us, static_cast<int64_t>(i + 1) * 100);
    EXPECT_EQ(entry.row.has_value(), ids[i] % 2 != 0) << "batch " << ids[i];
    if (entry.row) {
      EXPECT_EQ(entry.row->batch_id, ids[i]);
      EXPECT_EQ(entry.row->device_id, "dev");
      EXPECT_EQ(entry.row->recorded_at_us, entry.recorded_at_us);
      EXPECT_FALSE(entry.row->calibration_json.empty());
    }
  }
  // The other way round, so that the newest calibration is the unknown one this time (the row a
  // backend may read along with the keys must be the same as a read of its own).
  for (bool newest_known : {false, true}) {
    auto others = [&](int64_t batch_id) { return (batch_id == ids.back()) == newest_known; };
    entries = db_->accepted_between("dev", std::nullopt, std::nullopt, 4, others);
    ASSERT_TRUE(entries.ok()) << entries.status.message;
    ASSERT_EQ(entries.value->size(), 4u);
    for (const WindowEntry& entry : *entries.value)
      EXPECT_EQ(entry.row.has_value(), !others(entry.batch_id)) << "batch " << entry.batch_id;
  }
  const Result<CalibrationRow> current = db_->current_calibration("dev");
  ASSERT_TRUE(current.ok() && entries.ok());
  entries = db_->accepted_between("dev", std::nullopt, std::nullopt, 1, KnownBatch());
  ASSERT_TRUE(entries.ok() && entries.value->size() == 1 && entries.value->back().row);
  const CalibrationRow& newest = *entries.value->back().row;
  EXPECT_EQ(newest.batch_id, current.value->batch_id);
  EXPECT_EQ(newest.calibration_json, current.value->calibration_json);
  EXPECT_EQ(newest.created_at_us, current.value->created_at_us);
  EXPECT_EQ(newest.meta_json, current.value->meta_json);
  EXPECT_EQ(newest.model, current.value->model);
}

TEST_P(QueriesTest, DevicesSummarisesEveryDevice) {
  insert("b-dev", 10);
  insert("a-dev", 10, false);
  const int64_t newest = insert("b-dev", 20);
  Result<DevicePage> devices = db_->devices(10, std::nullopt);
  ASSERT_TRUE(devices.ok());
  ASSERT_EQ(devices.value->items.size(), 2u);
  EXPECT_FALSE(devices.value->next_cursor);
  const DeviceSummary& a = devices.value->items.at(0);
  const DeviceSummary& b = devices.value->items.at(1);
  EXPECT_EQ(a.device_id, "a-dev");
  EXPECT_EQ(a.batch_count, 1);
  EXPECT_EQ(a.accepted_count, 0);
  EXPECT_FALSE(a.current);
  EXPECT_EQ(b.batch_count, 2);
  EXPECT_EQ(b.accepted_count, 2);
  EXPECT_EQ(b.current->batch_id, newest);
  EXPECT_GE(b.last_upload_us, a.last_upload_us);
  EXPECT_TRUE(db_->ping().ok());
  EXPECT_TRUE(db_->verify().ok());
}

// Pages of devices in byte order (upper case before lower, '-' before '.') on both backends; a
// device inserted behind the cursor meanwhile is not repeated
// and one ahead of it is not skipped; cursors that are not ours, and history cursors, are invalid.
TEST_P(QueriesTest, DevicesArePagedInByteOrder) {
  const std::vector<std::string> ids = {"B-2", "a-1", "a-10", "a-2", "a.1", "b-1", "Z"};
  for (const std::string& id : ids) insert(id, 10);
  std::vector<std::string> sorted = ids;
  std::sort(sorted.begin(), sorted.end());  // std::string compares bytes, as storage must
  std::vector<std::string> seen;
  std::optional<std::string> cursor;
  int pages = 0;
  do {
    Result<DevicePage> page = db_->devices(2, cursor);
    ASSERT_TRUE(page.ok()) << page.status.message;
    ASSERT_LE(page.value->items.size(), 2u);
    for (const DeviceSummary& d : page.value->items) seen.push_back(d.device_id);
    cursor = page.value->next_cursor;
    if (++pages == 1) {
      insert("A-0", 10);  // sorts before the cursor: not on a later page
      insert("b-0", 10);  // sorts after it: on a later page
      sorted.push_back("b-0");
      std::sort(sorted.begin(), sorted.end());
    }
  } while (cursor && pages < 20);
  EXPECT_EQ(seen, sorted);
  EXPECT_EQ(pages, 4) << "8 devices in pages of 2, the last page without a cursor";
  Result<DevicePage> all = db_->devices(1000, std::nullopt);
  ASSERT_TRUE(all.ok());
  EXPECT_EQ(all.value->items.size(), 9u);
  EXPECT_FALSE(all.value->next_cursor);

  Result<Page> history = db_->history("a-1", 1, std::nullopt);
  ASSERT_TRUE(history.ok());
  insert("a-1", 20);
  history = db_->history("a-1", 1, std::nullopt);
  ASSERT_TRUE(history.ok() && history.value->next_cursor);
  EXPECT_EQ(db_->devices(2, history.value->next_cursor).status.code, StatusCode::invalid);
  EXPECT_EQ(db_->devices(2, std::string("bm9wZQ")).status.code, StatusCode::invalid);
  EXPECT_EQ(db_->devices(2, std::string("")).status.code, StatusCode::invalid);
  EXPECT_EQ(db_->devices(0, std::nullopt).status.code, StatusCode::invalid);
  EXPECT_EQ(db_->devices(1001, std::nullopt).status.code, StatusCode::invalid);
  Result<DevicePage> first = db_->devices(1, std::nullopt);
  ASSERT_TRUE(first.ok() && first.value->next_cursor);
  EXPECT_EQ(db_->history("a-1", 2, first.value->next_cursor).status.code, StatusCode::invalid);
}

MAGCAL_BOTH_BACKENDS(QueriesTest);

}  // namespace
}  // namespace magcal::storage::testing
