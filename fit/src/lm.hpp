// fit/src/lm.hpp — Levenberg–Marquardt with fixed sample weights, and the linear solves shared by
// every solver of the engine (damped step, minimum-norm Gauss–Newton step). Internal.
//
// Convergence (any one): relative step ≤ kStepTolerance; relative cost decrease of an accepted
// step ≤ kCostTolerance; gradient ‖JᵀWr‖∞ ≤ kGradientTolerance·Σw; or, when the caller gives a
// statistical tolerance, an accepted step shorter than that fraction of the parameters' own 1σ
// (Mahalanobis length √(δᵀJᵀWJδ/σ̂²), σ̂² = RSS/(Σw − P)): a step far below the noise changes nothing
// a user could see, and the callers polish on all samples afterwards anyway. kMaxLmIterations is
// only a safety net (a well-posed problem converges in < 20).
#pragma once

#include "ellipsoid_model.hpp"

namespace magcal::detail {

inline constexpr double kStepTolerance = 1e-10;
inline constexpr double kCostTolerance = 1e-12;
inline constexpr double kGradientTolerance = 1e-14;
inline constexpr int kMaxLmIterations = 200;
// Damping: start small (the algebraic start is usually close), ×10 on a rejected step, ÷10 on an
// accepted one. Past kMaxDamping no step reduces the cost: we are at the minimum within rounding.
inline constexpr double kInitialDamping = 1e-4;
inline constexpr double kMaxDamping = 1e12;
// Relative floor added to JᵀJ's diagonal so that an exactly singular direction stays solvable.
inline constexpr double kDiagonalFloor = 1e-15;

struct LmStats {
  int iterations = 0;
  bool converged = false;
};

// (JᵀWJ + λ·diag(JᵀWJ)) δ = −JᵀWr  (Marquardt's scaling: invariant to the parameters' units).
template <int P>
bool solve_damped(const NormalSums<P>& nrm, double lambda, VecP<P>& step) {
  MatP<P> a = nrm.jtj();
  const double floor = kDiagonalFloor * std::max(a.diagonal().maxCoeff(), 1e-300);
  for (int k = 0; k < P; ++k) a(k, k) += lambda * std::max(a(k, k), floor) + floor;
  step = a.ldlt().solve(-nrm.jtr());
  return step.allFinite();
}

// Undamped Gauss–Newton steps, minimum-norm: directions of JᵀJ with eigenvalue below
// kStepSingularRatio·λ_max (not determined by the data) get no step instead of a huge one.
// Decomposes JᵀJ once, so several steps with the same (frozen) JᵀJ cost a matrix-vector product.
inline constexpr double kStepSingularRatio = 1e-12;
template <int P>
class MinimumNormSolver {
 public:
  explicit MinimumNormSolver(const MatP<P>& jtj) : eig_(jtj) {}
  bool solve(const VecP<P>& jtr, VecP<P>& step) const {
    if (eig_.info() != Eigen::Success) return false;
    const VecP<P> lam = eig_.eigenvalues();
    const double cut = kStepSingularRatio * lam[P - 1];
    VecP<P> proj = eig_.eigenvectors().transpose() * (-jtr);
    for (int k = 0; k < P; ++k) proj[k] = lam[k] > cut ? proj[k] / lam[k] : 0.0;
    step = eig_.eigenvectors() * proj;
    return step.allFinite();
  }
  // The decomposition itself (JᵀJ = V Λ Vᵀ), e.g. for the covariance at the solution.
  const Eigen::SelfAdjointEigenSolver<MatP<P>>& eigen() const { return eig_; }

 private:
  Eigen::SelfAdjointEigenSolver<MatP<P>> eig_;
};

// Length of `step` in units of the parameters' 1σ under the normal equations `nrm`.
template <int P>
double mahalanobis_length(const NormalSums<P>& nrm, const VecP<P>& step) {
  const double dof = std::max(nrm.weight_sum() - P, 1.0);
  const double sigma2 = std::max(nrm.rss() / dof, 1e-300);
  return std::sqrt(std::max(0.0, step.dot(nrm.jtj() * step)) / sigma2);
}

// Minimises Σ w_i r_i(θ)² from `t`. `sigma_tolerance` > 0 adds the statistical stop above.
template <int P, class PointOf, class WeightOf>
VecP<P> levenberg_marquardt(std::size_t n, VecP<P> t, PointOf point, WeightOf weight,
                            LmStats& stats, double sigma_tolerance = 0.0) {
  NormalSums<P> cur = accumulate<P>(n, t, point, weight);
  stats.converged = false;
  if (!cur.valid) return t;
  double lambda = kInitialDamping;
  for (int it = 0; it < kMaxLmIterations; ++it) {
    ++stats.iterations;
    if (cur.jtr().cwiseAbs().maxCoeff() <= kGradientTolerance * std::max(cur.weight_sum(), 1.0)) {
      stats.converged = true;
      return t;
    }
    VecP<P> step;
    if (!solve_damped<P>(cur, lambda, step)) {
      lambda *= 10.0;
      if (lambda > kMaxDamping) break;
      continue;
    }
    const VecP<P> trial = t + step;
    NormalSums<P> next = accumulate<P>(n, trial, point, weight);
    if (next.used >= cur.used && next.rss() < cur.rss()) {
      const double decrease = (cur.rss() - next.rss()) / std::max(cur.rss(), 1e-300);
      const bool small_step =
          step.norm() <= kStepTolerance * (t.norm() + kStepTolerance) ||
          (sigma_tolerance > 0.0 && mahalanobis_length<P>(cur, step) <= sigma_tolerance);
      t = trial;
      cur = next;
      lambda = std::max(lambda / 10.0, 1e-12);
      if (small_step || decrease <= kCostTolerance) {
        stats.converged = true;
        return t;
      }
    } else {
      lambda *= 10.0;
      if (lambda > kMaxDamping) {  // no descent direction left: minimum within rounding
        stats.converged = true;
        return t;
      }
    }
  }
  return t;
}

}  // namespace magcal::detail
