// Tests of magcal/export.hpp: for every target, export a calibration, PARSE the file the way the
// target's own reader does, apply the target's OWN formula (tests/export/target_models.hpp, each
// transcribed from the target's source) to raw samples, and compare with magcald's calibrated
// field converted to the target's unit — for strong soft iron and offsets 4–6× the field, every
// unit (µT, nT, mG, G, counts), without an alignment, with a right-angle one and with a fine one.
// Targets that lose information: what they keep is checked exactly and the loss must be stated.
//
// Tolerance. The exporter writes every double as its shortest round-trip decimal, so a parsed file
// holds magcald's numbers bit for bit; what remains is double arithmetic over offsets up to 6× the
// field (≈ 1e-15 × 6 relative). kRelative = 1e-6 is the contract; the observed error is ~1e-14.
#include "magcal/export.hpp"

#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "magcal/sim.hpp"
#include "target_models.hpp"

namespace magcal::exporting {
namespace {

using namespace magcal::target_models;

constexpr double kRelative = 1e-6;
constexpr double kCountsPerMicrotesla = 6.67;  // the simulator's default (AK8963-like)

// ---- fixtures -----------------------------------------------------------------------------------

// A strongly distorted sensor whose offsets are 4–6× the 50 µT field: the case where an added
// instead of subtracted offset, S·u − h instead of S·(u − h), or a transposed matrix cannot hide.
sim::Device strong_device() {
  sim::Device d;
  d.offset = {220.0, -150.0, 310.0};
  d.soft_iron = {{{1.45, 0.18, -0.12}, {0.18, 0.80, 0.15}, {-0.12, 0.15, 1.10}}};
  d.field = 50.0;
  return d;
}

struct Fixture {
  sim::SimData data;
  Calibration calibration;
};

// The calibration is the simulator's ground truth (engine convention, in the data's unit), so the
// test controls exactly how strong the soft iron is; ExportFromARealFit uses fit() instead.
Fixture make_fixture(Unit unit, const sim::Device& device = strong_device()) {
  sim::Options options;
  options.unit = unit;
  options.samples = 48;
  options.seed = 7;
  options.counts_per_microtesla = kCountsPerMicrotesla;
  Fixture f{sim::simulate(device, options), {}};
  f.calibration.unit = unit;
  f.calibration.model = Model::full;
  f.calibration.offset = f.data.true_offset;
  f.calibration.soft_iron = f.data.true_soft_iron;
  f.calibration.field_strength = f.data.true_field;
  f.calibration.accepted = true;
  return f;
}

constexpr std::array<Unit, 5> kUnits{Unit::microtesla, Unit::nanotesla, Unit::milligauss,
                                     Unit::gauss, Unit::counts};

// Target units per calibration unit, from the definitions (1 G = 100 µT = 1000 mG, 1 µT = 1000 nT),
// written here independently of the library.
double milligauss_per(Unit u) {
  switch (u) {
    case Unit::microtesla: return 10.0;
    case Unit::nanotesla: return 0.01;
    case Unit::milligauss: return 1.0;
    case Unit::gauss: return 1000.0;
    case Unit::counts: return 10.0 / kCountsPerMicrotesla;
  }
  return 0;
}
double gauss_per(Unit u) { return milligauss_per(u) / 1000.0; }
double counts_per(Unit u) {
  return u == Unit::counts ? 1.0 : milligauss_per(u) / 10.0 * kCountsPerMicrotesla;
}

Mat3 mul(const Mat3& a, const Mat3& b) {
  Mat3 out{};
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c)
      for (int k = 0; k < 3; ++k) out[r][c] += a[r][k] * b[k][c];
  return out;
}
Vec3 mul(const Mat3& a, const Vec3& v) {
  Vec3 out{};
  for (int r = 0; r < 3; ++r)
    for (int k = 0; k < 3; ++k) out[r] += a[r][k] * v[k];
  return out;
}
Vec3 times(const Vec3& v, double s) { return {v[0] * s, v[1] * s, v[2] * s}; }
double norm(const Vec3& v) { return std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]); }

constexpr Mat3 kIdentity{{{1, 0, 0}, {0, 1, 0}, {0, 0, 1}}};
// The MPU-9250's axis map: accelerometer (x, y, z) = magnetometer (y, x, −z).
constexpr Mat3 kMpu9250{{{0, 1, 0}, {1, 0, 0}, {0, 0, -1}}};

// Rotation by `degrees` about `axis` (Rodrigues).
Mat3 rotation(double degrees, Vec3 axis) {
  const double n = norm(axis);
  for (double& c : axis) c /= n;
  const double t = degrees * 3.14159265358979323846 / 180.0, c = std::cos(t), s = std::sin(t);
  const double x = axis[0], y = axis[1], z = axis[2];
  return Mat3{{{c + x * x * (1 - c), x * y * (1 - c) - z * s, x * z * (1 - c) + y * s},
               {y * x * (1 - c) + z * s, c + y * y * (1 - c), y * z * (1 - c) - x * s},
               {z * x * (1 - c) - y * s, z * y * (1 - c) + x * s, c + z * z * (1 - c)}}};
}

constexpr double kFineDeg = 2.2;  // a hand-mounting error
const Mat3 kFine = rotation(kFineDeg, {0.3, -0.5, 0.8});
const Mat3 kMpu9250Fine = mul(kFine, kMpu9250);          // right angle plus mounting error
const Mat3 kGeneric = rotation(37.0, {1.0, 2.0, -0.5});  // not near any right angle

struct AlignmentCase {
  const char* name;
  std::optional<Mat3> alignment;
};
const std::vector<AlignmentCase> kExactAlignments{{"none", std::nullopt},
                                                  {"mpu9250", kMpu9250},
                                                  {"mpu9250+fine", kMpu9250Fine},
                                                  {"generic", kGeneric}};

// For targets whose orientation is an enum (ArduPilot, PX4): the alignment given, the frame the
// target keeps exactly (the right-angle part), and whether a fine rotation is lost.
struct EnumAlignmentCase {
  const char* name;
  std::optional<Mat3> alignment;
  Mat3 kept;
  bool fine_lost;
};
const std::vector<EnumAlignmentCase> kEnumAlignments{
    {"none", std::nullopt, kIdentity, false},
    {"mpu9250", kMpu9250, kMpu9250, false},
    {"mpu9250+fine", kMpu9250Fine, kMpu9250, true}};

// All 24 proper signed permutation matrices.
std::vector<Mat3> right_angle_rotations() {
  const int perms[6][3] = {{0, 1, 2}, {0, 2, 1}, {1, 0, 2}, {1, 2, 0}, {2, 0, 1}, {2, 1, 0}};
  std::vector<Mat3> out;
  for (const auto& p : perms)
    for (int signs = 0; signs < 8; ++signs) {
      Mat3 e{};
      for (int r = 0; r < 3; ++r) e[r][p[r]] = (signs >> r) & 1 ? -1.0 : 1.0;
      const double det = e[0][0] * (e[1][1] * e[2][2] - e[1][2] * e[2][1]) -
                         e[0][1] * (e[1][0] * e[2][2] - e[1][2] * e[2][0]) +
                         e[0][2] * (e[1][0] * e[2][1] - e[1][1] * e[2][0]);
      if (det > 0) out.push_back(e);
    }
  return out;
}

ExportOptions options_for(const std::string& target) {
  ExportOptions o;
  o.target = target;
  o.header = {"imu-07", 42, "2026-12-14T09:30:00Z", "0.1.0"};
  return o;
}

ExportedFile must_export(const Calibration& cal, const std::optional<Mat3>& alignment,
                         const ExportOptions& options) {
  ExportResult result = export_calibration(cal, alignment, options);
  if (const auto* e = std::get_if<ExportError>(&result)) {
    ADD_FAILURE() << options.target << ": " << to_string(e->code) << ": " << e->detail;
    return {};
  }
  return std::get<ExportedFile>(result);
}

ExportError must_fail(const Calibration& cal, const std::optional<Mat3>& alignment,
                      const ExportOptions& options) {
  ExportResult result = export_calibration(cal, alignment, options);
  if (const auto* e = std::get_if<ExportError>(&result)) return *e;
  ADD_FAILURE() << options.target << " exported although it should not";
  return {ExportErrorCode::invalid_option, ""};
}

// magcald's calibrated field (fit.hpp apply()), followed by `rotation`, times `scale`.
Vec3 expected(const Calibration& cal, const Mat3& rot, const Vec3& raw, double scale) {
  return times(mul(rot, apply(cal, raw)), scale);
}

void expect_field(const Vec3& got, const Vec3& want, const std::string& where) {
  const Vec3 d{got[0] - want[0], got[1] - want[1], got[2] - want[2]};
  EXPECT_LE(norm(d), kRelative * norm(want))
      << where << ": got (" << got[0] << ", " << got[1] << ", " << got[2] << ") want (" << want[0]
      << ", " << want[1] << ", " << want[2] << ")";
}

bool mentions(const std::vector<std::string>& sentences, const std::string& word) {
  for (const std::string& s : sentences)
    if (s.find(word) != std::string::npos) return true;
  return false;
}

std::string trace(Unit unit, const char* alignment) {
  return std::string("unit ") + std::string(to_string(unit)) + ", alignment " + alignment;
}

// ---- ArduPilot
// ------------------------------------------------------------------------------------

TEST(ArduPilot, ReproducesTheCalibratedFieldInMilligaussForEveryUnitAndSlot) {
  for (const Unit unit : kUnits) {
    for (const EnumAlignmentCase& a : kEnumAlignments) {
      const std::optional<Mat3>& alignment = a.alignment;
      for (const int slot : {1, 2, 3}) {
        SCOPED_TRACE(trace(unit, a.name) + ", compass " + std::to_string(slot));
        const Fixture f = make_fixture(unit);
        ExportOptions o = options_for("ardupilot");
        o.instance = slot;
        if (unit == Unit::counts) o.counts_per_ut = kCountsPerMicrotesla;
        const ExportedFile file = must_export(f.calibration, alignment, o);
        const auto params = parse_mission_planner(file.body);
        for (const Vec3& raw : f.data.raw)
          expect_field(ardupilot_correct(params, slot, times(raw, milligauss_per(unit))),
                       expected(f.calibration, a.kept, raw, milligauss_per(unit)), "sample");
        EXPECT_EQ(mentions(file.lost, "fine rotation of 2.2°"), a.fine_lost);
        EXPECT_EQ(file.lost.size(), a.fine_lost ? 1u : 0u);
        EXPECT_EQ(file.filename, "imu-07-ardupilot.parm");
      }
    }
  }
}

TEST(ArduPilot, EveryRightAngleRotationBecomesItsOrientation) {
  const Fixture f = make_fixture(Unit::microtesla);
  for (const Mat3& e : right_angle_rotations()) {
    const ExportedFile file = must_export(f.calibration, e, options_for("ardupilot"));
    const auto params = parse_mission_planner(file.body);
    for (const Vec3& raw : f.data.raw)
      expect_field(ardupilot_correct(params, 1, times(raw, 10.0)),
                   expected(f.calibration, e, raw, 10.0),
                   "ORIENT " + std::to_string(params.at("COMPASS_ORIENT")));
  }
}

TEST(ArduPilot, AFineRotationKeepsTheRightAngleExactlyAndSaysWhatIsLost) {
  const Fixture f = make_fixture(Unit::microtesla);
  const ExportedFile file = must_export(f.calibration, kMpu9250Fine, options_for("ardupilot"));
  const auto params = parse_mission_planner(file.body);
  for (const Vec3& raw : f.data.raw)  // kept: exactly the right-angle part
    expect_field(ardupilot_correct(params, 1, times(raw, 10.0)),
                 expected(f.calibration, kMpu9250, raw, 10.0), "sample");
  ASSERT_EQ(file.lost.size(), 1u);
  EXPECT_NE(file.lost[0].find("2.2°"), std::string::npos) << file.lost[0];
  EXPECT_NE(file.body.find("# lost: the alignment's fine rotation of 2.2°"), std::string::npos);
}

TEST(ArduPilot, NoAlignmentPinsOrientationToNoneAndDeviceIdIsWrittenWhenGiven) {
  const Fixture f = make_fixture(Unit::microtesla);
  ExportOptions o = options_for("ardupilot");
  o.instance = 2;
  o.device_id_param = 97539;
  const auto params = parse_mission_planner(must_export(f.calibration, std::nullopt, o).body);
  EXPECT_EQ(params.at("COMPASS_ORIENT2"), 0.0);
  EXPECT_EQ(params.at("COMPASS_DEV_ID2"), 97539.0);
  EXPECT_EQ(params.at("COMPASS_SCALE2"), 1.0);
  EXPECT_EQ(params.count("COMPASS_OFS_X"), 0u);  // slot 2 only
}

// ---- PX4 ----------------------------------------------------------------------------------------

TEST(PX4, ReproducesTheCalibratedFieldInGaussForEveryUnitAndSlot) {
  for (const Unit unit : kUnits) {
    for (const EnumAlignmentCase& a : kEnumAlignments) {
      const std::optional<Mat3>& alignment = a.alignment;
      for (const int slot : {0, 3}) {
        SCOPED_TRACE(trace(unit, a.name) + ", slot " + std::to_string(slot));
        const Fixture f = make_fixture(unit);
        ExportOptions o = options_for("px4");
        o.instance = slot;
        o.device_id_param = 396825;
        if (unit == Unit::counts) o.counts_per_ut = kCountsPerMicrotesla;
        const ExportedFile file = must_export(f.calibration, alignment, o);
        const auto rows = parse_qgc(file.body, 1);
        ASSERT_TRUE(rows);
        const Px4Magnetometer mag = px4_from_params(*rows, slot);
        for (const Vec3& raw : f.data.raw)
          expect_field(mag.correct(times(raw, gauss_per(unit))),
                       expected(f.calibration, a.kept, raw, gauss_per(unit)), "sample");
        const std::string id = "CAL_MAG" + std::to_string(slot) + "_ID";
        ASSERT_TRUE(rows->count(id));
        EXPECT_EQ(rows->at(id).value, 396825.0);
        EXPECT_EQ(rows->at(id).type, 6);  // MAV_PARAM_TYPE_INT32
        EXPECT_EQ(rows->count("CAL_MAG" + std::to_string(slot) + "_ROT"), alignment ? 1u : 0u);
        EXPECT_EQ(mentions(file.lost, "fine rotation of 2.2°"), a.fine_lost);
        EXPECT_EQ(file.lost.size(), a.fine_lost ? 1u : 0u);
      }
    }
  }
}

TEST(PX4, EveryRightAngleRotationBecomesItsRotation) {
  const Fixture f = make_fixture(Unit::microtesla);
  for (const Mat3& e : right_angle_rotations()) {
    const ExportedFile file = must_export(f.calibration, e, options_for("px4"));
    const Px4Magnetometer mag = px4_from_params(parse_qgc(file.body, 1).value(), 0);
    for (const Vec3& raw : f.data.raw)
      expect_field(mag.correct(times(raw, 0.01)), expected(f.calibration, e, raw, 0.01), "sample");
  }
}

TEST(PX4, AFineRotationKeepsTheRightAngleExactlyAndSaysWhatIsLost) {
  const Fixture f = make_fixture(Unit::microtesla);
  const ExportedFile file = must_export(f.calibration, kMpu9250Fine, options_for("px4"));
  const Px4Magnetometer mag = px4_from_params(parse_qgc(file.body, 1).value(), 0);
  for (const Vec3& raw : f.data.raw)
    expect_field(mag.correct(times(raw, 0.01)), expected(f.calibration, kMpu9250, raw, 0.01),
                 "sample");
  ASSERT_EQ(file.lost.size(), 1u);
  EXPECT_NE(file.lost[0].find("2.2°"), std::string::npos) << file.lost[0];
}

// PX4 takes a calibration vector only when it differs from the one held (after boot: zero offset,
// identity scale) by more than 0.01 (Magnetometer.cpp set_scale/set_offdiagonal). A nearly ideal
// soft iron is therefore dropped by PX4 itself: the export must say so, and what PX4 keeps (the
// offset) must still be exact.
TEST(PX4, SoftIronWithinPx4sChangeThresholdIsStatedAsLost) {
  sim::Device device = strong_device();
  device.soft_iron = {{{1.003, 0.002, 0.0}, {0.002, 0.998, 0.001}, {0.0, 0.001, 1.001}}};
  const Fixture f = make_fixture(Unit::microtesla, device);
  const ExportedFile file = must_export(f.calibration, std::nullopt, options_for("px4"));
  EXPECT_TRUE(mentions(file.lost, "scale")) << file.body;
  EXPECT_TRUE(mentions(file.lost, "off-diagonal")) << file.body;
  const Px4Magnetometer mag = px4_from_params(parse_qgc(file.body, 1).value(), 0);
  for (const Vec3& raw : f.data.raw) {
    const Vec3 kept = times(Vec3{raw[0] - f.calibration.offset[0], raw[1] - f.calibration.offset[1],
                                 raw[2] - f.calibration.offset[2]},
                            0.01);
    expect_field(mag.correct(times(raw, 0.01)), kept, "offset only");
  }
}

TEST(PX4, QGroundControlRowsCarryTheVehicleIdItChecks) {
  const Fixture f = make_fixture(Unit::microtesla);
  ExportOptions o = options_for("px4");
  o.mavlink_system_id = 7;
  o.mavlink_component_id = 1;
  const ExportedFile file = must_export(f.calibration, std::nullopt, o);
  EXPECT_FALSE(parse_qgc(file.body, 1)) << "QGroundControl rejects a file of another vehicle";
  const auto rows = parse_qgc(file.body, 7);
  ASSERT_TRUE(rows);
  EXPECT_EQ(rows->at("CAL_MAG0_XOFF").type, 9);  // MAV_PARAM_TYPE_REAL32
}

// ---- full-matrix targets: Fusion, MATLAB, SlimeVR, json ---------------------------------------

TEST(Fusion, ReproducesTheCalibratedFieldForEveryUnitAndAlignment) {
  for (const Unit unit : kUnits) {
    for (const AlignmentCase& a : kExactAlignments) {
      SCOPED_TRACE(trace(unit, a.name));
      const Fixture f = make_fixture(unit);
      const ExportedFile file = must_export(f.calibration, a.alignment, options_for("fusion"));
      const auto soft = parse_c_initialiser(file.body, "softIronMatrix");
      const auto hard = parse_c_initialiser(file.body, "hardIronOffset");
      for (const Vec3& raw : f.data.raw)
        expect_field(fusion_model_magnetic(soft, hard, raw),
                     expected(f.calibration, a.alignment.value_or(kIdentity), raw, 1.0), "sample");
      EXPECT_TRUE(file.lost.empty());
    }
  }
}

TEST(Matlab, ReproducesTheCalibratedFieldForEveryUnitAndAlignment) {
  for (const Unit unit : kUnits) {
    for (const AlignmentCase& a : kExactAlignments) {
      SCOPED_TRACE(trace(unit, a.name));
      const Fixture f = make_fixture(unit);
      const ExportedFile file = must_export(f.calibration, a.alignment, options_for("matlab"));
      const auto A = parse_matlab(file.body, "A");
      const auto b = parse_matlab(file.body, "b");
      const auto expmfs = parse_matlab(file.body, "expmfs");
      for (const Vec3& raw : f.data.raw)
        expect_field(matlab_calibrate(A, b, raw),
                     expected(f.calibration, a.alignment.value_or(kIdentity), raw, 1.0), "sample");
      ASSERT_EQ(expmfs.size(), 1u);
      EXPECT_EQ(expmfs[0], f.calibration.field_strength);
      EXPECT_EQ(file.filename, "magcald_imu_07.m");
      EXPECT_TRUE(file.lost.empty());
    }
  }
}

TEST(SlimeVR, ReproducesTheCalibratedFieldInCountsForEveryUnitAndAlignment) {
  for (const Unit unit : kUnits) {
    for (const AlignmentCase& a : kExactAlignments) {
      SCOPED_TRACE(trace(unit, a.name));
      const Fixture f = make_fixture(unit);
      ExportOptions o = options_for("slimevr");
      if (unit != Unit::counts) o.counts_per_ut = kCountsPerMicrotesla;
      const ExportedFile file = must_export(f.calibration, a.alignment, o);
      const auto m_b = parse_c_initialiser(file.body, "M_B");
      const auto m_ainv = parse_c_initialiser(file.body, "M_Ainv");
      // Without an alignment SlimeVR's own datasheet remap (my, mx, −mz) is the frame: kMpu9250.
      const Mat3 frame = a.alignment.value_or(kMpu9250);
      for (const Vec3& raw : f.data.raw)
        expect_field(slimevr_mag(m_b, m_ainv, times(raw, counts_per(unit))),
                     expected(f.calibration, frame, raw, counts_per(unit)), "sample");
      EXPECT_TRUE(file.lost.empty());
    }
  }
}

TEST(Json, ReproducesTheCalibratedFieldForEveryUnitAndAlignment) {
  for (const Unit unit : kUnits) {
    for (const AlignmentCase& a : kExactAlignments) {
      SCOPED_TRACE(trace(unit, a.name));
      const Fixture f = make_fixture(unit);
      const ExportedFile file = must_export(f.calibration, a.alignment, options_for("json"));
      const auto doc = nlohmann::json::parse(file.body);
      EXPECT_EQ(doc.at("unit"), std::string(to_string(unit)));
      EXPECT_EQ(doc.at("device_id"), "imu-07");
      EXPECT_EQ(doc.at("batch_id"), 42);
      EXPECT_EQ(doc.at("field_strength").get<double>(), f.calibration.field_strength);
      EXPECT_EQ(doc.at("alignment").is_null(), !a.alignment);
      const auto m = doc.at("matrix").get<std::vector<std::vector<double>>>();
      const auto b = doc.at("offset").get<std::vector<double>>();
      for (const Vec3& raw : f.data.raw) {
        Vec3 out{};
        for (int r = 0; r < 3; ++r)
          for (int c = 0; c < 3; ++c) out[r] += m[r][c] * (raw[c] - b[c]);
        expect_field(out, expected(f.calibration, a.alignment.value_or(kIdentity), raw, 1.0),
                     "sample");
      }
    }
  }
}

// ---- offset-only and diagonal targets: Betaflight, INAV ---------------------------------------

TEST(Betaflight, KeepsTheOffsetToTheNearestCountAndStatesTheSoftIronAsLost) {
  for (const Unit unit : kUnits) {
    for (const EnumAlignmentCase& a : kEnumAlignments) {
      const std::optional<Mat3>& alignment = a.alignment;
      SCOPED_TRACE(trace(unit, a.name));
      const Fixture f = make_fixture(unit);
      ExportOptions o = options_for("betaflight");
      if (unit != Unit::counts) o.counts_per_ut = kCountsPerMicrotesla;
      const ExportedFile file = must_export(f.calibration, alignment, o);
      const auto cli = parse_cli(file.body);
      ASSERT_TRUE(cli.count("mag_calibration")) << file.body;
      const auto zero = parse_c_initialiser("x = {" + cli.at("mag_calibration") + "}", "x");
      ASSERT_EQ(zero.size(), 3u);
      for (int i = 0; i < 3; ++i) {
        EXPECT_EQ(zero[i], std::round(zero[i]));
        EXPECT_LE(std::abs(zero[i] - f.calibration.offset[i] * counts_per(unit)), 0.5);
      }
      EXPECT_TRUE(mentions(file.lost, "soft iron"));
      EXPECT_EQ(mentions(file.lost, "alignment"), alignment.has_value());
    }
  }
}

// With an offset-only calibration in whole counts nothing is lost, and Betaflight's formula
// (compass.c compassUpdate: magADC − magZero) reproduces magcald's calibrated field exactly.
TEST(Betaflight, AnOffsetOnlyCalibrationInWholeCountsIsExactAndLosesNothing) {
  sim::Device device = strong_device();
  device.soft_iron = kIdentity;
  Fixture f = make_fixture(Unit::counts, device);
  f.calibration.soft_iron = kIdentity;
  for (double& c : f.calibration.offset) c = std::round(c);
  f.calibration.model = Model::offset;
  const ExportedFile file = must_export(f.calibration, std::nullopt, options_for("betaflight"));
  EXPECT_TRUE(file.lost.empty()) << file.lost.front();
  const auto zero =
      parse_c_initialiser("x = {" + parse_cli(file.body).at("mag_calibration") + "}", "x");
  for (const Vec3& raw : f.data.raw)
    expect_field({raw[0] - zero[0], raw[1] - zero[1], raw[2] - zero[2]},
                 expected(f.calibration, kIdentity, raw, 1.0), "sample");
}

// The extent of the simulated field ellipsoid along axis i, |h|·|S row i|, in counts: computed
// from the simulator's device, independently of the exporter's A⁻¹.
Vec3 extents_in_counts(const sim::Device& d) {
  Vec3 e{};
  for (int i = 0; i < 3; ++i) e[i] = d.field * norm(d.soft_iron[i]) * kCountsPerMicrotesla;
  return e;
}

TEST(INAV, KeepsOffsetAndPerAxisGainAndStatesWhatIsLost) {
  sim::Device diagonal = strong_device();
  diagonal.soft_iron = {{{1.45, 0, 0}, {0, 0.80, 0}, {0, 0, 1.10}}};
  for (const Unit unit : kUnits) {
    for (const bool full : {false, true}) {
      for (const EnumAlignmentCase& a : kEnumAlignments) {
        SCOPED_TRACE(trace(unit, a.name) + (full ? ", full soft iron" : ", diagonal soft iron"));
        const sim::Device device = full ? strong_device() : diagonal;
        const Fixture f = make_fixture(unit, device);
        ExportOptions o = options_for("inav");
        if (unit != Unit::counts) o.counts_per_ut = kCountsPerMicrotesla;
        const ExportedFile file = must_export(f.calibration, a.alignment, o);
        const auto cli = parse_cli(file.body);
        const Vec3 extent = extents_in_counts(device);
        std::array<int, 3> zero{}, gain{};
        const char axes[] = {'x', 'y', 'z'};
        for (int i = 0; i < 3; ++i) {
          zero[i] = std::stoi(cli.at(std::string("magzero_") + axes[i]));
          gain[i] = std::stoi(cli.at(std::string("maggain_") + axes[i]));
          EXPECT_LE(std::abs(zero[i] - f.calibration.offset[i] * counts_per(unit)), 0.5);
          EXPECT_LE(std::abs(gain[i] - extent[i]), 0.5 + 1e-9 * extent[i]);
        }
        EXPECT_EQ(mentions(file.lost, "off-diagonal"), full);
        EXPECT_TRUE(mentions(file.lost, "rounded"));
        EXPECT_EQ(mentions(file.lost, "alignment"), a.alignment.has_value());
        if (full) continue;
        // INAV's integer formula on integer counts, against 1024·A·(raw − b)/F (the calibrated
        // field normalised to 1024). Bound per axis, from what is rounded: the reading (±0.5) and
        // magzero (±0.5) move the result by 1024/gain each, the gain (±0.5) by |out|·0.5/(gain −
        // 0.5), and the integer division truncates by < 1.
        for (const Vec3& raw : f.data.raw) {
          const Vec3 raw_counts = times(raw, counts_per(unit));
          const std::array<std::int32_t, 3> reading{
              static_cast<std::int32_t>(std::lround(raw_counts[0])),
              static_cast<std::int32_t>(std::lround(raw_counts[1])),
              static_cast<std::int32_t>(std::lround(raw_counts[2]))};
          const auto out = inav_mag(zero, gain, reading);
          const Vec3 want = times(apply(f.calibration, raw), 1024.0 / f.calibration.field_strength);
          for (int i = 0; i < 3; ++i) {
            const double bound = 1024.0 / gain[i] + std::abs(want[i]) * 0.5 / (gain[i] - 0.5) + 1.0;
            EXPECT_LE(std::abs(out[i] - want[i]), bound) << "axis " << i;
          }
        }
      }
    }
  }
}

// ---- what every export shares -------------------------------------------------------------------

TEST(Export, EveryTextFormatNamesDeviceBatchTimeAndVersionInItsHeader) {
  const Fixture f = make_fixture(Unit::microtesla);
  for (const Target target : all_targets()) {
    ExportOptions o = options_for(std::string(to_string(target)));
    if (target == Target::slimevr || target == Target::betaflight || target == Target::inav)
      o.counts_per_ut = kCountsPerMicrotesla;
    const ExportedFile file = must_export(f.calibration, std::nullopt, o);
    SCOPED_TRACE(o.target);
    for (const char* text : {"imu-07", "42", "2026-12-14T09:30:00Z", "0.1.0"})
      EXPECT_NE(file.body.find(text), std::string::npos) << text;
    EXPECT_FALSE(file.content_type.empty());
    EXPECT_EQ(file.filename.find_first_not_of(
                  "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789._-"),
              std::string::npos);
  }
}

// A device id is free text in a comment. A newline in it must not start a parameter line, and a
// backslash must not splice the next C line into a `//` comment.
TEST(Export, HeaderTextCannotInjectLines) {
  const Fixture f = make_fixture(Unit::microtesla);
  ExportOptions o = options_for("ardupilot");
  o.header.device_id = "evil\nCOMPASS_OFS_X,999\\";
  const auto params = parse_mission_planner(must_export(f.calibration, std::nullopt, o).body);
  EXPECT_NE(params.at("COMPASS_OFS_X"), 999.0);
  o.target = "fusion";
  const ExportedFile fusion = must_export(f.calibration, std::nullopt, o);
  EXPECT_EQ(parse_c_initialiser(fusion.body, "softIronMatrix").size(), 9u);
  EXPECT_EQ(fusion.body.find('\\'), std::string::npos);
  o.target = "json";
  EXPECT_EQ(nlohmann::json::parse(must_export(f.calibration, std::nullopt, o).body).at("device_id"),
            o.header.device_id);
}

TEST(Export, ARealFitExportsToWhatApplyComputes) {
  sim::Options options;
  options.samples = 300;
  options.seed = 3;
  const sim::SimData data = sim::simulate(strong_device(), options);
  const FitResult result = fit({data.raw, Unit::microtesla, Model::automatic, {}});
  ASSERT_TRUE(std::holds_alternative<Calibration>(result));
  const Calibration& cal = std::get<Calibration>(result);
  ASSERT_TRUE(cal.accepted);
  const auto params =
      parse_mission_planner(must_export(cal, kMpu9250, options_for("ardupilot")).body);
  const ExportedFile fusion = must_export(cal, kMpu9250Fine, options_for("fusion"));
  const auto soft = parse_c_initialiser(fusion.body, "softIronMatrix");
  const auto hard = parse_c_initialiser(fusion.body, "hardIronOffset");
  for (const Vec3& raw : data.raw) {
    expect_field(ardupilot_correct(params, 1, times(raw, 10.0)), expected(cal, kMpu9250, raw, 10.0),
                 "ArduPilot");
    expect_field(fusion_model_magnetic(soft, hard, raw), expected(cal, kMpu9250Fine, raw, 1.0),
                 "Fusion");
  }
}

TEST(Export, AnUnusedCountsPerMicroteslaIsNotedNotSilent) {
  const Fixture f = make_fixture(Unit::microtesla);
  ExportOptions o = options_for("fusion");
  o.counts_per_ut = 6.67;
  EXPECT_TRUE(
      mentions(must_export(f.calibration, std::nullopt, o).notes, "counts_per_ut is not used"));
}

// ---- errors -------------------------------------------------------------------------------------

TEST(ExportErrors, MalformedOptionsAreRequestErrors) {
  const Fixture f = make_fixture(Unit::microtesla);
  struct Case {
    const char* what;
    ExportOptions options;
    ExportErrorCode code;
  };
  std::vector<Case> cases;
  auto add = [&](const char* what, const char* target, auto change, ExportErrorCode code) {
    ExportOptions o = options_for(target);
    change(o);
    cases.push_back({what, o, code});
  };
  add(
      "unknown target", "ardupilot4", [](ExportOptions&) {}, ExportErrorCode::unknown_target);
  add(
      "empty target", "", [](ExportOptions&) {}, ExportErrorCode::unknown_target);
  add(
      "ArduPilot compass 0", "ardupilot", [](ExportOptions& o) { o.instance = 0; },
      ExportErrorCode::instance_out_of_range);
  add(
      "ArduPilot compass 4", "ardupilot", [](ExportOptions& o) { o.instance = 4; },
      ExportErrorCode::instance_out_of_range);
  add(
      "PX4 slot 4", "px4", [](ExportOptions& o) { o.instance = 4; },
      ExportErrorCode::instance_out_of_range);
  add(
      "PX4 slot -1", "px4", [](ExportOptions& o) { o.instance = -1; },
      ExportErrorCode::instance_out_of_range);
  add(
      "instance on Fusion", "fusion", [](ExportOptions& o) { o.instance = 1; },
      ExportErrorCode::invalid_option);
  add(
      "device id on MATLAB", "matlab", [](ExportOptions& o) { o.device_id_param = 5; },
      ExportErrorCode::invalid_option);
  add(
      "device id beyond int32", "px4", [](ExportOptions& o) { o.device_id_param = 1LL << 31; },
      ExportErrorCode::invalid_option);
  add(
      "negative device id", "ardupilot", [](ExportOptions& o) { o.device_id_param = -1; },
      ExportErrorCode::invalid_option);
  add(
      "counts_per_ut 0", "slimevr", [](ExportOptions& o) { o.counts_per_ut = 0.0; },
      ExportErrorCode::invalid_option);
  add(
      "counts_per_ut NaN", "inav", [](ExportOptions& o) { o.counts_per_ut = std::nan(""); },
      ExportErrorCode::invalid_option);
  add(
      "MAVLink id 0", "px4", [](ExportOptions& o) { o.mavlink_system_id = 0; },
      ExportErrorCode::invalid_option);
  add(
      "MAVLink id 256", "px4", [](ExportOptions& o) { o.mavlink_component_id = 256; },
      ExportErrorCode::invalid_option);
  add(
      "MAVLink id on ArduPilot", "ardupilot", [](ExportOptions& o) { o.mavlink_system_id = 2; },
      ExportErrorCode::invalid_option);
  for (const Case& c : cases) {
    SCOPED_TRACE(c.what);
    const ExportError e = must_fail(f.calibration, std::nullopt, c.options);
    EXPECT_EQ(e.code, c.code) << e.detail;
    EXPECT_TRUE(is_request_error(e.code));
    EXPECT_FALSE(e.detail.empty());
  }
}

TEST(ExportErrors, CountsToPhysicalAndBackNeedCountsPerMicrotesla) {
  const Fixture counts = make_fixture(Unit::counts);
  for (const char* target : {"ardupilot", "px4"}) {
    const ExportError e = must_fail(counts.calibration, std::nullopt, options_for(target));
    EXPECT_EQ(e.code, ExportErrorCode::counts_per_ut_required) << target;
    EXPECT_FALSE(is_request_error(e.code));
    EXPECT_NE(e.detail.find("counts_per_ut"), std::string::npos) << e.detail;
  }
  const Fixture physical = make_fixture(Unit::nanotesla);
  for (const char* target : {"slimevr", "betaflight", "inav"})
    EXPECT_EQ(must_fail(physical.calibration, std::nullopt, options_for(target)).code,
              ExportErrorCode::counts_per_ut_required)
        << target;
  // Unit-agnostic targets take counts as they are.
  for (const char* target : {"fusion", "matlab", "json"})
    must_export(counts.calibration, std::nullopt, options_for(target));
}

TEST(ExportErrors, AlignmentsTheTargetCannotTakeAreUnprocessable) {
  const Fixture f = make_fixture(Unit::microtesla);
  Mat3 reflection = kMpu9250;
  reflection[2][2] = 1;  // det −1: a left-handed magnetometer (LSM9DS1-like)
  const Mat3 beyond = mul(rotation(kRightAngleToleranceDeg + 1.0, {0, 0, 1}), kMpu9250);
  const Mat3 within = mul(rotation(kRightAngleToleranceDeg - 0.5, {0, 0, 1}), kMpu9250);
  for (const char* target : {"ardupilot", "px4"}) {
    SCOPED_TRACE(target);
    for (const Mat3& bad : {reflection, beyond, kGeneric}) {
      const ExportError e = must_fail(f.calibration, bad, options_for(target));
      EXPECT_EQ(e.code, ExportErrorCode::alignment_not_representable) << e.detail;
      EXPECT_FALSE(is_request_error(e.code));
    }
    must_export(f.calibration, within, options_for(target));
  }
  // Full-matrix targets take a reflection as it is.
  must_export(f.calibration, reflection, options_for("fusion"));
  Mat3 skewed = kIdentity;
  skewed[0][1] = 0.01;
  EXPECT_EQ(must_fail(f.calibration, skewed, options_for("fusion")).code,
            ExportErrorCode::invalid_alignment);
  Mat3 nan = kIdentity;
  nan[1][1] = std::nan("");
  EXPECT_EQ(must_fail(f.calibration, nan, options_for("json")).code,
            ExportErrorCode::invalid_alignment);
}

TEST(ExportErrors, BadOrRefusedCalibrationsAreUnprocessable) {
  const Fixture f = make_fixture(Unit::microtesla);
  Calibration refused = f.calibration;
  refused.accepted = false;
  EXPECT_EQ(must_fail(refused, std::nullopt, options_for("json")).code,
            ExportErrorCode::refused_calibration);
  ExportOptions allow = options_for("json");
  allow.allow_refused = true;
  must_export(refused, std::nullopt, allow);
  Calibration nan = f.calibration;
  nan.offset[1] = std::nan("");
  EXPECT_EQ(must_fail(nan, std::nullopt, options_for("matlab")).code,
            ExportErrorCode::invalid_calibration);
  Calibration zero_field = f.calibration;
  zero_field.field_strength = 0;
  EXPECT_EQ(must_fail(zero_field, std::nullopt, options_for("ardupilot")).code,
            ExportErrorCode::invalid_calibration);
  Calibration asymmetric = f.calibration;
  asymmetric.soft_iron[0][1] += 1e-3;
  EXPECT_EQ(must_fail(asymmetric, std::nullopt, options_for("px4")).code,
            ExportErrorCode::invalid_calibration);
}

TEST(ExportErrors, CountsThatOverflowInt16AreRefused) {
  Fixture f = make_fixture(Unit::counts);
  f.calibration.offset[0] = 40000;  // beyond int16
  for (const char* target : {"betaflight", "inav"})
    EXPECT_EQ(must_fail(f.calibration, std::nullopt, options_for(target)).code,
              ExportErrorCode::value_out_of_range)
        << target;
}

TEST(ExportErrors, EveryCodeHasAStableDistinctSlug) {
  std::set<std::string> slugs;
  for (int c = 0; c <= static_cast<int>(ExportErrorCode::value_out_of_range); ++c)
    slugs.insert(std::string(to_string(static_cast<ExportErrorCode>(c))));
  EXPECT_EQ(slugs.size(), 9u);
  EXPECT_EQ(to_string(ExportErrorCode::counts_per_ut_required), "counts-per-ut-required");
}

}  // namespace
}  // namespace magcal::exporting
