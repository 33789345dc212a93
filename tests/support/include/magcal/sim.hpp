// magcal/sim.hpp — a seeded magnetometer simulator with known ground truth, for tests and benches.
//
// What it models. A body (the sensor) with orientation R (body → world, world = NED: x north,
// y east, z down) sits in a uniform field h_world of strength |h| and inclination I (h_world =
// |h|·(cos I, 0, sin I)). The sensor reads
//
//     raw = S·(Rᵀ h_world) + b + n,          n ~ N(0, σ² I)
//
// with symmetric soft-iron S and hard-iron offset b, all in µT. The result is then converted to the
// requested unit (µT, nT, mG, G, or counts: `counts_per_microtesla` plus a large constant
// `counts_offset`, as raw ADC readings have) and optionally quantised to a step.
//
// Ground truth in the data's unit. With the engine's convention (det A = 1, calibrated =
// A·(raw − b), |calibrated| = F) the true solution is A = det(S)^{1/3}·S⁻¹, F = det(S)^{1/3}·|h|,
// and the true ellipsoid radii are |h|·eig(S). SimData carries all of these, so a test never has to
// trust the engine to know the answer.
//
// Trajectories (how a human/robot moves the sensor):
//   random_orientations  uniform random rotations (ideal coverage)
//   axis_rotations       one full 360° turn about body x, then y, then z, from a fixed home pose,
//                        with a small hand wobble (the "three rotations" procedure)
//   figure_eight         waving a figure-8: yaw ±amplitude, pitch ±amplitude/2 at twice the rate
//                        about a random base pose; `figure_eight_loops` loops (1 = "a single short
//                        one")
//   level_only           yaw anywhere, tilt (roll/pitch) ≤ `max_tilt_deg` (device kept level)
//   planar               rotation about one body axis only (`planar_axis`), e.g. yaw on a table
//
// Disturbances: a fraction of samples (in bursts of `outlier_burst` consecutive samples, as a
// passing steel object would cause) gets an extra field of magnitude uniform in
// [outlier_min, outlier_max] µT in a random direction (constant within a burst).
//
// Everything is deterministic for a given seed (std::mt19937_64). No Eigen in this header.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "magcal/fit.hpp"  // Vec3, Mat3, Unit

namespace magcal::sim {

enum class Trajectory { random_orientations, axis_rotations, figure_eight, level_only, planar };

// The sensor, in µT.
struct Device {
  Vec3 offset{12.0, -25.0, 8.0};        // hard iron b
  Mat3 soft_iron{{{1.06, 0.03, -0.02},  // symmetric S: raw = S·h_body + b
                  {0.03, 0.94, 0.04},
                  {-0.02, 0.04, 1.01}}};
  double field = 50.0;            // |h|, µT
  double inclination_deg = 60.0;  // dip angle of the field below the horizon
};

// A plausible random MEMS device: |b| up to ~60 µT, axis gains 0.85–1.15, small cross-coupling.
Device random_device(std::uint64_t seed);

struct Options {
  Trajectory trajectory = Trajectory::random_orientations;
  std::size_t samples = 300;
  std::uint64_t seed = 1;
  double noise = 0.4;             // σ of the white noise per axis, µT
  double outlier_fraction = 0.0;  // share of disturbed samples (0..1)
  double outlier_min = 30.0;      // disturbance magnitude range, µT
  double outlier_max = 90.0;
  std::size_t outlier_burst = 1;                // consecutive samples per disturbance
  Unit unit = Unit::microtesla;                 // unit of the output samples
  double counts_per_microtesla = 6.67;          // for Unit::counts (≈0.15 µT/LSB, AK8963-like)
  Vec3 counts_offset{3000.0, -2000.0, 4500.0};  // extra constant ADC offset, counts
  double quantum = 0.0;                         // quantisation step in the output unit (0 = none)
  double max_tilt_deg = 40.0;                   // level_only: largest tilt
  int planar_axis = 2;                          // planar: the body axis rotated about (0=x,1=y,2=z)
  double figure_eight_amplitude_deg = 60.0;
  int figure_eight_loops = 1;
  double wobble_deg = 3.0;   // axis_rotations / planar: hand wobble (1σ, degrees)
  bool record_truth = true;  // keep per-sample orientations/body fields (memory: 120 B/sample)
  // AR(1) coefficient φ of the noise from one sample to the next: nᵢ = φ·nᵢ₋₁ + √(1 − φ²)·εᵢ, so
  // each sample's σ stays `noise` while consecutive samples correlate (slow board currents,
  // filtering, a sensor that settles). 0 = white noise (the same random stream as before).
  double noise_correlation = 0.0;
};

struct SimData {
  std::vector<Vec3> raw;  // samples in `unit`
  // Per sample (when record_truth): body → world rotation and the true body-frame field
  // direction (unit vector of Rᵀ h_world) — for heading/direction errors.
  std::vector<Mat3> orientation;
  std::vector<Vec3> body_direction;
  // Per sample (when record_truth): the noise-free, disturbance-free, unquantised reading in
  // `unit`. Applying a calibration to these isolates the calibration's own error from the noise.
  std::vector<Vec3> clean_raw;
  std::vector<std::size_t> outliers;  // indices of disturbed samples, ascending
  Unit unit = Unit::microtesla;
  double unit_per_microtesla = 1.0;  // scale of the output unit (counts: counts_per_microtesla)
  // Ground truth in the output unit, engine convention (det A = 1):
  Vec3 true_offset{};       // b (counts: including counts_offset)
  Mat3 true_soft_iron{};    // A = det(S)^{1/3} S⁻¹
  double true_field = 0.0;  // F = det(S)^{1/3} |h|
  Vec3 true_radii{};        // |h|·eig(S), descending
  double noise = 0.0;       // σ in the output unit
};

// Takes a device and options; returns the simulated recording. Never fails (options are clamped:
// fractions to [0,1], samples ≥ 1).
SimData simulate(const Device& device, const Options& options);

// Heading error in degrees (signed, wrapped to (−180, 180]) of a calibrated body-frame reading
// taken at `body_to_world`: the true field has heading 0 (north).
double heading_error_deg(const Mat3& body_to_world, const Vec3& calibrated);

// RMS heading error of a calibration over all samples of `data`, applied to the noise-free
// readings (clean_raw): calibrated = A·(clean − b). This is the calibration's heading error, not
// the sensor noise. Requires record_truth.
double rms_heading_error_deg(const SimData& data, const Mat3& soft_iron, const Vec3& offset);
// RMS angle (degrees) between calibrated clean readings and the true body directions (no tilt).
double rms_direction_error_deg(const SimData& data, const Mat3& soft_iron, const Vec3& offset);

// A device whose hard iron moves linearly in time: b(t) = b0 + t·velocity (µT per time unit).
struct DriftingDevice {
  Device start;
  Vec3 velocity{};
};
Device device_at(const DriftingDevice& device, double t);
// One recording per time point, seeds options.seed + i.
std::vector<SimData> simulate_sessions(const DriftingDevice& device, const Options& options,
                                       std::span<const double> times);

// ------------------------------------------------------------------ calibration sessions -----
// A device calibrated again and again: its hard iron depends on temperature, scatters from
// session to session, may creep and may step. In µT, at the device's reference temperature:
//
//     b(session) = base.offset + linear·(T − T₀) + quadratic·(T − T₀)² + creep·day
//                  + (day ≥ step_day ? step : 0) + u,      u ~ N(0, session_scatter² I)
//
// `mean_offset` is b without u (what a model of the sensor should recover); `offset` includes u
// (what that session's sensor really had).
struct SessionDevice {
  Device base;
  double reference_c = 25.0;     // T₀
  Vec3 thermal_linear{};         // µT/°C
  Vec3 thermal_quadratic{};      // µT/°C²
  double session_scatter = 0.0;  // σ per axis of u, µT
  Vec3 creep_per_day{};          // µT/day
  double step_day = 1e300;       // sessions on or after this day carry `step`
  Vec3 step{};                   // µT
};

struct Session {
  double day = 0.0;
  double temperature_c = 25.0;
};

struct SessionTruth {
  double day = 0.0;
  double temperature_c = 0.0;
  Vec3 mean_offset{};  // µT, without the session scatter
  Vec3 offset{};       // µT, with it
};

// The mean offset (no scatter) of a device at a day and temperature, µT.
Vec3 mean_offset(const SessionDevice& device, double day, double temperature_c);

// The true offsets of a sequence of sessions; the scatter is drawn from `seed` (deterministic).
std::vector<SessionTruth> session_truths(const SessionDevice& device,
                                         std::span<const Session> sessions, std::uint64_t seed);

struct SessionRecording {
  SessionTruth truth;
  SimData data;  // data.true_offset is truth.offset in the output unit
};

// One recording per session: session_truths(device, sessions, options.seed), then simulate()
// with the device's offset set to each session's, seeds options.seed + 1 + i.
std::vector<SessionRecording> simulate_calibration_sessions(const SessionDevice& device,
                                                            const Options& options,
                                                            std::span<const Session> sessions);

}  // namespace magcal::sim
