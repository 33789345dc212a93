// Stateless replicas: two real magcald processes on one real PostgreSQL server (nothing mocked).
//
//   WritesThroughOneAreSeenThroughTheOther
//       upload via A; B answers it, caches it (304 on its ETag); a newer upload via A must be
//       visible through B's GET within kVisibilityBound (B's cached answer was dropped by the
//       NOTIFY of A's commit) — the measured delay is printed and recorded; B's old ETag then
//       gives 200 with a new one; history and bit-exact samples via B; suits created via B are
//       seen via A, and a member upload via B changes the suit answer's ETag via A.
//   FiftyConcurrentUploadsToOneDeviceAcrossBoth
//       history count = number of 201s; current = the latest recorded_at.
//   SigkillOfAReplicaUnderLoadLosesNothingAcknowledged
//       uploads through both; A gets SIGKILL; every 201 (from A too) is there, bit-exact, via B.
//   PostgresRestartUnderLoad (a private server: the others must not see it go down)
//       uploads through both while the server is restarted with pg_ctl -m immediate (a crash:
//       no checkpoint). Every answer is a 201 or a 503 problem+json with Retry-After — never
//       another status, never a hang; uploads succeed again afterwards; every 201 is there,
//       bit-exact.
//   ReplicaStartedWhilePostgresIsDownBecomesReady
//       the replica listens, /readyz and uploads say 503; once the server is up /readyz turns
//       200 by itself and uploads succeed.
#include <signal.h>

#include <atomic>
#include <chrono>
#include <mutex>
#include <thread>

#include "integration_support.hpp"
#include "magcal/pg_cluster.hpp"

namespace magcal::itest {
namespace {

using Clock = std::chrono::steady_clock;
using test::PgCluster;

// The bound the docs state for a write through one replica to show through another's GET: the
// NOTIFY reaches the other replica within milliseconds of the COMMIT; a second leaves room for a
// loaded 2-core machine.
constexpr std::chrono::milliseconds kVisibilityBound{1000};
// How long a replica may take to become ready after PostgreSQL is back: the pool's reconnect
// backoff is at most 1 s (pg_pool.hpp); the rest is the server's own start-up on a loaded box.
constexpr std::chrono::seconds kReadyAfterRestart{15};
// Load phases: long enough for dozens of uploads per phase on 2 cores, short enough for CI.
constexpr std::chrono::milliseconds kLoadBeforeFault{400};
constexpr std::chrono::milliseconds kLoadAfterFault{1500};

struct Acked {
  std::string device;
  int64_t batch_id = 0;
  std::vector<Vec3> samples;
};

// Replicas on one fresh schema, and the load and checks the tests share.
class ReplicaHarness {
 public:
  // A fresh schema on the run's shared server (or on `cluster` if given).
  void use_cluster(PgCluster* cluster) {
    std::string error;
    std::optional<std::string> uri =
        cluster ? cluster->new_database_uri(&error) : PgCluster::shared_database_uri(&error);
    if (!uri && PgCluster::not_installed(error)) GTEST_SKIP() << error;
    ASSERT_TRUE(uri) << error;
    uri_ = *uri;
  }

  std::unique_ptr<TestServer> replica() {
    test::ServerOptions options;
    options.pass_db = false;
    options.args = {"--db", uri_};
    options.capture_stderr = true;
    auto server = std::make_unique<TestServer>(options);
    std::string error;
    EXPECT_TRUE(server->start(&error)) << error;
    return server;
  }

  static httplib::Result upload(httplib::Client& client, const std::string& device,
                                const std::vector<Vec3>& samples, json extra = json::object()) {
    return client.Post("/v1/devices/" + device + "/batches", body_json(samples, std::move(extra)),
                       kJson);
  }

  static void expect_bit_exact(httplib::Client& client, const Acked& acked) {
    auto r = client.Get("/v1/devices/" + acked.device + "/batches/" +
                        std::to_string(acked.batch_id) + "/samples");
    ASSERT_TRUE(r && r->status == 200)
        << "acknowledged batch " << acked.batch_id << " of " << acked.device << ": " << describe(r);
    const json stored = body_of(r)["samples"];
    ASSERT_EQ(stored.size(), acked.samples.size());
    for (size_t i = 0; i < acked.samples.size(); ++i) {
      for (int k = 0; k < 3; ++k) {
        ASSERT_TRUE(same_bits(stored[i][k].get<double>(), acked.samples[i][k]))
            << "batch " << acked.batch_id << " sample " << i;
      }
    }
  }

  static bool wait_ready(TestServer& server, std::chrono::seconds limit) {
    auto client = server.make_client();
    const auto deadline = Clock::now() + limit;
    while (Clock::now() < deadline) {
      auto r = client->Get("/readyz");
      if (r && r->status == 200) return true;
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    return false;
  }

  // Uploaders: `per_replica` threads per server, each on its own devices, until `stop`. Every
  // 201 is recorded; any other answer must be a 503 problem+json with Retry-After (counted) —
  // unless `dead` says that server was killed (then transport errors are expected there).
  struct Load {
    std::mutex mutex;
    std::vector<Acked> acked;
    std::atomic<int> refused_503{0};
    std::atomic<int> wrong{0};
    std::string first_wrong;
    std::atomic<bool> stop{false};
    std::vector<std::thread> threads;
  };

  void start_load(Load& load, const std::vector<TestServer*>& servers, int per_replica,
                  const std::vector<const std::atomic<bool>*>& dead) {
    for (size_t s = 0; s < servers.size(); ++s) {
      for (int t = 0; t < per_replica; ++t) {
        load.threads.emplace_back([&load, server = servers[s], dead_flag = dead[s], s, t] {
          auto client = server->make_client();
          const std::string device = "load-" + std::to_string(s) + "-" + std::to_string(t);
          for (uint64_t i = 0; !load.stop; ++i) {
            const std::vector<Vec3> samples = good_samples(1000 * (10 * s + t) + i, 120);
            auto r = upload(*client, device, samples);
            if (r && r->status == 201) {
              std::lock_guard lock(load.mutex);
              load.acked.push_back({device, body_of(r)["batch_id"].get<int64_t>(), samples});
              continue;
            }
            const bool killed = dead_flag != nullptr && dead_flag->load();
            if (killed) return;
            const bool unavailable =
                r && is_problem(r, 503, "unavailable") && r->get_header_value("Retry-After") == "1";
            if (unavailable) {
              ++load.refused_503;
            } else {
              std::lock_guard lock(load.mutex);
              if (load.wrong++ == 0) load.first_wrong = describe(r);
            }
            std::this_thread::sleep_for(std::chrono::milliseconds(20));
          }
        });
      }
    }
  }

  static void stop_load(Load& load) {
    load.stop = true;
    for (std::thread& thread : load.threads) thread.join();
  }

  std::string uri_;
};

class ReplicasTest : public ::testing::Test, public ReplicaHarness {
 protected:
  void SetUp() override { ASSERT_NO_FATAL_FAILURE(use_cluster(nullptr)); }
};

// Writing to a replica that was just killed must fail the request, not the test process.
const bool kSigpipeIgnored = [] { return signal(SIGPIPE, SIG_IGN) != SIG_ERR; }();

TEST_F(ReplicasTest, WritesThroughOneAreSeenThroughTheOther) {
  auto a = replica(), b = replica();
  ASSERT_TRUE(a->running() && b->running());
  auto ca = a->make_client(), cb = b->make_client();

  const std::vector<Vec3> first = good_samples(1);
  auto up1 = upload(*ca, "imu-1", first, {{"recorded_at", "2026-12-01T10:00:00Z"}});
  ASSERT_TRUE(up1 && up1->status == 201) << describe(up1);
  auto got = cb->Get("/v1/devices/imu-1/calibration");
  ASSERT_TRUE(got && got->status == 200) << describe(got);
  const std::string old_etag = got->get_header_value("ETag");
  httplib::Headers if_old = {{"If-None-Match", old_etag}};
  auto cached = cb->Get("/v1/devices/imu-1/calibration", if_old);
  ASSERT_TRUE(cached && cached->status == 304) << describe(cached);  // now in B's cache
  EXPECT_EQ(cached->get_header_value("ETag"), old_etag);

  const std::vector<Vec3> second = good_samples(2);
  auto up2 = upload(*ca, "imu-1", second, {{"recorded_at", "2026-12-02T10:00:00Z"}});
  ASSERT_TRUE(up2 && up2->status == 201) << describe(up2);
  const int64_t second_id = body_of(up2)["batch_id"];
  const auto written = Clock::now();
  std::optional<std::chrono::microseconds> visible_after;
  while (Clock::now() - written < 2 * kVisibilityBound) {
    auto r = cb->Get("/v1/devices/imu-1/calibration");
    if (r && r->status == 200 && body_of(r)["batch_id"] == second_id) {
      visible_after = std::chrono::duration_cast<std::chrono::microseconds>(Clock::now() - written);
      break;
    }
  }
  ASSERT_TRUE(visible_after) << "replica B kept answering the replaced calibration";
  std::printf("write via A visible via B after %.3f ms\n", visible_after->count() / 1000.0);
  RecordProperty("visibility_us", std::to_string(visible_after->count()));
  EXPECT_LE(*visible_after, kVisibilityBound);

  auto changed = cb->Get("/v1/devices/imu-1/calibration", if_old);
  ASSERT_TRUE(changed && changed->status == 200) << describe(changed);
  EXPECT_NE(changed->get_header_value("ETag"), old_etag);
  // Both replicas render the same stored document: the same strong ETag.
  auto via_a = ca->Get("/v1/devices/imu-1/calibration");
  ASSERT_TRUE(via_a && via_a->status == 200);
  EXPECT_EQ(via_a->get_header_value("ETag"), changed->get_header_value("ETag"));
  EXPECT_EQ(via_a->body, changed->body);

  auto history = cb->Get("/v1/devices/imu-1/calibrations");
  ASSERT_TRUE(history && history->status == 200);
  ASSERT_EQ(body_of(history)["items"].size(), 2u);
  EXPECT_EQ(body_of(history)["items"][0]["batch_id"], second_id);
  expect_bit_exact(*cb, {"imu-1", body_of(up1)["batch_id"].get<int64_t>(), first});

  // Suits: created via B, seen via A; a member's upload via B changes A's suit answer.
  auto put =
      cb->Put("/v1/suits/rig", R"({"devices":[{"device_id":"imu-1","name":"head"}]})", kJson);
  ASSERT_TRUE(put && (put->status == 200 || put->status == 201)) << describe(put);
  auto suit = ca->Get("/v1/suits/rig/calibration");
  ASSERT_TRUE(suit && suit->status == 200) << describe(suit);
  const std::string suit_etag = suit->get_header_value("ETag");
  auto suit_cached = ca->Get("/v1/suits/rig/calibration", {{"If-None-Match", suit_etag}});
  ASSERT_TRUE(suit_cached && suit_cached->status == 304) << describe(suit_cached);
  auto up3 = upload(*cb, "imu-1", good_samples(3), {{"recorded_at", "2026-12-03T10:00:00Z"}});
  ASSERT_TRUE(up3 && up3->status == 201);
  auto suit_changed = ca->Get("/v1/suits/rig/calibration", {{"If-None-Match", suit_etag}});
  ASSERT_TRUE(suit_changed && suit_changed->status == 200) << describe(suit_changed);
  auto gone = ca->Delete("/v1/suits/rig");
  ASSERT_TRUE(gone && gone->status == 204) << describe(gone);
  auto missing = cb->Get("/v1/suits/rig");
  EXPECT_TRUE(is_problem(missing, 404, "not-found") || (missing && missing->status == 404))
      << describe(missing);
}

TEST_F(ReplicasTest, FiftyConcurrentUploadsToOneDeviceAcrossBoth) {
  auto a = replica(), b = replica();
  ASSERT_TRUE(a->running() && b->running());
  constexpr int kThreads = 10, kEach = 5;  // 50 uploads, half through each replica
  std::atomic<int> created{0};
  std::mutex mutex;
  std::vector<std::pair<int, int64_t>> accepted;  // (recorded day, batch id)
  std::vector<std::thread> threads;
  for (int t = 0; t < kThreads; ++t) {
    threads.emplace_back([&, t] {
      auto client = (t % 2 == 0 ? a : b)->make_client();
      for (int i = 0; i < kEach; ++i) {
        const int minute = t * kEach + i;  // distinct recording times
        char recorded[32];
        std::snprintf(recorded, sizeof recorded, "2026-12-01T10:%02d:00Z", minute);
        auto r = upload(*client, "shared", good_samples(500 + minute), {{"recorded_at", recorded}});
        if (!r || r->status != 201) continue;
        ++created;
        std::lock_guard lock(mutex);
        json body = body_of(r);
        if (body["calibration"]["accepted"] == true) {
          accepted.emplace_back(minute, body["batch_id"].get<int64_t>());
        }
      }
    });
  }
  for (std::thread& thread : threads) thread.join();
  EXPECT_EQ(created.load(), kThreads * kEach);
  ASSERT_FALSE(accepted.empty());
  const int64_t latest = std::max_element(accepted.begin(), accepted.end())->second;
  for (TestServer* server : {a.get(), b.get()}) {
    auto client = server->make_client();
    auto history = client->Get("/v1/devices/shared/calibrations?limit=1000");
    ASSERT_TRUE(history && history->status == 200);
    EXPECT_EQ(body_of(history)["items"].size(), static_cast<size_t>(created.load()));
    auto current = client->Get("/v1/devices/shared/calibration");
    ASSERT_TRUE(current && current->status == 200);
    EXPECT_EQ(body_of(current)["batch_id"], latest);
  }
}

TEST_F(ReplicasTest, SigkillOfAReplicaUnderLoadLosesNothingAcknowledged) {
  auto a = replica(), b = replica();
  ASSERT_TRUE(a->running() && b->running());
  Load load;
  std::atomic<bool> a_dead{false};
  start_load(load, {a.get(), b.get()}, 2, {&a_dead, nullptr});
  std::this_thread::sleep_for(kLoadBeforeFault);
  a_dead = true;
  a->kill();
  std::this_thread::sleep_for(kLoadAfterFault / 2);
  stop_load(load);
  EXPECT_EQ(load.wrong.load(), 0) << load.first_wrong;
  ASSERT_GT(load.acked.size(), 4u) << "the load never got going";
  auto client = b->make_client();
  for (const Acked& acked : load.acked) ASSERT_NO_FATAL_FAILURE(expect_bit_exact(*client, acked));
  std::string error;
  ASSERT_TRUE(a->restart(&error)) << error;
  auto restarted = a->make_client();
  expect_bit_exact(*restarted, load.acked.front());
}

TEST(ReplicasFaultTest, PostgresRestartUnderLoad) {
  std::string error;
  std::unique_ptr<PgCluster> cluster = PgCluster::start(&error);
  if (!cluster && PgCluster::not_installed(error)) GTEST_SKIP() << error;
  ASSERT_TRUE(cluster) << error;
  ReplicaHarness fixture;
  ASSERT_NO_FATAL_FAILURE(fixture.use_cluster(cluster.get()));
  auto a = fixture.replica(), b = fixture.replica();
  ASSERT_TRUE(a->running() && b->running());
  ReplicaHarness::Load load;
  fixture.start_load(load, {a.get(), b.get()}, 2, {nullptr, nullptr});
  std::this_thread::sleep_for(kLoadBeforeFault);
  const size_t before_restart = load.acked.size();
  ASSERT_TRUE(cluster->restart_immediate(&error)) << error;
  EXPECT_TRUE(ReplicaHarness::wait_ready(*a, kReadyAfterRestart));
  EXPECT_TRUE(ReplicaHarness::wait_ready(*b, kReadyAfterRestart));
  size_t after_ready = 0;
  {
    std::lock_guard lock(load.mutex);
    after_ready = load.acked.size();
  }
  std::this_thread::sleep_for(kLoadAfterFault);
  ReplicaHarness::stop_load(load);
  EXPECT_EQ(load.wrong.load(), 0) << "an answer that is neither 201 nor 503: " << load.first_wrong;
  EXPECT_GT(before_restart, 0u) << "no upload before the restart";
  EXPECT_GT(load.acked.size(), after_ready) << "uploads did not succeed again after the restart";
  std::printf("%zu uploads acknowledged, %d refused with 503 during the restart\n",
              load.acked.size(), load.refused_503.load());
  auto client = b->make_client();
  for (const Acked& acked : load.acked)
    ASSERT_NO_FATAL_FAILURE(fixture.expect_bit_exact(*client, acked));
}

TEST(ReplicasFaultTest, ReplicaStartedWhilePostgresIsDownBecomesReady) {
  std::string error;
  std::unique_ptr<PgCluster> cluster = PgCluster::start(&error);
  if (!cluster && PgCluster::not_installed(error)) GTEST_SKIP() << error;
  ASSERT_TRUE(cluster) << error;
  ReplicaHarness fixture;
  ASSERT_NO_FATAL_FAILURE(fixture.use_cluster(cluster.get()));
  ASSERT_TRUE(cluster->stop_immediate(&error)) << error;
  auto server = fixture.replica();
  ASSERT_TRUE(server->running());
  auto client = server->make_client();
  EXPECT_TRUE(is_problem(client->Get("/readyz"), 503, "unavailable"));
  auto refused = ReplicaHarness::upload(*client, "late", good_samples(7));
  EXPECT_TRUE(is_problem(refused, 503, "unavailable"));
  EXPECT_EQ(refused ? refused->get_header_value("Retry-After") : "", "1");
  ASSERT_TRUE(cluster->start_again(&error)) << error;
  ASSERT_TRUE(ReplicaHarness::wait_ready(*server, kReadyAfterRestart)) << server->stderr_text();
  auto stored = ReplicaHarness::upload(*client, "late", good_samples(7));
  EXPECT_TRUE(stored && stored->status == 201) << describe(stored);
}

}  // namespace
}  // namespace magcal::itest
