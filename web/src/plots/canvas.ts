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
