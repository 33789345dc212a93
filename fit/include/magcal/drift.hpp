// magcal/drift.hpp — has this device's calibration moved? Drift, repeatability and staleness.
//
// Eigen-free, HTTP-free, JSON-free: plain std:: types, so api/, cli/ and server/ translation units
// (which include httplib.h) may include it. The JSON rendering of a DriftReport lives in api/.
//
// What the verdicts mean
// ----------------------
//   stable       The newest calibration agrees with the device's earlier ones within the
//                device's repeatability, and they show no trend beyond it. Takes already
//                recorded are consistent with whichever of these calibrations they used; keep
//                using the newest.
//   drifting     The offset (or the radii) moves steadily from session to session, beyond what
//                the repeatability explains. Each calibration was right when it was made, but a
//                take recorded long after one carries an error that grows with the time since it
//                (the trend's rate per day says how fast): calibrate closer to each take and look
//                for the cause (a part becoming magnetised, ageing, a cause correlated with time).
//   recalibrate  The newest calibration differs from the ones before it by a step beyond the
//                repeatability: the sensor changed — a magnet, a re-mount, a battery swap —
//                somewhere between the previous calibration and this one. Takes recorded before
//                the previous calibration are fine with the old calibrations; takes recorded
//                since then may already have the changed sensor and should be re-applied with the
//                newest calibration (or checked). Calibrate once more to confirm the newest is no
//                bad session; from the newest on, only calibrations after the change describe
//                the sensor. A stale calibration (below) is `recalibrate` too: redo it.
//
// How the verdict is reached
// --------------------------
// Input: a device's accepted calibrations over a window, oldest first (DriftPoints,
// magcal/series.hpp, which also states the model Y = truth + u + e and the prior of τ).
//
// 0. One unit: the series is put in the newest calibration's unit (series.hpp's unit rule); the
//    others are left out and counted in the report.
// 1. Temperature: unless disabled, a thermal model of the offset (magcal/thermal.hpp) is fitted
//    from the calibrations before the newest (so a step in the newest cannot bend the model
//    towards itself; from all of them when the newest's temperature lies beyond the history's
//    range and margin). When it is identified with order ≥ 1 and the newest calibration has a
//    temperature, every offset is compensated to the model's reference temperature before
//    anything is compared: a change that temperature explains is not drift. Calibrations without
//    a temperature cannot be compensated and are then left out (counted). The newest's
//    covariance grows by the model's uncertainty at its temperature; the history's compensation
//    costs 3 degrees of freedom of τ per thermal coefficient (rule 2c).
// 2. Repeatability τ (offset axes, radii, F: one τ each), from the calibrations *before* the
//    newest, so that a step in the newest cannot inflate τ and hide itself:
//    a. a robust first estimate from successive differences: for consecutive history points the
//       squared offset difference Dₖ = |Δb|² has Dₖ/(2τ² + sₖ) ≈ χ²₃ (sₖ the two points' mean
//       formal variance per axis); τ² solves median(Dₖ/(2τ² + sₖ)) = median(χ²₃) = 2.366. One
//       step spoils one difference, and the median ignores it; a slow trend adds little to a
//       difference. It is worth 1.58 degrees of freedom per difference (the median's asymptotic
//       efficiency for χ²₃ scale, 0.53, times 3); blended with the prior (series.hpp).
//    b. segmentation: a history calibration whose difference from the one before is a step
//       under 2a's τ — at the strict false-alarm rate kSegmentFalseAlarm (drift.cpp), so that
//       long histories are not cut by chance — starts a new segment. A sensor re-mounted and
//       recalibrated five sessions ago is then compared with its calibrations since.
//    c. the final estimate pools the within-segment scatter about each segment's least-squares
//       line in time (about its mean when the segment has no time spread): per component
//       τ̂² = Σ (RSS − Σ v·(1 − h)) / Σ (m − 2) over segments of m ≥ 3 points, h the leverages
//       (a method-of-moments, DerSimonian–Laird-type estimator). Residuals about a line keep a
//       slow creep out of τ, where it would blunt the trend test. Blended with the prior; this is
//       the τ every test and the repeatability shown use.
// 3. Step test (`recalibrate`): the newest against its segment's earlier calibrations — their
//    weighted mean (weights 1/(τ² + v)), or, when they already trend as clearly as a step would
//    have to stand out, their trend line at the newest's time (a creep is the trend test's to
//    judge, not a step): d = b_new − b̂,
//        D² = dᵀ (Σ_new + τ²·I + Var(b̂))⁻¹ d,
//    and the same for the radii (diagonal). D²/3 follows F(3, ν) when nothing changed (ν the
//    scatter's degrees of freedom), so the bound is 3·F⁻¹(1 − kRecalibrateFalseAlarm; 3, ν).
// 4. Trend test (`drifting`): over the newest's segment (≥ kMinTrendPoints calibrations spread in
//    time; without the newest when it is a step), per axis the weighted least-squares slope of
//    offset against time, weights 1/(τ² + v); D² = Σₐ slopeₐ² / Var(slopeₐ) against
//    3·F⁻¹(1 − kDriftingFalseAlarm; 3, ν). Radii alike.
// 5. The comparisons newest-vs-previous (`latest_change`) and newest-vs-oldest
//    (`baseline_change`) are reported with the same total variance and the step bound; they
//    explain, the verdict comes from 3 and 4.
// 6. Staleness. The newest calibration is stale when it is older than max_age_s (age at now_us),
//    or when a client reports a temperature more than max_temperature_delta_c away from the
//    calibration's — unless an identified thermal model covers the client's temperature (within
//    range_c plus its margin): then the offset can be compensated instead (noted). An unknown
//    calibration temperature is noted, not flagged.
//
// 7. Alignment (calibrations that carry an identified accelerometer alignment; the others do not
//    contribute to these series). Judged only when the newest calibration has one:
//    a. axis map: when the newest's axis map differs from that of the aligned calibration before
//       it, the magnetometer sits differently on the board — `recalibrate`, "remounted". The
//       series below is the newest's run of calibrations with the same axis map.
//    b. the misalignment rotation vector (3 angles, the fine rotation beyond the axis map) and
//       the dip (1 angle) are each a series of the model Y = truth + u + e (series.hpp), with
//       their formal 1σ as v and their own between-session scatter τ, prior
//       kPriorMisalignmentScatterDeg / kPriorDipScatterDeg worth kPriorScatterDof. τ, the
//       segments, the step and the trend follow rules 2–4 per quantity (k = 3 or 1
//       components): the newest against the weighted mean of its segment,
//       D² = Σ d²/(v_new + τ² + Var(ŷ)) against k·F⁻¹(1 − kAlignmentStepFalseAlarm; k, ν); the
//       segment's slope against k·F⁻¹(1 − kAlignmentTrendFalseAlarm; k, ν).
//    c. a misalignment step is a re-mount (`recalibrate`, "remounted"); a dip step is a change
//       of magnetic environment — another room, steel nearby (`recalibrate`, "magnetic
//       environment changed": the calibration's dip no longer describes where the sensor is; a
//       hard-iron field of the new place may follow); a trend of either is `drifting` (a mount
//       creeping, a field changing over time).
//
// False-alarm budget on a stable sensor: two step tests (offset, radii) at 0.25 % each keep
// `recalibrate` below 1 %; two trend tests at 1 % each keep `drifting` below 5 % (measured in
// tests/drift with the simulator). An aligned sensor adds two step tests at 0.1 % and two trend
// tests at 0.5 %: below 1.2 % and 3 % (measured in tests/drift/alignment_drift_test.cpp).
//
// Contract of analyse_drift():
//   takes   calibrations oldest first (the caller filters to accepted ones and to the window) and
//           options (defaults: the named constants);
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
#include "magcal/series.hpp"
#include "magcal/thermal.hpp"

namespace magcal {

// Probability that one step test (offset or radii) says `recalibrate` for an unchanged sensor.
// Two tests share the 1 % a stable sensor may see; half of it is left for the approximations
// (τ estimated, prior scale off by up to its 90 % interval). A step of 4× the repeatability on
// every axis is then found 99.0 % of the time after 10 earlier calibrations and 99.6 % after
// 15–20 (tests/drift; a known τ would give 99.3 % after 10).
inline constexpr double kRecalibrateFalseAlarm = 0.0025;
// Probability that one trend test (offset or radii) says `drifting` for an unchanged sensor: two
// tests at 1 % stay well inside the 5 % a stable sensor may see.
inline constexpr double kDriftingFalseAlarm = 0.01;
// Fewest calibrations of one segment a trend is fitted through (a line through two points has no
// residual to judge it by).
inline constexpr std::size_t kMinTrendPoints = 3;
// Floor of the per-axis 1σ of each offset / radius, as a fraction of F: keeps the matrices
// positive definite when every variance is zero. 0.1 % of F (0.05 µT at 50 µT) tilts a heading by
// ≈ 0.06°, far below what motion capture can notice; the prior τ is five times larger.
inline constexpr double kOffsetStdFloorFraction = 1e-3;
// Absolute floor when F is unknown (zero / non-finite): keeps the matrix invertible.
inline constexpr double kAbsoluteStdFloor = 1e-9;
// Default temperature mismatch that makes a calibration stale without a thermal model. Hard-iron
// offsets of MEMS magnetometers (AK8963/AK09916, LIS3MDL class) move by roughly 0.01–0.2 µT/°C;
// 10 °C is where that reaches the size of the prior repeatability.
inline constexpr double kDefaultMaxTemperatureDeltaC = 10.0;

// Probability that one alignment step test (misalignment or dip) says `recalibrate` for an
// unchanged mounting and place. Stricter than the magnetometer's 0.25 %: the two extra tests
// then add 0.2 % to the 1 % a stable sensor may see (a re-mount moves the mounting by degrees,
// several times the combined 1σ, and is found regardless).
inline constexpr double kAlignmentStepFalseAlarm = 0.001;
// Probability that one alignment trend test says `drifting` for an unchanged sensor: two at
// 0.5 % add 1 % to the magnetometer's 2 %, inside the 5 % budget.
inline constexpr double kAlignmentTrendFalseAlarm = 0.005;
// Prior 1σ of the between-session scatter of one misalignment angle (degrees): the between-
// session scatter of the magnetometer calibration itself (kPriorScatterFraction, 0.5 % of F per
// offset axis and radius) tilts calibrated directions by up to asin(0.005) = 0.29°, which the
// fine rotation absorbs; rounded to 0.3°. Worth kPriorScatterDof like the other priors.
inline constexpr double kPriorMisalignmentScatterDeg = 0.3;
// Prior 1σ of the between-session scatter of the dip (degrees): the same 0.5 % of F of offset
// scatter turns the field direction by up to 0.29° (0.3°); moving a few metres within one room
// changes the local dip by a similar amount indoors. A suit worn in another building changes it
// by degrees.
inline constexpr double kPriorDipScatterDeg = 0.3;
// Floor of the total 1σ of one alignment angle (degrees): keeps the tests finite when every
// variance is zero; far below the 0.1–0.3° of formal 1σ a real alignment has.
inline constexpr double kAlignmentStdFloorDeg = 0.01;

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
  double recalibrate_false_alarm = kRecalibrateFalseAlarm;
  double drifting_false_alarm = kDriftingFalseAlarm;
  double std_floor_fraction = kOffsetStdFloorFraction;
  double prior_scatter_fraction = kPriorScatterFraction;
  double prior_scatter_dof = kPriorScatterDof;
  double alignment_step_false_alarm = kAlignmentStepFalseAlarm;
  double alignment_trend_false_alarm = kAlignmentTrendFalseAlarm;
  double prior_misalignment_scatter_deg = kPriorMisalignmentScatterDeg;
  double prior_dip_scatter_deg = kPriorDipScatterDeg;
  // Fit a thermal model from the points and compensate when it is identified (rule 1).
  bool thermal = true;
  // Use this model instead of fitting one (ignored unless its unit is comparable with the
  // newest calibration's).
  std::optional<ThermalModel> thermal_model;
};

// Spread across the analysed calibrations (after unit conversion and thermal compensation).
struct Repeatability {
  std::size_t count = 0;
  // Observed: sqrt(Σ(Yᵢ − Ȳ)²/n), the reference study's statistic (population form).
  Vec3 offset_rmse{};
  Vec3 radii_rmse{};
  double field_rmse = 0.0;
  Vec3 offset_mean{};
  Vec3 radii_mean{};
  double field_mean = 0.0;
  // Modelled: the 1σ a repeat calibration scatters by, √(τ² + mean formal variance) per component
  // — what the tests use and what the observed rmse should be near.
  Vec3 offset_total_std{};
  Vec3 radii_total_std{};
  double field_total_std = 0.0;
};

// One calibration (or the mean of a reference set) against another.
struct DriftChange {
  int64_t from_batch_id = 0;  // for a reference mean: its newest calibration
  int64_t to_batch_id = 0;
  double elapsed_s = 0.0;  // to.time − from.time
  Vec3 offset_delta{};     // to − from
  double offset_delta_norm = 0.0;
  Vec3 radii_delta{};
  double field_delta = 0.0;
  double mahalanobis = 0.0;                // √D² of the offset delta
  double mahalanobis_squared = 0.0;        // D² with the total variance
  double radii_mahalanobis_squared = 0.0;  // same for the radii (diagonal covariance)
  double bound = 0.0;                      // the step bound D² is compared with
  bool covariance_floored = false;         // the floor dominated (total σ < floor on some axis)
  DriftVerdict verdict = DriftVerdict::stable;  // of this comparison alone: stable or recalibrate
};

// The newest against the calibrations before it in its segment (rule 3).
struct DriftStep {
  std::size_t reference_count = 0;      // earlier calibrations averaged
  int64_t reference_from_batch_id = 0;  // oldest of them
  bool against_trend = false;           // the reference is their trend line at the newest's time
  DriftChange change;                   // from = the reference (from_batch_id: its newest)
};

// Slope of the newest's segment against time (rule 4).
struct DriftTrend {
  std::size_t count = 0;  // calibrations the line goes through
  double span_days = 0.0;
  Vec3 offset_slope_per_day{};
  Vec3 offset_slope_std{};
  double offset_chi2 = 0.0;  // Σ slope²/Var(slope)
  Vec3 radii_slope_per_day{};
  Vec3 radii_slope_std{};
  double radii_chi2 = 0.0;
  double bound = 0.0;  // 3·F⁻¹(1 − drifting_false_alarm; 3, ν)
  bool detected = false;
};

// Rule 7b for one quantity (misalignment: 3 angles; dip: 1), degrees.
struct AlignmentQuantityDrift {
  std::size_t count = 0;       // calibrations of the newest's segment, the newest included
  ScatterEstimate scatter;     // τ per angle
  double newest_deg = 0.0;     // misalignment angle |vector| or dip of the newest
  double reference_deg = 0.0;  // the same of the segment's weighted mean
  double change_deg = 0.0;     // |newest − reference| (rotation vectors: norm of the difference)
  double mahalanobis_squared = 0.0;
  double step_bound = 0.0;  // k·F⁻¹(1 − alignment_step_false_alarm; k, ν)
  bool step = false;
  std::optional<double> slope_deg_per_day;  // |slope vector|; unset without a line
  double trend_chi2 = 0.0;
  double trend_bound = 0.0;  // k·F⁻¹(1 − alignment_trend_false_alarm; k, ν)
  bool trend = false;
};

// Rule 7: present when the newest calibration has an identified alignment.
struct AlignmentDrift {
  std::size_t count = 0;  // calibrations with an identified alignment of the newest's axis map
  std::string axis_map;   // the newest's
  bool axis_map_changed = false;                 // rule 7a
  std::optional<std::string> previous_axis_map;  // of the aligned calibration before, if any
  AlignmentQuantityDrift misalignment;
  AlignmentQuantityDrift dip;
  bool remounted = false;                       // axis map changed or misalignment step
  bool environment_changed = false;             // dip step
  bool drifting = false;                        // a trend of either
  DriftVerdict verdict = DriftVerdict::stable;  // of the alignment alone
};

struct DriftReport {
  std::size_t count = 0;           // calibrations analysed (after the unit and temperature rules)
  Unit unit = Unit::microtesla;    // of every number in the report
  std::size_t left_out_units = 0;  // other unit family (series.hpp)
  std::size_t left_out_temperature = 0;        // no temperature while offsets were compensated
  std::optional<Repeatability> repeatability;  // count ≥ 2
  ScatterEstimate offset_scatter;              // τ per offset axis
  ScatterEstimate radii_scatter;               // τ per radius
  ScatterEstimate field_scatter;               // τ of F
  std::size_t segment_start = 0;    // index (into the analysed points) of the newest's segment
  std::optional<DriftStep> step;    // count ≥ 2
  std::optional<DriftTrend> trend;  // segment of ≥ kMinTrendPoints spread in time
  std::optional<DriftChange> latest_change;    // newest vs previous, count ≥ 2
  std::optional<DriftChange> baseline_change;  // newest vs oldest, count ≥ 3
  std::optional<ThermalModel> thermal;         // the model fitted or given (identified or not)
  bool thermally_compensated = false;          // offsets were compared at reference_c
  DriftVerdict verdict = DriftVerdict::recalibrate;
  std::string reason;  // verdict, its meaning for recorded takes, then the figures ("; " joined)
  bool stale = false;
  std::vector<StaleReason> stale_reasons;
  std::vector<std::string> stale_notes;       // human, one per entry of stale_reasons
  std::optional<double> age_s;                // of the newest, when now_us given
  std::optional<double> temperature_delta_c;  // client − calibration, when both known
  std::optional<AlignmentDrift> alignment;    // rule 7
};

// Compares `to` against `from` with the total variance: Σ_from + Σ_to + 2τ²·I (τ from `offset` /
// `radii` scatter; default none) and the step bound for `bound_dof` degrees of freedom (default:
// the χ²₃ limit). Never throws.
DriftChange compare_calibrations(const DriftPoint& from, const DriftPoint& to,
                                 const DriftOptions& options = {}, double offset_tau = 0.0,
                                 double radii_tau = 0.0, double bound_dof = 1e6);

// Observed spread across the points (Repeatability's observed fields; the modelled ones zero).
// Zero spread for fewer than two points.
Repeatability repeatability(std::span<const DriftPoint> points);

// 3·F⁻¹(1 − false_alarm; 3, dof): the bound on a D² of 3 degrees of freedom whose variance scale
// is estimated with `dof` degrees of freedom; tends to the χ²₃ quantile as dof grows. Takes
// false_alarm in (0, 1) and dof > 0; returns +∞ otherwise (without a scale nothing can be judged).
double drift_bound(double false_alarm, double dof);

// The whole analysis (see the header comment). Points oldest first.
DriftReport analyse_drift(std::span<const DriftPoint> oldest_first,
                          const DriftOptions& options = {});

}  // namespace magcal
