// magcal/drift.hpp — has this device's calibration moved? Drift, repeatability and staleness.
//
// Eigen-free, HTTP-free, JSON-free: plain std:: types, so api/, cli/ and server/ translation units
// (which include httplib.h) may include it. The JSON rendering of a DriftReport lives in api/.
//
// How the verdict is reached
// --------------------------
// Input: a device's accepted calibrations over a window, oldest first, each reduced to a
// DriftPoint (offset b, major radii r, field strength F, rmse, temperature, and the fit's own
// 1σ / covariance of b and r).
//
// 1. Repeatability (the reference study's statistic). Across the n calibrations of the window,
//    for each origin axis and each major radius Y:  RMSE(Y) = sqrt( Σ (Yᵢ − Ȳ)² / n ).
//    Also for F. This is the spread a user actually sees when calibrating the same sensor again;
//    compare it with the fit's predicted 1σ (offset_std) to judge whether the uncertainty model
//    is honest. Needs n ≥ 2 (with one calibration there is no spread to speak of).
//
// 2. Change of the newest calibration against the previous one ("latest change") and against the
//    oldest in the window ("baseline change" — a slow creep that is small per step but large in
//    total only shows there). For the offset delta d = b_new − b_old:
//        D² = dᵀ (Σ_new + Σ_old + s²·I)⁻¹ d
//    the squared Mahalanobis distance. If both calibrations measure the same true offset and their
//    errors are Gaussian with the stated covariances, D² follows a χ² distribution with 3 degrees
//    of freedom. s is a floor (kOffsetStdFloorFraction × F): it keeps the matrix positive definite
//    when a covariance is missing, zero or singular, and it encodes that offset changes far below
//    what matters for heading are never "drift", however tiny the fits' statistical 1σ.
//    The radii are judged the same way with a diagonal covariance (per-radius 1σ, same floor),
//    again ≈ χ²₃ under the no-change hypothesis.
//
// 3. Verdict, from the larger of the offset and radii D² over both comparisons:
//        D² < kDriftingChi2 (95 % χ²₃ quantile 7.815)          → stable
//        D² < kRecalibrateChi2 (99.9 % χ²₃ quantile 16.266)    → drifting  (watch it)
//        otherwise                                             → recalibrate
//    A stale calibration (below) is also `recalibrate`: it should be redone whatever its drift.
//    Fewer than one point: `recalibrate` ("no calibration"). One point: `stable` unless stale.
//
// 4. Staleness. The newest calibration is stale when it is older than max_age_s (age measured at
//    now_us), or when a client reports a temperature more than max_temperature_delta_c away from
//    the one the calibration was made at (hard-iron offsets of MEMS magnetometers move with
//    temperature). Each flag comes with a reason; an unknown calibration temperature is noted,
//    not flagged.
//
// Contract of analyse_drift():
//   takes   calibrations oldest first (the caller filters to accepted ones and to the window) and
//           options (thresholds default to the named constants below);
//   returns a DriftReport; never throws for any input (non-finite numbers in a point are treated
//           as "unknown" covariance and produce a finite report or a reasoned verdict);
//   fails   never — an empty span gives verdict recalibrate with reason "no calibration".
#pragma once

#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "magcal/fit.hpp"

namespace magcal {

// 95 % quantile of χ² with 3 degrees of freedom: below it the offset change is what two fits of
// the same, unchanged sensor produce 19 times in 20.
inline constexpr double kDriftingChi2 = 7.815;
// 99.9 % quantile of χ²₃: a change this large happens by chance once in 1,000 comparisons of an
// unchanged sensor, so treat it as real and recalibrate.
inline constexpr double kRecalibrateChi2 = 16.266;
// Floor of the per-axis 1σ of each offset / radius, as a fraction of F. 0.1 % of F is 0.05 µT at
// 50 µT; an offset error of that size tilts a heading by ≈ 0.06°, far below what motion capture
// can notice. With two calibrations the floor alone gives σ√2 per axis, so a pure-floor change
// reaches kRecalibrateChi2 at ≈ 0.57 % of F (≈ 0.3° of heading).
inline constexpr double kOffsetStdFloorFraction = 1e-3;
// Absolute floor when F is unknown (zero / non-finite): keeps the matrix invertible.
inline constexpr double kAbsoluteStdFloor = 1e-9;
// Default temperature mismatch that makes a calibration stale. Hard-iron offsets of MEMS
// magnetometers (AK8963/AK09916, LIS3MDL class) move by roughly 0.01–0.1 µT/°C; 10 °C is where
// that reaches the size of a typical fit's 1σ and exceeds the floor above.
inline constexpr double kDefaultMaxTemperatureDeltaC = 10.0;

// One accepted calibration as the drift analysis sees it.
struct DriftPoint {
  int64_t time_us = 0;           // recorded_at, µs since epoch (UTC)
  int64_t batch_id = 0;          // for the caller's bookkeeping; not used in the math
  Unit unit = Unit::microtesla;  // for the human reasons only
  Vec3 offset{};
  Vec3 radii{};  // major radii, descending
  double field_strength = 0.0;
  double rmse = 0.0;
  std::optional<double> temperature_c;
  Vec3 offset_std{};
  Vec3 radii_std{};
  Mat3 offset_cov{};  // all zero = unknown: diag(offset_std²) is used
};

// Builds a DriftPoint from a fitted Calibration (offset, radii, F, rmse and its uncertainty).
DriftPoint drift_point(const Calibration& calibration, int64_t time_us,
                       std::optional<double> temperature_c = std::nullopt, int64_t batch_id = 0);

enum class DriftVerdict { stable, drifting, recalibrate };
// Wire names: "stable", "drifting", "recalibrate".
std::string_view to_string(DriftVerdict verdict);
std::optional<DriftVerdict> parse_drift_verdict(std::string_view text);

enum class StaleReason { age, temperature };
// Wire names: "age", "temperature".
std::string_view to_string(StaleReason reason);

struct DriftOptions {
  std::optional<int64_t> now_us;               // needed for the age check (and age_s)
  std::optional<double> max_age_s;             // unset: no age check
  std::optional<double> client_temperature_c;  // unset: no temperature check
  double max_temperature_delta_c = kDefaultMaxTemperatureDeltaC;
  double drifting_chi2 = kDriftingChi2;
  double recalibrate_chi2 = kRecalibrateChi2;
  double std_floor_fraction = kOffsetStdFloorFraction;
};

// Spread across the window's calibrations: sqrt(Σ(Yᵢ − Ȳ)²/n) (population form, as the study).
struct Repeatability {
  std::size_t count = 0;
  Vec3 offset_rmse{};
  Vec3 radii_rmse{};
  double field_rmse = 0.0;
  Vec3 offset_mean{};
  Vec3 radii_mean{};
  double field_mean = 0.0;
};

// One calibration against an earlier one.
struct DriftChange {
  int64_t from_batch_id = 0;
  int64_t to_batch_id = 0;
  double elapsed_s = 0.0;  // to.time − from.time
  Vec3 offset_delta{};     // to − from
  double offset_delta_norm = 0.0;
  Vec3 radii_delta{};
  double field_delta = 0.0;
  double mahalanobis = 0.0;                // √D² of the offset delta
  double mahalanobis_squared = 0.0;        // D², ≈ χ²₃ when nothing changed
  double radii_mahalanobis_squared = 0.0;  // same for the radii (diagonal covariance)
  bool covariance_floored = false;         // the floor s dominated (σ_fit < s on some axis)
  DriftVerdict verdict = DriftVerdict::stable;
};

struct DriftReport {
  std::size_t count = 0;
  std::optional<Repeatability> repeatability;  // count ≥ 2
  std::optional<DriftChange> latest_change;    // newest vs previous, count ≥ 2
  std::optional<DriftChange> baseline_change;  // newest vs oldest, count ≥ 3
  DriftVerdict verdict = DriftVerdict::recalibrate;
  std::string reason;  // one human sentence (or a few joined by "; ")
  bool stale = false;
  std::vector<StaleReason> stale_reasons;
  std::vector<std::string> stale_notes;       // human, one per entry of stale_reasons
  std::optional<double> age_s;                // of the newest, when now_us given
  std::optional<double> temperature_delta_c;  // client − calibration, when both known
};

// Compares `to` against `from` (see 2. and 3. above). Never throws.
DriftChange compare_calibrations(const DriftPoint& from, const DriftPoint& to,
                                 const DriftOptions& options = {});

// Sample spread across the points (see 1.). Zero spread for fewer than two points.
Repeatability repeatability(std::span<const DriftPoint> points);

// The whole analysis (see the header comment). Points oldest first.
DriftReport analyse_drift(std::span<const DriftPoint> oldest_first,
                          const DriftOptions& options = {});

}  // namespace magcal
