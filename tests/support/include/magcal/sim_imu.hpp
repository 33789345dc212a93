// magcal/sim_imu.hpp — the simulator's accelerometer: magnetometer + accelerometer recordings with
// a known mag→accel rotation, for the alignment tests and benches (adds to magcal/sim.hpp).
//
// Frames. simulate() (sim.hpp) moves the magnetometer's body: orientation Rᵢ (magnetometer frame
// → world, NED), field h_mag = Rᵢᵀ h_world. The accelerometer's axes are v_accel = Q·v_mag with Q
// orthogonal, det ±1 (`mag_to_accel`: an axis map such as the MPU-9250's "+y,+x,−z" times a
// mounting error of a few degrees; a reflection when the chips' axes have opposite handedness).
// Because the simulated soft iron S is symmetric, the engine's calibrated frame A·(raw − b) is the
// magnetometer's own frame, so Q is exactly the `matrix` the alignment should find.
//
// Accelerometer reading (in g, then × unit_per_g): specific force f = a_dyn − g_vec, i.e. +1 g
// up at rest (f_accel = −Q Rᵢᵀ (0,0,1) + Q Rᵢᵀ a_dyn,world), then the sensor's own errors
//     reading = gain ⊙ f + offset + n,   n ~ N(0, σ_a² I)
// and negated for the `gravity` convention (drivers that report −1 g up).
//
// Moving samples: a share of samples (bursts) taken while the body accelerates: a_dyn of
// magnitude uniform in [moving_min_g, moving_max_g] in a random world direction (constant within a
// burst). The magnetometer is unaffected.
// Disturbed samples: a share of samples (bursts) where the field itself is perturbed in the world
// frame by Δ of magnitude uniform in [disturbance_min, disturbance_max] µT, random direction
// (a steel object near the sensor): raw gets S·Rᵢᵀ·Δ added, which changes both |h| and the dip.
// Set Options::outlier_fraction to 0 to have only these (sim.hpp's own outliers are in the
// sensor frame).
// Turned samples: a share of samples (bursts) whose whole accelerometer reading is rotated by an
// angle uniform in [turn_min_deg, turn_max_deg] about a random axis (constant within a burst) —
// a body swinging through the sample, or an accelerometer not sampled with the magnetometer. |a|
// is unchanged, so the quasi-static gate cannot see them; only their dip disagrees. Drawn from a
// stream of their own: a recording without them is the same as before they existed.
//
// Deterministic for a given Options::seed. No Eigen in this header.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "magcal/alignment.hpp"
#include "magcal/sim.hpp"

namespace magcal::sim {

// Accelerometer axis j = sign · magnetometer axis, row by row: "+y,+x,-z".
Mat3 mpu9250_axis_map();
// All 48 signed permutation matrices (24 proper, 24 with a reflection).
std::vector<Mat3> signed_axis_maps();
// `map` followed by a proper rotation of angle uniform in [min_deg, max_deg] about a random axis
// (accelerometer frame): Q = R_error · map.
Mat3 mounted(const Mat3& map, std::uint64_t seed, double min_deg = 1.0, double max_deg = 3.0);
// Angle in degrees of the rotation a·bᵀ (a, b orthogonal with the same determinant).
double rotation_angle_deg(const Mat3& a, const Mat3& b);

struct Accelerometer {
  Mat3 mag_to_accel = mpu9250_axis_map();  // Q, true
  // σ per axis, g. MPU-9250 class: 300 µg/√Hz over a ≈ 40–100 Hz bandwidth gives 2–3 mg.
  double noise = 0.003;
  Vec3 offset{};                // zero-g offset, g
  Vec3 gain{1.0, 1.0, 1.0};     // per-axis sensitivity
  double unit_per_g = 9.80665;  // output unit: m/s²
  AccelConvention convention = AccelConvention::specific_force;
};

struct ImuOptions {
  Options mag;  // trajectory, samples, seed, magnetometer noise and unit (see sim.hpp)
  Accelerometer accel;
  double moving_fraction = 0.0;
  double moving_min_g = 0.1;
  double moving_max_g = 0.5;
  std::size_t moving_burst = 5;
  double disturbed_fraction = 0.0;
  double disturbance_min = 8.0;  // µT
  double disturbance_max = 15.0;
  std::size_t disturbed_burst = 5;
  double turned_fraction = 0.0;
  double turn_min_deg = 45.0;
  double turn_max_deg = 90.0;
  std::size_t turned_burst = 5;
};

struct ImuData {
  SimData mag;                         // magnetometer recording (raw includes the disturbances)
  std::vector<Vec3> accel;             // accelerometer samples, parallel to mag.raw
  std::vector<std::size_t> moving;     // ascending
  std::vector<std::size_t> disturbed;  // ascending
  std::vector<std::size_t> turned;     // ascending
  // Per disturbed sample (parallel to `disturbed`): the dip of the disturbed field minus the true
  // dip, degrees.
  std::vector<double> disturbed_dip_change_deg;
  // Per turned sample (parallel to `turned`): the dip seen between the turned reading's down and
  // the true field minus the true dip, degrees.
  std::vector<double> turned_dip_change_deg;
  Accelerometer accelerometer;  // the truth used
  double true_dip_deg = 0.0;
};

// Takes a device and options; returns the recording. Never fails (fractions clamped to [0, 1]).
ImuData simulate_imu(const Device& device, const ImuOptions& options);

// Parameters a tilt-compensated compass uses: field_imu = mag_to_accel · soft_iron · (raw −
// offset), down from accel_scale ⊙ (accel − accel_offset) and the convention.
struct CompassParameters {
  Mat3 soft_iron{};
  Vec3 offset{};
  Mat3 mag_to_accel{};
  Vec3 accel_offset{};
  Vec3 accel_scale{1.0, 1.0, 1.0};
  AccelConvention convention = AccelConvention::specific_force;
};

// RMS heading error (degrees) of a tilt-compensated compass using `parameters`, over `attitudes`
// uniformly random attitudes (seeded), from the noise-free readings the device and `data`'s
// accelerometer would give there: the error the parameters leave, not the sensor noise. The
// heading error is the angle about the estimated vertical between the estimated and the true
// north.
double rms_compass_heading_error_deg(const Device& device, const ImuData& data,
                                     const CompassParameters& parameters, std::size_t attitudes,
                                     std::uint64_t seed);

}  // namespace magcal::sim
