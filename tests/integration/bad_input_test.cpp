// bad_input_test.cpp — every class of bad input against the real magcald: the right
// 4xx RFC 9457 problem (status, application/problem+json, type/title/status/detail, our stable
// slug), never a 5xx, and nothing written (the device's history and the device listing are
// byte-for-byte what they were before).
//
// Requests are written as raw bytes (magcal::test::RawConnection) so that each case sends exactly
// what it says — cpp-httplib's client would add or fix framing headers.
//
// Where docs/api-contract.md does not pin the problem for a case (e.g. a CSV line with two
// fields: "malformed-body" or "invalid-samples"), the case lists the acceptable answers; every
// other case has exactly one.
#include <sys/socket.h>

#include <functional>

#include "integration_support.hpp"

namespace magcal::itest {
namespace {

using Expect = std::pair<int, std::string>;  // status, problem slug

struct BadCase {
  std::string name;
  std::string method;
  std::string path;
  std::string content_type;                // empty: no Content-Type header
  std::function<std::string()> body;       // evaluated when the test runs
  std::vector<std::string> extra_headers;  // raw "Name: value" lines
  enum class Framing { length, chunked, none } framing = Framing::length;
  std::vector<Expect> expect;
  bool expect_allow = false;  // 405: RFC 9110 requires an Allow header
};

constexpr char kDevice[] = "bad-01";
const std::string kBatches = std::string("/v1/devices/") + kDevice + "/batches";

std::string good_json() { return body_json(good_samples(900)); }
std::string good_csv() { return body_csv(good_samples(900)); }
std::string literal(const char* s) { return s; }

// A good JSON body with one member replaced.
std::string json_with(const char* key, json value) {
  json body = json::object();
  body[key] = std::move(value);
  return body_json(good_samples(900), body);
}

// A good CSV with line `at` (0-based, after the header) replaced.
std::string csv_with_line(std::size_t at, const std::string& line) {
  std::string csv = "x,y,z\n";
  auto samples = good_samples(900);
  for (std::size_t i = 0; i < samples.size(); ++i) {
    if (i == at) {
      csv += line + "\n";
      continue;
    }
    char buf[128];
    std::snprintf(buf, sizeof buf, "%.17g,%.17g,%.17g\n", samples[i][0], samples[i][1],
                  samples[i][2]);
    csv += buf;
  }
  return csv;
}

// A good 6-column CSV (magnetometer, then an accelerometer reading 1 g along +z) with line `at`
// (0-based, after the header; SIZE_MAX: none) replaced; `header` false leaves the header out.
std::string imu_csv_with_line(std::size_t at, const std::string& line, bool header = true) {
  std::string csv = header ? "mx,my,mz,ax,ay,az\n" : "";
  auto samples = good_samples(900);
  for (std::size_t i = 0; i < samples.size(); ++i) {
    if (i == at) {
      csv += line + "\n";
      continue;
    }
    char buf[160];
    std::snprintf(buf, sizeof buf, "%.17g,%.17g,%.17g,0,0,9.80665\n", samples[i][0], samples[i][1],
                  samples[i][2]);
    csv += buf;
  }
  return csv;
}

// A good JSON body with an "accel" of `rows` rows (1 g along +z).
std::string json_with_accel(std::size_t rows, json extra = json::object()) {
  json accel = json::array();
  for (std::size_t i = 0; i < rows; ++i) accel.push_back({0.0, 0.0, 9.80665});
  extra["accel"] = std::move(accel);
  return body_json(good_samples(900), std::move(extra));
}

std::vector<BadCase> cases() {
  using F = BadCase::Framing;
  const Expect malformed{400, "malformed-body"};
  const Expect invalid_samples{422, "invalid-samples"};
  const Expect invalid_parameter{400, "invalid-parameter"};
  std::vector<BadCase> c;
  auto post = [&](std::string name, std::string path, std::string ct,
                  std::function<std::string()> body, std::vector<Expect> expect) {
    BadCase b;
    b.name = std::move(name);
    b.method = "POST";
    b.path = std::move(path);
    b.content_type = std::move(ct);
    b.body = std::move(body);
    b.expect = std::move(expect);
    c.push_back(std::move(b));
  };
  // Malformed JSON.
  post("json_truncated", kBatches, kJson, [] { return literal("{\"samples\": [[1,2,3],"); },
       {malformed});
  post("json_garbage", kBatches, kJson, [] { return literal("samples=1,2,3"); }, {malformed});
  post("json_nan_literal", kBatches, kJson, [] { return literal("{\"samples\": [[NaN,1,2]]}"); },
       {malformed});
  post("json_empty_body", kBatches, kJson, [] { return literal(""); }, {malformed});
  post("json_top_level_array", kBatches, kJson, [] { return literal("[[1,2,3]]"); }, {malformed});
  post("fit_json_truncated", "/v1/fit", kJson, [] { return literal("{\"samples\": [[1,2"); },
       {malformed});
  // Wrong types.
  post("json_sample_is_string", kBatches, kJson,
       [] {
         json b = json::parse(good_json());
         b["samples"][17][1] = "2.5";
         return b.dump();
       },
       {invalid_samples});
  post("json_sample_is_null", kBatches, kJson,
       [] {
         json b = json::parse(good_json());
         b["samples"][17] = nullptr;
         return b.dump();
       },
       {invalid_samples});
  post("json_sample_two_coords", kBatches, kJson,
       [] {
         json samples = json::array();
         for (const auto& v : good_samples(900)) samples.push_back({v[0], v[1]});
         return json{{"samples", samples}}.dump();
       },
       {invalid_samples});
  post("json_samples_not_array", kBatches, kJson,
       [] { return literal("{\"samples\": \"1,2,3\"}"); }, {malformed, invalid_samples});
  post("json_samples_missing", kBatches, kJson, [] { return literal("{\"unit\": \"uT\"}"); },
       {malformed, invalid_samples});
  post("json_unit_not_string", kBatches, kJson,
       [] {
         json b = json::parse(good_json());
         b["unit"] = 5;
         return b.dump();
       },
       {{400, "unknown-unit"}, malformed, invalid_parameter});
  post("json_temperature_string", kBatches, kJson,
       [] {
         json b = json::parse(good_json());
         b["temperature_c"] = "warm";
         return b.dump();
       },
       {invalid_parameter, malformed});
  post("json_recorded_at_not_rfc3339", kBatches, kJson,
       [] {
         json b = json::parse(good_json());
         b["recorded_at"] = "yesterday";
         return b.dump();
       },
       {invalid_parameter});
  post("json_meta_not_object", kBatches, kJson,
       [] {
         json b = json::parse(good_json());
         b["meta"] = 5;
         return b.dump();
       },
       {invalid_parameter, malformed});
  post("json_reference_field_negative", kBatches, kJson,
       [] {
         json b = json::parse(good_json());
         b["reference_field"] = -50.0;
         return b.dump();
       },
       {invalid_parameter});
  // Non-finite values. JSON has no NaN literal; an overflowing number is the way to send ±Inf.
  post("json_overflow_to_inf", kBatches, kJson,
       [] {
         std::string b = good_json();
         auto pos = b.find("[[") + 2;
         return b.insert(pos, "1e999,0,0],[");
       },
       {invalid_samples, malformed});
  post("csv_nan", kBatches, kCsv, [] { return csv_with_line(17, "nan,1,2"); }, {invalid_samples});
  post("csv_inf", kBatches, kCsv, [] { return csv_with_line(17, "1,inf,2"); }, {invalid_samples});
  post("csv_minus_infinity", kBatches, kCsv, [] { return csv_with_line(17, "1,2,-Infinity"); },
       {invalid_samples});
  post("fit_csv_nan", "/v1/fit", kCsv, [] { return csv_with_line(3, "NaN,NaN,NaN"); },
       {invalid_samples});
  // Malformed CSV.
  post("csv_two_fields", kBatches, kCsv, [] { return csv_with_line(17, "1,2"); },
       {malformed, invalid_samples});
  post("csv_four_fields", kBatches, kCsv, [] { return csv_with_line(17, "1,2,3,4"); },
       {malformed, invalid_samples});
  post("csv_word_in_data", kBatches, kCsv, [] { return csv_with_line(17, "1,banana,3"); },
       {malformed, invalid_samples});
  // After a first data line, so that it cannot pass as a header line.
  post("csv_binary", kBatches, kCsv,
       [] { return csv_with_line(17, std::string("\x01\x02\xff\xfe,\x00,\x07", 8)); },
       {malformed, invalid_samples});
  // Accelerometer columns: 6 columns need the header that says which three are which; accel rows
  // are parallel to the samples and finite; the sign convention is one of two names.
  const std::size_t rows = good_samples(900).size();
  post("csv_six_columns_without_header", kBatches, kCsv,
       [] { return imu_csv_with_line(0, "1,2,3,0,0,9.8", /*header=*/false); }, {malformed});
  post("csv_six_columns_other_header", kBatches, kCsv,
       [] {
         std::string csv = imu_csv_with_line(0, "1,2,3,0,0,9.8");
         return csv.replace(0, csv.find('\n'), "ax,ay,az,mx,my,mz");
       },
       {malformed});
  post("fit_csv_six_columns_without_header", "/v1/fit", kCsv,
       [] { return imu_csv_with_line(0, "1,2,3,0,0,9.8", /*header=*/false); }, {malformed});
  post("csv_accel_nan", kBatches, kCsv, [] { return imu_csv_with_line(17, "1,2,3,nan,0,9.8"); },
       {invalid_samples});
  post("csv_accel_missing_column", kBatches, kCsv,
       [] { return imu_csv_with_line(17, "1,2,3,0,9.8"); }, {malformed});
  post("json_accel_one_row_short", kBatches, kJson, [rows] { return json_with_accel(rows - 1); },
       {invalid_samples});
  post("json_accel_empty", kBatches, kJson, [] { return json_with_accel(0); }, {invalid_samples});
  post("fit_json_accel_one_row_long", "/v1/fit", kJson,
       [rows] { return json_with_accel(rows + 1); }, {invalid_samples});
  post("json_accel_overflow_to_inf", kBatches, kJson,
       [rows] {
         std::string b = json_with_accel(rows);
         const auto pos = b.find("\"accel\":[[") + 10;
         return b.replace(pos, 3, "1e999");  // the first row's ax: 0.0 → 1e999
       },
       {invalid_samples, malformed});
  post("json_accel_row_two_coords", kBatches, kJson,
       [rows] {
         json b = json::parse(json_with_accel(rows));
         b["accel"][17] = {0.0, 9.8};
         return b.dump();
       },
       {invalid_samples});
  post("json_accel_not_array", kBatches, kJson, [] { return json_with("accel", 5); }, {malformed});
  post("csv_unknown_accel_convention", kBatches + "?accel_convention=down", kCsv,
       [] { return imu_csv_with_line(SIZE_MAX, ""); }, {invalid_parameter});
  post("json_unknown_accel_convention", kBatches, kJson,
       [rows] {
         return json_with_accel(rows, {{"accel_convention", "down"}});
       },
       {invalid_parameter});
  post("json_accel_convention_not_string", kBatches, kJson,
       [rows] {
         return json_with_accel(rows, {{"accel_convention", 1}});
       },
       {invalid_parameter});
  post("json_with_accel_convention_query", kBatches + "?accel_convention=gravity", kJson,
       [rows] { return json_with_accel(rows); }, {invalid_parameter});
  // Too few samples.
  post("json_three_samples", kBatches, kJson, [] { return body_json(good_samples(901, 3)); },
       {{422, "too-few-samples"}});
  post("json_no_samples", kBatches, kJson, [] { return literal("{\"samples\": []}"); },
       {{422, "too-few-samples"}});
  post("csv_header_only", kBatches, kCsv, [] { return literal("x,y,z\n"); },
       {{422, "too-few-samples"}});
  // Unknown unit / model.
  post("json_unknown_unit", kBatches, kJson, [] { return json_with("unit", "furlongs"); },
       {{400, "unknown-unit"}});
  post("csv_unknown_unit", kBatches + "?unit=furlongs", kCsv, good_csv, {{400, "unknown-unit"}});
  post("json_unknown_model", kBatches, kJson, [] { return json_with("model", "spline"); },
       {{400, "unknown-model"}});
  post("csv_unknown_model", kBatches + "?model=spline", kCsv, good_csv, {{400, "unknown-model"}});
  post("fit_unknown_model", "/v1/fit", kJson, [] { return json_with("model", "spline"); },
       {{400, "unknown-model"}});
  post("csv_bad_temperature", kBatches + "?temperature_c=warm", kCsv, good_csv,
       {invalid_parameter});
  post("csv_bad_recorded_at", kBatches + "?recorded_at=2026-13-45T99:00:00Z", kCsv, good_csv,
       {invalid_parameter});
  // Query parameters the route does not declare, or cannot use, are refused, never ignored.
  const Expect unknown_parameter{400, "unknown-parameter"};
  post("csv_misspelt_parameter", kBatches + "?units=counts", kCsv, good_csv, {unknown_parameter});
  post("fit_misspelt_parameter", "/v1/fit?modle=full", kCsv, good_csv, {unknown_parameter});
  post("json_with_csv_parameter", kBatches + "?unit=counts", kJson, good_json, {invalid_parameter});
  post("csv_parameter_twice", kBatches + "?unit=uT&unit=counts", kCsv, good_csv,
       {invalid_parameter});
  // Wrong Content-Type.
  const Expect unsupported{415, "unsupported-media-type"};
  post("content_type_text_plain", kBatches, "text/plain", good_json, {unsupported});
  post("content_type_xml", kBatches, "application/xml", good_json, {unsupported});
  post("content_type_missing", kBatches, "", good_json, {unsupported});
  post("fit_content_type_form", "/v1/fit", "application/x-www-form-urlencoded", good_json,
       {unsupported});
  // Framing the 0.11 payload limit does not see: refused before the body is read.
  {
    BadCase b;
    b.name = "transfer_encoding_chunked";
    b.method = "POST";
    b.path = kBatches;
    b.content_type = kJson;
    b.body = good_json;
    b.framing = F::chunked;
    b.expect = {{411, "length-required"}, {415, "unsupported-encoding"}};
    c.push_back(b);
    b.name = "fit_transfer_encoding_chunked";
    b.path = "/v1/fit";
    c.push_back(b);
  }
  {
    BadCase b;
    b.name = "content_encoding_gzip";
    b.method = "POST";
    b.path = kBatches;
    b.content_type = kJson;
    // The bytes do not matter: the header alone must be refused (a gzip bomb passes the limit).
    b.body = [] {
      return std::string("\x1f\x8b\x08\x00\x00\x00\x00\x00\x00\x03", 10) + std::string(64, 'A');
    };
    b.extra_headers = {"Content-Encoding: gzip"};
    b.expect = {{415, "unsupported-encoding"}};
    c.push_back(b);
    b.name = "content_encoding_br";
    b.extra_headers = {"Content-Encoding: br"};
    c.push_back(b);
  }
  {
    BadCase b;
    b.name = "no_content_length";
    b.method = "POST";
    b.path = kBatches;
    b.content_type = kJson;
    b.body = good_json;
    b.framing = F::none;
    b.expect = {{411, "length-required"}};
    c.push_back(b);
  }
  // Unknown routes.
  auto get = [&](std::string name, std::string path, std::vector<Expect> expect,
                 std::vector<std::string> headers = {}) {
    BadCase b;
    b.name = std::move(name);
    b.method = "GET";
    b.path = std::move(path);
    b.body = [] { return std::string(); };
    b.expect = std::move(expect);
    b.extra_headers = std::move(headers);
    c.push_back(std::move(b));
  };
  const Expect not_found{404, "not-found"};
  get("route_unknown_v1", "/v1/nope", {not_found});
  get("route_unknown_root", "/nope", {not_found});
  get("route_unknown_device_child", "/v1/devices/bad-01/unknown", {not_found});
  get("route_v2", "/v2/devices", {not_found});
  post("route_unknown_post", "/v1/devices/bad-01/batches/1/refit", kJson, good_json, {not_found});
  // Wrong methods on known routes.
  auto with_method = [&](std::string name, std::string method, std::string path) {
    BadCase b;
    b.name = std::move(name);
    b.method = std::move(method);
    b.path = std::move(path);
    b.content_type = kJson;
    b.body = [] { return std::string("{}"); };
    b.expect = {{405, "method-not-allowed"}};
    b.expect_allow = true;
    c.push_back(std::move(b));
  };
  with_method("method_get_fit", "GET", "/v1/fit");
  with_method("method_put_fit", "PUT", "/v1/fit");
  with_method("method_delete_calibration", "DELETE", "/v1/devices/bad-01/calibration");
  with_method("method_post_calibration", "POST", "/v1/devices/bad-01/calibration");
  with_method("method_put_batches", "PUT", kBatches);
  with_method("method_post_devices", "POST", "/v1/devices");
  with_method("method_delete_samples", "DELETE", kBatches + "/1/samples");
  with_method("method_post_healthz", "POST", "/healthz");
  with_method("method_patch_calibrations", "PATCH", "/v1/devices/bad-01/calibrations");
  // Invalid device ids (1–64 of [A-Za-z0-9._:-]).
  const Expect bad_id{400, "invalid-device-id"};
  const std::string long_id(65, 'a');
  post("device_id_too_long", "/v1/devices/" + long_id + "/batches", kJson, good_json, {bad_id});
  post("device_id_space", "/v1/devices/bad%20id/batches", kJson, good_json, {bad_id});
  post("device_id_dollar", "/v1/devices/dev$1/batches", kJson, good_json, {bad_id});
  post("device_id_non_ascii", "/v1/devices/%C3%A9t%C3%A9/batches", kJson, good_json, {bad_id});
  post("device_id_encoded_slash", "/v1/devices/a%2Fb/batches", kJson, good_json,
       {bad_id, not_found});
  get("device_id_bad_calibration", "/v1/devices/dev$1/calibration", {bad_id});
  get("device_id_bad_history", "/v1/devices/" + long_id + "/calibrations", {bad_id});
  get("device_id_bad_samples", "/v1/devices/bad%20id/batches/1/samples", {bad_id});
  // Other bad parameters.
  get("batch_id_not_a_number", kBatches + "/abc/samples", {invalid_parameter, not_found});
  get("samples_not_acceptable", kBatches + "/1/samples", {{406, "not-acceptable"}},
      {"Accept: image/png"});
  get("history_limit_not_a_number", "/v1/devices/bad-01/calibrations?limit=lots",
      {invalid_parameter});
  get("at_not_a_time", "/v1/devices/bad-01/calibration?at=noon", {invalid_parameter});
  // Every route that takes a temperature applies the same plausible range.
  get("calibration_temperature_beyond_range", "/v1/devices/bad-01/calibration?temperature_c=1e9",
      {invalid_parameter});
  get("drift_temperature_beyond_range", "/v1/devices/bad-01/drift?temperature_c=1e9",
      {invalid_parameter});
  get("drift_temperature_below_absolute_zero", "/v1/devices/bad-01/drift?temperature_c=-300",
      {invalid_parameter});
  get("suit_calibration_temperature_beyond_range",
      "/v1/suits/bad-suit/calibration?temperature_c=1e9", {invalid_parameter});
  get("history_misspelt_parameter", "/v1/devices/bad-01/calibrations?limt=5", {unknown_parameter});
  get("devices_unknown_parameter", "/v1/devices?page=2", {unknown_parameter});
  // A request line longer than httplib's 8 KiB URI limit.
  get("uri_too_long", "/v1/devices/bad-01/calibrations?cursor=" + std::string(9000, 'a'),
      {{414, "uri-too-long"}});
  // A recording time beyond the bound on the future (24 h after the server's clock).
  const Expect in_future{422, "recorded-at-in-future"};
  post("json_recorded_at_year_9999", kBatches, kJson,
       [] { return json_with("recorded_at", "9999-12-31T23:59:59Z"); }, {in_future});
  post("csv_recorded_at_year_9999", kBatches + "?recorded_at=9999-01-01T00:00:00Z", kCsv, good_csv,
       {in_future});
  // An unknown device is told apart from a known one without a calibration, on every route.
  const Expect unknown_device{404, "unknown-device"};
  get("unknown_device_calibration", "/v1/devices/nosuch/calibration", {unknown_device});
  get("unknown_device_calibration_at",
      "/v1/devices/nosuch/calibration?at=2026-12-01T00:00:00Z&policy=nearest", {unknown_device});
  get("unknown_device_history", "/v1/devices/nosuch/calibrations", {unknown_device});
  get("unknown_device_drift", "/v1/devices/nosuch/drift", {unknown_device});
  get("unknown_device_drift_thermal", "/v1/devices/nosuch/drift?temperature_c=20",
      {unknown_device});
  // Ids made only of dots would be rewritten by path normalisation (RFC 3986's
  // remove_dot_segments).
  post("device_id_dot", "/v1/devices/./batches", kJson, good_json, {bad_id, not_found});
  post("device_id_dot_dot", "/v1/devices/../batches", kJson, good_json, {bad_id, not_found});
  post("device_id_three_dots", "/v1/devices/.../batches", kJson, good_json, {bad_id});
  post("device_id_encoded_dot_dot", "/v1/devices/%2E%2E/batches", kJson, good_json, {bad_id});
  post("device_id_encoded_dot", "/v1/devices/%2e/batches", kJson, good_json, {bad_id});
  return c;
}

std::string raw_request(const BadCase& c, const std::string& body) {
  std::string r = c.method + " " + c.path + " HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n";
  if (!c.content_type.empty()) r += "Content-Type: " + c.content_type + "\r\n";
  for (const auto& h : c.extra_headers) r += h + "\r\n";
  switch (c.framing) {
    case BadCase::Framing::length:
      if (!body.empty() || c.method == "POST" || c.method == "PUT" || c.method == "PATCH")
        r += "Content-Length: " + std::to_string(body.size()) + "\r\n";
      r += "\r\n" + body;
      break;
    case BadCase::Framing::chunked: {
      r += "Transfer-Encoding: chunked\r\n\r\n";
      char size[32];
      std::snprintf(size, sizeof size, "%zx\r\n", body.size());
      r += size + body + "\r\n0\r\n\r\n";
      break;
    }
    case BadCase::Framing::none:
      r += "\r\n" + body;  // then the client half-closes: the body ends at EOF
      break;
  }
  return r;
}

// gtest prints the case name instead of the object's bytes.
void PrintTo(const BadCase& c, std::ostream* os) {
  *os << c.name << " (" << c.method << " " << c.path << ")";
}

class BadInput : public ServerTest, public ::testing::WithParamInterface<BadCase> {
 protected:
  void SetUp() override {
    ServerTest::SetUp();
    if (HasFatalFailure()) return;
    json first = upload(kDevice, good_samples(899), {{"recorded_at", "2026-12-01T00:00:00Z"}});
    ASSERT_TRUE(first.is_object());
    batch_id_ = first["batch_id"].get<long long>();
  }
  long long batch_id_ = 0;
};

TEST_P(BadInput, GivesTheRightProblemAndWritesNothing) {
  const BadCase& c = GetParam();
  const long before_history = history_size(kDevice);
  ASSERT_EQ(before_history, 1);
  const std::string before_devices = devices_listing();
  auto cal_before = http().Get(std::string("/v1/devices/") + kDevice + "/calibration");
  ASSERT_TRUE(cal_before && cal_before->status == 200) << describe(cal_before);

  test::RawConnection conn;
  std::string error;
  ASSERT_TRUE(conn.connect(server_->host(), server_->port(), &error)) << error;
  std::string path_fixed = c.path;
  // Cases on the known batch use its real id.
  if (auto pos = path_fixed.find("/batches/1/"); pos != std::string::npos)
    path_fixed.replace(pos, 11, "/batches/" + std::to_string(batch_id_) + "/");
  BadCase sent = c;
  sent.path = path_fixed;
  conn.send(raw_request(sent, c.body()));  // may be cut short by an early refusal: read anyway
  if (c.framing == BadCase::Framing::none) ::shutdown(conn.fd(), SHUT_WR);
  auto res = conn.read_response(std::chrono::seconds(10));
  ASSERT_TRUE(res.has_value()) << "no response to " << c.method << " " << sent.path;
  EXPECT_LT(res->status, 500) << "a client mistake must never be a 5xx: " << res->body;

  ::testing::AssertionResult matched = ::testing::AssertionFailure() << "no expectation";
  std::string tried;
  for (const auto& [status, slug] : c.expect) {
    matched = is_problem(*res, status, slug);
    if (matched) break;
    tried += std::string(matched.message()) + "\n";
  }
  EXPECT_TRUE(matched) << c.method << " " << sent.path << "\n" << tried;
  if (c.expect_allow) {
    EXPECT_FALSE(res->header("allow").empty()) << "405 without an Allow header";
  }

  // Nothing written, and the server still serves the device as before.
  EXPECT_EQ(history_size(kDevice), before_history);
  EXPECT_EQ(devices_listing(), before_devices);
  auto cal_after = http().Get(std::string("/v1/devices/") + kDevice + "/calibration");
  ASSERT_TRUE(cal_after && cal_after->status == 200) << describe(cal_after);
  EXPECT_EQ(cal_after->get_header_value("ETag"), cal_before->get_header_value("ETag"));
  EXPECT_TRUE(server_->running());
}

INSTANTIATE_TEST_SUITE_P(Requests, BadInput, ::testing::ValuesIn(cases()),
                         [](const ::testing::TestParamInfo<BadCase>& info) {
                           return info.param.name;
                         });

// The refusal of an unknown query parameter says which one and what the route takes instead.
TEST_F(ServerTest, UnknownQueryParameterIsNamedWithTheAcceptedOnes) {
  auto r = http().Post(kBatches + "?units=counts", body_csv(good_samples(902)), kCsv);
  ASSERT_TRUE(is_problem(r, 400, "unknown-parameter")) << describe(r);
  const std::string detail = body_of(r).value("detail", "");
  EXPECT_NE(detail.find("'units'"), std::string::npos) << detail;
  for (const char* accepted : {"unit", "model", "reference_field", "recorded_at", "temperature_c"})
    EXPECT_NE(detail.find(accepted), std::string::npos) << accepted << " in: " << detail;
  EXPECT_EQ(history_size(kDevice), -1) << "a refused upload must store nothing";
  auto h = http().Get("/healthz?verbose=1");
  ASSERT_TRUE(is_problem(h, 400, "unknown-parameter")) << describe(h);
  EXPECT_NE(body_of(h).value("detail", "").find("takes no query parameters"), std::string::npos);
}

// ---- body size limit: its own server with a small --max-body
// -------------------------------------

// 64 KiB: a 300-sample JSON batch (~20 KB) fits, a 2,000-sample one (~130 KB) does not.
constexpr std::size_t kSmallMaxBody = 64 * 1024;

class BodyLimit : public ServerTest {
 protected:
  test::ServerOptions options() override {
    test::ServerOptions o;
    o.args = {"--max-body", std::to_string(kSmallMaxBody)};
    return o;
  }
};

TEST_F(BodyLimit, OverTheLimitIs413AndNothingIsWritten) {
  json first = upload("big-01", good_samples(950));  // under the limit: works
  ASSERT_TRUE(first.is_object());
  const std::string before_devices = devices_listing();

  for (const bool csv : {false, true}) {
    SCOPED_TRACE(csv ? "CSV" : "JSON");
    const auto samples = good_samples(951, 2000);
    const std::string body = csv ? body_csv(samples) : body_json(samples);
    ASSERT_GT(body.size(), kSmallMaxBody);
    for (const std::string path : {"/v1/devices/big-01/batches", "/v1/fit"}) {
      std::string request =
          "POST " + path + " HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n" +
          "Content-Type: " + (csv ? kCsv : kJson) +
          "\r\nContent-Length: " + std::to_string(body.size()) + "\r\n\r\n" + body;
      std::string error;
      auto res = test::raw_exchange(server_->host(), server_->port(), request,
                                    std::chrono::seconds(10), &error);
      ASSERT_TRUE(res.has_value()) << path << ": " << error;
      EXPECT_TRUE(is_problem(*res, 413, "payload-too-large")) << path;
    }
  }
  // A Content-Length far over the limit with no body sent at all is refused up front.
  std::string request =
      "POST /v1/devices/big-01/batches HTTP/1.1\r\nHost: 127.0.0.1\r\n"
      "Content-Type: application/json\r\nContent-Length: 1000000000\r\n\r\n";
  std::string error;
  auto res = test::raw_exchange(server_->host(), server_->port(), request, std::chrono::seconds(10),
                                &error);
  ASSERT_TRUE(res.has_value()) << error;
  EXPECT_TRUE(is_problem(*res, 413, "payload-too-large"));

  EXPECT_EQ(history_size("big-01"), 1);
  EXPECT_EQ(devices_listing(), before_devices);
}

}  // namespace
}  // namespace magcal::itest
