// The alignment's full-data pass (fit/src/alignment_pass.cpp) in each of its encodings — the
// widest lanes the processor has and the baseline's two — against a scalar evaluation of its
// contract (Refinement in alignment_detail.hpp) written here from the formulas: every residual,
// the selection and every sum. The set sizes cover every count of samples left over after the
// full groups of two and of four lanes; the samples include disturbed and moving ones (both sides
// of the selection) and samples whose field or acceleration is zero (no direction: never used).
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <numbers>
#include <vector>

#include "alignment_detail.hpp"
#include "magcal/sim_imu.hpp"

namespace magcal::detail {
namespace {

using Eigen::Matrix4d;

struct Expected {
  std::vector<double> residual;
  std::vector<std::size_t> rejected;
  double n_used = 0, rss = 0, sum_r = 0;
  Vector3d sum_ur = Vector3d::Zero(), sum_w = Vector3d::Zero();
  Matrix3d sum_wm_sym = Matrix3d::Zero();
  Matrix4d information = Matrix4d::Zero();
};

// The contract, one sample at a time: m = A(raw − b), h = Q m/|m|, ĝ = sign·a/|a|, d = ĝ·h,
// r = d − s; used when both vectors have a direction, |r| ≤ τ and (r·4.685/τ)² + z² ≤ χ²,
// z = (|m| − F)/rmse. Over the used ones: Σr², Σr, Σur and [[Σuuᵀ, −Σu], [−Σuᵀ, n]] with
// u = h × ĝ; Σwᵢ and sym Σwᵢmᵢᵀ with wᵢ = (r/|m|)(Qᵀĝ − d·m/|m|).
Expected evaluate(const StaticSet& set, const Matrix3d& q, double s, double threshold) {
  Expected e;
  e.residual.assign(set.magnetometer.size(), std::numeric_limits<double>::quiet_NaN());
  Matrix3d wm = Matrix3d::Zero();
  for (std::size_t k = 0; k < set.size(); ++k) {
    const std::size_t i = set.index[k];
    const Vec3 &raw = set.magnetometer[i], &acc = set.accelerometer[i];
    const Vector3d m = set.soft_iron * (Vector3d(raw[0], raw[1], raw[2]) - set.offset);
    const Vector3d a(acc[0], acc[1], acc[2]);
    const bool directions = m.norm() > 0.0 && a.norm() > 0.0;
    const Vector3d h = directions ? Vector3d(q * m / m.norm()) : Vector3d(q * m);
    const Vector3d g = directions ? Vector3d(set.down_sign * a / a.norm()) : Vector3d(a);
    const double d = g.dot(h), r = d - s;
    e.residual[i] = r;
    const double z = (m.norm() - set.field_strength) * set.inv_rmse;
    const double scaled = r * kTukeyC / threshold;
    const bool used =
        directions && std::fabs(r) <= threshold && scaled * scaled + z * z <= kJointChi2;
    if (!used) {
      e.rejected.push_back(i);
      continue;
    }
    e.n_used += 1;
    e.rss += r * r;
    e.sum_r += r;
    const Vector3d u = h.cross(g);
    e.sum_ur += u * r;
    e.information.topLeftCorner<3, 3>() += u * u.transpose();
    e.information.block<3, 1>(0, 3) -= u;
    const Vector3d w = r / m.norm() * (q.transpose() * g - d * m / m.norm());
    e.sum_w += w;
    wm += w * m.transpose();
  }
  e.information.block<1, 3>(3, 0) = e.information.block<3, 1>(0, 3).transpose();
  e.information(3, 3) = e.n_used;
  e.sum_wm_sym = (wm + wm.transpose()) / 2;
  return e;
}

// Simulated samples (disturbed, moving) and the calibration's truth, with the last samples made
// directionless: a zero acceleration, a field reading at the offset.
struct Case {
  sim::ImuData data;
  std::vector<Vec3> mag, accel;
  Matrix3d q;
  double s = 0;
};

Case make_case() {
  sim::ImuOptions o;
  o.mag.samples = 1003;
  o.mag.noise = 0.5;
  o.mag.seed = 11;
  o.disturbed_fraction = 0.1;
  o.moving_fraction = 0.1;
  o.accel.mag_to_accel = sim::mounted(sim::mpu9250_axis_map(), 11);
  Case c;
  c.data = sim::simulate_imu(sim::Device{}, o);
  c.mag = c.data.mag.raw;
  c.accel = c.data.accel;
  c.accel[c.accel.size() - 3] = {0, 0, 0};
  c.mag[c.mag.size() - 7] = c.data.mag.true_offset;
  for (int r = 0; r < 3; ++r)
    for (int k = 0; k < 3; ++k) c.q(r, k) = c.data.accelerometer.mag_to_accel[r][k];
  c.s = std::sin(c.data.true_dip_deg * std::numbers::pi / 180.0);
  return c;
}

StaticSet set_of(const Case& c, std::size_t first, std::size_t count) {
  StaticSet set;
  set.magnetometer = c.mag;
  set.accelerometer = c.accel;
  const sim::SimData& t = c.data.mag;
  for (int r = 0; r < 3; ++r)
    for (int k = 0; k < 3; ++k) set.soft_iron(r, k) = t.true_soft_iron[r][k];
  set.offset = Vector3d(t.true_offset[0], t.true_offset[1], t.true_offset[2]);
  set.field_strength = t.true_field;
  set.inv_rmse = 1.0 / 0.5;
  set.index.reset(new std::size_t[c.mag.size()]);
  // Every other sample from `first`: the index is not contiguous, as static_set()'s is not.
  for (std::size_t k = 0; k < count; ++k) set.index[k] = first + 2 * k;
  set.count = count;
  return set;
}

// x and y equal to rounding, relative to the number of terms summed (`scale`): each term is ≤ 1.
void expect_sum(double x, double y, double scale, const char* what) {
  EXPECT_NEAR(x, y, 1e-12 * std::max(scale, 1.0)) << what;
}

void expect_matches(const Refinement& got, const Expected& want, const char* encoding) {
  SCOPED_TRACE(encoding);
  ASSERT_EQ(got.residual.size(), want.residual.size());
  for (std::size_t i = 0; i < want.residual.size(); ++i) {
    if (std::isnan(want.residual[i])) {
      EXPECT_TRUE(std::isnan(got.residual[i])) << "sample " << i << " is not in the set";
      continue;
    }
    EXPECT_NEAR(got.residual[i], want.residual[i], 1e-14) << "sample " << i;
  }
  EXPECT_EQ(got.rejected, want.rejected);
  EXPECT_EQ(got.n_used, want.n_used);
  const double n = std::max(want.n_used, 1.0);
  expect_sum(got.rss, want.rss, n, "rss");
  expect_sum(got.sum_r, want.sum_r, n, "sum_r");
  for (int a = 0; a < 3; ++a) {
    expect_sum(got.sum_ur[a], want.sum_ur[a], n, "sum_ur");
    expect_sum(got.sum_w[a], want.sum_w[a], n, "sum_w");
    for (int b = 0; b < 3; ++b) expect_sum(got.sum_wm_sym(a, b), want.sum_wm_sym(a, b), n, "wm");
  }
  for (int a = 0; a < 4; ++a)
    for (int b = 0; b < 4; ++b)
      expect_sum(got.align_information(a, b), want.information(a, b), n, "information");
}

Refinement run(const StaticSet& set, const Case& c, double threshold, PassLanes lanes) {
  Refinement out;
  out.residual.assign(c.mag.size(), std::numeric_limits<double>::quiet_NaN());
  full_data_pass(set, c.q, c.s, threshold, out, lanes);
  return out;
}

TEST(AlignmentPass, EveryEncodingMeetsTheContractForEveryRemainder) {
  const Case c = make_case();
  // τ of 4.685 × the dip scatter of σ 0.5 µT on 50 µT (≈ 0.01): disturbed and moving samples
  // fall outside it, the others inside.
  const double threshold = kTukeyC * 0.0104;
  for (std::size_t count : {0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 497, 498, 499, 500}) {
    // The last sets end on the directionless samples.
    const std::size_t first = count >= 497 ? c.mag.size() - 2 * count + 1 : 3 * count;
    SCOPED_TRACE(count);
    const StaticSet set = set_of(c, first, count);
    const Expected want = evaluate(set, c.q, c.s, threshold);
    const Refinement widest = run(set, c, threshold, PassLanes::widest);
    const Refinement two = run(set, c, threshold, PassLanes::two);
    expect_matches(widest, want, "widest");
    expect_matches(two, want, "two lanes");
    // The same IEEE operations in every lane: the encodings' residuals agree to the bit (NaN
    // included, so compared as bytes).
    EXPECT_EQ(0, std::memcmp(widest.residual.data(), two.residual.data(),
                             two.residual.size() * sizeof(double)));
    if (count >= 497) {
      // Both sides of the selection are exercised, and the directionless samples are rejected.
      EXPECT_GT(want.rejected.size(), 20u);
      EXPECT_GT(want.n_used, 400.0);
    }
  }
}

}  // namespace
}  // namespace magcal::detail
