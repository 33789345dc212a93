// Raw vs calibrated samples in the three coordinate planes (XY, XZ, YZ), same scale on both axes
// so a sphere looks round: raw samples as rings with the fitted ellipsoid's outline (solid),
// calibrated samples as dots with the sphere of radius F (dashed), rejected outliers as crosses.
import { h } from '../dom';
import { applyCalibration, outline, shapeMatrix, sphereShape } from '../ellipsoid';
import { num, unitLabel } from '../format';
import type { Calibration, Vec3 } from '../types';
import { COLOURS, fittingStep, plotCanvas, tickLabel, ticks } from './canvas';

const PLANES: [number, number, string][] = [[0, 1, 'XY'], [0, 2, 'XZ'], [1, 2, 'YZ']];
const AXIS = ['x', 'y', 'z'];
const MARGIN = { left: 46, right: 10, top: 10, bottom: 34 };
const TICK_FONT_PX = 11;
// Room for the rotated y axis title at the canvas's left edge, px.
const Y_TITLE_PX = 18;

interface Layers {
  raw: Vec3[];
  calibrated: Vec3[];
  outliers: Set<number>;
  rawOutline: (i: number, j: number) => [number, number][];
  calOutline: (i: number, j: number) => [number, number][];
}

function extent(layers: Layers, i: number, j: number): [number, number, number, number] {
  let minX = Infinity, maxX = -Infinity, minY = Infinity, maxY = -Infinity;
  const take = (x: number, y: number) => {
    minX = Math.min(minX, x); maxX = Math.max(maxX, x);
    minY = Math.min(minY, y); maxY = Math.max(maxY, y);
  };
  for (const p of layers.raw) take(p[i], p[j]);
  for (const p of layers.calibrated) take(p[i], p[j]);
  for (const p of layers.rawOutline(i, j)) take(p[0], p[1]);
  for (const p of layers.calOutline(i, j)) take(p[0], p[1]);
  take(0, 0);
  return [minX, maxX, minY, maxY];
}

interface PlaneLayout {
  left: number; plotW: number; plotH: number; scale: number; cx: number; cy: number;
  x0: number; x1: number; y0: number; y1: number; step: number; widestX: number; widestY: number;
}

// Scale, centre and tick step of one plane for a left margin of `left` px.
function layout(ctx: CanvasRenderingContext2D, width: number, height: number,
  bounds: [number, number, number, number], left: number): PlaneLayout {
  const [minX, maxX, minY, maxY] = bounds;
  const plotW = width - left - MARGIN.right, plotH = height - MARGIN.top - MARGIN.bottom;
  const span = Math.max(maxX - minX, maxY - minY, 1e-12) * 1.08;
  const scale = Math.min(plotW, plotH) / span;
  const cx = (minX + maxX) / 2, cy = (minY + maxY) / 2;
  const x0 = cx - plotW / 2 / scale, x1 = cx + plotW / 2 / scale;
  const y0 = cy - plotH / 2 / scale, y1 = cy + plotH / 2 / scale;
  const widest = (lo: number, hi: number, step: number) => Math.max(0, ...ticks(lo, hi, step)
    .map((t) => ctx.measureText(tickLabel(t, step)).width));
  // One step for both axes (equal scale), coarse enough that the widest x label fits between its
  // neighbours, and the y labels (one line each) do too.
  const step = Math.max(fittingStep(x1 - x0, plotW, 5, (s) => widest(x0, x1, s)),
    fittingStep(y1 - y0, plotH, 5, () => TICK_FONT_PX));
  return { left, plotW, plotH, scale, cx, cy, x0, x1, y0, y1, step,
    widestX: widest(x0, x1, step), widestY: widest(y0, y1, step) };
}

function drawPlane(ctx: CanvasRenderingContext2D, width: number, height: number, layers: Layers,
  i: number, j: number, unit: string): void {
  ctx.font = `${TICK_FONT_PX}px system-ui, sans-serif`;
  const bounds = extent(layers, i, j);
  let plane = layout(ctx, width, height, bounds, MARGIN.left);
  // Wide y labels (large readings, e.g. in nT or counts) widen the left margin instead of running
  // into the axis title: the title takes Y_TITLE_PX, then the labels, then a 4 px gap.
  if (plane.widestY + Y_TITLE_PX + 4 > plane.left) {
    plane = layout(ctx, width, height, bounds, Math.ceil(plane.widestY + Y_TITLE_PX + 4));
  }
  const { left, plotW, plotH, scale, cx, cy, x0, x1, y0, y1, step } = plane;
  const ox = left + plotW / 2, oy = MARGIN.top + plotH / 2;
  const X = (x: number) => ox + (x - cx) * scale;
  const Y = (y: number) => oy - (y - cy) * scale;

  // Grid and tick labels; the ticks and their spacing are also left on the canvas's dataset
  // (data-x-ticks, data-tick-spacing-px, data-widest-tick-px) for the e2e test to check.
  ctx.fillStyle = COLOURS.text;
  ctx.lineWidth = 1;
  const xTicks = ticks(x0, x1, step), yTicks = ticks(y0, y1, step);
  ctx.canvas.dataset.xTicks = xTicks.map((t) => tickLabel(t, step)).join(' ');
  ctx.canvas.dataset.yTicks = yTicks.map((t) => tickLabel(t, step)).join(' ');
  ctx.canvas.dataset.tickSpacingPx = String(step * scale);
  ctx.canvas.dataset.widestTickPx = String(plane.widestX);
  ctx.canvas.dataset.leftMarginPx = String(left);
  ctx.canvas.dataset.widestYTickPx = String(plane.widestY);
  ctx.textAlign = 'center';
  for (const t of xTicks) {
    ctx.strokeStyle = t === 0 ? COLOURS.axis : COLOURS.grid;
    ctx.beginPath(); ctx.moveTo(X(t), MARGIN.top); ctx.lineTo(X(t), MARGIN.top + plotH); ctx.stroke();
    ctx.fillText(tickLabel(t, step), X(t), MARGIN.top + plotH + 13);
  }
  ctx.textAlign = 'right';
  for (const t of yTicks) {
    ctx.strokeStyle = t === 0 ? COLOURS.axis : COLOURS.grid;
    ctx.beginPath(); ctx.moveTo(left, Y(t)); ctx.lineTo(left + plotW, Y(t)); ctx.stroke();
    ctx.fillText(tickLabel(t, step), left - 4, Y(t) + 4);
  }
  ctx.textAlign = 'center';
  ctx.fillText(`${AXIS[i]} (${unit})`, left + plotW / 2, height - 6);
  ctx.save();
  ctx.translate(11, MARGIN.top + plotH / 2);
  ctx.rotate(-Math.PI / 2);
  ctx.fillText(`${AXIS[j]} (${unit})`, 0, 0);
  ctx.restore();

  ctx.save();
  ctx.beginPath();
  ctx.rect(left, MARGIN.top, plotW, plotH);
  ctx.clip();
  // Raw samples: rings; outliers: crosses.
  ctx.lineWidth = 1;
  ctx.strokeStyle = COLOURS.raw;
  ctx.globalAlpha = 0.55;
  ctx.beginPath();
  layers.raw.forEach((p, k) => {
    if (layers.outliers.has(k)) return;
    ctx.moveTo(X(p[i]) + 2.2, Y(p[j]));
    ctx.arc(X(p[i]), Y(p[j]), 2.2, 0, 2 * Math.PI);
  });
  ctx.stroke();
  ctx.strokeStyle = COLOURS.outlier;
  ctx.globalAlpha = 0.9;
  ctx.beginPath();
  for (const k of layers.outliers) {
    const p = layers.raw[k];
    if (!p) continue;
    const x = X(p[i]), y = Y(p[j]);
    ctx.moveTo(x - 3, y - 3); ctx.lineTo(x + 3, y + 3);
    ctx.moveTo(x - 3, y + 3); ctx.lineTo(x + 3, y - 3);
  }
  ctx.stroke();
  // Calibrated samples: filled dots.
  ctx.fillStyle = COLOURS.calibrated;
  ctx.globalAlpha = 0.55;
  ctx.beginPath();
  layers.calibrated.forEach((p, k) => {
    if (layers.outliers.has(k)) return;
    ctx.moveTo(X(p[i]) + 1.8, Y(p[j]));
    ctx.arc(X(p[i]), Y(p[j]), 1.8, 0, 2 * Math.PI);
  });
  ctx.fill();
  ctx.globalAlpha = 1;
  // Fitted outlines.
  const stroke = (points: [number, number][], colour: string, dash: number[]) => {
    if (points.length === 0) return;
    ctx.strokeStyle = colour;
    ctx.lineWidth = 2;
    ctx.setLineDash(dash);
    ctx.beginPath();
    points.forEach(([x, y], k) => (k === 0 ? ctx.moveTo(X(x), Y(y)) : ctx.lineTo(X(x), Y(y))));
    ctx.stroke();
    ctx.setLineDash([]);
  };
  stroke(layers.rawOutline(i, j), COLOURS.rawFit, []);
  stroke(layers.calOutline(i, j), COLOURS.calibratedFit, [6, 4]);
  ctx.restore();
}

function legend(hasCalibration: boolean, outliers: number): HTMLElement {
  const item = (cls: string, text: string) =>
    h('li', null, h('span', { class: `swatch ${cls}`, 'aria-hidden': 'true' }), text);
  return h('ul', { class: 'legend' },
    item('swatch-raw', 'raw samples (rings)'),
    hasCalibration && item('swatch-raw-fit', 'fitted ellipsoid (solid)'),
    hasCalibration && item('swatch-cal', 'calibrated samples (dots)'),
    hasCalibration && item('swatch-cal-fit', 'sphere of radius F (dashed)'),
    outliers > 0 && item('swatch-outlier', `${outliers} outliers (crosses)`));
}

// Three figures with a shared legend. `cal` may be null (samples without a calibration).
export function projections(samples: Vec3[], cal: Calibration | null): HTMLElement {
  const unit = unitLabel(cal?.unit) || 'raw';
  const sigma = cal ? shapeMatrix(cal) : null;
  const layers: Layers = {
    raw: samples,
    calibrated: cal ? samples.map((p) => applyCalibration(cal, p)) : [],
    outliers: new Set(cal?.outliers ?? []),
    rawOutline: (i, j) => (sigma && cal ? outline(sigma, i, j, cal.offset[i], cal.offset[j]) : []),
    calOutline: (i, j) => (cal ? outline(sphereShape(cal.field_strength), i, j, 0, 0) : []),
  };
  const figures = PLANES.map(([i, j, name]) => {
    const label = `${name} projection of ${samples.length} samples` + (cal
      ? `: raw centred near ${num(cal.offset[i])}, ${num(cal.offset[j])}; calibrated on a circle of radius ${num(cal.field_strength)} ${unit} about the origin`
      : '');
    return h('figure', { class: 'projection' },
      plotCanvas(label, 1, (ctx, w, hgt) => drawPlane(ctx, w, hgt, layers, i, j, unit)),
      h('figcaption', null, `${name} plane`));
  });
  return h('div', { class: 'projections-block' },
    h('div', { class: 'projections' }, ...figures),
    legend(cal !== null, layers.outliers.size));
}
