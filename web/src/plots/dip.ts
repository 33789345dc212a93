// Per-sample dip residual of an alignment: x = the sample's index in the batch, y = its dip minus
// the fitted dip (degrees), from the stored `alignment.dip_residuals_deg` (one entry per input
// sample, null for samples that were not quasi-static). The server computes these with the
// calibration and the rotation it fitted, so the plot shows exactly what the fit judged; nothing
// is recomputed in the browser. Samples used are dots, samples whose dip was rejected are red
// crosses, and the band is ± `dip_residual_deg` (the rms of the residuals of the samples used):
// a scatter well inside the band with a few crosses far outside is a good alignment; a wide band,
// a trend along the index (the sensor warming, the suit walking into another room) or many
// crosses is not.
import { h } from '../dom';
import { num } from '../format';
import type { Alignment } from '../types';
import { COLOURS, fittingStep, plotCanvas, tickLabel, ticks } from './canvas';

const MARGIN = { left: 46, right: 10, top: 10, bottom: 34 };
const TICK_FONT_PX = 11;
const ASPECT = 0.32;
// The y range reaches this far beyond the largest |residual| (and the band), so no point sits on
// the frame.
const Y_PAD_FRACTION = 0.1;
// The smallest y half-range, degrees: an all-zero series still gets a readable axis.
const MIN_Y_HALF_RANGE_DEG = 0.1;
// The band's fill (styles.css .swatch-band shows the same in the legend).
const BAND_FILL = 'rgba(234, 88, 12, 0.14)';

export interface DipSeries {
  residuals: (number | null)[];
  rejected: Set<number>;
  bandDeg: number | null;
}

export function dipSeries(al: Alignment): DipSeries | null {
  const residuals = al.dip_residuals_deg;
  if (!residuals || residuals.length === 0) return null;
  const band = al.dip_residual_deg;
  return { residuals, rejected: new Set(al.rejected ?? []),
    bandDeg: band !== undefined && Number.isFinite(band) ? band : null };
}

function yHalfRange(series: DipSeries): number {
  let largest = series.bandDeg ?? 0;
  for (const r of series.residuals) if (r !== null && Number.isFinite(r)) largest = Math.max(largest, Math.abs(r));
  return Math.max(MIN_Y_HALF_RANGE_DEG, largest * (1 + Y_PAD_FRACTION));
}

function draw(ctx: CanvasRenderingContext2D, width: number, height: number, series: DipSeries): void {
  ctx.font = `${TICK_FONT_PX}px system-ui, sans-serif`;
  const n = series.residuals.length;
  const half = yHalfRange(series);
  const plotW = width - MARGIN.left - MARGIN.right, plotH = height - MARGIN.top - MARGIN.bottom;
  const x0 = -0.5, x1 = n - 0.5;
  const X = (k: number) => MARGIN.left + ((k - x0) / (x1 - x0)) * plotW;
  const Y = (v: number) => MARGIN.top + ((half - v) / (2 * half)) * plotH;
  const widest = (lo: number, hi: number, step: number) => Math.max(0, ...ticks(lo, hi, step)
    .map((t) => ctx.measureText(tickLabel(t, step)).width));
  // Sample indices are integers: never a step below 1.
  const xStep = Math.max(1, fittingStep(x1 - x0, plotW, 8, (s) => widest(0, n - 1, Math.max(1, s))));
  const yStep = fittingStep(2 * half, plotH, 4, () => TICK_FONT_PX);

  ctx.fillStyle = COLOURS.text;
  ctx.lineWidth = 1;
  ctx.textAlign = 'center';
  for (const t of ticks(0, n - 1, xStep)) {
    ctx.strokeStyle = COLOURS.grid;
    ctx.beginPath(); ctx.moveTo(X(t), MARGIN.top); ctx.lineTo(X(t), MARGIN.top + plotH); ctx.stroke();
    ctx.fillText(tickLabel(t, xStep), X(t), MARGIN.top + plotH + 13);
  }
  ctx.textAlign = 'right';
  for (const t of ticks(-half, half, yStep)) {
    ctx.strokeStyle = t === 0 ? COLOURS.axis : COLOURS.grid;
    ctx.beginPath(); ctx.moveTo(MARGIN.left, Y(t)); ctx.lineTo(MARGIN.left + plotW, Y(t)); ctx.stroke();
    ctx.fillText(tickLabel(t, yStep), MARGIN.left - 4, Y(t) + 4);
  }
  ctx.textAlign = 'center';
  ctx.fillText('sample index', MARGIN.left + plotW / 2, height - 6);
  ctx.save();
  ctx.translate(11, MARGIN.top + plotH / 2);
  ctx.rotate(-Math.PI / 2);
  ctx.fillText('dip residual (°)', 0, 0);
  ctx.restore();

  ctx.save();
  ctx.beginPath();
  ctx.rect(MARGIN.left, MARGIN.top, plotW, plotH);
  ctx.clip();
  if (series.bandDeg !== null) {
    ctx.fillStyle = BAND_FILL;
    ctx.fillRect(MARGIN.left, Y(series.bandDeg), plotW, Y(-series.bandDeg) - Y(series.bandDeg));
    ctx.strokeStyle = COLOURS.calibratedFit;
    ctx.setLineDash([4, 3]);
    ctx.beginPath();
    for (const v of [series.bandDeg, -series.bandDeg]) { ctx.moveTo(MARGIN.left, Y(v)); ctx.lineTo(MARGIN.left + plotW, Y(v)); }
    ctx.stroke();
    ctx.setLineDash([]);
  }
  let drawn = 0;
  ctx.fillStyle = COLOURS.calibrated;
  ctx.globalAlpha = 0.75;
  ctx.beginPath();
  series.residuals.forEach((r, k) => {
    if (r === null || !Number.isFinite(r) || series.rejected.has(k)) return;
    ctx.moveTo(X(k) + 2, Y(r));
    ctx.arc(X(k), Y(r), 2, 0, 2 * Math.PI);
    drawn++;
  });
  ctx.fill();
  ctx.globalAlpha = 1;
  ctx.strokeStyle = COLOURS.empty;
  ctx.lineWidth = 1.5;
  ctx.beginPath();
  const marked: number[] = [];
  for (const k of [...series.rejected].sort((a, b) => a - b)) {
    const r = series.residuals[k];
    if (r === null || r === undefined || !Number.isFinite(r)) continue;
    const x = X(k), y = Y(r);
    ctx.moveTo(x - 3.5, y - 3.5); ctx.lineTo(x + 3.5, y + 3.5);
    ctx.moveTo(x - 3.5, y + 3.5); ctx.lineTo(x + 3.5, y - 3.5);
    marked.push(k);
  }
  ctx.stroke();
  ctx.restore();
  // What was drawn, on the canvas's dataset for the e2e test: the dots and the crosses' indices.
  ctx.canvas.dataset.points = String(drawn);
  ctx.canvas.dataset.rejected = marked.join(',');
}

// The figure with its legend; null when the alignment carries no per-sample residuals.
export function dipResidualPlot(al: Alignment): HTMLElement | null {
  const series = dipSeries(al);
  if (!series) return null;
  const quasiStatic = series.residuals.filter((r) => r !== null).length;
  const rejected = series.rejected.size;
  const band = series.bandDeg === null ? 'no rms given' : `±${num(series.bandDeg, 2)}°`;
  const label = `Dip residual per sample: ${quasiStatic} of ${series.residuals.length} samples quasi-static, ` +
    `${rejected} rejected; band ${band} (rms of the samples used)`;
  const item = (cls: string, text: string) =>
    h('li', null, h('span', { class: `swatch ${cls}`, 'aria-hidden': 'true' }), text);
  return h('figure', { class: 'dip-plot', 'data-testid': 'dip-plot' },
    plotCanvas(label, ASPECT, (ctx, w, hgt) => draw(ctx, w, hgt, series)),
    h('figcaption', null, 'Dip residual per sample (its dip minus the fitted dip)'),
    h('ul', { class: 'legend' },
      item('swatch-cal', 'samples used (dots)'),
      rejected > 0 && item('swatch-rejected', `${rejected} rejected: dip inconsistent (red crosses)`),
      series.bandDeg !== null && item('swatch-band', `band ${band}: rms of the samples used`),
      quasiStatic < series.residuals.length && h('li', { class: 'muted' },
        `${series.residuals.length - quasiStatic} samples not quasi-static or magnetometer outliers: not plotted`)));
}
