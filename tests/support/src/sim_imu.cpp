// The simulator's accelerometer; see magcal/sim_imu.hpp for the model.
#include "magcal/sim_imu.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <array>
#include <cmath>
#include <numbers>
#include <random>

namespace magcal::sim {
namespace {

using Eigen::Matrix3d;
using Eigen::Vector3d;
constexpr double kDeg = std::numbers::pi / 180.0;
// Distinct streams from the magnetometer's (simulate() seeds with Options::seed itself).
constexpr std::uint64_t kAccelStream = 0xa11c0ffee5eedull;
constexpr std::uint64_t kMountStream = 0x5ca1ab1e0ddba11ull;
constexpr std::uint64_t kTurnStream = 0x7e57ed7a11ed5ull;

Matrix3d to_eigen(const Mat3& m) {
  Matrix3d e;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) e(r, c) = m[r][c];
  return e;
}
Mat3 to_mat3(const Matrix3d& e) {
  Mat3 m{};
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) m[r][c] = e(r, c);
  return m;
}
Vector3d to_eigen(const Vec3& v) { return {v[0], v[1], v[2]}; }
Vec3 to_vec3(const Vector3d& v) { return {v[0], v[1], v[2]}; }

Vector3d random_unit(std::mt19937_64& rng) {
  std::normal_distribution<double> g(0.0, 1.0);
  return Vector3d(g(rng), g(rng), g(rng)).normalized();
}

Matrix3d random_rotation(std::mt19937_64& rng) {
  std::normal_distribution<double> g(0.0, 1.0);
  Eigen::Quaterniond q(g(rng), g(rng), g(rng), g(rng));
  q.normalize();
  return q.toRotationMatrix();
}

// Indices of `fraction` of n samples in bursts of `burst` consecutive ones, ascending.
std::vector<std::size_t> pick_bursts(std::size_t n, double fraction, std::size_t burst,
                                     std::mt19937_64& rng) {
  const std::size_t want = std::size_t(std::llround(std::clamp(fraction, 0.0, 1.0) * double(n)));
  burst = std::max<std::size_t>(1, burst);
  std::vector<char> flag(n, 0);
  std::size_t have = 0;
  std::uniform_int_distribution<std::size_t> pos(0, n - 1);
  while (have < want) {
    const std::size_t start = pos(rng);
    for (std::size_t k = 0; k < burst && start + k < n && have < want; ++k)
      if (!flag[start + k]) {
        flag[start + k] = 1;
        ++have;
      }
  }
  std::vector<std::size_t> idx;
  for (std::size_t i = 0; i < n; ++i)
    if (flag[i]) idx.push_back(i);
  return idx;
}

// A new burst starts where the previous index is not adjacent.
bool starts_burst(const std::vector<std::size_t>& idx, std::size_t k) {
  return k == 0 || idx[k - 1] + 1 != idx[k];
}

double dip_deg(const Vector3d& world) { return std::asin(world[2] / world.norm()) / kDeg; }

}  // namespace

Mat3 mpu9250_axis_map() { return {{{0, 1, 0}, {1, 0, 0}, {0, 0, -1}}}; }

std::vector<Mat3> signed_axis_maps() {
  std::vector<Mat3> out;
  std::array<int, 3> perm{0, 1, 2};
  do {
    for (int bits = 0; bits < 8; ++bits) {
      Mat3 m{};
      for (int j = 0; j < 3; ++j) m[j][perm[j]] = (bits >> j) & 1 ? -1.0 : 1.0;
      out.push_back(m);
    }
  } while (std::next_permutation(perm.begin(), perm.end()));
  return out;
}

Mat3 mounted(const Mat3& map, std::uint64_t seed, double min_deg, double max_deg) {
  std::mt19937_64 rng(seed ^ kMountStream);
  const Vector3d axis = random_unit(rng);
  const double angle = std::uniform_real_distribution<double>(min_deg, max_deg)(rng) * kDeg;
  return to_mat3(Eigen::AngleAxisd(angle, axis).toRotationMatrix() * to_eigen(map));
}

double rotation_angle_deg(const Mat3& a, const Mat3& b) {
  const Matrix3d r = to_eigen(a) * to_eigen(b).transpose();
  const double c = std::clamp((r.trace() - 1.0) / 2.0, -1.0, 1.0);
  return std::acos(c) / kDeg;
}

ImuData simulate_imu(const Device& device, const ImuOptions& options) {
  Options mag_options = options.mag;
  mag_options.record_truth = true;  // the orientations drive the accelerometer
  ImuData d;
  d.mag = simulate(device, mag_options);
  d.accelerometer = options.accel;
  d.true_dip_deg = device.inclination_deg;
  const std::size_t n = d.mag.raw.size();

  std::mt19937_64 rng(options.mag.seed ^ kAccelStream);
  d.moving = pick_bursts(n, options.moving_fraction, options.moving_burst, rng);
  d.disturbed = pick_bursts(n, options.disturbed_fraction, options.disturbed_burst, rng);

  const Matrix3d q = to_eigen(options.accel.mag_to_accel);
  const Matrix3d s = to_eigen(device.soft_iron);
  const double inc = device.inclination_deg * kDeg;
  const Vector3d h_world = device.field * Vector3d(std::cos(inc), 0.0, std::sin(inc));
  const Vector3d down_world(0.0, 0.0, 1.0);
  std::normal_distribution<double> noise(0.0, options.accel.noise);
  std::uniform_real_distribution<double> moving_g(options.moving_min_g, options.moving_max_g);
  std::uniform_real_distribution<double> disturbance(options.disturbance_min,
                                                     options.disturbance_max);

  d.accel.resize(n);
  std::size_t next_moving = 0;
  Vector3d a_dyn = Vector3d::Zero();
  for (std::size_t i = 0; i < n; ++i) {
    const Matrix3d world_to_mag = to_eigen(d.mag.orientation[i]).transpose();
    Vector3d f = -(q * (world_to_mag * down_world));
    if (next_moving < d.moving.size() && d.moving[next_moving] == i) {
      if (starts_burst(d.moving, next_moving)) a_dyn = moving_g(rng) * random_unit(rng);
      f += q * (world_to_mag * a_dyn);
      ++next_moving;
    }
    Vector3d reading;
    for (int k = 0; k < 3; ++k)
      reading[k] = options.accel.gain[k] * f[k] + options.accel.offset[k] + noise(rng);
    reading *= options.accel.unit_per_g;
    if (options.accel.convention == AccelConvention::gravity) reading = -reading;
    d.accel[i] = to_vec3(reading);
  }

  Vector3d delta = Vector3d::Zero();
  const double scale = d.mag.unit_per_microtesla;
  for (std::size_t k = 0; k < d.disturbed.size(); ++k) {
    const std::size_t i = d.disturbed[k];
    if (starts_burst(d.disturbed, k)) delta = disturbance(rng) * random_unit(rng);
    const Matrix3d world_to_mag = to_eigen(d.mag.orientation[i]).transpose();
    Vector3d raw = to_eigen(d.mag.raw[i]) + scale * (s * (world_to_mag * delta));
    if (options.mag.quantum > 0.0)
      for (int c = 0; c < 3; ++c)
        raw[c] = options.mag.quantum * std::round(raw[c] / options.mag.quantum);
    d.mag.raw[i] = to_vec3(raw);
    d.disturbed_dip_change_deg.push_back(dip_deg(h_world + delta) - dip_deg(h_world));
  }

  std::mt19937_64 turn_rng(options.mag.seed ^ kTurnStream);
  d.turned = pick_bursts(n, options.turned_fraction, options.turned_burst, turn_rng);
  std::uniform_real_distribution<double> turn(options.turn_min_deg, options.turn_max_deg);
  Matrix3d turn_matrix = Matrix3d::Identity();
  for (std::size_t k = 0; k < d.turned.size(); ++k) {
    if (starts_burst(d.turned, k))
      turn_matrix =
          Eigen::AngleAxisd(turn(turn_rng) * kDeg, random_unit(turn_rng)).toRotationMatrix();
    const std::size_t i = d.turned[k];
    d.accel[i] = to_vec3(turn_matrix * to_eigen(d.accel[i]));
    // In the accelerometer frame: down and the true field, then down turned.
    const Matrix3d world_to_accel = q * to_eigen(d.mag.orientation[i]).transpose();
    const Vector3d down = world_to_accel * down_world, field = world_to_accel * h_world;
    const double seen =
        std::asin(std::clamp((turn_matrix * down).dot(field.normalized()), -1.0, 1.0));
    d.turned_dip_change_deg.push_back(seen / kDeg - device.inclination_deg);
  }
  return d;
}

double rms_compass_heading_error_deg(const Device& device, const ImuData& data,
                                     const CompassParameters& p, std::size_t attitudes,
                                     std::uint64_t seed) {
  const Accelerometer& acc = data.accelerometer;
  const Matrix3d q_true = to_eigen(acc.mag_to_accel);
  const Matrix3d s = to_eigen(device.soft_iron);
  const double inc = device.inclination_deg * kDeg;
  const Vector3d h_world = device.field * Vector3d(std::cos(inc), 0.0, std::sin(inc));
  const Vector3d raw_offset = to_eigen(data.mag.true_offset);  // in the output unit
  const double scale = data.mag.unit_per_microtesla;
  const Matrix3d a = to_eigen(p.soft_iron), m = to_eigen(p.mag_to_accel);
  const Vector3d b = to_eigen(p.offset);
  const double down_sign = p.convention == AccelConvention::specific_force ? -1.0 : 1.0;

  std::mt19937_64 rng(seed);
  double sum = 0.0;
  for (std::size_t k = 0; k < attitudes; ++k) {
    const Matrix3d world_to_accel = random_rotation(rng);
    // Truth: noise-free readings at this attitude.
    const Vector3d h_accel = world_to_accel * h_world;
    const Vector3d raw = scale * (s * (q_true.transpose() * h_accel)) + raw_offset;
    const Vector3d f = -(world_to_accel * Vector3d(0.0, 0.0, 1.0));
    Vector3d reading;
    for (int c = 0; c < 3; ++c) reading[c] = acc.gain[c] * f[c] + acc.offset[c];
    reading *= acc.unit_per_g;
    if (acc.convention == AccelConvention::gravity) reading = -reading;
    // The compass.
    const Vector3d field = m * (a * (raw - b));
    Vector3d calibrated_accel;
    for (int c = 0; c < 3; ++c)
      calibrated_accel[c] = p.accel_scale[c] * (reading[c] - p.accel_offset[c]);
    const Vector3d down = down_sign * calibrated_accel.normalized();
    const Vector3d north_est = (field - field.dot(down) * down).normalized();
    const Vector3d north_true_body = world_to_accel * Vector3d(1.0, 0.0, 0.0);
    const Vector3d north_true = (north_true_body - north_true_body.dot(down) * down).normalized();
    const double e = std::atan2(down.dot(north_est.cross(north_true)), north_est.dot(north_true));
    sum += e * e;
  }
  return attitudes ? std::sqrt(sum / double(attitudes)) / kDeg : 0.0;
}

}  // namespace magcal::sim
