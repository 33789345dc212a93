// Suits CRUD: create, replace (members replaced atomically), list, delete.
#include "storage_test_support.hpp"

namespace magcal::storage::testing {
namespace {

using SuitsTest = StorageTest;

std::vector<std::string> member_ids(const Suit& suit) {
  std::vector<std::string> ids;
  for (const SuitMember& member : suit.members) ids.push_back(member.device_id);
  return ids;
}

TEST_P(SuitsTest, CreateGetReplaceListDelete) {
  auto db = open_db();
  ASSERT_TRUE(db);
  // Members may name devices that have never uploaded.
  Result<Suit> created =
      db->put_suit({"suit-a", {{"imu-3", "left_forearm"}, {"imu-1", "head"}}, 0});
  ASSERT_TRUE(created.ok()) << created.status.message;
  EXPECT_GT(created.value->updated_at_us, 0);

  Result<Suit> got = db->get_suit("suit-a");
  ASSERT_TRUE(got.ok());
  EXPECT_EQ(member_ids(*got.value), (std::vector<std::string>{"imu-3", "imu-1"}));  // order kept
  EXPECT_EQ(got.value->members[0].name, "left_forearm");
  EXPECT_EQ(got.value->updated_at_us, created.value->updated_at_us);

  Result<Suit> replaced = db->put_suit({"suit-a", {{"imu-9", ""}}, 0});
  ASSERT_TRUE(replaced.ok());
  EXPECT_GE(replaced.value->updated_at_us, created.value->updated_at_us);
  EXPECT_EQ(member_ids(*db->get_suit("suit-a").value), (std::vector<std::string>{"imu-9"}));

  ASSERT_TRUE(db->put_suit({"suit-b", {}, 0}).ok());
  Result<std::vector<Suit>> all = db->suits();
  ASSERT_TRUE(all.ok());
  ASSERT_EQ(all.value->size(), 2u);
  EXPECT_EQ(all.value->at(0).suit_id, "suit-a");
  EXPECT_EQ(all.value->at(0).members.size(), 1u);
  EXPECT_TRUE(all.value->at(1).members.empty());

  EXPECT_TRUE(db->delete_suit("suit-a").ok());
  EXPECT_EQ(db->delete_suit("suit-a").status.code, StatusCode::not_found);
  EXPECT_EQ(db->get_suit("suit-a").status.code, StatusCode::not_found);
  EXPECT_EQ(db->suits().value->size(), 1u);
  EXPECT_EQ(raw()->scalar("SELECT count(*) FROM suit_members WHERE suit_id = 'suit-a'"), 0);
}

TEST_P(SuitsTest, InvalidSuitLeavesTheStoredOneUntouched) {
  auto db = open_db();
  ASSERT_TRUE(db);
  ASSERT_TRUE(db->put_suit({"s", {{"a", ""}, {"b", ""}}, 0}).ok());
  EXPECT_EQ(db->put_suit({"s", {{"c", ""}, {"c", "again"}}, 0}).status.code, StatusCode::invalid);
  EXPECT_EQ(db->put_suit({"s", {{"", "nameless"}}, 0}).status.code, StatusCode::invalid);
  EXPECT_EQ(db->put_suit({"", {}, 0}).status.code, StatusCode::invalid);
  EXPECT_EQ(member_ids(*db->get_suit("s").value), (std::vector<std::string>{"a", "b"}));
}

TEST_P(SuitsTest, DeletingASuitKeepsItsBatchHistory) {
  auto db = open_db();
  ASSERT_TRUE(db);
  ASSERT_TRUE(db->put_suit({"s", {{"a", ""}}, 0}).ok());
  NewBatch batch = make_batch("a", 1);
  batch.suit_id = "s";
  ASSERT_TRUE(db->insert_batch(batch, make_calibration(true)).ok());
  ASSERT_TRUE(db->delete_suit("s").ok());
  EXPECT_EQ(db->current_calibration("a").value->suit_id, "s");
}

MAGCAL_BOTH_BACKENDS(SuitsTest);

}  // namespace
}  // namespace magcal::storage::testing
