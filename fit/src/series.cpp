// series.cpp — a device's calibrations as one series: conversion to one unit, the scatter prior
// blend and the series' scale. The model and the prior's derivation are in magcal/series.hpp.
#include "magcal/series.hpp"

#include <algorithm>
#include <cassert>
#include <cmath>

namespace magcal {
namespace {

double median_of(std::vector<double> v) {
  if (v.empty()) return 0.0;
  const std::size_t mid = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(mid), v.end());
  const double upper = v[mid];
  if (v.size() % 2 == 1) return upper;
  const double lower = *std::max_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(mid));
  return 0.5 * (lower + upper);
}

}  // namespace

DriftPoint drift_point(const Calibration& c, int64_t time_us, std::optional<double> temperature_c,
                       int64_t batch_id) {
  DriftPoint p;
  p.time_us = time_us;
  p.batch_id = batch_id;
  p.unit = c.unit;
  p.offset = c.offset;
  p.radii = c.radii;
  p.field_strength = c.field_strength;
  p.rmse = c.rmse;
  p.temperature_c = temperature_c;
  p.offset_std = c.uncertainty.offset_std;
  p.radii_std = c.uncertainty.radii_std;
  p.field_std = c.uncertainty.field_std;
  p.offset_cov = c.uncertainty.offset_cov;
  p.alignment = c.alignment_summary;
  return p;
}

bool comparable_units(Unit a, Unit b) { return (a == Unit::counts) == (b == Unit::counts); }

DriftPoint converted(const DriftPoint& p, Unit to) {
  assert(comparable_units(p.unit, to));
  if (p.unit == to || !comparable_units(p.unit, to)) return p;
  // Both physical: the factor from p.unit to µT over the factor from `to` to µT.
  const double k = *microtesla_per_unit(p.unit) / *microtesla_per_unit(to);
  DriftPoint q = p;
  q.unit = to;
  for (int i = 0; i < 3; ++i) {
    q.offset[i] *= k;
    q.radii[i] *= k;
    q.offset_std[i] *= k;
    q.radii_std[i] *= k;
    for (int j = 0; j < 3; ++j) q.offset_cov[i][j] *= k * k;
  }
  q.field_strength *= k;
  q.field_std *= k;
  q.rmse *= k;
  return q;
}

UnitSeries one_unit_series(std::span<const DriftPoint> pts) {
  UnitSeries s;
  if (pts.empty()) return s;
  s.unit = pts.back().unit;
  s.points.reserve(pts.size());
  for (const DriftPoint& p : pts) {
    if (comparable_units(p.unit, s.unit))
      s.points.push_back(converted(p, s.unit));
    else
      s.left_out_batch_ids.push_back(p.batch_id);
  }
  return s;
}

ScatterEstimate blend_scatter(double prior_tau, double prior_dof, double history_tau_squared,
                              double history_dof) {
  ScatterEstimate e;
  e.prior_tau = std::isfinite(prior_tau) && prior_tau > 0.0 ? prior_tau : 0.0;
  e.prior_dof = std::isfinite(prior_dof) && prior_dof > 0.0 ? prior_dof : 0.0;
  const bool history =
      std::isfinite(history_tau_squared) && std::isfinite(history_dof) && history_dof > 0.0;
  const double h2 = history ? std::max(history_tau_squared, 0.0) : 0.0;
  e.history_dof = history ? history_dof : 0.0;
  if (history) e.history_tau = std::sqrt(h2);
  e.dof = e.prior_dof + e.history_dof;
  const double tau2 =
      e.dof > 0.0 ? (e.prior_dof * e.prior_tau * e.prior_tau + e.history_dof * h2) / e.dof : 0.0;
  e.tau = std::sqrt(tau2);
  return e;
}

double series_field_scale(std::span<const DriftPoint> points) {
  std::vector<double> fields, radii;
  for (const DriftPoint& p : points) {
    if (std::isfinite(p.field_strength) && p.field_strength > 0.0)
      fields.push_back(p.field_strength);
    if (std::isfinite(p.radii[0]) && p.radii[0] > 0.0) radii.push_back(p.radii[0]);
  }
  if (!fields.empty()) return median_of(std::move(fields));
  return median_of(std::move(radii));
}

}  // namespace magcal
