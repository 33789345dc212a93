// header_limits_test.cpp — request headers are bounded in field count, field length and total
// size (431 problem, connection closed), and a flood of huge headers leaves magcald's memory
// bounded. Against the real magcald (see integration_support.hpp), over raw sockets because
// cpp-httplib's client would not send such requests.
#include <atomic>
#include <thread>

#include "integration_support.hpp"

namespace magcal::itest {
namespace {

class HeaderLimits : public ServerTest {
 protected:
  // GET /healthz with `fields` header fields in all (Host included), each extra one `value_bytes`
  // long.
  static std::string request_with_fields(std::size_t fields, std::size_t value_bytes = 8) {
    std::string request = "GET /healthz HTTP/1.1\r\nHost: 127.0.0.1\r\n";
    const std::string value(value_bytes, 'v');
    for (std::size_t i = 1; i < fields; ++i)
      request += "X-F" + std::to_string(i) + ": " + value + "\r\n";
    return request + "\r\n";
  }

  test::RawResponse exchange(const std::string& request) {
    std::string error;
    auto response = test::raw_exchange(server_->host(), server_->port(), request,
                                       std::chrono::seconds(10), &error);
    EXPECT_TRUE(response.has_value()) << error;
    return response.value_or(test::RawResponse{});
  }

  static void expect_431(const test::RawResponse& r, std::string_view says) {
    EXPECT_EQ(r.status, 431) << r.body;
    EXPECT_EQ(r.header("content-type"), "application/problem+json");
    EXPECT_EQ(r.header("connection"), "close");
    json body = json::parse(r.body, nullptr, false);
    ASSERT_TRUE(body.is_object()) << r.body;
    EXPECT_EQ(body.value("status", 0), 431);
    EXPECT_NE(body.value("type", "").find("header-too-large"), std::string::npos) << r.body;
    EXPECT_NE(body.value("detail", "").find(says), std::string::npos) << r.body;
  }
};

// The limits are 100 fields, 8192 bytes per field line, 32 KiB in all (bounded_server.hpp).
TEST_F(HeaderLimits, AHundredFieldsPassAHundredAndOneAre431) {
  EXPECT_EQ(exchange(request_with_fields(100)).status, 200);
  expect_431(exchange(request_with_fields(101)), "more than 100 header fields");
}

TEST_F(HeaderLimits, AFieldLongerThan8KiBIs431) {
  // "X-F1: " + value + CRLF: a value of 8000 bytes makes an 8008-byte line.
  EXPECT_EQ(exchange(request_with_fields(2, 8000)).status, 200);
  expect_431(exchange(request_with_fields(2, 9000)), "longer than 8192 bytes");
}

// The field limit at the byte: a line of 8193 bytes with its CRLF ("X-F1: " and 8185 bytes of
// value) is one over, and refused by magcald itself (431, naming the limit) before httplib, whose
// own line limit would answer a plain 400, reads it.
TEST_F(HeaderLimits, AFieldLineOneByteOverTheLimitIs431) {
  expect_431(exchange(request_with_fields(2, 8185)), "longer than 8192 bytes");
}

TEST_F(HeaderLimits, AHeaderLargerThan32KiBIs431) {
  // Five fields of ~7 KiB: each within the field limit, together over 32 KiB.
  expect_431(exchange(request_with_fields(6, 7000)), "larger than 32768 bytes");
}

TEST_F(HeaderLimits, ARequestLineLargerThanTheWholeBudgetIs414) {
  const std::string request =
      "GET /healthz?x=" + std::string(40000, 'q') + " HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n";
  const test::RawResponse r = exchange(request);
  EXPECT_EQ(r.status, 414) << r.body;
  EXPECT_EQ(r.header("content-type"), "application/problem+json");
}

// After a refusal the connection is closed (the rest of what the client sent is not read as a
// request) and the server keeps serving others.
TEST_F(HeaderLimits, TheRefusedConnectionClosesAndOthersAreServed) {
  test::RawConnection c;
  std::string error;
  ASSERT_TRUE(c.connect(server_->host(), server_->port(), &error)) << error;
  ASSERT_TRUE(c.send(request_with_fields(150) + "GET /healthz HTTP/1.1\r\nHost: x\r\n\r\n"));
  auto first = c.read_response(std::chrono::seconds(10));
  ASSERT_TRUE(first.has_value());
  EXPECT_EQ(first->status, 431);
  EXPECT_TRUE(c.wait_closed(std::chrono::seconds(5)));
  auto r = http().Get("/healthz");
  EXPECT_TRUE(r && r->status == 200) << describe(r);
}

// Ten clients at once, each sending 1,000,000 header fields (14 MB) without a token: every one is
// refused with 431 and magcald's peak resident memory grows by far less than the bound.
// Bound: a refused connection holds at most its 32 KiB header (parsed, about twice that) and a
// 4 KiB read buffer — under 1 MiB for ten. 32 MiB leaves room for glibc's per-thread malloc arenas
// touched by the ten pool threads; unbounded, the same flood held 1.1 GB (1,000,000 fields ≈ 110
// bytes of map node and strings each, ten times).
TEST_F(HeaderLimits, TenFloodsOfAMillionFieldsKeepMemoryBounded) {
  constexpr int kClients = 10;
  constexpr std::size_t kFields = 1'000'000;
  constexpr long kPeakGrowthBoundKib = 32 * 1024;
  std::string flood = "GET /healthz HTTP/1.1\r\nHost: 127.0.0.1\r\n";
  flood.reserve(kFields * 14 + 64);
  for (std::size_t i = 0; i < kFields; ++i) flood += "X-A: 1234567\r\n";
  flood += "\r\n";

  ASSERT_EQ(exchange("GET /healthz HTTP/1.1\r\nHost: x\r\n\r\n").status, 200);  // warm
  const std::optional<long> baseline = server_->peak_rss_kib();
  ASSERT_TRUE(baseline.has_value());

  std::atomic<int> refused{0};
  std::vector<std::string> failures(kClients);
  std::vector<std::thread> clients;
  for (int i = 0; i < kClients; ++i) {
    clients.emplace_back([&, i] {
      test::RawConnection c;
      std::string error;
      if (!c.connect(server_->host(), server_->port(), &error)) {
        failures[i] = error;
        return;
      }
      c.send(flood);  // the server may answer and close before all of it is sent
      auto r = c.read_response(std::chrono::seconds(30));
      if (r && r->status == 431)
        ++refused;
      else
        failures[i] = r ? std::to_string(r->status) + " " + r->body : "no answer";
    });
  }
  for (auto& t : clients) t.join();
  for (int i = 0; i < kClients; ++i) EXPECT_EQ(failures[i], "") << "client " << i;
  EXPECT_EQ(refused.load(), kClients);

  const std::optional<long> peak = server_->peak_rss_kib();
  ASSERT_TRUE(peak.has_value());
  EXPECT_LT(*peak - *baseline, kPeakGrowthBoundKib)
      << "peak RSS " << *peak << " KiB, baseline " << *baseline << " KiB";
  auto r = http().Get("/healthz");
  EXPECT_TRUE(r && r->status == 200) << describe(r);
}

}  // namespace
}  // namespace magcal::itest
