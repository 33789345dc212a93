// stored_document_test.cpp — a stored calibration document that does not read back is a
// server-side fault on every route that has to read it: 503 unavailable naming the device and a
// stored_document_unreadable log line, never an answer made of the part that did read back (a suit
// member without its alignment reads as a magnetometer-only batch).
//
// The damage is made the way it happens: the real SQLite file, edited while magcald is stopped
// (SQLite's json_set replaces the alignment's matrix by a string, so the document stays JSON and
// the calibration's own fields still read), then magcald restarted on it.
#include <string>

#include "database_edit.hpp"
#include "magcal/sim_imu.hpp"

namespace magcal::itest {
namespace {

// An MPU-9250 recording (datasheet axis map plus a 1–3° mounting error) the engine accepts with an
// identified alignment: 300 random attitudes, σ 0.5 µT.
sim::ImuData imu_recording(std::uint64_t seed) {
  sim::ImuOptions o;
  o.mag.trajectory = sim::Trajectory::random_orientations;
  o.mag.samples = 300;
  o.mag.noise = 0.5;
  o.mag.seed = seed;
  o.accel.mag_to_accel = sim::mounted(sim::mpu9250_axis_map(), seed);
  return sim::simulate_imu(sim::Device{}, o);
}

class StoredDocument : public DatabaseEditTest {
 protected:
  bool names_device(const httplib::Result& r, const std::string& device) {
    const json body = body_of(r);
    return body.is_object() && body["detail"].is_string() &&
           body["detail"].get<std::string>().find("'" + device + "'") != std::string::npos;
  }
};

TEST_F(StoredDocument, ADamagedAlignmentIs503OnEveryRouteThatReadsIt) {
  // arm-l: four 6-column calibrations at 10–40 °C (a thermal model, for ?temperature_c=);
  // arm-r: one magnetometer-only calibration, untouched.
  for (int i = 0; i < 4; ++i) {
    const sim::ImuData d = imu_recording(91 + static_cast<std::uint64_t>(i));
    auto r = http().Post(batches_path("arm-l") + "?temperature_c=" + std::to_string(10 + 10 * i),
                         imu_csv(d.mag.raw, d.accel), kCsv);
    ASSERT_TRUE(r && r->status == 201) << describe(r);
  }
  ASSERT_FALSE(upload("arm-r", good_samples(95)).is_null());
  auto put = http().Put("/v1/suits/rig", R"({"devices": ["arm-l", "arm-r"]})", kJson);
  ASSERT_TRUE(put && put->status / 100 == 2) << describe(put);
  const std::vector<std::string> reads = {
      "/v1/suits/rig/calibration",
      "/v1/devices/arm-l/calibration?temperature_c=25",
      "/v1/devices/arm-l/calibration/export?target=json",
      "/v1/devices/arm-l/calibration/export?target=json&frame=imu",
      "/v1/suits/rig/calibration/export?target=json",
      "/v1/suits/rig/calibration/export?target=json&frame=imu&skip_uncalibrated=true",
  };
  for (const std::string& path : reads) {
    auto r = http().Get(path);
    ASSERT_TRUE(r && r->status == 200) << path << ": " << describe(r);
  }

  edit_database(
      "UPDATE calibrations SET calibration_json = "
      "json_set(calibration_json, '$.alignment.matrix', 'not a matrix') "
      "WHERE device_id = 'arm-l'");

  for (const std::string& path : reads) {
    auto r = http().Get(path);
    EXPECT_TRUE(is_problem(r, 503, "unavailable")) << path;
    EXPECT_TRUE(names_device(r, "arm-l")) << path << ": " << describe(r);
  }
  EXPECT_NE(server_->stderr_text().find("stored_document_unreadable"), std::string::npos)
      << "the fault is logged for the operator";

  // The plain fetch sends the stored text without reading it; the other device is unaffected.
  auto plain = http().Get("/v1/devices/arm-l/calibration");
  ASSERT_TRUE(plain && plain->status == 200) << describe(plain);
  EXPECT_NE(plain->body.find("not a matrix"), std::string::npos);
  auto other = http().Get("/v1/devices/arm-r/calibration/export?target=json");
  EXPECT_TRUE(other && other->status == 200) << describe(other);
}

}  // namespace
}  // namespace magcal::itest
