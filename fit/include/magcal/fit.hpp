// magcal/fit.hpp — the public face of the calibration engine.
//
// This header is deliberately free of Eigen (and of HTTP and SQLite): it is included by api/ and
// server/ translation units that also include httplib.h, whose resolv.h `_res` macro breaks Eigen.
// Everything here is plain std:: types.
//
// Model: a rotated magnetometer's raw readings lie on an ellipsoid, raw = S·h + b + noise.
// Calibration recovers the hard-iron offset b and a symmetric soft-iron matrix A such that
// calibrated = A·(raw − b) lies on a sphere of radius F (the field strength, in the data's unit).
//
// Contract of fit():
//   takes   a FitRequest (samples in any unit, a requested model, optional reference field);
//   returns a FitResult: either a Calibration (which may still be *refused*, accepted == false,
//           with machine-readable reasons) or a FitError when the input cannot be fitted at all
//           (non-finite values, fewer samples than the model has parameters, all samples
//           identical / collinear).
//   never   throws for bad input; allocation failure (std::bad_alloc) is the only exception.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

namespace magcal {

using Vec3 = std::array<double, 3>;
using Mat3 = std::array<Vec3, 3>;  // row-major: m[row][col]

// The unit of the samples. Only used for plausibility checks (Earth's field is 15–100 µT) and
// labelling; the fit itself is unit-agnostic (it centres and scales internally).
enum class Unit { microtesla, nanotesla, milligauss, gauss, counts };
// Wire names: "uT", "nT", "mG", "G", "counts".
std::string_view to_string(Unit unit);
std::optional<Unit> parse_unit(std::string_view text);
// Factor that converts one `unit` to µT; nullopt for counts (no physical scale known).
std::optional<double> microtesla_per_unit(Unit unit);

enum class Model {
  offset,    // hard iron + radius (4 parameters): A = I
  diagonal,  // axis-aligned ellipsoid (6 parameters): A diagonal
  full,      // symmetric soft iron (9 parameters)
  automatic  // choose the richest model the data identifies; wire name "auto"
};
std::string_view to_string(Model model);
std::optional<Model> parse_model(std::string_view text);

// Why a calibration was refused. Stable wire names (to_string) are part of the public contract.
enum class Reason {
  too_few_samples,        // fewer samples than acceptance needs (the fit itself may have run)
  insufficient_coverage,  // too few cells of the sphere of directions hold samples
  degenerate_geometry,    // samples (nearly) planar / on a patch: ellipsoid not identified
  residual_too_high,      // rms of |A(x−b)| − F too large relative to F
  implausible_field,      // F vs reference field, or outside 15–100 µT for physical units
  implausible_soft_iron,  // soft-iron matrix far from a plausible sensor (axis ratios, skew)
  uncertainty_too_high,   // predicted 1σ of offset or radii too large relative to F
  // Alignment with the accelerometer (magcal/alignment.hpp); only in Alignment::reasons, never in
  // a Calibration's: a magnetometer calibration is judged on its own.
  alignment_unobservable,  // attitudes do not determine the mag→accel rotation (e.g. turned only
                           // about the vertical), or two axis maps fit equally
  inconsistent_dip,        // too many quasi-static samples disagree on the dip (disturbance, or
                           // magnetometer and accelerometer not sampled together)
};
std::string_view to_string(Reason reason);
std::optional<Reason> parse_reason(std::string_view text);

struct FitOptions {
  // Robust fitting (IRLS with a Tukey/Huber loss): disturbed samples are down-weighted and, past
  // the rejection threshold, reported as outliers.
  bool robust = true;
  // Reference field strength in the samples' unit (e.g. from the World Magnetic Model for the
  // site). When set, the plausibility check compares F with it; the fit itself stays free.
  std::optional<double> reference_field;
};

struct FitRequest {
  std::span<const Vec3> samples;  // not copied; must outlive the call
  Unit unit = Unit::microtesla;
  Model model = Model::automatic;
  FitOptions options;
};

struct Coverage {
  double fraction = 0.0;         // share of the equal-area cells holding ≥ 1 sample
  int cell_count = 0;            // number of equal-area cells: kCoverageCellCount (100)
  std::vector<int> empty_cells;  // indices of the cells without samples
  std::vector<int> cell_counts;  // samples per cell, size cell_count
  // Eigenvalues (descending) of the scatter matrix of unit calibrated directions, (1/N)Σ u uᵀ.
  // Sum is 1; a full sphere gives ≈ 1/3 each; a planar rotation has the smallest ≈ 0.
  Vec3 direction_eigenvalues{};
};

struct Uncertainty {
  Vec3 offset_std{};       // 1σ of b, per axis, in the samples' unit
  Vec3 radii_std{};        // 1σ of the three major radii (same order as Calibration::radii)
  double field_std = 0.0;  // 1σ of F
  Mat3 offset_cov{};       // covariance of b (for drift tests: Mahalanobis distance)
};

// The figures of a calibration's accelerometer alignment (magcal/alignment.hpp) that the series
// analyses follow from session to session (history, drift): a copy of Alignment's fields of the
// same names. Degrees; every 1σ combines the alignment's own covariance with the magnetometer
// fit's.
struct AlignmentSummary {
  std::string axis_map;  // e.g. "+y,+x,-z"
  bool identified = false;
  double misalignment_deg = 0.0;
  double misalignment_std_deg = 0.0;
  Vec3 misalignment_angles_deg{};  // the fine rotation vector, accelerometer frame
  Vec3 misalignment_angles_std_deg{};
  double dip_deg = 0.0;
  double dip_std_deg = 0.0;
  double heading_std_deg = 0.0;
};

struct Calibration {
  Model model = Model::full;  // the model actually fitted
  Model requested_model = Model::automatic;
  std::string model_reason;  // why this model (human text; for auto, the evidence)
  Unit unit = Unit::microtesla;

  Vec3 offset{};                // hard iron b
  Mat3 soft_iron{};             // symmetric A: calibrated = A·(raw − b)
  double field_strength = 0.0;  // F, radius of the calibrated sphere

  // The fitted ellipsoid of raw readings: centre = offset, semi-axes `radii` (descending) along
  // the unit column vectors of `axes` (axes[row][k] is component `row` of axis k).
  Vec3 radii{};
  Mat3 axes{};

  double rmse = 0.0;      // rms of |A(x−b)| − F over the samples used
  double rmse_pct = 0.0;  // rmse as % of F
  Uncertainty uncertainty;
  Coverage coverage;

  std::size_t samples = 0;            // samples given
  std::size_t samples_used = 0;       // samples after outlier rejection
  std::vector<std::size_t> outliers;  // indices (into the input) of rejected samples
  int iterations = 0;                 // Levenberg–Marquardt iterations of the final fit
  bool converged = false;

  bool accepted = false;
  std::vector<Reason> reasons;     // empty iff accepted
  std::vector<std::string> notes;  // human explanations of each reason / fallback

  // Set by fit_aligned() (the alignment it was fitted with) and read back from a stored
  // document's `alignment` block; unset for a magnetometer-only calibration. Not a fit() output:
  // to_json(Calibration) does not write it (the alignment block does).
  std::optional<AlignmentSummary> alignment_summary;
};

enum class FitErrorCode {
  non_finite,          // a coordinate is NaN or ±Inf
  too_few_samples,     // fewer samples than the model has parameters (cannot fit at all)
  degenerate_samples,  // all samples identical, or collinear: no ellipsoid through them
  invalid_option,      // e.g. reference_field not finite and positive
};
std::string_view to_string(FitErrorCode code);

struct FitError {
  FitErrorCode code;
  std::string detail;                // human, e.g. "sample 17 has a non-finite y"
  std::optional<std::size_t> index;  // offending sample, when there is one
};

using FitResult = std::variant<Calibration, FitError>;

FitResult fit(const FitRequest& request);

// The coverage map: 100 equal-area cells of the unit sphere of calibrated body-frame directions.
// Layout (stable; the dashboard draws it): 9 rings of constant z, numbered from the +z pole down,
// holding 3, 9, 14, 16, 16, 16, 14, 9, 3 cells. Every cell has area 4π/100: ring boundaries sit
// at z = 1 − 2·C/100 where C is the number of cells above (z = 1, 0.94, 0.76, 0.48, 0.16, −0.16,
// −0.48, −0.76, −0.94, −1). Within a ring the cells split longitude φ = atan2(y, x) ∈ [0, 2π)
// into equal sectors starting at φ = 0, counter-clockwise seen from +z. Cell index = cells in
// the rings above + sector. The ring counts follow sin(ring centre) so cells are roughly square
// (≈ 20° across), like MotionCal's 100 regions.
inline constexpr int kCoverageCellCount = 100;
// Unit centre direction of each cell, index order (z = ring mid-height, φ = sector middle).
std::vector<Vec3> coverage_cell_centres();
// Cell of a direction (need not be unit length); −1 for the zero vector or non-finite input.
int coverage_cell_index(const Vec3& direction);
// The same for many directions at once (cells[i] for directions[i]; sizes must match): one tight
// loop the processor can overlap, for the coverage pass over every sample of a fit.
void coverage_cell_indices(std::span<const Vec3> directions, std::span<int> cells);

// Applies a calibration: out = A·(raw − b). Fast path for streams of millions of rows.
Vec3 apply(const Calibration& calibration, const Vec3& raw);
void apply(const Mat3& soft_iron, const Vec3& offset, std::span<const Vec3> raw,
           std::span<Vec3> out);

}  // namespace magcal
