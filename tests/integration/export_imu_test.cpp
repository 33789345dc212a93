// export_imu_test.cpp — exports in the IMU frame (?frame=imu) through the real magcald: a simulated
// MPU-9250 (magnetometer + accelerometer, the datasheet axis map "+y,+x,-z" times a 1–3° mounting
// error) is uploaded as 6-column CSV; its PX4 and ArduPilot files with frame=imu must carry the
// orientation enum of that axis map and be, byte for byte, what the exporter library writes for the
// served calibration and its served alignment matrix (export_calibration(cal, R) computed here).
// frame=mag (and no frame) is today's file; the rule's refusals (no alignment, not identified), a
// bad frame value and the suit's members-without-alignment are checked by status and slug.
//
// No tolerance is needed for the library comparison: the server and the test call the same
// exporter on the same doubles (the served document round-trips them exactly), so the bodies are
// equal or the server applied something else. The firmware-model check (applying the parsed file
// with ArduPilot's and PX4's own formulas) compares with E·A·(raw − b), E the alignment's
// right-angle part — what a target that takes only E applies — at export_test.cpp's kRelative
// (shortest round-trip decimals: a few 1e-15 relative remain; 1e-6 is the contract).
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "integration_support.hpp"
#include "magcal/export.hpp"
#include "magcal/sim_imu.hpp"
#include "magcal/wire.hpp"
#include "target_models.hpp"

namespace magcal::itest {
namespace {

namespace ex = magcal::exporting;
namespace tm = magcal::target_models;

constexpr double kRelative = 1e-6;
constexpr std::size_t kSamples = 300;
constexpr double kMagNoiseUt = 0.5;

// ArduPilot's Rotation enum (AP_Math/rotations.h) and PX4's (src/lib/conversion/rotation.h) share
// value 10, ROTATION_ROLL_180_YAW_90: (x, y, z) → (y, x, −z), the MPU-9250's AK8963 in its
// accelerometer's axes.
constexpr int kRoll180Yaw90 = 10;

// The recording: default device (50 µT, dip 60°), 300 random attitudes, σ 0.5 µT, accelerometer
// σ 3 mg; `mag_to_accel` the true alignment.
sim::ImuData imu_recording(std::uint64_t seed, const Mat3& mag_to_accel, sim::Device device = {}) {
  sim::ImuOptions o;
  o.mag.trajectory = sim::Trajectory::random_orientations;
  o.mag.samples = kSamples;
  o.mag.noise = kMagNoiseUt;
  o.mag.seed = seed;
  o.accel.mag_to_accel = mag_to_accel;
  return sim::simulate_imu(device, o);
}

Vec3 times(const Mat3& m, const Vec3& v) {
  Vec3 out{};
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) out[r] += m[r][c] * v[c];
  return out;
}
Vec3 scaled(const Vec3& v, double s) { return {v[0] * s, v[1] * s, v[2] * s}; }
double norm(const Vec3& v) { return std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]); }

void expect_field(const Vec3& got, const Vec3& want, const std::string& where) {
  const Vec3 d{got[0] - want[0], got[1] - want[1], got[2] - want[2]};
  EXPECT_LE(norm(d), kRelative * norm(want)) << where;
}

// What the server served for a device: the calibration, its alignment and the file header fields.
struct Served {
  Calibration calibration;
  std::optional<Alignment> alignment;
  ex::HeaderInfo header;
};

class ExportImuTest : public ServerTest {
 protected:
  // Uploads `d` as 6-column CSV to `device` (fails unless 201).
  void upload_imu(const std::string& device, const sim::ImuData& d) {
    auto r = http().Post(batches_path(device), imu_csv(d.mag.raw, d.accel), kCsv);
    ASSERT_TRUE(r && r->status == 201) << describe(r);
  }

  // GET …/calibration read back into the exporter's inputs.
  std::optional<Served> served(const std::string& device) {
    auto r = http().Get("/v1/devices/" + device + "/calibration");
    EXPECT_TRUE(r && r->status == 200) << describe(r);
    if (!r || r->status != 200) return std::nullopt;
    const json doc = body_of(r);
    std::string error;
    auto c = wire::calibration_from_json(doc["calibration"], &error);
    EXPECT_TRUE(c) << error;
    if (!c) return std::nullopt;
    Served s{*c, std::nullopt, {}};
    EXPECT_TRUE(wire::alignment_of_document(doc["calibration"], &s.alignment, &error)) << error;
    s.header = ex::HeaderInfo{device, doc["batch_id"].get<std::int64_t>(),
                              doc["recorded_at"].get<std::string>(), MAGCALD_VERSION};
    return s;
  }

  // What the library writes for `s` with `alignment` for `target` (the test fails on an error).
  ex::ExportedFile library_file(const Served& s, const std::optional<Mat3>& alignment,
                                const std::string& target) {
    ex::ExportOptions o;
    o.target = target;
    o.header = s.header;
    ex::ExportResult result = ex::export_calibration(s.calibration, alignment, o);
    if (auto* e = std::get_if<ex::ExportError>(&result)) {
      ADD_FAILURE() << target << ": " << e->detail;
      return {};
    }
    return std::get<ex::ExportedFile>(result);
  }

  httplib::Result get_export(const std::string& device, const std::string& query) {
    return http().Get("/v1/devices/" + device + "/calibration/export?" + query);
  }
};

TEST_F(ExportImuTest, ImuFrameWritesTheAxisMapAsOrientationAndEqualsTheLibrary) {
  const sim::ImuData d = imu_recording(61, sim::mounted(sim::mpu9250_axis_map(), 61));
  ASSERT_NO_FATAL_FAILURE(upload_imu("mpu-01", d));
  const auto s = served("mpu-01");
  ASSERT_TRUE(s && s->alignment);
  ASSERT_TRUE(s->alignment->identified) << s->alignment->notes.front();
  ASSERT_EQ(s->alignment->axis_map, "+y,+x,-z");
  const Mat3& e = s->alignment->axis_map_matrix;

  for (const std::string target : {"ardupilot", "px4"}) {
    auto r = get_export("mpu-01", "target=" + target + "&frame=imu");
    ASSERT_TRUE(r && r->status == 200) << target << ": " << describe(r);
    const ex::ExportedFile want = library_file(*s, s->alignment->matrix, target);
    EXPECT_EQ(r->body, want.body) << target;
    EXPECT_EQ(lost_headers(r).size(), want.lost.size()) << target << ": the fine rotation is lost";
    EXPECT_FALSE(want.lost.empty()) << "a 1–3° mounting error is beyond a right angle";
  }

  // The firmware's own formulas on the parsed files: the field in the IMU frame's right-angle part.
  auto ap = get_export("mpu-01", "target=ardupilot&frame=imu");
  ASSERT_TRUE(ap && ap->status == 200);
  const auto params = tm::parse_mission_planner(ap->body);
  EXPECT_EQ(params.at("COMPASS_ORIENT"), kRoll180Yaw90) << ap->body;
  for (const Vec3& raw : d.mag.raw)  // 1 µT = 10 mG
    expect_field(tm::ardupilot_correct(params, 1, scaled(raw, 10.0)),
                 scaled(times(e, apply(s->calibration, raw)), 10.0), "ardupilot");

  auto px4 = get_export("mpu-01", "target=px4&frame=imu");
  ASSERT_TRUE(px4 && px4->status == 200);
  const auto rows = tm::parse_qgc(px4->body, 1);
  ASSERT_TRUE(rows) << px4->body;
  EXPECT_EQ(rows->at("CAL_MAG0_ROT").value, kRoll180Yaw90) << px4->body;
  const tm::Px4Magnetometer mag = tm::px4_from_params(*rows, 0);
  for (const Vec3& raw : d.mag.raw)  // 1 µT = 0.01 G
    expect_field(mag.correct(scaled(raw, 0.01)), scaled(times(e, apply(s->calibration, raw)), 0.01),
                 "px4");
}

// frame=mag, and no frame at all, is the file the exporter writes without an alignment — the
// same bytes and ETag as before frames existed — even for a calibration that has one; frame=imu
// is another representation with its own tag.
TEST_F(ExportImuTest, MagFrameIsTodaysFileAndTheETagCoversTheFrame) {
  const sim::ImuData d = imu_recording(62, sim::mounted(sim::mpu9250_axis_map(), 62));
  ASSERT_NO_FATAL_FAILURE(upload_imu("mpu-02", d));
  const auto s = served("mpu-02");
  ASSERT_TRUE(s && s->alignment && s->alignment->identified);
  for (const std::string target : {"ardupilot", "px4", "json"}) {
    auto plain = get_export("mpu-02", "target=" + target);
    auto mag = get_export("mpu-02", "target=" + target + "&frame=mag");
    auto imu = get_export("mpu-02", "target=" + target + "&frame=imu");
    ASSERT_TRUE(plain && mag && imu && plain->status == 200 && mag->status == 200 &&
                imu->status == 200)
        << target << ": " << describe(imu);
    EXPECT_EQ(plain->body, library_file(*s, std::nullopt, target).body) << target;
    EXPECT_EQ(mag->body, plain->body) << target;
    EXPECT_EQ(mag->get_header_value("ETag"), plain->get_header_value("ETag")) << target;
    EXPECT_NE(imu->get_header_value("ETag"), plain->get_header_value("ETag")) << target;
    EXPECT_EQ(imu->body, library_file(*s, s->alignment->matrix, target).body) << target;
    auto again = http().Get("/v1/devices/mpu-02/calibration/export?target=" + target + "&frame=imu",
                            {{"If-None-Match", imu->get_header_value("ETag")}});
    ASSERT_TRUE(again);
    EXPECT_EQ(again->status, 304) << target;
  }
}

// A magnetometer-only batch has no alignment; a good calibration recorded at the magnetic equator
// (dip 0: a map and its mirror image fit equally) has one that is not identified. Neither can be
// exported in the IMU frame; both still export in the magnetometer's.
TEST_F(ExportImuTest, NoAlignmentOrNotIdentifiedIs422) {
  ASSERT_FALSE(upload("mag-only", good_samples(63)).is_null());
  EXPECT_TRUE(is_problem(get_export("mag-only", "target=px4&frame=imu"), 422, "no-alignment"));
  auto mag = get_export("mag-only", "target=px4");
  EXPECT_TRUE(mag && mag->status == 200) << describe(mag);

  sim::Device equator;
  equator.inclination_deg = 0.0;
  ASSERT_NO_FATAL_FAILURE(
      upload_imu("equator", imu_recording(64, sim::mounted(sim::mpu9250_axis_map(), 64), equator)));
  const auto s = served("equator");
  ASSERT_TRUE(s && s->alignment);
  ASSERT_FALSE(s->alignment->identified);
  auto r = get_export("equator", "target=json&frame=imu");
  EXPECT_TRUE(is_problem(r, 422, "alignment-not-identified"));
  EXPECT_NE(body_of(r)["detail"].get<std::string>().find("alignment_unobservable"),
            std::string::npos)
      << r->body;
  auto plain = get_export("equator", "target=json&frame=mag");
  EXPECT_TRUE(plain && plain->status == 200) << describe(plain);
}

// A reflection (the LSM9DS1's magnetometer is a mirror image of its accelerometer) is exported
// exactly by a full-matrix target, and refused by the orientation-enum targets, whose rotations
// are all proper: the exporter's alignment-not-representable.
TEST_F(ExportImuTest, AReflectionIsNotRepresentableForArduPilotButIsForJson) {
  const Mat3 reflect_x{{{-1, 0, 0}, {0, 1, 0}, {0, 0, 1}}};
  ASSERT_NO_FATAL_FAILURE(upload_imu("mirror", imu_recording(65, sim::mounted(reflect_x, 65))));
  const auto s = served("mirror");
  ASSERT_TRUE(s && s->alignment && s->alignment->identified);
  ASSERT_EQ(s->alignment->handedness, Handedness::left);
  EXPECT_TRUE(is_problem(get_export("mirror", "target=ardupilot&frame=imu"), 422,
                         "alignment-not-representable"));
  auto js = get_export("mirror", "target=json&frame=imu");
  ASSERT_TRUE(js && js->status == 200) << describe(js);
  EXPECT_EQ(js->body, library_file(*s, s->alignment->matrix, "json").body);
}

// An unknown frame is the client's mistake whatever is stored: 400 before the device is looked
// up, on both routes.
TEST_F(ExportImuTest, UnknownFrameIs400) {
  for (const char* frame : {"IMU", "world", ""}) {
    EXPECT_TRUE(is_problem(get_export("nobody", std::string("target=px4&frame=") + frame), 400,
                           "invalid-parameter"))
        << frame;
    EXPECT_TRUE(is_problem(
        http().Get(std::string("/v1/suits/nobody/calibration/export?target=px4&frame=") + frame),
        400, "invalid-parameter"))
        << frame;
  }
  EXPECT_TRUE(
      is_problem(get_export("nobody", "target=px4&frame=imu&frame=mag"), 400, "invalid-parameter"));
}

// A suit exported in the IMU frame: every member's own alignment. A member without a usable one
// (here a magnetometer-only tracker) is a 422 naming it, unless skip_uncalibrated=true leaves it
// out and says so; frame=mag exports every member as before.
TEST_F(ExportImuTest, SuitNamesEveryMemberWithoutAUsableAlignment) {
  const sim::ImuData d = imu_recording(66, sim::mounted(sim::mpu9250_axis_map(), 66));
  ASSERT_NO_FATAL_FAILURE(upload_imu("arm-l", d));
  ASSERT_FALSE(upload("arm-r", good_samples(67)).is_null());
  ASSERT_FALSE(upload("leg-r", good_samples(68)).is_null());
  auto put = http().Put("/v1/suits/rig", R"({"devices": ["arm-l", "arm-r", "leg-r"]})", kJson);
  ASSERT_TRUE(put && put->status / 100 == 2) << describe(put);
  const std::string path = "/v1/suits/rig/calibration/export?target=px4";

  auto refused = http().Get(path + "&frame=imu");
  ASSERT_TRUE(is_problem(refused, 422, "members-without-alignment"));
  const std::string detail = body_of(refused)["detail"];
  EXPECT_NE(detail.find("'arm-r'"), std::string::npos) << detail;
  EXPECT_NE(detail.find("'leg-r'"), std::string::npos) << detail;
  EXPECT_EQ(detail.find("'arm-l'"), std::string::npos) << detail;

  auto skipped = http().Get(path + "&frame=imu&skip_uncalibrated=true");
  ASSERT_TRUE(skipped && skipped->status == 200) << describe(skipped);
  const auto lost = lost_headers(skipped);
  int left_out = 0;
  for (const std::string& sentence : lost)
    left_out += sentence.find("not in the archive") != std::string::npos;
  EXPECT_EQ(left_out, 2) << skipped->get_header_value("Magcal-Export-Lost");
  EXPECT_NE(skipped->body.find("arm-l-px4.params"), std::string::npos);
  EXPECT_EQ(skipped->body.find("arm-r-px4.params"), std::string::npos);
  EXPECT_NE(skipped->body.find("CAL_MAG0_ROT\t" + std::to_string(kRoll180Yaw90)), std::string::npos)
      << "the aligned member carries its orientation";

  auto mag = http().Get(path);
  ASSERT_TRUE(mag && mag->status == 200) << describe(mag);
  EXPECT_NE(mag->body.find("arm-r-px4.params"), std::string::npos);
  EXPECT_NE(mag->get_header_value("ETag"), skipped->get_header_value("ETag"));
}

}  // namespace
}  // namespace magcal::itest
