// thermal_test.cpp — drift and thermal through a real magcald: GET …/thermal, GET
// …/calibration?temperature_c=, the drift report's repeatability fields and the upload's drift
// verdict over the same window as GET …/drift.
//
// The sensor: the simulator's session device (tests/support sim.hpp) with PX4-like thermal terms
// (linear 0.22/−0.15/0.10 µT/°C, quadratic 0.004/0.003/−0.002 µT/°C², ≈ 10 µT over 5–45 °C on
// x), 0.35 µT between-session scatter per axis (the reference study's repeatability), calibrated
// 15 times at 5…45 °C in shuffled order, one simulated recording per session (the recording of
// tests/drift's fitted sessions: three axis rotations, 600 samples, σ 0.4 µT AR(1) noise with
// φ = 0.9), uploaded with its recorded_at and temperature_c.
#include <algorithm>
#include <cmath>
#include <random>

#include "integration_support.hpp"

namespace magcal::itest {
namespace {

constexpr int kSessions = 15;
constexpr double kLowC = 5.0, kHighC = 45.0;

sim::SessionDevice thermal_sensor() {
  sim::SessionDevice d;
  d.base = sim::random_device(811);
  d.base.field = 50.0;
  d.reference_c = 25.0;
  d.thermal_linear = {0.22, -0.15, 0.10};
  d.thermal_quadratic = {0.004, 0.003, -0.002};
  d.session_scatter = 0.35;
  return d;
}

// Sessions at kSessions evenly spaced temperatures, shuffled, one day apart.
std::vector<sim::Session> shuffled_sessions(std::uint64_t seed) {
  std::vector<sim::Session> sessions;
  for (int i = 0; i < kSessions; ++i)
    sessions.push_back({0.0, kLowC + (kHighC - kLowC) * i / (kSessions - 1)});
  std::mt19937_64 rng(seed);
  std::shuffle(sessions.begin(), sessions.end(), rng);
  for (int i = 0; i < kSessions; ++i) sessions[i].day = i;
  return sessions;
}

std::string day_time(double day) {
  char text[32];
  std::snprintf(text, sizeof text, "2026-11-%02dT10:00:00Z", 1 + static_cast<int>(day));
  return text;
}

class Thermal : public ServerTest {
 protected:
  // Uploads the sessions to `device`; returns the last upload's answer.
  json upload_sessions(const std::string& device, const sim::SessionDevice& d,
                       const std::vector<sim::Session>& sessions, std::uint64_t seed) {
    sim::Options o;
    o.trajectory = sim::Trajectory::axis_rotations;
    o.samples = 600;
    o.noise = 0.4;
    o.noise_correlation = 0.9;
    o.seed = seed;
    o.record_truth = false;
    json last;
    for (const sim::SessionRecording& rec : sim::simulate_calibration_sessions(d, o, sessions))
      last = upload(
          device, rec.data.raw,
          {{"recorded_at", day_time(rec.truth.day)}, {"temperature_c", rec.truth.temperature_c}});
    return last;
  }

  json get_json(const std::string& path, int want_status = 200) {
    auto r = http().Get(path);
    EXPECT_TRUE(r && r->status == want_status) << path << ": " << describe(r);
    return r ? body_of(r) : json();
  }
};

// GET …/thermal identifies the quadratic and its coefficients; ?temperature_c= compensates the
// current calibration to the truth within 2.5σ; the out-of-range rule and unknown parameters.
//
// Tolerances (derived, not tuned):
// - order: the evidence picks the quadratic ≈ 97 % of the time for this design (tests/drift:
//   DriftSimFit.ThermalModelFromFittedCalibrations, the same sensor, sessions and recordings).
// - coefficients: each estimate is normal about the truth with the stated 1σ (weighted least
//   squares with the estimated total variance); 9 estimates (orders 0–2 × 3 axes) at 3.5σ fail by
//   chance with probability 9 × 4.7e-4 ≈ 0.4 %.
// - compensation: at three temperatures between calibrations the compensated offset minus the
//   sensor's true mean offset there is normal with the stated 1σ; |z| > 2.5 happens 1.24 % of the
//   time per value, and the three temperatures of one axis share the calibration's own deviation,
//   so at most one of the 9 values is allowed beyond 2.5σ (two or more axes beyond: ≈ 3 × 1.24 %²
//   ≈ 0.05 %).
TEST_F(Thermal, ModelAndCompensationThroughTheServer) {
  const sim::SessionDevice d = thermal_sensor();
  const auto sessions = shuffled_sessions(8110);
  json last = upload_sessions("therm-1", d, sessions, 8111);
  ASSERT_TRUE(last.is_object());

  json model = get_json("/v1/devices/therm-1/thermal");
  ASSERT_TRUE(model.is_object());
  EXPECT_EQ(model["device_id"], "therm-1");
  ASSERT_EQ(model["identified"], true) << model.dump();
  EXPECT_EQ(model["order"], 2) << model["reason"];
  EXPECT_EQ(model["calibrations"], kSessions);
  EXPECT_EQ(model["range_c"], json::array({kLowC, kHighC}));
  EXPECT_TRUE(model["reason"].is_string());
  EXPECT_TRUE(model["residual_rms"].is_array());
  const double t0 = model["reference_c"].get<double>();
  ASSERT_EQ(model["coefficients"].size(), 3u);
  ASSERT_EQ(model["coefficients_std"].size(), 3u);
  for (int a = 0; a < 3; ++a) {
    // The truth expanded about the model's reference T₀ instead of the simulator's 25 °C:
    // b(T) = c + l(T − 25) + q(T − 25)² → slope at T₀ = l + 2q(T₀ − 25), curvature q.
    const double dt = t0 - d.reference_c;
    const double truth[3] = {sim::mean_offset(d, 0.0, t0)[a],
                             d.thermal_linear[a] + 2.0 * d.thermal_quadratic[a] * dt,
                             d.thermal_quadratic[a]};
    for (int k = 0; k < 3; ++k) {
      const double estimate = model["coefficients"][k][a].get<double>();
      const double sigma = model["coefficients_std"][k][a].get<double>();
      ASSERT_GT(sigma, 0.0);
      EXPECT_LE(std::abs(estimate - truth[k]), 3.5 * sigma)
          << "order " << k << " axis " << a << ": " << estimate << " vs " << truth[k];
    }
  }

  const double last_day = kSessions - 1;
  int beyond = 0;
  std::string plain_etag;
  {
    auto r = http().Get("/v1/devices/therm-1/calibration");
    ASSERT_TRUE(r && r->status == 200) << describe(r);
    plain_etag = r->get_header_value("ETag");
    EXPECT_FALSE(body_of(r).contains("thermal"));
  }
  for (double t : {12.0, 26.5, 38.0}) {
    auto r = http().Get("/v1/devices/therm-1/calibration?temperature_c=" + std::to_string(t));
    ASSERT_TRUE(r && r->status == 200) << describe(r);
    json body = body_of(r);
    ASSERT_TRUE(body["thermal"].is_object()) << body.dump();
    const json& th = body["thermal"];
    EXPECT_EQ(th["extrapolated"], false);
    EXPECT_DOUBLE_EQ(th["temperature_c"].get<double>(), t);
    EXPECT_EQ(th["uncompensated_offset"], last["calibration"]["offset"]);
    EXPECT_NE(th["uncompensated_offset"], body["calibration"]["offset"])
        << "the document's offset is the compensated one";
    const Vec3 truth = sim::mean_offset(d, last_day, t);
    for (int a = 0; a < 3; ++a) {
      const double z = (body["calibration"]["offset"][a].get<double>() - truth[a]) /
                       th["offset_std"][a].get<double>();
      beyond += std::abs(z) > 2.5;
    }
    // Each representation has the ETag of its own bytes, and a 304 only for its own.
    const std::string etag = r->get_header_value("ETag");
    EXPECT_NE(etag, plain_etag);
    auto again = http().Get("/v1/devices/therm-1/calibration?temperature_c=" + std::to_string(t),
                            {{"If-None-Match", etag}});
    ASSERT_TRUE(again);
    EXPECT_EQ(again->status, 304);
    auto plain = http().Get("/v1/devices/therm-1/calibration", {{"If-None-Match", etag}});
    ASSERT_TRUE(plain);
    EXPECT_EQ(plain->status, 200) << "the plain answer is another representation";
  }
  EXPECT_LE(beyond, 1);

  // The out-of-range rule: within 10 % of the 40 °C span beyond range_c → extrapolated; beyond →
  // 422 temperature-out-of-range.
  json margin = get_json("/v1/devices/therm-1/calibration?temperature_c=48");
  EXPECT_EQ(margin["thermal"]["extrapolated"], true) << margin.dump();
  EXPECT_TRUE(is_problem(http().Get("/v1/devices/therm-1/calibration?temperature_c=50"), 422,
                         "temperature-out-of-range"));
  EXPECT_TRUE(is_problem(http().Get("/v1/devices/therm-1/calibration?temperature_c=-1"), 422,
                         "temperature-out-of-range"));
  EXPECT_TRUE(is_problem(http().Get("/v1/devices/therm-1/calibration?temperature_c=warm"), 400,
                         "invalid-parameter"));
  // With ?at= too: the calibration of that time, compensated.
  json at = get_json("/v1/devices/therm-1/calibration?at=" + day_time(3) + "&temperature_c=20");
  EXPECT_EQ(at["policy"], "before");
  EXPECT_TRUE(at["thermal"].is_object());

  // Unknown parameters are refused, naming the accepted ones.
  auto unknown = http().Get("/v1/devices/therm-1/thermal?order=3");
  EXPECT_TRUE(is_problem(unknown, 400, "unknown-parameter"));
  auto typo = http().Get("/v1/devices/therm-1/calibration?temperature=20");
  EXPECT_TRUE(is_problem(typo, 400, "unknown-parameter"));
  if (typo) {
    EXPECT_NE(typo->body.find("temperature_c"), std::string::npos) << typo->body;
  }

  // The drift report judges at the reference temperature and shows its repeatability.
  json drift = get_json("/v1/devices/therm-1/drift");
  EXPECT_EQ(drift["thermally_compensated"], true) << drift.dump();
  EXPECT_EQ(drift["unit"], "uT");
  EXPECT_TRUE(drift["scatter"]["offset"]["tau"].is_number());
  EXPECT_TRUE(drift["repeatability"]["offset_total_std"].is_array());
  EXPECT_TRUE(drift["thermal"].is_object());
}

// Without an identified model the answer says so — never the plain offset; unknown device → 404.
TEST_F(Thermal, NoModelIsSaid) {
  const sim::SessionDevice d = thermal_sensor();
  upload_sessions("therm-2", d, {{0.0, 20.0}, {1.0, 21.0}}, 8120);
  json model = get_json("/v1/devices/therm-2/thermal");
  EXPECT_EQ(model["identified"], false);
  ASSERT_TRUE(model["reason"].is_string());
  EXPECT_FALSE(model["reason"].get<std::string>().empty());
  auto r = http().Get("/v1/devices/therm-2/calibration?temperature_c=20");
  EXPECT_TRUE(is_problem(r, 422, "no-thermal-model"));
  if (r) {
    EXPECT_NE(r->body.find(model["reason"].get<std::string>().substr(0, 20)), std::string::npos)
        << r->body;
  }
  EXPECT_TRUE(is_problem(http().Get("/v1/devices/nobody/thermal"), 404, "unknown-device"));
  EXPECT_TRUE(is_problem(http().Get("/v1/devices/nobody/calibration?temperature_c=20"), 404,
                         "unknown-device"));
}

// The upload's drift verdict is GET …/drift's over the same window: after each upload, /drift says
// what the upload said, about as many calibrations.
TEST_F(Thermal, UploadVerdictUsesTheDriftWindow) {
  sim::SessionDevice d = thermal_sensor();
  d.thermal_linear = {0, 0, 0};
  d.thermal_quadratic = {0, 0, 0};
  d.step_day = 6.0;
  d.step = {1.4, 1.4, 1.4};  // 4 × the session scatter: a re-mounted sensor
  std::vector<sim::Session> sessions;
  for (int day = 0; day <= 6; ++day) sessions.push_back({double(day), 25.0});
  sim::Options o;
  o.seed = 8130;
  o.record_truth = false;
  int n = 0;
  for (const sim::SessionRecording& rec : sim::simulate_calibration_sessions(d, o, sessions)) {
    json up = upload("drift-w", rec.data.raw,
                     {{"recorded_at", day_time(rec.truth.day)}, {"temperature_c", 25.0}});
    ++n;
    ASSERT_TRUE(up["drift"].is_object()) << up.dump();
    json drift = get_json("/v1/devices/drift-w/drift");
    EXPECT_EQ(up["drift"]["compared"], drift["count"]) << "upload " << n;
    EXPECT_EQ(up["drift"]["verdict"], drift["verdict"]) << "upload " << n << ": " << up.dump();
    EXPECT_EQ(drift["count"], n);
  }
}

// The default window (GET …/drift without since/until/last, the upload's verdict, /thermal) is
// the newest 200 accepted calibrations, as docs/api-contract.md states: it bounds what each
// upload reads. 203 stable sessions: /drift counts 200, the upload's verdict was over the same
// 200, and an explicit ?last= still reaches the whole history.
TEST_F(Thermal, DefaultWindowIsTheNewest200) {
  constexpr int kWindow = 200, kUploads = kWindow + 3;
  sim::SessionDevice d = thermal_sensor();
  d.thermal_linear = {0, 0, 0};
  d.thermal_quadratic = {0, 0, 0};
  std::vector<sim::Session> sessions;
  for (int i = 0; i < kUploads; ++i) sessions.push_back({i / 1440.0, 25.0});
  sim::Options o;
  o.samples = 300;
  o.seed = 8131;
  o.record_truth = false;
  json last;
  int i = 0;
  for (const sim::SessionRecording& rec : sim::simulate_calibration_sessions(d, o, sessions)) {
    char at[32];
    std::snprintf(at, sizeof at, "2026-11-01T%02d:%02d:00Z", i / 60, i % 60);
    ++i;
    last = upload("drift-window", rec.data.raw, {{"recorded_at", at}, {"temperature_c", 25.0}});
    ASSERT_TRUE(last["accepted"].get<bool>()) << last.dump();
  }
  json drift = get_json("/v1/devices/drift-window/drift");
  EXPECT_EQ(drift["count"], kWindow);
  EXPECT_EQ(last["drift"]["compared"], kWindow);
  EXPECT_EQ(last["drift"]["verdict"], drift["verdict"]);
  EXPECT_EQ(get_json("/v1/devices/drift-window/drift?last=1000")["count"], kUploads);
  EXPECT_EQ(get_json("/v1/devices/drift-window/thermal")["calibrations"], kWindow);
}

// magcald keeps the drift points it derived from stored calibrations (they never change) and
// reads only the rows of newer ones. The report must not depend on it: read once after the
// uploads (every point held but the newest), again (all held), and after a restart (none held),
// GET …/drift and …/thermal give the same numbers. Only age_seconds moves with the clock.
TEST_F(Thermal, ReportsAreTheSameFromHeldPointsAndFromStoredRows) {
  const sim::SessionDevice d = thermal_sensor();
  upload_sessions("drift-held", d, shuffled_sessions(8132), 8133);
  auto reports = [&] {
    json drift = get_json("/v1/devices/drift-held/drift");
    drift.erase("age_seconds");
    return std::pair{drift, get_json("/v1/devices/drift-held/thermal")};
  };
  const auto first = reports();
  EXPECT_EQ(first.first["count"], kSessions);
  EXPECT_EQ(reports(), first) << "all points held";
  std::string error;
  ASSERT_TRUE(server_->restart(&error)) << error;
  client_ = server_->make_client();
  EXPECT_EQ(reports(), first) << "no point held: every row read";
}

}  // namespace
}  // namespace magcal::itest
