// fit/src/robust.hpp — the robust geometric fit on the subsample (M-estimation). Internal.
//
// Disturbed samples (someone walked past steel) must not bend the fit. A stage minimises
//     Φ(θ) = Σ ρ(r_i(θ)/σ̂)
// with Huber's ρ (convex: leaves the outliers' pull from any start) or Tukey's biweight (ρ flat
// beyond c·σ̂: gross outliers get weight 0), σ̂ = 1.4826·median|r| (MAD) re-estimated at every
// accepted point. Each step is Levenberg–Marquardt on the IRLS model of Φ: weights
// w_i = ρ'(a_i)/a_i (a_i = |r_i|/σ̂) give the Hessian approximation JᵀWJ and the gradient JᵀWr,
// and a step is taken only when it lowers Φ at the current scale (else more damping). That costs
// ONE pass over the subsample per step: the pass at a trial point stores its residuals and
// gradients, so once the step is accepted the next scale, weights and normal equations come from
// the stored rows without touching the samples again. (Classic IRLS re-runs a weighted solver per
// round: several passes each.)
//
// A stage stops when an accepted step is shorter than a fraction of the parameters' 1σ
// (kHuberSigmaTolerance, kTukeySigmaTolerance; Mahalanobis length, see lm.hpp): Huber only has to
// hand Tukey a start inside the right basin; Tukey's answer is polished afterwards by the
// hard-rejection Gauss–Newton passes of fit.cpp, which judge final convergence.
#pragma once

#include <algorithm>

#include "lm.hpp"

namespace magcal::detail {

// Huber's k and Tukey's c at 95 % asymptotic efficiency for Gaussian noise (standard values).
inline constexpr double kHuberK = 1.345;
inline constexpr double kTukeyC = 4.685;
// MAD → σ for Gaussian data.
inline constexpr double kMadToSigma = 1.4826;
// Robust scale floor (normalised units): noise-free synthetic data must not reject everything.
inline constexpr double kMinRobustScale = 1e-9;
// Stopping rules of the two stages (fractions of 1σ, see the header) and a safety net on steps.
// Huber: within 1σ of its own optimum is deep inside Tukey's basin (outliers sit ≥ 4.685 σ̂
// away). Tukey: 0.2σ, because the hard-rejection polish converges from there in one pass; both
// were tightened 3–4× before with no change in any accuracy test, only in time.
inline constexpr double kHuberSigmaTolerance = 1.0;
inline constexpr double kTukeySigmaTolerance = 0.2;
inline constexpr int kMaxRobustSteps = 30;

enum class Loss { huber, tukey };

// IRLS weight ρ'(a)/a and loss ρ(a) of a standardised residual a = |r|/σ̂ ≥ 0.
inline double loss_weight(Loss loss, double a) {
  if (loss == Loss::huber) return a <= kHuberK ? 1.0 : kHuberK / a;
  if (a >= kTukeyC) return 0.0;
  const double q = 1.0 - (a / kTukeyC) * (a / kTukeyC);
  return q * q;
}
inline double loss_rho(Loss loss, double a) {
  if (loss == Loss::huber) return a <= kHuberK ? 0.5 * a * a : kHuberK * (a - 0.5 * kHuberK);
  constexpr double kCap = kTukeyC * kTukeyC / 6.0;
  if (a >= kTukeyC) return kCap;
  const double q = 1.0 - (a / kTukeyC) * (a / kTukeyC);
  return kCap * (1.0 - q * q * q);
}

// 1.4826·median|r|, floored. `scratch` is reused between calls (no allocation per step).
inline double robust_scale(const std::vector<double>& r, std::vector<double>& scratch) {
  scratch.resize(r.size());
  for (std::size_t i = 0; i < r.size(); ++i) scratch[i] = std::fabs(r[i]);
  auto mid = scratch.begin() + scratch.size() / 2;
  std::nth_element(scratch.begin(), mid, scratch.end());
  return std::max(kMadToSigma * *mid, kMinRobustScale);
}

// Residuals and gradients of every subsample point at one θ (rows of the Jacobian, stored two
// samples per SIMD lane pair as NormalSums::add takes them).
template <int P>
struct Rows {
  std::vector<double> r;
  std::vector<Pair> g;  // ⌈n/2⌉ × P: samples 2j and 2j + 1 in the lanes of g[j·P .. j·P + P)
  bool valid = false;
};

template <int P>
void rows_at(const std::vector<Vector3d>& ys, const VecP<P>& t, Rows<P>& rows) {
  const Geometry<P> geo = geometry<P>(t);
  rows.valid = geo.valid;
  if (!geo.valid) return;
  const std::size_t n = ys.size();
  rows.r.resize(n);
  rows.g.resize((n + 1) / 2 * P);
  for (std::size_t i = 0; i < n; i += 2) {
    const Vector3d& a = ys[i];
    const Vector3d& b = i + 1 < n ? ys[i + 1] : ys[i];
    const Pair y[3] = {{a[0], b[0]}, {a[1], b[1]}, {a[2], b[2]}};
    Pair r;
    Pair* g = &rows.g[i / 2 * P];
    const Pair norm = residual_and_gradient<P>(geo, y, r, g);
    for (int lane = 0; lane < 2; ++lane)  // on the centre (or the odd tail's copy): no pull
      if (!(norm[lane] > kTinyNorm) || i + lane >= n) zero_lane<P>(lane, r, g);
    rows.r[i] = r[0];
    if (i + 1 < n) rows.r[i + 1] = r[1];
  }
}

template <int P>
double robust_objective(Loss loss, const Rows<P>& rows, double scale) {
  if (!rows.valid) return std::numeric_limits<double>::infinity();
  double phi = 0.0;
  for (const double r : rows.r) phi += loss_rho(loss, std::fabs(r) / scale);
  return phi;
}

// One stage from `t` (updated in place). Returns the final robust scale; `weights_out`, when
// given, receives the loss weights of every subsample point at the solution.
template <int P>
double robust_stage(const std::vector<Vector3d>& ys, VecP<P>& t, Loss loss, LmStats& stats,
                    std::vector<double>* weights_out = nullptr) {
  const double tolerance = loss == Loss::huber ? kHuberSigmaTolerance : kTukeySigmaTolerance;
  Rows<P> cur, trial_rows;
  std::vector<double> scratch;
  rows_at<P>(ys, t, cur);
  stats.converged = false;
  if (!cur.valid) return 1.0;
  double lambda = kInitialDamping;
  double scale = robust_scale(cur.r, scratch);
  for (int step_no = 0; step_no < kMaxRobustSteps && !stats.converged; ++step_no) {
    ++stats.iterations;
    NormalSums<P> nrm;
    nrm.valid = true;
    double phi = 0.0;
    const std::size_t n = ys.size();
    for (std::size_t i = 0; i < n; i += 2) {
      Pair r = {cur.r[i], 0.0}, w = {0.0, 0.0};
      if (i + 1 < n) r[1] = cur.r[i + 1];
      for (int lane = 0; lane < 1 + int(i + 1 < n); ++lane) {
        const double a = std::fabs(r[lane]) / scale;
        phi += loss_rho(loss, a);
        w[lane] = loss_weight(loss, a);
      }
      nrm.add(&cur.g[i / 2 * P], r, w);
    }
    for (;;) {
      VecP<P> step;
      if (solve_damped<P>(nrm, lambda, step)) {
        rows_at<P>(ys, VecP<P>(t + step), trial_rows);
        if (robust_objective<P>(loss, trial_rows, scale) < phi) {
          stats.converged = mahalanobis_length<P>(nrm, step) <= tolerance ||
                            step.norm() <= kStepTolerance * (t.norm() + kStepTolerance);
          t += step;
          std::swap(cur, trial_rows);
          lambda = std::max(lambda / 10.0, 1e-12);
          break;
        }
      }
      lambda *= 10.0;
      if (lambda > kMaxDamping) {  // no step lowers Φ: at its minimum within rounding
        stats.converged = true;
        break;
      }
    }
    scale = robust_scale(cur.r, scratch);
  }
  if (weights_out) {
    weights_out->resize(ys.size());
    for (std::size_t i = 0; i < ys.size(); ++i)
      (*weights_out)[i] = loss_weight(loss, std::fabs(cur.r[i]) / scale);
  }
  return scale;
}

}  // namespace magcal::detail
