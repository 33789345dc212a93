// fit/src/engine.hpp — the steps of fit() and what they hand each other. Internal (Eigen).
//
// fit.cpp (the entry point, with the algorithm essay) runs the steps in order:
//   prepare.cpp       validate_options, prepare     → Prepared (normalisation, subsample)
//   model_choice.cpp  choose                        → Choice   (one ModelFit per candidate model,
//                     └ polish.cpp  solve, polish_on_all          the chosen one polished on all N)
//   coverage.cpp      compute_coverage              → Coverage of the chosen fit's directions
//   verdict.cpp       judge                         → reasons and notes on the Calibration
// acceptance.hpp holds the thresholds that both model choice and the verdict apply.
#pragma once

#include <cstddef>
#include <cstdio>
#include <limits>
#include <optional>
#include <span>
#include <string>
#include <variant>
#include <vector>

#include "ellipsoid_model.hpp"
#include "magcal/fit.hpp"

namespace magcal::detail {

// ---------------------------------------------------------------- small conversions ---------

inline Vector3d to_eigen(const Vec3& v) { return {v[0], v[1], v[2]}; }
inline Vec3 to_vec3(const Vector3d& v) { return {v[0], v[1], v[2]}; }
inline Mat3 to_mat3(const Matrix3d& m) {
  Mat3 out{};
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) out[r][c] = m(r, c);
  return out;
}

// printf-style text for the human reasons and notes (at most three numbers).
inline std::string format(const char* fmt, double a, double b = 0.0, double c = 0.0) {
  char buf[256];
  std::snprintf(buf, sizeof buf, fmt, a, b, c);
  return buf;
}

// Parameters of a model: offset 4, diagonal 6, full 9 (automatic: the simplest, 4).
int param_count(Model m);

// ---------------------------------------------------------------- preparation ---------------

// The samples, normalised: every solver works on y = (x − centre)·inv_scale.
struct Prepared {
  std::span<const Vec3> raw;           // the caller's samples (not copied)
  Vector3d centre = Vector3d::Zero();  // their mean
  double scale = 1.0;                  // rms distance from the mean
  double inv_scale = 1.0;
  Vector3d spread = Vector3d::Zero();  // sqrt of centred scatter eigenvalues, ascending
  std::vector<Vector3d> sub;           // normalised, time-stratified subsample (≤ kSubsampleSize)
};

// The options a fit cannot run with (reference_field not finite and positive; fewer samples than
// the requested model's parameters + 1). nullopt when the request can be fitted.
std::optional<FitError> validate_options(const FitRequest& request);
// One pass over the samples: finiteness, mean, scatter, subsample.
//   returns Prepared, or FitError non_finite (with the index) / degenerate_samples (identical or
//   collinear samples). Requires at least one sample (validate_options guarantees it).
std::variant<Prepared, FitError> prepare(std::span<const Vec3> raw);

// ---------------------------------------------------------------- one model's fit -----------

// One model fitted (robust subsample stages, then Gauss–Newton polish), with everything derived.
struct ModelFit {
  Model model = Model::offset;
  int p = 4;
  bool valid = false;     // finite, M positive definite
  bool singular = false;  // JᵀJ (numerically) singular: some parameter not determined
  int iterations = 0;
  bool converged = false;
  std::size_t used = 0;
  std::vector<std::size_t> outliers;
  double rss = 0.0;  // normalised units, over the samples used
  double bic = std::numeric_limits<double>::infinity();
  Matrix3d m = Matrix3d::Identity();  // normalised M
  Vector3d b = Vector3d::Zero();      // normalised offset
  // Raw-unit results.
  Vector3d offset = Vector3d::Zero();
  Matrix3d soft = Matrix3d::Identity();
  double field = 0.0;
  Vector3d radii = Vector3d::Zero();
  Matrix3d axes = Matrix3d::Identity();
  double rmse = 0.0;
  Vector3d offset_std = Vector3d::Zero();
  Vector3d radii_std = Vector3d::Zero();
  double field_std = 0.0;
  Matrix3d offset_cov = Matrix3d::Zero();
  Eigen::MatrixXd theta_cov;  // of θ (normalised units), for N samples
  double n_all = 0.0;         // samples the BIC counts (used; × N/n for a subsample fit)
  double axis_ratio = 1.0;
  // Solver state kept so a subsample fit can be polished on all N samples without new robust
  // stages.
  Eigen::VectorXd theta;
  double threshold = std::numeric_limits<double>::infinity();
};

// What the richest model's subsample fit hands to the simpler models during model choice.
//
// When the richest fit identifies its model, its solution projected onto the simpler model
// (diagonal of M; or its mean for `offset`) is close to the simpler model's own answer (they
// differ by the soft iron the simpler model leaves out, a few % of F for real sensors), so that
// model goes straight to the hard-rejection Gauss–Newton polish, threshold from its own robust
// scale at that start.
// Otherwise (the richest fit is not identified: partial coverage) it starts from its algebraic
// fit, and because sample weights are a property of the data (which samples are disturbed), not
// of the model, it takes the richest model's Tukey weights as fixed weights for one weighted LM
// instead of running its own robust stages.
struct Handover {
  std::vector<double> weights;  // robust weights of every subsample point (empty: none)
  bool has_start = false;
  Vector3d b = Vector3d::Zero();      // normalised offset of the richest fit
  Matrix3d m = Matrix3d::Identity();  // its normalised M
};

// Fits `model` (not automatic): subsample stages, then the polish on all N samples (full_data) or
// on the subsample only (its covariance and BIC scaled to N). `out` (the richest model) receives
// the robust weights; `in` (simpler models) provides weights and start. Never fails: a fit that
// does not work comes back with valid == false or singular == true.
ModelFit solve(const Prepared& prep, Model model, bool robust, bool full_data, Handover* out,
               const Handover* in);
// The subsample solution of `f` polished on all N samples (the robust stages need not run again:
// their solution is within the subsample's 1σ of the answer).
ModelFit polish_on_all(const Prepared& prep, const ModelFit& f);

// ---------------------------------------------------------------- model choice --------------

struct Choice {
  ModelFit fit;                    // the chosen model's fit, on all N samples
  std::string reason;              // why this model (Calibration::model_reason)
  std::vector<std::string> notes;  // e.g. an explicit request that fell back
  bool inadequate = false;         // a richer unidentified model shows systematic misfit
  std::string inadequacy;          // ... and the explanation
};

// Fits the candidate models and picks one (see model_choice.cpp). Never fails.
Choice choose(const Prepared& prep, Model requested, bool robust);

// ---------------------------------------------------------------- coverage, verdict ---------

// Coverage map and direction scatter of the samples `f` used, in its calibrated frame.
Coverage compute_coverage(const Prepared& prep, const ModelFit& f);

// Adds every reason that refuses `cal` (with its note); `cal` already holds the fitted numbers and
// the coverage. Reasons are collected, not short-circuited.
void judge(Calibration& cal, const Prepared& prep, const ModelFit& f, const Choice& choice,
           const FitRequest& req);

}  // namespace magcal::detail
