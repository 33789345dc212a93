// thermal.cpp — the temperature model of the hard-iron offset. The model, the order rule, the
// extrapolation rule and the compensation are explained in magcal/thermal.hpp; this file follows
// it step by step. Eigen for the (order+1)² normal equations (at most 4×4).
#include "magcal/thermal.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <numbers>
#include <string>

namespace magcal {
namespace {

using Eigen::MatrixXd;
using Eigen::VectorXd;

// Smallest total variance per axis: keeps the weights finite when τ and a formal variance are 0.
constexpr double kMinVariance = 1e-18;

const char* const kOrderNames[] = {"constant", "linear", "quadratic", "cubic"};

// One calibration in the fit: temperature, offset and its formal variance per axis.
struct Observation {
  double temperature_c = 0.0;
  Vec3 offset{};
  Vec3 variance{};
};

// Formal variance per axis of a point: its covariance's diagonal when given, else offset_std²;
// non-finite values count as 0 (left to τ).
Vec3 formal_variance(const DriftPoint& p) {
  Vec3 v{};
  for (int a = 0; a < 3; ++a) {
    const double from_cov = p.offset_cov[a][a];
    const double from_std = p.offset_std[a] * p.offset_std[a];
    const double chosen = std::isfinite(from_cov) && from_cov > 0.0 ? from_cov : from_std;
    v[a] = std::isfinite(chosen) && chosen > 0.0 ? chosen : 0.0;
  }
  return v;
}

bool usable(const DriftPoint& p) {
  if (!p.temperature_c || !std::isfinite(*p.temperature_c)) return false;
  return std::all_of(p.offset.begin(), p.offset.end(), [](double v) { return std::isfinite(v); });
}

// Number of distinct temperature levels: sorted, a new level starts more than the resolution above
// the previous level's first temperature.
int distinct_levels(std::vector<double> temps) {
  std::sort(temps.begin(), temps.end());
  int levels = 0;
  double level_start = -std::numeric_limits<double>::infinity();
  for (double t : temps)
    if (t - level_start > kTemperatureResolutionC) {
      ++levels;
      level_start = t;
    }
  return levels;
}

// The span-and-count rule for order p ≥ 1 (order 0 needs two calibrations for a residual).
bool order_allowed(int p, std::size_t n, int levels, double span) {
  if (p == 0) return n >= 2;
  return n >= static_cast<std::size_t>(kCalibrationsPerCoefficient * (p + 1)) && levels >= p + 2 &&
         span >= p * kSpanPerOrderC;
}

std::string format(const char* fmt, double a, double b = 0.0, double c = 0.0) {
  char buf[200];
  std::snprintf(buf, sizeof buf, fmt, a, b, c);
  return buf;
}

// Why order p is not tried, in words.
std::string untried_text(int p) {
  return std::string(kOrderNames[p]) +
         format(" not tried: it needs %.0f calibrations at %.0f temperatures over ",
                1.0 * kCalibrationsPerCoefficient * (p + 1), p + 2.0) +
         format(
             "%.0f \xC2\xB0"
             "C",
             p * kSpanPerOrderC);
}

// The fit of one order on scaled temperatures x = (T − T₀)/h.
struct OrderFit {
  ScatterEstimate scatter;
  std::array<VectorXd, 3> beta;  // scaled coefficients per axis
  std::array<MatrixXd, 3> cov;
  Vec3 residual_rms{};
  double bic = 0.0;
};

MatrixXd design(const std::vector<double>& x, int p) {
  MatrixXd X(static_cast<Eigen::Index>(x.size()), p + 1);
  for (std::size_t i = 0; i < x.size(); ++i) {
    double power = 1.0;
    for (int k = 0; k <= p; ++k, power *= x[i]) X(static_cast<Eigen::Index>(i), k) = power;
  }
  return X;
}

// Steps 1–3 of the header for order p.
OrderFit fit_order(const std::vector<Observation>& obs, const std::vector<double>& x, int p,
                   double prior_tau) {
  const auto n = static_cast<Eigen::Index>(obs.size());
  const MatrixXd X = design(x, p);
  // 1. OLS residuals and leverages Hᵢᵢ = xᵢᵀ(XᵀX)⁻¹xᵢ (never the n×n hat matrix: a window may
  //    hold a thousand calibrations); the moment estimate of τ² pooled over the axes.
  const Eigen::LDLT<MatrixXd> normal(X.transpose() * X);
  const MatrixXd inverse = normal.solve(MatrixXd::Identity(p + 1, p + 1));
  const VectorXd leverage = (X * inverse).cwiseProduct(X).rowwise().sum();
  double excess = 0.0;
  for (int a = 0; a < 3; ++a) {
    VectorXd y(n);
    for (Eigen::Index i = 0; i < n; ++i) y(i) = obs[static_cast<std::size_t>(i)].offset[a];
    const VectorXd r = y - X * normal.solve(X.transpose() * y);
    excess += r.squaredNorm();
    for (Eigen::Index i = 0; i < n; ++i)
      excess -= obs[static_cast<std::size_t>(i)].variance[a] * (1.0 - leverage(i));
  }
  const double dof = 3.0 * static_cast<double>(n - p - 1);
  OrderFit f;
  f.scatter = blend_scatter(prior_tau, kPriorScatterDof, excess / dof, dof);
  const double tau2 = f.scatter.tau * f.scatter.tau;
  // 2. WLS per axis with the total variance; 3. the Gaussian likelihood at the estimates.
  double minus2loglik = 0.0;
  for (int a = 0; a < 3; ++a) {
    VectorXd y(n), w(n);
    for (Eigen::Index i = 0; i < n; ++i) {
      const Observation& o = obs[static_cast<std::size_t>(i)];
      y(i) = o.offset[a];
      w(i) = 1.0 / std::max(tau2 + o.variance[a], kMinVariance);
    }
    const MatrixXd m = X.transpose() * w.asDiagonal() * X;
    f.cov[a] = m.ldlt().solve(MatrixXd::Identity(p + 1, p + 1));
    f.beta[a] = f.cov[a] * (X.transpose() * w.asDiagonal() * y);
    const VectorXd r = y - X * f.beta[a];
    f.residual_rms[a] = std::sqrt(r.squaredNorm() / static_cast<double>(n));
    for (Eigen::Index i = 0; i < n; ++i)
      minus2loglik += std::log(2.0 * std::numbers::pi / w(i)) + w(i) * r(i) * r(i);
  }
  const double params = 3.0 * (p + 1) + 1.0;
  f.bic = minus2loglik + params * std::log(3.0 * static_cast<double>(n));
  return f;
}

// Coefficients per °Cᵏ from the scaled fit: β_k = γ_k / hᵏ, C_kl = C^γ_kl / (hᵏ hˡ).
void store(const OrderFit& f, int p, double h, ThermalModel& m) {
  m.order = p;
  m.coefficients.assign(static_cast<std::size_t>(p + 1), Vec3{});
  m.coefficients_std.assign(static_cast<std::size_t>(p + 1), Vec3{});
  for (int a = 0; a < 3; ++a) {
    auto& cov = m.coefficient_cov[a];
    cov.assign(static_cast<std::size_t>((p + 1) * (p + 1)), 0.0);
    for (int k = 0; k <= p; ++k) {
      const double hk = std::pow(h, k);
      m.coefficients[k][a] = f.beta[a](k) / hk;
      for (int l = 0; l <= p; ++l)
        cov[static_cast<std::size_t>(k * (p + 1) + l)] = f.cov[a](k, l) / (hk * std::pow(h, l));
      m.coefficients_std[k][a] =
          std::sqrt(std::max(cov[static_cast<std::size_t>(k * (p + 2))], 0.0));
    }
  }
  m.residual_rms = f.residual_rms;
  m.scatter = f.scatter;
}

// (T − T₀)ᵏ for k = 0..order.
std::vector<double> basis(const ThermalModel& m, double t) {
  std::vector<double> b(static_cast<std::size_t>(m.order + 1));
  double power = 1.0;
  for (auto& v : b) {
    v = power;
    power *= t - m.reference_c;
  }
  return b;
}

double quadratic(const std::vector<double>& cov, const std::vector<double>& g) {
  const std::size_t k = g.size();
  double s = 0.0;
  for (std::size_t i = 0; i < k; ++i)
    for (std::size_t j = 0; j < k; ++j) s += g[i] * cov[i * k + j] * g[j];
  return std::max(s, 0.0);
}

// Factor from the model's unit to `to` (both physical, or both counts).
double unit_factor(Unit from, Unit to) {
  if (from == to || from == Unit::counts || to == Unit::counts) return 1.0;
  return *microtesla_per_unit(from) / *microtesla_per_unit(to);
}

double square(double v) { return v * v; }

double margin_c(const ThermalModel& m) {
  return kExtrapolationMarginFraction * (m.range_c[1] - m.range_c[0]);
}

}  // namespace

namespace {

// The calibrations of `series` that have a temperature; counts the others in `m`.
std::vector<Observation> observations(const UnitSeries& series, ThermalModel& m) {
  std::vector<Observation> obs;
  for (const DriftPoint& p : series.points) {
    if (usable(p))
      obs.push_back({*p.temperature_c, p.offset, formal_variance(p)});
    else
      ++m.without_temperature;
  }
  return obs;
}

std::string not_identified_text(std::size_t n, double span, int levels) {
  return format("%.0f calibrations with a temperature over %.1f", double(n), span) +
         format(
             " \xC2\xB0"
             "C at %.0f distinct temperatures: a model needs at least %.0f",
             double(levels), 2.0 * kCalibrationsPerCoefficient) +
         format(
             " over %.0f \xC2\xB0"
             "C at 3 temperatures",
             kSpanPerOrderC);
}

// "quadratic by the lowest BIC over 15 calibrations at 5.0–45.0 °C (BIC by order: 0: …)".
std::string chosen_text(const ThermalModel& m, const std::string& untried) {
  std::string bics;
  for (int p = 0; p <= kMaxThermalOrder; ++p) {
    const double bic = m.bic[static_cast<std::size_t>(p)];
    if (std::isfinite(bic)) bics += format(bics.empty() ? "%.0f: %.1f" : ", %.0f: %.1f", p, bic);
  }
  return std::string(kOrderNames[m.order]) + " by the lowest BIC over " +
         format("%.0f calibrations at %.1f\xE2\x80\x93", double(m.calibrations), m.range_c[0]) +
         format(
             "%.1f \xC2\xB0"
             "C (BIC by order: ",
             m.range_c[1]) +
         bics + ")" + untried;
}

}  // namespace

ThermalModel fit_thermal(std::span<const DriftPoint> oldest_first) {
  ThermalModel m;
  const UnitSeries series = one_unit_series(oldest_first);
  m.unit = series.unit;
  m.left_out_units = series.left_out();
  m.bic.assign(kMaxThermalOrder + 1, std::numeric_limits<double>::quiet_NaN());
  const std::vector<Observation> obs = observations(series, m);
  m.calibrations = obs.size();
  if (obs.empty()) {
    m.reason = "no calibration with a temperature";
    return m;
  }
  std::vector<double> temps;
  for (const Observation& o : obs) temps.push_back(o.temperature_c);
  m.range_c = {*std::min_element(temps.begin(), temps.end()),
               *std::max_element(temps.begin(), temps.end())};
  m.reference_c = 0.5 * (m.range_c[0] + m.range_c[1]);
  const double span = m.range_c[1] - m.range_c[0];
  const int levels = distinct_levels(temps);
  const std::size_t n = obs.size();
  if (!order_allowed(1, n, levels, span)) {
    m.reason = not_identified_text(n, span, levels);
    return m;
  }
  // Every allowed order on T scaled to [−1, 1]; the lowest BIC wins.
  const double h = span / 2.0;
  std::vector<double> x;
  for (double t : temps) x.push_back((t - m.reference_c) / h);
  const double prior_tau = kPriorScatterFraction * series_field_scale(series.points);
  int best = -1;
  OrderFit best_fit;
  std::string untried;
  for (int p = 0; p <= kMaxThermalOrder; ++p) {
    if (!order_allowed(p, n, levels, span)) {
      untried += "; " + untried_text(p);
      continue;
    }
    OrderFit f = fit_order(obs, x, p, prior_tau);
    m.bic[static_cast<std::size_t>(p)] = f.bic;
    if (best < 0 || f.bic < best_fit.bic) {
      best = p;
      best_fit = std::move(f);
    }
  }
  m.identified = true;
  store(best_fit, best, h, m);
  m.reason = chosen_text(m, untried);
  return m;
}

ThermalRange thermal_range(const ThermalModel& m, double t) {
  if (!std::isfinite(t)) return ThermalRange::outside;
  if (t >= m.range_c[0] && t <= m.range_c[1]) return ThermalRange::inside;
  const double margin = margin_c(m);
  if (t >= m.range_c[0] - margin && t <= m.range_c[1] + margin) return ThermalRange::margin;
  return ThermalRange::outside;
}

Vec3 thermal_change_from_reference(const ThermalModel& m, double t) {
  Vec3 change{};
  const std::vector<double> b = basis(m, t);
  for (int a = 0; a < 3; ++a)
    for (std::size_t k = 1; k < b.size(); ++k) change[a] += m.coefficients[k][a] * b[k];
  return change;
}

std::optional<ThermalOffset> thermal_offset(const ThermalModel& m, double t) {
  if (!m.identified) return std::nullopt;
  const ThermalRange range = thermal_range(m, t);
  if (range == ThermalRange::outside) return std::nullopt;
  ThermalOffset out;
  out.temperature_c = t;
  out.extrapolated = range == ThermalRange::margin;
  const std::vector<double> b = basis(m, t);
  for (int a = 0; a < 3; ++a) {
    for (std::size_t k = 0; k < b.size(); ++k) out.offset[a] += m.coefficients[k][a] * b[k];
    out.offset_std[a] = std::sqrt(quadratic(m.coefficient_cov[a], b));
  }
  return out;
}

Vec3 thermal_change_std(const ThermalModel& m, double from_c, double to_c) {
  const std::vector<double> at_to = basis(m, to_c), at_from = basis(m, from_c);
  std::vector<double> g(at_to.size());
  for (std::size_t i = 1; i < g.size(); ++i) g[i] = at_to[i] - at_from[i];
  Vec3 out{};
  for (int a = 0; a < 3; ++a) out[a] = std::sqrt(quadratic(m.coefficient_cov[a], g));
  return out;
}

ThermalResult compensate(const ThermalModel& m, const DriftPoint& cal, double t) {
  using Code = ThermalRefusalCode;
  if (!m.identified) return ThermalRefusal{Code::not_identified, "no thermal model: " + m.reason};
  if (!comparable_units(cal.unit, m.unit))
    return ThermalRefusal{Code::unit_mismatch,
                          "the calibration is in " + std::string(to_string(cal.unit)) +
                              " and the thermal model in " + std::string(to_string(m.unit))};
  if (!std::isfinite(t))
    return ThermalRefusal{Code::invalid_temperature, "temperature_c must be a finite number"};
  if (!cal.temperature_c || !std::isfinite(*cal.temperature_c))
    return ThermalRefusal{Code::no_temperature,
                          "the calibration has no temperature to compensate from"};
  const double t_cal = *cal.temperature_c;
  for (double v : {t, t_cal}) {
    if (thermal_range(m, v) != ThermalRange::outside) continue;
    return ThermalRefusal{Code::outside_range,
                          format("%.1f \xC2\xB0"
                                 "C is outside the calibrated range %.1f\xE2\x80\x93",
                                 v, m.range_c[0]) +
                              format("%.1f \xC2\xB0"
                                     "C widened by its margin of %.1f \xC2\xB0"
                                     "C",
                                     m.range_c[1], margin_c(m))};
  }
  const double k = unit_factor(m.unit, cal.unit);
  const Vec3 formal = formal_variance(cal);
  const Vec3 cal_change = thermal_change_from_reference(m, t_cal);
  const Vec3 target_change = thermal_change_from_reference(m, t);
  const Vec3 change_std = thermal_change_std(m, t_cal, t);
  const double tau = m.scatter.tau * k;
  ThermalCompensation out;
  out.temperature_c = t;
  out.extrapolated = thermal_range(m, t) == ThermalRange::margin ||
                     thermal_range(m, t_cal) == ThermalRange::margin;
  for (int a = 0; a < 3; ++a) {
    out.offset_at_reference[a] = cal.offset[a] - k * cal_change[a];
    out.offset[a] = out.offset_at_reference[a] + k * target_change[a];
    out.offset_std[a] = std::sqrt(formal[a] + tau * tau + square(k * change_std[a]));
  }
  return out;
}

}  // namespace magcal
