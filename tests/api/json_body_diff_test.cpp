// json_body_diff_test.cpp — the fast JSON body reader against the exact path, byte for byte.
//
// parse_sample_body reads JSON bodies with a fast one-pass reader (requests.cpp) and hands every
// body it declines to the exact path: parse_json_body (nlohmann DOM, depth guard) followed by
// sample_input_from_json. The contract is that the two never disagree: for every body, the answer
// of parse_sample_body — and of the fast reader whenever it answers at all — equals the exact
// path's answer: the same problem (status, slug, detail) or the same input (every sample bit for
// bit, unit, model, reference_field, recorded_at, temperature_c, meta text).
//
// Bodies: hand-written edge cases (number grammar and rounding boundaries, -0, subnormals,
// overflow, duplicate and escaped names, BOM, whitespace, UTF-8, nesting around the depth limit,
// the sample-count limit), then seeded generated bodies (random number spellings, member orders,
// whitespace, meta documents) and seeded mutations of them (truncation, byte replacement,
// deletion). The test also counts how often the fast reader answered: a reader that declined
// everything would agree trivially, so ordinary bodies must be read by it.
#include <gtest/gtest.h>

#include <bit>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <random>
#include <string>
#include <vector>

#include "magcal/api/requests.hpp"

namespace magcal::api {
namespace {

using nlohmann::json;
using Result = std::variant<SampleInput, Problem>;

// The exact path: what every JSON body got before the fast reader existed.
Result exact(std::string_view body, bool batch_fields) {
  auto doc = parse_json_body(body);
  if (auto* p = std::get_if<Problem>(&doc)) return *p;
  return sample_input_from_json(std::get<json>(doc), batch_fields, SampleInput{});
}

std::string show(std::string_view body) {
  std::string out;
  for (unsigned char c : body.substr(0, 300)) {
    if (c >= 0x20 && c < 0x7f)
      out += static_cast<char>(c);
    else {
      char buf[8];
      std::snprintf(buf, sizeof buf, "\\x%02x", c);
      out += buf;
    }
  }
  if (body.size() > 300) out += "…(" + std::to_string(body.size()) + " bytes)";
  return out;
}

bool same_bits(const std::optional<double>& a, const std::optional<double>& b) {
  return a.has_value() == b.has_value() &&
         (!a || std::bit_cast<uint64_t>(*a) == std::bit_cast<uint64_t>(*b));
}

::testing::AssertionResult same(const Result& got, const Result& want) {
  if (got.index() != want.index()) {
    const Result& p = std::holds_alternative<Problem>(got) ? got : want;
    return ::testing::AssertionFailure()
           << (std::holds_alternative<Problem>(got) ? "got a problem" : "got an input")
           << ", exact path the other; problem: " << std::get<Problem>(p).slug << " / "
           << std::get<Problem>(p).detail;
  }
  if (const auto* g = std::get_if<Problem>(&got)) {
    const auto& w = std::get<Problem>(want);
    if (g->status != w.status || g->slug != w.slug || g->detail != w.detail)
      return ::testing::AssertionFailure()
             << "problem " << g->status << " " << g->slug << " '" << g->detail << "' vs exact "
             << w.status << " " << w.slug << " '" << w.detail << "'";
    return ::testing::AssertionSuccess();
  }
  const auto& g = std::get<SampleInput>(got);
  const auto& w = std::get<SampleInput>(want);
  if (g.samples.size() != w.samples.size())
    return ::testing::AssertionFailure()
           << g.samples.size() << " samples vs exact " << w.samples.size();
  for (std::size_t i = 0; i < g.samples.size(); ++i)
    for (std::size_t k = 0; k < 3; ++k)
      if (std::bit_cast<uint64_t>(g.samples[i][k]) != std::bit_cast<uint64_t>(w.samples[i][k]))
        return ::testing::AssertionFailure() << "sample " << i << " axis " << k << ": "
                                             << g.samples[i][k] << " vs exact " << w.samples[i][k];
  if (g.accel.size() != w.accel.size())
    return ::testing::AssertionFailure()
           << g.accel.size() << " accel rows vs exact " << w.accel.size();
  for (std::size_t i = 0; i < g.accel.size(); ++i)
    for (std::size_t k = 0; k < 3; ++k)
      if (std::bit_cast<uint64_t>(g.accel[i][k]) != std::bit_cast<uint64_t>(w.accel[i][k]))
        return ::testing::AssertionFailure() << "accel row " << i << " axis " << k << ": "
                                             << g.accel[i][k] << " vs exact " << w.accel[i][k];
  if (g.accel_convention != w.accel_convention)
    return ::testing::AssertionFailure() << "accel_convention differs";
  if (g.unit != w.unit || g.model != w.model || !same_bits(g.reference_field, w.reference_field) ||
      g.recorded_at_us != w.recorded_at_us || !same_bits(g.temperature_c, w.temperature_c) ||
      g.meta_json != w.meta_json || g.kind != w.kind)
    return ::testing::AssertionFailure()
           << "fields differ (meta " << g.meta_json << " vs " << w.meta_json << ")";
  return ::testing::AssertionSuccess();
}

// Checks one body both ways (plain fit and batch upload). Returns whether the fast reader answered.
bool check(std::string_view body) {
  bool fast_answered = false;
  for (bool batch_fields : {false, true}) {
    const Result want = exact(body, batch_fields);
    EXPECT_TRUE(same(parse_sample_body(BodyKind::json, body, {}, batch_fields), want))
        << "batch_fields=" << batch_fields << " body: " << show(body);
    if (auto fast = parse_json_sample_body_fast(body, batch_fields)) {
      fast_answered = true;
      EXPECT_TRUE(same(*fast, want))
          << "fast reader, batch_fields=" << batch_fields << " body: " << show(body);
    }
  }
  return fast_answered;
}

std::string with_samples(const std::string& rows, const std::string& rest = "") {
  return R"({"samples":[)" + rows + "]" + rest + "}";
}

// Number spellings at the edges of the JSON grammar and of double rounding.
const std::vector<std::string> kNumberEdges = {
    "0", "-0", "0.0", "-0.0", "0e0", "-0e-0", "0E+5", "-0.000e12", "1", "-1", "1.5", "-1.5e-3",
    "1E2", "1e+2", "5e-324", "4.9406564584124654e-324", "2.4703282292062328e-324",
    "2.4703282292062327e-324", "3e-324", "2e-324", "1e-400", "1e-320", "2.2250738585072011e-308",
    "2.2250738585072014e-308", "1.7976931348623157e308", "1.7976931348623158e308",
    "1.7976931348623159e308", "1e308", "1e309", "1e999", "-1e999", "9007199254740992",
    "9007199254740993", "-9007199254740993", "9223372036854775807", "9223372036854775808",
    "-9223372036854775808", "-9223372036854775809", "18446744073709551615", "18446744073709551616",
    "123456789012345678901234567890", "-123456789012345678901234567890e-10", "0.1",
    "0.30000000000000004", "12.345678901234567", "-25.000000000000004", "1" + std::string(400, '0'),
    "0." + std::string(600, '3') + "1", "1" + std::string(310, '0') + ".5",
    // Not JSON numbers (each must get the exact path's answer).
    "01", "-01", "00", "1.", ".5", "-.5", "+1", "1e", "1e+", "1e-", "--1", "-", "1.e5", "1.5e5.2",
    "0x10", "NaN", "nan", "Infinity", "-Infinity", "inf", "1_000", "1,5", "1 2", "١", "true",
    "false", "null", "\"1\"", "[1]", "{}", "1e5x", "0.5.5"};

TEST(JsonBodyDiff, NumberEdgesInEveryAxis) {
  int answered = 0;
  for (const std::string& n : kNumberEdges) {
    answered += check(with_samples("[" + n + ",2,3]"));
    answered += check(with_samples("[1,2,3],[1," + n + ",3]"));
    answered += check(with_samples("[1,2," + n + "]"));
    answered += check(with_samples("[1,2,3]", R"(,"reference_field":)" + n));
    answered += check(with_samples("[1,2,3]", R"(,"temperature_c":)" + n));
  }
  EXPECT_GT(answered, 100) << "the fast reader must read ordinary numbers";
}

// a + b, appended (GCC 12 warns falsely, -Wrestrict, on "literal" + std::string temporaries).
std::string cat(std::string_view a, std::string_view b) {
  std::string out(a);
  return out.append(b);
}

TEST(JsonBodyDiff, HandWrittenBodies) {
  const std::string row = "[1.5,-2.25,3e1]";
  const std::vector<std::string> bodies = {
      "",
      " ",
      "{",
      "}",
      "{}",
      "[]",
      "null",
      "5",
      "\"x\"",
      "[[1,2,3]]",
      "{\"samples\":[]}",
      "{\"samples\" : [ ] }",
      with_samples(row),
      cat(cat(" \t\r\n", with_samples(row)), " \t\r\n"),
      cat("\xEF\xBB\xBF", with_samples(row)),
      with_samples(row) + "\xEF\xBB\xBF",
      with_samples(row) + " x",
      with_samples(row) + "}",
      with_samples(row) + ",",
      with_samples(row) + "\f",
      cat("\f", with_samples(row)),
      with_samples(row).insert(1, "\xC2\xA0"),
      with_samples(row) + std::string(1, '\0'),
      cat(std::string(1, '\0'), with_samples(row)),
      R"({ "samples" : [ [ 1 , 2 , 3 ] , [4,5,6] ] , "unit" : "nT" })",
      "{\n  \"samples\": [\n    [\n      1,\n      2,\n      3\n    ]\n  ]\n}",
      R"({"samples":[[1,2,3],]})",
      R"({"samples":[,[1,2,3]]})",
      R"({"samples":[[1,2,3][4,5,6]]})",
      R"({"samples":[[1,2,3]],})",
      R"({,"samples":[[1,2,3]]})",
      R"({"samples":[[1,2,3]] "unit":"uT"})",
      R"({"samples":[[1,2,3]],"unit":"uT",})",
      R"({"samples"[[1,2,3]]})",
      R"({samples:[[1,2,3]]})",
      R"({'samples':[[1,2,3]]})",
      R"({"samples":[[1,2,3]]]})",
      R"({"samples":[[1,2,3]})",
      R"({"samples":[[1,2,3)",
      R"({"samples":[[1,2,3]],"samples":[[4,5,6]]})",
      R"({"samples":[[1,2,3]],"samples":5})",
      R"({"samples":5,"samples":[[1,2,3]]})",
      R"({"samples":[],"samples":[[1,2,3],[4,5,6]]})",
      R"({"samples":[[1,2,3]],"unit":"uT","unit":"nT"})",
      R"({"samples":[[1,2,3]],"unit":"T","unit":"nT"})",
      R"({"sam\u0070les":[[1,2,3]]})",
      R"({"samples":[[1,2,3]],"\u0075nit":"nT"})",
      R"({"samples":[[1,2,3]],"unit":"n\u0054"})",
      R"({"samples":[[1,2,3]],"ünit":"nT"})",
      R"({"samples":[[1,2,3]],"un\"it":"nT"})",
      "{\"samples\":[[1,2,3]],\"u\x01nit\":\"nT\"}",
      R"({"samples":null})",
      R"({"samples":{}})",
      R"({"samples":"1,2,3"})",
      R"({"samples":[null]})",
      R"({"samples":[[1,2]]})",
      R"({"samples":[[1,2,3,4]]})",
      R"({"samples":[[]]})",
      R"({"samples":[[[1,2,3]]]})",
      R"({"samples":[[1,2,[3]]]})",
      R"({"samples":[[1,true,3]]})",
      R"({"samples":[[1,null,3]]})",
      R"({"samples":[["1",2,3]]})",
      R"({"samples":[[1,2,{}]]})",
      R"({"samples":[[1,2,3],5]})",
      R"({"samples":[[1,2,3],{"x":1}]})",
      R"({"samples":[[1,2,"3"]],"unit":5})",
      R"({"samples":[[1,2]],"unit":5})",
      R"({"samples":[[1,2,1e999]],"unit":5})",
      R"({"unit":"uT"})",
      R"({"unit":5})",
      R"({"samples":[[1,2,3]],"unit":null,"model":null,"reference_field":null,"recorded_at":null,"temperature_c":null,"meta":null})",
      R"({"samples":[[1,2,3]],"unit":"G","model":"full","reference_field":0.5,"recorded_at":"2026-12-14T03:00:00.123456Z","temperature_c":-40,"meta":{"rig":"a","n":[1,2,{"x":null}]}})",
      R"({"samples":[[1,2,3]],"unit":"furlongs"})",
      R"({"samples":[[1,2,3]],"unit":["uT"]})",
      R"({"samples":[[1,2,3]],"model":"spline"})",
      R"({"samples":[[1,2,3]],"model":1})",
      R"({"samples":[[1,2,3]],"reference_field":0})",
      R"({"samples":[[1,2,3]],"reference_field":-0.0})",
      R"({"samples":[[1,2,3]],"reference_field":true})",
      R"({"samples":[[1,2,3]],"reference_field":"50"})",
      R"({"samples":[[1,2,3]],"recorded_at":"2026-02-30T00:00:00Z"})",
      R"({"samples":[[1,2,3]],"recorded_at":1})",
      R"({"samples":[[1,2,3]],"temperature_c":1000})",
      R"({"samples":[[1,2,3]],"temperature_c":1000.0000000000001})",
      R"({"samples":[[1,2,3]],"temperature_c":[]})",
      R"({"samples":[[1,2,3]],"meta":[]})",
      R"({"samples":[[1,2,3]],"meta":"x"})",
      R"({"samples":[[1,2,3]],"meta":{}})",
      R"({"samples":[[1,2,3]],"meta":{"a":1,"a":2}})",
      R"({"samples":[[1,2,3]],"meta":{"b":1,"a":2}})",
      R"({"samples":[[1,2,3]],"meta":{"s":"é 漢字 😀 \u00e9 \ud83d\ude00 \" \\ \/ \b\f\n\r\t"}})",
      R"({"samples":[[1,2,3]],"meta":{"s":"\ud800"}})",
      R"({"samples":[[1,2,3]],"meta":{"s":"\udc00\ud800"}})",
      R"({"samples":[[1,2,3]],"meta":{"s":"\x"}})",
      R"({"samples":[[1,2,3]],"meta":{"s":"\u12"}})",
      "{\"samples\":[[1,2,3]],\"meta\":{\"s\":\"\xff\"}}",
      "{\"samples\":[[1,2,3]],\"meta\":{\"s\":\"\xC3\"}}",
      "{\"samples\":[[1,2,3]],\"meta\":{\"s\":\"\xED\xA0\x80\"}}",
      "{\"samples\":[[1,2,3]],\"meta\":{\"s\":\"a\nb\"}}",
      "{\"samples\":[[1,2,3]],\"meta\":{\"s\":\"a\x7f"
      "b\"}}",
      R"({"samples":[[1,2,3]],"meta":{"s":"]}"}})",
      R"({"samples":[[1,2,3]],"meta":{"s":"\\"}})",
      R"({"samples":[[1,2,3]],"meta":{"s":"\\\""}})",
      R"({"samples":[[1,2,3]],"meta":{"a":[}]})",
      R"({"samples":[[1,2,3]],"meta":{"a":1]})",
      R"({"samples":[[1,2,3]],"meta":{"a":1})",
      R"({"samples":[[1,2,3]],"meta":{"a":1}}})",
      R"({"samples":[[1,2,3]],"extra":tru})",
      R"({"samples":[[1,2,3]],"extra":truee})",
      R"({"samples":[[1,2,3]],"extra":true})",
      R"({"samples":[[1,2,3]],"extra":-})",
      R"({"samples":[[1,2,3]],"extra":01})",
      R"({"samples":[[1,2,3]],"extra":1e999})",
      R"({"samples":[[1,2,3]],"extra":"\u0000"})",
      R"({"samples":[[1,2,3]],"extra":})",
      "{\"samples\":[[1,2,3]],\"extra\":\xEF\xBB\xBF"
      "5}",
      "{\"samples\":[[1,2,3]],\"extra\":\xEF\xBB\xBF{}}",
      R"({"samples":[[1,2,3]],"extra":{"deep":[[[[[[[[[[1]]]]]]]]]]}})",
      R"({"samples":[[1,2,3]],"":1})",
      R"({"":1,"samples":[[1,2,3]]})",
      R"({"samples":[[1,2,3]],"samples ":1})"};
  int answered = 0;
  for (const std::string& b : bodies) answered += check(b);
  EXPECT_GT(answered, 30) << "the fast reader must read ordinary bodies";
}

// Nesting around the depth limit, in meta (objects and arrays, empty or holding a value) and in
// samples rows.
TEST(JsonBodyDiff, NestingAroundTheDepthLimit) {
  for (int d = 1; d <= kMaxJsonDepth + 4; ++d) {
    const std::string arrays = std::string(static_cast<std::size_t>(d), '[');
    const std::string closes = std::string(static_cast<std::size_t>(d), ']');
    check(with_samples("[1,2,3]", R"(,"meta":{"a":)" + arrays + closes + "}"));
    check(with_samples("[1,2,3]", R"(,"meta":{"a":)" + arrays + "1" + closes + "}"));
    check(with_samples("[1,2,3]", R"(,"extra":)" + arrays + "\"s\"" + closes));
    std::string objects;
    for (int i = 0; i < d; ++i) objects += R"({"k":)";
    objects += "0";
    for (int i = 0; i < d; ++i) objects += "}";
    check(with_samples("[1,2,3]", R"(,"meta":)" + objects));
    check(R"({"meta":)" + objects + R"(,"samples":[[1,2,3]]})");
    check(with_samples(arrays + "1,2,3" + closes));
  }
  // Far too deep: refused without recursion (the exact path's depth problem).
  const std::string deep(100000, '[');
  check(with_samples("[1,2,3]", R"(,"meta":)" + deep + std::string(100000, ']')));
  check(with_samples("[1,2,3]", R"(,"meta":)" + deep));
}

std::string rows_text(std::size_t n, const char* row) {
  std::string out;
  out.reserve(n * (std::strlen(row) + 1));
  for (std::size_t i = 0; i < n; ++i) {
    if (i) out += ',';
    out += row;
  }
  return out;
}

TEST(JsonBodyDiff, SampleCountLimit) {
  EXPECT_TRUE(check(with_samples(rows_text(kMaxSamplesPerBatch, "[1,2,3]"))));
  EXPECT_TRUE(check(with_samples(rows_text(kMaxSamplesPerBatch + 1, "[1,2,3]"))));  // 413 from both
  check(
      with_samples(rows_text(kMaxSamplesPerBatch + 1, "[1,2,3]"), R"(,"unit":"T")"));  // unit first
  check(with_samples(rows_text(kMaxSamplesPerBatch + 1, "[1,2,3]") + ",[1,2]"));       // 413 first
  check(with_samples(rows_text(kMaxSamplesPerBatch + 1, "[1,2,3]") + ",[1,2,"));  // syntax first
}

// ---- Generated bodies --------------------------------------------------------------------------

class BodyGen {
 public:
  explicit BodyGen(uint64_t seed) : rng_(seed) {}

  std::size_t below(std::size_t n) {
    return std::uniform_int_distribution<std::size_t>(0, n - 1)(rng_);
  }
  bool chance(double p) { return std::bernoulli_distribution(p)(rng_); }

  std::string space() {
    static const char* kSpaces[] = {"", "", "", " ", "\n", "\t", "\r\n", "  ", " \t\n "};
    if (chance(0.0005)) return chance(0.5) ? "\f" : "\v";  // not JSON whitespace
    return kSpaces[below(std::size(kSpaces))];
  }

  std::string number() {
    char buf[64];
    if (chance(0.004)) return kNumberEdges[below(kNumberEdges.size())];
    const std::size_t kind = 1 + below(9);
    if (kind <= 3) {  // a field-like value, as clients render it (shortest round trip)
      return json(std::normal_distribution<double>(0.0, 60.0)(rng_)).dump();
    }
    double x;
    do x = std::bit_cast<double>(rng_());
    while (!std::isfinite(x));
    switch (kind) {
      case 4: std::snprintf(buf, sizeof buf, "%.17g", x); return buf;
      case 5: std::snprintf(buf, sizeof buf, "%.*e", static_cast<int>(below(20)), x); return buf;
      case 6:
        std::snprintf(buf, sizeof buf, "%.*f", static_cast<int>(below(12)), std::fmod(x, 1e6));
        return buf;
      case 7: return std::to_string(static_cast<int64_t>(rng_()) >> below(64));
      case 8: return std::to_string(rng_() >> below(64));
      default: {
        std::snprintf(buf, sizeof buf, "%.17g", x);
        std::string s = buf;
        if (chance(0.5)) {  // upper-case exponent / explicit '+'
          for (char& c : s)
            if (c == 'e') c = 'E';
        }
        return s;
      }
    }
  }

  std::string row() {
    if (chance(0.002)) {  // a wrong shape
      static const char* kBad[] = {"[1,2]", "[1,2,3,4]",   "[]",        "5",
                                   "null",  "[1,\"2\",3]", "[1,[2],3]", "{}"};
      return kBad[below(std::size(kBad))];
    }
    std::string out = "[";
    for (int k = 0; k < 3; ++k) {
      if (k) out += ',';
      out += space();
      out += number();
      out += space();
    }
    return out += ']';
  }

  std::string string_text() {
    static const char* kStrings[] = {"\"rig-a\"",
                                     "\"\"",
                                     "\"é 漢字 😀\"",
                                     "\"\\u00e9\\ud83d\\ude00\"",
                                     "\"tab\\tquote\\\" slash\\\\\"",
                                     "\"]}{[,:\"",
                                     "\"\\ud800\"",
                                     "\"\xff\""};
    return chance(0.97) ? kStrings[below(6)] : kStrings[below(std::size(kStrings))];
  }

  std::string value(int depth) {
    const std::size_t kind = below(depth > 3 ? 4 : 6);
    switch (kind) {
      case 0: return number();
      case 1: return string_text();
      case 2: return chance(0.5) ? "true" : chance(0.5) ? "false" : "null";
      case 3: return chance(0.5) ? "[]" : "{}";
      case 4: {
        std::string out = "[";
        for (std::size_t i = 0, n = below(4); i < n; ++i) {
          if (i) out += ',';
          out += space();
          out += value(depth + 1);
          out += space();
        }
        return out + "]";
      }
      default: {
        std::string out = "{";
        for (std::size_t i = 0, n = below(4); i < n; ++i) {
          static const char* kKeys[] = {"\"a\"", "\"b\"", "\"a\"", "\"é\"", "\"k\\n\""};
          if (i) out += ',';
          out += space();
          out += kKeys[below(std::size(kKeys))];
          out += space();
          out += ':';
          out += space();
          out += value(depth + 1);
        }
        return out + "}";
      }
    }
  }

  std::string member_value(const std::string& name) {
    if (chance(0.05)) return value(1);  // any type at all
    if (name == "unit") {
      static const char* k[] = {"\"uT\"",     "\"nT\"", "\"mG\"", "\"G\"",
                                "\"counts\"", "\"T\"",  "null"};
      return k[below(std::size(k))];
    }
    if (name == "model") {
      static const char* k[] = {"\"auto\"", "\"offset\"",  "\"diagonal\"",
                                "\"full\"", "\"quadric\"", "null"};
      return k[below(std::size(k))];
    }
    if (name == "reference_field" || name == "temperature_c")
      return chance(0.8) ? json(double(below(200))).dump() : number();
    if (name == "recorded_at") {
      static const char* k[] = {"\"2026-12-14T03:00:00Z\"", "\"2026-12-14T03:00:00.5+01:00\"",
                                "\"yesterday\"", "12"};
      return k[below(std::size(k))];
    }
    if (name == "meta") return chance(0.9) ? "{" + space() + "\"rig\":" + value(2) + "}" : value(1);
    return value(1);
  }

  std::string body() {
    static const char* kNames[] = {"unit",          "model", "reference_field", "recorded_at",
                                   "temperature_c", "meta",  "extra",           "samples"};
    std::vector<std::string> names = {"samples"};
    for (std::size_t i = 0; i < 7; ++i)
      if (chance(0.4)) names.push_back(kNames[i]);
    if (chance(0.03)) names.push_back(kNames[below(std::size(kNames))]);  // a duplicate
    if (chance(0.01)) names.erase(names.begin());                         // no samples
    std::shuffle(names.begin(), names.end(), rng_);
    std::string out = space() + "{";
    for (std::size_t i = 0; i < names.size(); ++i) {
      if (i) out += ',';
      out += space();
      out += '"' + names[i] + '"';
      out += space();
      out += ':';
      out += space();
      if (names[i] == "samples") {
        out += "[";
        for (std::size_t r = 0, n = below(40); r < n; ++r) {
          if (r) out += ',';
          out += space();
          out += row();
          out += space();
        }
        out += "]";
      } else {
        out += member_value(names[i]);
      }
      out += space();
    }
    return out + "}" + space();
  }

  // One random corruption: truncation, a replaced byte or a deleted byte.
  std::string mutate(std::string b) {
    if (b.empty()) return b;
    static const char kBytes[] = "{}[],:\"\\ -+.eE0123456789tfnu\x00\xff\x01";
    const std::size_t at = below(b.size());
    switch (below(3)) {
      case 0: return b.substr(0, at);
      case 1: b[at] = kBytes[below(sizeof kBytes - 1)]; return b;
      default: return b.erase(at, 1);
    }
  }

 private:
  std::mt19937_64 rng_;
};

// MAGCAL_DIFF_SEED / MAGCAL_DIFF_BODIES override the seed and count for a longer soak by hand.
uint64_t env_or(const char* name, uint64_t fallback) {
  const char* v = std::getenv(name);
  return v && *v ? std::strtoull(v, nullptr, 10) : fallback;
}

TEST(JsonBodyDiff, GeneratedBodiesAndMutations) {
  BodyGen gen(env_or("MAGCAL_DIFF_SEED", 20261214));
  const int kBodies = static_cast<int>(env_or("MAGCAL_DIFF_BODIES", 3000));
  int answered = 0;
  for (int i = 0; i < kBodies; ++i) {
    const std::string body = gen.body();
    answered += check(body);
    check(gen.mutate(body));
  }
  // Most generated bodies are ordinary (edge numbers, wrong shapes and odd members are a few
  // percent each): if the fast reader answered fewer than half, it is declining normal input.
  EXPECT_GT(answered, kBodies / 2);
  RecordProperty("fast_reader_answered", answered);
}

// The bodies real clients send (nlohmann dump of a recording, compact and pretty) go the fast way.
TEST(JsonBodyDiff, ClientBodiesTakeTheFastReader) {
  std::mt19937_64 rng(7);
  std::normal_distribution<double> gauss(0.0, 30.0);
  json samples = json::array();
  for (int i = 0; i < 1000; ++i) samples.push_back({gauss(rng), gauss(rng), gauss(rng)});
  const json doc = {{"samples", samples},    {"unit", "uT"},
                    {"model", "auto"},       {"recorded_at", "2026-12-14T03:00:00Z"},
                    {"temperature_c", 21.5}, {"meta", {{"rig", "bench-2"}, {"operator", "Zoë"}}}};
  EXPECT_TRUE(check(doc.dump()));
  EXPECT_TRUE(check(doc.dump(2)));
  EXPECT_TRUE(check(doc.dump(-1, ' ', /*ensure_ascii=*/true)));
}

// "accel": one row per sample, read alike by both paths (bit for bit, with the convention), and
// refused alike when the rows are not one per sample: 422 invalid-samples, an empty array
// included (a mismatch, not "no accelerometer"). Each body is also spelt with an escaped member
// name, which the fast reader declines, and the exact path is asked directly: its own check is
// the one every declined body gets.
TEST(JsonBodyDiff, AccelRowsAreReadAndCheckedAlike) {
  const std::string samples = R"("samples":[[1,2,3],[4,5,6]])";
  const std::string parallel = "[[0,0,9.80665],[0.5,-0.25,9.75]]";
  int answered = 0;
  for (const char* name : {"accel", "\\u0061ccel"}) {
    for (const std::string& rows : {parallel, std::string("[[0,0,9.8]]"), std::string("[]"),
                                    std::string("[[0,0,9.8],[0,0,9.8],[0,0,9.8]]")}) {
      std::string body = "{";
      body.append(samples).append(",\"").append(name).append("\":").append(rows);
      body.append(R"(,"accel_convention":"gravity"})");
      answered += check(body);
      for (const Result& r :
           {parse_sample_body(BodyKind::json, body, {}, true), exact(body, true)}) {
        if (rows == parallel) {
          ASSERT_TRUE(std::holds_alternative<SampleInput>(r))
              << show(body) << ": " << std::get<Problem>(r).detail;
          EXPECT_EQ(std::get<SampleInput>(r).accel.size(), 2u) << show(body);
          EXPECT_EQ(std::get<SampleInput>(r).accel_convention, AccelConvention::gravity);
        } else {
          ASSERT_TRUE(std::holds_alternative<Problem>(r)) << show(body);
          EXPECT_EQ(std::get<Problem>(r).status, 422) << show(body);
          EXPECT_EQ(std::get<Problem>(r).slug, "invalid-samples") << show(body);
        }
      }
    }
  }
  EXPECT_GE(answered, 4) << "the fast reader must read the plainly spelt bodies";
}

}  // namespace
}  // namespace magcal::api
