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
// the data's unit: at least half the samples of a calibration recording are close to rest. It is
// taken over a time-stratified subsample of kMedianSamples: its relative error, ≈ 1.25·s/√n for
// a spread s of |a|, is then below 0.2 % for spreads up to 3 %, far inside the 5 % tolerance. The
// test sees only acceleration along the reading; acceleration across it (a sideways jerk) changes
// |a| only to second order and is left to the robust dip residual of step (c), which rejects a
// sample whose dip disagrees with the rest by more than 4.685 robust σ.
//
// Squared magnitudes are compared (no square root per sample); the pass that applies the band
// (StaticBand::contains) is the one that builds the set of static samples.
#include <algorithm>
#include <limits>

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

constexpr std::size_t kMedianSamples = 500;

}  // namespace

StaticBand quasi_static_band(std::span<const Vec3> accel) {
  StaticBand band;
  // Finite, nonzero squared norms of the subsample (all samples if the subsample has none).
  std::vector<double> norms2;
  const auto usable = [](double q) { return q > 0.0 && q <= std::numeric_limits<double>::max(); };
  for (std::size_t i : stratified(accel.size(), kMedianSamples))
    if (const double q = squared_norm(accel[i]); usable(q)) norms2.push_back(q);
  if (norms2.empty())
    for (const Vec3& a : accel)
      if (const double q = squared_norm(a); usable(q)) norms2.push_back(q);
  if (norms2.empty()) return band;
  auto mid = norms2.begin() + norms2.size() / 2;
  std::nth_element(norms2.begin(), mid, norms2.end());
  const double median2 = *mid;
  band.median_norm = std::sqrt(median2);
  band.low2 = (1.0 - kQuasiStaticTolerance) * (1.0 - kQuasiStaticTolerance) * median2;
  band.high2 = (1.0 + kQuasiStaticTolerance) * (1.0 + kQuasiStaticTolerance) * median2;
  return band;
}

}  // namespace magcal::detail
