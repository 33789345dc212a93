// integration_support.hpp — shared helpers of the API integration tests (gtest side; the
// process harness itself is magcal/test_server.hpp and has no gtest in it).
//
// Data: simulated recordings from magcal_sim (seeded, known ground truth). The default recording —
// 300 samples, uniformly random orientations, σ = 0.4 µT on a 50 µT field — is one the engine must
// accept (full coverage, rmse ≈ σ ≈ 0.8 % of F); the "patch" recording (level_only, tilt ≤ 5°, so
// directions cover a thin band around the horizon) is one it must refuse for coverage/geometry.
#pragma once

#include <gtest/gtest.h>

#include <chrono>
#include <cstring>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "magcal/sim.hpp"
#include "magcal/test_server.hpp"

namespace magcal::itest {

using nlohmann::json;
using test::TestServer;

inline constexpr char kJson[] = "application/json";
inline constexpr char kCsv[] = "text/csv";
inline constexpr char kProblem[] = "application/problem+json";
inline constexpr std::size_t kGoodSamples = 300;

inline std::vector<Vec3> good_samples(std::uint64_t seed, std::size_t n = kGoodSamples) {
  sim::Options o;
  o.samples = n;
  o.seed = seed;
  o.record_truth = false;
  return sim::simulate(sim::Device{}, o).raw;
}

// A level-only recording (tilt ≤ 5°): directions lie in a thin band around the horizon, so the
// vertical axis is not identified — the engine must refuse it (coverage / degenerate geometry).
inline std::vector<Vec3> refused_samples(std::uint64_t seed, std::size_t n = kGoodSamples) {
  sim::Options o;
  o.samples = n;
  o.seed = seed;
  o.trajectory = sim::Trajectory::level_only;
  o.max_tilt_deg = 5.0;
  o.record_truth = false;
  return sim::simulate(sim::Device{}, o).raw;
}

inline json samples_array(const std::vector<Vec3>& samples) {
  json a = json::array();
  for (const auto& s : samples) a.push_back({s[0], s[1], s[2]});
  return a;
}

// JSON body of an upload / fit. nlohmann dumps doubles shortest-round-trip, so what the server
// parses is bit-identical to `samples`.
inline std::string body_json(const std::vector<Vec3>& samples, json extra = json::object()) {
  json body = extra;
  body["samples"] = samples_array(samples);
  return body.dump();
}

// CSV with %.17g: 17 significant digits round-trip any double exactly.
inline std::string body_csv(const std::vector<Vec3>& samples, bool header = true) {
  std::string out = header ? "x,y,z\n" : "";
  char line[128];
  for (const auto& s : samples) {
    std::snprintf(line, sizeof line, "%.17g,%.17g,%.17g\n", s[0], s[1], s[2]);
    out += line;
  }
  return out;
}

// 6-column CSV with the header the grammar requires (magnetometer, then accelerometer: mag[i] and
// accel[i] on line i), %.17g as above.
inline std::string imu_csv(const std::vector<Vec3>& mag, const std::vector<Vec3>& accel) {
  std::string out = "mx,my,mz,ax,ay,az\n";
  char line[256];
  for (std::size_t i = 0; i < mag.size(); ++i) {
    std::snprintf(line, sizeof line, "%.17g,%.17g,%.17g,%.17g,%.17g,%.17g\n", mag[i][0], mag[i][1],
                  mag[i][2], accel[i][0], accel[i][1], accel[i][2]);
    out += line;
  }
  return out;
}

// Every Magcal-Export-Lost header of an export's answer, in order.
inline std::vector<std::string> lost_headers(const httplib::Result& r) {
  std::vector<std::string> out;
  const std::size_t n = r->get_header_value_count("Magcal-Export-Lost");
  for (std::size_t i = 0; i < n; ++i) out.push_back(r->get_header_value("Magcal-Export-Lost", i));
  return out;
}

// Percent-encodes everything but RFC 3986 unreserved characters (for query values).
inline std::string url_encode(const std::string& value) {
  static const char kHex[] = "0123456789ABCDEF";
  std::string out;
  for (unsigned char c : value) {
    if (std::isalnum(c) || c == '-' || c == '.' || c == '_' || c == '~') {
      out += static_cast<char>(c);
    } else {
      out += '%';
      out += kHex[c >> 4];
      out += kHex[c & 15];
    }
  }
  return out;
}

inline bool same_bits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }

inline std::string describe(const httplib::Result& r) {
  if (!r) return "no response (httplib error " + httplib::to_string(r.error()) + ")";
  return "HTTP " + std::to_string(r->status) + " " + r->get_header_value("Content-Type") + " " +
         r->body.substr(0, 600);
}

// Parses a JSON response body; a non-JSON body becomes a discarded value (is_discarded()).
inline json body_of(const httplib::Result& r) {
  if (!r) return json::value_t::discarded;
  return json::parse(r->body, nullptr, /*allow_exceptions=*/false);
}

// Media type without parameters, lower case ("application/json; charset=utf-8" →
// "application/json").
inline std::string media_type(const std::string& content_type) {
  std::string t = content_type.substr(0, content_type.find(';'));
  while (!t.empty() && t.back() == ' ') t.pop_back();
  for (auto& c : t) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return t;
}

// RFC 9457 checks: status, media type, members type/title/status/detail, our stable slug.
inline ::testing::AssertionResult is_problem(int status, const std::string& content_type,
                                             const std::string& body, int want_status,
                                             const std::string& want_slug) {
  auto fail = [&](const std::string& why) {
    return ::testing::AssertionFailure()
           << why << " (want " << want_status << " " << want_slug << "; got " << status << " "
           << content_type << " " << body.substr(0, 600) << ")";
  };
  if (status != want_status) return fail("wrong status");
  if (media_type(content_type) != kProblem)
    return fail("Content-Type is not application/problem+json");
  json p = json::parse(body, nullptr, false);
  if (p.is_discarded() || !p.is_object()) return fail("body is not a JSON object");
  for (const char* key : {"type", "title", "detail"}) {
    if (!p.contains(key) || !p[key].is_string() || p[key].get<std::string>().empty())
      return fail(std::string("member '") + key + "' missing or not a non-empty string");
  }
  if (!p.contains("status") || !p["status"].is_number_integer() || p["status"].get<int>() != status)
    return fail("member 'status' missing or different from the HTTP status");
  const std::string type = p["type"];
  const std::string suffix = "/problems/" + want_slug;
  if (type.size() < suffix.size() ||
      type.compare(type.size() - suffix.size(), suffix.size(), suffix) != 0)
    return fail("type is not …/problems/" + want_slug);
  return ::testing::AssertionSuccess();
}

inline ::testing::AssertionResult is_problem(const httplib::Result& r, int want_status,
                                             const std::string& want_slug) {
  if (!r) return ::testing::AssertionFailure() << describe(r);
  return is_problem(r->status, r->get_header_value("Content-Type"), r->body, want_status,
                    want_slug);
}

inline ::testing::AssertionResult is_problem(const test::RawResponse& r, int want_status,
                                             const std::string& want_slug) {
  return is_problem(r.status, r.header("content-type"), r.body, want_status, want_slug);
}

// A started server per test, on its own temp dir. SetUp fails the test with magcald's stderr if
// it does not come up.
class ServerTest : public ::testing::Test {
 protected:
  virtual test::ServerOptions options() { return {}; }
  void SetUp() override {
    server_ = std::make_unique<TestServer>(options());
    std::string error;
    ASSERT_TRUE(server_->start(&error)) << error;
    client_ = server_->make_client();
  }
  void TearDown() override {
    client_.reset();
    server_.reset();
  }

  httplib::Client& http() { return *client_; }

  std::string batches_path(const std::string& device) {
    return "/v1/devices/" + device + "/batches";
  }

  // Uploads JSON samples; returns the parsed 201 body (test fails otherwise).
  json upload(const std::string& device, const std::vector<Vec3>& samples,
              json extra = json::object()) {
    auto r = http().Post(batches_path(device), body_json(samples, std::move(extra)), kJson);
    EXPECT_TRUE(r && r->status == 201) << "upload to " << device << ": " << describe(r);
    return r && r->status == 201 ? body_of(r) : json();
  }

  // History items, following every cursor (page size `limit`).
  std::vector<json> history(const std::string& device, int limit = 50) {
    std::vector<json> items;
    std::string path = "/v1/devices/" + device + "/calibrations?limit=" + std::to_string(limit);
    for (int page = 0; page < 1000; ++page) {
      auto r = http().Get(path);
      if (!r || r->status != 200) {
        ADD_FAILURE() << "history of " << device << ": " << describe(r);
        return items;
      }
      json b = body_of(r);
      for (auto& it : b["items"]) items.push_back(it);
      if (!b.contains("next_cursor") || b["next_cursor"].is_null()) return items;
      path = "/v1/devices/" + device + "/calibrations?limit=" + std::to_string(limit) +
             "&cursor=" + url_encode(b["next_cursor"].get<std::string>());
    }
    ADD_FAILURE() << "history pagination of " << device << " does not end";
    return items;
  }

  // Number of history entries, or -1 when the device has none and the server says 404.
  long history_size(const std::string& device) {
    auto r = http().Get("/v1/devices/" + device + "/calibrations?limit=1000");
    if (r && r->status == 404) return -1;
    if (!r || r->status != 200) {
      ADD_FAILURE() << "history of " << device << ": " << describe(r);
      return -2;
    }
    return static_cast<long>(body_of(r)["items"].size());
  }

  std::string devices_listing() {
    auto r = http().Get("/v1/devices");
    EXPECT_TRUE(r && r->status == 200) << describe(r);
    return r ? r->body : std::string();
  }

  std::unique_ptr<TestServer> server_;
  std::unique_ptr<httplib::Client> client_;
};

}  // namespace magcal::itest
