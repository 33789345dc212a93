// alignment_api_test.cpp — accelerometer samples through the real magcald: a simulated MPU-9250
// (magnetometer + accelerometer, known mag→accel rotation) uploaded as 6-column CSV and as JSON,
// and fitted statelessly, must come back with calibration.alignment naming the datasheet axis map
// and the mounting error within a tolerance derived from the noise; the verdict rule (the
// magnetometer calibration is judged alone) and the sign convention are checked through HTTP.
//
// Ground truth: magcal/sim_imu.hpp (the simulator's Q is exactly the `matrix` to find).
#include <algorithm>
#include <cmath>
#include <cstdio>

#include "integration_support.hpp"
#include "magcal/sim_imu.hpp"

namespace magcal::itest {
namespace {

// The recording: the default device (50 µT, dip 60°), MPU-9250 axis map plus a 1–3° mounting
// error, magnetometer σ 0.5 µT, accelerometer σ 3 mg (the simulator's MPU-9250 class default).
constexpr std::size_t kSamples = 300;
constexpr double kMagNoiseUt = 0.5;

sim::ImuData mpu9250(std::uint64_t seed, sim::Trajectory trajectory,
                     AccelConvention convention = AccelConvention::specific_force,
                     sim::Device device = {}) {
  sim::ImuOptions o;
  o.mag.trajectory = trajectory;
  o.mag.samples = kSamples;
  o.mag.noise = kMagNoiseUt;
  o.mag.seed = seed;
  o.accel.mag_to_accel = sim::mounted(sim::mpu9250_axis_map(), seed);
  o.accel.convention = convention;
  return sim::simulate_imu(device, o);
}

// Tolerance on the angle between the fitted and the true matrix, derived from the noise:
// each quasi-static sample gives one dot-product residual ĝ·(R·m̂) − sin(dip) with σ_r ≈
// √((σ_m/F)² + σ_a²) = √(0.01² + 0.003²) ≈ 0.0104 rad (direction noise of magnetometer and
// accelerometer). Each of the three rotation angles is fixed by about a third of the N samples,
// each with a lever arm of ≈ 1/√2 (the mean |sin| of the angle between the axis and the two
// vectors), so σ_angle ≈ σ_r·√2/√(N/3) ≈ 0.085° at N = 300, and the rotation error |δθ| has rms
// √3·σ_angle ≈ 0.15°. Four times that (0.59°) is missed by chance with probability < 10⁻⁶
// (χ²₃ beyond 16), and is still far below the 1–3° mounting error a matrix without the fine
// rotation would leave.
double rotation_tolerance_deg() {
  const double sigma_r = std::sqrt(std::pow(kMagNoiseUt / sim::Device{}.field, 2) + 0.003 * 0.003);
  const double sigma_angle_deg =
      sigma_r * std::sqrt(2.0) / std::sqrt(kSamples / 3.0) * 180.0 / 3.14159265358979323846;
  return 4.0 * std::sqrt(3.0) * sigma_angle_deg;
}

std::string imu_json(const std::vector<Vec3>& mag, const std::vector<Vec3>& accel,
                     json extra = json::object()) {
  extra["accel"] = samples_array(accel);
  return body_json(mag, std::move(extra));
}

Mat3 matrix_of(const json& m) {
  Mat3 out{};
  for (std::size_t r = 0; r < 3; ++r)
    for (std::size_t c = 0; c < 3; ++c) out[r][c] = m.at(r).at(c).get<double>();
  return out;
}

bool has_reason(const json& alignment, const char* reason) {
  const json& reasons = alignment["reasons"];
  return std::find(reasons.begin(), reasons.end(), reason) != reasons.end();
}

std::vector<Vec3> negated(std::vector<Vec3> v) {
  for (Vec3& a : v)
    for (double& x : a) x = -x;
  return v;
}

class AlignmentApi : public ServerTest {
 protected:
  // POSTs and returns the parsed body; the test fails unless the status is `want`.
  json post(const std::string& path, const std::string& body, const char* type, int want) {
    auto r = http().Post(path, body, type);
    EXPECT_TRUE(r && r->status == want) << path << ": " << describe(r);
    return r && r->status == want ? body_of(r) : json();
  }
};

// The MPU-9250 through every input form: 6-column CSV upload, JSON upload, stateless JSON fit.
// All three carry the same doubles, so they must give the same alignment; that alignment names
// the datasheet map, is right-handed, and recovers the mounting error.
TEST_F(AlignmentApi, Mpu9250AxisMapAndMountingErrorThroughCsvAndJson) {
  const sim::ImuData d = mpu9250(3, sim::Trajectory::random_orientations);
  const json csv = post(batches_path("mpu-csv"), imu_csv(d.mag.raw, d.accel), kCsv, 201);
  const json js = post(batches_path("mpu-json"), imu_json(d.mag.raw, d.accel), kJson, 201);
  const json fit = post("/v1/fit", imu_json(d.mag.raw, d.accel), kJson, 200);
  ASSERT_TRUE(csv.is_object() && js.is_object() && fit.is_object());

  const json& a = csv["calibration"]["alignment"];
  ASSERT_TRUE(a.is_object()) << csv.dump().substr(0, 400);
  EXPECT_EQ(a["axis_map"], "+y,+x,-z");
  EXPECT_EQ(a["handedness"], "right");
  EXPECT_EQ(a["identified"], true) << a["notes"];
  EXPECT_TRUE(a["reasons"].empty());
  EXPECT_EQ(a["static_samples"].get<std::size_t>(), kSamples);
  for (const char* key :
       {"misalignment_std_deg", "dip_std_deg", "dip_residual_deg", "heading_std_deg"}) {
    ASSERT_TRUE(a[key].is_number()) << key;
    EXPECT_GT(a[key].get<double>(), 0.0) << key;
  }
  const Mat3 truth = d.accelerometer.mag_to_accel;
  const double error_deg = sim::rotation_angle_deg(matrix_of(a["matrix"]), truth);
  EXPECT_LE(error_deg, rotation_tolerance_deg());
  const double true_mounting_deg = sim::rotation_angle_deg(truth, sim::mpu9250_axis_map());
  EXPECT_NEAR(a["misalignment_deg"].get<double>(), true_mounting_deg, rotation_tolerance_deg());
  EXPECT_NEAR(a["dip_deg"].get<double>(), d.true_dip_deg, rotation_tolerance_deg());

  EXPECT_EQ(csv["accepted"], true);
  EXPECT_EQ(csv["current"], true);
  EXPECT_TRUE(js["calibration"]["alignment"] == a);
  EXPECT_TRUE(fit["alignment"] == a);
  // The stored document is the answered one: GET …/calibration carries the alignment too.
  auto current = http().Get("/v1/devices/mpu-csv/calibration");
  ASSERT_TRUE(current && current->status == 200) << describe(current);
  EXPECT_TRUE(body_of(current)["calibration"]["alignment"] == a);
}

// The samples route returns the accelerometer samples bit-exact with their convention, as JSON and
// as the 6-column CSV the upload grammar reads back; a magnetometer-only batch has neither.
TEST_F(AlignmentApi, SamplesRouteReturnsTheAccelerometerBitExact) {
  const sim::ImuData d = mpu9250(9, sim::Trajectory::random_orientations);
  const std::vector<Vec3> down = negated(d.accel);
  const json stored =
      post(batches_path("keep") + "?accel_convention=gravity", imu_csv(d.mag.raw, down), kCsv, 201);
  const std::string samples =
      batches_path("keep") + "/" + std::to_string(stored["batch_id"].get<long long>()) + "/samples";
  auto r = http().Get(samples);
  ASSERT_TRUE(r && r->status == 200) << describe(r);
  const json body = body_of(r);
  EXPECT_EQ(body["accel_convention"], "gravity");
  ASSERT_EQ(body["accel"].size(), down.size());
  ASSERT_EQ(body["samples"].size(), d.mag.raw.size());
  for (std::size_t i = 0; i < down.size(); ++i)
    for (std::size_t k = 0; k < 3; ++k) {
      ASSERT_TRUE(same_bits(body["accel"][i][k].get<double>(), down[i][k])) << i << "," << k;
      ASSERT_TRUE(same_bits(body["samples"][i][k].get<double>(), d.mag.raw[i][k]));
    }
  auto csv = http().Get(samples, {{"Accept", "text/csv"}});
  ASSERT_TRUE(csv && csv->status == 200) << describe(csv);
  EXPECT_EQ(csv->body.substr(0, csv->body.find('\n')), "mx,my,mz,ax,ay,az");
  // Uploading that CSV again gives the same batch content (the one grammar reads it back).
  const json again =
      post(batches_path("keep-2") + "?accel_convention=gravity", csv->body, kCsv, 201);
  EXPECT_TRUE(again["calibration"]["alignment"] == stored["calibration"]["alignment"]);

  const json plain = post(batches_path("keep-mag"), body_json(good_samples(10)), kJson, 201);
  auto mag = http().Get(batches_path("keep-mag") + "/" +
                        std::to_string(plain["batch_id"].get<long long>()) + "/samples");
  ASSERT_TRUE(mag && mag->status == 200) << describe(mag);
  EXPECT_FALSE(body_of(mag).contains("accel"));
  EXPECT_FALSE(body_of(mag).contains("accel_convention"));
}

// A magnetometer-only batch has no alignment block (the document is what it was).
TEST_F(AlignmentApi, NoAccelerometerNoAlignment) {
  const json r = post("/v1/fit", body_json(good_samples(5)), kJson, 200);
  EXPECT_FALSE(r.contains("alignment"));
  const json csv = post("/v1/fit", body_csv(good_samples(5)), kCsv, 200);
  EXPECT_FALSE(csv.contains("alignment"));
}

// Turned only about the vertical: the rotation about gravity is undetermined. The alignment says
// so (identified false, alignment_unobservable) and the magnetometer calibration's verdict is
// exactly the one the same samples get without an accelerometer — the alignment never decides
// it. (Such a recording cannot give an accepted magnetometer calibration either: its field
// directions lie on one cone, a coverage and geometry refusal of the magnetometer fit itself.)
TEST_F(AlignmentApi, TurnsAboutTheVerticalAreUnobservableAndDoNotChangeTheVerdict) {
  const sim::ImuData d = mpu9250(4, sim::Trajectory::planar);
  const json with = post(batches_path("turntable"), imu_json(d.mag.raw, d.accel), kJson, 201);
  const json without = post(batches_path("turntable-mag"), body_json(d.mag.raw), kJson, 201);
  const json& a = with["calibration"]["alignment"];
  ASSERT_TRUE(a.is_object());
  EXPECT_EQ(a["identified"], false);
  EXPECT_TRUE(has_reason(a, "alignment_unobservable")) << a["reasons"];
  EXPECT_EQ(with["accepted"], without["accepted"]);
  EXPECT_EQ(with["reasons"], without["reasons"]);
  EXPECT_EQ(with["calibration"]["offset"], without["calibration"]["offset"]);
  EXPECT_EQ(with["calibration"]["soft_iron"], without["calibration"]["soft_iron"]);
}

// A good magnetometer recording whose alignment cannot be identified — at the magnetic equator
// (dip 0) a map and its mirror image fit equally and nothing says which — is still accepted and
// becomes current: the answer says why the alignment is not identified instead of refusing the
// batch.
TEST_F(AlignmentApi, GoodCalibrationStaysUsableWhenOnlyTheAlignmentIsNotIdentified) {
  sim::Device equator;
  equator.inclination_deg = 0.0;
  const sim::ImuData d =
      mpu9250(5, sim::Trajectory::random_orientations, AccelConvention::specific_force, equator);
  const json r = post(batches_path("equator"), imu_csv(d.mag.raw, d.accel), kCsv, 201);
  const json& a = r["calibration"]["alignment"];
  ASSERT_TRUE(a.is_object());
  EXPECT_EQ(a["identified"], false);
  EXPECT_TRUE(has_reason(a, "alignment_unobservable")) << a["reasons"];
  EXPECT_FALSE(a["notes"].empty());
  EXPECT_EQ(r["accepted"], true) << r["reasons"];
  EXPECT_TRUE(r["reasons"].empty());
  EXPECT_EQ(r["current"], true);
}

// A driver that reports gravity (−1 g up) sends the negated readings; told so, the server gives
// the answer of the specific-force readings exactly (negation is exact in floating point) — as a
// CSV query parameter and as a JSON field. Not told, the same data is read upside down and the
// answer differs: the convention is the client's to state.
TEST_F(AlignmentApi, GravityConventionOnNegatedDataGivesTheSameAnswer) {
  const sim::ImuData d = mpu9250(6, sim::Trajectory::random_orientations);
  const std::vector<Vec3> down = negated(d.accel);
  const json reference = post("/v1/fit", imu_json(d.mag.raw, d.accel), kJson, 200);
  const json csv = post("/v1/fit?accel_convention=gravity", imu_csv(d.mag.raw, down), kCsv, 200);
  const json js =
      post("/v1/fit", imu_json(d.mag.raw, down, {{"accel_convention", "gravity"}}), kJson, 200);
  const json unstated = post("/v1/fit", imu_json(d.mag.raw, down), kJson, 200);
  ASSERT_TRUE(reference.contains("alignment"));
  EXPECT_EQ(reference["alignment"]["axis_map"], "+y,+x,-z");
  // Compared whole, printed in part (a document carries one dip residual per sample).
  EXPECT_TRUE(csv["alignment"] == reference["alignment"]) << csv["alignment"]["axis_map"];
  EXPECT_TRUE(js == reference) << js["alignment"]["axis_map"];
  EXPECT_FALSE(unstated["alignment"]["matrix"] == reference["alignment"]["matrix"]);
}

// A suit upload: each member carries its own accel (one member here, the other magnetometer-only),
// the suit-level accel_convention is the members' default; an "accel" at the suit level belongs to
// no member and is refused with nothing stored.
TEST_F(AlignmentApi, SuitMembersCarryTheirOwnAccelerometer) {
  auto put = http().Put("/v1/suits/rig", R"({"devices": ["rig-a", "rig-b"]})", kJson);
  ASSERT_TRUE(put && put->status / 100 == 2) << describe(put);
  const sim::ImuData d = mpu9250(7, sim::Trajectory::random_orientations);
  const std::vector<Vec3> down = negated(d.accel);
  json body = {{"accel_convention", "gravity"},
               {"batches",
                {{"rig-a", {{"samples", samples_array(d.mag.raw)}, {"accel", samples_array(down)}}},
                 {"rig-b", {{"samples", samples_array(good_samples(8))}}}}}};
  const json answer = post("/v1/suits/rig/batches", body.dump(), kJson, 201);
  ASSERT_TRUE(answer["devices"].is_array() && answer["devices"].size() == 2) << answer.dump();
  for (const json& member : answer["devices"]) {
    const json& calibration = member["calibration"];
    if (member["device_id"] == "rig-a") {
      ASSERT_TRUE(calibration.contains("alignment"));
      EXPECT_EQ(calibration["alignment"]["axis_map"], "+y,+x,-z");
      EXPECT_EQ(calibration["alignment"]["handedness"], "right");
    } else {
      EXPECT_FALSE(calibration.contains("alignment"));
    }
  }

  // The suit's calibration route hands each member the alignment its own route has, but for the
  // per-sample dip residuals (one number per uploaded sample of every member); the member's own
  // route keeps them.
  auto suit = http().Get("/v1/suits/rig/calibration");
  ASSERT_TRUE(suit && suit->status == 200) << describe(suit);
  const json members = json::parse(suit->body)["devices"];
  ASSERT_TRUE(members.is_array() && members.size() == 2) << suit->body;
  for (const json& member : members) {
    const json& calibration = member["calibration"];
    if (member["device_id"] == "rig-a") {
      auto own = http().Get("/v1/devices/rig-a/calibration");
      ASSERT_TRUE(own && own->status == 200) << describe(own);
      json own_alignment = json::parse(own->body)["calibration"]["alignment"];
      ASSERT_TRUE(own_alignment.contains("dip_residuals_deg")) << own->body.substr(0, 600);
      EXPECT_EQ(own_alignment["dip_residuals_deg"].size(), d.mag.raw.size());
      ASSERT_TRUE(calibration.contains("alignment")) << calibration.dump();
      EXPECT_FALSE(calibration["alignment"].contains("dip_residuals_deg"))
          << "a suit member carries no per-sample residuals";
      own_alignment.erase("dip_residuals_deg");
      EXPECT_TRUE(calibration["alignment"] == own_alignment)
          << "every other field as the member's own route has it";
      json own_calibration = json::parse(own->body)["calibration"];
      own_calibration.erase("alignment");
      json member_calibration = calibration;
      member_calibration.erase("alignment");
      EXPECT_TRUE(member_calibration == own_calibration);
    } else {
      EXPECT_FALSE(calibration.contains("alignment"));
    }
  }

  body["accel"] = samples_array(d.accel);
  auto refused = http().Post("/v1/suits/rig/batches", body.dump(), kJson);
  EXPECT_TRUE(is_problem(refused, 400, "malformed-body"));
  EXPECT_EQ(history_size("rig-a"), 1);
  EXPECT_EQ(history_size("rig-b"), 1);
}

// The calibration compensated to a temperature (GET …/calibration?temperature_c=) keeps its
// alignment: the thermal model moves the offset only, so soft_iron and the frame the alignment maps
// to the accelerometer's are the stored ones — the block is the plain fetch's, field for field,
// and is the matrix the export with frame=imu&temperature_c= applies. Four calibrations at 10–40 °C
// are what the thermal model needs to be identified (linear: 4 calibrations, 3 temperatures, 8 °C).
TEST_F(AlignmentApi, TemperatureCompensatedCalibrationKeepsItsAlignment) {
  for (int i = 0; i < 4; ++i) {
    const sim::ImuData d =
        mpu9250(40 + static_cast<std::uint64_t>(i), sim::Trajectory::random_orientations);
    post(batches_path("warm"), imu_json(d.mag.raw, d.accel, {{"temperature_c", 10.0 + 10.0 * i}}),
         kJson, 201);
  }
  auto model = http().Get("/v1/devices/warm/thermal");
  ASSERT_TRUE(model && model->status == 200) << describe(model);
  ASSERT_EQ(body_of(model)["identified"], true) << model->body;

  auto plain = http().Get("/v1/devices/warm/calibration");
  auto warm = http().Get("/v1/devices/warm/calibration?temperature_c=25");
  ASSERT_TRUE(plain && plain->status == 200) << describe(plain);
  ASSERT_TRUE(warm && warm->status == 200) << describe(warm);
  const json stored = body_of(plain)["calibration"];
  const json compensated = body_of(warm);
  ASSERT_TRUE(compensated.contains("thermal")) << warm->body.substr(0, 600);
  ASSERT_TRUE(stored.contains("alignment"));
  ASSERT_TRUE(compensated["calibration"].contains("alignment"))
      << "the compensated calibration must carry the stored alignment";
  EXPECT_TRUE(compensated["calibration"]["alignment"] == stored["alignment"]);
  EXPECT_EQ(compensated["thermal"]["uncompensated_offset"], stored["offset"]);

  auto exported =
      http().Get("/v1/devices/warm/calibration/export?target=json&frame=imu&temperature_c=25");
  ASSERT_TRUE(exported && exported->status == 200) << describe(exported);
  EXPECT_EQ(body_of(exported)["alignment"], stored["alignment"]["matrix"]);
  EXPECT_EQ(body_of(exported)["offset"], compensated["calibration"]["offset"]);
}

// A rotation of `deg` about the accelerometer's z axis applied after `q`: the same board re-mounted
// turned by `deg`.
Mat3 turned_about_z(const Mat3& q, double deg) {
  const double a = deg * 3.14159265358979323846 / 180.0;
  const Mat3 rz{
      {{std::cos(a), -std::sin(a), 0.0}, {std::sin(a), std::cos(a), 0.0}, {0.0, 0.0, 1.0}}};
  Mat3 out{};
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c)
      for (int k = 0; k < 3; ++k) out[r][c] += rz[r][k] * q[k][c];
  return out;
}

// History and drift follow the mounting: five sessions of one MPU-9250 mounting a day apart, then
// the board re-mounted turned by 2°. The history items carry each alignment's summary; the
// re-mounted upload's drift verdict and GET …/drift name the re-mount. The simulated sessions
// differ by noise only (τ ≈ 0), so the tests use the prior τ of 0.3° per angle with its 4 degrees
// of freedom plus ≈ 9 from the four earlier differences: the 2° turn against √(0.3² + 0.3²/4 +
// 2·0.1²) ≈ 0.37° of 1σ gives D² ≈ 29 against 3·F⁻¹(0.999; 3, 13) ≈ 22 — found; the stable
// sessions give D² ≈ χ²₃ (≪ 22).
TEST_F(AlignmentApi, HistoryAndDriftFollowTheMounting) {
  const Mat3 mounting = sim::mounted(sim::mpu9250_axis_map(), 41);
  const auto session = [&](std::uint64_t seed, const Mat3& q) {
    sim::ImuOptions o;
    o.mag.trajectory = sim::Trajectory::random_orientations;
    o.mag.samples = kSamples;
    o.mag.noise = kMagNoiseUt;
    o.mag.seed = seed;
    o.accel.mag_to_accel = q;
    return sim::simulate_imu(sim::Device{}, o);
  };
  const auto at = [](int day) {
    char text[32];
    std::snprintf(text, sizeof text, "2026-11-%02dT10:00:00Z", day);
    return std::string(text);
  };
  json answer;
  for (int day = 1; day <= 5; ++day) {
    const sim::ImuData d = session(100 + day, mounting);
    answer = post(batches_path("mpu-mount"),
                  imu_json(d.mag.raw, d.accel, {{"recorded_at", at(day)}}), kJson, 201);
    ASSERT_TRUE(answer.is_object());
    EXPECT_EQ(answer["drift"]["verdict"], "stable") << answer["drift"]["reason"];
  }
  EXPECT_EQ(answer["drift"]["alignment"]["remounted"], false);
  const sim::ImuData moved = session(106, turned_about_z(mounting, 2.0));
  answer = post(batches_path("mpu-mount"),
                imu_json(moved.mag.raw, moved.accel, {{"recorded_at", at(6)}}), kJson, 201);
  ASSERT_TRUE(answer.is_object());
  const json& verdict = answer["drift"];
  EXPECT_EQ(verdict["verdict"], "recalibrate") << verdict["reason"];
  EXPECT_EQ(verdict["alignment"]["remounted"], true) << verdict.dump();
  EXPECT_EQ(verdict["alignment"]["environment_changed"], false) << verdict.dump();
  EXPECT_NE(verdict["reason"].get<std::string>().find("re-mounted"), std::string::npos);

  auto history = http().Get("/v1/devices/mpu-mount/calibrations");
  ASSERT_TRUE(history && history->status == 200) << describe(history);
  const json items = body_of(history)["items"];
  ASSERT_EQ(items.size(), 6u);
  for (const json& item : items) {
    const json& a = item["alignment"];
    ASSERT_TRUE(a.is_object()) << item.dump();
    EXPECT_EQ(a["axis_map"], "+y,+x,-z");
    EXPECT_EQ(a["identified"], true);
    for (const char* key : {"misalignment_deg", "misalignment_std_deg", "dip_deg", "dip_std_deg"})
      EXPECT_TRUE(a[key].is_number()) << key;
  }
  EXPECT_NEAR(items[0]["alignment"]["dip_deg"].get<double>(), moved.true_dip_deg,
              rotation_tolerance_deg());

  auto drift = http().Get("/v1/devices/mpu-mount/drift");
  ASSERT_TRUE(drift && drift->status == 200) << describe(drift);
  const json report = body_of(drift);
  EXPECT_EQ(report["verdict"], "recalibrate");
  EXPECT_EQ(report["alignment"]["remounted"], true) << report["alignment"].dump();
  EXPECT_EQ(report["alignment"]["count"], 6);
  EXPECT_NEAR(report["alignment"]["misalignment"]["change_deg"].get<double>(), 2.0,
              rotation_tolerance_deg());
  ASSERT_EQ(report["series"].size(), 6u);
  EXPECT_TRUE(report["series"][0]["alignment"].is_object());
}

// A magnetometer-only device's history and drift carry no alignment.
TEST_F(AlignmentApi, MagnetometerOnlyHistoryHasNoAlignment) {
  const sim::ImuData d = mpu9250(7, sim::Trajectory::random_orientations);
  ASSERT_TRUE(
      post(batches_path("mag-only"), body_json(d.mag.raw, json::object()), kJson, 201).is_object());
  auto history = http().Get("/v1/devices/mag-only/calibrations");
  ASSERT_TRUE(history && history->status == 200);
  EXPECT_FALSE(body_of(history)["items"][0].contains("alignment"));
  auto drift = http().Get("/v1/devices/mag-only/drift");
  ASSERT_TRUE(drift && drift->status == 200);
  EXPECT_TRUE(body_of(drift)["alignment"].is_null());
}

}  // namespace
}  // namespace magcal::itest
