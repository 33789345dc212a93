// Simulator implementation; see magcal/sim.hpp for the model.
#include "magcal/sim.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <numbers>
#include <random>

namespace magcal::sim {
namespace {

using Eigen::Matrix3d;
using Eigen::Vector3d;
constexpr double kDeg = std::numbers::pi / 180.0;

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

Matrix3d axis_rotation(int axis, double angle) {
  return Eigen::AngleAxisd(angle, Vector3d::Unit(axis)).toRotationMatrix();
}
// Yaw (z), pitch (y), roll (x), aerospace order: R = Rz(yaw)·Ry(pitch)·Rx(roll).
Matrix3d ypr(double yaw, double pitch, double roll) {
  return axis_rotation(2, yaw) * axis_rotation(1, pitch) * axis_rotation(0, roll);
}

Matrix3d random_rotation(std::mt19937_64& rng) {
  std::normal_distribution<double> g(0.0, 1.0);
  Eigen::Quaterniond q(g(rng), g(rng), g(rng), g(rng));
  q.normalize();
  return q.toRotationMatrix();
}

// Small random rotation, each angle N(0, σ).
Matrix3d wobble(std::mt19937_64& rng, double sigma_deg) {
  if (sigma_deg <= 0.0) return Matrix3d::Identity();
  std::normal_distribution<double> g(0.0, sigma_deg * kDeg);
  return ypr(g(rng), g(rng), g(rng));
}

double unit_scale(const Options& o) {
  switch (o.unit) {
    case Unit::microtesla: return 1.0;
    case Unit::nanotesla: return 1000.0;
    case Unit::milligauss: return 10.0;
    case Unit::gauss: return 0.01;
    case Unit::counts: return o.counts_per_microtesla;
  }
  return 1.0;
}

std::vector<Matrix3d> trajectory(const Options& o, std::mt19937_64& rng) {
  const std::size_t n = o.samples;
  std::vector<Matrix3d> rs;
  rs.reserve(n);
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  switch (o.trajectory) {
    case Trajectory::random_orientations:
      for (std::size_t i = 0; i < n; ++i) rs.push_back(random_rotation(rng));
      break;
    case Trajectory::axis_rotations: {
      // Home pose: a generic yaw so that the field is not aligned with a body axis.
      const Matrix3d home = ypr(35.0 * kDeg, 0.0, 0.0);
      for (std::size_t i = 0; i < n; ++i) {
        const std::size_t leg = std::min<std::size_t>(2, i * 3 / n);
        const std::size_t start = leg * n / 3, end = (leg + 1) * n / 3;
        const double t = double(i - start) / double(std::max<std::size_t>(1, end - start));
        rs.push_back(home * axis_rotation(int(leg), 2.0 * std::numbers::pi * t) *
                     wobble(rng, o.wobble_deg));
      }
      break;
    }
    case Trajectory::figure_eight: {
      const Matrix3d base = random_rotation(rng);
      const double a = o.figure_eight_amplitude_deg * kDeg;
      const double loops = std::max(1, o.figure_eight_loops);
      for (std::size_t i = 0; i < n; ++i) {
        const double phase = 2.0 * std::numbers::pi * loops * double(i) / double(n);
        rs.push_back(base * ypr(a * std::sin(phase), 0.5 * a * std::sin(2.0 * phase), 0.0) *
                     wobble(rng, 1.0));
      }
      break;
    }
    case Trajectory::level_only: {
      // Uniform over the spherical cap of tilt ≤ max_tilt: cos(tilt) uniform in [cos max, 1].
      const double cmax = std::cos(o.max_tilt_deg * kDeg);
      for (std::size_t i = 0; i < n; ++i) {
        const double yaw = 2.0 * std::numbers::pi * u01(rng);
        const double tilt = std::acos(1.0 - u01(rng) * (1.0 - cmax));
        const double dir = 2.0 * std::numbers::pi * u01(rng);
        const Matrix3d tilt_rot =
            Eigen::AngleAxisd(tilt, Vector3d(std::cos(dir), std::sin(dir), 0.0)).toRotationMatrix();
        rs.push_back(axis_rotation(2, yaw) * tilt_rot);
      }
      break;
    }
    case Trajectory::planar: {
      const int axis = std::clamp(o.planar_axis, 0, 2);
      // Put the rotated body axis along world down so the motion is a yaw, as on a table.
      Matrix3d align = Matrix3d::Identity();
      if (axis == 0) align = axis_rotation(1, -std::numbers::pi / 2);  // body x → world z
      if (axis == 1) align = axis_rotation(0, std::numbers::pi / 2);   // body y → world z
      for (std::size_t i = 0; i < n; ++i) {
        const double angle = 2.0 * std::numbers::pi * double(i) / double(n);
        rs.push_back(axis_rotation(2, angle) * align * wobble(rng, o.wobble_deg * 0.3));
      }
      break;
    }
  }
  return rs;
}

std::vector<std::size_t> pick_outliers(const Options& o, std::mt19937_64& rng) {
  const std::size_t n = o.samples;
  const double fraction = std::clamp(o.outlier_fraction, 0.0, 1.0);
  const std::size_t want = std::size_t(std::llround(fraction * double(n)));
  const std::size_t burst = std::max<std::size_t>(1, o.outlier_burst);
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

Vector3d random_unit(std::mt19937_64& rng) {
  std::normal_distribution<double> g(0.0, 1.0);
  Vector3d v(g(rng), g(rng), g(rng));
  return v.normalized();
}

}  // namespace

Device random_device(std::uint64_t seed) {
  std::mt19937_64 rng(seed ^ 0x9e3779b97f4a7c15ull);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Device d;
  d.offset = {60.0 * u(rng) / std::sqrt(3.0), 60.0 * u(rng) / std::sqrt(3.0),
              60.0 * u(rng) / std::sqrt(3.0)};
  Matrix3d s;
  for (int r = 0; r < 3; ++r) s(r, r) = 1.0 + 0.15 * u(rng);
  s(0, 1) = s(1, 0) = 0.05 * u(rng);
  s(0, 2) = s(2, 0) = 0.05 * u(rng);
  s(1, 2) = s(2, 1) = 0.05 * u(rng);
  d.soft_iron = to_mat3(s);
  d.field = 30.0 + 30.0 * (u(rng) + 1.0) / 2.0;
  d.inclination_deg = 60.0 * u(rng);
  return d;
}

SimData simulate(const Device& device, const Options& options_in) {
  Options o = options_in;
  o.samples = std::max<std::size_t>(1, o.samples);
  std::mt19937_64 rng(o.seed);
  const std::vector<Matrix3d> rs = trajectory(o, rng);
  const std::vector<std::size_t> outliers = pick_outliers(o, rng);

  const Matrix3d s = to_eigen(device.soft_iron);
  const Vector3d b = to_eigen(device.offset);
  const double inc = device.inclination_deg * kDeg;
  const Vector3d h_world = device.field * Vector3d(std::cos(inc), 0.0, std::sin(inc));
  const double scale = unit_scale(o);
  const Vector3d extra = o.unit == Unit::counts ? to_eigen(o.counts_offset) : Vector3d::Zero();

  SimData d;
  d.unit = o.unit;
  d.unit_per_microtesla = scale;
  d.outliers = outliers;
  d.noise = o.noise * scale;
  const double cbrt_det = std::cbrt(s.determinant());
  d.true_offset = to_vec3(b * scale + extra);
  d.true_soft_iron = to_mat3(cbrt_det * s.inverse());
  d.true_field = cbrt_det * device.field * scale;
  Eigen::SelfAdjointEigenSolver<Matrix3d> eig(s);
  d.true_radii = {eig.eigenvalues()[2] * device.field * scale,
                  eig.eigenvalues()[1] * device.field * scale,
                  eig.eigenvalues()[0] * device.field * scale};

  d.raw.resize(o.samples);
  if (o.record_truth) {
    d.orientation.resize(o.samples);
    d.body_direction.resize(o.samples);
    d.clean_raw.resize(o.samples);
  }
  std::normal_distribution<double> noise(0.0, o.noise);
  std::uniform_real_distribution<double> mag(o.outlier_min, o.outlier_max);
  std::size_t next_outlier = 0;
  Vector3d disturbance = Vector3d::Zero();
  // AR(1) noise state; with φ = 0 each draw passes through unchanged (same stream as white noise).
  const double phi = std::clamp(o.noise_correlation, 0.0, 0.999);
  const double innovation = std::sqrt(1.0 - phi * phi);
  Vector3d correlated = Vector3d::Zero();
  for (std::size_t i = 0; i < o.samples; ++i) {
    const Vector3d h_body = rs[i].transpose() * h_world;
    const Vector3d clean = s * h_body + b;
    const Vector3d white(noise(rng), noise(rng), noise(rng));
    correlated = i == 0 ? white : Vector3d(phi * correlated + innovation * white);
    Vector3d raw = clean + correlated;
    if (next_outlier < outliers.size() && outliers[next_outlier] == i) {
      // Bursts share one disturbance: start a new one where the previous index is not adjacent.
      if (next_outlier == 0 || outliers[next_outlier - 1] + 1 != i)
        disturbance = mag(rng) * random_unit(rng);
      raw += disturbance;
      ++next_outlier;
    }
    raw = raw * scale + extra;
    if (o.quantum > 0.0)
      for (int k = 0; k < 3; ++k) raw[k] = o.quantum * std::round(raw[k] / o.quantum);
    d.raw[i] = to_vec3(raw);
    if (o.record_truth) {
      d.orientation[i] = to_mat3(rs[i]);
      d.body_direction[i] = to_vec3(h_body.normalized());
      d.clean_raw[i] = to_vec3(clean * scale + extra);
    }
  }
  return d;
}

double heading_error_deg(const Mat3& body_to_world, const Vec3& calibrated) {
  const Vector3d world = to_eigen(body_to_world) * to_eigen(calibrated);
  double deg = std::atan2(world[1], world[0]) / kDeg;
  if (deg <= -180.0) deg += 360.0;
  return deg;
}

namespace {
template <class Err>
double rms_over_clean(const SimData& data, const Mat3& soft_iron, const Vec3& offset, Err err) {
  const Matrix3d a = to_eigen(soft_iron);
  const Vector3d b = to_eigen(offset);
  double sum = 0.0;
  std::size_t n = 0;
  for (std::size_t i = 0; i < data.clean_raw.size(); ++i) {
    const Vector3d cal = a * (to_eigen(data.clean_raw[i]) - b);
    const double e = err(i, cal);
    sum += e * e;
    ++n;
  }
  return n ? std::sqrt(sum / double(n)) : 0.0;
}
}  // namespace

double rms_heading_error_deg(const SimData& data, const Mat3& soft_iron, const Vec3& offset) {
  return rms_over_clean(data, soft_iron, offset, [&](std::size_t i, const Vector3d& cal) {
    return heading_error_deg(data.orientation[i], to_vec3(cal));
  });
}

double rms_direction_error_deg(const SimData& data, const Mat3& soft_iron, const Vec3& offset) {
  return rms_over_clean(data, soft_iron, offset, [&](std::size_t i, const Vector3d& cal) {
    const double c = std::clamp(cal.normalized().dot(to_eigen(data.body_direction[i])), -1.0, 1.0);
    return std::acos(c) / kDeg;
  });
}

Device device_at(const DriftingDevice& device, double t) {
  Device d = device.start;
  for (int k = 0; k < 3; ++k) d.offset[k] += t * device.velocity[k];
  return d;
}

std::vector<SimData> simulate_sessions(const DriftingDevice& device, const Options& options,
                                       std::span<const double> times) {
  std::vector<SimData> out;
  out.reserve(times.size());
  for (std::size_t i = 0; i < times.size(); ++i) {
    Options o = options;
    o.seed = options.seed + i;
    out.push_back(simulate(device_at(device, times[i]), o));
  }
  return out;
}

Vec3 mean_offset(const SessionDevice& device, double day, double temperature_c) {
  const double dt = temperature_c - device.reference_c;
  Vec3 b = device.base.offset;
  for (int k = 0; k < 3; ++k) {
    b[k] += device.thermal_linear[k] * dt + device.thermal_quadratic[k] * dt * dt +
            device.creep_per_day[k] * day + (day >= device.step_day ? device.step[k] : 0.0);
  }
  return b;
}

std::vector<SessionTruth> session_truths(const SessionDevice& device,
                                         std::span<const Session> sessions, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> scatter(0.0, 1.0);
  std::vector<SessionTruth> out;
  out.reserve(sessions.size());
  for (const Session& s : sessions) {
    SessionTruth t;
    t.day = s.day;
    t.temperature_c = s.temperature_c;
    t.mean_offset = mean_offset(device, s.day, s.temperature_c);
    t.offset = t.mean_offset;
    for (int k = 0; k < 3; ++k) t.offset[k] += device.session_scatter * scatter(rng);
    out.push_back(t);
  }
  return out;
}

std::vector<SessionRecording> simulate_calibration_sessions(const SessionDevice& device,
                                                            const Options& options,
                                                            std::span<const Session> sessions) {
  const std::vector<SessionTruth> truths = session_truths(device, sessions, options.seed);
  std::vector<SessionRecording> out;
  out.reserve(truths.size());
  for (std::size_t i = 0; i < truths.size(); ++i) {
    Device d = device.base;
    d.offset = truths[i].offset;
    Options o = options;
    o.seed = options.seed + 1 + i;
    out.push_back({truths[i], simulate(d, o)});
  }
  return out;
}

}  // namespace magcal::sim
