// polish.cpp — steps 3–6 of fit() for one model (see fit.cpp's essay): algebraic start, robust
// stages on the subsample, Gauss–Newton polish with hard rejection, then the derived quantities
// (offset, soft iron, F, radii, axes) and their 1σ by first-order propagation of the covariance.
#include <algorithm>
#include <cmath>

#include "algebraic.hpp"
#include "engine.hpp"
#include "lm.hpp"
#include "robust.hpp"

namespace magcal::detail {
namespace {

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
// of model choice's BIC margin (10). Stopping before a step of Mahalanobis length L leaves
// RSS/σ̂² high by ≈ L², i.e. the BIC extrapolated by N/n by ≈ L²·N/n: the tolerance on L is
// √(kChoiceBicTolerance·n/N), never below kPolishSigmaFraction (≈ 0.13 at N = 3,000, 0.04 at
// 30,000, 0.01 from 500,000 on).
constexpr double kChoiceBicTolerance = 0.1;
// Huber's stage is convex and only has to bring the fit into Tukey's basin (a few σ of the
// answer), so it runs on every other subsample point when that still leaves this many (≈ 17 per
// parameter of the full model); Tukey's stage then runs on all of them. Halves the Huber cost.
constexpr std::size_t kMinHuberSamples = 150;
// Simpler models fitted with the richest model's robust weights stop their weighted LM once a
// step is below this fraction of their 1σ: the hard-rejection polish that follows finishes them.
constexpr double kSharedWeightsSigmaTolerance = 0.05;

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

// Steps 3–4 on the subsample: start (algebraic, or handed over), then LM (plain) or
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

}  // namespace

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

}  // namespace magcal::detail
