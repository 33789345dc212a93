// Bounded mixed load and slow clients against the real magcald.
//
// MixedLoad — closed-loop load on loopback for MAGCAL_LOAD_SECONDS (default kDefaultSeconds):
// kUploaders connections upload simulated 300-sample JSON batches to kDevices devices while
// kFetchers connections fetch current calibrations (half of them with If-None-Match → 304),
// history pages, the device list and /metrics. Checks:
//   * no 5xx and no request without a response (a client mistake is never a 5xx; under load
//     nothing may fail);
//   * resident memory flat after warm-up: RSS is sampled every kRssPeriod; the first third of the
//     run is warm-up (SQLite page caches, malloc arenas of the worker threads, the calibration
//     cache fill up); the largest RSS seen in the last third may exceed the RSS at the end of
//     warm-up by at most max(kRssSlackKiB, kRssSlackFraction). A leak of one upload body
//     (~10 KB) per request — ~thousands of requests per run — would be far above that;
//   * p50/p99/max latency per request kind are printed (not asserted: speed targets belong to
//     bench/, team rule), together with throughput and the RSS series.
// Registered twice: load_short (30 s, default ctest run) and load_soak (label soak, 180 s,
// only when MAGCAL_SOAK is set — see CMakeLists.txt).
//
// SlowClientsDoNotStarveNormalRequests — kSlowClients connections each send a request line and
// then one header byte every kTrickleInterval (below the server's 5 s per-recv read timeout, so
// cpp-httplib keeps waiting and each one holds a pool thread). While they trickle, normal
// requests (GET /healthz and an upload) must each be answered within kNormalDeadline. The number
// of slow clients stays below the server's default pool (64 threads): cpp-httplib 0.11 has no
// connection cap of its own, and beyond the pool size a plain magcald cannot keep answering —
// that case is SlowClientsBeyondThePool, which reports what happens (nginx in front is the
// production answer, tests/nginx).
#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <mutex>
#include <numeric>
#include <string>
#include <thread>
#include <vector>

#include "integration_support.hpp"
#include "magcal/latency.hpp"

namespace magcal::itest {
namespace {

using Clock = std::chrono::steady_clock;

constexpr int kDefaultSeconds = 30;
constexpr int kUploaders = 3;
constexpr int kFetchers = 5;
constexpr int kDevices = 8;
constexpr std::chrono::milliseconds kRssPeriod{500};
constexpr long kRssSlackKiB = 12 * 1024;  // allocator noise: arenas trimming/growing by a few MB
constexpr double kRssSlackFraction = 0.10;

int load_seconds() {
  const char* v = std::getenv("MAGCAL_LOAD_SECONDS");
  const int n = v ? std::atoi(v) : kDefaultSeconds;
  return n > 0 ? n : kDefaultSeconds;
}

struct Stats {
  std::vector<double> ms;  // latencies of answered requests
  long count_5xx = 0;
  long no_response = 0;
  long other_unexpected = 0;
  std::string first_error;
};

class LoadTest : public ServerTest {
 protected:
  test::ServerOptions options() override {
    test::ServerOptions o;
    o.capture_stderr = false;  // the access log goes to /dev/null: still written, not kept
    return o;
  }

  // Times one request; records its status class.
  template <class F>
  void timed(Stats* s, F&& request, std::initializer_list<int> expected) {
    const auto t0 = Clock::now();
    httplib::Result r = request();
    const double ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
    if (!r) {
      ++s->no_response;
      if (s->first_error.empty()) s->first_error = describe(r);
      return;
    }
    s->ms.push_back(ms);
    if (r->status >= 500) {
      ++s->count_5xx;
      if (s->first_error.empty()) s->first_error = describe(r);
    } else if (std::find(expected.begin(), expected.end(), r->status) == expected.end()) {
      ++s->other_unexpected;
      if (s->first_error.empty()) s->first_error = describe(r);
    }
  }
};

void report(const char* kind, const Stats& s, double seconds) {
  const test::LatencySummary l = test::summarize(s.ms);
  std::printf(
      "[ load     ] %-10s %7zu req %8.1f req/s  p50 %7.2f ms  p99 %7.2f ms  max %7.2f ms  "
      "5xx %ld  no-response %ld\n",
      kind, l.count, l.count / seconds, l.p50_ms, l.p99_ms, l.max_ms, s.count_5xx, s.no_response);
}

TEST_F(LoadTest, MixedLoad) {
  const int seconds = load_seconds();
  // Seed every device so fetches find a calibration from the start.
  std::vector<std::vector<Vec3>> recordings;
  for (int i = 0; i < 16; ++i) recordings.push_back(good_samples(1000 + i));
  for (int d = 0; d < kDevices; ++d) upload("load-" + std::to_string(d), recordings[d]);
  ASSERT_FALSE(HasFailure());

  std::atomic<bool> stop{false};
  std::vector<Stats> upload_stats(kUploaders), fetch_stats(kFetchers);
  std::vector<std::thread> threads;
  for (int t = 0; t < kUploaders; ++t) {
    threads.emplace_back([&, t] {
      auto c = server_->make_client();
      std::vector<std::string> bodies;
      for (const auto& rec : recordings) bodies.push_back(body_json(rec));
      for (long i = 0; !stop.load(); ++i) {
        const std::string path = batches_path("load-" + std::to_string((t + i) % kDevices));
        timed(&upload_stats[t], [&] { return c->Post(path, bodies[i % bodies.size()], kJson); },
              {201});
      }
    });
  }
  for (int t = 0; t < kFetchers; ++t) {
    threads.emplace_back([&, t] {
      auto c = server_->make_client();
      std::vector<std::string> etags(kDevices);
      for (long i = 0; !stop.load(); ++i) {
        const int d = static_cast<int>((t * 7 + i) % kDevices);
        const std::string dev = "/v1/devices/load-" + std::to_string(d);
        switch (i % 10) {
          case 0:
            timed(&fetch_stats[t], [&] { return c->Get(dev + "/calibrations?limit=20"); }, {200});
            break;
          case 1: timed(&fetch_stats[t], [&] { return c->Get("/v1/devices"); }, {200}); break;
          case 2: timed(&fetch_stats[t], [&] { return c->Get("/metrics"); }, {200}); break;
          default: {
            httplib::Headers h;
            if (i % 2 == 0 && !etags[d].empty()) h.emplace("If-None-Match", etags[d]);
            timed(&fetch_stats[t],
                  [&] {
                    auto r = c->Get(dev + "/calibration", h);
                    if (r && r->status == 200) etags[d] = r->get_header_value("ETag");
                    return r;
                  },
                  {200, 304});
          }
        }
      }
    });
  }

  std::vector<long> rss;
  const auto start = Clock::now();
  while (Clock::now() - start < std::chrono::seconds(seconds)) {
    std::this_thread::sleep_for(kRssPeriod);
    if (auto kib = server_->rss_kib()) rss.push_back(*kib);
  }
  stop = true;
  for (auto& th : threads) th.join();
  const double elapsed = std::chrono::duration<double>(Clock::now() - start).count();

  Stats uploads, fetches;
  for (auto* group : {&upload_stats, &fetch_stats}) {
    Stats& into = group == &upload_stats ? uploads : fetches;
    for (Stats& s : *group) {
      into.ms.insert(into.ms.end(), s.ms.begin(), s.ms.end());
      into.count_5xx += s.count_5xx;
      into.no_response += s.no_response;
      into.other_unexpected += s.other_unexpected;
      if (into.first_error.empty()) into.first_error = s.first_error;
    }
  }
  report("uploads", uploads, elapsed);
  report("fetches", fetches, elapsed);
  Stats all = uploads;
  all.ms.insert(all.ms.end(), fetches.ms.begin(), fetches.ms.end());
  report("all", all, elapsed);

  EXPECT_EQ(uploads.count_5xx + fetches.count_5xx, 0) << uploads.first_error << fetches.first_error;
  EXPECT_EQ(uploads.no_response + fetches.no_response, 0)
      << uploads.first_error << fetches.first_error;
  EXPECT_EQ(uploads.other_unexpected + fetches.other_unexpected, 0)
      << uploads.first_error << fetches.first_error;
  EXPECT_GT(uploads.ms.size(), 0u);

  ASSERT_GE(rss.size(), 6u) << "too few RSS samples";
  const std::size_t warm = rss.size() / 3;
  const long after_warmup = rss[warm - 1];
  const long late_max = *std::max_element(rss.begin() + 2 * rss.size() / 3, rss.end());
  const long allowed = std::max(kRssSlackKiB, static_cast<long>(kRssSlackFraction * after_warmup));
  std::printf(
      "[ load     ] RSS KiB: start %ld, end of warm-up %ld, late max %ld, end %ld, peak %ld "
      "(allowed growth %ld)\n",
      rss.front(), after_warmup, late_max, rss.back(), *std::max_element(rss.begin(), rss.end()),
      allowed);
  EXPECT_LE(late_max - after_warmup, allowed) << "resident memory grows after warm-up";
}

// ---- slow clients ------------------------------------------------------------------------

constexpr int kSlowClients = 32;                             // half the default pool of 64
constexpr std::chrono::milliseconds kTrickleInterval{1000};  // < 5 s read timeout: never times out
constexpr std::chrono::milliseconds kNormalDeadline{1000};   // "answers quickly": a human waits
constexpr int kNormalRequests = 5;

// Opens `n` connections that send a request line and then trickle header bytes until `stop`.
class Tricklers {
 public:
  Tricklers(int port, int n) {
    for (int i = 0; i < n; ++i) {
      auto c = std::make_unique<test::RawConnection>();
      std::string error;
      if (c->connect("127.0.0.1", port, &error) &&
          c->send("GET /healthz HTTP/1.1\r\nHost: x\r\n")) {
        conns_.push_back(std::move(c));
      }
    }
    thread_ = std::thread([this] {
      while (!stop_.load()) {
        for (auto& c : conns_) c->send("X");  // one header-name byte, never a full line
        std::this_thread::sleep_for(kTrickleInterval);
      }
    });
  }
  ~Tricklers() {
    stop_ = true;
    thread_.join();
  }
  std::size_t connected() const { return conns_.size(); }

 private:
  std::vector<std::unique_ptr<test::RawConnection>> conns_;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

class SlowClientTest : public ServerTest {};

// Measures how long normal requests take while tricklers hold connections. A request without a
// response within `timeout_s`, or answered with a status not in `ok_statuses`, counts as +inf.
std::vector<double> normal_latencies(const TestServer& server, const std::vector<Vec3>& samples,
                                     int timeout_s, bool allow_503) {
  std::vector<double> ms;
  for (int i = 0; i < kNormalRequests; ++i) {
    auto c = server.make_client();  // a fresh connection each time, like a new client
    c->set_read_timeout(timeout_s, 0);
    c->set_write_timeout(timeout_s, 0);
    const auto t0 = Clock::now();
    auto r = i % 2 == 0 ? c->Get("/healthz")
                        : c->Post("/v1/devices/slow-test/batches", body_json(samples), kJson);
    const double elapsed = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
    const bool answered = r && (r->status < 500 || (allow_503 && r->status == 503));
    ms.push_back(answered ? elapsed : std::numeric_limits<double>::infinity());
    if (!answered) break;  // one is enough to show it; the others would wait just as long
  }
  return ms;
}

TEST_F(SlowClientTest, SlowClientsDoNotStarveNormalRequests) {
  const auto samples = good_samples(7);
  Tricklers slow(server_->port(), kSlowClients);
  ASSERT_EQ(slow.connected(), static_cast<std::size_t>(kSlowClients));
  std::this_thread::sleep_for(std::chrono::milliseconds(300));  // let them occupy their threads
  const auto ms = normal_latencies(*server_, samples, 10, /*allow_503=*/false);
  for (std::size_t i = 0; i < ms.size(); ++i) {
    EXPECT_LT(ms[i], kNormalDeadline.count())
        << "normal request " << i << " behind " << kSlowClients << " slow clients took " << ms[i]
        << " ms";
  }
  std::printf("[ slow     ] %d slow clients: normal requests max %.1f ms\n", kSlowClients,
              *std::max_element(ms.begin(), ms.end()));
}

// More slow clients than pool threads (--threads 8, 16 tricklers). cpp-httplib queues the extra
// connections without bound and a trickler that sends a byte every second never meets the 5 s
// per-recv read timeout, so with a fixed pool a normal request waits forever. magcald's worker
// pool grows (up to 4× --threads, api/src/http_server.cpp ElasticPool) while every worker is busy,
// so the normal request must be answered promptly — served, or refused with a 503 problem —
// within kNormalDeadline.
class SlowClientsBeyondPool : public ServerTest {
 protected:
  test::ServerOptions options() override {
    test::ServerOptions o;
    o.args = {"--threads", "8"};
    return o;
  }
};

TEST_F(SlowClientsBeyondPool, NormalRequestStillAnswered) {
  const auto samples = good_samples(8);
  Tricklers slow(server_->port(), 16);
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  const auto ms = normal_latencies(*server_, samples, 3, /*allow_503=*/true);
  const double worst = *std::max_element(ms.begin(), ms.end());
  std::printf("[ slow     ] 16 slow clients on 8 threads: normal requests max %.1f ms\n", worst);
  EXPECT_LT(worst, kNormalDeadline.count())
      << "with more slow clients than worker threads a normal request got no answer within 3 s "
         "(no connection cap / header deadline in magcald)";
}

}  // namespace
}  // namespace magcal::itest
