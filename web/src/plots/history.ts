// History charts (uPlot): offset, radii and rmse of the accepted calibrations over time, with ±1σ
// bands where the series carries standard deviations (the drift route does; the plain history
// route does not, and the caption says so); and, when calibrations carry an identified alignment
// with the accelerometer, its misalignment and dip with their ±1σ (both routes carry those).
import uPlot from 'uplot';
import 'uplot/dist/uPlot.min.css';
import { h } from '../dom';
import { num, unitLabel } from '../format';
import type { Vec3 } from '../types';

export interface HistoryPoint {
  time: number;  // seconds since the epoch (uPlot's time scale)
  offset: Vec3;
  offsetStd?: Vec3;
  radii?: Vec3;
  radiiStd?: Vec3;
  rmse?: number;
  // From an identified accelerometer alignment only (the ones the drift analysis follows), degrees.
  misalignment?: number;
  misalignmentStd?: number;
  dip?: number;
  dipStd?: number;
}

// Axis colours, each also told apart by its dash pattern and named in the legend.
const AXES = [
  { name: 'x', colour: '#2563eb', fill: 'rgba(37, 99, 235, 0.15)', dash: [] as number[] },
  { name: 'y', colour: '#ea580c', fill: 'rgba(234, 88, 12, 0.15)', dash: [8, 4] },
  { name: 'z', colour: '#16a34a', fill: 'rgba(22, 163, 74, 0.15)', dash: [2, 3] },
];
const CHART_HEIGHT = 220;
// With one calibration the time axis has no span; show a day either side of it.
const SINGLE_POINT_PAD_S = 86400;

type Column = (number | null)[];

// Fixed x range from the data: uPlot's own guess for a single timestamp spans years.
function timeRange(times: number[]): [number, number] {
  const min = Math.min(...times), max = Math.max(...times);
  if (min === max) return [min - SINGLE_POINT_PAD_S, max + SINGLE_POINT_PAD_S];
  const pad = (max - min) * 0.04;
  return [min - pad, max + pad];
}

// One chart of three axes, each drawn as its change from its own mean over the series, with an
// optional ±1σ band between hidden edge series. Why deviations: the offsets of x, y, z differ by
// tens of µT while their drift and 1σ are hundredths; on one absolute scale every line is flat
// and every band invisible. The means are given in the legend.
function tripleChart(title: string, points: HistoryPoint[], value: (p: HistoryPoint) => Vec3 | undefined,
  std: (p: HistoryPoint) => Vec3 | undefined, unit: string, labels: string[]): HTMLElement {
  const data: Column[] = [points.map((p) => p.time)];
  const series: uPlot.Series[] = [{}];
  const bands: uPlot.Band[] = [];
  const withBands = points.some((p) => std(p) !== undefined);
  const means = AXES.map((_, k) => {
    const values = points.flatMap((p) => { const v = value(p)?.[k]; return v === undefined ? [] : [v]; });
    return values.length ? values.reduce((a, b) => a + b, 0) / values.length : 0;
  });
  AXES.forEach((axis, k) => {
    const at = (p: HistoryPoint, sign: number) => {
      const v = value(p)?.[k], sd = std(p)?.[k] ?? 0;
      return v === undefined ? null : v + sign * sd - means[k];
    };
    data.push(points.map((p) => at(p, 0)));
    series.push({ label: labels[k], stroke: axis.colour, width: 2, dash: axis.dash,
      points: { show: true, size: 6, fill: axis.colour } });
    if (withBands) {
      const hi = series.length, lo = series.length + 1;
      data.push(points.map((p) => (std(p) ? at(p, 1) : null)));
      data.push(points.map((p) => (std(p) ? at(p, -1) : null)));
      series.push({ label: `${labels[k]} +1σ`, stroke: axis.fill, width: 1, points: { show: false } });
      series.push({ label: `${labels[k]} −1σ`, stroke: axis.fill, width: 1, points: { show: false } });
      bands.push({ series: [hi, lo], fill: axis.fill });
    }
  });
  const caption = withBands ? 'shaded: ±1σ' : '±1σ not available from this server';
  return chart(`${title}, change from mean`, `Δ ${unit}`, data, series, bands,
    AXES.map((a, k) => ({ ...a, name: `${labels[k]} (mean ${num(means[k], 4)} ${unit})` })), caption);
}

function chart(title: string, unit: string, data: Column[], series: uPlot.Series[],
  bands: uPlot.Band[], legendItems: { name: string; colour: string; dash: number[] }[],
  caption: string): HTMLElement {
  const holder = h('div', { class: 'chart', role: 'img',
    'aria-label': `${title} over ${data[0].length} calibrations, ${caption}` });
  const legend = h('ul', { class: 'legend' }, ...legendItems.map((item) =>
    h('li', null, h('span', { class: `swatch swatch-line ${item.dash.length ? (item.dash[0] > 4 ? 'dashed' : 'dotted') : ''}`,
      style: `border-color:${item.colour}`, 'aria-hidden': 'true' }), item.name)),
  h('li', { class: 'muted' }, caption));
  let plot: uPlot | null = null;
  new ResizeObserver(() => {
    const width = Math.floor(holder.getBoundingClientRect().width);
    if (width === 0) return;
    if (plot) { plot.setSize({ width, height: CHART_HEIGHT }); return; }
    plot = new uPlot({
      width, height: CHART_HEIGHT, series, bands,
      legend: { show: false },
      cursor: { drag: { x: false, y: false } },
      scales: { x: { time: true, range: timeRange(data[0] as number[]) } },
      axes: [{ stroke: '#374151', grid: { stroke: '#eef0f3' } },
        { stroke: '#374151', grid: { stroke: '#eef0f3' }, size: 56, label: unit, labelSize: 16 }],
    }, data as uPlot.AlignedData, holder);
  }).observe(holder);
  return h('figure', { class: 'history-chart' }, h('figcaption', null, h('h3', null, title)), holder, legend);
}

// One angle over time, absolute (°), with its ±1σ band where the point has one. Absolute rather
// than a change from the mean: a single series, so the axis is scaled to it alone and the band
// stays visible.
function angleChart(title: string, label: string, colour: string, fill: string, points: HistoryPoint[],
  value: (p: HistoryPoint) => number | undefined, std: (p: HistoryPoint) => number | undefined): HTMLElement {
  const present = points.filter((p) => value(p) !== undefined);
  const at = (p: HistoryPoint, sign: number) => (value(p) ?? 0) + sign * (std(p) ?? 0);
  const withBands = present.some((p) => std(p) !== undefined);
  const data: Column[] = [present.map((p) => p.time), present.map((p) => at(p, 0))];
  const series: uPlot.Series[] = [{}, { label, stroke: colour, width: 2, points: { show: true, size: 6, fill: colour } }];
  const bands: uPlot.Band[] = [];
  if (withBands) {
    data.push(present.map((p) => (std(p) !== undefined ? at(p, 1) : null)));
    data.push(present.map((p) => (std(p) !== undefined ? at(p, -1) : null)));
    series.push({ label: `${label} +1σ`, stroke: fill, width: 1, points: { show: false } });
    series.push({ label: `${label} −1σ`, stroke: fill, width: 1, points: { show: false } });
    bands.push({ series: [2, 3], fill });
  }
  return chart(title, '°', data, series, bands, [{ name: label, colour, dash: [] }],
    withBands ? 'shaded: ±1σ; identified alignments only' : 'identified alignments only');
}

export function historyCharts(points: HistoryPoint[], unit: string | undefined): HTMLElement {
  const u = unitLabel(unit) || 'raw';
  const sorted = [...points].sort((a, b) => a.time - b.time);
  const rmse: Column[] = [sorted.map((p) => p.time), sorted.map((p) => p.rmse ?? null)];
  return h('div', { class: 'history-charts' },
    tripleChart('Offset', sorted, (p) => p.offset, (p) => p.offsetStd, u,
      ['x', 'y', 'z']),
    tripleChart('Radii', sorted, (p) => p.radii, (p) => p.radiiStd, u,
      ['r1', 'r2', 'r3']),
    chart('RMSE of the fit', u, rmse,
      [{}, { label: 'rmse', stroke: '#7c3aed', width: 2, points: { show: true, size: 6, fill: '#7c3aed' } }],
      [], [{ name: 'rmse', colour: '#7c3aed', dash: [] }], 'no band: rmse is a statistic of the fit'),
    ...(sorted.some((p) => p.misalignment !== undefined) ? [
      angleChart('Misalignment with the accelerometer', 'misalignment', '#0f766e', 'rgba(15, 118, 110, 0.15)',
        sorted, (p) => p.misalignment, (p) => p.misalignmentStd),
      angleChart('Dip', 'dip', '#be185d', 'rgba(190, 24, 93, 0.15)', sorted, (p) => p.dip, (p) => p.dipStd)] : []));
}
