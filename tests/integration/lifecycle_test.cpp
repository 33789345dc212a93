// lifecycle_test.cpp — what survives a restart, concurrent uploads, graceful shutdown with
// requests in flight. Against the real magcald (see integration_support.hpp).
#include <signal.h>

#include <atomic>
#include <mutex>
#include <set>
#include <thread>

#include "integration_support.hpp"

namespace magcal::itest {
namespace {

class Lifecycle : public ServerTest {};

// Everything a client can read comes back identical after SIGTERM + start on the same file.
TEST_F(Lifecycle, RestartKeepsEverything) {
  upload("keep-01", good_samples(601),
         {{"recorded_at", "2026-12-01T00:00:00Z"}, {"meta", {{"rig", "A"}}}});
  upload("keep-01", refused_samples(602), {{"recorded_at", "2026-12-02T00:00:00Z"}});
  json b = upload("keep-02", good_samples(603), {{"recorded_at", "2026-12-03T00:00:00Z"}});
  ASSERT_TRUE(b.is_object());
  const auto samples_path =
      "/v1/devices/keep-02/batches/" + std::to_string(b["batch_id"].get<long long>()) + "/samples";

  auto snapshot = [&] {
    std::vector<std::string> s;
    for (const std::string path :
         {"/v1/devices", "/v1/devices/keep-01/calibration", "/v1/devices/keep-01/calibrations",
          "/v1/devices/keep-02/calibration", "/v1/devices/keep-02/calibrations"}) {
      auto r = http().Get(path);
      EXPECT_TRUE(r && r->status == 200) << path << ": " << describe(r);
      json doc = body_of(r);
      // age_seconds moves with the clock; it is not stored state.
      if (doc.is_object()) doc.erase("age_seconds");
      s.push_back(path + " " + doc.dump() + " etag=" + (r ? r->get_header_value("ETag") : ""));
    }
    auto csv = http().Get(samples_path, {{"Accept", "text/csv"}});
    EXPECT_TRUE(csv && csv->status == 200) << describe(csv);
    s.push_back(csv ? csv->body : "");
    return s;
  };
  const auto before = snapshot();

  client_.reset();
  auto status = server_->stop();
  ASSERT_TRUE(status.has_value());
  EXPECT_TRUE(status->exited && status->code == 0) << status->describe() << "\n"
                                                   << server_->stderr_text();
  std::string error;
  ASSERT_TRUE(server_->restart(&error)) << error;
  client_ = server_->make_client();

  const auto after = snapshot();
  ASSERT_EQ(before.size(), after.size());
  for (std::size_t i = 0; i < before.size(); ++i) EXPECT_EQ(before[i], after[i]);

  // And it keeps accepting: the next id is new.
  json c = upload("keep-02", good_samples(604), {{"recorded_at", "2026-12-04T00:00:00Z"}});
  EXPECT_NE(c["batch_id"], b["batch_id"]);
  EXPECT_EQ(history("keep-02").size(), 2u);
}

TEST_F(Lifecycle, RestartAfterSigkillKeepsAcknowledgedUploads) {
  json a = upload("kill-01", good_samples(611));
  ASSERT_TRUE(a.is_object());
  client_.reset();
  auto status = server_->kill();
  ASSERT_TRUE(status.has_value());
  EXPECT_TRUE(status->signaled && status->signal == SIGKILL) << status->describe();
  std::string error;
  ASSERT_TRUE(server_->restart(&error)) << error;
  client_ = server_->make_client();
  auto cur = http().Get("/v1/devices/kill-01/calibration");
  ASSERT_TRUE(cur && cur->status == 200) << describe(cur);
  EXPECT_EQ(body_of(cur)["batch_id"], a["batch_id"]);
}

// Eight threads, each with its own connection, upload at once: all 201, ids unique, all stored.
TEST_F(Lifecycle, ConcurrentUploadsFromEightThreads) {
  constexpr int kThreads = 8;
  constexpr int kPerThread = 6;
  std::mutex mutex;
  std::vector<long long> ids;
  std::vector<std::string> failures;
  std::vector<std::thread> threads;
  for (int t = 0; t < kThreads; ++t) {
    threads.emplace_back([&, t] {
      auto client = server_->make_client();
      for (int i = 0; i < kPerThread; ++i) {
        // Half the threads share one device (contention on one device's "current"), half have their
        // own.
        const std::string device = t % 2 == 0 ? "conc-shared" : "conc-" + std::to_string(t);
        auto r = client->Post("/v1/devices/" + device + "/batches",
                              body_json(good_samples(1000 + t * 100 + i)), kJson);
        std::lock_guard lock(mutex);
        if (!r || r->status != 201) {
          failures.push_back(device + ": " + describe(r));
          continue;
        }
        ids.push_back(body_of(r)["batch_id"].get<long long>());
      }
    });
  }
  for (auto& th : threads) th.join();
  EXPECT_TRUE(failures.empty()) << failures.size() << " failed, first: " << failures.front();
  std::set<long long> unique(ids.begin(), ids.end());
  EXPECT_EQ(ids.size(), static_cast<std::size_t>(kThreads * kPerThread));
  EXPECT_EQ(unique.size(), ids.size()) << "batch ids must be unique";

  EXPECT_EQ(history("conc-shared", 7).size(), static_cast<std::size_t>(kThreads / 2 * kPerThread));
  std::set<long long> stored;
  for (const auto& it : history("conc-shared", 7)) stored.insert(it["batch_id"].get<long long>());
  for (int t = 1; t < kThreads; t += 2) {
    auto items = history("conc-" + std::to_string(t));
    EXPECT_EQ(items.size(), static_cast<std::size_t>(kPerThread));
    for (const auto& it : items) stored.insert(it["batch_id"].get<long long>());
  }
  EXPECT_EQ(stored, unique);
}

// SIGTERM while uploads are in flight: the request whose body is half sent when the signal
// arrives still completes with 201, every request answered 201 is stored, nothing gets a 5xx, and
// the process exits 0.
TEST_F(Lifecycle, SigtermFinishesInFlightUploadsAndExitsZero) {
  const std::string body = body_json(good_samples(700), {{"recorded_at", "2026-12-05T00:00:00Z"}});

  // 1. A connection the server is certainly serving: a first request answered on it, then an
  //    upload whose headers and first half of the body are sent before the signal.
  test::RawConnection in_flight;
  std::string error;
  ASSERT_TRUE(in_flight.connect(server_->host(), server_->port(), &error)) << error;
  ASSERT_TRUE(in_flight.send("GET /healthz HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n"));
  auto hello = in_flight.read_response(std::chrono::seconds(10));
  ASSERT_TRUE(hello && hello->status == 200);
  const std::string head =
      "POST /v1/devices/term-01/batches HTTP/1.1\r\nHost: 127.0.0.1\r\n"
      "Content-Type: application/json\r\nConnection: close\r\nContent-Length: " +
      std::to_string(body.size()) + "\r\n\r\n";
  ASSERT_TRUE(in_flight.send(head + body.substr(0, body.size() / 2)));

  // 2. Background load on four more connections.
  std::atomic<bool> go{true};
  std::mutex mutex;
  std::vector<long long> acknowledged;
  std::vector<std::string> bad;
  std::vector<std::thread> load;
  for (int t = 0; t < 4; ++t) {
    load.emplace_back([&, t] {
      auto client = server_->make_client();
      for (int i = 0; go && i < 1000; ++i) {
        auto r = client->Post("/v1/devices/term-bg-" + std::to_string(t) + "/batches", body, kJson);
        std::lock_guard lock(mutex);
        if (!r) break;  // connection refused / closed: the server has stopped accepting
        if (r->status == 201) {
          acknowledged.push_back(body_of(r)["batch_id"].get<long long>());
        } else if (r->status != 503) {
          bad.push_back(describe(r));  // 503 "shutting down" is an acceptable refusal
        }
      }
    });
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  ASSERT_TRUE(server_->send_signal(SIGTERM));
  std::this_thread::sleep_for(std::chrono::milliseconds(200));

  // 3. The rest of the in-flight body: it must still be served.
  ASSERT_TRUE(in_flight.send(body.substr(body.size() / 2)))
      << "the server dropped an in-flight request";
  auto done = in_flight.read_response(std::chrono::seconds(10));
  ASSERT_TRUE(done.has_value()) << "no answer to the in-flight upload";
  EXPECT_EQ(done->status, 201) << done->body;
  go = false;
  for (auto& th : load) th.join();

  auto status = server_->wait_exit(std::chrono::seconds(15));
  ASSERT_TRUE(status.has_value()) << "magcald did not exit within 15 s of SIGTERM";
  EXPECT_TRUE(status->exited && status->code == 0) << status->describe() << "\n"
                                                   << server_->stderr_text();
  EXPECT_TRUE(bad.empty()) << bad.size() << " bad answers during shutdown, first: " << bad.front();

  // 4. Everything acknowledged is there after a restart.
  std::string err;
  ASSERT_TRUE(server_->restart(&err)) << err;
  client_ = server_->make_client();
  std::set<long long> stored;
  for (int t = 0; t < 4; ++t)
    for (const auto& it : history("term-bg-" + std::to_string(t), 200))
      stored.insert(it["batch_id"].get<long long>());
  for (auto id : acknowledged)
    EXPECT_TRUE(stored.count(id)) << "acknowledged batch " << id << " lost";
  json term = body_of(http().Get("/v1/devices/term-01/calibrations"));
  EXPECT_EQ(term["items"].size(), 1u);
}

// A drain bounded by --drain-seconds: with one client trickling a request header (a byte every
// 100 ms, never tripping the 5 s read timeout) and another trickling an upload body, SIGTERM
// still ends magcald within the grace plus a margin, exit 0, the database closed cleanly (the
// "stopped" line comes after the close) and reopened as it was.
class LifecycleDrain : public ServerTest {
 protected:
  static constexpr int kDrainSeconds = 1;
  test::ServerOptions options() override {
    test::ServerOptions o;
    o.args = {"--drain-seconds", std::to_string(kDrainSeconds)};
    return o;
  }
};

TEST_F(LifecycleDrain, SigtermWithSlowSendersExitsWithinTheGrace) {
  json kept = upload("drain-01", good_samples(710), {{"recorded_at", "2026-12-06T00:00:00Z"}});
  ASSERT_TRUE(kept.is_object());
  const std::string body = body_json(good_samples(711), {});
  std::atomic<bool> go{true};
  auto trickle = [&](std::string head, std::string rest) {
    test::RawConnection c;
    std::string error;
    if (!c.connect(server_->host(), server_->port(), &error) || !c.send(head)) return;
    for (char byte : rest) {
      if (!go || !c.send(std::string_view(&byte, 1))) return;
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
  };
  // Never-ending header (X-Slow values long enough to outlast the test) and a never-ending body.
  std::thread slow_header(trickle, "GET /healthz HTTP/1.1\r\nHost: 127.0.0.1\r\n",
                          "X-Slow: " + std::string(400, 'a'));
  std::thread slow_body(trickle,
                        "POST /v1/devices/drain-02/batches HTTP/1.1\r\nHost: 127.0.0.1\r\n"
                        "Content-Type: application/json\r\nContent-Length: " +
                            std::to_string(body.size()) + "\r\n\r\n",
                        body);
  // An idle keep-alive connection, too: it must not hold the shutdown either.
  auto idle = server_->make_client();
  ASSERT_TRUE(idle->Get("/healthz"));
  std::this_thread::sleep_for(std::chrono::milliseconds(500));

  const auto signalled = std::chrono::steady_clock::now();
  ASSERT_TRUE(server_->send_signal(SIGTERM));
  // Margin over the grace: the 50 ms poll slices, the pool's join, the database's checkpoint and
  // close, and a loaded 2-core machine. Without a bounded drain the senders hold it for 40 s.
  auto status = server_->wait_exit(std::chrono::seconds(kDrainSeconds + 5));
  const double took =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - signalled).count();
  go = false;
  slow_header.join();
  slow_body.join();
  ASSERT_TRUE(status.has_value()) << "still running " << kDrainSeconds + 5 << " s after SIGTERM\n"
                                  << server_->stderr_text();
  EXPECT_TRUE(status->exited && status->code == 0) << status->describe();
  EXPECT_GE(took, kDrainSeconds - 0.2) << "the slow requests were not given their grace";
  const std::string log = server_->stderr_text();
  EXPECT_NE(log.find(R"("event":"shutdown","signal":"SIGTERM","drain_seconds":1)"),
            std::string::npos)
      << log;
  EXPECT_NE(log.find(R"({"event":"stopped"})"), std::string::npos) << log;

  std::string error;
  ASSERT_TRUE(server_->restart(&error)) << error;
  client_ = server_->make_client();
  json items = body_of(http().Get("/v1/devices/drain-01/calibrations"))["items"];
  ASSERT_EQ(items.size(), 1u);
  EXPECT_EQ(items[0]["batch_id"], kept["batch_id"]);
}

// SIGHUP drains and exits 0 like SIGTERM (magcald logs to stderr: no log file to reopen).
TEST_F(Lifecycle, SighupDrainsLikeSigterm) {
  json kept = upload("hup-01", good_samples(712), {{"recorded_at", "2026-12-07T00:00:00Z"}});
  ASSERT_TRUE(kept.is_object());
  ASSERT_TRUE(server_->send_signal(SIGHUP));
  auto status = server_->wait_exit(std::chrono::seconds(15));
  ASSERT_TRUE(status.has_value()) << "still running 15 s after SIGHUP";
  EXPECT_TRUE(status->exited && status->code == 0) << status->describe();
  const std::string log = server_->stderr_text();
  EXPECT_NE(log.find(R"("event":"shutdown","signal":"SIGHUP")"), std::string::npos) << log;
  EXPECT_NE(log.find(R"({"event":"stopped"})"), std::string::npos) << log;
}

// SIGUSR1, SIGUSR2 and SIGPIPE do not end magcald: it logs the first two and keeps serving.
TEST_F(Lifecycle, Sigusr1Sigusr2AndSigpipeAreIgnored) {
  for (int sig : {SIGUSR1, SIGUSR2, SIGPIPE}) ASSERT_TRUE(server_->send_signal(sig));
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  EXPECT_TRUE(server_->running());
  auto r = http().Get("/healthz");
  EXPECT_TRUE(r && r->status == 200) << describe(r);
  const std::string log = server_->stderr_text();
  EXPECT_NE(log.find(R"("event":"signal_ignored","signal":"SIGUSR1")"), std::string::npos) << log;
  EXPECT_NE(log.find(R"("event":"signal_ignored","signal":"SIGUSR2")"), std::string::npos) << log;
  auto status = server_->stop();
  ASSERT_TRUE(status.has_value());
  EXPECT_TRUE(status->exited && status->code == 0) << status->describe();
}

}  // namespace
}  // namespace magcal::itest
