// api_roundtrip_test.cpp — upload → fetch, raw samples bit-exact, history order and pagination,
// ETag/304, ?at= lookup, refused fits. Against the real magcald (see integration_support.hpp).
#include <charconv>
#include <set>

#include "integration_support.hpp"

namespace magcal::itest {
namespace {

class RoundTrip : public ServerTest {};

// The calibration stored with a batch is the one POST /v1/fit computes for the same samples, and
// GET …/calibration serves exactly that document back.
TEST_F(RoundTrip, UploadThenFetchMatchesStatelessFit) {
  const auto samples = good_samples(101);
  auto fit = http().Post("/v1/fit", body_json(samples), kJson);
  ASSERT_TRUE(fit && fit->status == 200) << describe(fit);
  EXPECT_EQ(media_type(fit->get_header_value("Content-Type")), kJson);
  json fitted = body_of(fit);
  ASSERT_TRUE(fitted.is_object());
  ASSERT_TRUE(fitted.value("accepted", false))
      << "the simulator's ideal recording must be accepted: " << fitted.dump();

  json up =
      upload("imu-01", samples, {{"recorded_at", "2026-12-01T10:00:00Z"}, {"temperature_c", 21.5}});
  ASSERT_TRUE(up.is_object());
  EXPECT_EQ(up["device_id"], "imu-01");
  EXPECT_TRUE(up["batch_id"].is_number_integer());
  EXPECT_EQ(up["current"], true);
  EXPECT_EQ(up["calibration"], fitted) << "diff: " << json::diff(fitted, up["calibration"]).dump();

  auto got = http().Get("/v1/devices/imu-01/calibration");
  ASSERT_TRUE(got && got->status == 200) << describe(got);
  json cal = body_of(got);
  EXPECT_EQ(cal["device_id"], "imu-01");
  EXPECT_EQ(cal["batch_id"], up["batch_id"]);
  EXPECT_EQ(cal["temperature_c"], 21.5);
  auto recorded = cal["recorded_at"].get<std::string>();
  EXPECT_EQ(recorded.substr(0, 19), "2026-12-01T10:00:00") << recorded;
  EXPECT_EQ(cal["calibration"], fitted)
      << "diff: " << json::diff(fitted, cal["calibration"]).dump();

  // The device listing summarises it.
  json devices = json::parse(devices_listing(), nullptr, false);
  ASSERT_TRUE(devices.is_object());
  bool found = false;
  for (const auto& d : devices["devices"]) {
    if (d["device_id"] != "imu-01") continue;
    found = true;
    EXPECT_EQ(d["batches"], 1);
    EXPECT_EQ(d["accepted_batches"], 1);
    ASSERT_TRUE(d["current"].is_object()) << d.dump();
    EXPECT_EQ(d["current"]["batch_id"], up["batch_id"]);
    EXPECT_EQ(d["current"]["offset"], fitted["offset"]);
  }
  EXPECT_TRUE(found) << devices.dump();
}

TEST_F(RoundTrip, CsvUploadGivesTheSameCalibrationAsJson) {
  const auto samples = good_samples(102);
  json a = upload("csv-a", samples);
  auto r = http().Post(batches_path("csv-b") + "?recorded_at=2026-12-01T10:00:00Z&temperature_c=20",
                       body_csv(samples), kCsv);
  ASSERT_TRUE(r && r->status == 201) << describe(r);
  json b = body_of(r);
  EXPECT_EQ(a["calibration"], b["calibration"])
      << json::diff(a["calibration"], b["calibration"]).dump();
  EXPECT_EQ(b["recorded_at"].get<std::string>().substr(0, 19), "2026-12-01T10:00:00");
}

// Values chosen to break lossy paths: 0.1 (not representable, needs 17 digits), 1e-300 (tiny
// normal), -0.0 (sign bit only), 12345.678901234567 (17 significant digits), a subnormal-adjacent
// magnitude and a value one ulp above 1. The rest of the batch is a normal recording (the odd
// values are a handful of outliers the robust fit drops; whether it accepts does not matter here).
std::vector<Vec3> tricky_samples() {
  auto s = good_samples(103, 200);
  s[0] = {0.1, 1e-300, -0.0};
  s[1] = {12345.678901234567, -0.1, 2.2250738585072014e-308};
  s[2] = {1.0000000000000002, -1e-300, 0.30000000000000004};
  return s;
}

std::vector<Vec3> parse_csv_exact(const std::string& text, std::string* error) {
  std::vector<Vec3> out;
  std::size_t pos = 0;
  std::size_t line_no = 0;
  while (pos < text.size()) {
    auto nl = text.find('\n', pos);
    std::string line = text.substr(pos, nl == std::string::npos ? std::string::npos : nl - pos);
    pos = nl == std::string::npos ? text.size() : nl + 1;
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty()) continue;
    Vec3 v{};
    const char* p = line.data();
    const char* end = line.data() + line.size();
    bool ok = true;
    for (int k = 0; k < 3 && ok; ++k) {
      auto [q, ec] = std::from_chars(p, end, v[k]);
      ok = ec == std::errc();
      p = q;
      if (k < 2) ok = ok && p < end && (*p == ',' || *p == ';' || *p == '\t' || *p == ' ') && ++p;
    }
    if (!ok || p != end) {
      if (line_no == 1 && out.empty()) continue;  // header
      *error = "line " + std::to_string(line_no) + " is not x,y,z: " + line;
      return out;
    }
    out.push_back(v);
  }
  return out;
}

void expect_bit_exact(const std::vector<Vec3>& want, const std::vector<Vec3>& got,
                      const char* what) {
  ASSERT_EQ(got.size(), want.size()) << what;
  for (std::size_t i = 0; i < want.size(); ++i)
    for (int k = 0; k < 3; ++k)
      ASSERT_TRUE(same_bits(want[i][k], got[i][k]))
          << what << ": sample " << i << " axis " << k << " uploaded " << want[i][k] << " got "
          << got[i][k] << (std::signbit(want[i][k]) != std::signbit(got[i][k]) ? " (sign)" : "");
}

std::vector<Vec3> samples_from_json_body(const json& doc) {
  // The contract does not fix the JSON shape of the samples endpoint: accept a bare array or an
  // object with "samples" (the upload's own shape).
  const json& arr = doc.is_object() ? doc.value("samples", json::array()) : doc;
  std::vector<Vec3> out;
  for (const auto& s : arr)
    out.push_back({s.at(0).get<double>(), s.at(1).get<double>(), s.at(2).get<double>()});
  return out;
}

TEST_F(RoundTrip, SamplesComeBackBitExactAsCsvAndJson) {
  const auto samples = tricky_samples();
  for (const bool as_csv : {false, true}) {
    SCOPED_TRACE(as_csv ? "uploaded as CSV" : "uploaded as JSON");
    const std::string device = as_csv ? "exact-csv" : "exact-json";
    auto up = as_csv ? http().Post(batches_path(device), body_csv(samples), kCsv)
                     : http().Post(batches_path(device), body_json(samples), kJson);
    ASSERT_TRUE(up && up->status == 201) << describe(up);
    const auto id = body_of(up)["batch_id"].get<long long>();
    const std::string path = batches_path(device) + "/" + std::to_string(id) + "/samples";

    auto csv = http().Get(path, {{"Accept", "text/csv"}});
    ASSERT_TRUE(csv && csv->status == 200) << describe(csv);
    EXPECT_EQ(media_type(csv->get_header_value("Content-Type")), kCsv);
    std::string error;
    auto from_csv = parse_csv_exact(csv->body, &error);
    ASSERT_TRUE(error.empty()) << error;
    expect_bit_exact(samples, from_csv, "CSV");

    auto js = http().Get(path, {{"Accept", "application/json"}});
    ASSERT_TRUE(js && js->status == 200) << describe(js);
    EXPECT_EQ(media_type(js->get_header_value("Content-Type")), kJson);
    json doc = body_of(js);
    ASSERT_FALSE(doc.is_discarded()) << js->body.substr(0, 300);
    expect_bit_exact(samples, samples_from_json_body(doc), "JSON");
  }
}

TEST_F(RoundTrip, SamplesOfAnUnknownBatchAre404) {
  upload("exact-none", good_samples(104));
  auto r = http().Get(batches_path("exact-none") + "/999999/samples", {{"Accept", "text/csv"}});
  EXPECT_TRUE(is_problem(r, 404, "not-found"));
  auto other = http().Get(batches_path("never-uploaded") + "/1/samples");
  ASSERT_TRUE(other);
  EXPECT_EQ(other->status, 404) << describe(other);
}

// Five uploads with increasing recorded_at; pages of 2 must give them newest first, each once,
// with next_cursor null only on the last page.
TEST_F(RoundTrip, HistoryIsNewestFirstAndPaginates) {
  std::vector<long long> ids;
  for (int i = 0; i < 5; ++i) {
    char when[32];
    std::snprintf(when, sizeof when, "2026-12-0%dT08:00:00Z", i + 1);
    json up = upload("hist-01", good_samples(200 + i), {{"recorded_at", when}});
    ASSERT_TRUE(up.is_object());
    ids.push_back(up["batch_id"].get<long long>());
  }
  std::set<long long> unique(ids.begin(), ids.end());
  EXPECT_EQ(unique.size(), ids.size());

  std::vector<long long> seen;
  std::string path = "/v1/devices/hist-01/calibrations?limit=2";
  std::vector<std::size_t> page_sizes;
  for (int page = 0; page < 10; ++page) {
    auto r = http().Get(path);
    ASSERT_TRUE(r && r->status == 200) << describe(r);
    json b = body_of(r);
    EXPECT_EQ(b["device_id"], "hist-01");
    page_sizes.push_back(b["items"].size());
    for (const auto& it : b["items"]) {
      seen.push_back(it["batch_id"].get<long long>());
      EXPECT_TRUE(it["accepted"].is_boolean()) << it.dump();
      EXPECT_TRUE(it["rmse"].is_number()) << it.dump();
      EXPECT_TRUE(it["reasons"].is_array()) << it.dump();
      EXPECT_TRUE(it.contains("recorded_at")) << it.dump();
    }
    ASSERT_TRUE(b.contains("next_cursor")) << b.dump();
    if (b["next_cursor"].is_null()) break;
    ASSERT_TRUE(b["next_cursor"].is_string()) << b.dump();
    path = "/v1/devices/hist-01/calibrations?limit=2&cursor=" + url_encode(b["next_cursor"]);
  }
  EXPECT_EQ(page_sizes, (std::vector<std::size_t>{2, 2, 1}));
  std::vector<long long> newest_first(ids.rbegin(), ids.rend());
  EXPECT_EQ(seen, newest_first);

  // An upload recorded earlier than all others (but made last) sorts last.
  json old = upload("hist-01", good_samples(210), {{"recorded_at", "2026-11-01T08:00:00Z"}});
  auto all = history("hist-01");
  ASSERT_EQ(all.size(), 6u);
  EXPECT_EQ(all.back()["batch_id"], old["batch_id"]);

  // A garbage cursor is a client error, not a 500.
  auto bad = http().Get("/v1/devices/hist-01/calibrations?limit=2&cursor=%21%21garbage");
  ASSERT_TRUE(bad);
  EXPECT_EQ(bad->status, 400) << describe(bad);
  auto bad_limit = http().Get("/v1/devices/hist-01/calibrations?limit=-3");
  EXPECT_TRUE(is_problem(bad_limit, 400, "invalid-parameter"));
}

TEST_F(RoundTrip, EtagAnd304) {
  json first = upload("etag-01", good_samples(301), {{"recorded_at", "2026-12-01T00:00:00Z"}});
  auto r1 = http().Get("/v1/devices/etag-01/calibration");
  ASSERT_TRUE(r1 && r1->status == 200) << describe(r1);
  const std::string etag = r1->get_header_value("ETag");
  ASSERT_FALSE(etag.empty()) << "no ETag";
  EXPECT_EQ(etag.front(), '"') << "strong ETag is a quoted string, got " << etag;
  EXPECT_EQ(etag.back(), '"') << etag;

  auto same = http().Get("/v1/devices/etag-01/calibration");
  ASSERT_TRUE(same);
  EXPECT_EQ(same->get_header_value("ETag"), etag) << "ETag must be stable while nothing changed";

  auto r304 = http().Get("/v1/devices/etag-01/calibration", {{"If-None-Match", etag}});
  ASSERT_TRUE(r304);
  EXPECT_EQ(r304->status, 304) << describe(r304);
  EXPECT_EQ(r304->get_header_value("ETag"), etag) << "a 304 carries the same ETag";
  EXPECT_TRUE(r304->body.empty());

  auto other_tag = http().Get("/v1/devices/etag-01/calibration", {{"If-None-Match", "\"nope\""}});
  ASSERT_TRUE(other_tag);
  EXPECT_EQ(other_tag->status, 200);
  auto star = http().Get("/v1/devices/etag-01/calibration", {{"If-None-Match", "*"}});
  ASSERT_TRUE(star);
  EXPECT_EQ(star->status, 304) << "If-None-Match: * matches any current representation";

  // A refused upload does not change the current calibration, so the ETag stays.
  json refused = upload("etag-01", refused_samples(302), {{"recorded_at", "2026-12-02T00:00:00Z"}});
  ASSERT_TRUE(refused.is_object());
  EXPECT_EQ(refused["calibration"]["accepted"], false) << refused["calibration"].dump();
  auto after_refused = http().Get("/v1/devices/etag-01/calibration", {{"If-None-Match", etag}});
  ASSERT_TRUE(after_refused);
  EXPECT_EQ(after_refused->status, 304)
      << "refused upload changed the ETag: " << describe(after_refused);

  // An accepted upload does.
  json second = upload("etag-01", good_samples(303), {{"recorded_at", "2026-12-03T00:00:00Z"}});
  auto r2 = http().Get("/v1/devices/etag-01/calibration", {{"If-None-Match", etag}});
  ASSERT_TRUE(r2);
  EXPECT_EQ(r2->status, 200) << describe(r2);
  EXPECT_NE(r2->get_header_value("ETag"), etag);
  EXPECT_EQ(body_of(r2)["batch_id"], second["batch_id"]);
}

TEST_F(RoundTrip, AtReturnsTheCalibrationInForceAtThatTime) {
  json a = upload("at-01", good_samples(401), {{"recorded_at", "2026-06-01T00:00:00Z"}});
  json b = upload("at-01", good_samples(402), {{"recorded_at", "2026-09-01T00:00:00Z"}});
  ASSERT_TRUE(a.is_object() && b.is_object());
  auto at = [&](const std::string& when) {
    return http().Get("/v1/devices/at-01/calibration?at=" + url_encode(when));
  };
  auto mid = at("2026-07-15T12:00:00Z");
  ASSERT_TRUE(mid && mid->status == 200) << describe(mid);
  EXPECT_EQ(body_of(mid)["batch_id"], a["batch_id"]);
  EXPECT_TRUE(body_of(mid)["age_seconds"].is_number());

  auto later = at("2026-10-01T00:00:00Z");
  ASSERT_TRUE(later && later->status == 200) << describe(later);
  EXPECT_EQ(body_of(later)["batch_id"], b["batch_id"]);

  // An offset time zone names the same instant: 2026-07-15T14:00+02:00 = 12:00Z.
  auto zoned = at("2026-07-15T14:00:00+02:00");
  ASSERT_TRUE(zoned && zoned->status == 200) << describe(zoned);
  EXPECT_EQ(body_of(zoned)["batch_id"], a["batch_id"]);

  EXPECT_TRUE(is_problem(at("2026-01-01T00:00:00Z"), 404, "no-calibration"))
      << "before the first calibration there is none";
  EXPECT_TRUE(is_problem(at("yesterday"), 400, "invalid-parameter"));

  // policy=after / nearest.
  auto after = http().Get("/v1/devices/at-01/calibration?at=2026-07-15T12:00:00Z&policy=after");
  ASSERT_TRUE(after && after->status == 200) << describe(after);
  EXPECT_EQ(body_of(after)["batch_id"], b["batch_id"]);
  auto none_after =
      http().Get("/v1/devices/at-01/calibration?at=2026-10-01T00:00:00Z&policy=after");
  EXPECT_TRUE(is_problem(none_after, 404, "no-calibration"));
  auto nearest = http().Get("/v1/devices/at-01/calibration?at=2026-08-25T00:00:00Z&policy=nearest");
  ASSERT_TRUE(nearest && nearest->status == 200) << describe(nearest);
  EXPECT_EQ(body_of(nearest)["batch_id"], b["batch_id"]);
  auto bad_policy =
      http().Get("/v1/devices/at-01/calibration?at=2026-08-25T00:00:00Z&policy=sideways");
  EXPECT_TRUE(is_problem(bad_policy, 400, "invalid-parameter"));
}

// GET /v1/devices pages like history: limit, next_cursor until the last page, device_id order; a
// cursor it did not make and a bad limit are 400s.
TEST_F(RoundTrip, DevicesArePaged) {
  for (const char* device : {"page-c", "page-a", "page-b"})
    ASSERT_TRUE(upload(device, good_samples(431)).is_object()) << device;
  std::vector<std::string> seen;
  std::optional<std::string> cursor;
  int pages = 0;
  do {
    std::string path = "/v1/devices?limit=2";
    if (cursor) path += "&cursor=" + url_encode(*cursor);
    auto page = http().Get(path);
    ASSERT_TRUE(page && page->status == 200) << describe(page);
    const json body = body_of(page);
    EXPECT_LE(body["devices"].size(), 2u);
    for (const json& d : body["devices"]) seen.push_back(d["device_id"]);
    ASSERT_TRUE(body.contains("next_cursor"));
    cursor = body["next_cursor"].is_null() ? std::nullopt
                                           : std::optional(body["next_cursor"].get<std::string>());
    ++pages;
  } while (cursor && pages < 10);
  EXPECT_EQ(pages, 2);
  EXPECT_EQ(seen, (std::vector<std::string>{"page-a", "page-b", "page-c"}));
  auto all = http().Get("/v1/devices");
  ASSERT_TRUE(all && all->status == 200) << describe(all);
  EXPECT_EQ(body_of(all)["devices"].size(), 3u);
  EXPECT_TRUE(body_of(all)["next_cursor"].is_null());
  EXPECT_TRUE(is_problem(http().Get("/v1/devices?cursor=bm9wZQ"), 400, "invalid-parameter"));
  EXPECT_TRUE(is_problem(http().Get("/v1/devices?limit=0"), 400, "invalid-parameter"));
  EXPECT_TRUE(is_problem(http().Get("/v1/devices?limit=1001"), 400, "invalid-parameter"));
  EXPECT_TRUE(is_problem(http().Get("/v1/devices?page=2"), 400, "unknown-parameter"));
}

// `meta` comes back as the same JSON value on GET calibration and in the history items: numbers
// (a 17-digit double, a 64-bit integer), Unicode text, nesting.
TEST_F(RoundTrip, MetaIsReturnedAsUploaded) {
  const json meta = json::parse(
      R"({"operator":"Zoë ✓","take":7,"big":9007199254740993,"gain":0.10000000000000001,
          "rig":{"axes":["x","y"],"ok":true,"none":null}})");
  json up = upload("meta-01", good_samples(421), {{"meta", meta}});
  ASSERT_TRUE(up.is_object());
  auto got = http().Get("/v1/devices/meta-01/calibration");
  ASSERT_TRUE(got && got->status == 200) << describe(got);
  EXPECT_EQ(body_of(got)["meta"], meta) << body_of(got)["meta"].dump();
  EXPECT_EQ(body_of(got)["meta"]["big"].get<uint64_t>(), 9007199254740993u);
  auto history = http().Get("/v1/devices/meta-01/calibrations");
  ASSERT_TRUE(history && history->status == 200) << describe(history);
  EXPECT_EQ(body_of(history)["items"][0]["meta"], meta);
  // Without meta: an empty object.
  upload("meta-02", good_samples(422));
  auto bare = http().Get("/v1/devices/meta-02/calibration");
  ASSERT_TRUE(bare && bare->status == 200) << describe(bare);
  EXPECT_EQ(body_of(bare)["meta"], json::object());
}

// The Unix epoch is a recording time like any other: stored as given (not as the receive time),
// and ?at= finds it, whichever offset names the instant.
TEST_F(RoundTrip, RecordedAtTheEpochIsStoredAsGiven) {
  json a = upload("epoch-01", good_samples(411), {{"recorded_at", "1970-01-01T00:00:00Z"}});
  json b = upload("epoch-02", good_samples(412), {{"recorded_at", "1970-01-01T01:00:00+01:00"}});
  ASSERT_TRUE(a.is_object() && b.is_object());
  for (const char* device : {"epoch-01", "epoch-02"}) {
    auto got = http().Get(std::string("/v1/devices/") + device + "/calibration");
    ASSERT_TRUE(got && got->status == 200) << describe(got);
    EXPECT_EQ(body_of(got)["recorded_at"], "1970-01-01T00:00:00Z") << device;
    auto at = http().Get(std::string("/v1/devices/") + device +
                         "/calibration?at=" + url_encode("1970-01-01T00:00:00Z"));
    ASSERT_TRUE(at && at->status == 200) << device << ": " << describe(at);
    EXPECT_EQ(body_of(at)["age_seconds"], 0.0);
  }
}

// `current` says whether THIS batch is now the device's current calibration, i.e. the accepted one
// recorded last. An accepted batch uploaded late but recorded before the current one is stored and
// accepted, yet it is not current — and the current calibration stays the later-recorded one.
TEST_F(RoundTrip, BackDatedAcceptedUploadIsNotCurrent) {
  json newer = upload("late-01", good_samples(601), {{"recorded_at", "2026-12-10T00:00:00Z"}});
  ASSERT_TRUE(newer.is_object());
  EXPECT_EQ(newer["current"], true);
  json older = upload("late-01", good_samples(602), {{"recorded_at", "2026-12-05T00:00:00Z"}});
  ASSERT_TRUE(older.is_object());
  EXPECT_EQ(older["calibration"]["accepted"], true) << "the simulator's good recording";
  EXPECT_EQ(older["current"], false) << "recorded before the current calibration";
  auto cur = http().Get("/v1/devices/late-01/calibration");
  ASSERT_TRUE(cur && cur->status == 200) << describe(cur);
  EXPECT_EQ(body_of(cur)["batch_id"], newer["batch_id"]);
  // …while it is the one in force at its own time.
  auto then = http().Get("/v1/devices/late-01/calibration?at=2026-12-06T00:00:00Z");
  ASSERT_TRUE(then && then->status == 200) << describe(then);
  EXPECT_EQ(body_of(then)["batch_id"], older["batch_id"]);
  // A later-recorded one becomes current again.
  json newest = upload("late-01", good_samples(603), {{"recorded_at", "2026-12-11T00:00:00Z"}});
  EXPECT_EQ(newest["current"], true);
  // Its drift is judged against the calibration that was current before it — the later-recorded
  // one, not the one uploaded last.
  EXPECT_EQ(older["drift"]["against_batch_id"], newer["batch_id"]) << older["drift"].dump();
  EXPECT_EQ(newest["drift"]["against_batch_id"], newer["batch_id"]) << newest["drift"].dump();
  EXPECT_FALSE(newer["drift"].contains("against_batch_id") &&
               !newer["drift"]["against_batch_id"].is_null())
      << "the first calibration has nothing before it: " << newer["drift"].dump();
}

// GET …/calibration caches the rendered current answer; ?at= must never be answered from that
// cache (nor fill it): with the cache warm, an ?at= before the current calibration gets the older
// one, with its own body and ETag, and the plain GET still serves the current one after it.
TEST_F(RoundTrip, AtIsNeverAnsweredFromTheCurrentCalibrationCache) {
  json a = upload("cache-01", good_samples(611), {{"recorded_at", "2026-06-01T00:00:00Z"}});
  json b = upload("cache-01", good_samples(612), {{"recorded_at", "2026-09-01T00:00:00Z"}});
  ASSERT_TRUE(a.is_object() && b.is_object());
  auto warm = http().Get("/v1/devices/cache-01/calibration");
  ASSERT_TRUE(warm && warm->status == 200) << describe(warm);
  auto warm_again = http().Get("/v1/devices/cache-01/calibration");
  ASSERT_TRUE(warm_again && warm_again->status == 200);
  EXPECT_EQ(body_of(warm_again)["batch_id"], b["batch_id"]);
  const std::string current_etag = warm->get_header_value("ETag");

  auto at = http().Get("/v1/devices/cache-01/calibration?at=2026-07-01T00:00:00Z");
  ASSERT_TRUE(at && at->status == 200) << describe(at);
  EXPECT_EQ(body_of(at)["batch_id"], a["batch_id"])
      << "answered from the current-calibration cache";
  EXPECT_TRUE(body_of(at).contains("age_seconds"));
  EXPECT_NE(at->get_header_value("ETag"), current_etag);

  auto after = http().Get("/v1/devices/cache-01/calibration");
  ASSERT_TRUE(after && after->status == 200) << describe(after);
  EXPECT_EQ(body_of(after)["batch_id"], b["batch_id"]) << "?at= filled the current cache";
  EXPECT_FALSE(body_of(after).contains("age_seconds"));
  EXPECT_EQ(after->get_header_value("ETag"), current_etag);
}

TEST_F(RoundTrip, RefusedFitIsInHistoryButNeverCurrent) {
  // Only a refused batch: stored (201), but there is no calibration.
  json r0 = upload("ref-01", refused_samples(501), {{"recorded_at", "2026-12-01T00:00:00Z"}});
  ASSERT_TRUE(r0.is_object());
  EXPECT_EQ(r0["current"], false);
  EXPECT_EQ(r0["calibration"]["accepted"], false);
  EXPECT_FALSE(r0["calibration"]["reasons"].empty()) << r0["calibration"].dump();
  EXPECT_TRUE(is_problem(http().Get("/v1/devices/ref-01/calibration"), 404, "no-calibration"));

  json good = upload("ref-01", good_samples(502), {{"recorded_at", "2026-12-02T00:00:00Z"}});
  EXPECT_EQ(good["current"], true);
  // A refused batch recorded later still does not replace it.
  json r1 = upload("ref-01", refused_samples(503), {{"recorded_at", "2026-12-03T00:00:00Z"}});
  EXPECT_EQ(r1["current"], false);
  auto cur = http().Get("/v1/devices/ref-01/calibration");
  ASSERT_TRUE(cur && cur->status == 200) << describe(cur);
  EXPECT_EQ(body_of(cur)["batch_id"], good["batch_id"]);
  // …also not through ?at= after its time.
  auto at = http().Get("/v1/devices/ref-01/calibration?at=2026-12-04T00:00:00Z");
  ASSERT_TRUE(at && at->status == 200) << describe(at);
  EXPECT_EQ(body_of(at)["batch_id"], good["batch_id"]);

  auto items = history("ref-01");
  ASSERT_EQ(items.size(), 3u);
  EXPECT_EQ(items[0]["batch_id"], r1["batch_id"]);
  EXPECT_EQ(items[0]["accepted"], false);
  EXPECT_EQ(items[0]["reasons"], r1["calibration"]["reasons"]);
  EXPECT_EQ(items[1]["accepted"], true);
  EXPECT_TRUE(items[1]["reasons"].empty());
  EXPECT_EQ(items[2]["batch_id"], r0["batch_id"]);
}

}  // namespace
}  // namespace magcal::itest
