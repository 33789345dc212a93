// distributions.cpp — χ² and F distribution functions; the method is in distributions.hpp.
#include "distributions.hpp"

#include <cassert>
#include <cmath>
#include <numbers>

namespace magcal::detail {
namespace {

// Iteration cap and relative accuracy of the continued fractions and the series.
constexpr int kMaxTerms = 500;
constexpr double kEpsilon = 1e-15;
// Lentz's method replaces exact zeros by this to avoid dividing by them.
constexpr double kTiny = 1e-300;
// Beyond this many denominator degrees of freedom F(d1, d2)·d1 is χ²_{d1} to better than 1e-5.
constexpr double kChi2LimitDof = 1e7;
// Quantile search: at most this many steps, stopping once a step (or the bracket) is below
// kQuantileTolerance of the answer — far finer than any threshold needs.
constexpr int kMaxSteps = 200;
constexpr double kQuantileTolerance = 1e-12;

double clamp_tiny(double v) { return std::abs(v) < kTiny ? kTiny : v; }

// Continued fraction of I_x(a, b) (without its prefactor), modified Lentz.
double beta_fraction(double a, double b, double x) {
  const double qab = a + b, qap = a + 1.0, qam = a - 1.0;
  double c = 1.0;
  double d = 1.0 / clamp_tiny(1.0 - qab * x / qap);
  double h = d;
  for (int m = 1; m <= kMaxTerms; ++m) {
    const double m2 = 2.0 * m;
    double aa = m * (b - m) * x / ((qam + m2) * (a + m2));
    d = 1.0 / clamp_tiny(1.0 + aa * d);
    c = clamp_tiny(1.0 + aa / c);
    h *= d * c;
    aa = -(a + m) * (qab + m) * x / ((a + m2) * (qap + m2));
    d = 1.0 / clamp_tiny(1.0 + aa * d);
    c = clamp_tiny(1.0 + aa / c);
    const double delta = d * c;
    h *= delta;
    if (std::abs(delta - 1.0) < kEpsilon) break;
  }
  return h;
}

// P(a, x) by its series, for x < a + 1.
double gamma_series(double a, double x) {
  double term = 1.0 / a, sum = term;
  for (int n = 1; n <= kMaxTerms; ++n) {
    term *= x / (a + n);
    sum += term;
    if (std::abs(term) < std::abs(sum) * kEpsilon) break;
  }
  return sum * std::exp(-x + a * std::log(x) - log_gamma(a));
}

// Q(a, x) = 1 − P(a, x) by its continued fraction, for x ≥ a + 1.
double gamma_fraction(double a, double x) {
  double b = x + 1.0 - a;
  double c = 1.0 / kTiny;
  double d = 1.0 / b;
  double h = d;
  for (int i = 1; i <= kMaxTerms; ++i) {
    const double an = -i * (i - a);
    b += 2.0;
    d = 1.0 / clamp_tiny(an * d + b);
    c = clamp_tiny(b + an / c);
    const double delta = d * c;
    h *= delta;
    if (std::abs(delta - 1.0) < kEpsilon) break;
  }
  return std::exp(-x + a * std::log(x) - log_gamma(a)) * h;
}

// The x in [0, ∞) with cdf(x) = p, cdf continuous and increasing with density pdf: Newton steps
// from inside a bracket that grows until it holds the answer, a bisection whenever a step would
// leave the bracket. Converges in ≈ 6 CDF evaluations where bisection alone needs ≈ 45.
template <class Cdf, class Pdf>
double invert(double p, Cdf cdf, Pdf pdf) {
  double lo = 0.0, hi = 1.0;
  while (cdf(hi) < p && hi < 1e300) {
    lo = hi;
    hi *= 2.0;
  }
  double x = 0.5 * (lo + hi);
  for (int i = 0; i < kMaxSteps; ++i) {
    const double c = cdf(x);
    (c < p ? lo : hi) = x;
    const double density = pdf(x);
    const double newton = density > 0.0 ? x - (c - p) / density : -1.0;
    const double next = newton > lo && newton < hi ? newton : 0.5 * (lo + hi);
    const bool done = std::abs(next - x) <= kQuantileTolerance * next;
    x = next;
    if (done || hi - lo <= kQuantileTolerance * hi) break;
  }
  return x;
}

}  // namespace

double log_gamma(double x) {
  assert(x > 0.0);
  if (x < 0.5) return log_gamma(x + 1.0) - std::log(x);  // Γ(x) = Γ(x + 1)/x
  static constexpr double kLanczos[] = {
      0.99999999999980993,  676.5203681218851,     -1259.1392167224028,
      771.32342877765313,   -176.61502916214059,   12.507343278686905,
      -0.13857109526572012, 9.9843695780195716e-6, 1.5056327351493116e-7};
  constexpr double g = 7.0;
  const double z = x - 1.0;
  double sum = kLanczos[0];
  for (int i = 1; i < 9; ++i) sum += kLanczos[i] / (z + i);
  const double t = z + g + 0.5;
  return 0.5 * std::log(2.0 * std::numbers::pi) + (z + 0.5) * std::log(t) - t + std::log(sum);
}

// I_x(a, b) given ln(Γ(a + b)/(Γ(a)Γ(b))), which a quantile search computes once.
static double incomplete_beta(double a, double b, double x, double log_norm) {
  if (x <= 0.0) return 0.0;
  if (x >= 1.0) return 1.0;
  const double front = std::exp(log_norm + a * std::log(x) + b * std::log1p(-x));
  if (x < (a + 1.0) / (a + b + 2.0)) return front * beta_fraction(a, b, x) / a;
  return 1.0 - front * beta_fraction(b, a, 1.0 - x) / b;
}

static double log_beta_inverse(double a, double b) {
  return log_gamma(a + b) - log_gamma(a) - log_gamma(b);
}

double incomplete_beta(double a, double b, double x) {
  assert(a > 0.0 && b > 0.0);
  return incomplete_beta(a, b, x, log_beta_inverse(a, b));
}

double chi2_cdf(double x, double k) {
  assert(k > 0.0);
  if (x <= 0.0) return 0.0;
  const double a = 0.5 * k, half = 0.5 * x;
  return half < a + 1.0 ? gamma_series(a, half) : 1.0 - gamma_fraction(a, half);
}

double f_cdf(double x, double d1, double d2) {
  assert(d1 > 0.0 && d2 > 0.0);
  if (x <= 0.0) return 0.0;
  if (d2 > kChi2LimitDof) return chi2_cdf(d1 * x, d1);
  return incomplete_beta(0.5 * d1, 0.5 * d2, d1 * x / (d1 * x + d2));
}

double chi2_quantile(double p, double k) {
  assert(p > 0.0 && p < 1.0 && k > 0.0);
  const double a = 0.5 * k, norm = -a * std::log(2.0) - log_gamma(a);
  return invert(
      p, [k](double x) { return chi2_cdf(x, k); },
      [=](double x) { return x > 0.0 ? std::exp(norm + (a - 1.0) * std::log(x) - 0.5 * x) : 0.0; });
}

double f_quantile(double p, double d1, double d2) {
  assert(p > 0.0 && p < 1.0 && d1 > 0.0 && d2 > 0.0);
  if (d2 > kChi2LimitDof) return chi2_quantile(p, d1) / d1;
  // With y = d1·x/(d1·x + d2): CDF = I_y(a, b), density = y^(a−1)(1 − y)^(b−1)/B(a, b)·dy/dx.
  const double a = 0.5 * d1, b = 0.5 * d2, lbi = log_beta_inverse(a, b);
  return invert(
      p, [=](double x) { return incomplete_beta(a, b, d1 * x / (d1 * x + d2), lbi); },
      [=](double x) {
        if (!(x > 0.0)) return 0.0;
        const double y = d1 * x / (d1 * x + d2), dy = d1 * d2 / ((d1 * x + d2) * (d1 * x + d2));
        return std::exp(lbi + (a - 1.0) * std::log(y) + (b - 1.0) * std::log1p(-y)) * dy;
      });
}

}  // namespace magcal::detail
