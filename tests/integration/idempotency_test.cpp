// idempotency_test.cpp — Idempotency-Key on device and suit uploads, against the real magcald:
// a retry is answered with the first 201 (marked Idempotent-Replayed) and stores nothing, across a
// restart too; another request under the same key is 422; concurrent retries store one batch; a
// key whose answer was lost (stored with its batches, the process killed before the answer was)
// gets its answer rebuilt from the stored batches.
#include <future>
#include <set>
#include <thread>

#include "database_edit.hpp"

namespace magcal::itest {
namespace {

class Idempotency : public DatabaseEditTest {
 protected:
  httplib::Result post_keyed(const std::string& path, const std::string& body,
                             const std::string& key) {
    return http().Post(path, {{"Idempotency-Key", key}}, body, kJson);
  }
};

TEST_F(Idempotency, RetryReplaysTheFirstAnswerAndStoresNothing) {
  const std::string body = body_json(good_samples(1201));
  auto first = post_keyed(batches_path("idem-01"), body, "take-0001");
  ASSERT_TRUE(first && first->status == 201) << describe(first);
  EXPECT_FALSE(first->has_header("Idempotent-Replayed"));
  for (const char* key : {"take-0001", "\"take-0001\""}) {  // bare or sf-string: one key
    auto retry = post_keyed(batches_path("idem-01"), body, key);
    ASSERT_TRUE(retry && retry->status == 201) << describe(retry);
    EXPECT_EQ(retry->get_header_value("Idempotent-Replayed"), "true");
    EXPECT_EQ(retry->body, first->body);
    EXPECT_EQ(retry->get_header_value("Location"), first->get_header_value("Location"));
  }
  EXPECT_EQ(history_size("idem-01"), 1);

  // Durable: the key outlives the process.
  std::string error;
  ASSERT_TRUE(server_->restart(&error)) << error;
  client_ = server_->make_client();  // the port may differ after a restart
  auto after_restart = post_keyed(batches_path("idem-01"), body, "take-0001");
  ASSERT_TRUE(after_restart && after_restart->status == 201) << describe(after_restart);
  EXPECT_EQ(after_restart->body, first->body);
  EXPECT_EQ(history_size("idem-01"), 1);

  // Without a key, or with another, the same body is a new upload.
  auto plain = http().Post(batches_path("idem-01"), body, kJson);
  ASSERT_TRUE(plain && plain->status == 201) << describe(plain);
  auto other_key = post_keyed(batches_path("idem-01"), body, "take-0002");
  ASSERT_TRUE(other_key && other_key->status == 201) << describe(other_key);
  EXPECT_EQ(history_size("idem-01"), 3);
  // The same key on another device is another key.
  auto other_device = post_keyed(batches_path("idem-02"), body, "take-0001");
  ASSERT_TRUE(other_device && other_device->status == 201) << describe(other_device);
  EXPECT_FALSE(other_device->has_header("Idempotent-Replayed"));
}

// The state a SIGKILL between the insert and the answer's own write leaves: the key and its batch
// stored, no answer (the key's response columns NULL).
TEST_F(Idempotency, ALostAnswerIsRebuiltFromTheStoredBatchAndStoresNothing) {
  const std::string body = body_json(good_samples(1211));
  auto first = post_keyed(batches_path("idem-09"), body, "take-0009");
  ASSERT_TRUE(first && first->status == 201) << describe(first);
  const json answer = body_of(first);
  EXPECT_EQ(answer["current"], true);
  ASSERT_TRUE(answer["drift"].is_object());
  // A later upload replaces it as the device's current calibration.
  const json later = upload("idem-09", good_samples(1212));
  ASSERT_EQ(later["current"], true);

  edit_database(
      "UPDATE idempotency_keys SET response_status = NULL, response_location = NULL, "
      "response_body = NULL WHERE key = 'take-0009'");
  auto retry = post_keyed(batches_path("idem-09"), body, "take-0009");
  ASSERT_TRUE(retry && retry->status == 201) << describe(retry);
  EXPECT_EQ(retry->get_header_value("Idempotent-Replayed"), "true");
  EXPECT_EQ(retry->get_header_value("Location"), first->get_header_value("Location"));
  const json rebuilt = body_of(retry);
  EXPECT_EQ(rebuilt["batch_id"], answer["batch_id"]);
  EXPECT_EQ(rebuilt["created_at"], answer["created_at"]);
  EXPECT_EQ(rebuilt["recorded_at"], answer["recorded_at"]);
  EXPECT_EQ(rebuilt["calibration"], answer["calibration"]);
  // Said as it is now: the later upload is current; and no drift verdict (the calibration before
  // the stored batch is no longer the device's current one to compare with).
  EXPECT_EQ(rebuilt["current"], false);
  EXPECT_TRUE(rebuilt["drift"].is_null()) << rebuilt["drift"].dump();
  EXPECT_EQ(history_size("idem-09"), 2);
  // The rebuilt answer is kept: the next retry replays it byte for byte.
  auto again = post_keyed(batches_path("idem-09"), body, "take-0009");
  ASSERT_TRUE(again && again->status == 201) << describe(again);
  EXPECT_EQ(again->body, retry->body);
  EXPECT_EQ(history_size("idem-09"), 2);
}

TEST_F(Idempotency, SameKeyWithAnotherRequestIs422AndStoresNothing) {
  auto first = post_keyed(batches_path("idem-03"), body_json(good_samples(1202)), "k-3");
  ASSERT_TRUE(first && first->status == 201) << describe(first);
  auto other_body = post_keyed(batches_path("idem-03"), body_json(good_samples(1203)), "k-3");
  EXPECT_TRUE(is_problem(other_body, 422, "idempotency-key-reused")) << describe(other_body);
  auto other_query = http().Post(batches_path("idem-03") + "?unit=nT", {{"Idempotency-Key", "k-3"}},
                                 body_csv(good_samples(1202)), kCsv);
  EXPECT_TRUE(is_problem(other_query, 422, "idempotency-key-reused")) << describe(other_query);
  EXPECT_EQ(history_size("idem-03"), 1);
}

// The query is part of the request a key names: the same CSV body under the same key with
// another temperature_c (a different batch once stored) is another request, not a retry.
TEST_F(Idempotency, SameKeyAndBodyWithAnotherQueryIs422) {
  const std::string csv = body_csv(good_samples(1208));
  auto first = http().Post(batches_path("idem-06") + "?temperature_c=21.5",
                           {{"Idempotency-Key", "k-6"}}, csv, kCsv);
  ASSERT_TRUE(first && first->status == 201) << describe(first);
  auto warmer = http().Post(batches_path("idem-06") + "?temperature_c=35",
                            {{"Idempotency-Key", "k-6"}}, csv, kCsv);
  EXPECT_TRUE(is_problem(warmer, 422, "idempotency-key-reused")) << describe(warmer);
  auto without = http().Post(batches_path("idem-06"), {{"Idempotency-Key", "k-6"}}, csv, kCsv);
  EXPECT_TRUE(is_problem(without, 422, "idempotency-key-reused")) << describe(without);
  EXPECT_EQ(history_size("idem-06"), 1);
}

TEST_F(Idempotency, MalformedOrRepeatedKeysAre400) {
  const std::string body = body_json(good_samples(1204));
  for (const std::string& key :
       {std::string(256, 'k'), std::string("a\x01b"), std::string("\"a")}) {
    SCOPED_TRACE(key.substr(0, 8));
    auto r = post_keyed(batches_path("idem-04"), body, key);
    EXPECT_TRUE(is_problem(r, 400, "invalid-idempotency-key")) << describe(r);
  }
  auto twice =
      http().Post(batches_path("idem-04"),
                  {{"Idempotency-Key", "a-key"}, {"Idempotency-Key", "b-key"}}, body, kJson);
  EXPECT_TRUE(is_problem(twice, 400, "invalid-idempotency-key")) << describe(twice);
  EXPECT_EQ(history_size("idem-04"), -1);
}

// Retries racing each other: each gets the first upload's 201 (fresh or replayed) or 409 while
// it runs — and exactly one batch is stored.
TEST_F(Idempotency, ConcurrentRetriesStoreOneBatch) {
  const std::string body = body_json(good_samples(1205));
  constexpr int kRetries = 8;
  std::vector<std::future<std::pair<int, std::string>>> answers;
  for (int i = 0; i < kRetries; ++i) {
    answers.push_back(std::async(std::launch::async, [&] {
      auto client = server_->make_client();
      auto r = client->Post(batches_path("idem-05"), {{"Idempotency-Key", "race"}}, body, kJson);
      if (!r) return std::pair<int, std::string>{0, ""};
      return std::pair<int, std::string>{r->status, r->status == 201 ? r->body : ""};
    }));
  }
  std::set<std::string> bodies;
  for (auto& answer : answers) {
    auto [status, text] = answer.get();
    EXPECT_TRUE(status == 201 || status == 409) << status;
    if (status == 201) bodies.insert(text);
  }
  EXPECT_EQ(bodies.size(), 1u) << "every 201 is the first upload's answer";
  EXPECT_EQ(history_size("idem-05"), 1);
}

TEST_F(Idempotency, SuitUploadRetryIsReplayed) {
  auto put = http().Put("/v1/suits/idem-rig", R"({"devices":["rig-a","rig-b"]})", kJson);
  ASSERT_TRUE(put && put->status < 300) << describe(put);
  json batches = {{"rig-a", {{"samples", samples_array(good_samples(1206))}}},
                  {"rig-b", {{"samples", samples_array(good_samples(1207))}}}};
  const std::string body = json{{"batches", batches}}.dump();
  auto first = post_keyed("/v1/suits/idem-rig/batches", body, "suit-take-1");
  ASSERT_TRUE(first && first->status == 201) << describe(first);
  auto retry = post_keyed("/v1/suits/idem-rig/batches", body, "suit-take-1");
  ASSERT_TRUE(retry && retry->status == 201) << describe(retry);
  EXPECT_EQ(retry->get_header_value("Idempotent-Replayed"), "true");
  EXPECT_EQ(retry->body, first->body);
  EXPECT_EQ(history_size("rig-a"), 1);
  EXPECT_EQ(history_size("rig-b"), 1);
}

}  // namespace
}  // namespace magcal::itest
