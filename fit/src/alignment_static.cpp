// fit/src/alignment_static.cpp — step (a): which samples are quasi-static.
//
// At rest the accelerometer reads gravity alone, and only then is its direction "down". A moving
// sample adds the body's acceleration a_dyn: the reading's direction is off by up to |a_dyn|/g
// radians, and its magnitude by up to |a_dyn| along the direction of motion. The magnitude is
// what a batch of samples without gyro can test: a sample is quasi-static when
//
//     | |aᵢ| − median |a| |  ≤  kQuasiStaticTolerance · median |a|
//
// The median (over the samples that do not read exactly zero) is the robust estimate of 1 g in
// the data's unit: at least half the samples of a calibration recording are close to rest. The
// test sees only acceleration along the reading; acceleration across it (a sideways jerk) changes
// |a| only to second order and is left to the robust dip residual of step (c), which rejects a
// sample whose dip disagrees with the rest by more than 4.685 robust σ.
//
// Squared magnitudes are compared (no square root per sample).
#include <algorithm>

#include "alignment_detail.hpp"

namespace magcal::detail {
namespace {

// 5 % of g. An uncalibrated consumer accelerometer at rest already reads |a| = 1 g ± 3–5 %
// across attitudes (sensitivity tolerance ±3 % on the MPU-9250/ICM-20948 datasheets; zero-g
// offsets of 1–4 % of g in the published calibrations of the LSM9DS1, ICM-20948 and LSM303
// recordings in data/real9): a tighter gate would discard whole attitudes of a still sensor, not
// motion. A sample that passes has at most 0.05 g of acceleration along the reading, i.e. its
// direction is off by at most ≈ 3° from that component; step (c) then rejects the ones whose dip
// disagrees.
constexpr double kQuasiStaticTolerance = 0.05;

double squared_norm(const Vec3& a) { return a[0] * a[0] + a[1] * a[1] + a[2] * a[2]; }

}  // namespace

StaticGate quasi_static(std::span<const Vec3> accel) {
  StaticGate gate;
  gate.is_static.assign(accel.size(), 0);
  std::vector<double> norms2;
  norms2.reserve(accel.size());
  for (const Vec3& a : accel)
    if (const double q = squared_norm(a); q > 0.0) norms2.push_back(q);
  if (norms2.empty()) return gate;
  auto mid = norms2.begin() + norms2.size() / 2;
  std::nth_element(norms2.begin(), mid, norms2.end());
  const double median2 = *mid;
  gate.median_norm = std::sqrt(median2);
  const double low = (1.0 - kQuasiStaticTolerance) * (1.0 - kQuasiStaticTolerance) * median2;
  const double high = (1.0 + kQuasiStaticTolerance) * (1.0 + kQuasiStaticTolerance) * median2;
  for (std::size_t i = 0; i < accel.size(); ++i) {
    const double q = squared_norm(accel[i]);
    if (q >= low && q <= high) {
      gate.is_static[i] = 1;
      ++gate.count;
    }
  }
  return gate;
}

}  // namespace magcal::detail
