// Unit tests of the typed response bodies (magcal/wire/responses.hpp): every body survives
// to_json → text → from_json → to_json unchanged, decoders name a missing or mistyped member,
// and ignore members they do not know (a newer server may add some).
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "magcal/wire.hpp"
#include "magcal/wire/responses.hpp"

namespace magcal::wire {
namespace {

using nlohmann::json;

Calibration calibration() {
  Calibration c;
  c.model = Model::diagonal;
  c.requested_model = Model::automatic;
  c.unit = Unit::microtesla;
  c.offset = {1.5, -2.25, 3.125};
  c.soft_iron = {{{1.01, 0, 0}, {0, 0.99, 0}, {0, 0, 1.0}}};
  c.field_strength = 48.5;
  c.radii = {49, 48.5, 48};
  c.rmse = 0.4;
  c.coverage.fraction = 0.9;
  c.coverage.cell_count = 100;
  c.samples = 300;
  c.samples_used = 298;
  c.accepted = false;
  c.reasons = {Reason::insufficient_coverage};
  c.notes = {"coverage 90 %"};
  return c;
}

// to_json → text → from_json → to_json: the same JSON, and the decoder accepts it.
template <class T>
void expect_round_trip(const T& value) {
  const json first = to_json(value);
  T back{};
  std::string error;
  ASSERT_TRUE(from_json(json::parse(first.dump()), &back, &error)) << error << "\n" << first;
  EXPECT_EQ(to_json(back), first);
}

UploadResult upload_result() {
  UploadResult u;
  u.batch_id = 42;
  u.device_id = "imu-07";
  u.recorded_at_us = 1'797'217'200'000'000;
  u.created_at_us = 1'797'217'201'500'000;
  u.temperature_c = 21.5;
  u.current = true;
  u.drift = UploadDrift{DriftVerdict::drifting, "offset moved", 3.2, 41};
  u.calibration = calibration();
  return u;
}

// An alignment as fit_aligned() reports it; `identified` false gives it the reason and note an
// attitude turned about the vertical only gets.
Alignment alignment(bool identified) {
  Alignment a;
  a.matrix = {{{0.01, 0.9999, 0.0}, {0.9999, -0.01, 0.0}, {0.0, 0.0, -1.0}}};
  a.axis_map_matrix = {{{0, 1, 0}, {1, 0, 0}, {0, 0, -1}}};
  a.axis_map = "+y,+x,-z";
  a.handedness = Handedness::left;
  a.misalignment_angles_deg = {0.5, -1.25, 0.75};
  a.misalignment_angles_std_deg = {0.05, 0.06, 0.07};
  a.misalignment_deg = 1.54;
  a.misalignment_std_deg = 0.06;
  a.dip_deg = 59.9;
  a.dip_std_deg = 0.04;
  a.dip_residual_deg = 0.6;
  a.axis_map_dip_residual_deg = 1.3;
  a.heading_std_deg = 0.18;
  a.heading_std_alignment_deg = 0.13;
  a.heading_std_magnetometer_deg = 0.12;
  a.samples = 4;
  a.static_samples = 3;
  a.samples_used = 2;
  a.rejected = {2};
  a.dip_residuals_deg = {0.5, std::numeric_limits<double>::quiet_NaN(), 6.0, -0.25};
  a.map_contrast = 30.5;
  a.rotation_spread_deg = 31.0;
  a.identified = identified;
  if (!identified) {
    a.reasons = {Reason::alignment_unobservable};
    a.notes = {"turned about the vertical only"};
    a.accel.requested = true;
    a.accel.why_not = "attitudes do not determine the accelerometer's scale";
    a.accel.gravity = 9.81;
    a.accel.samples_used = 3;
  }
  return a;
}

// Every member of an alignment read back as written (NaN for a null dip residual).
void expect_same_alignment(const Alignment& back, const Alignment& a) {
  EXPECT_EQ(back.matrix, a.matrix);
  EXPECT_EQ(back.axis_map_matrix, a.axis_map_matrix);
  EXPECT_EQ(back.axis_map, a.axis_map);
  EXPECT_EQ(back.handedness, a.handedness);
  EXPECT_EQ(back.misalignment_angles_deg, a.misalignment_angles_deg);
  EXPECT_EQ(back.misalignment_angles_std_deg, a.misalignment_angles_std_deg);
  EXPECT_EQ(back.misalignment_deg, a.misalignment_deg);
  EXPECT_EQ(back.misalignment_std_deg, a.misalignment_std_deg);
  EXPECT_EQ(back.dip_deg, a.dip_deg);
  EXPECT_EQ(back.dip_std_deg, a.dip_std_deg);
  EXPECT_EQ(back.dip_residual_deg, a.dip_residual_deg);
  EXPECT_EQ(back.axis_map_dip_residual_deg, a.axis_map_dip_residual_deg);
  EXPECT_EQ(back.heading_std_deg, a.heading_std_deg);
  EXPECT_EQ(back.heading_std_alignment_deg, a.heading_std_alignment_deg);
  EXPECT_EQ(back.heading_std_magnetometer_deg, a.heading_std_magnetometer_deg);
  EXPECT_EQ(back.samples, a.samples);
  EXPECT_EQ(back.static_samples, a.static_samples);
  EXPECT_EQ(back.samples_used, a.samples_used);
  EXPECT_EQ(back.rejected, a.rejected);
  ASSERT_EQ(back.dip_residuals_deg.size(), a.dip_residuals_deg.size());
  for (std::size_t i = 0; i < a.dip_residuals_deg.size(); ++i) {
    if (std::isnan(a.dip_residuals_deg[i]))
      EXPECT_TRUE(std::isnan(back.dip_residuals_deg[i])) << i;
    else
      EXPECT_EQ(back.dip_residuals_deg[i], a.dip_residuals_deg[i]) << i;
  }
  EXPECT_EQ(back.map_contrast, a.map_contrast);
  EXPECT_EQ(back.rotation_spread_deg, a.rotation_spread_deg);
  EXPECT_EQ(back.identified, a.identified);
  EXPECT_EQ(back.reasons, a.reasons);
  EXPECT_EQ(back.notes, a.notes);
  EXPECT_EQ(back.accel.requested, a.accel.requested);
  EXPECT_EQ(back.accel.fitted, a.accel.fitted);
  EXPECT_EQ(back.accel.why_not, a.accel.why_not);
  EXPECT_EQ(back.accel.gravity, a.accel.gravity);
  EXPECT_EQ(back.accel.samples_used, a.accel.samples_used);
}

TEST(Responses, AlignmentRoundTripsInUploadsAndFetches) {
  for (bool identified : {true, false}) {
    SCOPED_TRACE(identified ? "identified" : "not identified");
    const Alignment a = alignment(identified);
    Alignment back;
    std::string error;
    ASSERT_TRUE(from_json(json::parse(to_json(a).dump()), &back, &error)) << error;
    expect_same_alignment(back, a);
    EXPECT_EQ(to_json(back), to_json(a));

    UploadResult u = upload_result();
    u.alignment = a;
    expect_round_trip(u);
    UploadResult u_back;
    ASSERT_TRUE(from_json(json::parse(to_json(u).dump()), &u_back, &error)) << error;
    ASSERT_TRUE(u_back.alignment.has_value());
    expect_same_alignment(*u_back.alignment, a);

    CalibrationFetch f;
    f.device_id = "imu-07";
    f.calibration = calibration();
    f.alignment = a;
    expect_round_trip(f);
    CalibrationFetch f_back;
    ASSERT_TRUE(from_json(json::parse(to_json(f).dump()), &f_back, &error)) << error;
    ASSERT_TRUE(f_back.alignment.has_value());
    expect_same_alignment(*f_back.alignment, a);
    // The server splices the stored document in verbatim: the same JSON.
    const std::string document = to_json(f.calibration, f.alignment).dump();
    EXPECT_EQ(json::parse(render_calibration_fetch(f, document)), to_json(f));

    // A suit member's calibration carries its alignment as GET …/calibration does, but for the
    // per-sample dip residuals (one per uploaded sample of every member), read back as none.
    SuitMemberCalibration m{"imu-07", "chest", true, std::nullopt, 42, 100, 21.5, calibration()};
    m.alignment = a;
    expect_round_trip(m);
    json own = to_json(f)["calibration"];
    ASSERT_TRUE(own["alignment"].contains("dip_residuals_deg"));
    own["alignment"].erase("dip_residuals_deg");
    EXPECT_EQ(to_json(m)["calibration"], own);
    SuitMemberCalibration m_back;
    ASSERT_TRUE(from_json(json::parse(to_json(m).dump()), &m_back, &error)) << error;
    ASSERT_TRUE(m_back.alignment.has_value());
    Alignment without_residuals = a;
    without_residuals.dip_residuals_deg.clear();
    expect_same_alignment(*m_back.alignment, without_residuals);
  }
  // Without accelerometer samples there is no alignment, and none is read back.
  UploadResult plain;
  std::string error;
  ASSERT_TRUE(from_json(to_json(upload_result()), &plain, &error)) << error;
  EXPECT_FALSE(plain.alignment.has_value());
}

TEST(Responses, MalformedAlignmentIsNamed) {
  UploadResult u = upload_result();
  u.alignment = alignment(true);
  UploadResult back;
  std::string error;
  json doc = to_json(u);
  doc["calibration"]["alignment"]["handedness"] = "ambidextrous";
  EXPECT_FALSE(from_json(doc, &back, &error));
  EXPECT_NE(error.find("alignment"), std::string::npos) << error;
  EXPECT_NE(error.find("handedness"), std::string::npos) << error;
  doc = to_json(u);
  doc["calibration"]["alignment"]["matrix"] = json::array({1, 2, 3});
  EXPECT_FALSE(from_json(doc, &back, &error));
  EXPECT_NE(error.find("matrix"), std::string::npos) << error;
  doc = to_json(u);
  doc["calibration"]["alignment"]["reasons"] = json::array({"no_such_reason"});
  EXPECT_FALSE(from_json(doc, &back, &error));
  EXPECT_NE(error.find("no_such_reason"), std::string::npos) << error;
}

TEST(Responses, UploadBodiesRoundTrip) {
  UploadResult u = upload_result();
  expect_round_trip(u);
  u.drift.reset();
  u.temperature_c.reset();
  expect_round_trip(u);
  const json doc = to_json(u);
  EXPECT_EQ(doc["accepted"], false);  // the verdict repeated at the top level
  EXPECT_EQ(doc["reasons"], json::array({"insufficient_coverage"}));
  EXPECT_TRUE(doc["drift"].is_null());

  SuitUploadAnswer a;
  a.suit_id = "suit-a";
  a.ready = false;
  a.devices = {upload_result(), upload_result()};
  a.not_ready = {{"imu-09", "no accepted calibration"}};
  expect_round_trip(a);
  EXPECT_TRUE(to_json(a)["devices"][0].contains("current"));
}

TEST(Responses, FetchBodiesRoundTrip) {
  CalibrationFetch f;
  f.device_id = "imu-07";
  f.batch_id = 7;
  f.recorded_at_us = 1'000'000;
  f.created_at_us = 2'000'000;
  f.calibration = calibration();
  expect_round_trip(f);
  f.at = CalibrationFetch::At{5'000'000, "nearest", 4.0};
  f.suit_id = "suit-a";
  expect_round_trip(f);
  f.thermal = FetchThermal{40.0, {1, 2, 3}, {.3, .3, .4},    true, {1.5, 2, 3}, 21.5,
                           25.0, 2,         Unit::microtesla};
  expect_round_trip(f);
  EXPECT_EQ(to_json(f)["thermal"]["extrapolated"], true);
  // The server's rendering with the stored document spliced in is the same JSON.
  const std::string document = to_json(f.calibration).dump();
  EXPECT_EQ(json::parse(render_calibration_fetch(f, document)), to_json(f));
}

TEST(Responses, SummaryBodiesRoundTrip) {
  CalibrationSummary s;
  s.batch_id = 3;
  s.recorded_at_us = 10;
  s.created_at_us = 20;
  s.model = "full";
  s.rmse = 0.5;
  s.reasons = {Reason::residual_too_high, Reason::uncertainty_too_high};
  HistoryPage page{"imu-1", {s}, "cursor-1"};
  expect_round_trip(page);
  s.numbers = summary_numbers(calibration());
  s.suit_id = "suit-a";
  s.rmse = std::numeric_limits<double>::quiet_NaN();  // unknown: sent as null
  page.items.push_back(s);
  page.next_cursor.reset();
  expect_round_trip(page);
  EXPECT_TRUE(to_json(page)["items"][1]["rmse"].is_null());

  DeviceList list;
  list.devices.push_back({"imu-1", 4, 3, 99, s});
  list.devices.push_back({"imu-2", 1, 0, std::nullopt, std::nullopt});
  expect_round_trip(list);
}

ThermalModel thermal_model() {
  ThermalModel m;
  m.identified = true;
  m.reason = "quadratic: BIC 12 below linear 30";
  m.order = 2;
  m.reference_c = 25;
  m.coefficients = {{1, 2, 3}, {0.2, -0.1, 0.1}, {0.004, 0.003, -0.002}};
  m.coefficients_std = {{.1, .1, .1}, {.01, .01, .01}, {.001, .001, .001}};
  for (auto& cov : m.coefficient_cov) cov = {1, 0, 0, 0, 1, 0, 0, 0, 1};
  m.range_c = {5, 45};
  m.calibrations = 15;
  m.residual_rms = {.3, .3, .3};
  m.scatter = ScatterEstimate{0.3, 0.25, 0.31, 20, 24, 4};
  m.bic = {50, 30, 12};
  return m;
}

TEST(Responses, ThermalBodiesRoundTrip) {
  ThermalAnswer a{"imu-1", thermal_model()};
  expect_round_trip(a);
  const json doc = to_json(a);
  for (const char* key :
       {"device_id", "identified", "reason", "order", "reference_c", "coefficients",
        "coefficients_std", "range_c", "calibrations", "residual_rms"})
    EXPECT_TRUE(doc.contains(key)) << key;
  EXPECT_EQ(doc["range_c"], json::array({5.0, 45.0}));
  // An order the span-and-count rule forbade has a NaN BIC: null on the wire, NaN back.
  a.model.bic.push_back(std::numeric_limits<double>::quiet_NaN());
  const json text = json::parse(to_json(a).dump());
  EXPECT_TRUE(text["bic"][3].is_null());
  ThermalAnswer back;
  std::string error;
  ASSERT_TRUE(from_json(text, &back, &error)) << error;
  EXPECT_TRUE(std::isnan(back.model.bic[3]));
  // Not identified: empty coefficients, the reason.
  expect_round_trip(ThermalAnswer{"imu-2", ThermalModel{}});
}

TEST(Responses, DriftSamplesAndSuitBodiesRoundTrip) {
  DriftAnswer d;
  d.device_id = "imu-1";
  d.report.count = 3;
  d.report.verdict = DriftVerdict::recalibrate;
  d.report.reason = "recalibrate: moved";
  d.report.stale = true;
  d.report.stale_reasons = {StaleReason::age};
  d.report.stale_notes = {"older than 30 days"};
  d.report.age_s = 3e6;
  d.report.repeatability = Repeatability{3, {1, 2, 3}, {4, 5, 6}, 0.5, {7, 8, 9}, {1, 1, 1}, 48};
  DriftChange change;
  change.from_batch_id = 1;
  change.to_batch_id = 3;
  change.mahalanobis = 5;
  change.verdict = DriftVerdict::recalibrate;
  d.report.latest_change = change;
  d.series.push_back(
      {1, 100, {1, 2, 3}, {4, 5, 6}, 48, 0.4, 20.0, {.1, .1, .1}, {.2, .2, .2}, Unit::nanotesla});
  expect_round_trip(d);

  // The repeatability model's members: unit, scatter, step, trend, thermal, left-out counts.
  d.report.unit = Unit::gauss;
  d.report.left_out_units = 2;
  d.report.left_out_temperature = 1;
  d.report.offset_scatter = ScatterEstimate{0.003, 0.0025, 0.0031, 9.5, 13.5, 4};
  d.report.radii_scatter = ScatterEstimate{0.002, 0.0025, std::nullopt, 0, 4, 4};
  d.report.repeatability->offset_total_std = {0.3, 0.3, 0.4};
  change.bound = 16.3;
  d.report.step = DriftStep{2, 1, true, change};
  DriftTrend trend;
  trend.count = 3;
  trend.offset_slope_per_day = {0.1, 0, 0};
  trend.bound = 12.1;
  trend.detected = true;
  d.report.trend = trend;
  d.report.thermal = thermal_model();
  d.report.thermally_compensated = true;
  d.left_out_batch_ids = {4, 9};
  expect_round_trip(d);
  EXPECT_EQ(to_json(d)["scatter"]["radii"]["history_tau"], nullptr);

  expect_round_trip(
      BatchSamplesBody{"imu-1", 5, "uT", {{1, 2, 3}, {-0.5, 0, 1e-300}}, {}, std::nullopt});
  expect_round_trip(BatchSamplesBody{"imu-1",
                                     6,
                                     "uT",
                                     {{1, 2, 3}, {-0.5, 0, 1e-300}},
                                     {{0, 0, 9.8}, {0.1, -9.7, 5e-324}},
                                     "gravity"});

  SuitBody suit{"suit-a", {{"imu-1", "left_forearm"}, {"imu-2", ""}}, 1234};
  expect_round_trip(suit);
  expect_round_trip(SuitList{{suit, SuitBody{"suit-b", {}, std::nullopt}}});

  SuitCalibration sc;
  sc.suit_id = "suit-a";
  SuitMemberCalibration ready{"imu-1", "left", true, std::nullopt, 5, 100, 20.0, calibration()};
  SuitMemberCalibration missing{"imu-2",      "",           false,        "no accepted calibration",
                                std::nullopt, std::nullopt, std::nullopt, std::nullopt};
  sc.devices = {ready, missing};
  sc.not_ready = {{"imu-2", "no accepted calibration"}};
  expect_round_trip(sc);
}

TEST(Responses, ProblemAndStatusBodiesRoundTrip) {
  ProblemBody p{"https://magcald.dev/problems/invalid-samples",
                "Invalid samples",
                422,
                "line 3 has a non-finite y",
                "/v1/fit",
                "abc123"};
  expect_round_trip(p);
  EXPECT_EQ(problem_slug(p), "invalid-samples");
  p.request_id.clear();
  EXPECT_FALSE(to_json(p).contains("request_id"));
  expect_round_trip(StatusBody{"ready", true});
  expect_round_trip(StatusBody{"ok", std::nullopt});
}

TEST(Responses, DecodersNameWhatIsWrongAndIgnoreUnknownMembers) {
  json doc = to_json(upload_result());
  doc["added_by_a_newer_server"] = {1, 2, 3};
  UploadResult back;
  std::string error;
  EXPECT_TRUE(from_json(doc, &back, &error)) << error;

  doc.erase("batch_id");
  EXPECT_FALSE(from_json(doc, &back, &error));
  EXPECT_NE(error.find("batch_id"), std::string::npos) << error;

  doc = to_json(upload_result());
  doc["calibration"]["offset"] = "here";
  EXPECT_FALSE(from_json(doc, &back, &error));
  EXPECT_NE(error.find("calibration"), std::string::npos) << error;
  EXPECT_NE(error.find("offset"), std::string::npos) << error;

  SuitUploadAnswer answer;
  doc = to_json(SuitUploadAnswer{"s", true, true, {upload_result()}, {}});
  doc["devices"][0]["recorded_at"] = "yesterday";
  EXPECT_FALSE(from_json(doc, &answer, &error));
  EXPECT_NE(error.find("devices[0]"), std::string::npos) << error;
  EXPECT_NE(error.find("recorded_at"), std::string::npos) << error;

  for (const char* text : {"null", "[]", "\"x\"", "7"}) {
    HistoryPage page;
    EXPECT_FALSE(from_json(json::parse(text), &page, &error)) << text;
  }
}

}  // namespace
}  // namespace magcal::wire
