// The real recordings in ../shared/data/real (SOURCES.md there describes each). Every recording
// except the planar hmc5883l_nliaudat must fit with |calibrated| nearly constant; whether each
// should be *accepted* is decided per recording below from what SOURCES.md says about it.
// Skips with a message where the folder is absent (a user's machine).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "magcal/fit.hpp"

namespace magcal {
namespace {

const std::filesystem::path kData = MAGCAL_SHARED_DATA;

// |calibrated| nearly constant: rms of |A(x − b)| − F at most this % of F. Hand tumbles of MEMS
// sensors leave 0.5–2 % (noise, slow hand-held disturbances, sensor non-linearity); the engine's
// own acceptance limit is 3 %, so every usable recording must be below it.
constexpr double kNearlyConstantPct = 3.0;

std::vector<Vec3> load(const std::string& name) {
  std::ifstream in(kData / name / "samples.csv");
  std::vector<Vec3> out;
  std::string line;
  std::getline(in, line);  // header x,y,z
  while (std::getline(in, line)) {
    std::replace(line.begin(), line.end(), ',', ' ');
    std::istringstream ss(line);
    Vec3 v{};
    if (ss >> v[0] >> v[1] >> v[2]) out.push_back(v);
  }
  return out;
}

struct Recording {
  const char* name;
  Unit unit;
  bool accept;  // should a calibration service accept it?
  const char* why;
};

// Units from SOURCES.md. Counts have no physical plausibility check.
const Recording kRecordings[] = {
    {"lsm9ds1_jremington", Unit::counts, true, "301-sample hand tumble in 3D"},
    {"lsm303_altimu10v3", Unit::counts, true, "301-sample slow hand tumble in 3D"},
    {"icm20948_jremington", Unit::counts, true, "300-sample hand tumble 'in all directions'"},
    {"mpu9250_jremington", Unit::counts, true, "301-sample hand tumble; radius ≈ 71 counts"},
    {"lis3mdl_balboa_jremington", Unit::counts, true,
     "541 samples; severe but constant hard iron (offset 2.8× radius) is what calibration is for"},
    {"fxos8700_michaelwro", Unit::microtesla, true, "324-sample tumble in µT, radius ≈ 53 µT"},
    // The file is the authors' "noisy_raw_data.csv": its per-sample noise leaves ≈ 6 % of F after
    // any ellipsoid fit, above the 3 % acceptance limit: refused (residual_too_high) is right.
    {"qmc5883l_tomisuarez", Unit::counts, false, "19743 samples, the authors' noisy log"},
    {"qmc5883l_tomisuarez_filtered", Unit::counts, true, "second log of the same sensor"},
    {"rm3100_mxl_test0_axisrot", Unit::microtesla, true,
     "360° about each body axis: the three-rotation procedure, outdoors"},
    {"rm3100_mxl_test1_axisrot", Unit::microtesla, true, "repeat of test0"},
    {"mpu9250_bbblue_mxl_test1_axisrot", Unit::microtesla, true,
     "same trajectory; 75 % sample-and-hold repeats only re-weight samples"},
    {"hmc5883l_sunsided_set2_fullsphere", Unit::gauss, true,
     "multi-axis sweep covering the sphere"},
    {"hmc5883l_sunsided_set2_axisrot", Unit::gauss, true, "two 360° turns about each axis"},
    {"hmc5883l_sunsided_set1_tiltsphere", Unit::gauss, true, "tilt sweep over the sphere"},
    {"unknown_ckexplorer", Unit::counts, true,
     "12000-sample gentle tumble; unit unstated (≈ Gauss?), so fitted as counts: no field check"},
};

Calibration fit_recording(const std::string& name, Unit unit) {
  const std::vector<Vec3> samples = load(name);
  FitRequest rq;
  rq.samples = samples;
  rq.unit = unit;
  FitResult r = fit(rq);
  if (auto* e = std::get_if<FitError>(&r)) ADD_FAILURE() << name << ": " << e->detail;
  return std::holds_alternative<Calibration>(r) ? std::get<Calibration>(r) : Calibration{};
}

std::string reasons(const Calibration& c) {
  std::string s;
  for (Reason r : c.reasons) s += std::string(to_string(r)) + " ";
  return s;
}

class RealData : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!std::filesystem::exists(kData / "SOURCES.md"))
      GTEST_SKIP() << "real recordings not found at " << kData << " (only on the project machine)";
  }
};

TEST_F(RealData, EveryRecordingFitsAndIsJudgedAsExpected) {
  std::printf("%-36s %-8s %6s %7s %5s %8s %s\n", "recording", "model", "N", "rmse%", "cov",
              "accepted", "reasons");
  for (const Recording& rec : kRecordings) {
    if (!std::filesystem::exists(kData / rec.name / "samples.csv")) {
      ADD_FAILURE() << rec.name << " missing";
      continue;
    }
    const Calibration c = fit_recording(rec.name, rec.unit);
    std::printf("%-36s %-8s %6zu %7.2f %5.2f %8s %s\n", rec.name,
                std::string(to_string(c.model)).c_str(), c.samples, c.rmse_pct, c.coverage.fraction,
                c.accepted ? "yes" : "no", reasons(c).c_str());
    // The noisy QMC5883L log is the one exception to the 3 % bound (see its entry): its rms is
    // bounded at 8 % — still one ellipsoid, with noise twice the acceptance limit.
    const double bound = std::string(rec.name) == "qmc5883l_tomisuarez" ? 8.0 : kNearlyConstantPct;
    EXPECT_LE(c.rmse_pct, bound) << rec.name;
    EXPECT_EQ(c.accepted, rec.accept)
        << rec.name << " (" << rec.why << "): " << reasons(c) << "\n  " << c.model_reason;
  }
}

TEST_F(RealData, PlanarRecordingIsRefused) {
  // hmc5883l_nliaudat: yaw-only, z spans 503–577 while x/y sweep a circle of ≈ 190 µT.
  const Calibration c = fit_recording("hmc5883l_nliaudat", Unit::microtesla);
  EXPECT_FALSE(c.accepted);
  const bool geometric = std::find(c.reasons.begin(), c.reasons.end(),
                                   Reason::degenerate_geometry) != c.reasons.end() ||
                         std::find(c.reasons.begin(), c.reasons.end(),
                                   Reason::insufficient_coverage) != c.reasons.end();
  EXPECT_TRUE(geometric) << reasons(c);
  EXPECT_NE(c.model, Model::full);
}

// Repeat recordings of one sensor should agree. The bound per axis is
// 3·sqrt(σ₁² + σ₂²) from the fits' own predicted 1σ, plus a floor for what changes between
// recordings that the noise model cannot know about (stated per pair).
void expect_agree(const char* a, const char* b, Unit unit, double floor, const char* floor_why) {
  const Calibration ca = fit_recording(a, unit), cb = fit_recording(b, unit);
  for (int k = 0; k < 3; ++k) {
    const double bound =
        3.0 * std::hypot(ca.uncertainty.offset_std[k], cb.uncertainty.offset_std[k]) + floor;
    std::printf("%s vs %s: offset[%d] %.4g vs %.4g (Δ %.3g, bound %.3g; %s)\n", a, b, k,
                ca.offset[k], cb.offset[k], ca.offset[k] - cb.offset[k], bound, floor_why);
    EXPECT_NEAR(ca.offset[k], cb.offset[k], bound) << a << " vs " << b << " axis " << k;
    EXPECT_NEAR(ca.radii[k], cb.radii[k], 0.02 * ca.field_strength) << a << " vs " << b;
  }
}

TEST_F(RealData, RepeatRecordingsAgree) {
  // Same RM3100, same day, same trajectory (SOURCES.md). Floor 1 µT: a drone's motors/battery
  // currents differ between logs.
  expect_agree("rm3100_mxl_test0_axisrot", "rm3100_mxl_test1_axisrot", Unit::microtesla, 1.0,
               "floor 1 µT: vehicle currents differ between logs");
  // Same HMC5883L session; SOURCES.md: the authors' two fits agree to ≈ 0.003 G in centre.
  expect_agree("hmc5883l_sunsided_set2_axisrot", "hmc5883l_sunsided_set2_fullsphere", Unit::gauss,
               0.005, "floor 0.005 G: the published agreement is 0.003 G");
}

}  // namespace
}  // namespace magcal
