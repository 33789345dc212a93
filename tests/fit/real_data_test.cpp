// The real recordings (SOURCES.md in ../shared/data/real describes each; tests/data/README.md says
// which are vendored). One test per recording: every recording except the planar
// hmc5883l_nliaudat must fit with |calibrated| nearly constant, and whether it should be
// *accepted* is decided per recording from what SOURCES.md says about how it was recorded — not
// from what the engine answered. A recording found neither in tests/data nor in ../shared/data
// skips with its name (only the ones whose source states no licence can be missing on a clone).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>

#include "magcal/fit.hpp"
#include "magcal/test_data.hpp"

namespace magcal {
namespace {

// |calibrated| nearly constant: the rms of |A(x − b)| − F is at most this % of F. There is no noise
// model for a real recording to derive it from, so it is the engine's own acceptance limit
// (kMaxRmsePct): a recording SOURCES.md describes as a usable calibration tumble must be
// explainable by one ellipsoid to the precision the service demands of any upload. Hand tumbles
// of MEMS sensors leave 0.5–2 % (sensor noise, slow hand-held disturbances, non-linearity).
constexpr double kNearlyConstantPct = 3.0;

struct Recording {
  const char* name;
  Unit unit;        // from SOURCES.md
  bool accept;      // should a calibration service accept it? (from how it was recorded)
  double max_rmse;  // bound on rmse_pct (kNearlyConstantPct unless the entry says why not)
  const char* why;
};

// Counts have no physical plausibility check.
const Recording kRecordings[] = {
    {"lsm9ds1_jremington", Unit::counts, true, kNearlyConstantPct, "301-sample hand tumble in 3D"},
    {"lsm303_altimu10v3", Unit::counts, true, kNearlyConstantPct,
     "301-sample slow hand tumble in 3D"},
    {"icm20948_jremington", Unit::counts, true, kNearlyConstantPct,
     "300-sample hand tumble 'in all directions'"},
    {"mpu9250_jremington", Unit::counts, true, kNearlyConstantPct,
     "301-sample hand tumble; radius ≈ 71 counts"},
    {"lis3mdl_balboa_jremington", Unit::counts, true, kNearlyConstantPct,
     "541 samples; severe but constant hard iron (offset 2.8× radius) is what calibration is for"},
    {"fxos8700_michaelwro", Unit::microtesla, true, kNearlyConstantPct,
     "324-sample tumble in µT, radius ≈ 53 µT"},
    // The authors' "noisy_raw_data.csv" (they publish a filtered log of the same sensor beside
    // it): its sample-to-sample noise is several % of F, above the acceptance limit, so refused
    // for residual_too_high is right. Bound 8 %: a wrong shape would leave far more (this sensor's
    // radii differ by a factor 2.2, so a sphere misses by tens of %), so ≤ 8 % still says "one
    // ellipsoid plus noise" while allowing noise of more than twice the limit.
    {"qmc5883l_tomisuarez", Unit::counts, false, 8.0, "19743 samples, the authors' noisy log"},
    {"qmc5883l_tomisuarez_filtered", Unit::counts, true, kNearlyConstantPct,
     "second, filtered log of the same sensor"},
    {"rm3100_mxl_test0_axisrot", Unit::microtesla, true, kNearlyConstantPct,
     "360° about each body axis: the three-rotation procedure, outdoors"},
    {"rm3100_mxl_test1_axisrot", Unit::microtesla, true, kNearlyConstantPct, "repeat of test0"},
    {"mpu9250_bbblue_mxl_test1_axisrot", Unit::microtesla, true, kNearlyConstantPct,
     "same trajectory; 75 % sample-and-hold repeats only re-weight samples"},
    {"hmc5883l_sunsided_set2_fullsphere", Unit::gauss, true, kNearlyConstantPct,
     "multi-axis sweep covering the sphere"},
    {"hmc5883l_sunsided_set2_axisrot", Unit::gauss, true, kNearlyConstantPct,
     "two 360° turns about each axis"},
    {"hmc5883l_sunsided_set1_tiltsphere", Unit::gauss, true, kNearlyConstantPct,
     "tilt sweep over the sphere"},
    {"unknown_ckexplorer", Unit::counts, true, kNearlyConstantPct,
     "12000-sample gentle tumble; unit unstated (≈ Gauss?), so fitted as counts: no field check"},
};

// gtest prints a parameter into the test's description (and gtest_discover_tests into the ctest
// name): the recording's name, not the struct's bytes.
void PrintTo(const Recording& recording, std::ostream* out) { *out << recording.name; }

// Reads x,y,z rows (header skipped). Empty when the file cannot be read.
std::vector<Vec3> load(const std::filesystem::path& file) {
  std::ifstream in(file);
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

Calibration fit_file(const std::filesystem::path& file, Unit unit) {
  const std::vector<Vec3> samples = load(file);
  EXPECT_GT(samples.size(), 100u) << file;
  FitRequest rq;
  rq.samples = samples;
  rq.unit = unit;
  FitResult r = fit(rq);
  if (auto* e = std::get_if<FitError>(&r)) ADD_FAILURE() << file << ": " << e->detail;
  return std::holds_alternative<Calibration>(r) ? std::get<Calibration>(r) : Calibration{};
}

std::string reasons(const Calibration& c) {
  std::string s;
  for (Reason r : c.reasons) s += std::string(to_string(r)) + " ";
  return s;
}

// Finds a recording of ../shared/data/real or tests/data/real; the test skips (with the
// recording's name and where it looked) when it is in neither.
#define MAGCAL_FIND_RECORDING(var, name)                                               \
  const std::optional<std::filesystem::path> var = test::recording_file("real", name); \
  if (!var) GTEST_SKIP() << test::missing_recording("real", name)

class RealRecording : public ::testing::TestWithParam<Recording> {};

TEST_P(RealRecording, FitsAndIsJudgedAsSourcesMdSays) {
  const Recording& rec = GetParam();
  MAGCAL_FIND_RECORDING(file, rec.name);
  const Calibration c = fit_file(*file, rec.unit);
  std::printf("%-36s %-8s %6zu rmse %5.2f %% cov %4.2f %s %s (%s)\n", rec.name,
              std::string(to_string(c.model)).c_str(), c.samples, c.rmse_pct, c.coverage.fraction,
              c.accepted ? "accepted" : "refused", reasons(c).c_str(), file->c_str());
  EXPECT_LE(c.rmse_pct, rec.max_rmse) << rec.name;
  EXPECT_EQ(c.accepted, rec.accept)
      << rec.name << " (" << rec.why << "): " << reasons(c) << "\n  " << c.model_reason;
  if (!rec.accept) {
    EXPECT_NE(std::find(c.reasons.begin(), c.reasons.end(), Reason::residual_too_high),
              c.reasons.end())
        << rec.name << ": refused, but not for its noise: " << reasons(c);
  }
}

INSTANTIATE_TEST_SUITE_P(Recordings, RealRecording, ::testing::ValuesIn(kRecordings),
                         [](const ::testing::TestParamInfo<Recording>& info) {
                           return std::string(info.param.name);
                         });

TEST(RealData, PlanarRecordingIsRefused) {
  // hmc5883l_nliaudat: yaw-only, z spans 503–577 while x/y sweep a circle of ≈ 190 µT.
  MAGCAL_FIND_RECORDING(file, "hmc5883l_nliaudat");
  const Calibration c = fit_file(*file, Unit::microtesla);
  EXPECT_FALSE(c.accepted);
  const bool geometric = std::find(c.reasons.begin(), c.reasons.end(),
                                   Reason::degenerate_geometry) != c.reasons.end() ||
                         std::find(c.reasons.begin(), c.reasons.end(),
                                   Reason::insufficient_coverage) != c.reasons.end();
  EXPECT_TRUE(geometric) << reasons(c);
  EXPECT_NE(c.model, Model::full);
}

// Repeat recordings of one sensor should agree. Per axis, the offsets may differ by
// 3·√(σ₁² + σ₂²) from the fits' own predicted 1σ (the fits are independent) plus a floor for what
// changes between recordings that the noise model cannot know about (stated per pair); the radii
// likewise with their own 1σ and the same floor.
void expect_agree(const std::filesystem::path& a, const std::filesystem::path& b, Unit unit,
                  double floor, const char* floor_why) {
  const Calibration ca = fit_file(a, unit), cb = fit_file(b, unit);
  for (int k = 0; k < 3; ++k) {
    const double bound =
        3.0 * std::hypot(ca.uncertainty.offset_std[k], cb.uncertainty.offset_std[k]) + floor;
    std::printf("offset[%d] %.4g vs %.4g (Δ %.3g, bound %.3g; %s)\n", k, ca.offset[k], cb.offset[k],
                ca.offset[k] - cb.offset[k], bound, floor_why);
    EXPECT_NEAR(ca.offset[k], cb.offset[k], bound) << a << " vs " << b << " axis " << k;
    const double radius_bound =
        3.0 * std::hypot(ca.uncertainty.radii_std[k], cb.uncertainty.radii_std[k]) + floor;
    std::printf("radius[%d] %.4g vs %.4g (Δ %.3g, bound %.3g)\n", k, ca.radii[k], cb.radii[k],
                ca.radii[k] - cb.radii[k], radius_bound);
    EXPECT_NEAR(ca.radii[k], cb.radii[k], radius_bound) << a << " vs " << b << " radius " << k;
  }
}

TEST(RealData, RepeatRecordingsOfTheRm3100Agree) {
  // Same RM3100, same day, same trajectory (SOURCES.md). Floor 1 µT (2 % of F): a drone's motor
  // and battery currents differ between logs and move the apparent hard iron by that order.
  MAGCAL_FIND_RECORDING(a, "rm3100_mxl_test0_axisrot");
  MAGCAL_FIND_RECORDING(b, "rm3100_mxl_test1_axisrot");
  expect_agree(*a, *b, Unit::microtesla, 1.0, "floor 1 µT: vehicle currents differ between logs");
}

TEST(RealData, SingleAxisAndFullSphereRecordingsOfOneSessionAgree) {
  // Same HMC5883L session; SOURCES.md: the authors' two fits agree to ≈ 0.003 G in centre and
  // their semi-axes are identical. Floor 0.005 G (1 % of F ≈ 0.54 G): the published agreement with
  // a margin for the different trajectories (single-axis turns vs a sweep).
  MAGCAL_FIND_RECORDING(a, "hmc5883l_sunsided_set2_axisrot");
  MAGCAL_FIND_RECORDING(b, "hmc5883l_sunsided_set2_fullsphere");
  expect_agree(*a, *b, Unit::gauss, 0.005, "floor 0.005 G: the published agreement is 0.003 G");
}

}  // namespace
}  // namespace magcal
