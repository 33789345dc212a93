// Shared helpers of the drift and thermal tests: DriftPoints of a simulated device (the
// statistics tests draw offsets directly: the rules are about statistics, not about fitting) and
// rate counting.
#pragma once

#include <cmath>
#include <cstdint>
#include <random>
#include <vector>

#include "magcal/drift.hpp"
#include "magcal/sim.hpp"

namespace magcal::testing {

inline constexpr int64_t kDayUs = int64_t{86400} * 1000000;

// A point with isotropic formal 1σ `sigma` on offset and radii, radii all `field`.
inline DriftPoint point(Vec3 offset, double sigma, double field = 50.0, double day = 0.0) {
  DriftPoint p;
  p.time_us = static_cast<int64_t>(day * static_cast<double>(kDayUs));
  p.batch_id = static_cast<int64_t>(day) + 1;
  p.offset = offset;
  p.radii = {field, field, field};
  p.field_strength = field;
  p.rmse = 0.1;
  p.offset_std = {sigma, sigma, sigma};
  p.radii_std = {sigma, sigma, sigma};
  p.field_std = sigma;
  for (int i = 0; i < 3; ++i) p.offset_cov[i][i] = sigma * sigma;
  return p;
}

// The simulated stable sensor of the rate tests, in µT: F = 50 µT, a between-session
// offset scatter 0.35 µT per axis (0.7 % of F, inside the prior's 90 % interval 0.32–1.19 %),
// radii scattering 0.1 µT between sessions, and fits whose formal 1σ is 0.05 µT (what a
// 300-sample tumble at 0.4 µT noise reaches: 0.4·√(3/300) = 0.04).
struct SensorModel {
  double field = 50.0;
  double offset_scatter = 0.35;
  double radii_scatter = 0.1;
  double formal_sigma = 0.05;
  Vec3 offset{12.0, -25.0, 8.0};
};

// One calibration of `sensor` on `day` whose true offset is `truth` (µT): the session scatter and
// the fit's own error drawn from `rng`, the stated 1σ the formal one.
inline DriftPoint calibration(const SensorModel& sensor, const Vec3& truth, double day,
                              std::mt19937_64& rng) {
  std::normal_distribution<double> g(0.0, 1.0);
  const double offset_sd = std::sqrt(sensor.offset_scatter * sensor.offset_scatter +
                                     sensor.formal_sigma * sensor.formal_sigma);
  const double radii_sd = std::sqrt(sensor.radii_scatter * sensor.radii_scatter +
                                    sensor.formal_sigma * sensor.formal_sigma);
  Vec3 b{};
  for (int i = 0; i < 3; ++i) b[i] = truth[i] + offset_sd * g(rng);
  DriftPoint p = point(b, sensor.formal_sigma, sensor.field, day);
  for (int i = 0; i < 3; ++i) p.radii[i] = sensor.field + radii_sd * g(rng);
  p.field_strength = std::cbrt(p.radii[0] * p.radii[1] * p.radii[2]);
  return p;
}

// Fraction helper for the rate tests.
inline double rate(int hits, int trials) { return static_cast<double>(hits) / trials; }

}  // namespace magcal::testing
