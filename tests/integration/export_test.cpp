// The export routes through the real magcald: a simulated batch is uploaded, every target's file is
// fetched over HTTP, PARSED with the target's own reader and applied with the target's own formula
// (tests/export/target_models.hpp, each transcribed from the target's source), and compared with
// magcald's calibrated field A·(raw − b) of the calibration GET …/calibration serves.
//
// Tolerance. The exporter writes shortest round-trip decimals, so a parsed file holds the served
// calibration's doubles bit for bit; what remains is double arithmetic on offsets up to ~6× the
// field (a few 1e-15 relative). kRelative = 1e-6 is the contract; anything above 1e-12 is a bug.
// Targets that keep integers (Betaflight, INAV) are checked for what they keep (the offset to the
// nearest count: |error| ≤ 0.5 count by rounding) and for saying what they lose.
#include <cmath>
#include <string>
#include <vector>

#include "integration_support.hpp"
#include "magcal/wire.hpp"
#include "target_models.hpp"

namespace magcal::itest {
namespace {

namespace tm = magcal::target_models;

constexpr double kRelative = 1e-6;
constexpr double kCountsPerMicrotesla = 6.67;  // AK8963 at 16 bit, as the simulator's default
constexpr char kDevice[] = "exp-01";
const std::string kExport = std::string("/v1/devices/") + kDevice + "/calibration/export";

// Offsets 4–6× the 50 µT field and strong soft iron: an added instead of subtracted offset, S·u −
// h instead of S·(u − h) or a transposed matrix cannot hide.
sim::Device strong_device() {
  sim::Device d;
  d.offset = {220.0, -150.0, 310.0};
  d.soft_iron = {{{1.45, 0.18, -0.12}, {0.18, 0.80, 0.15}, {-0.12, 0.15, 1.10}}};
  return d;
}

std::vector<Vec3> strong_samples(std::uint64_t seed, Unit unit = Unit::microtesla) {
  sim::Options o;
  o.samples = kGoodSamples;
  o.seed = seed;
  o.unit = unit;
  o.record_truth = false;
  return sim::simulate(strong_device(), o).raw;
}

Vec3 scaled(const Vec3& v, double s) { return {v[0] * s, v[1] * s, v[2] * s}; }
double norm(const Vec3& v) { return std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]); }

void expect_field(const Vec3& got, const Vec3& want, const std::string& where) {
  const Vec3 d{got[0] - want[0], got[1] - want[1], got[2] - want[2]};
  EXPECT_LE(norm(d), kRelative * norm(want)) << where;
}

bool mentions(const std::vector<std::string>& sentences, const std::string& word) {
  for (const std::string& s : sentences)
    if (s.find(word) != std::string::npos) return true;
  return false;
}

class ExportTest : public ServerTest {
 protected:
  void SetUp() override {
    ServerTest::SetUp();
    if (HasFatalFailure()) return;
    samples_ = strong_samples(41);
    ASSERT_FALSE(upload(kDevice, samples_).is_null());
    auto r = http().Get(std::string("/v1/devices/") + kDevice + "/calibration");
    ASSERT_TRUE(r && r->status == 200) << describe(r);
    auto c = wire::calibration_from_json(body_of(r)["calibration"], nullptr);
    ASSERT_TRUE(c) << r->body;
    calibration_ = *c;
    ASSERT_TRUE(calibration_.accepted);
  }

  // GET …/export?target=…&extra; fails the test unless 200.
  httplib::Result fetch(const std::string& target, const std::string& extra = "") {
    auto r = http().Get(kExport + "?target=" + target + extra);
    EXPECT_TRUE(r && r->status == 200) << target << ": " << describe(r);
    return r;
  }

  Vec3 calibrated(const Vec3& raw) const { return apply(calibration_, raw); }

  std::vector<Vec3> samples_;
  Calibration calibration_;
};

TEST_F(ExportTest, ArduPilotParametersReproduceTheFieldInMilligauss) {
  auto r = fetch("ardupilot", "&instance=2&device_id_param=97539");
  ASSERT_TRUE(r && r->status == 200);
  EXPECT_EQ(r->get_header_value("Content-Disposition"),
            "attachment; filename=\"exp-01-ardupilot.parm\"");
  const auto params = tm::parse_mission_planner(r->body);
  EXPECT_EQ(params.at("COMPASS_DEV_ID2"), 97539.0);
  for (const Vec3& raw : samples_)  // 1 µT = 10 mG
    expect_field(tm::ardupilot_correct(params, 2, scaled(raw, 10.0)), scaled(calibrated(raw), 10.0),
                 "ardupilot");
  EXPECT_TRUE(lost_headers(r).empty());
}

TEST_F(ExportTest, Px4ParametersReproduceTheFieldInGauss) {
  auto r = fetch("px4", "&instance=1&mavlink_system_id=3");
  ASSERT_TRUE(r && r->status == 200);
  EXPECT_FALSE(tm::parse_qgc(r->body, 1)) << "rows must carry vehicle id 3";
  const auto rows = tm::parse_qgc(r->body, 3);
  ASSERT_TRUE(rows) << r->body;
  const tm::Px4Magnetometer mag = tm::px4_from_params(*rows, 1);
  for (const Vec3& raw : samples_)  // 1 µT = 0.01 G
    expect_field(mag.correct(scaled(raw, 0.01)), scaled(calibrated(raw), 0.01), "px4");
}

TEST_F(ExportTest, FusionMatlabSlimeVrAndJsonReproduceTheField) {
  auto fusion = fetch("fusion");
  ASSERT_TRUE(fusion && fusion->status == 200);
  const auto soft = tm::parse_c_initialiser(fusion->body, "softIronMatrix");
  const auto hard = tm::parse_c_initialiser(fusion->body, "hardIronOffset");
  for (const Vec3& raw : samples_)
    expect_field(tm::fusion_model_magnetic(soft, hard, raw), calibrated(raw), "fusion");

  auto matlab = fetch("matlab");
  ASSERT_TRUE(matlab && matlab->status == 200);
  const auto a = tm::parse_matlab(matlab->body, "A");
  const auto b = tm::parse_matlab(matlab->body, "b");
  for (const Vec3& raw : samples_)
    expect_field(tm::matlab_calibrate(a, b, raw), calibrated(raw), "matlab");

  auto slime = fetch("slimevr", "&counts_per_ut=6.67");
  ASSERT_TRUE(slime && slime->status == 200);
  const auto m_b = tm::parse_c_initialiser(slime->body, "M_B");
  const auto m_ainv = tm::parse_c_initialiser(slime->body, "M_Ainv");
  for (const Vec3& raw : samples_) {
    // SlimeVR remaps the AK8963's axes to (my, mx, −mz) before its correction.
    const Vec3 c = scaled(calibrated(raw), kCountsPerMicrotesla);
    expect_field(tm::slimevr_mag(m_b, m_ainv, scaled(raw, kCountsPerMicrotesla)),
                 Vec3{c[1], c[0], -c[2]}, "slimevr");
  }

  auto json_file = fetch("json");
  ASSERT_TRUE(json_file && json_file->status == 200);
  EXPECT_EQ(media_type(json_file->get_header_value("Content-Type")), "application/json");
  const json doc = body_of(json_file);
  const auto m = doc.at("matrix").get<std::vector<std::vector<double>>>();
  const auto off = doc.at("offset").get<std::vector<double>>();
  for (const Vec3& raw : samples_) {
    Vec3 out{};
    for (int i = 0; i < 3; ++i)
      for (int k = 0; k < 3; ++k) out[i] += m[i][k] * (raw[k] - off[k]);
    expect_field(out, calibrated(raw), "json");
  }
}

TEST_F(ExportTest, CountTargetsKeepTheOffsetAndSayWhatIsLostInAHeader) {
  auto bf = fetch("betaflight", "&counts_per_ut=6.67");
  ASSERT_TRUE(bf && bf->status == 200);
  const auto cli = tm::parse_cli(bf->body);
  const auto zero = tm::parse_c_initialiser("x = {" + cli.at("mag_calibration") + "}", "x");
  ASSERT_EQ(zero.size(), 3u);
  for (int i = 0; i < 3; ++i)
    EXPECT_LE(std::abs(zero[i] - calibration_.offset[i] * kCountsPerMicrotesla), 0.5);
  EXPECT_TRUE(mentions(lost_headers(bf), "soft iron")) << bf->body;

  auto inav = fetch("inav", "&counts_per_ut=6.67");
  ASSERT_TRUE(inav && inav->status == 200);
  const auto inav_cli = tm::parse_cli(inav->body);
  const char axes[] = {'x', 'y', 'z'};
  for (int i = 0; i < 3; ++i)
    EXPECT_LE(std::abs(std::stoi(inav_cli.at(std::string("magzero_") + axes[i])) -
                       calibration_.offset[i] * kCountsPerMicrotesla),
              0.5);
  EXPECT_TRUE(mentions(lost_headers(inav), "off-diagonal")) << "the off-diagonal soft iron is lost";

  // On the wire every value is printable ASCII without ',' (wire::encode_header_text): read the
  // raw bytes, since httplib's client percent-decodes header values itself.
  test::RawConnection raw;
  std::string error;
  ASSERT_TRUE(raw.connect("127.0.0.1", server_->port(), &error)) << error;
  ASSERT_TRUE(raw.send("GET " + kExport +
                       "?target=inav&counts_per_ut=6.67 HTTP/1.1\r\nHost: x\r\n"
                       "Connection: close\r\n\r\n"));
  auto answer = raw.read_response(std::chrono::seconds(10));
  ASSERT_TRUE(answer);
  const auto [first, last] = answer->headers.equal_range("magcal-export-lost");
  ASSERT_NE(first, last);
  bool minus_encoded = false;  // the off-diagonal sentence quotes |A − I| (U+2212)
  for (auto it = first; it != last; ++it) {
    for (char c : it->second) EXPECT_TRUE(c >= 0x20 && c < 0x7f && c != ',') << it->second;
    minus_encoded |= it->second.find("%E2%88%92") != std::string::npos;
  }
  EXPECT_TRUE(minus_encoded);
}

TEST_F(ExportTest, StrongETagPerRepresentationAnd304) {
  auto a = fetch("ardupilot");
  auto b = fetch("px4");
  auto a2 = fetch("ardupilot", "&instance=2");
  ASSERT_TRUE(a && b && a2);
  const std::string etag = a->get_header_value("ETag");
  ASSERT_EQ(etag.rfind("\"", 0), 0u) << "strong, quoted: " << etag;
  EXPECT_NE(etag, b->get_header_value("ETag"));
  EXPECT_NE(etag, a2->get_header_value("ETag"));
  EXPECT_EQ(etag, fetch("ardupilot")->get_header_value("ETag")) << "same bytes, same tag";
  auto not_modified = http().Get(kExport + "?target=ardupilot", {{"If-None-Match", etag}});
  ASSERT_TRUE(not_modified);
  EXPECT_EQ(not_modified->status, 304);
  EXPECT_EQ(not_modified->get_header_value("ETag"), etag);
  EXPECT_TRUE(not_modified->body.empty());
}

TEST_F(ExportTest, SelectsLikeGetCalibration) {
  // A second batch recorded years before the first (which was recorded at its upload): ?at= between
  // the two picks the older one, as GET …/calibration does.
  ASSERT_FALSE(
      upload(kDevice, strong_samples(43), {{"recorded_at", "2020-06-01T00:00:00Z"}}).is_null());
  auto first_at = "&at=2021-01-01T00:00:00Z";
  auto old_json = fetch("json", first_at);
  auto new_json = fetch("json");
  ASSERT_TRUE(old_json && new_json);
  EXPECT_NE(body_of(old_json)["batch_id"], body_of(new_json)["batch_id"]);
  auto get =
      http().Get(std::string("/v1/devices/") + kDevice + "/calibration?at=2021-01-01T00:00:00Z");
  ASSERT_TRUE(get && get->status == 200);
  EXPECT_EQ(body_of(old_json)["batch_id"], body_of(get)["batch_id"]);
  EXPECT_TRUE(is_problem(http().Get(kExport + "?target=json&at=2020-01-01T00:00:00Z"), 404,
                         "no-calibration"));
}

// ?temperature_c= goes through the same selection: a calibration recorded without a temperature
// cannot be compensated, and the export refuses exactly as GET …/calibration does.
TEST_F(ExportTest, TemperatureGoesThroughTheSameSelection) {
  auto get = http().Get(std::string("/v1/devices/") + kDevice + "/calibration?temperature_c=30");
  auto exported = http().Get(kExport + "?target=json&temperature_c=30");
  ASSERT_TRUE(get && exported);
  EXPECT_EQ(get->status, 422) << describe(get);
  EXPECT_EQ(exported->status, get->status) << describe(exported);
  EXPECT_EQ(body_of(exported)["type"], body_of(get)["type"]);
}

TEST_F(ExportTest, MalformedRequestsAre400) {
  EXPECT_TRUE(is_problem(http().Get(kExport), 400, "invalid-parameter"));
  EXPECT_TRUE(is_problem(http().Get(kExport + "?target=mavlink"), 400, "unknown-target"));
  EXPECT_TRUE(is_problem(http().Get(kExport + "?target=json&units=uT"), 400, "unknown-parameter"));
  EXPECT_TRUE(
      is_problem(http().Get(kExport + "?target=json&target=px4"), 400, "invalid-parameter"));
  EXPECT_TRUE(is_problem(http().Get(kExport + "?target=ardupilot&instance=4"), 400,
                         "instance-out-of-range"));
  EXPECT_TRUE(
      is_problem(http().Get(kExport + "?target=ardupilot&instance=x"), 400, "invalid-parameter"));
  EXPECT_TRUE(is_problem(http().Get(kExport + "?target=fusion&instance=1"), 400, "invalid-option"));
  EXPECT_TRUE(
      is_problem(http().Get(kExport + "?target=px4&device_id_param=-1"), 400, "invalid-option"));
  EXPECT_TRUE(
      is_problem(http().Get(kExport + "?target=slimevr&counts_per_ut=0"), 400, "invalid-option"));
  EXPECT_TRUE(
      is_problem(http().Get(kExport + "?target=px4&mavlink_system_id=300"), 400, "invalid-option"));
  EXPECT_TRUE(
      is_problem(http().Get(kExport + "?target=json&policy=after"), 400, "invalid-parameter"));
  EXPECT_TRUE(is_problem(http().Get("/v1/devices/bad%20id/calibration/export?target=json"), 400,
                         "invalid-device-id"));
  EXPECT_TRUE(is_problem(http().Get("/v1/devices/nobody/calibration/export?target=json"), 404,
                         "unknown-device"));
}

TEST_F(ExportTest, CountsWithoutCountsPerUtAre422) {
  ASSERT_FALSE(
      upload("exp-counts", strong_samples(44, Unit::counts), {{"unit", "counts"}}).is_null());
  const std::string path = "/v1/devices/exp-counts/calibration/export?target=";
  EXPECT_TRUE(is_problem(http().Get(path + "ardupilot"), 422, "counts-per-ut-required"));
  EXPECT_TRUE(is_problem(http().Get(path + "px4"), 422, "counts-per-ut-required"));
  EXPECT_TRUE(
      is_problem(http().Get(kExport + "?target=betaflight"), 422, "counts-per-ut-required"));
  auto ok = http().Get(path + "betaflight");
  EXPECT_TRUE(ok && ok->status == 200) << describe(ok);
  auto ap = http().Get(path + "ardupilot&counts_per_ut=6.67");
  EXPECT_TRUE(ap && ap->status == 200) << describe(ap);
}

}  // namespace
}  // namespace magcal::itest
