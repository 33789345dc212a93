// Unit tests of request parsing: which client mistake becomes which problem.
#include <gtest/gtest.h>

#include <bit>
#include <chrono>
#include <cmath>
#include <ctime>
#include <random>

#include "magcal/api/requests.hpp"

namespace magcal::api {
namespace {

const Query kNoQuery;

Problem problem_of(const std::variant<SampleInput, Problem>& r) {
  EXPECT_TRUE(std::holds_alternative<Problem>(r));
  return std::holds_alternative<Problem>(r) ? std::get<Problem>(r) : Problem{};
}

TEST(BodyKind, ContentTypes) {
  EXPECT_EQ(body_kind("application/json"), BodyKind::json);
  EXPECT_EQ(body_kind("Application/JSON; charset=utf-8"), BodyKind::json);
  EXPECT_EQ(body_kind("text/csv"), BodyKind::csv);
  EXPECT_EQ(body_kind("text/csv;charset=UTF-8"), BodyKind::csv);
  EXPECT_FALSE(body_kind(""));
  EXPECT_FALSE(body_kind("text/plain"));
  EXPECT_FALSE(body_kind("application/x-www-form-urlencoded"));
  EXPECT_FALSE(body_kind("multipart/form-data; boundary=x"));
}

TEST(SampleBody, JsonWithAllBatchFields) {
  auto r = parse_sample_body(
      BodyKind::json,
      R"({"samples":[[1,2,3]],"unit":"nT","model":"diagonal","reference_field":48000,
                                 "recorded_at":"2026-12-14T03:00:00+01:00","temperature_c":21.5,"meta":{"rig":"a"},"extra":1})",
      kNoQuery, true);
  ASSERT_TRUE(std::holds_alternative<SampleInput>(r)) << std::get<Problem>(r).detail;
  const SampleInput& in = std::get<SampleInput>(r);
  EXPECT_EQ(in.samples.size(), 1u);
  EXPECT_EQ(in.unit, Unit::nanotesla);
  EXPECT_EQ(in.model, Model::diagonal);
  EXPECT_EQ(in.reference_field, 48000.0);
  EXPECT_EQ(in.recorded_at_us, int64_t{1797213600} * 1'000'000);
  EXPECT_EQ(in.temperature_c, 21.5);
  EXPECT_EQ(in.meta_json, R"({"rig":"a"})");
}

TEST(SampleBody, CsvTakesQueryParameters) {
  Query q = {{"unit", "mG"},
             {"model", "offset"},
             {"recorded_at", "2026-12-14T03:00:00Z"},
             {"temperature_c", "-5"}};
  auto r = parse_sample_body(BodyKind::csv, "x,y,z\n1,2,3\n", q, true);
  ASSERT_TRUE(std::holds_alternative<SampleInput>(r)) << std::get<Problem>(r).detail;
  const SampleInput& in = std::get<SampleInput>(r);
  EXPECT_EQ(in.unit, Unit::milligauss);
  EXPECT_EQ(in.model, Model::offset);
  EXPECT_EQ(in.temperature_c, -5.0);
  EXPECT_TRUE(in.recorded_at_us);
  EXPECT_EQ(in.kind, BodyKind::csv);
}

TEST(SampleBody, ClientMistakesMapToTheRightProblem) {
  struct Case {
    BodyKind kind;
    const char* body;
    Query query;
    int status;
    const char* slug;
  };
  const Case cases[] = {
      {BodyKind::json, "{", {}, 400, "malformed-body"},
      {BodyKind::json, R"({"samples":[[1,2,NaN]]})", {}, 400, "malformed-body"},  // NaN is not JSON
      {BodyKind::json, "[[1,2,3]]", {}, 400, "malformed-body"},
      {BodyKind::json, R"({"unit":"uT"})", {}, 400, "malformed-body"},
      {BodyKind::json, R"({"samples":"1,2,3"})", {}, 400, "malformed-body"},
      {BodyKind::json, R"({"samples":[[1,2,"3"]]})", {}, 422, "invalid-samples"},
      {BodyKind::json,
       R"({"samples":[[1,2,1e999]]})",
       {},
       400,
       "malformed-body"},  // overflow: a parse error
      {BodyKind::json, R"({"samples":[[1,2,3]],"unit":"T"})", {}, 400, "unknown-unit"},
      {BodyKind::json, R"({"samples":[[1,2,3]],"unit":5})", {}, 400, "unknown-unit"},
      {BodyKind::json, R"({"samples":[[1,2,3]],"model":"quadric"})", {}, 400, "unknown-model"},
      {BodyKind::json,
       R"({"samples":[[1,2,3]],"reference_field":-1})",
       {},
       400,
       "invalid-parameter"},
      {BodyKind::json,
       R"({"samples":[[1,2,3]],"reference_field":"50"})",
       {},
       400,
       "invalid-parameter"},
      {BodyKind::json,
       R"({"samples":[[1,2,3]],"recorded_at":"yesterday"})",
       {},
       400,
       "invalid-parameter"},
      {BodyKind::json, R"({"samples":[[1,2,3]],"recorded_at":12})", {}, 400, "invalid-parameter"},
      {BodyKind::json,
       R"({"samples":[[1,2,3]],"temperature_c":"warm"})",
       {},
       400,
       "invalid-parameter"},
      {BodyKind::json,
       R"({"samples":[[1,2,3]],"temperature_c":1e6})",
       {},
       400,
       "invalid-parameter"},
      {BodyKind::json, R"({"samples":[[1,2,3]],"meta":[1]})", {}, 400, "invalid-parameter"},
      {BodyKind::json,
       R"({"samples":[[1,2,3]],"temperature_c":-1000})",
       {},
       400,
       "invalid-parameter"},  // below absolute zero
      {BodyKind::json,
       R"({"samples":[[1,2,3]],"temperature_c":-273.16})",
       {},
       400,
       "invalid-parameter"},
      {BodyKind::json,
       R"({"samples":[[1,2,3]],"recorded_at":"9999-12-31T23:59:59Z"})",
       {},
       422,
       "recorded-at-in-future"},
      {BodyKind::csv, "1,2,3\n", {{"temperature_c", "-274"}}, 400, "invalid-parameter"},
      {BodyKind::csv,
       "1,2,3\n",
       {{"recorded_at", "3000-01-01T00:00:00Z"}},
       422,
       "recorded-at-in-future"},
      {BodyKind::csv, "1,2\n", {}, 400, "malformed-body"},
      {BodyKind::csv, "1,2,nan\n", {}, 422, "invalid-samples"},
      {BodyKind::csv, "1,2,3\n", {{"unit", "tesla"}}, 400, "unknown-unit"},
      {BodyKind::csv, "1,2,3\n", {{"model", "x"}}, 400, "unknown-model"},
      {BodyKind::csv, "1,2,3\n", {{"temperature_c", "nan"}}, 400, "invalid-parameter"},
      {BodyKind::csv, "1,2,3\n", {{"reference_field", "0"}}, 400, "invalid-parameter"},
      {BodyKind::csv, "1,2,3\n", {{"recorded_at", "2026-12-14"}}, 400, "invalid-parameter"},
  };
  for (const Case& c : cases) {
    Problem p = problem_of(parse_sample_body(c.kind, c.body, c.query, true));
    EXPECT_EQ(p.status, c.status) << c.body;
    EXPECT_EQ(p.slug, c.slug) << c.body;
    EXPECT_FALSE(p.detail.empty()) << c.body;
  }
}

// The temperature range is [absolute zero, 1000 °C]; both ends are accepted.
TEST(SampleBody, TemperatureBoundsAreInclusive) {
  for (const char* t : {"-273.15", "1000", "21.5"}) {
    auto r = parse_sample_body(BodyKind::csv, "1,2,3\n", {{"temperature_c", t}}, true);
    EXPECT_TRUE(std::holds_alternative<SampleInput>(r)) << t;
  }
}

// Up to 24 h after the server's clock is clock skew, accepted; the epoch is a time like any other.
TEST(SampleBody, RecordedAtBoundOnTheFuture) {
  const auto now = std::chrono::system_clock::now();
  auto at = [](std::chrono::system_clock::time_point t) {
    const std::time_t s = std::chrono::system_clock::to_time_t(t);
    std::tm utc{};
    gmtime_r(&s, &utc);
    char buf[32];
    std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &utc);
    return std::string(buf);
  };
  auto parse = [](const std::string& when) {
    return parse_sample_body(BodyKind::csv, "1,2,3\n", {{"recorded_at", when}}, true);
  };
  EXPECT_TRUE(std::holds_alternative<SampleInput>(parse(at(now + std::chrono::hours(23)))));
  Problem late = problem_of(parse(at(now + std::chrono::hours(25))));
  EXPECT_EQ(late.status, 422);
  EXPECT_NE(late.detail.find("24 h"), std::string::npos) << late.detail;
  auto epoch = parse("1970-01-01T00:00:00Z");
  ASSERT_TRUE(std::holds_alternative<SampleInput>(epoch));
  EXPECT_EQ(std::get<SampleInput>(epoch).recorded_at_us, int64_t{0});
}

// A malformed number is named for what it is; the NaN/Infinity words only when they apply.
TEST(SampleBody, JsonNumberMistakesAreWordedForWhatTheyAre) {
  struct Case {
    const char* body;
    const char* words;
  };
  const Case cases[] = {
      {R"({"samples":[[1,2,NaN]]})", "NaN and Infinity are not JSON numbers"},
      {R"({"samples":[[1,-Infinity,2]]})", "NaN and Infinity are not JSON numbers"},
      {R"({"samples":[[+1,2,3]]})", "'+1': a JSON number has no '+' sign"},
      {R"({"samples":[[01,2,3]]})", "'01': a JSON number has no leading zeros"},
      {R"({"samples":[[.5,2,3]]})", "'.5': a JSON number needs a digit before the '.'"},
      {R"({"samples":[[1,2,3.]]})", "'3.': a JSON number needs a digit after the '.'"},
      {R"({"samples":[[1,2,0x1F]]})", "'0x1F' is not a JSON number"},
  };
  for (const Case& c : cases) {
    Problem p = problem_of(parse_sample_body(BodyKind::json, c.body, kNoQuery, true));
    EXPECT_EQ(p.slug, "malformed-body") << c.body;
    EXPECT_NE(p.detail.find(c.words), std::string::npos) << c.body << " → " << p.detail;
    if (std::string_view(c.words).find("NaN") == std::string_view::npos) {
      EXPECT_EQ(p.detail.find("NaN"), std::string::npos) << p.detail;
    }
  }
  // Not a number problem at all: no number words; a number-like text inside a string is fine.
  Problem truncated = problem_of(
      parse_sample_body(BodyKind::json, R"({"note":"+1 .5 NaN","samples":[[1,2)", kNoQuery, true));
  EXPECT_EQ(truncated.detail, "the body is not valid JSON") << truncated.detail;
}

TEST(SampleBody, DeepNestingIsRefusedNotRecursed) {
  std::string deep =
      R"({"samples":[[1,2,3]],"meta":)" + std::string(10000, '[') + std::string(10000, ']') + "}";
  Problem p = problem_of(parse_sample_body(BodyKind::json, deep, kNoQuery, true));
  EXPECT_EQ(p.status, 400);
  EXPECT_EQ(p.slug, "malformed-body");
}

TEST(SampleBody, TooManySamplesIs413) {
  std::string csv;
  for (std::size_t i = 0; i <= kMaxSamplesPerBatch; ++i) csv += "1,2,3\n";
  Problem p = problem_of(parse_sample_body(BodyKind::csv, csv, kNoQuery, false));
  EXPECT_EQ(p.status, 413);
  EXPECT_EQ(p.slug, "payload-too-large");
}

TEST(SampleBody, BatchFieldsIgnoredForPlainFit) {
  auto r = parse_sample_body(BodyKind::json, R"({"samples":[[1,2,3]],"recorded_at":"bad"})",
                             kNoQuery, false);
  EXPECT_TRUE(std::holds_alternative<SampleInput>(r));
}

TEST(SampleBody, SuitDefaultsApply) {
  SampleInput defaults;
  defaults.unit = Unit::gauss;
  defaults.temperature_c = 30.0;
  defaults.meta_json = R"({"take":7})";
  auto r = sample_input_from_json(nlohmann::json::parse(R"({"samples":[[1,2,3]],"model":"full"})"),
                                  true, defaults);
  ASSERT_TRUE(std::holds_alternative<SampleInput>(r));
  EXPECT_EQ(std::get<SampleInput>(r).meta_json, R"({"take":7})");
  auto own = sample_input_from_json(
      nlohmann::json::parse(R"({"samples":[[1,2,3]],"meta":{"k":1}})"), true, defaults);
  EXPECT_EQ(std::get<SampleInput>(own).meta_json, R"({"k":1})");
  EXPECT_EQ(std::get<SampleInput>(r).unit, Unit::gauss);
  EXPECT_EQ(std::get<SampleInput>(r).temperature_c, 30.0);
  EXPECT_EQ(std::get<SampleInput>(r).model, Model::full);
}

TEST(Query, NumbersIntegersTimes) {
  Query q = {{"a", "1.5"}, {"b", "1.5x"}, {"c", "inf"},
             {"n", "50"},  {"m", "0"},    {"t", "2026-12-14T03:00:00Z"},
             {"u", "x"}};
  EXPECT_EQ(std::get<double>(query_number(q, "a")), 1.5);
  EXPECT_TRUE(std::holds_alternative<Problem>(query_number(q, "b")));
  EXPECT_TRUE(std::holds_alternative<Problem>(query_number(q, "c")));
  EXPECT_TRUE(std::holds_alternative<std::monostate>(query_number(q, "zz")));
  EXPECT_EQ(std::get<int64_t>(query_integer(q, "n", 1, 1000)), 50);
  EXPECT_TRUE(std::holds_alternative<Problem>(query_integer(q, "m", 1, 1000)));
  EXPECT_TRUE(std::holds_alternative<Problem>(query_integer(q, "a", 1, 1000)));
  EXPECT_EQ(std::get<int64_t>(query_time(q, "t")), int64_t{1797217200} * 1'000'000);
  EXPECT_TRUE(std::holds_alternative<Problem>(query_time(q, "u")));
  // An unescaped '+' arrives as a space: the problem says to write %2B (and only then).
  Query plus = {{"at", "2026-12-14T03:00:00 01:00"}};
  auto hinted = query_time(plus, "at");
  ASSERT_TRUE(std::holds_alternative<Problem>(hinted));
  EXPECT_NE(std::get<Problem>(hinted).detail.find("%2B"), std::string::npos);
  EXPECT_EQ(std::get<Problem>(query_time(q, "u")).detail.find("%2B"), std::string::npos);
}

TEST(Negotiate, PicksByQualityAndSpecificity) {
  const std::vector<std::string_view> offered = {"application/json", "text/csv"};
  EXPECT_EQ(negotiate("", offered), 0u);
  EXPECT_EQ(negotiate("*/*", offered), 0u);
  EXPECT_EQ(negotiate("text/csv", offered), 1u);
  EXPECT_EQ(negotiate("text/*", offered), 1u);
  EXPECT_EQ(negotiate("application/json, text/csv", offered), 0u);
  EXPECT_EQ(negotiate("text/csv, */*;q=0.1", offered), 1u);
  EXPECT_EQ(negotiate("application/json;q=0.5, text/csv;q=0.9", offered), 1u);
  EXPECT_EQ(negotiate("text/csv;q=0, */*", offered), 0u);
  EXPECT_FALSE(negotiate("image/png", offered));
  EXPECT_FALSE(negotiate("text/csv;q=0", offered));
}

TEST(ETag, StrongAndMatching) {
  const std::string a = strong_etag("body one");
  EXPECT_EQ(a.front(), '"');
  EXPECT_EQ(a.back(), '"');
  EXPECT_EQ(a, strong_etag("body one"));
  EXPECT_NE(a, strong_etag("body two"));
  EXPECT_TRUE(etag_matches(a, a));
  EXPECT_TRUE(etag_matches("\"zzz\", " + a, a));
  EXPECT_TRUE(etag_matches("W/" + a, a));
  EXPECT_TRUE(etag_matches("*", a));
  EXPECT_FALSE(etag_matches("\"zzz\"", a));
  EXPECT_FALSE(etag_matches("", a));
}

}  // namespace
}  // namespace magcal::api

namespace magcal::api {
namespace {

// The streaming JSON reader (samples straight into doubles) must agree bit for bit with the DOM.
TEST(SampleBody, JsonSamplesAreBitExactAndMatchTheDom) {
  std::mt19937_64 rng(99);
  nlohmann::json samples = nlohmann::json::array();
  for (int i = 0; i < 3000; ++i) {
    nlohmann::json row = nlohmann::json::array();
    for (int k = 0; k < 3; ++k) {
      double x;
      do x = std::bit_cast<double>(rng());
      while (!std::isfinite(x));
      if (i % 7 == 0)
        row.push_back(static_cast<int64_t>(rng() >> 12) - (int64_t{1} << 50));  // integers too
      else
        row.push_back(x);
    }
    samples.push_back(row);
  }
  nlohmann::json doc = {
      {"meta", {{"a", {1, {{"b", nullptr}}, "x"}}}}, {"samples", samples}, {"unit", "nT"}};
  const std::string text = doc.dump();
  auto fast = parse_sample_body(BodyKind::json, text, {}, true);
  auto dom = sample_input_from_json(nlohmann::json::parse(text), true, SampleInput{});
  ASSERT_TRUE(std::holds_alternative<SampleInput>(fast)) << std::get<Problem>(fast).detail;
  ASSERT_TRUE(std::holds_alternative<SampleInput>(dom));
  const auto& a = std::get<SampleInput>(fast);
  const auto& b = std::get<SampleInput>(dom);
  ASSERT_EQ(a.samples.size(), 3000u);
  ASSERT_EQ(a.samples.size(), b.samples.size());
  for (std::size_t i = 0; i < a.samples.size(); ++i)
    for (std::size_t k = 0; k < 3; ++k)
      ASSERT_EQ(std::bit_cast<uint64_t>(a.samples[i][k]), std::bit_cast<uint64_t>(b.samples[i][k]))
          << i;
  EXPECT_EQ(a.unit, Unit::nanotesla);
  EXPECT_EQ(a.meta_json, b.meta_json);
  EXPECT_EQ(nlohmann::json::parse(a.meta_json), doc["meta"]);
}

TEST(SampleBody, JsonShapesOfSamples) {
  struct Case {
    const char* body;
    int status;
    const char* slug;
  };
  const Case cases[] = {
      {R"({"samples":[[1,2,3],[4,5]]})", 422, "invalid-samples"},
      {R"({"samples":[[1,2,3],[4,5,6,7]]})", 422, "invalid-samples"},
      {R"({"samples":[[1,2,3],5]})", 422, "invalid-samples"},
      {R"({"samples":[[1,2,3],{"x":1}]})", 422, "invalid-samples"},
      {R"({"samples":[[1,2,[3]]]})", 422, "invalid-samples"},
      {R"({"samples":[[1,true,3]]})", 422, "invalid-samples"},
      {R"({"samples":null})", 400, "malformed-body"},
      {R"({"samples":{}})", 400, "malformed-body"},
      {R"("just a string")", 400, "malformed-body"},
      {R"({"samples":[[1,2,3]]} trailing)", 400, "malformed-body"},
  };
  for (const Case& c : cases) {
    auto r = parse_sample_body(BodyKind::json, c.body, {}, true);
    ASSERT_TRUE(std::holds_alternative<Problem>(r)) << c.body;
    EXPECT_EQ(std::get<Problem>(r).status, c.status) << c.body;
    EXPECT_EQ(std::get<Problem>(r).slug, c.slug) << c.body;
  }
  auto ok =
      parse_sample_body(BodyKind::json, R"({"samples":[],"samples":[[1,2,3],[4,5,6]]})", {}, true);
  ASSERT_TRUE(std::holds_alternative<SampleInput>(ok));
  EXPECT_EQ(std::get<SampleInput>(ok).samples.size(), 2u);
}

// The one selection rule of every route that hands out a calibration: at/policy/temperature_c.
TEST(CalibrationSelector, ParsesAndRefuses) {
  auto plain = parse_calibration_selector({});
  ASSERT_TRUE(std::holds_alternative<CalibrationSelector>(plain));
  EXPECT_TRUE(std::get<CalibrationSelector>(plain).plain());
  auto warm = parse_calibration_selector(
      {{"at", "2026-12-01T10:00:00Z"}, {"policy", "nearest"}, {"temperature_c", "31.5"}});
  ASSERT_TRUE(std::holds_alternative<CalibrationSelector>(warm));
  const CalibrationSelector& s = std::get<CalibrationSelector>(warm);
  EXPECT_FALSE(s.plain());
  EXPECT_EQ(s.policy, storage::TimePolicy::nearest);
  EXPECT_EQ(s.policy_name, "nearest");
  EXPECT_EQ(s.temperature_c, 31.5);
  EXPECT_FALSE(
      std::get<CalibrationSelector>(parse_calibration_selector({{"temperature_c", "20"}})).plain())
      << "a compensated answer is not the cached plain one";
  for (const Query& bad : std::vector<Query>{{{"policy", "before"}},
                                             {{"at", "yesterday"}},
                                             {{"at", "2026-12-01T10:00:00Z"}, {"policy", "later"}},
                                             {{"temperature_c", "warm"}},
                                             {{"temperature_c", "nan"}},
                                             {{"temperature_c", "5000"}}}) {
    auto p = parse_calibration_selector(bad);
    ASSERT_TRUE(std::holds_alternative<Problem>(p)) << bad.begin()->first;
    EXPECT_EQ(std::get<Problem>(p).status, 400);
    EXPECT_EQ(std::get<Problem>(p).slug, "invalid-parameter");
  }
}

}  // namespace
}  // namespace magcal::api
