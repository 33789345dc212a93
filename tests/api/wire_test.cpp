// Unit tests of magcal_wire: calibration document, sample parsers and the CSV row grammar, RFC
// 3339, ids.
#include <gtest/gtest.h>

#include <bit>
#include <cmath>
#include <limits>
#include <random>

#include "magcal/wire.hpp"

namespace magcal::wire {
namespace {

Calibration sample_calibration() {
  Calibration c;
  c.model = Model::full;
  c.requested_model = Model::automatic;
  c.model_reason = "full model identified";
  c.unit = Unit::microtesla;
  c.offset = {12.5, -3.25, 0.1};
  c.soft_iron = {{{1.01, 0.02, -0.01}, {0.02, 0.98, 0.003}, {-0.01, 0.003, 1.0}}};
  c.field_strength = 48.2;
  c.radii = {49.1, 48.0, 47.5};
  c.axes = {{{1, 0, 0}, {0, 1, 0}, {0, 0, 1}}};
  c.rmse = 0.41;
  c.rmse_pct = 0.85;
  c.uncertainty.offset_std = {0.01, 0.02, 0.03};
  c.uncertainty.radii_std = {0.04, 0.05, 0.06};
  c.uncertainty.field_std = 0.01;
  c.uncertainty.offset_cov = {{{1e-4, 0, 0}, {0, 4e-4, 0}, {0, 0, 9e-4}}};
  c.coverage.fraction = 0.93;
  c.coverage.cell_count = 100;
  c.coverage.empty_cells = {3, 17};
  c.coverage.cell_counts = std::vector<int>(100, 3);
  c.coverage.direction_eigenvalues = {0.34, 0.33, 0.33};
  c.samples = 300;
  c.samples_used = 296;
  c.outliers = {12, 13, 14, 15};
  c.iterations = 7;
  c.converged = true;
  c.accepted = false;
  c.reasons = {Reason::insufficient_coverage, Reason::uncertainty_too_high};
  c.notes = {"coverage 93 %"};
  return c;
}

TEST(CalibrationJson, HasEveryContractField) {
  nlohmann::json doc = to_json(sample_calibration());
  for (const char* key :
       {"model",     "requested_model", "model_reason", "unit",     "offset",
        "soft_iron", "field_strength",  "radii",        "axes",     "rmse",
        "rmse_pct",  "uncertainty",     "coverage",     "samples",  "samples_used",
        "outliers",  "iterations",      "converged",    "accepted", "reasons",
        "notes"}) {
    EXPECT_TRUE(doc.contains(key)) << key;
  }
  EXPECT_EQ(doc["model"], "full");
  EXPECT_EQ(doc["requested_model"], "auto");
  EXPECT_EQ(doc["unit"], "uT");
  EXPECT_EQ(doc["coverage"]["cells"], 100);
  EXPECT_EQ(doc["coverage"]["empty_cells"], nlohmann::json::array({3, 17}));
  EXPECT_EQ(doc["reasons"],
            nlohmann::json::array({"insufficient_coverage", "uncertainty_too_high"}));
  EXPECT_EQ(doc["uncertainty"]["offset_cov"][2][2], 9e-4);
}

TEST(CalibrationJson, RoundTripsThroughText) {
  const Calibration in = sample_calibration();
  std::string text = to_json(in).dump();
  std::string error;
  std::optional<Calibration> out = calibration_from_json(nlohmann::json::parse(text), &error);
  ASSERT_TRUE(out) << error;
  EXPECT_EQ(out->model, in.model);
  EXPECT_EQ(out->requested_model, in.requested_model);
  EXPECT_EQ(out->offset, in.offset);
  EXPECT_EQ(out->soft_iron, in.soft_iron);
  EXPECT_EQ(out->field_strength, in.field_strength);
  EXPECT_EQ(out->radii, in.radii);
  EXPECT_EQ(out->uncertainty.offset_cov, in.uncertainty.offset_cov);
  EXPECT_EQ(out->coverage.cell_count, 100);
  EXPECT_EQ(out->coverage.empty_cells, in.coverage.empty_cells);
  EXPECT_EQ(out->outliers, in.outliers);
  EXPECT_EQ(out->reasons, in.reasons);
  EXPECT_EQ(out->notes, in.notes);
  EXPECT_EQ(out->samples, 300u);
  EXPECT_FALSE(out->accepted);
  EXPECT_EQ(to_json(*out), to_json(in));
}

TEST(CalibrationJson, MinimalHandWrittenDocument) {
  auto doc = nlohmann::json::parse(
      R"({"model":"offset","unit":"mG","offset":[1,2,3],"soft_iron":[[1,0,0],[0,1,0],[0,0,1]],"field_strength":500})");
  std::string error;
  auto c = calibration_from_json(doc, &error);
  ASSERT_TRUE(c) << error;
  EXPECT_EQ(c->unit, Unit::milligauss);
  EXPECT_EQ(c->offset, (Vec3{1, 2, 3}));
}

TEST(CalibrationJson, RejectsMalformedDocuments) {
  const char* bad[] = {
      R"([])",
      R"({"unit":"uT","offset":[1,2,3],"soft_iron":[[1,0,0],[0,1,0],[0,0,1]],"field_strength":1})",  // no model
      R"({"model":"auto","unit":"uT","offset":[1,2,3],"soft_iron":[[1,0,0],[0,1,0],[0,0,1]],"field_strength":1})",
      R"({"model":"full","unit":"T","offset":[1,2,3],"soft_iron":[[1,0,0],[0,1,0],[0,0,1]],"field_strength":1})",
      R"({"model":"full","unit":"uT","offset":[1,2],"soft_iron":[[1,0,0],[0,1,0],[0,0,1]],"field_strength":1})",
      R"({"model":"full","unit":"uT","offset":[1,2,"3"],"soft_iron":[[1,0,0],[0,1,0],[0,0,1]],"field_strength":1})",
      R"({"model":"full","unit":"uT","offset":[1,2,3],"soft_iron":[[1,0,0],[0,1,0]],"field_strength":1})",
      R"({"model":"full","unit":"uT","offset":[1,2,3],"soft_iron":[[1,0,0],[0,1,0],[0,0,1]]})",
      R"({"model":"full","unit":"uT","offset":[1,2,3],"soft_iron":[[1,0,0],[0,1,0],[0,0,1]],"field_strength":1,"reasons":["bogus"]})",
      R"({"model":"full","unit":"uT","offset":[1,2,3],"soft_iron":[[1,0,0],[0,1,0],[0,0,1]],"field_strength":1,"outliers":[-1]})",
      R"({"model":"full","unit":"uT","offset":[1,2,3],"soft_iron":[[1,0,0],[0,1,0],[0,0,1]],"field_strength":1,"coverage":[]})",
  };
  for (const char* text : bad) {
    std::string error;
    EXPECT_FALSE(calibration_from_json(nlohmann::json::parse(text), &error)) << text;
    EXPECT_FALSE(error.empty()) << text;
  }
}

TEST(SamplesJson, ParsesAndRefuses) {
  auto ok = samples_from_json(nlohmann::json::parse("[[1,2,3],[-4.5,0,1e-300]]"));
  ASSERT_TRUE(std::holds_alternative<std::vector<Vec3>>(ok));
  EXPECT_EQ(std::get<0>(ok).size(), 2u);
  EXPECT_EQ(std::get<0>(ok)[1][2], 1e-300);

  auto not_array = samples_from_json(nlohmann::json::parse(R"({"a":1})"));
  ASSERT_TRUE(std::holds_alternative<ParseError>(not_array));
  EXPECT_EQ(std::get<ParseError>(not_array).code, ParseErrorCode::malformed);

  for (const char* text : {"[[1,2]]", "[[1,2,3,4]]", R"([[1,"2",3]])", "[[1,null,3]]", "[5]"}) {
    auto r = samples_from_json(nlohmann::json::parse(text));
    ASSERT_TRUE(std::holds_alternative<ParseError>(r)) << text;
    EXPECT_EQ(std::get<ParseError>(r).code, ParseErrorCode::invalid_samples) << text;
  }
  // JSON text cannot spell a non-finite number (nlohmann refuses 1e999 as a parse error), but a
  // document built in code can hold one.
  nlohmann::json with_inf =
      nlohmann::json::array({{1, 2, 3}, {1, 2, std::numeric_limits<double>::infinity()}});
  auto inf = samples_from_json(with_inf);
  ASSERT_TRUE(std::holds_alternative<ParseError>(inf));
  EXPECT_EQ(std::get<ParseError>(inf).code, ParseErrorCode::invalid_samples);
  EXPECT_NE(std::get<ParseError>(inf).detail.find("sample 1"), std::string::npos);
}

TEST(SamplesCsv, HeaderSeparatorsBlankLinesAndCr) {
  auto r = samples_from_csv("x,y,z\r\n1,2,3\r\n\r\n4;5;6\n7\t8\t9\n 10 11  12 \n+1.5e2, -2 ,3\n");
  ASSERT_TRUE(std::holds_alternative<std::vector<Vec3>>(r)) << std::get<ParseError>(r).detail;
  const auto& s = std::get<0>(r);
  ASSERT_EQ(s.size(), 5u);
  EXPECT_EQ(s[0], (Vec3{1, 2, 3}));
  EXPECT_EQ(s[1], (Vec3{4, 5, 6}));
  EXPECT_EQ(s[2], (Vec3{7, 8, 9}));
  EXPECT_EQ(s[3], (Vec3{10, 11, 12}));
  EXPECT_EQ(s[4], (Vec3{150, -2, 3}));
}

TEST(SamplesCsv, EmptyInputGivesNoSamples) {
  auto r = samples_from_csv("");
  ASSERT_TRUE(std::holds_alternative<std::vector<Vec3>>(r));
  EXPECT_TRUE(std::get<0>(r).empty());
  auto header_only = samples_from_csv("x,y,z\n");
  ASSERT_TRUE(std::holds_alternative<std::vector<Vec3>>(header_only));
  EXPECT_TRUE(std::get<0>(header_only).empty());
}

TEST(SamplesCsv, MalformedLinesAreNamed) {
  struct Case {
    const char* text;
    ParseErrorCode code;
    const char* where;
  };
  constexpr ParseErrorCode malformed = ParseErrorCode::malformed;
  constexpr ParseErrorCode invalid = ParseErrorCode::invalid_samples;
  const Case cases[] = {
      {"1,2,3\n4,5\n", malformed, "line 2"},
      {"1,2,3\n4,5,6,7\n", malformed, "line 2"},
      {"1,2,3\n4,,6\n", malformed, "line 2"},
      {"1,2,3\nx,y,z\n", malformed, "line 2"},  // a header is only allowed first
      {"1,2,3\n4,5,6abc\n", malformed, "line 2"},
      {"1,2,3\n4,nan,6\n", invalid, "line 2"},
      {"1,2,3\n4,5,inf\n", invalid, "line 2"},
      {"1,2,3\n4,5,-Infinity\n", invalid, "line 2"},
      {"1,2,3\n4,5,1e400\n", invalid, "line 2"},
      {"a,b\n", malformed, "line 1"},
      // A first line that looks like data is data, never a header.
      {"1e400,2,3\n4,5,6\n", invalid, "line 1"},
      {"nan,nan,nan\n", invalid, "line 1"},
      {"+-1,2,3\n4,5,6\n", malformed, "line 1"},
      {"1,2,3\n+-1,2,3\n", malformed, "line 2"},
      // One kind of separator per line: with a ',' present, a tab does not separate.
      {"1\t2,3\n", malformed, "line 1"},
      {"1,2,3\n1\t2,3\n", malformed, "line 2"},
      {",,\n", malformed, "line 1"},
  };
  for (const Case& c : cases) {
    auto r = samples_from_csv(c.text);
    ASSERT_TRUE(std::holds_alternative<ParseError>(r)) << c.text;
    EXPECT_EQ(std::get<ParseError>(r).code, c.code) << c.text;
    EXPECT_NE(std::get<ParseError>(r).detail.find(c.where), std::string::npos)
        << std::get<ParseError>(r).detail;
  }
}

TEST(SamplesCsv, UnderflowIsNotAnError) {
  auto r = samples_from_csv("1e-400,2,3\n");
  ASSERT_TRUE(std::holds_alternative<std::vector<Vec3>>(r));
  EXPECT_EQ(std::get<0>(r)[0][0], 0.0);
}

TEST(SamplesCsv, RowLimitIsEnforced) {
  auto r = samples_from_csv("1,2,3\n4,5,6\n7,8,9\n", 2);
  ASSERT_TRUE(std::holds_alternative<ParseError>(r));
  EXPECT_EQ(std::get<ParseError>(r).code, ParseErrorCode::too_many_rows);
  EXPECT_TRUE(std::holds_alternative<std::vector<Vec3>>(samples_from_csv("1,2,3\n4,5,6\n", 2)));
}

TEST(SamplesCsv, RoundTripIsBitExact) {
  std::mt19937_64 rng(20261214);
  std::vector<Vec3> samples;
  // Random bit patterns cover every exponent and mantissa shape, not just "nice" decimals.
  while (samples.size() < 5000) {
    Vec3 v;
    for (double& x : v) {
      do x = std::bit_cast<double>(rng());
      while (!std::isfinite(x));
    }
    samples.push_back(v);
  }
  samples.push_back({0.0, -0.0, std::numeric_limits<double>::denorm_min()});
  samples.push_back({std::numeric_limits<double>::max(), -std::numeric_limits<double>::max(), 0.1});
  auto back = samples_from_csv(samples_to_csv(samples));
  ASSERT_TRUE(std::holds_alternative<std::vector<Vec3>>(back)) << std::get<ParseError>(back).detail;
  const auto& out = std::get<0>(back);
  ASSERT_EQ(out.size(), samples.size());
  for (std::size_t i = 0; i < out.size(); ++i)
    for (std::size_t k = 0; k < 3; ++k)
      ASSERT_EQ(std::bit_cast<uint64_t>(out[i][k]), std::bit_cast<uint64_t>(samples[i][k]))
          << i << "," << k;
}

// A 6-column file declares its columns in its first line, exactly mx,my,mz,ax,ay,az (any case):
// the accelerometer's names are checked like the magnetometer's, in their order, since a header
// that names them otherwise says the columns mean something else.
TEST(RecordingCsv, SixColumnsNeedTheirHeaderInOrder) {
  auto r = recording_from_csv("MX,my,mz,ax,AY,az\n1,2,3,4,5,6\n7,8,9,10,11,12\n");
  ASSERT_TRUE(std::holds_alternative<Recording>(r)) << std::get<ParseError>(r).detail;
  const Recording& rec = std::get<Recording>(r);
  ASSERT_EQ(rec.magnetometer.size(), 2u);
  ASSERT_EQ(rec.accel.size(), 2u);
  EXPECT_EQ(rec.magnetometer[1], (Vec3{7, 8, 9}));
  EXPECT_EQ(rec.accel[1], (Vec3{10, 11, 12}));
  for (const char* header : {"mx,my,mz,az,ay,ax", "mx,my,mz,ax,ay,x", "mx,my,mz,gx,gy,gz",
                             "ax,ay,az,mx,my,mz", "x,y,z,ax,ay,az", "1,2,3,4,5,6"}) {
    auto bad = recording_from_csv(std::string(header) + "\n1,2,3,4,5,6\n");
    ASSERT_TRUE(std::holds_alternative<ParseError>(bad)) << header;
    EXPECT_EQ(std::get<ParseError>(bad).code, ParseErrorCode::malformed) << header;
    EXPECT_NE(std::get<ParseError>(bad).detail.find("line 1"), std::string::npos) << header;
  }
}

// The one-pass reading of plain rows is a shortcut only: for every line, the reader with it gives
// the same answer (kind, values bit for bit, error code and text) as the reader without it.
TEST(CsvRowReader, ShortcutChangesNoAnswer) {
  std::vector<std::string> lines = {
      "1,2,3",     "1, 2, 3",    " 1 ,2 ; 3 ", "1;2;3",   "1 2 3",     "1\t2\t3",   "1  2\t 3",
      "1 2,3",     "1,2 3",      "1\t2,3",     "1,2",     "1,2,3,4",   "1 2",       "1 2 3 4",
      "1,,3",      ",2,3",       "1,2,",       "+1,2,3",  "+-1,2,3",   "-1,-2,-3",  ".5,5.,5e1",
      "1e400,0,0", "1e-400,0,0", "nan,1,2",    "inf,1,2", "0x10,1,2",  "1,2,3\r",   "1\r,2,3",
      "x,y,z",     "1,2,3abc",   "1e,2,3",     "-,1,2",   "1 , 2 , 3", "1,\t2,\t3", "--1,2,3"};
  std::mt19937_64 rng(7);
  const char alphabet[] = "0123456789+-.eE,; \tnax";
  for (int i = 0; i < 5000; ++i) {
    std::string line;
    const std::size_t n = rng() % 16;
    for (std::size_t k = 0; k < n; ++k) line += alphabet[rng() % (sizeof alphabet - 1)];
    lines.push_back(line);
  }
  for (const std::string& line : lines) {
    for (bool first : {true, false}) {  // as the first content line (header rule) and later
      CsvRowReader with, without(magnetometer_columns(), /*plain_row_shortcut=*/false);
      Vec3 a{}, b{};
      if (!first) {
        with.next("0,0,0", a);
        without.next("0,0,0", b);
      }
      const auto kind_with = with.next(line, a);
      const auto kind_without = without.next(line, b);
      ASSERT_EQ(kind_with, kind_without) << "'" << line << "'";
      if (kind_with == CsvRowReader::Line::row) {
        for (std::size_t k = 0; k < 3; ++k)
          ASSERT_EQ(std::bit_cast<uint64_t>(a[k]), std::bit_cast<uint64_t>(b[k])) << line;
      }
      if (kind_with == CsvRowReader::Line::error) {
        EXPECT_EQ(with.error().code, without.error().code) << line;
        EXPECT_EQ(with.error().detail, without.error().detail) << line;
      }
    }
  }
}

TEST(Rfc3339, ParsesOffsetsAndFractions) {
  EXPECT_EQ(parse_rfc3339("1970-01-01T00:00:00Z"), 0);
  EXPECT_EQ(parse_rfc3339("1970-01-01T00:00:01.5Z"), 1'500'000);
  EXPECT_EQ(parse_rfc3339("1970-01-01T01:00:00+01:00"), 0);
  EXPECT_EQ(parse_rfc3339("1969-12-31T19:00:00-05:00"), 0);
  EXPECT_EQ(parse_rfc3339("2026-12-14T03:00:00Z"), int64_t{1797217200} * 1'000'000);
  EXPECT_EQ(parse_rfc3339("2026-12-14t03:00:00.123456z"), int64_t{1797217200} * 1'000'000 + 123456);
  EXPECT_EQ(parse_rfc3339("2026-12-14T03:00:00.1234569Z"),
            int64_t{1797217200} * 1'000'000 + 123456);  // truncated
  EXPECT_EQ(parse_rfc3339("2000-02-29T00:00:00Z"), int64_t{951782400} * 1'000'000);
  EXPECT_EQ(parse_rfc3339("1960-01-01T00:00:00Z"), int64_t{-315619200} * 1'000'000);
}

TEST(Rfc3339, RefusesAnythingLoose) {
  for (const char* text : {"",
                           "2026-12-14",
                           "2026-12-14T03:00:00",
                           "2026-12-14 03:00:00Z",
                           "2026-12-14T03:00Z",
                           "2026-13-01T00:00:00Z",
                           "2026-00-01T00:00:00Z",
                           "2026-02-29T00:00:00Z",
                           "1900-02-29T00:00:00Z",
                           "2026-04-31T00:00:00Z",
                           "2026-12-14T24:00:00Z",
                           "2026-12-14T03:60:00Z",
                           "2026-12-14T03:00:61Z",
                           "2026-12-14T03:00:00.Z",
                           "2026-12-14T03:00:00+0100",
                           "2026-12-14T03:00:00+24:00",
                           "2026-12-14T03:00:00Zjunk",
                           "2026-1-14T03:00:00Z",
                           "+2026-12-14T03:00:00Z",
                           "2026-12-14T03:00:00 Z"}) {
    EXPECT_FALSE(parse_rfc3339(text)) << text;
  }
}

TEST(Rfc3339, FormatsAndRoundTrips) {
  EXPECT_EQ(format_rfc3339(0), "1970-01-01T00:00:00Z");
  EXPECT_EQ(format_rfc3339(1'500'000), "1970-01-01T00:00:01.500000Z");
  EXPECT_EQ(format_rfc3339(-1), "1969-12-31T23:59:59.999999Z");
  EXPECT_EQ(format_rfc3339(int64_t{1797217200} * 1'000'000), "2026-12-14T03:00:00Z");
  std::mt19937_64 rng(7);
  std::uniform_int_distribution<int64_t> dist(int64_t{-2'000'000'000} * 1'000'000,
                                              int64_t{30'000'000'000} * 1'000'000);
  for (int i = 0; i < 2000; ++i) {
    const int64_t t = dist(rng);
    EXPECT_EQ(parse_rfc3339(format_rfc3339(t)), t) << t;
  }
}

TEST(ValidId, Alphabet) {
  EXPECT_TRUE(valid_id("imu-07"));
  EXPECT_TRUE(valid_id("A.b_c:d-9"));
  EXPECT_TRUE(valid_id(std::string(64, 'x')));
  EXPECT_FALSE(valid_id(""));
  EXPECT_FALSE(valid_id(std::string(65, 'x')));
  // All-dots ids would be removed or rewritten by path normalisation; a dot among others is fine.
  EXPECT_FALSE(valid_id("."));
  EXPECT_FALSE(valid_id(".."));
  EXPECT_FALSE(valid_id("..."));
  EXPECT_FALSE(valid_id(std::string(64, '.')));
  EXPECT_TRUE(valid_id(".a"));
  EXPECT_TRUE(valid_id("..a.."));
  for (const char* bad : {"imu 07", "imu/07", "imu%07", "ü", "a\nb", "a\"b", "a,b"})
    EXPECT_FALSE(valid_id(bad)) << bad;
}

// Header text: printable ASCII stays readable, everything else (UTF-8, controls, '%', ',') is
// escaped so a header cannot be split or ended early.
TEST(HeaderText, EscapesWhatAHeaderCannotCarry) {
  const std::string sentence =
      "soft iron (3\xC3\x97"
      "3 matrix), 2.2\xC2\xB0 lost: 100%\r\nX: y";
  const std::string encoded = encode_header_text(sentence);
  for (char c : encoded) EXPECT_TRUE(c >= 0x20 && c < 0x7f && c != ',') << encoded;
  EXPECT_EQ(encoded.find("\r"), std::string::npos);
  EXPECT_NE(encoded.find("soft iron (3%C3%973 matrix)%2C 2.2%C2%B0 lost: 100%25%0D%0AX: y"),
            std::string::npos)
      << encoded;
}

}  // namespace
}  // namespace magcal::wire
