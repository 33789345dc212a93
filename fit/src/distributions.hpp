// distributions.hpp — the few distribution functions the drift and thermal analyses need:
// quantiles of χ² and of Fisher's F. Private to fit/.
//
// Implementation: the regularized incomplete beta function I_x(a, b) by its continued fraction
// (modified Lentz; converges quickly for x < (a + 1)/(a + b + 2), the symmetry
// I_x(a, b) = 1 − I_{1−x}(b, a) covers the rest), the regularized lower gamma function P(a, x) by
// its series (x < a + 1) or continued fraction, and ln Γ by the Lanczos approximation (g = 7,
// 9 terms, ≈ 1e-15 relative) — written here because std::lgamma writes the global `signgam`, a
// data race in a multi-threaded server. Quantiles invert the CDF by Newton steps with the
// density, safeguarded by bisection inside a bracket that grows until it holds the answer:
// unconditionally convergent, ≈ 6 CDF evaluations.
#pragma once

namespace magcal::detail {

// ln Γ(x) for x > 0.
double log_gamma(double x);
// Regularized incomplete beta I_x(a, b) for a, b > 0, x in [0, 1].
double incomplete_beta(double a, double b, double x);
// CDF of χ² with k > 0 degrees of freedom.
double chi2_cdf(double x, double k);
// CDF of F(d1, d2), d1, d2 > 0.
double f_cdf(double x, double d1, double d2);
// Quantiles: the x with CDF(x) = p, p in (0, 1).
double chi2_quantile(double p, double k);
double f_quantile(double p, double d1, double d2);

}  // namespace magcal::detail
