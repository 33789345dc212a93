// Coverage map: which directions of the calibrated field the batch visited.
//
// A sky map in the Hammer equal-area projection (equal areas of the sphere look equal, so the
// server's equal-area cells look equally big): each of the server's 100 cells drawn as its region
// (layout from fit.hpp, see cells.ts), shaded by its sample count from coverage.cell_counts;
// empty cells hatched red with a cross — the orientations the operator must still visit — and the
// calibrated sample directions A·(raw − b)/|…| as dots on top.
// A server that reports another number of cells gets the honest fallback: its cells in index
// order (cell_counts) as a grid, with a note that the grid is not a map.
import { h } from '../dom';
import { cellIndex, cellLayout, CELL_COUNT, type Cell } from '../cells';
import { applyCalibration } from '../ellipsoid';
import type { Calibration, Vec3 } from '../types';
import { COLOURS, plotCanvas } from './canvas';

const SQRT2 = Math.SQRT2;
// Hammer projection of longitude λ ∈ [−π, π], latitude φ ∈ [−π/2, π/2] to x ∈ [−2√2, 2√2],
// y ∈ [−√2, √2].
function hammer(lon: number, lat: number): [number, number] {
  const d = Math.sqrt(1 + Math.cos(lat) * Math.cos(lon / 2));
  return [(2 * SQRT2 * Math.cos(lat) * Math.sin(lon / 2)) / d, (SQRT2 * Math.sin(lat)) / d];
}

// Longitude in [−π, π] and latitude of a direction; null for the zero vector.
function lonLat(v: Vec3): [number, number] | null {
  const n = Math.hypot(v[0], v[1], v[2]);
  if (!(n > 0)) return null;
  return [Math.atan2(v[1], v[0]), Math.asin(Math.max(-1, Math.min(1, v[2] / n)))];
}

// Sector ends mapped to the map's longitude range: a start at π belongs to the left edge (−π),
// an end at π to the right edge.
const wrapStart = (phi: number) => (phi >= Math.PI ? phi - 2 * Math.PI : phi);
const wrapEnd = (phi: number) => (phi > Math.PI ? phi - 2 * Math.PI : phi);

// A cell's region as one or two closed lon/lat polygons (two when its sector crosses φ = π, the
// map's left/right edge).
function cellPolygons(cell: Cell): [number, number][][] {
  const lat0 = Math.asin(cell.zBottom), lat1 = Math.asin(cell.zTop);
  const ranges: [number, number][] = cell.phi0 < Math.PI && cell.phi1 > Math.PI
    ? [[cell.phi0, Math.PI], [-Math.PI, wrapEnd(cell.phi1)]]
    : [[wrapStart(cell.phi0), wrapEnd(cell.phi1)]];
  return ranges.map(([a, b]) => {
    const steps = Math.max(2, Math.ceil(((b - a) / Math.PI) * 36));
    const poly: [number, number][] = [];
    for (let k = 0; k <= steps; k++) poly.push([a + ((b - a) * k) / steps, lat1]);
    for (let k = 0; k <= 12; k++) poly.push([b, lat1 + ((lat0 - lat1) * k) / 12]);
    for (let k = steps; k >= 0; k--) poly.push([a + ((b - a) * k) / steps, lat0]);
    for (let k = 12; k >= 0; k--) poly.push([a, lat1 + ((lat0 - lat1) * k) / 12]);
    return poly;
  });
}

function hatch(ctx: CanvasRenderingContext2D): CanvasPattern | string {
  const tile = document.createElement('canvas');
  tile.width = tile.height = 8;
  const t = tile.getContext('2d');
  if (!t) return '#fee2e2';
  t.fillStyle = '#fee2e2';
  t.fillRect(0, 0, 8, 8);
  t.strokeStyle = 'rgba(185, 28, 28, 0.55)';
  t.lineWidth = 1.5;
  t.beginPath(); t.moveTo(0, 8); t.lineTo(8, 0); t.moveTo(-2, 2); t.lineTo(2, -2); t.moveTo(6, 10); t.lineTo(10, 6); t.stroke();
  return ctx.createPattern(tile, 'repeat') ?? '#fee2e2';
}

function drawSky(ctx: CanvasRenderingContext2D, width: number, height: number,
  directions: [number, number][], counts: number[] | null): void {
  const pad = 18;
  const scale = Math.min((width - 2 * pad) / (4 * SQRT2), (height - 2 * pad) / (2 * SQRT2));
  const ox = width / 2, oy = height / 2;
  const P = (lon: number, lat: number): [number, number] => {
    const [x, y] = hammer(lon, lat);
    return [ox + x * scale, oy - y * scale];
  };
  const path = (poly: [number, number][]) => {
    ctx.beginPath();
    poly.forEach(([lon, lat], k) => { const [x, y] = P(lon, lat); if (k === 0) ctx.moveTo(x, y); else ctx.lineTo(x, y); });
    ctx.closePath();
  };
  // Background ellipse.
  const rim: [number, number][] = [];
  for (let k = 0; k <= 90; k++) rim.push([Math.PI, Math.PI / 2 - (Math.PI * k) / 90]);
  for (let k = 0; k <= 90; k++) rim.push([-Math.PI, -Math.PI / 2 + (Math.PI * k) / 90]);
  ctx.fillStyle = '#f8fafc';
  path(rim);
  ctx.fill();
  // Cells: shaded by count, empty ones hatched and crossed.
  if (counts) {
    const max = Math.max(1, ...counts);
    const pattern = hatch(ctx);
    for (const cell of cellLayout()) {
      const count = counts[cell.index] ?? 0;
      for (const poly of cellPolygons(cell)) {
        path(poly);
        ctx.fillStyle = count > 0 ? `rgba(22, 163, 74, ${0.1 + 0.45 * Math.sqrt(count / max)})` : pattern;
        ctx.fill();
        ctx.strokeStyle = '#ffffff';
        ctx.lineWidth = 1;
        ctx.stroke();
      }
      if (count === 0) {
        const ll = lonLat(cell.centre);
        if (!ll) continue;
        const [x, y] = P(ll[0], ll[1]);
        const c = Math.max(3, scale * 0.06);
        ctx.strokeStyle = COLOURS.empty;
        ctx.lineWidth = 2;
        ctx.beginPath();
        ctx.moveTo(x - c, y - c); ctx.lineTo(x + c, y + c);
        ctx.moveTo(x - c, y + c); ctx.lineTo(x + c, y - c);
        ctx.stroke();
      }
    }
  }
  // Sample directions.
  ctx.fillStyle = '#1e293b';
  ctx.globalAlpha = 0.55;
  ctx.beginPath();
  for (const [lon, lat] of directions) {
    const [x, y] = P(lon, lat);
    ctx.moveTo(x + 1.3, y);
    ctx.arc(x, y, 1.3, 0, 2 * Math.PI);
  }
  ctx.fill();
  ctx.globalAlpha = 1;
  ctx.strokeStyle = COLOURS.axis;
  ctx.lineWidth = 1;
  path(rim);
  ctx.stroke();
  ctx.fillStyle = COLOURS.text;
  ctx.font = '11px system-ui, sans-serif';
  ctx.textAlign = 'center';
  ctx.fillText('+z', ox, oy - scale * SQRT2 - 5);
  ctx.fillText('−z', ox, oy + scale * SQRT2 + 13);
  ctx.fillText('+x', ox, oy + 14);
  ctx.fillText('+y', ox + scale * SQRT2, oy + 14);
  ctx.fillText('−y', ox - scale * SQRT2, oy + 14);
  ctx.fillText('−x', ox + scale * 2 * SQRT2 - 10, oy + 14);
}

const GRID_COLUMNS = 10;

function drawGrid(ctx: CanvasRenderingContext2D, width: number, height: number,
  counts: number[]): void {
  const rows = Math.ceil(counts.length / GRID_COLUMNS);
  const size = Math.min(width / GRID_COLUMNS, height / rows);
  const max = Math.max(1, ...counts);
  ctx.font = `${Math.max(9, Math.floor(size * 0.32))}px system-ui, sans-serif`;
  ctx.textAlign = 'center';
  ctx.textBaseline = 'middle';
  counts.forEach((count, index) => {
    const x = (index % GRID_COLUMNS) * size, y = Math.floor(index / GRID_COLUMNS) * size;
    if (count > 0) {
      ctx.fillStyle = `rgba(22, 163, 74, ${0.15 + 0.65 * (count / max)})`;
      ctx.fillRect(x + 1, y + 1, size - 2, size - 2);
      ctx.fillStyle = COLOURS.text;
      ctx.fillText(String(count), x + size / 2, y + size / 2);
    } else {
      ctx.fillStyle = '#fef2f2';
      ctx.fillRect(x + 1, y + 1, size - 2, size - 2);
      ctx.strokeStyle = COLOURS.empty;
      ctx.lineWidth = 2;
      ctx.strokeRect(x + 2, y + 2, size - 4, size - 4);
      ctx.beginPath();
      ctx.moveTo(x + size * 0.3, y + size * 0.3); ctx.lineTo(x + size * 0.7, y + size * 0.7);
      ctx.moveTo(x + size * 0.3, y + size * 0.7); ctx.lineTo(x + size * 0.7, y + size * 0.3);
      ctx.stroke();
    }
  });
}

// Empty cells computed here from the calibrated samples with the documented layout: the e2e test
// compares them with the server's list (a check that this map draws the server's cells).
function emptyCellsFromSamples(directions: Vec3[]): number[] {
  const counts = new Array<number>(CELL_COUNT).fill(0);
  for (const d of directions) {
    const k = cellIndex(d);
    if (k >= 0) counts[k]++;
  }
  return counts.flatMap((c, k) => (c === 0 ? [k] : []));
}

// The coverage block: summary sentence, the sky map of cells (and of sample directions when the
// samples are given), or the index-order grid for a server with another cell layout.
export function coverageMap(cal: Calibration, samples: Vec3[] | null): HTMLElement {
  const cov = cal.coverage;
  const counts = cov?.cell_counts ?? [];
  const empty = cov?.empty_cells ?? counts.flatMap((c, k) => (c === 0 ? [k] : []));
  const total = cov?.cells ?? counts.length;
  const layoutKnown = counts.length === CELL_COUNT;
  const pct = cov ? `${Math.round(cov.fraction * 100)} %` : '—';
  const summary = h('p', { class: 'coverage-summary' },
    h('strong', null, pct), ` of the sphere covered — ${empty.length} of ${total} cells empty`,
    empty.length > 0 && empty.length <= 40 && h('span', { class: 'muted' }, ` (cells ${empty.join(', ')})`),
    '.');
  const outliers = new Set(cal.outliers ?? []);
  const calibrated = (samples ?? []).flatMap((p, k) => (outliers.has(k) ? [] : [applyCalibration(cal, p)]));
  const dirs = calibrated.flatMap((v) => { const ll = lonLat(v); return ll ? [ll] : []; });
  const parts: (HTMLElement | false)[] = [summary];
  if (layoutKnown || dirs.length > 0) {
    const label = `Coverage map: ${empty.length} of ${total} cells empty` +
      (dirs.length ? `, ${dirs.length} calibrated sample directions shown as dots` : '');
    const figure = h('figure', { class: 'sky', 'data-server-empty': empty.join(',') },
      plotCanvas(label, 0.5, (ctx, w, hgt) => drawSky(ctx, w, hgt, dirs, layoutKnown ? counts : null)),
      h('figcaption', null, 'Sphere of calibrated directions (Hammer equal-area projection, centre +x, top +z). ' +
        (layoutKnown ? 'Green: cells with samples (darker = more); red hatched with ×: empty cells — turn the sensor toward them. ' : '') +
        (dirs.length ? 'Dots: sample directions.' : '')));
    if (layoutKnown && calibrated.length > 0) figure.dataset.browserEmpty = emptyCellsFromSamples(calibrated).join(',');
    parts.push(figure);
  }
  if (!layoutKnown && counts.length > 0) {
    const rows = Math.ceil(counts.length / GRID_COLUMNS);
    parts.push(h('figure', { class: 'cell-grid' },
      plotCanvas(`Samples per cell for ${counts.length} cells in index order; ${empty.length} empty`,
        rows / GRID_COLUMNS, (ctx, w, hgt) => drawGrid(ctx, w, hgt, counts)),
      h('figcaption', null, `Samples per cell in the server’s index order (rows of 10). This server uses ${counts.length} cells, ` +
        'not the documented 100-cell layout, so this grid is not a map.')));
  }
  return h('div', { class: 'coverage' }, ...parts);
}
