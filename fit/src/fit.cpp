// fit.cpp — the calibration engine: validation, fit, robustness, uncertainty, coverage, verdict.
//
// How a calibration is computed (in the spirit of ArduPilot's CompassCalibrator header)
// ==================================================================================
// 1. Validate and normalise. One pass checks every coordinate is finite (else FitError
//    non_finite with the index) and accumulates the mean c and the centred scatter of the samples.
//    s = rms distance from c. All numerics run on y = (x − c)/s, so counts with offsets of
//    thousands, nT, mG, µT and G give the same normalised problem; results are mapped back
//    exactly (b = c + s·b_y, F = s·F_y, A unchanged), which is what makes the fit unit-invariant.
//    All samples identical, or collinear (second scatter eigenvalue ≈ 0) → FitError
//    degenerate_samples: no ellipsoid passes through them.
// 2. Subsample. The iterative work (algebraic start, robust stages, model choice) runs on a
//    deterministic, time-stratified subsample of at most kSubsampleSize samples (sample
//    ⌊k·N/n⌋ for k = 0..n−1: it keeps the trajectory's shape and any disturbed stretch in
//    proportion). Everything reported (parameters, outliers, covariance, residual) is then
//    computed on ALL N samples by full-data Gauss–Newton polish passes (step 5).
// 3. Algebraic start: a linear least-squares quadric (sphere for `offset`; axis-aligned or
//    general ellipsoid otherwise; algebraic.hpp). If it is not an ellipsoid the sphere is the
//    start. Simpler models start from the richest model's solution when that one is identified.
// 4. Geometric refinement (ellipsoid_model.hpp, lm.hpp) on r = |A(y − b)| − F_y with real
//    convergence tests (relative step, cost decrease, gradient, or a step below a fraction of
//    the parameters' own 1σ; iteration caps are safety nets). Robust mode (robust.hpp) minimises
//    Σρ(r/σ̂): Huber (k = 1.345, on every other subsample point) to get out of the outliers'
//    pull, then Tukey's biweight (c = 4.685), which gives weight 0 to gross outliers; σ̂ is
//    1.4826·median|r| (MAD), re-estimated at every accepted step. Simpler models reuse the
//    richest model's Tukey weights for one weighted LM.
// 5. Polish (polish_on): Gauss–Newton passes with hard rejection of samples whose
//    |r| > kTukeyC·σ̂ (exactly the samples Tukey's loss gives zero weight), on the subsample for
//    model choice and on all N samples for every fit compared once the richest model is
//    identified (and for the reported one). The first pass sums JᵀJ; later passes keep it and
//    sum only JᵀWr (the start is within ~1σ of the subsample, over which JᵀJ changes by ~10⁻³).
//    Converged when a step is below kPolishSigmaFraction of 1σ (Mahalanobis length; a subsample
//    polish stops once its BIC is right to kChoiceBicTolerance); that last step is applied and
//    the pass's RSS holds at the solution. Covariance C = σ̂²(JᵀJ)⁻¹ with σ̂² = RSS/(n_used − p);
//    the last pass lists the rejected samples.
// 6. Derived quantities and their 1σ by first-order propagation of C:
//      det A = 1 fixes the scale ambiguity of (A, F) (as MATLAB magcal does): A = M/det(M)^{1/3},
//      F = s·det(M)^{−1/3} (the geometric mean of the radii); radii r_k = s/μ_k(M) = F/λ_k(A),
//      axes the eigenvectors, radii descending; dμ_k = v_kᵀ dM v_k, dF = −(F/3) tr(M⁻¹ dM).
// 7. Model choice (`auto`, and a fallback for explicit requests the data cannot support):
//    a model is *identified* when its fit is an ellipsoid with a non-singular JᵀJ, plausible axis
//    ratio, and 1σ of offset and radii below kMaxOffsetStdFraction / kMaxRadiusStdFraction of F.
//    Among identified models a richer one replaces a simpler one only when BIC drops by more
//    than kBicMargin. When the full model is identified, a simpler model whose BIC the full fit's
//    Wald statistic already puts more than kWaldSkipMargin behind is not fitted (real soft iron);
//    an explicit request the samples identify fits no simpler model at all. If a richer,
//    unidentified model still fits much better (BIC and an rms misfit above kMaxMisfitFraction
//    of F), the chosen model is biased by soft iron the trajectory cannot
//    pin down: refused as insufficient_coverage rather than accepted wrong.
// 8. Coverage on the calibrated directions of the samples used (100 equal-area cells, see
//    coverage.cpp) and the eigenvalues of their scatter.
// 9. Verdict: every check below with its named threshold; reasons are collected, not
//    short-circuited, so a client learns everything wrong at once.
#include <Eigen/Dense>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <limits>
#include <numeric>
#include <optional>
#include <string>

#include "algebraic.hpp"
#include "lm.hpp"
#include "magcal/fit.hpp"
#include "robust.hpp"

namespace magcal {
namespace {

using namespace detail;

// ---------------------------------------------------------------- named thresholds ----------

// Iterative work (robust stages, model choice) runs on at most this many samples; above it the
// full data only see two or three polish passes. 500 samples are ~55 per parameter of the full
// model: enough for the MAD scale (its relative error ≈ 1.1/√n ≈ 5 %), for the outlier weights
// and for BIC to tell the models apart, and they put the start within ≈ √(N/500) full-data 1σ of
// the answer, from where Gauss–Newton needs one step (checked by a second pass). Halving it from
// 1000 left every simulator and real-data accuracy test unchanged.
constexpr std::size_t kSubsampleSize = 500;
// A polish step may not raise the hard-rejection cost by more than this (membership of the
// inlier set can change between passes, which makes costs not exactly comparable).
constexpr double kPolishSlack = 1e-9;
// Full-data Gauss–Newton passes at most (usually 2–3: the subsample solution is close).
constexpr int kMaxPolishPasses = 6;
// The last polish step must be below this fraction of the parameters' 1σ (Mahalanobis length)
// for the fit to count as converged: 1 % of 1σ changes nothing a user could see.
constexpr double kPolishSigmaFraction = 0.01;
// A subsample polish only serves model choice or starts a full-data polish (the chosen model is
// always polished again on all N), so it stops once its BIC is right to this much — a hundredth
// of kBicMargin. Stopping before a step of Mahalanobis length L leaves RSS/σ̂² high by ≈ L²,
// i.e. the BIC extrapolated by N/n by ≈ L²·N/n: the tolerance on L is √(kChoiceBicTolerance·n/N),
// never below kPolishSigmaFraction (≈ 0.13 at N = 3,000, 0.04 at 30,000, 0.01 from 500,000 on).
constexpr double kChoiceBicTolerance = 0.1;
// Huber's stage is convex and only has to bring the fit into Tukey's basin (a few σ of the
// answer), so it runs on every other subsample point when that still leaves this many (≈ 17 per
// parameter of the full model); Tukey's stage then runs on all of them. Halves the Huber cost.
constexpr std::size_t kMinHuberSamples = 150;
// Simpler models fitted with the richest model's robust weights stop their weighted LM once a
// step is below this fraction of their 1σ: the hard-rejection polish that follows finishes them.
constexpr double kSharedWeightsSigmaTolerance = 0.05;
// JᵀJ eigenvalue ratio below which a parameter combination is not determined at all.
constexpr double kSingularRatio = 1e-12;
// Collinear input: second-largest scatter eigenvalue below this fraction of the largest.
constexpr double kCollinearRatio = 1e-12;
// All samples identical: spread below this fraction of the samples' magnitude (rounding only).
constexpr double kIdenticalRatio = 1e-12;

// Acceptance needs ~10 samples per full-model parameter and one per coverage cell: below this
// the robust scale and the covariance themselves are too noisy to trust (ArduPilot asks 300).
constexpr std::size_t kMinAcceptSamples = 100;
// Share of the 100 cells that must hold samples. One 360° turn about each body axis (the
// minimal procedure the brief requires to be accepted) covers ≈ 40 % of the cells; a single short
// figure-8 covers ≈ 10–20 %. Coverage is a coarse first gate; identification is judged by the
// uncertainty (below), which is what actually detects a patch.
constexpr double kMinCoverageFraction = 0.25;
// Samples whose thinnest spread (normal to their best plane) is below this ratio of the largest
// spread (both rms) lie nearly in a plane: an ellipsoid is not identified by them.
constexpr double kMinThicknessRatio = 0.1;
// RMS residual as % of F. ArduPilot accepts 16 mG ≈ 3 % of a 50 µT field; NXP calls ≤ 3.5 %
// "good". Real hand tumbles of MEMS sensors after a good fit are 0.5–2 %.
constexpr double kMaxRmsePct = 3.0;
// Earth's field is 25–65 µT at the surface; 15–100 µT allows indoor and near-structure fields.
constexpr double kMinFieldMicrotesla = 15.0;
constexpr double kMaxFieldMicrotesla = 100.0;
// Fitted F vs the reference field: ArduPilot's 1/1.5–1.5 (sensor gain error + local anomalies).
constexpr double kMaxFieldRatio = 1.5;
// Largest/smallest radius of the calibrated ellipsoid. Most MEMS axis gains differ by ≲ 20 %,
// but the QMC5883L of the evaluation set (qmc5883l_tomisuarez) has a genuine ratio of 2.2 (its
// authors' own fit agrees); ArduPilot allows diagonal gains of 0.2–5. Above 3 it is a squeezed,
// degenerate fit, not soft iron.
constexpr double kMaxAxisRatio = 3.0;
// 1σ of each offset component and each radius as a fraction of F. 1 % of F is the repeatability
// the reference study measured by repeating calibrations (0.33–0.55 µT RMSE at ≈ 50 µT); an offset
// error of 1 % of F tilts a heading by ≈ 0.6°/cos(inclination). Well-covered recordings reach
// 0.05–0.3 %; a patch of the sphere gives several %.
constexpr double kMaxOffsetStdFraction = 0.01;
constexpr double kMaxRadiusStdFraction = 0.01;
// BIC difference that counts as strong evidence for the richer model (Kass & Raftery: > 10 is
// "very strong").
constexpr double kBicMargin = 10.0;
// `auto` with an identified richest (full) model: a simpler model is not fitted at all when its
// BIC, predicted from the full fit alone, trails by more than this. The prediction is the Wald
// statistic W of the simpler model's constraints (off-diagonals zero; for `offset` also equal
// diagonals) under the full fit's covariance: to first order the simpler model's least-squares
// RSS exceeds the full one's by W·σ̂² (σ̂² = RSS/(n − p)), so its BIC trails by
// n·ln(1 + W/(n − p)) − Δp·ln n. Ten times kBicMargin: that prediction would have to be off by 90
// for the choice to change (tests/fit: within 0.1 % of explicit fits over gaps of 119–3,336). Real
// sensors (soft iron) trail by thousands; isotropic or axis-aligned data by less, and are fitted.
constexpr double kWaldSkipMargin = 100.0;
// When a richer but unidentified model fits better by more than this rms (fraction of F), the
// simpler model's error is systematic soft iron: ≈ 0.2° of heading at 0.3 %.
constexpr double kMaxMisfitFraction = 0.003;

// ---------------------------------------------------------------- preparation ---------------

struct Prepared {
  std::span<const Vec3> raw;
  Vector3d centre = Vector3d::Zero();
  double scale = 1.0;
  double inv_scale = 1.0;
  Vector3d spread = Vector3d::Zero();  // sqrt of centred scatter eigenvalues, ascending
  std::vector<Vector3d> sub;           // normalised subsample
};

Vector3d to_eigen(const Vec3& v) { return {v[0], v[1], v[2]}; }
Vec3 to_vec3(const Vector3d& v) { return {v[0], v[1], v[2]}; }
Mat3 to_mat3(const Matrix3d& m) {
  Mat3 out{};
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) out[r][c] = m(r, c);
  return out;
}

std::string format(const char* fmt, double a, double b = 0.0, double c = 0.0) {
  char buf[256];
  std::snprintf(buf, sizeof buf, fmt, a, b, c);
  return buf;
}

int param_count(Model m) {
  switch (m) {
    case Model::offset: return 4;
    case Model::diagonal: return 6;
    case Model::full: return 9;
    case Model::automatic: return 4;
  }
  return 9;
}

std::optional<FitError> validate_options(const FitRequest& req) {
  if (req.options.reference_field &&
      !(std::isfinite(*req.options.reference_field) && *req.options.reference_field > 0.0))
    return FitError{FitErrorCode::invalid_option, "reference_field must be finite and positive",
                    std::nullopt};
  const int p = param_count(req.model);
  if (req.samples.size() < std::size_t(p) + 1)
    return FitError{FitErrorCode::too_few_samples,
                    "model " + std::string(to_string(req.model)) + " needs at least " +
                        std::to_string(p + 1) + " samples (" + std::to_string(p) +
                        " parameters + 1 for the noise), got " + std::to_string(req.samples.size()),
                    std::nullopt};
  return std::nullopt;
}

// Pass 1: finiteness, mean, centred scatter (shifted by the first sample for precision).
std::variant<Prepared, FitError> prepare(std::span<const Vec3> raw) {
  static constexpr const char* kAxis[3] = {"x", "y", "z"};
  const Vector3d x0 = to_eigen(raw[0]);
  // Sums of d = x − x₀ and of the six distinct products d_j·d_k; |x|∞ for the identical test.
  double s0 = 0, s1 = 0, s2 = 0, s00 = 0, s11 = 0, s22 = 0, s01 = 0, s02 = 0, s12 = 0;
  double magnitude = 0.0;
  for (std::size_t i = 0; i < raw.size(); ++i) {
    const Vec3& x = raw[i];
    if (!(std::isfinite(x[0]) && std::isfinite(x[1]) && std::isfinite(x[2]))) {
      const int k = !std::isfinite(x[0]) ? 0 : !std::isfinite(x[1]) ? 1 : 2;
      return FitError{FitErrorCode::non_finite,
                      "sample " + std::to_string(i) + " has a non-finite " + kAxis[k], i};
    }
    const double d0 = x[0] - x0[0], d1 = x[1] - x0[1], d2 = x[2] - x0[2];
    s0 += d0;
    s1 += d1;
    s2 += d2;
    s00 += d0 * d0;
    s11 += d1 * d1;
    s22 += d2 * d2;
    s01 += d0 * d1;
    s02 += d0 * d2;
    s12 += d1 * d2;
    magnitude = std::max({magnitude, std::fabs(x[0]), std::fabs(x[1]), std::fabs(x[2])});
  }
  const Vector3d sum(s0, s1, s2);
  Matrix3d sum2;
  sum2 << s00, s01, s02, s01, s11, s12, s02, s12, s22;
  const double n = double(raw.size());
  const Vector3d mean_d = sum / n;
  const Matrix3d cov = sum2 / n - mean_d * mean_d.transpose();
  Eigen::SelfAdjointEigenSolver<Matrix3d> eig(cov);
  const Vector3d ev = eig.eigenvalues().cwiseMax(0.0);
  const double tiny = kIdenticalRatio * std::max(magnitude, 1e-300);
  if (std::sqrt(ev[2]) <= tiny)
    return FitError{FitErrorCode::degenerate_samples, "all samples are identical", std::nullopt};
  if (ev[1] <= kCollinearRatio * ev[2])
    return FitError{FitErrorCode::degenerate_samples,
                    "all samples lie on one line: no ellipsoid passes through them", std::nullopt};
  Prepared p;
  p.raw = raw;
  p.centre = x0 + mean_d;
  p.scale = std::sqrt(cov.trace());
  p.inv_scale = 1.0 / p.scale;
  p.spread = ev.cwiseSqrt();
  const std::size_t m = std::min(raw.size(), kSubsampleSize);
  p.sub.reserve(m);
  for (std::size_t k = 0; k < m; ++k) {
    const std::size_t i =
        k * raw.size() / m;  // k < kSubsampleSize: no overflow below 3.6e16 samples
    p.sub.push_back((to_eigen(raw[i]) - p.centre) * p.inv_scale);
  }
  return p;
}

// ---------------------------------------------------------------- one model -----------------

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
  // Not fitted: BIC predicted from the richest fit's Wald statistic trails by bic_gap (see
  // kWaldSkipMargin); every other field is unset.
  bool skipped = false;
  double bic_gap = 0.0;
  // Solver state kept so a subsample fit can be polished on all N samples without new robust
  // stages.
  Eigen::VectorXd theta;
  double threshold = std::numeric_limits<double>::infinity();
};

template <int P>
VecP<P> initial_theta(const std::vector<Vector3d>& sub) {
  Vector3d b = Vector3d::Zero();
  double radius = 1.0;
  if (!algebraic_sphere(sub, b, radius)) {
    b.setZero();
    radius = 1.0;
  }
  Matrix3d m = Matrix3d::Identity() / radius;
  if constexpr (P > 4) {
    Vector3d be;
    Matrix3d me;
    if (algebraic_ellipsoid(sub, P == 6, be, me)) {
      b = be;
      m = me;
    }
  }
  return theta_from<P>(b, m);
}

// The `point` functor of a pass over the (already normalised) subsample.
auto points_of(const std::vector<Vector3d>& sub) {
  return [&sub](std::size_t i, double* y) {
    y[0] = sub[i][0];
    y[1] = sub[i][1];
    y[2] = sub[i][2];
  };
}

template <int P>
bool residuals_on(const std::vector<Vector3d>& sub, const VecP<P>& t, std::vector<double>& r) {
  const Geometry<P> geo = geometry<P>(t);
  if (!geo.valid) return false;
  r.resize(sub.size());
  for (std::size_t i = 0; i < sub.size(); ++i) r[i] = residual<P>(geo, sub[i].data());
  return true;
}

template <int P>
void derive(ModelFit& f, const Prepared& prep, const VecP<P>& t, const NormalSums<P>& at_solution,
            const Eigen::SelfAdjointEigenSolver<MatP<P>>& je, double extrapolation) {
  f.m = soft_matrix<P>(t);
  f.b = t.template head<3>();
  f.used = at_solution.used;
  f.rss = at_solution.rss();
  Eigen::SelfAdjointEigenSolver<Matrix3d> me(f.m);
  const Vector3d mu = me.eigenvalues();  // ascending → radii descending
  f.valid = t.allFinite() && mu[0] > 0.0 && f.used > std::size_t(P);
  if (!f.valid) return;
  const double s = prep.scale;
  const double det = f.m.determinant();
  const double f_norm = 1.0 / std::cbrt(det);
  f.field = s * f_norm;
  f.soft = f.m * f_norm;
  f.offset = prep.centre + s * f.b;
  for (int k = 0; k < 3; ++k) {
    f.radii[k] = s / mu[k];
    f.axes.col(k) = me.eigenvectors().col(k);
  }
  f.axis_ratio = mu[2] / mu[0];
  const double n = double(f.used);
  f.rmse = s * std::sqrt(f.rss / n);
  const double n_all = n * extrapolation;
  f.n_all = n_all;
  f.bic = n_all * std::log(std::max(f.rss / n, 1e-300)) + P * std::log(n_all);

  // Covariance σ̂²(JᵀJ)⁻¹ via eigen-decomposition (also gives the conditioning).
  const VecP<P> lam = je.eigenvalues();
  f.singular = !(lam[0] > kSingularRatio * lam[P - 1]);
  const VecP<P> inv = lam.cwiseMax(kSingularRatio * lam[P - 1]).cwiseInverse();
  const double sigma2 = f.rss / (n - P) / extrapolation;
  const MatP<P> cov = sigma2 * je.eigenvectors() * inv.asDiagonal() * je.eigenvectors().transpose();
  f.theta_cov = cov;
  f.offset_cov = s * s * cov.template topLeftCorner<3, 3>();
  f.offset_std = f.offset_cov.diagonal().cwiseMax(0.0).cwiseSqrt();

  const std::vector<Matrix3d> dm = soft_matrix_derivatives<P>();
  VecP<P> gf = VecP<P>::Zero();
  for (int k = 0; k < 3; ++k) {
    const Vector3d v = me.eigenvectors().col(k);
    VecP<P> gr = VecP<P>::Zero();
    for (int j = 0; j < P - 3; ++j) {
      const double dmu = v.dot(dm[j] * v);
      gr[3 + j] = -s / (mu[k] * mu[k]) * dmu;
      gf[3 + j] += -(f.field / 3.0) * dmu / mu[k];
    }
    f.radii_std[k] = std::sqrt(std::max(0.0, gr.dot(cov * gr)));
  }
  f.field_std = std::sqrt(std::max(0.0, gf.dot(cov * gf)));
}

std::vector<Vector3d> huber_points(const std::vector<Vector3d>& sub) {
  if (sub.size() < 2 * kMinHuberSamples) return sub;
  std::vector<Vector3d> half;
  half.reserve((sub.size() + 1) / 2);
  for (std::size_t i = 0; i < sub.size(); i += 2) half.push_back(sub[i]);
  return half;
}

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

// Step 3–4 on the subsample: start (algebraic, or handed over), then LM (plain) or
// Huber → Tukey robust stages. Returns the subsample solution and the hard-rejection threshold
// for the polish (∞ if plain). `out` (richest model) receives the robust weights; `in` (simpler
// models) provides weights and start, see Handover.
template <int P>
VecP<P> fit_subsample(const Prepared& prep, bool robust, double& threshold, LmStats& stats,
                      Handover* out, const Handover* in) {
  const auto& sub = prep.sub;
  const auto point = points_of(sub);
  VecP<P> t = in && in->has_start ? theta_from<P>(in->b, in->m) : initial_theta<P>(sub);
  threshold = std::numeric_limits<double>::infinity();
  if (robust && in && in->weights.size() == sub.size()) {
    const std::vector<double>& w = in->weights;
    if (!in->has_start)  // from the projected richest solution the polish alone converges
      t = levenberg_marquardt<P>(
          sub.size(), t, point, [&](std::size_t i, double) { return w[i]; }, stats,
          kSharedWeightsSigmaTolerance);
    std::vector<double> r, scratch;
    if (residuals_on<P>(sub, t, r)) threshold = kTukeyC * robust_scale(r, scratch);
  } else if (!robust) {
    t = levenberg_marquardt<P>(
        sub.size(), t, point, [](std::size_t, double) { return 1.0; }, stats);
  } else {
    robust_stage<P>(huber_points(sub), t, Loss::huber, stats);
    threshold =
        kTukeyC * robust_stage<P>(sub, t, Loss::tukey, stats, out ? &out->weights : nullptr);
  }
  return t;
}

// Step 5: Gauss–Newton polish with hard rejection at `threshold`, from `t`, on all N samples
// (full_data) or on the subsample only, with the covariance scaled by n_sub/N and BIC by
// N/n_sub — the stratified subsample's information per sample equals the full data's. Model
// choice uses those only while the richest model is not identified (partial coverage: the
// fallback decision); once it is, the fits compared are polished on all N (see choose()).
template <int P, class PointOf>
ModelFit polish_on(const Prepared& prep, Model model, VecP<P> t, double threshold, int iterations,
                   std::size_t n, PointOf point, double extrapolation, double sigma_fraction) {
  ModelFit f;
  f.model = model;
  f.p = P;
  f.threshold = threshold;
  const auto hard = [&](std::size_t, double r) { return std::fabs(r) <= threshold ? 1.0 : 0.0; };
  // Objective of the hard-rejection polish: the truncated quadratic Σ min(r², τ²) (a rejected
  // sample costs τ², so rejecting everything is never "cheaper").
  const double tau2 = threshold * threshold;
  double truncated = 0.0;
  std::vector<std::size_t> outliers;
  const auto visit = [&](std::size_t i, double r, bool used) {
    truncated += std::min(r * r, tau2);
    if (!used) outliers.push_back(i);
  };
  // JᵀJ is computed by the first pass only and kept: the start is within about one subsample 1σ
  // of the answer (≲ 10⁻³ of F), and JᵀJ changes by that fraction over such a step, so Newton
  // steps with it still converge in one or two more passes, each of which then sums only JᵀWr
  // (a third of the work). The covariance uses it too (a 10⁻³ relative change of a 1σ).
  const NormalSums<P> first = accumulate<P>(n, t, point, hard, visit);
  NormalSums<P> nrm = first;
  const MinimumNormSolver<P> solver(first.jtj());
  double cost = truncated;
  f.outliers = std::move(outliers);
  f.converged = false;
  for (int pass = 0; pass < kMaxPolishPasses && nrm.valid && nrm.used > std::size_t(P); ++pass) {
    VecP<P> step;
    if (!solver.solve(nrm.jtr(), step)) break;
    // Converged when the step is negligible against the parameters' own 1σ: its Mahalanobis
    // length sqrt(δᵀJᵀJδ/σ̂²) ≤ sigma_fraction. Then this pass's RSS holds at the solution
    // and the tiny step is applied without another pass.
    if (mahalanobis_length<P>(nrm, step) <= sigma_fraction) {
      t += step;
      f.converged = true;
      break;
    }
    truncated = 0.0;
    outliers.clear();
    NormalSums<P> trial = accumulate<P, false>(n, VecP<P>(t + step), point, hard, visit);
    if (!trial.valid || truncated > cost * (1.0 + kPolishSlack)) break;  // no further descent
    trial.take_jtj(first);
    t += step;
    nrm = trial;
    cost = truncated;
    f.outliers = std::move(outliers);
  }
  f.iterations = iterations;
  f.theta = t;
  derive<P>(f, prep, t, nrm, solver.eigen(), extrapolation);
  return f;
}

template <int P>
ModelFit polish_model(const Prepared& prep, Model model, VecP<P> t, double threshold,
                      int iterations, bool full_data) {
  if (full_data) {
    const double* c = prep.centre.data();
    const double k = prep.inv_scale;
    const auto point = [&](std::size_t i, double* y) {
      const Vec3& x = prep.raw[i];
      y[0] = (x[0] - c[0]) * k;
      y[1] = (x[1] - c[1]) * k;
      y[2] = (x[2] - c[2]) * k;
    };
    return polish_on<P>(prep, model, t, threshold, iterations, prep.raw.size(), point, 1.0,
                        kPolishSigmaFraction);
  }
  const auto& sub = prep.sub;
  const auto point = points_of(sub);
  const double extrapolation = double(prep.raw.size()) / double(sub.size());
  const double choice_fraction =
      std::max(kPolishSigmaFraction, std::sqrt(kChoiceBicTolerance / extrapolation));
  return polish_on<P>(prep, model, t, threshold, iterations, sub.size(), point, extrapolation,
                      choice_fraction);
}

template <int P>
ModelFit solve_model(const Prepared& prep, Model model, bool robust, bool full_data, Handover* out,
                     const Handover* in) {
  LmStats stats;
  double threshold = 0.0;
  const VecP<P> t = fit_subsample<P>(prep, robust, threshold, stats, out, in);
  return polish_model<P>(prep, model, t, threshold, stats.iterations, full_data);
}

// The reported fit for large N: the subsample solution of `f`, polished on all N samples (the
// robust stages need not run again: their solution is within the subsample's 1σ of the answer).
ModelFit polish_on_all(const Prepared& prep, const ModelFit& f) {
  switch (f.model) {
    case Model::offset:
      return polish_model<4>(prep, f.model, VecP<4>(f.theta), f.threshold, f.iterations, true);
    case Model::diagonal:
      return polish_model<6>(prep, f.model, VecP<6>(f.theta), f.threshold, f.iterations, true);
    default:
      return polish_model<9>(prep, Model::full, VecP<9>(f.theta), f.threshold, f.iterations, true);
  }
}

ModelFit solve(const Prepared& prep, Model model, bool robust, bool full_data, Handover* out,
               const Handover* in) {
  switch (model) {
    case Model::offset: return solve_model<4>(prep, model, robust, full_data, out, in);
    case Model::diagonal: return solve_model<6>(prep, model, robust, full_data, out, in);
    default: return solve_model<9>(prep, Model::full, robust, full_data, out, in);
  }
}

// ---------------------------------------------------------------- model choice --------------

// Why a fit does not identify its model (empty when it does).
std::string unidentified_because(const ModelFit& f) {
  if (f.skipped) return "not fitted (the full model is far better)";
  if (!f.valid) return "the fit is not an ellipsoid";
  if (f.singular) return "some parameters are not determined by the samples (singular JᵀJ)";
  // (An extreme axis ratio is not a lack of identification: it is judged in the verdict as
  // implausible_soft_iron, so a client learns the sensor looks broken rather than "move more".)
  const double so = f.offset_std.maxCoeff() / f.field, sr = f.radii_std.maxCoeff() / f.field;
  if (so > kMaxOffsetStdFraction)
    return format("offset 1σ %.2f %% of F exceeds %.2f %%", 100 * so, 100 * kMaxOffsetStdFraction);
  if (sr > kMaxRadiusStdFraction)
    return format("radius 1σ %.2f %% of F exceeds %.2f %%", 100 * sr, 100 * kMaxRadiusStdFraction);
  return {};
}

// BIC by which `simpler` would trail the identified full fit `full`, predicted from `full` alone
// (see kWaldSkipMargin); nullopt when the constraints' covariance is not positive definite.
std::optional<double> predicted_bic_gap(const ModelFit& full, Model simpler) {
  if (full.p != 9 || full.theta.size() != 9 || full.theta_cov.rows() != 9) return std::nullopt;
  // Rows of R in R·θ = 0: off-diagonals θ₆..θ₈ = 0; for offset also θ₃ = θ₄ = θ₅.
  Eigen::MatrixXd r = Eigen::MatrixXd::Zero(simpler == Model::offset ? 5 : 3, 9);
  for (int k = 0; k < 3; ++k) r(k, 6 + k) = 1.0;
  if (simpler == Model::offset) {
    r(3, 3) = 1.0, r(3, 4) = -1.0;
    r(4, 3) = 1.0, r(4, 5) = -1.0;
  }
  const Eigen::VectorXd violation = r * full.theta;
  const Eigen::LDLT<Eigen::MatrixXd> ldlt(r * full.theta_cov * r.transpose());
  if (ldlt.info() != Eigen::Success || !ldlt.isPositive() || !(ldlt.vectorD().minCoeff() > 0.0))
    return std::nullopt;
  const double wald = violation.dot(ldlt.solve(violation));
  const double extra_parameters = double(r.rows());
  const double n = full.n_all;
  return n * std::log1p(wald / (n - full.p)) - extra_parameters * std::log(n);
}

struct Choice {
  ModelFit fit;
  std::string reason;
  std::vector<std::string> notes;
  bool inadequate = false;  // a richer unidentified model shows systematic misfit
  std::string inadequacy;   // ... and the explanation
};

std::string_view name(Model m) { return to_string(m); }

Choice choose(const Prepared& prep, Model requested, bool robust) {
  std::vector<ModelFit> fits;
  const bool subsample_is_all = prep.sub.size() == prep.raw.size();
  const Model order[3] = {Model::offset, Model::diagonal, Model::full};
  const int richest = requested == Model::automatic ? 2 : int(requested);  // enum order = richness
  // Richest first: it hands its robust weights (and, if identified, its solution) to the
  // simpler models (see Handover).
  Handover handover;
  bool first = true;
  bool rich_identified = false;
  for (int k = richest; k >= 0; --k) {
    if (prep.raw.size() <= std::size_t(param_count(order[k]))) continue;
    if (!first && rich_identified) {
      // An explicit request the samples identify is the answer: simpler fits would not be used.
      if (requested != Model::automatic) continue;
      const std::optional<double> gap = predicted_bic_gap(fits.back(), order[k]);
      if (gap && *gap > kWaldSkipMargin) {
        ModelFit skipped;
        skipped.model = order[k];
        skipped.p = param_count(order[k]);
        skipped.skipped = true;
        skipped.bic_gap = *gap;
        fits.insert(fits.begin(), std::move(skipped));
        continue;
      }
    }
    ModelFit f = solve(prep, order[k], robust, subsample_is_all, first ? &handover : nullptr,
                       first ? nullptr : &handover);
    if (first) {
      if (!f.valid) handover.weights.clear();
      handover.has_start = rich_identified = unidentified_because(f).empty();
      handover.b = f.b;
      handover.m = f.m;
    }
    // Once the richest model is identified, every fit is judged on all N samples. A subsample's
    // BIC extrapolated to N would credit a richer model with N/n times the subsample's noise:
    // under an isotropic sensor the diagonal model's RSS drop is ≈ χ²₃·σ̂² on the subsample,
    // N/n times that after extrapolation, and past N ≈ 20,000 that beats the 3·ln N penalty.
    if (rich_identified && !subsample_is_all) f = polish_on_all(prep, f);
    fits.insert(fits.begin(), std::move(f));
    first = false;
  }

  Choice c;
  std::vector<std::string> why(fits.size());
  for (std::size_t k = 0; k < fits.size(); ++k) why[k] = unidentified_because(fits[k]);

  int chosen = -1;
  if (requested != Model::automatic && why.back().empty()) {
    chosen = int(fits.size()) - 1;
    c.reason = "requested " + std::string(name(requested)) + "; the samples identify it";
  } else {
    for (int k = 0; k < int(fits.size()); ++k) {
      if (!why[k].empty()) continue;
      if (chosen < 0) {
        chosen = k;
        continue;
      }
      const double gain = fits[chosen].bic - fits[k].bic;
      if (gain > kBicMargin) chosen = k;
    }
    if (chosen < 0) {
      chosen = 0;
      c.reason = "no model is identified by these samples (" + why[0] + "); showing the " +
                 "offset-only fit";
    } else if (requested == Model::automatic) {
      c.reason = "auto: " + std::string(name(fits[chosen].model)) + " chosen";
      for (int k = 0; k < int(fits.size()); ++k) {
        if (k == chosen) continue;
        const std::string mk(name(fits[k].model));
        if (fits[k].skipped)
          c.reason += "; " + mk +
                      format(
                          " BIC ≈ %+.0f relative to full (Wald statistic of its "
                          "constraints on the full fit; not fitted)",
                          fits[k].bic_gap);
        else if (!why[k].empty())
          c.reason += "; " + mk + " not identified: " + why[k];
        else
          c.reason += "; " + mk +
                      format(" BIC %+.1f relative to it (a richer model must be below −%.0f)",
                             fits[k].bic - fits[chosen].bic, kBicMargin);
      }
    } else {
      c.reason = "requested " + std::string(name(requested)) + " is not identified (" + why.back() +
                 "); fell back to " + std::string(name(fits[chosen].model));
      c.notes.push_back(c.reason);
    }
  }
  // Adequacy: does a richer (even unidentified) fit show that the chosen model misfits?
  for (int k = chosen + 1; k < int(fits.size()); ++k) {
    const ModelFit& rich = fits[k];
    if (!rich.valid) continue;
    const double misfit =
        std::sqrt(std::max(0.0, fits[chosen].rmse * fits[chosen].rmse - rich.rmse * rich.rmse));
    if (fits[chosen].bic - rich.bic > kBicMargin &&
        misfit > kMaxMisfitFraction * fits[chosen].field) {
      c.inadequate = true;
      c.inadequacy = std::string(name(rich.model)) + " model fits much better (rms misfit " +
                     format("%.2f %% of F", 100 * misfit / fits[chosen].field) +
                     ") but is not identified by these samples: soft iron is present that " +
                     "the trajectory cannot pin down; rotate about all three axes";
      break;
    }
  }
  c.fit = subsample_is_all || rich_identified ? std::move(fits[chosen])
                                              : polish_on_all(prep, fits[chosen]);
  return c;
}

// ---------------------------------------------------------------- coverage ------------------

Coverage compute_coverage(const Prepared& prep, const ModelFit& f) {
  Coverage cov;
  cov.cell_count = kCoverageCellCount;
  cov.cell_counts.assign(kCoverageCellCount, 0);
  // Calibrated direction of raw x: M(y − b) with y = (x − c)/s, i.e. (M/s)(x − x₀), x₀ = c + s·b.
  const Matrix3d a = f.m * prep.inv_scale;
  const Vector3d x0 = prep.centre + prep.scale * f.b;
  double sxx = 0, syy = 0, szz = 0, sxy = 0, sxz = 0, syz = 0;  // Σ dir·dirᵀ
  // Directions are binned a block at a time (coverage_cell_indices: one tight loop).
  constexpr std::size_t kBlock = 256;
  std::array<Vec3, kBlock> block;
  std::array<int, kBlock> cells;
  std::size_t filled_in_block = 0;
  const auto bin_block = [&] {
    coverage_cell_indices(std::span<const Vec3>(block.data(), filled_in_block),
                          std::span<int>(cells.data(), filled_in_block));
    for (std::size_t k = 0; k < filled_in_block; ++k)
      if (cells[k] >= 0) ++cov.cell_counts[cells[k]];
    filled_in_block = 0;
  };
  std::size_t next = 0, n = 0;
  for (std::size_t i = 0; i < prep.raw.size(); ++i) {
    if (next < f.outliers.size() && f.outliers[next] == i) {
      ++next;
      continue;
    }
    const Vec3& x = prep.raw[i];
    const double d0 = x[0] - x0[0], d1 = x[1] - x0[1], d2 = x[2] - x0[2];
    const Vec3 u = {a(0, 0) * d0 + a(0, 1) * d1 + a(0, 2) * d2,
                    a(1, 0) * d0 + a(1, 1) * d1 + a(1, 2) * d2,
                    a(2, 0) * d0 + a(2, 1) * d1 + a(2, 2) * d2};
    const double len2 = u[0] * u[0] + u[1] * u[1] + u[2] * u[2];
    if (!(len2 > 0.0)) continue;
    const double inv = 1.0 / len2;
    sxx += u[0] * u[0] * inv;
    syy += u[1] * u[1] * inv;
    szz += u[2] * u[2] * inv;
    sxy += u[0] * u[1] * inv;
    sxz += u[0] * u[2] * inv;
    syz += u[1] * u[2] * inv;
    ++n;
    block[filled_in_block++] = u;
    if (filled_in_block == kBlock) bin_block();
  }
  bin_block();
  Matrix3d scatter;
  scatter << sxx, sxy, sxz, sxy, syy, syz, sxz, syz, szz;
  int filled = 0;
  for (int k = 0; k < kCoverageCellCount; ++k) {
    if (cov.cell_counts[k] > 0)
      ++filled;
    else
      cov.empty_cells.push_back(k);
  }
  cov.fraction = double(filled) / kCoverageCellCount;
  if (n > 0) {
    Eigen::SelfAdjointEigenSolver<Matrix3d> eig(scatter / double(n));
    const Vector3d ev = eig.eigenvalues();
    cov.direction_eigenvalues = {ev[2], ev[1], ev[0]};
  }
  return cov;
}

// ---------------------------------------------------------------- verdict -------------------

void add(Calibration& cal, Reason r, std::string note) {
  if (std::find(cal.reasons.begin(), cal.reasons.end(), r) == cal.reasons.end())
    cal.reasons.push_back(r);
  cal.notes.push_back(std::move(note));
}

void judge(Calibration& cal, const Prepared& prep, const ModelFit& f, const Choice& choice,
           const FitRequest& req) {
  if (cal.samples < kMinAcceptSamples)
    add(cal, Reason::too_few_samples,
        format("%.0f samples; acceptance needs at least %.0f", double(cal.samples),
               double(kMinAcceptSamples)));
  if (cal.coverage.fraction < kMinCoverageFraction)
    add(cal, Reason::insufficient_coverage,
        format("%.0f %% of the sphere of directions covered; at least %.0f %% needed",
               100 * cal.coverage.fraction, 100 * kMinCoverageFraction));
  if (choice.inadequate) add(cal, Reason::insufficient_coverage, choice.inadequacy);
  const double thickness = prep.spread[0] / prep.spread[2];
  if (thickness < kMinThicknessRatio)
    add(cal, Reason::degenerate_geometry,
        format("samples nearly planar: thickness %.3f of their extent (minimum %.2f)", thickness,
               kMinThicknessRatio));
  if (!f.valid || f.singular)
    add(cal, Reason::degenerate_geometry, "the samples do not determine the model's parameters");
  if (!f.converged) add(cal, Reason::degenerate_geometry, "the geometric fit did not converge");
  if (!f.valid) return;
  if (cal.rmse_pct > kMaxRmsePct)
    add(cal, Reason::residual_too_high,
        format("rms residual %.2f %% of F exceeds %.1f %%", cal.rmse_pct, kMaxRmsePct));
  const auto ut = microtesla_per_unit(req.unit);
  if (req.options.reference_field) {
    const double ratio = f.field / *req.options.reference_field;
    if (ratio > kMaxFieldRatio || ratio < 1.0 / kMaxFieldRatio)
      add(cal, Reason::implausible_field,
          format("F = %.4g is %.2f× the reference field (allowed ratio within ×/÷ %.1f)", f.field,
                 ratio, kMaxFieldRatio));
  } else if (ut) {
    const double f_ut = f.field * *ut;
    if (f_ut < kMinFieldMicrotesla || f_ut > kMaxFieldMicrotesla)
      add(cal, Reason::implausible_field,
          format("F = %.1f µT is outside Earth's %.0f–%.0f µT", f_ut, kMinFieldMicrotesla,
                 kMaxFieldMicrotesla));
  }
  if (f.axis_ratio > kMaxAxisRatio)
    add(cal, Reason::implausible_soft_iron,
        format("largest/smallest radius %.2f exceeds %.2f", f.axis_ratio, kMaxAxisRatio));
  const double so = f.offset_std.maxCoeff() / f.field, sr = f.radii_std.maxCoeff() / f.field;
  if (so > kMaxOffsetStdFraction || sr > kMaxRadiusStdFraction)
    add(cal, Reason::uncertainty_too_high,
        format("1σ offset %.2f %%, radii %.2f %% of F (limit %.2f %%)", 100 * so, 100 * sr,
               100 * kMaxOffsetStdFraction));
}

Calibration assemble(const Prepared& prep, Choice& choice, const FitRequest& req) {
  const ModelFit& f = choice.fit;
  Calibration cal;
  cal.model = f.model;
  cal.requested_model = req.model;
  cal.model_reason = choice.reason;
  cal.unit = req.unit;
  cal.offset = to_vec3(f.offset);
  cal.soft_iron = to_mat3(f.soft);
  cal.field_strength = f.field;
  cal.radii = to_vec3(f.radii);
  cal.axes = to_mat3(f.axes);
  cal.rmse = f.rmse;
  cal.rmse_pct = f.field > 0 ? 100.0 * f.rmse / f.field : 0.0;
  cal.uncertainty.offset_std = to_vec3(f.offset_std);
  cal.uncertainty.radii_std = to_vec3(f.radii_std);
  cal.uncertainty.field_std = f.field_std;
  cal.uncertainty.offset_cov = to_mat3(f.offset_cov);
  cal.coverage = compute_coverage(prep, f);
  cal.samples = prep.raw.size();
  cal.samples_used = f.used;
  cal.outliers = f.outliers;
  cal.iterations = f.iterations;
  cal.converged = f.converged;
  cal.notes = choice.notes;
  if (!cal.outliers.empty())
    cal.notes.push_back(std::to_string(cal.outliers.size()) +
                        " samples rejected as disturbed (|residual| > 4.685 robust σ)");
  judge(cal, prep, f, choice, req);
  cal.accepted = cal.reasons.empty();
  return cal;
}

}  // namespace

FitResult fit(const FitRequest& request) {
  if (auto err = validate_options(request)) return *err;
  auto prepared = prepare(request.samples);
  if (auto* err = std::get_if<FitError>(&prepared)) return *err;
  const Prepared& prep = std::get<Prepared>(prepared);
  Choice choice = choose(prep, request.model, request.options.robust);
  return assemble(prep, choice, request);
}

Vec3 apply(const Calibration& calibration, const Vec3& raw) {
  Vec3 out{};
  apply(calibration.soft_iron, calibration.offset, std::span<const Vec3>(&raw, 1),
        std::span<Vec3>(&out, 1));
  return out;
}

void apply(const Mat3& a, const Vec3& b, std::span<const Vec3> raw, std::span<Vec3> out) {
  const std::size_t n = std::min(raw.size(), out.size());
  for (std::size_t i = 0; i < n; ++i) {
    const double d0 = raw[i][0] - b[0], d1 = raw[i][1] - b[1], d2 = raw[i][2] - b[2];
    out[i] = {a[0][0] * d0 + a[0][1] * d1 + a[0][2] * d2,
              a[1][0] * d0 + a[1][1] * d1 + a[1][2] * d2,
              a[2][0] * d0 + a[2][1] * d1 + a[2][2] * d2};
  }
}

}  // namespace magcal
