// cli_server_test.cpp — the real `magcal` binary against the real magcald (port 0, SQLite file in a
// temp dir, started by magcal_testserver): upload → get/history/devices, refused uploads, apply
// from the server, error exits, drift of a simulated device whose offset moves, a 12-device suit.
#include <cstdio>
#include <set>

#include "cli_support.hpp"
#include "magcal/test_server.hpp"

namespace magcal::clitest {
namespace {

// prefix + n + suffix, built by appending (GCC 12 warns falsely on `"s" + std::to_string(i)`).
std::string numbered(const char* prefix, long n, const char* suffix = "") {
  std::string out(prefix);
  out.append(std::to_string(n));
  out.append(suffix);
  return out;
}

// The FIELD of the newest history item as the table prints it (4 significant digits).
std::string num_text(const json& history) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.4g", history["items"][0]["field_strength"].get<double>());
  return buf;
}

int64_t now_us() {
  return std::chrono::duration_cast<std::chrono::microseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

class WithServer : public ::testing::Test {
 protected:
  void SetUp() override {
    std::string error;
    ASSERT_TRUE(server.start(&error)) << error;
  }
  std::vector<std::string> with_server(std::vector<std::string> args) const {
    args.push_back("--server");
    args.push_back(server.base_url());
    return args;
  }
  RunResult cli(std::vector<std::string> args,
                const std::optional<std::filesystem::path>& in = std::nullopt) const {
    return run_cli(with_server(std::move(args)), dir, {}, in);
  }
  // A sensor with a linear thermal term (0.2 µT/°C on x, 0.1 on z, session scatter 0.35 µT)
  // uploaded as `device` from 10 sessions at 5, 9, …, 41 °C, an hour apart and ending now (no
  // staleness default interferes): enough for the server's thermal model of order ≥ 1.
  std::vector<sim::SessionRecording> upload_thermal_sessions(const std::string& device) const {
    sim::SessionDevice d;
    d.base.field = 50.0;
    d.thermal_linear = {0.2, 0.0, 0.1};
    d.session_scatter = 0.35;
    std::vector<sim::Session> sessions;
    for (int i = 0; i < 10; ++i) sessions.push_back({double(i), 5.0 + 4.0 * i});
    sim::Options o;
    o.seed = 400;
    const auto recs = sim::simulate_calibration_sessions(d, o, sessions);
    for (std::size_t i = 0; i < recs.size(); ++i) {
      const auto path = dir / (device + numbered("-t", static_cast<long>(i), ".csv"));
      write_all(path, wire::samples_to_csv(recs[i].data.raw));
      const std::string when =
          wire::format_rfc3339(now_us() - static_cast<int64_t>(recs.size() - i) * 3600'000'000);
      const RunResult up =
          cli({"upload", device, path.string(), "--recorded-at", when, "--temperature",
               std::to_string(recs[i].truth.temperature_c), "--quiet"});
      EXPECT_EQ(up.exit_code, 0) << up.err;
    }
    return recs;
  }
  TempDir dir;
  test::TestServer server;
};

TEST_F(WithServer, UploadThenGetAndHistory) {
  write_recording(dir / "a.csv", 21);
  const RunResult up = cli({"upload", "imu-07", (dir / "a.csv").string(), "--recorded-at",
                            "2026-12-01T10:00:00Z", "--temperature", "21.5"});
  ASSERT_EQ(up.exit_code, 0) << up.err;
  EXPECT_NE(up.out.find("accepted"), std::string::npos) << up.out;
  EXPECT_NE(up.out.find("coverage"), std::string::npos) << up.out;
  EXPECT_NE(up.out.find("(1\xCF\x83)"), std::string::npos) << up.out;

  write_recording(dir / "b.csv", 22);
  const RunResult up2 = cli({"upload", "imu-07", (dir / "b.csv").string(), "--recorded-at",
                             "2026-12-02T10:00:00Z", "--json"});
  ASSERT_EQ(up2.exit_code, 0) << up2.err;
  const json second = up2.out_json();
  ASSERT_TRUE(second.is_object()) << up2.out;
  EXPECT_EQ(second["device_id"], "imu-07");
  EXPECT_EQ(second["calibration"]["accepted"], true);
  EXPECT_EQ(second["current"], true);

  const RunResult get = cli({"get", "imu-07", "--json"});
  ASSERT_EQ(get.exit_code, 0) << get.err;
  const json cur = get.out_json();
  ASSERT_TRUE(cur.is_object()) << get.out;
  EXPECT_EQ(cur["batch_id"], second["batch_id"]);
  EXPECT_EQ(cur["calibration"]["offset"], second["calibration"]["offset"]);

  // --at picks the first one (in force on Dec 1 at noon).
  const RunResult at = cli({"get", "imu-07", "--at", "2026-12-01T12:00:00Z", "--json"});
  ASSERT_EQ(at.exit_code, 0) << at.err;
  const json first_doc = at.out_json();
  EXPECT_NE(first_doc["batch_id"], second["batch_id"]);
  EXPECT_EQ(first_doc["temperature_c"], 21.5);

  const RunResult table = cli({"get", "imu-07"});
  ASSERT_EQ(table.exit_code, 0) << table.err;
  EXPECT_NE(table.out.find("imu-07: batch"), std::string::npos) << table.out;
  EXPECT_NE(table.out.find("soft iron"), std::string::npos) << table.out;

  const RunResult hist = cli({"history", "imu-07", "--json"});
  ASSERT_EQ(hist.exit_code, 0) << hist.err;
  const json h = hist.out_json();
  ASSERT_TRUE(h.is_object()) << hist.out;
  ASSERT_EQ(h["items"].size(), 2u);
  EXPECT_EQ(h["items"][0]["batch_id"], second["batch_id"]) << "newest first";
  const RunResult hist_table = cli({"history", "imu-07", "--limit", "1"});
  ASSERT_EQ(hist_table.exit_code, 0) << hist_table.err;
  EXPECT_NE(hist_table.out.find("BATCH"), std::string::npos);
  EXPECT_NE(hist_table.out.find("(more"), std::string::npos) << hist_table.out;

  const RunResult dev = cli({"devices", "--json"});
  ASSERT_EQ(dev.exit_code, 0) << dev.err;
  const json d = dev.out_json();
  ASSERT_TRUE(d.is_object()) << dev.out;
  ASSERT_EQ(d["devices"].size(), 1u);
  EXPECT_EQ(d["devices"][0]["device_id"], "imu-07");
}

// export: the body on stdout byte for byte as the server sends it (or in --output), what the
// target loses on stderr, usage errors exit 2, server refusals exit 1 with the problem.
TEST_F(WithServer, ExportWritesTheServersFileAndSaysWhatIsLost) {
  write_recording(dir / "a.csv", 31);
  ASSERT_EQ(cli({"upload", "imu-x1", (dir / "a.csv").string()}).exit_code, 0);
  const RunResult json_out = cli({"export", "imu-x1", "--target", "json"});
  ASSERT_EQ(json_out.exit_code, 0) << json_out.err;
  const json doc = json_out.out_json();
  ASSERT_TRUE(doc.is_object()) << json_out.out;
  EXPECT_EQ(doc["device_id"], "imu-x1");

  const RunResult parm = cli({"export", "imu-x1", "--target", "ardupilot", "--instance", "2",
                              "--output", (dir / "x.parm").string()});
  ASSERT_EQ(parm.exit_code, 0) << parm.err;
  EXPECT_TRUE(parm.out.empty()) << "with --output nothing goes to stdout";
  EXPECT_NE(read_all(dir / "x.parm").find("COMPASS_OFS2_X,"), std::string::npos);

  const RunResult bf =
      cli({"export", "imu-x1", "--target", "betaflight", "--counts-per-ut", "6.67"});
  ASSERT_EQ(bf.exit_code, 0) << bf.err;
  EXPECT_NE(bf.out.find("set mag_calibration"), std::string::npos) << bf.out;
  EXPECT_NE(bf.err.find("magcal: lost: "), std::string::npos) << bf.err;
  EXPECT_NE(bf.err.find("soft iron"), std::string::npos) << bf.err;

  EXPECT_EQ(cli({"export", "imu-x1"}).exit_code, 2) << "--target is required";
  EXPECT_EQ(cli({"export", "imu-x1", "--target", "px4", "--instance", "x"}).exit_code, 2);
  const RunResult unknown = cli({"export", "imu-x1", "--target", "mavlink"});
  EXPECT_EQ(unknown.exit_code, 1);
  EXPECT_NE(unknown.err.find("unknown-target"), std::string::npos) << unknown.err;
  const RunResult counts = cli({"export", "imu-x1", "--target", "inav"});
  EXPECT_EQ(counts.exit_code, 1);
  EXPECT_NE(counts.err.find("counts-per-ut-required"), std::string::npos) << counts.err;
}

TEST_F(WithServer, SuitExportWritesATarNamingEveryMember) {
  write_recording(dir / "a.csv", 32);
  ASSERT_EQ(cli({"upload", "imu-s1", (dir / "a.csv").string()}).exit_code, 0);
  ASSERT_EQ(cli({"suit", "put", "suit-x", "imu-s1=left", "imu-s2=right"}).exit_code, 0);
  const RunResult missing = cli({"suit", "export", "suit-x", "--target", "fusion"});
  EXPECT_EQ(missing.exit_code, 1);
  EXPECT_NE(missing.err.find("imu-s2"), std::string::npos) << missing.err;
  const RunResult tar = cli({"suit", "export", "suit-x", "--target", "fusion",
                             "--skip-uncalibrated", "--output", (dir / "s.tar").string()});
  ASSERT_EQ(tar.exit_code, 0) << tar.err;
  const std::string archive = read_all(dir / "s.tar");
  EXPECT_EQ(archive.substr(257, 5), "ustar");
  EXPECT_NE(archive.find("imu-s1-fusion.h"), std::string::npos);
  EXPECT_NE(tar.err.find("imu-s2"), std::string::npos) << "the skipped member is named";
}

TEST_F(WithServer, RefusedUploadExitsWith4AndKeepsThePreviousCalibration) {
  write_recording(dir / "good.csv", 23);
  write_recording(dir / "planar.csv", 24, 600, sim::Trajectory::planar);
  ASSERT_EQ(cli({"upload", "imu-2", (dir / "good.csv").string(), "--quiet"}).exit_code, 0);
  const RunResult r = cli({"upload", "imu-2", (dir / "planar.csv").string()});
  EXPECT_EQ(r.exit_code, 4) << r.out << r.err;
  EXPECT_NE(r.out.find("REFUSED"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("why: "), std::string::npos) << r.out;
  const json hist = cli({"history", "imu-2", "--json"}).out_json();
  ASSERT_EQ(hist["items"].size(), 2u);
  EXPECT_EQ(hist["items"][0]["accepted"], false);
  const json cur = cli({"get", "imu-2", "--json"}).out_json();
  EXPECT_EQ(cur["batch_id"], hist["items"][1]["batch_id"]);
}

TEST_F(WithServer, ServerErrorsAreOneLineWithExitStatus1) {
  const RunResult none = cli({"get", "ghost"});
  EXPECT_EQ(none.exit_code, 1);
  expect_one_line_reason(none, "HTTP 404");
  EXPECT_TRUE(none.out.empty());
  const RunResult hist = cli({"drift", "ghost", "--json"});
  EXPECT_NE(hist.exit_code, 0);
  expect_one_line_reason(hist, "HTTP 404");
  // A file the server refuses (too few samples): the problem's detail in one line.
  write_all(dir / "tiny.csv", "1,2,3\n4,5,6\n7,8,9\n");
  const RunResult tiny = cli({"upload", "imu-3", (dir / "tiny.csv").string()});
  EXPECT_EQ(tiny.exit_code, 1) << tiny.out;
  expect_one_line_reason(tiny, "HTTP 4");
}

TEST_F(WithServer, ServerAndTokenComeFromTheEnvironment) {
  write_recording(dir / "a.csv", 25);
  const RunResult up = run_cli({"upload", "env-dev", (dir / "a.csv").string(), "--json"}, dir,
                               {{"MAGCAL_SERVER", server.base_url()}, {"MAGCAL_TOKEN", "t0k3n"}});
  ASSERT_EQ(up.exit_code, 0) << up.err;
  EXPECT_EQ(up.out_json()["device_id"], "env-dev");
  // --server wins over the environment.
  const RunResult get = run_cli({"get", "env-dev", "--server", server.base_url(), "--json"}, dir,
                                {{"MAGCAL_SERVER", "http://127.0.0.1:1"}});
  EXPECT_EQ(get.exit_code, 0) << get.err;
}

// apply DEVICE fetches the current calibration and calibrates noise-free readings onto the
// sphere |v| = F (tolerance as in the offline test: 6× the ≈0.05 µT per-row calibration error).
TEST_F(WithServer, ApplyWithDeviceUsesTheServersCalibration) {
  const auto data = write_recording(dir / "a.csv", 26);
  ASSERT_EQ(cli({"upload", "imu-4", (dir / "a.csv").string(), "--quiet"}).exit_code, 0);
  write_all(dir / "clean.csv", wire::samples_to_csv(data.clean_raw));
  const RunResult r = cli({"apply", "imu-4"}, dir / "clean.csv");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto rows = parse_rows(r.out);
  ASSERT_EQ(rows.size(), data.clean_raw.size());
  for (const auto& v : rows) ASSERT_NEAR(norm(v), data.true_field, 0.3);
  // get --output writes the same calibration for offline use.
  ASSERT_EQ(cli({"get", "imu-4", "--output", (dir / "cal.json").string(), "--quiet"}).exit_code, 0);
  const RunResult off =
      run_cli({"apply", "--calibration", (dir / "cal.json").string()}, dir, {}, dir / "clean.csv");
  EXPECT_EQ(off.out, r.out);
}

TEST_F(WithServer, LargeUploadShowsProgressOnStderr) {
  // ~1.3 MiB of CSV (over the 1 MiB progress threshold, under the 8 MiB body limit).
  write_recording(dir / "big.csv", 27, 24000);
  const RunResult r = cli({"upload", "imu-5", (dir / "big.csv").string()});
  EXPECT_TRUE(r.exit_code == 0 || r.exit_code == 4) << r.err;
  EXPECT_NE(r.err.find("uploading 100 %"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("24000 samples"), std::string::npos) << r.err;
  const RunResult q = cli({"upload", "imu-5", (dir / "big.csv").string(), "--quiet"});
  EXPECT_TRUE(q.err.empty()) << q.err;
}

// A simulated device whose offset moves over time; the drift verdict must go from
// stable to not stable. Sessions at t = 0, 0 (unchanged sensor), then the hard iron creeps
// 1 µT per step along x. Two calibrations are judged with the prior repeatability (0.5 % of F =
// 0.25 µT per axis): the unchanged pair differs by ≈ 0.03 µT, D² ≈ 0.01. The steady creep of
// 1 µT per session is a trend far beyond the repeatability: `drifting` (or `recalibrate`).
TEST_F(WithServer, DriftVerdictGoesFromStableToRecalibrate) {
  sim::DriftingDevice device;
  device.velocity = {1.0, 0.0, 0.0};
  sim::Options o;
  o.samples = 1000;
  o.seed = 300;
  const std::vector<double> times{0, 0, 1, 2, 3};
  const auto sessions = sim::simulate_sessions(device, o, times);
  std::vector<std::string> verdicts;
  for (std::size_t i = 0; i < sessions.size(); ++i) {
    const auto path = dir / numbered("s", static_cast<long>(i), ".csv");
    write_all(path, wire::samples_to_csv(sessions[i].raw));
    // Recorded an hour apart and ending now, so no staleness default of the server interferes.
    const std::string when =
        wire::format_rfc3339(now_us() - static_cast<int64_t>(sessions.size() - i) * 3600'000'000);
    const RunResult up = cli({"upload", "drifty", path.string(), "--recorded-at", when, "--json"});
    ASSERT_EQ(up.exit_code, 0) << up.err;
    const RunResult d = cli({"drift", "drifty", "--json"});
    ASSERT_EQ(d.exit_code, 0) << d.err;
    const json doc = d.out_json();
    ASSERT_TRUE(doc.is_object()) << d.out;
    EXPECT_EQ(doc["count"], i + 1);
    verdicts.push_back(doc["verdict"].get<std::string>());
  }
  EXPECT_EQ(verdicts[1], "stable") << "two calibrations of an unchanged sensor";
  EXPECT_NE(verdicts.back(), "stable");
  const RunResult table = cli({"drift", "drifty"});
  ASSERT_EQ(table.exit_code, 0) << table.err;
  EXPECT_NE(table.out.find("verdict: " + verdicts.back()), std::string::npos) << table.out;
  EXPECT_NE(table.out.find("repeatability"), std::string::npos) << table.out;
  const RunResult last2 = cli({"drift", "drifty", "--last", "2", "--json"});
  ASSERT_EQ(last2.exit_code, 0) << last2.err;
  EXPECT_EQ(last2.out_json()["count"], 2);
}

// A sensor with a linear thermal term (0.2 µT/°C on x, 0.1 on z), calibrated at 10 temperatures
// 5…41 °C: `thermal` prints the model with units and ±1σ, `apply --temperature` applies the
// offset the server compensated to that temperature, and offline `--calibration` files are
// applied as given with a note. Noise-free readings of the last session, calibrated with the
// offset compensated to that session's own temperature, land on |v| = F within the same 0.3 µT as
// ApplyWithDeviceUsesTheServersCalibration (the compensation of a calibration to its own
// temperature is the identity); compensated to 41 − 36 = 5 °C they are off by ≈ 0.2·36 = 7 µT on
// x, so the two outputs must differ.
TEST_F(WithServer, ThermalModelAndApplyAtATemperature) {
  const auto recs = upload_thermal_sessions("warm");
  ASSERT_FALSE(HasFailure());
  const RunResult table = cli({"thermal", "warm"});
  ASSERT_EQ(table.exit_code, 0) << table.err;
  EXPECT_NE(table.out.find("\xC2\xB5T/\xC2\xB0"
                           "C"),
            std::string::npos)
      << table.out;
  EXPECT_NE(table.out.find("\xC2\xB1"), std::string::npos) << table.out;
  const RunResult as_json = cli({"thermal", "warm", "--json"});
  ASSERT_EQ(as_json.exit_code, 0) << as_json.err;
  EXPECT_EQ(as_json.out_json()["identified"], true) << as_json.out;
  EXPECT_GE(as_json.out_json()["order"].get<int>(), 1) << as_json.out;

  write_all(dir / "clean.csv", wire::samples_to_csv(recs.back().data.clean_raw));
  const RunResult own = cli({"apply", "warm", "--temperature", "41"}, dir / "clean.csv");
  ASSERT_EQ(own.exit_code, 0) << own.err;
  EXPECT_NE(own.err.find("compensated to 41"), std::string::npos) << own.err;
  for (const auto& v : parse_rows(own.out)) ASSERT_NEAR(norm(v), recs.back().data.true_field, 0.3);
  const RunResult cold = cli({"apply", "warm", "--temperature", "5"}, dir / "clean.csv");
  ASSERT_EQ(cold.exit_code, 0) << cold.err;
  EXPECT_NE(cold.out, own.out);
  const RunResult far = cli({"apply", "warm", "--temperature", "90"}, dir / "clean.csv");
  EXPECT_EQ(far.exit_code, 1);
  EXPECT_NE(far.err.find("temperature-out-of-range"), std::string::npos) << far.err;

  ASSERT_EQ(cli({"get", "warm", "--output", (dir / "cal.json").string(), "--quiet"}).exit_code, 0);
  const RunResult off =
      run_cli({"apply", "--calibration", (dir / "cal.json").string(), "--temperature", "5"}, dir,
              {}, dir / "clean.csv");
  ASSERT_EQ(off.exit_code, 0) << off.err;
  EXPECT_NE(off.err.find("applied as given"), std::string::npos) << off.err;
  EXPECT_EQ(off.out, own.out) << "the file's calibration (made at 41 \xC2\xB0"
                                 "C) as it is";

  const RunResult drift = cli({"drift", "warm"});
  ASSERT_EQ(drift.exit_code, 0) << drift.err;
  EXPECT_NE(drift.out.find("session scatter"), std::string::npos) << drift.out;
  EXPECT_NE(drift.out.find("offsets compared at"), std::string::npos) << drift.out;
}

// export --temperature C is the device export route's temperature_c: the file on stdout is the
// server's answer to …/export?temperature_c=C byte for byte, and its offset the one GET
// …/calibration?temperature_c=C compensated (at 5 °C, ≈ 0.2·36 = 7 µT on x from the newest
// calibration's own 41 °C, so a file without the parameter would not match). The route's
// refusals come through as the CLI's server errors: exit 1, one line with the slug, nothing on
// stdout and no --output file — beyond the calibrated range (temperature-out-of-range), and on a
// device without a thermal model (no-thermal-model); a non-number is a usage error (2).
TEST_F(WithServer, ExportAtATemperatureIsTheRoutesCompensatedFile) {
  upload_thermal_sessions("warm-x");
  ASSERT_FALSE(HasFailure());
  auto http = server.make_client();
  const RunResult cold = cli({"export", "warm-x", "--target", "json", "--temperature", "5"});
  ASSERT_EQ(cold.exit_code, 0) << cold.err;
  const auto served =
      http->Get("/v1/devices/warm-x/calibration/export?target=json&temperature_c=5");
  ASSERT_TRUE(served && served->status == 200);
  EXPECT_EQ(cold.out, served->body) << "the server's file, byte for byte";
  const auto fetched = http->Get("/v1/devices/warm-x/calibration?temperature_c=5");
  ASSERT_TRUE(fetched && fetched->status == 200);
  const json compensated = json::parse(fetched->body)["calibration"]["offset"];
  EXPECT_EQ(cold.out_json()["offset"], compensated) << cold.out;
  const RunResult plain = cli({"export", "warm-x", "--target", "json"});
  ASSERT_EQ(plain.exit_code, 0) << plain.err;
  EXPECT_NE(plain.out_json()["offset"], compensated) << "the parameter must reach the route";

  const auto out = dir / "far.json";
  const RunResult far = cli(
      {"export", "warm-x", "--target", "json", "--temperature", "90", "--output", out.string()});
  EXPECT_EQ(far.exit_code, 1);
  expect_one_line_reason(far, "HTTP 422 temperature-out-of-range");
  EXPECT_TRUE(far.out.empty()) << far.out;
  EXPECT_FALSE(std::filesystem::exists(out)) << "nothing written";

  write_recording(dir / "one.csv", 58);
  ASSERT_EQ(cli({"upload", "cold-1", (dir / "one.csv").string(), "--quiet"}).exit_code, 0);
  const RunResult none = cli({"export", "cold-1", "--target", "px4", "--temperature", "20"});
  EXPECT_EQ(none.exit_code, 1);
  expect_one_line_reason(none, "HTTP 422 no-thermal-model");
  EXPECT_TRUE(none.out.empty()) << none.out;

  const RunResult word = cli({"export", "warm-x", "--target", "json", "--temperature", "warm"});
  EXPECT_EQ(word.exit_code, 2);
  expect_one_line_reason(word, "--temperature must be a number");
}

// Every number a table prints carries its unit: the same recording uploaded in µT and, scaled by
// 1000, in nT gives the same FIELD digits, told apart only by the unit after them.
TEST_F(WithServer, TablesPrintUnitsAfterNumbers) {
  const auto data = write_recording(dir / "ut.csv", 41);
  std::vector<Vec3> nano = data.raw;
  for (auto& v : nano)
    for (double& x : v) x *= 1000.0;
  write_all(dir / "nt.csv", wire::samples_to_csv(nano));
  ASSERT_EQ(cli({"upload", "in-ut", (dir / "ut.csv").string(), "--quiet"}).exit_code, 0);
  ASSERT_EQ(
      cli({"upload", "in-nt", (dir / "nt.csv").string(), "--unit", "nT", "--quiet"}).exit_code, 0);
  const std::string micro = " \xC2\xB5T";
  const RunResult devices = cli({"devices"});
  ASSERT_EQ(devices.exit_code, 0) << devices.err;
  std::istringstream lines(devices.out);
  int checked = 0;
  for (std::string line; std::getline(lines, line);) {
    if (line.rfind("in-ut ", 0) == 0) {
      EXPECT_NE(line.find(micro), std::string::npos) << line;
      ++checked;
    }
    if (line.rfind("in-nt ", 0) == 0) {
      EXPECT_NE(line.find(" nT"), std::string::npos) << line;
      EXPECT_EQ(line.find(micro), std::string::npos) << line;
      ++checked;
    }
  }
  EXPECT_EQ(checked, 2) << devices.out;
  const RunResult history = cli({"history", "in-nt"});
  ASSERT_EQ(history.exit_code, 0) << history.err;
  const std::string field = num_text(cli({"history", "in-nt", "--json"}).out_json());
  EXPECT_NE(history.out.find(field + " nT"), std::string::npos) << field << "\n" << history.out;
  const RunResult drift = cli({"drift", "in-ut"});
  ASSERT_EQ(drift.exit_code, 0) << drift.err;
  EXPECT_NE(drift.out.find("]" + micro), std::string::npos) << drift.out;
}

// get --at says how the calibration's recording time relates to T, not to now: Dec 1 10:00 is
// 3 d 12 h before T = Dec 4 22:00; with --policy after the Dec 5 10:00 one is 12 h after T.
TEST_F(WithServer, GetAtMeasuresTheAgeFromT) {
  write_recording(dir / "a.csv", 42);
  write_recording(dir / "b.csv", 43);
  ASSERT_EQ(cli({"upload", "aged", (dir / "a.csv").string(), "--recorded-at",
                 "2026-12-01T10:00:00Z", "--quiet"})
                .exit_code,
            0);
  ASSERT_EQ(cli({"upload", "aged", (dir / "b.csv").string(), "--recorded-at",
                 "2026-12-05T10:00:00Z", "--quiet"})
                .exit_code,
            0);
  const RunResult before = cli({"get", "aged", "--at", "2026-12-04T22:00:00Z"});
  ASSERT_EQ(before.exit_code, 0) << before.err;
  EXPECT_NE(before.out.find("recorded 2026-12-01T10:00:00Z (3 d 12 h before T = "
                            "2026-12-04T22:00:00Z)"),
            std::string::npos)
      << before.out;
  const RunResult after = cli({"get", "aged", "--at", "2026-12-04T22:00:00Z", "--policy", "after"});
  ASSERT_EQ(after.exit_code, 0) << after.err;
  EXPECT_NE(after.out.find("recorded 2026-12-05T10:00:00Z (12 h 0 min after T"), std::string::npos)
      << after.out;
  EXPECT_EQ(after.out.find(" ago)"), std::string::npos) << after.out;
  EXPECT_EQ(after.out.find("(-"), std::string::npos) << "no negative age: " << after.out;
}

// A suit that is not ready exits 4 (a script gates its take on it, as on `suit upload`), and each
// member without an accepted calibration is shown with why: its newest batch's refusal reasons,
// or that nothing was uploaded.
TEST_F(WithServer, SuitGetNotReadyExits4AndNamesTheRefusalReasons) {
  write_recording(dir / "good.csv", 44);
  write_recording(dir / "planar.csv", 45, 600, sim::Trajectory::planar);
  ASSERT_EQ(cli({"upload", "m-ok", (dir / "good.csv").string(), "--quiet"}).exit_code, 0);
  const RunResult refused = cli({"upload", "m-flat", (dir / "planar.csv").string(), "--json"});
  ASSERT_EQ(refused.exit_code, 4) << refused.err;
  const json reasons = refused.out_json()["calibration"]["reasons"];
  ASSERT_TRUE(reasons.is_array() && !reasons.empty()) << refused.out;
  ASSERT_EQ(cli({"suit", "put", "suit-n", "m-ok", "m-flat", "m-none"}).exit_code, 0);

  const RunResult table = cli({"suit", "get", "suit-n"});
  EXPECT_EQ(table.exit_code, 4) << table.out << table.err;
  EXPECT_NE(table.out.find("NOT READY (1 of 3"), std::string::npos) << table.out;
  std::istringstream lines(table.out);
  int checked = 0;
  for (std::string line; std::getline(lines, line);) {
    if (line.rfind("m-flat ", 0) == 0) {
      EXPECT_NE(line.find(" refused: " + reasons[0].get<std::string>()), std::string::npos) << line;
      ++checked;
    }
    if (line.rfind("m-none ", 0) == 0) {
      EXPECT_NE(line.find("no batch uploaded yet"), std::string::npos) << line;
      ++checked;
    }
  }
  EXPECT_EQ(checked, 2) << table.out;
  EXPECT_EQ(cli({"suit", "get", "suit-n", "--json"}).exit_code, 4);
  ASSERT_EQ(cli({"suit", "put", "suit-y", "m-ok"}).exit_code, 0);
  EXPECT_EQ(cli({"suit", "get", "suit-y"}).exit_code, 0) << "a ready suit exits 0";
}

// A suit upload of 12 devices, then the suit view says ready.
TEST_F(WithServer, SuitOfTwelveDevicesPutUploadGet) {
  std::vector<std::string> put{"suit", "put", "suit-a"};
  std::vector<std::string> upload{"suit", "upload", "suit-a"};
  for (int i = 1; i <= 12; ++i) {
    const std::string id = numbered("imu-", 100 + i);
    put.push_back(id + numbered("=segment_", i));
    const auto path = dir / (id + ".csv");
    write_recording(path, 400 + static_cast<std::uint64_t>(i), 400,
                    sim::Trajectory::random_orientations,
                    sim::random_device(400 + static_cast<std::uint64_t>(i)));
    upload.push_back(id + "=" + path.string());
  }
  const RunResult p = cli(put);
  ASSERT_EQ(p.exit_code, 0) << p.err;
  EXPECT_NE(p.out.find("12 devices"), std::string::npos) << p.out;

  const RunResult before = cli({"suit", "get", "suit-a", "--json"});
  ASSERT_EQ(before.exit_code, 4) << "not ready gates a take " << before.err;
  EXPECT_EQ(before.out_json()["ready"], false) << "nothing uploaded yet";

  const RunResult members = cli({"suit", "get", "suit-a", "--members"});
  ASSERT_EQ(members.exit_code, 0) << members.err;
  EXPECT_NE(members.out.find("segment_12"), std::string::npos) << members.out;

  upload.push_back("--recorded-at");
  upload.push_back(wire::format_rfc3339(now_us() - 60'000'000));
  const RunResult u = cli(upload);
  ASSERT_EQ(u.exit_code, 0) << u.out << u.err;
  EXPECT_NE(u.out.find("READY"), std::string::npos) << u.out;

  const RunResult g = cli({"suit", "get", "suit-a", "--json"});
  ASSERT_EQ(g.exit_code, 0) << g.err;
  const json doc = g.out_json();
  ASSERT_TRUE(doc.is_object()) << g.out;
  EXPECT_EQ(doc["ready"], true);
  EXPECT_EQ(doc["devices"].size(), 12u);
  const RunResult table = cli({"suit", "get", "suit-a"});
  EXPECT_EQ(table.exit_code, 0) << table.err;
  EXPECT_NE(table.out.find("READY (12 of 12"), std::string::npos) << table.out;

  const RunResult del = cli({"suit", "delete", "suit-a"});
  EXPECT_EQ(del.exit_code, 0) << del.err;
  const RunResult gone = cli({"suit", "get", "suit-a"});
  EXPECT_EQ(gone.exit_code, 1);
  expect_one_line_reason(gone, "HTTP 404");
}

// RMS over every component of rows[i] − expected[i] (the first three columns of rows).
double rms_difference(const std::vector<std::vector<double>>& rows,
                      const std::vector<Vec3>& expected) {
  double sum = 0.0;
  for (std::size_t i = 0; i < rows.size(); ++i)
    for (int k = 0; k < 3; ++k) sum += std::pow(rows[i][k] - expected[i][k], 2);
  return std::sqrt(sum / (3.0 * static_cast<double>(rows.size())));
}

Mat3 mat_from_json(const json& m) {
  Mat3 out{};
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) out[r][c] = m[r][c].get<double>();
  return out;
}

Vec3 apply_matrix(const Mat3& m, const Vec3& v) {
  Vec3 out{};
  for (int r = 0; r < 3; ++r) out[r] = m[r][0] * v[0] + m[r][1] * v[1] + m[r][2] * v[2];
  return out;
}

Mat3 product(const Mat3& a, const Mat3& b) {
  Mat3 out{};
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c)
      for (int k = 0; k < 3; ++k) out[r][c] += a[r][k] * b[k][c];
  return out;
}

// A 6-column simulated MPU-9250 uploaded with the CLI: the answer, `get` and `--json` show the
// alignment (datasheet axis map "+y,+x,-z"); `apply --frame imu` on the same raw samples writes
// matrix·soft_iron·(raw − offset), which is the simulator's true field in the accelerometer frame,
// Q·F·d (Q the true mag→accel rotation, F the true calibrated field, d the true direction in the
// magnetometer frame), within a tolerance derived from the noise:
//   noise: raw carries n ~ N(0, σ²I), σ = 0.5 µT; the output carries Q·A·n, whose rms per
//     component is σ·‖A‖_F/√3 (Q orthogonal). The sample rms of 3N = 1800 components scatters by
//     1/√(2·1800) ≈ 1.7 %; 10 % (6 of those) covers it.
//   estimation: the calibration's own 1σ as the server reports it — offset (|offset_std|/√3 per
//     component), field and radii (field_std/√3, |radii_std|/√3) and the rotation (|δθ| with
//     components misalignment_angles_std_deg; a rotation error δθ moves a vector of length F by
//     F·|δθ|·√(2/3) on average over directions, F·|δθ|·√2/3 per component) — added in quadrature,
//     four times that for a single draw.
// The same comparison with the axis map alone (no fine rotation: the 1–3° mounting error left)
// must exceed that tolerance, so the check can tell a missing fine rotation.
TEST_F(WithServer, SixColumnUploadShowsTheAlignmentAndApplyWritesTheImuFrame) {
  const auto data = write_imu_recording(dir / "imu.csv", 51);
  const std::string path = (dir / "imu.csv").string();
  const RunResult up = cli({"upload", "imu-a", path, "--accel-convention", "specific_force"});
  ASSERT_EQ(up.exit_code, 0) << up.err;
  for (const char* shown : {"axis map", "+y,+x,-z", "misalignment", "dip", "heading 1\xCF\x83",
                            "static samples", "identified: the field in the IMU"})
    EXPECT_NE(up.out.find(shown), std::string::npos) << shown << "\n" << up.out;

  const RunResult js =
      cli({"upload", "imu-a", path, "--accel-convention", "specific_force", "--json"});
  ASSERT_EQ(js.exit_code, 0) << js.err;  // the same request: the first answer replayed
  const json answer = js.out_json();
  ASSERT_TRUE(answer.is_object()) << js.out;
  const json& cal = answer["calibration"];
  ASSERT_TRUE(cal.contains("alignment")) << js.out;
  EXPECT_EQ(cal["alignment"]["axis_map"], "+y,+x,-z");
  EXPECT_EQ(cal["alignment"]["identified"], true);

  const RunResult get = cli({"get", "imu-a"});
  ASSERT_EQ(get.exit_code, 0) << get.err;
  EXPECT_NE(get.out.find("+y,+x,-z"), std::string::npos) << get.out;
  EXPECT_NE(get.out.find("heading 1\xCF\x83"), std::string::npos) << get.out;

  const RunResult applied = cli({"apply", "imu-a", "--frame", "imu"}, dir / "imu.csv");
  ASSERT_EQ(applied.exit_code, 0) << applied.err;
  const auto rows = parse_wide_rows(applied.out);
  ASSERT_EQ(rows.size(), data.mag.raw.size());

  // Exactly matrix · soft_iron · (raw − offset) of the stored calibration.
  const Mat3 matrix = mat_from_json(cal["alignment"]["matrix"]);
  const Mat3 soft_iron = mat_from_json(cal["soft_iron"]);
  const Vec3 offset{cal["offset"][0].get<double>(), cal["offset"][1].get<double>(),
                    cal["offset"][2].get<double>()};
  const auto calibrated = [&](const Mat3& m) {
    std::vector<Vec3> out;
    for (const Vec3& raw : data.mag.raw)
      out.push_back(apply_matrix(m, {raw[0] - offset[0], raw[1] - offset[1], raw[2] - offset[2]}));
    return out;
  };
  EXPECT_LT(rms_difference(rows, calibrated(product(matrix, soft_iron))), 1e-9);

  // Against the truth, Q·F·d.
  std::vector<Vec3> truth;
  for (const Vec3& d : data.mag.body_direction)
    truth.push_back(apply_matrix(
        data.accelerometer.mag_to_accel,
        {data.mag.true_field * d[0], data.mag.true_field * d[1], data.mag.true_field * d[2]}));
  double a_frobenius = 0.0;
  for (const Vec3& row : data.mag.true_soft_iron)
    for (double v : row) a_frobenius += v * v;
  const double noise_part = 1.1 * kImuMagNoiseUt * std::sqrt(a_frobenius / 3.0);
  const json& unc = cal["uncertainty"];
  const auto norm2 = [](const json& v) {
    return std::pow(v[0].get<double>(), 2) + std::pow(v[1].get<double>(), 2) +
           std::pow(v[2].get<double>(), 2);
  };
  constexpr double kRadiansPerDegree = 3.14159265358979323846 / 180.0;
  const double rotation_sigma =
      std::sqrt(norm2(cal["alignment"]["misalignment_angles_std_deg"])) * kRadiansPerDegree;
  const double estimation_part =
      4.0 *
      std::sqrt(norm2(unc["offset_std"]) / 3.0 + std::pow(unc["field_std"].get<double>(), 2) / 3.0 +
                norm2(unc["radii_std"]) / 3.0 +
                std::pow(data.mag.true_field * rotation_sigma * std::sqrt(2.0) / 3.0, 2));
  const double tolerance = std::hypot(noise_part, estimation_part);
  EXPECT_LT(rms_difference(rows, truth), tolerance);
  const Mat3 axis_map = mat_from_json(cal["alignment"]["axis_map_matrix"]);
  std::vector<std::vector<double>> axis_map_rows;
  for (const Vec3& v : calibrated(product(axis_map, soft_iron)))
    axis_map_rows.push_back({v[0], v[1], v[2]});
  EXPECT_GT(rms_difference(axis_map_rows, truth), tolerance)
      << "the axis map alone must fail the check (mounting error "
      << sim::rotation_angle_deg(data.accelerometer.mag_to_accel, sim::mpu9250_axis_map())
      << "\xC2\xB0)";
}

// apply --frame imu on a device whose calibration has no alignment (a 3-column upload): exit 4,
// one line naming why, nothing on stdout.
TEST_F(WithServer, ApplyFrameImuWithoutAlignmentIsRefused) {
  write_recording(dir / "mag.csv", 52);
  ASSERT_EQ(cli({"upload", "imu-b", (dir / "mag.csv").string(), "--quiet"}).exit_code, 0);
  const RunResult r = cli({"apply", "imu-b", "--frame", "imu"}, dir / "mag.csv");
  EXPECT_EQ(r.exit_code, 4);
  expect_one_line_reason(r, "imu-b batch");
  EXPECT_NE(r.err.find("has no alignment with the accelerometer"), std::string::npos) << r.err;
  EXPECT_TRUE(r.out.empty()) << r.out;
  // --accel-convention with a 3-column file: a usage error, nothing sent.
  const RunResult unused =
      cli({"upload", "imu-b", (dir / "mag.csv").string(), "--accel-convention", "gravity"});
  EXPECT_EQ(unused.exit_code, 2);
  expect_one_line_reason(unused, "--accel-convention needs accelerometer columns");
}

// A calibration the server refused reaches `apply --calibration` as a saved answer: `upload
// --json` of the batch (its `calibration`, refused; `apply` reads a file holding one under
// "calibration"). Applied in either frame it would write rows that look calibrated from numbers
// the verdict rejects: exit 4, one line with the calibration's reasons, nothing on stdout. Here a
// 6-column MPU-9250 recording uploaded in the wrong unit (--unit nT: F = 0.05 µT,
// implausible_field); its alignment is identified (it uses directions only), so the IMU frame too
// is refused for the calibration's verdict. The same answer marked accepted is applied, so the
// refusal is the verdict's and not the file's; with DEVICE the server hands out accepted
// calibrations only (404 no-calibration, exit 1).
TEST_F(WithServer, ApplyRefusesARefusedCalibrationInEitherFrame) {
  const auto data = write_imu_recording(dir / "imu.csv", 57);
  const RunResult up =
      cli({"upload", "imu-r", (dir / "imu.csv").string(), "--unit", "nT", "--json"});
  ASSERT_EQ(up.exit_code, 4) << up.out << up.err;
  const json answer = up.out_json();
  ASSERT_TRUE(answer.is_object()) << up.out;
  ASSERT_EQ(answer["calibration"]["accepted"], false) << up.out;
  ASSERT_EQ(answer["calibration"]["alignment"]["identified"], true) << up.out;
  std::string reasons;
  for (const json& r : answer["calibration"]["reasons"])
    reasons += (reasons.empty() ? "" : ", ") + r.get<std::string>();
  EXPECT_NE(reasons.find("implausible_field"), std::string::npos) << reasons;
  write_all(dir / "refused.json", up.out);
  for (const char* frame : {"mag", "imu"}) {
    const RunResult r =
        run_cli({"apply", "--calibration", (dir / "refused.json").string(), "--frame", frame}, dir,
                {}, dir / "imu.csv");
    EXPECT_EQ(r.exit_code, 4) << frame << "\n" << r.err;
    expect_one_line_reason(
        r, "the calibration of " + (dir / "refused.json").string() + " is refused: " + reasons);
    EXPECT_TRUE(r.out.empty()) << frame;
  }
  const RunResult by_default = run_cli({"apply", "--calibration", (dir / "refused.json").string()},
                                       dir, {}, dir / "imu.csv");
  EXPECT_EQ(by_default.exit_code, 4) << "--frame mag is the default";
  EXPECT_TRUE(by_default.out.empty());

  json accepted = answer;
  accepted["calibration"]["accepted"] = true;
  accepted["calibration"]["reasons"] = json::array();
  write_all(dir / "accepted.json", accepted.dump());
  const RunResult applied = run_cli({"apply", "--calibration", (dir / "accepted.json").string()},
                                    dir, {}, dir / "imu.csv");
  ASSERT_EQ(applied.exit_code, 0) << applied.err;
  EXPECT_EQ(parse_wide_rows(applied.out).size(), data.mag.raw.size());

  const RunResult device = cli({"apply", "imu-r"}, dir / "imu.csv");
  EXPECT_EQ(device.exit_code, 1);
  expect_one_line_reason(device, "no-calibration");
  EXPECT_TRUE(device.out.empty());
}

// export --frame imu / suit export --frame imu: the route's frame=imu through the CLI. The file on
// stdout is the server's, byte for byte; the IMU-frame rule's refusals (no alignment; a suit member
// without one) exit 4 as apply --frame imu does, with one line naming the device and the slug; a
// frame that is neither mag nor imu is a usage error (2) before anything is sent.
TEST_F(WithServer, ExportFrameImuFollowsTheRouteAndTheRule) {
  write_imu_recording(dir / "imu.csv", 55);
  write_recording(dir / "mag.csv", 56);
  ASSERT_EQ(cli({"upload", "imu-e", (dir / "imu.csv").string(), "--quiet"}).exit_code, 0);
  ASSERT_EQ(cli({"upload", "imu-f", (dir / "mag.csv").string(), "--quiet"}).exit_code, 0);
  auto http = server.make_client();
  const std::string route = "/v1/devices/imu-e/calibration/export?target=";

  const RunResult imu = cli({"export", "imu-e", "--target", "json", "--frame", "imu"});
  ASSERT_EQ(imu.exit_code, 0) << imu.err;
  auto served = http->Get(route + "json&frame=imu");
  ASSERT_TRUE(served && served->status == 200);
  EXPECT_EQ(imu.out, served->body) << "the server's file, byte for byte";
  const RunResult get = cli({"get", "imu-e", "--json"});
  ASSERT_EQ(get.exit_code, 0) << get.err;
  EXPECT_EQ(imu.out_json()["alignment"], get.out_json()["calibration"]["alignment"]["matrix"]);

  const RunResult mag = cli({"export", "imu-e", "--target", "json", "--frame", "mag"});
  ASSERT_EQ(mag.exit_code, 0) << mag.err;
  EXPECT_TRUE(mag.out_json()["alignment"].is_null()) << mag.out;
  EXPECT_EQ(mag.out, cli({"export", "imu-e", "--target", "json"}).out);

  const RunResult px4 = cli({"export", "imu-e", "--target", "px4", "--frame", "imu"});
  ASSERT_EQ(px4.exit_code, 0) << px4.err;
  EXPECT_NE(px4.out.find("CAL_MAG0_ROT"), std::string::npos) << px4.out;
  EXPECT_NE(px4.err.find("magcal: lost: "), std::string::npos) << "the fine rotation is lost";

  const RunResult none = cli({"export", "imu-f", "--target", "json", "--frame", "imu"});
  EXPECT_EQ(none.exit_code, 4);
  expect_one_line_reason(none, "no-alignment");
  EXPECT_NE(none.err.find("'imu-f'"), std::string::npos) << none.err;
  EXPECT_TRUE(none.out.empty()) << none.out;

  for (const char* bad : {"world", "IMU", ""}) {
    const RunResult r = cli({"export", "imu-e", "--target", "px4", "--frame", bad});
    EXPECT_EQ(r.exit_code, 2) << bad;
    expect_one_line_reason(r, "--frame must be mag");
    const RunResult s = cli({"suit", "export", "rig", "--target", "px4", "--frame", bad});
    EXPECT_EQ(s.exit_code, 2) << bad;
  }

  ASSERT_EQ(cli({"suit", "put", "rig", "imu-e=arm", "imu-f=leg"}).exit_code, 0);
  const RunResult refused = cli({"suit", "export", "rig", "--target", "px4", "--frame", "imu"});
  EXPECT_EQ(refused.exit_code, 4);
  expect_one_line_reason(refused, "members-without-alignment");
  EXPECT_NE(refused.err.find("'imu-f'"), std::string::npos) << refused.err;
  EXPECT_TRUE(refused.out.empty());
  const RunResult skipped = cli({"suit", "export", "rig", "--target", "px4", "--frame", "imu",
                                 "--skip-uncalibrated", "--output", (dir / "rig.tar").string()});
  ASSERT_EQ(skipped.exit_code, 0) << skipped.err;
  const std::string archive = read_all(dir / "rig.tar");
  EXPECT_NE(archive.find("imu-e-px4.params"), std::string::npos);
  EXPECT_EQ(archive.find("imu-f-px4.params"), std::string::npos);
  EXPECT_NE(skipped.err.find("imu-f"), std::string::npos) << "the member left out is named";
  auto served_tar =
      http->Get("/v1/suits/rig/calibration/export?target=px4&frame=imu&skip_uncalibrated=true");
  ASSERT_TRUE(served_tar && served_tar->status == 200);
  EXPECT_EQ(archive, served_tar->body);
}

// suit upload with a 6-column file: that member's batch carries the accelerometer (its answer has
// the alignment), a 3-column member stays magnetometer-only.
TEST_F(WithServer, SuitUploadSendsTheAccelerometerOfSixColumnFiles) {
  ASSERT_EQ(cli({"suit", "put", "rig", "imu-c=arm", "imu-d=leg"}).exit_code, 0);
  write_imu_recording(dir / "c.csv", 53);
  write_recording(dir / "d.csv", 54);
  const RunResult u =
      cli({"suit", "upload", "rig", "imu-c=" + (dir / "c.csv").string(),
           "imu-d=" + (dir / "d.csv").string(), "--accel-convention", "specific_force", "--json"});
  ASSERT_EQ(u.exit_code, 0) << u.out << u.err;
  const json answer = u.out_json();
  ASSERT_TRUE(answer.is_object()) << u.out;
  for (const json& d : answer["devices"]) {
    if (d["device_id"] == "imu-c")
      EXPECT_EQ(d["calibration"]["alignment"]["axis_map"], "+y,+x,-z") << d.dump();
    else
      EXPECT_FALSE(d["calibration"].contains("alignment")) << d.dump();
  }
}

}  // namespace
}  // namespace magcal::clitest
