// Canvas set-up shared by the hand-drawn plots: crisp at any devicePixelRatio, redrawn when the
// element's width changes, and labelled for assistive technology (role=img + aria-label, with the
// same facts also given as text next to every plot).
import { h } from '../dom';

export type Draw = (ctx: CanvasRenderingContext2D, width: number, height: number) => void;

// aspect = height / width.
export function plotCanvas(label: string, aspect: number, draw: Draw): HTMLCanvasElement {
  const canvas = h('canvas', { role: 'img', 'aria-label': label, class: 'plot' });
  let lastWidth = 0;
  const paint = () => {
    const width = Math.round(canvas.getBoundingClientRect().width);
    if (width === 0 || width === lastWidth) return;
    lastWidth = width;
    const height = Math.round(width * aspect);
    const ratio = window.devicePixelRatio || 1;
    canvas.width = Math.round(width * ratio);
    canvas.height = Math.round(height * ratio);
    canvas.style.height = `${height}px`;
    const ctx = canvas.getContext('2d');
    if (!ctx) return;
    ctx.setTransform(ratio, 0, 0, ratio, 0, 0);
    ctx.clearRect(0, 0, width, height);
    draw(ctx, width, height);
  };
  new ResizeObserver(paint).observe(canvas);
  return canvas;
}

export const COLOURS = {
  raw: '#2563eb',
  rawFit: '#1e3a8a',
  calibrated: '#ea580c',
  calibratedFit: '#9a3412',
  outlier: '#6b7280',
  grid: '#e5e7eb',
  axis: '#9ca3af',
  text: '#374151',
  empty: '#b91c1c',
};

// A "nice" tick step (1, 2 or 5 × 10ⁿ) giving about `count` ticks over `span`.
export function tickStep(span: number, count: number): number {
  const raw = span / Math.max(1, count);
  const power = Math.pow(10, Math.floor(Math.log10(raw)));
  const m = raw / power;
  return (m < 1.5 ? 1 : m < 3.5 ? 2 : m < 7.5 ? 5 : 10) * power;
}

// The next nicer step after `step` (1 → 2 → 5 → 10 × 10ⁿ).
function coarser(step: number): number {
  const power = Math.pow(10, Math.floor(Math.log10(step) + 1e-9));
  const m = Math.round(step / power);
  return (m === 1 ? 2 : m === 2 ? 5 : 10) * power;
}

// Tick values k·step in [lo, hi], computed as integer multiples (never by adding the step up,
// which drifts: 0.1 + 0.2 − 0.3 ≠ 0), each rounded to the step's decimals so 0 is exactly 0.
export function ticks(lo: number, hi: number, step: number): number[] {
  if (!(step > 0) || !Number.isFinite(lo) || !Number.isFinite(hi)) return [];
  const decimals = Math.max(0, -Math.floor(Math.log10(step) + 1e-9));
  const out: number[] = [];
  for (let k = Math.ceil(lo / step - 1e-9); k * step <= hi + step * 1e-9; k++) {
    const t = Number((k * step).toFixed(Math.min(20, decimals)));
    out.push(Object.is(t, -0) ? 0 : t);
  }
  return out;
}

// A tick label with the decimals the step needs ("-40", "0.2"), and 0 as "0": never exponent
// notation for a value the step makes round, never "-0".
export function tickLabel(value: number, step: number): string {
  const decimals = Math.max(0, -Math.floor(Math.log10(step) + 1e-9));
  const text = value.toFixed(Math.min(20, decimals));
  return /^-?0(\.0*)?$/.test(text) ? '0' : text;
}

// Gap kept between neighbouring tick labels, px: labels closer than this read as one number.
export const TICK_LABEL_GAP_PX = 8;

// The step for an axis of `pixels` length over `span` data units: about `count` ticks, made
// coarser until every label (`labelSize(step)` px along the axis: its text width on a horizontal
// axis, the font height on a vertical one) fits between its neighbours with TICK_LABEL_GAP_PX.
export function fittingStep(span: number, pixels: number, count: number,
  labelSize: (step: number) => number): number {
  let step = tickStep(span, count);
  const perUnit = pixels / span;
  for (let guard = 0; guard < 30 && step * perUnit < labelSize(step) + TICK_LABEL_GAP_PX; guard++) {
    step = coarser(step);
  }
  return step;
}
