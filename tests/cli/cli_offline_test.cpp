// cli_offline_test.cpp — the real `magcal` binary without a server: offline fit, apply with a
// calibration file, usage errors, --help, unreachable server. Seeded simulator recordings with
// known ground truth.
#include "cli_support.hpp"

namespace magcal::clitest {
namespace {

// Tolerances (simulator: noise σₙ = 0.4 µT per axis, N = 600 uniformly distributed directions).
// A least-squares ellipsoid fit estimates the centre from the radial residuals; for uniform
// directions the information per axis is N/3 samples' worth, so σ(b) ≈ σₙ·sqrt(3/N) = 0.028 µT.
// The 9-parameter model costs little for uniform coverage; allow 1.5× for it and 6σ → 0.25 µT.
constexpr double kOffsetTolerance = 0.25;
// σ(F) ≈ σₙ/sqrt(N) = 0.016 µT; 6σ → 0.1 µT.
constexpr double kFieldTolerance = 0.1;
// |A(clean − b̂)| − F̂ for noise-free readings: errors of b̂ (≈0.03) and Â (≈σₙ/sqrt(N) relative
// to F, ≈0.02 µT) combine to ≲ 0.05 µT per row; 6× that → 0.3 µT for the worst row.
constexpr double kCalibratedRadiusTolerance = 0.3;

class Offline : public ::testing::Test {
 protected:
  TempDir dir;
};

TEST_F(Offline, FitPrintsAcceptedCalibrationCloseToTheTruth) {
  const auto data = write_recording(dir / "good.csv", 11);
  const RunResult table = run_cli({"fit", (dir / "good.csv").string()}, dir);
  EXPECT_EQ(table.exit_code, 0) << table.err;
  EXPECT_NE(table.out.find("accepted"), std::string::npos) << table.out;
  EXPECT_NE(table.out.find("offset"), std::string::npos) << table.out;
  EXPECT_TRUE(table.err.empty()) << table.err;

  const RunResult r = run_cli({"fit", (dir / "good.csv").string(), "--json", "--unit", "uT"}, dir);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const json doc = r.out_json();
  ASSERT_TRUE(doc.is_object()) << r.out;
  EXPECT_EQ(doc["accepted"], true);
  EXPECT_EQ(doc["unit"], "uT");
  for (int i = 0; i < 3; ++i)
    EXPECT_NEAR(doc["offset"][i].get<double>(), data.true_offset[i], kOffsetTolerance) << i;
  EXPECT_NEAR(doc["field_strength"].get<double>(), data.true_field, kFieldTolerance);
  EXPECT_EQ(doc["samples"], 600);
}

TEST_F(Offline, FitReadsStdinAndHonoursModel) {
  write_recording(dir / "good.csv", 12);
  const RunResult r =
      run_cli({"fit", "-", "--model", "offset", "--json"}, dir, {}, dir / "good.csv");
  ASSERT_EQ(r.exit_code == 0 || r.exit_code == 4, true) << r.err;
  const json doc = r.out_json();
  ASSERT_TRUE(doc.is_object()) << r.out;
  EXPECT_EQ(doc["model"], "offset");
  EXPECT_EQ(doc["requested_model"], "offset");
}

// A yaw-only (planar) recording cannot identify the ellipsoid: the fit is refused, exit status 4,
// and the table says so and why.
TEST_F(Offline, FitOfPlanarRecordingIsRefusedWithExitStatus4) {
  write_recording(dir / "planar.csv", 13, 600, sim::Trajectory::planar);
  const RunResult r = run_cli({"fit", (dir / "planar.csv").string()}, dir);
  EXPECT_EQ(r.exit_code, 4) << r.out << r.err;
  EXPECT_NE(r.out.find("refused"), std::string::npos) << r.out;
  const RunResult j = run_cli({"fit", (dir / "planar.csv").string(), "--json"}, dir);
  EXPECT_EQ(j.exit_code, 4);
  const json doc = j.out_json();
  ASSERT_TRUE(doc.is_object()) << j.out;
  EXPECT_EQ(doc["accepted"], false);
  EXPECT_FALSE(doc["reasons"].empty());
}

TEST_F(Offline, FitOfMalformedCsvNamesTheLine) {
  write_all(dir / "bad.csv", "x,y,z\n1,2,3\n4,5,banana\n");
  const RunResult r = run_cli({"fit", (dir / "bad.csv").string()}, dir);
  EXPECT_EQ(r.exit_code, 1);
  expect_one_line_reason(r, "bad.csv");
  EXPECT_TRUE(r.out.empty());
}

TEST_F(Offline, MissingFileIsAnErrorNotAUsageError) {
  const RunResult r = run_cli({"fit", (dir / "nope.csv").string()}, dir);
  EXPECT_EQ(r.exit_code, 1);
  expect_one_line_reason(r, "cannot open");
}

// fit --output writes a calibration document; apply --calibration uses it on the noise-free
// readings of the same recording: every calibrated vector has length F.
TEST_F(Offline, ApplyWithCalibrationFileMapsReadingsOntoSphereOfRadiusF) {
  const auto data = write_recording(dir / "good.csv", 14);
  const RunResult f =
      run_cli({"fit", (dir / "good.csv").string(), "--output", (dir / "cal.json").string()}, dir);
  ASSERT_EQ(f.exit_code, 0) << f.err;
  const json cal = json::parse(read_all(dir / "cal.json"), nullptr, false);
  ASSERT_TRUE(cal.is_object());
  const double F = cal["field_strength"].get<double>();

  write_all(dir / "clean.csv", wire::samples_to_csv(data.clean_raw));  // with header
  const RunResult r =
      run_cli({"apply", "--calibration", (dir / "cal.json").string()}, dir, {}, dir / "clean.csv");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  bool header = false;
  const auto rows = parse_rows(r.out, &header);
  EXPECT_TRUE(header) << "the header line is copied";
  ASSERT_EQ(rows.size(), data.clean_raw.size());
  double worst = 0.0;
  for (const auto& v : rows) worst = std::max(worst, std::abs(norm(v) - data.true_field));
  EXPECT_LT(worst, kCalibratedRadiusTolerance);
  EXPECT_NEAR(F, data.true_field, kFieldTolerance);
  EXPECT_NE(r.err.find("calibrated 600 rows"), std::string::npos) << r.err;
}

// The stream is exactly magcal::apply on every row (shortest round-trip output parses back to
// the same doubles), across many 1 MiB buffer boundaries, with CR LF and mixed separators.
TEST_F(Offline, ApplyIsBitExactWithTheLibraryAcrossBufferBoundaries) {
  const auto data = write_recording(dir / "good.csv", 15);
  ASSERT_EQ(
      run_cli({"fit", (dir / "good.csv").string(), "--output", (dir / "cal.json").string()}, dir)
          .exit_code,
      0);
  std::string error;
  const auto cal = wire::calibration_from_json(json::parse(read_all(dir / "cal.json")), &error);
  ASSERT_TRUE(cal) << error;
  // 60,000 rows ≈ 3 MiB: crosses the 1 MiB read buffer and the 4096-row blocks many times.
  std::string input;
  std::vector<Vec3> raw;
  for (std::size_t i = 0; i < 60000; ++i) {
    const Vec3& v = data.raw[i % data.raw.size()];
    raw.push_back({v[0] + 1e-3 * static_cast<double>(i % 977), v[1], v[2]});
    char line[128];
    std::snprintf(line, sizeof line,
                  i % 3 == 0   ? "%.17g,%.17g,%.17g\r\n"
                  : i % 3 == 1 ? "%.17g; %.17g; %.17g\n"
                               : "%.17g\t%.17g %.17g\n",
                  raw.back()[0], raw.back()[1], raw.back()[2]);
    input += line;
    if (i == 30000) input += "\n";  // a blank line is skipped
  }
  write_all(dir / "raw.csv", input);
  const RunResult r = run_cli({"apply", "--calibration", (dir / "cal.json").string(), "--quiet"},
                              dir, {}, dir / "raw.csv");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_TRUE(r.err.empty()) << r.err;
  bool header = true;
  const auto rows = parse_rows(r.out, &header);
  EXPECT_FALSE(header);
  ASSERT_EQ(rows.size(), raw.size());
  std::vector<Vec3> expected(raw.size());
  apply(cal->soft_iron, cal->offset, raw, expected);
  for (std::size_t i = 0; i < raw.size(); ++i) ASSERT_EQ(rows[i], expected[i]) << "row " << i;
}

TEST_F(Offline, ApplyStopsAtABadRowWithItsLineNumber) {
  write_recording(dir / "good.csv", 16);
  ASSERT_EQ(
      run_cli({"fit", (dir / "good.csv").string(), "--output", (dir / "cal.json").string()}, dir)
          .exit_code,
      0);
  write_all(dir / "raw.csv", "x,y,z\n1,2,3\n4,5,6\n7,8\n");
  const RunResult r =
      run_cli({"apply", "--calibration", (dir / "cal.json").string()}, dir, {}, dir / "raw.csv");
  EXPECT_EQ(r.exit_code, 1);
  expect_one_line_reason(r, "line 4");
  EXPECT_EQ(parse_rows(r.out).size(), 2u) << "rows before the bad one are written";

  write_all(dir / "nan.csv", "1,2,nan\n");
  const RunResult n =
      run_cli({"apply", "--calibration", (dir / "cal.json").string()}, dir, {}, dir / "nan.csv");
  EXPECT_EQ(n.exit_code, 1);
  expect_one_line_reason(n, "not finite");

  write_all(dir / "notcal.json", "{\"hello\": 1}");
  const RunResult c =
      run_cli({"apply", "--calibration", (dir / "notcal.json").string()}, dir, {}, dir / "raw.csv");
  EXPECT_EQ(c.exit_code, 1);
  expect_one_line_reason(c, "not a calibration");
}

// apply reads CSV with the server's grammar (magcal/wire/csv.hpp): what a text/csv upload
// refuses, apply refuses on the same line; what the server takes, apply calibrates row for row.
TEST_F(Offline, ApplyAndTheServerReadCsvAlike) {
  write_recording(dir / "good.csv", 17);
  ASSERT_EQ(
      run_cli({"fit", (dir / "good.csv").string(), "--output", (dir / "cal.json").string()}, dir)
          .exit_code,
      0);
  const std::string cases[] = {"1e400,2,3\n4,5,6\n",
                               "1\t2,3\n",
                               "+-1,2,3\n4,5,6\n",
                               "x,y,z\n1,2,3\n+-1,2,3\n",
                               "1,2,3\n1,2\n",
                               "nan,nan,nan\n",
                               "x,y,z\r\n1; 2; 3\r\n\n 4 5\t6 \n+7,-8e-1,.9\n"};
  for (const std::string& text : cases) {
    write_all(dir / "in.csv", text);
    const RunResult r = run_cli({"apply", "--calibration", (dir / "cal.json").string(), "--quiet"},
                                dir, {}, dir / "in.csv");
    const auto server = wire::samples_from_csv(text);
    if (const auto* e = std::get_if<wire::ParseError>(&server)) {
      EXPECT_EQ(r.exit_code, 1) << text;
      const std::string line = e->detail.substr(0, e->detail.find(':'));  // "line N"
      EXPECT_NE(r.err.find(line + ":"), std::string::npos) << text << " → " << r.err;
    } else {
      EXPECT_EQ(r.exit_code, 0) << text << " → " << r.err;
      EXPECT_EQ(parse_rows(r.out).size(), std::get<std::vector<Vec3>>(server).size()) << text;
    }
  }
}

// A 6-column recording of the simulated MPU-9250 (cli_support.hpp): `fit` fits the alignment too
// and prints it with units; `fit --output` keeps it for `apply --calibration … --frame imu`,
// which passes the accelerometer columns through unchanged.
TEST_F(Offline, FitOfSixColumnsPrintsTheAlignmentAndApplyKeepsTheAccelerometer) {
  const auto data = write_imu_recording(dir / "imu.csv", 41);
  const RunResult table = run_cli({"fit", (dir / "imu.csv").string()}, dir);
  ASSERT_EQ(table.exit_code, 0) << table.err;
  for (const char* shown :
       {"axis map", "+y,+x,-z (accelerometer x, y, z in magnetometer axes; right-handed)",
        "misalignment", "dip", "heading 1\xCF\x83", "static samples", "identified: the field",
        "\xC2\xB0 \xC2\xB1 "})
    EXPECT_NE(table.out.find(shown), std::string::npos) << shown << "\n" << table.out;

  const RunResult js = run_cli(
      {"fit", (dir / "imu.csv").string(), "--json", "--output", (dir / "cal.json").string()}, dir);
  ASSERT_EQ(js.exit_code, 0) << js.err;
  const json doc = js.out_json();
  ASSERT_TRUE(doc.contains("alignment")) << js.out;
  EXPECT_EQ(doc["alignment"]["axis_map"], "+y,+x,-z");
  EXPECT_EQ(doc["alignment"]["identified"], true);
  EXPECT_EQ(json::parse(read_all(dir / "cal.json")), doc) << "--output writes what --json prints";

  const RunResult applied =
      run_cli({"apply", "--calibration", (dir / "cal.json").string(), "--frame", "imu"}, dir, {},
              dir / "imu.csv");
  ASSERT_EQ(applied.exit_code, 0) << applied.err;
  EXPECT_EQ(applied.out.rfind("mx,my,mz,ax,ay,az\n", 0), 0u) << "the header is copied";
  const auto rows = parse_wide_rows(applied.out);
  ASSERT_EQ(rows.size(), data.accel.size());
  for (std::size_t i = 0; i < rows.size(); ++i) {
    ASSERT_EQ(rows[i].size(), 6u) << i;
    for (int k = 0; k < 3; ++k) ASSERT_EQ(rows[i][3 + k], data.accel[i][k]) << i;  // bit-exact
  }
  EXPECT_NE(applied.err.find("accelerometer (IMU) frame"), std::string::npos) << applied.err;
}

// The field in the IMU frame needs an identified alignment: a calibration without one (a
// magnetometer-only fit) or whose alignment is not identified is refused with exit status 4, the
// reason on one line, and nothing on stdout. --frame mag (the default) still applies both.
TEST_F(Offline, ApplyFrameImuRefusesWithoutAnIdentifiedAlignment) {
  write_recording(dir / "mag.csv", 42);
  ASSERT_EQ(
      run_cli({"fit", (dir / "mag.csv").string(), "--output", (dir / "mag.json").string()}, dir)
          .exit_code,
      0);
  const RunResult none =
      run_cli({"apply", "--calibration", (dir / "mag.json").string(), "--frame", "imu"}, dir, {},
              dir / "mag.csv");
  EXPECT_EQ(none.exit_code, 4);
  expect_one_line_reason(none, "has no alignment with the accelerometer");
  EXPECT_TRUE(none.out.empty()) << none.out;

  write_imu_recording(dir / "imu.csv", 43);
  ASSERT_EQ(
      run_cli({"fit", (dir / "imu.csv").string(), "--output", (dir / "imu.json").string()}, dir)
          .exit_code,
      0);
  json doc = json::parse(read_all(dir / "imu.json"));
  doc["alignment"]["identified"] = false;
  doc["alignment"]["reasons"] = json::array({"alignment_unobservable"});
  doc["alignment"]["notes"] = json::array({"turned about the vertical only"});
  write_all(dir / "unidentified.json", doc.dump());
  const RunResult unidentified =
      run_cli({"apply", "--calibration", (dir / "unidentified.json").string(), "--frame", "imu"},
              dir, {}, dir / "imu.csv");
  EXPECT_EQ(unidentified.exit_code, 4);
  expect_one_line_reason(unidentified, "not identified: alignment_unobservable");
  EXPECT_TRUE(unidentified.out.empty()) << unidentified.out;
  const RunResult mag_frame = run_cli(
      {"apply", "--calibration", (dir / "unidentified.json").string()}, dir, {}, dir / "imu.csv");
  EXPECT_EQ(mag_frame.exit_code, 0) << mag_frame.err;

  // --accel-convention for a file without accelerometer columns is a mistake, not silence.
  const RunResult unused =
      run_cli({"fit", (dir / "mag.csv").string(), "--accel-convention", "gravity"}, dir);
  EXPECT_EQ(unused.exit_code, 2);
  expect_one_line_reason(unused, "--accel-convention needs accelerometer columns");
}

// --frame imu writes matrix · soft_iron · (raw − offset): the calibrated field turned into the
// accelerometer's axes, with the alignment's matrix and the calibration's soft iron and offset
// from the file itself. The tool multiplies the two matrices first, the test applies them one
// after the other: the results differ by rounding only, a few ulp of |F| ≈ 50 µT (≈ 1e-14 µT);
// 1e-9 µT allows for that 10⁵ times over and is still 10⁻⁸ of the 0.5 µT noise. Any other product
// (soft_iron · matrix) differs by the soft iron's few % of anisotropy, i.e. by µT.
TEST_F(Offline, ApplyFrameImuIsTheAlignmentTimesTheCalibratedField) {
  const auto data = write_imu_recording(dir / "imu.csv", 44);
  ASSERT_EQ(
      run_cli({"fit", (dir / "imu.csv").string(), "--output", (dir / "cal.json").string()}, dir)
          .exit_code,
      0);
  const json doc = json::parse(read_all(dir / "cal.json"));
  ASSERT_TRUE(doc.contains("alignment"));
  ASSERT_EQ(doc["alignment"]["identified"], true);
  Mat3 matrix{}, soft_iron{};
  Vec3 offset{};
  for (std::size_t r = 0; r < 3; ++r) {
    offset[r] = doc["offset"][r].get<double>();
    for (std::size_t c = 0; c < 3; ++c) {
      matrix[r][c] = doc["alignment"]["matrix"][r][c].get<double>();
      soft_iron[r][c] = doc["soft_iron"][r][c].get<double>();
    }
  }
  const RunResult applied =
      run_cli({"apply", "--calibration", (dir / "cal.json").string(), "--frame", "imu"}, dir, {},
              dir / "imu.csv");
  ASSERT_EQ(applied.exit_code, 0) << applied.err;
  const auto rows = parse_wide_rows(applied.out);
  ASSERT_EQ(rows.size(), data.mag.raw.size());
  for (std::size_t i = 0; i < rows.size(); ++i) {
    Vec3 calibrated{};
    for (std::size_t r = 0; r < 3; ++r)
      for (std::size_t c = 0; c < 3; ++c)
        calibrated[r] += soft_iron[r][c] * (data.mag.raw[i][c] - offset[c]);
    for (std::size_t r = 0; r < 3; ++r) {
      double expected = 0.0;
      for (std::size_t c = 0; c < 3; ++c) expected += matrix[r][c] * calibrated[c];
      ASSERT_NEAR(rows[i][r], expected, 1e-9) << "row " << i << " axis " << r;
    }
  }
}

// A refused calibration is applied in neither frame: an identified alignment on it does not make
// the IMU frame usable, and the magnetometer's own frame (the default) is refused the same way —
// exit 4, the calibration's reasons on one line, nothing on stdout.
TEST_F(Offline, ApplyRefusesARefusedCalibrationInEitherFrame) {
  write_imu_recording(dir / "imu.csv", 45);
  ASSERT_EQ(
      run_cli({"fit", (dir / "imu.csv").string(), "--output", (dir / "imu.json").string()}, dir)
          .exit_code,
      0);
  json doc = json::parse(read_all(dir / "imu.json"));
  ASSERT_EQ(doc["alignment"]["identified"], true);
  doc["accepted"] = false;
  doc["reasons"] = json::array({"insufficient_coverage"});
  write_all(dir / "refused.json", doc.dump());
  for (const std::vector<std::string>& frame :
       {std::vector<std::string>{"--frame", "imu"}, {"--frame", "mag"}, {}}) {
    std::vector<std::string> args{"apply", "--calibration", (dir / "refused.json").string()};
    args.insert(args.end(), frame.begin(), frame.end());
    const RunResult refused = run_cli(args, dir, {}, dir / "imu.csv");
    EXPECT_EQ(refused.exit_code, 4) << (frame.empty() ? "default" : frame[1]);
    expect_one_line_reason(refused, "is refused: insufficient_coverage");
    EXPECT_TRUE(refused.out.empty()) << refused.out;
  }
}

// `fit --output` writes the document of a refused fit too (to look at it); `apply` refuses it
// rather than calibrate with an ellipsoid a planar recording cannot determine.
TEST_F(Offline, ApplyRefusesTheDocumentOfARefusedFit) {
  write_recording(dir / "planar.csv", 46, 600, sim::Trajectory::planar);
  const RunResult fit =
      run_cli({"fit", (dir / "planar.csv").string(), "--output", (dir / "cal.json").string()}, dir);
  ASSERT_EQ(fit.exit_code, 4) << fit.out << fit.err;
  const json doc = json::parse(read_all(dir / "cal.json"));
  ASSERT_EQ(doc["accepted"], false);
  const std::string first_reason = doc["reasons"][0].get<std::string>();
  const RunResult r =
      run_cli({"apply", "--calibration", (dir / "cal.json").string()}, dir, {}, dir / "planar.csv");
  EXPECT_EQ(r.exit_code, 4) << r.err;
  expect_one_line_reason(r, (dir / "cal.json").string() + " is refused: " + first_reason);
  EXPECT_TRUE(r.out.empty()) << r.out;
}

TEST_F(Offline, UsageErrorsExitWith2AndOneLine) {
  const std::vector<std::vector<std::string>> cases{
      {"frobnicate"},
      {"fit"},
      {"fit", "a.csv", "b.csv"},
      {"fit", "a.csv", "--unit", "furlongs"},
      {"fit", "a.csv", "--model", "banana"},
      {"fit", "a.csv", "--bogus"},
      {"fit", "a.csv", "--unit"},
      {"upload", "bad id!", "a.csv"},
      {"upload", "imu-1", "a.csv", "--recorded-at", "yesterday"},
      {"upload", "imu-1", "a.csv", "--temperature", "warm"},
      {"get", "imu-1", "--policy", "sideways"},
      {"history", "imu-1", "--limit", "0"},
      {"drift", "imu-1", "--last", "x"},
      {"apply"},
      {"apply", "imu-1", "--calibration", "c.json"},
      {"apply", "--calibration", "c.json", "--digits", "40"},
      {"apply", "--calibration", "c.json", "--frame", "world"},
      {"apply", "imu-1", "--frame", "IMU"},
      {"fit", "a.csv", "--accel-convention", "upward"},
      {"upload", "imu-1", "a.csv", "--accel-convention", "g"},
      {"suit", "upload", "s1", "imu-1=a.csv", "--accel-convention", "specific-force"},
      {"suit"},
      {"suit", "wear"},
      {"suit", "upload", "s1", "imu-1"},
      {"get", "imu-1", "--timeout", "-1"},
      {"export", "imu-1", "--target", "json", "--temperature", "warm"},
  };
  for (const auto& args : cases) {
    const RunResult r = run_cli(args, dir);
    std::string joined;
    for (const auto& a : args) joined += a + " ";
    EXPECT_EQ(r.exit_code, 2) << joined << "\n" << r.err;
    expect_one_line_reason(r);
    EXPECT_TRUE(r.out.empty()) << joined;
  }
}

TEST_F(Offline, EverySubcommandHasHelp) {
  const std::vector<std::vector<std::string>> commands{{"fit"},
                                                       {"upload"},
                                                       {"get"},
                                                       {"history"},
                                                       {"devices"},
                                                       {"drift"},
                                                       {"apply"},
                                                       {"suit", "get"},
                                                       {"suit", "put"},
                                                       {"suit", "delete"},
                                                       {"suit", "upload"},
                                                       {"export"},
                                                       {"suit", "export"}};
  for (const auto& c : commands) {
    std::vector<std::string> args = c;
    args.push_back("--help");
    const RunResult r = run_cli(args, dir);
    std::string name = c[0] + (c.size() > 1 ? " " + c[1] : "");
    EXPECT_EQ(r.exit_code, 0) << name;
    EXPECT_EQ(r.out.rfind("usage: magcal " + name, 0), 0u) << r.out;
    EXPECT_NE(r.out.find("--server"), std::string::npos) << "global options listed: " << r.out;
  }
  // export takes the device route's temperature_c as apply does.
  const RunResult export_help = run_cli({"export", "--help"}, dir);
  EXPECT_NE(export_help.out.find("--temperature C"), std::string::npos) << export_help.out;
  const RunResult top = run_cli({"--help"}, dir);
  EXPECT_EQ(top.exit_code, 0);
  for (const char* c : {"fit", "upload", "get", "history", "drift", "apply", "suit upload"})
    EXPECT_NE(top.out.find(c), std::string::npos) << c;
  const RunResult suit = run_cli({"suit", "--help"}, dir);
  EXPECT_EQ(suit.exit_code, 0);
  EXPECT_NE(suit.out.find("suit put"), std::string::npos);
  const RunResult none = run_cli({}, dir);
  EXPECT_EQ(none.exit_code, 2);
}

// Nothing listens on port 1 of loopback: connection refused → exit 3, one line naming the URL and
// saying in words what failed (not the transport library's bare error name "Connection").
TEST_F(Offline, UnreachableServerExitsWith3) {
  const RunResult r = run_cli({"get", "imu-1", "--server", "http://127.0.0.1:1"}, dir);
  EXPECT_EQ(r.exit_code, 3);
  expect_one_line_reason(r, "cannot reach http://127.0.0.1:1: no connection (nothing listens");
  EXPECT_NE(r.err.find("is magcald running?)\n"), std::string::npos)
      << "a whole sentence: " << r.err;
  const RunResult env =
      run_cli({"history", "imu-1"}, dir, {{"MAGCAL_SERVER", "http://127.0.0.1:1"}});
  EXPECT_EQ(env.exit_code, 3);
  expect_one_line_reason(env, "127.0.0.1:1");
  const RunResult bad = run_cli({"--server", "ftp://x", "get", "imu-1"}, dir);
  EXPECT_EQ(bad.exit_code, 2);
  expect_one_line_reason(bad, "invalid server URL");
}

}  // namespace
}  // namespace magcal::clitest
