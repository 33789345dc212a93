// Offset vs temperature (uPlot), one chart per axis: each accepted calibration that has a
// temperature as a point, the device's thermal model m(T) = Σₖ bₖ (T − T₀)ᵏ as a line over its
// calibrated range plus the extrapolation margin, and the model's ±1σ band √(gᵀCg), g = [(T − T₀)ᵏ]
// and C that axis's coefficient covariance (GET …/thermal: coefficient_cov). The band is the
// uncertainty of the sensor's mean offset at T; single calibrations scatter about it by the
// session repeatability too (given in the caption).
import uPlot from 'uplot';
import { h } from '../dom';
import { num, unitLabel } from '../format';
import type { DriftPoint, Thermal } from '../types';

const AXES = [
  { name: 'x', colour: '#2563eb', fill: 'rgba(37, 99, 235, 0.15)' },
  { name: 'y', colour: '#ea580c', fill: 'rgba(234, 88, 12, 0.15)' },
  { name: 'z', colour: '#16a34a', fill: 'rgba(22, 163, 74, 0.15)' },
];
const CHART_HEIGHT = 200;
// Points of the model curve across the plotted range: smooth for a cubic at any chart width.
const CURVE_POINTS = 60;
// The margin beyond range_c the server still compensates to (flagged extrapolated), as a
// fraction of the span: the curve is drawn that far (fit/include/magcal/thermal.hpp).
const EXTRAPOLATION_MARGIN_FRACTION = 0.1;

type Column = (number | null)[];

function basis(model: Thermal, t: number): number[] {
  const out: number[] = [];
  for (let k = 0; k <= model.order; k++) out.push(Math.pow(t - model.reference_c, k));
  return out;
}

// m(T) and its 1σ on one axis.
export function modelAt(model: Thermal, axis: number, t: number): { mean: number; std: number } {
  const g = basis(model, t);
  const mean = g.reduce((sum, gk, k) => sum + gk * (model.coefficients[k]?.[axis] ?? 0), 0);
  const cov = model.coefficient_cov?.[axis];
  const n = g.length;
  let variance = 0;
  if (cov && cov.length === n * n) {
    for (let i = 0; i < n; i++) for (let j = 0; j < n; j++) variance += g[i] * cov[i * n + j] * g[j];
  } else {
    // Without the covariance: the coefficients' own 1σ as if independent.
    g.forEach((gk, k) => { variance += Math.pow(gk * (model.coefficients_std[k]?.[axis] ?? 0), 2); });
  }
  return { mean, std: Math.sqrt(Math.max(variance, 0)) };
}

function axisChart(model: Thermal, points: DriftPoint[], axis: number, unit: string): HTMLElement {
  const [lo, hi] = model.range_c;
  const margin = (hi - lo) * EXTRAPOLATION_MARGIN_FRACTION;
  const grid: number[] = [];
  for (let i = 0; i < CURVE_POINTS; i++) grid.push(lo - margin + ((hi - lo + 2 * margin) * i) / (CURVE_POINTS - 1));
  const measured = points.filter((p) => typeof p.temperature_c === 'number');
  // One x column for all series (uPlot's aligned data): the grid and the calibration temperatures.
  const rows = [
    ...grid.map((t) => ({ t, point: null as number | null })),
    ...measured.map((p) => ({ t: p.temperature_c as number, point: p.offset[axis] })),
  ].sort((a, b) => a.t - b.t);
  const curve = rows.map((r) => modelAt(model, axis, r.t));
  const data: Column[] = [rows.map((r) => r.t), rows.map((r) => r.point),
    curve.map((c) => c.mean), curve.map((c) => c.mean + c.std), curve.map((c) => c.mean - c.std)];
  const colour = AXES[axis];
  const series: uPlot.Series[] = [{},
    { label: 'calibrations', stroke: colour.colour, width: 0, paths: () => null,
      points: { show: true, size: 7, fill: colour.colour } },
    { label: 'model', stroke: colour.colour, width: 2, spanGaps: true, points: { show: false } },
    { label: '+1σ', stroke: colour.fill, width: 1, spanGaps: true, points: { show: false } },
    { label: '−1σ', stroke: colour.fill, width: 1, spanGaps: true, points: { show: false } }];
  const bands: uPlot.Band[] = [{ series: [3, 4], fill: colour.fill }];
  const title = `Offset ${colour.name} vs temperature`;
  const holder = h('div', { class: 'chart', role: 'img', 'data-testid': `thermal-${colour.name}`,
    'aria-label': `${title}: ${measured.length} calibrations and the order ${model.order} model with its ±1σ band` });
  let plot: uPlot | null = null;
  new ResizeObserver(() => {
    const width = Math.floor(holder.getBoundingClientRect().width);
    if (width === 0) return;
    if (plot) { plot.setSize({ width, height: CHART_HEIGHT }); return; }
    plot = new uPlot({
      width, height: CHART_HEIGHT, series, bands,
      legend: { show: false },
      cursor: { drag: { x: false, y: false } },
      scales: { x: { time: false, range: [lo - margin, hi + margin] } },
      axes: [{ stroke: '#374151', grid: { stroke: '#eef0f3' }, label: '°C', labelSize: 16 },
        { stroke: '#374151', grid: { stroke: '#eef0f3' }, size: 56, label: unit, labelSize: 16 }],
    }, data as uPlot.AlignedData, holder);
  }).observe(holder);
  return h('figure', { class: 'history-chart' }, h('figcaption', null, h('h3', null, title)), holder);
}

// The thermal section: the model's coefficients as text and one chart per axis, or why there is
// no model. `points` is the drift route's series (same unit as the model: the newest's).
export function thermalBlock(model: Thermal, points: DriftPoint[]): HTMLElement {
  if (!model.identified) {
    return h('p', { class: 'muted', 'data-testid': 'thermal-none' }, `No thermal model: ${model.reason}`);
  }
  const unit = unitLabel(model.unit) || 'raw';
  const powers = ['', '/°C', '/°C²', '/°C³'];
  return h('div', { class: 'thermal', 'data-testid': 'thermal' },
    h('p', null, `Order ${model.order} model from ${model.calibrations} calibrations over ` +
      `${num(model.range_c[0])}–${num(model.range_c[1])} °C, about T₀ = ${num(model.reference_c)} °C. ` +
      `Shaded: the model's ±1σ; single calibrations also scatter by the session repeatability ` +
      `(${num(model.scatter?.tau)} ${unit}).`),
    h('table', { class: 'history thermal-coefficients' },
      h('caption', null, 'Coefficients of the thermal model'),
      h('thead', null, h('tr', null, ...['Term', 'x ± 1σ', 'y ± 1σ', 'z ± 1σ'].map((t) => h('th', { scope: 'col' }, t)))),
      h('tbody', null, ...model.coefficients.map((c, k) => h('tr', null,
        h('th', { scope: 'row' }, `b${k} (${unit}${powers[k] ?? ''})`),
        ...[0, 1, 2].map((a) => h('td', { class: 'num' }, `${num(c[a], 4)} ± ${num(model.coefficients_std[k]?.[a], 2)}`)))))),
    h('p', { class: 'muted small' }, model.reason),
    h('div', { class: 'history-charts' }, ...[0, 1, 2].map((a) => axisChart(model, points, a, unit))));
}
