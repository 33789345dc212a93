// The server's coverage cell layout, as fit/include/magcal/fit.hpp documents it (stable):
// 100 equal-area cells of the unit sphere of calibrated directions, in 9 rings of constant z
// numbered from the +z pole down, holding 3, 9, 14, 16, 16, 16, 14, 9, 3 cells. Ring boundaries
// sit at z = 1 − 2·C/100 (C = cells above). Within a ring the cells split φ = atan2(y, x) ∈ [0, 2π)
// into equal sectors from φ = 0, counter-clockwise seen from +z. Index = cells above + sector.
// Keep this in step with coverage_cell_index() in fit/; the e2e test checks that the empty cells
// this file computes from the calibrated samples are the ones the server reports.
import type { Vec3 } from './types';

export const RING_CELLS = [3, 9, 14, 16, 16, 16, 14, 9, 3];
export const CELL_COUNT = 100;

export interface Cell {
  index: number;
  zTop: number;
  zBottom: number;
  phi0: number;  // sector start, radians in [0, 2π)
  phi1: number;
  centre: Vec3;
}

export function cellLayout(): Cell[] {
  const cells: Cell[] = [];
  let above = 0;
  for (const count of RING_CELLS) {
    const zTop = 1 - (2 * above) / CELL_COUNT;
    const zBottom = 1 - (2 * (above + count)) / CELL_COUNT;
    const z = (zTop + zBottom) / 2, r = Math.sqrt(1 - z * z);
    for (let s = 0; s < count; s++) {
      const phi0 = (2 * Math.PI * s) / count, phi1 = (2 * Math.PI * (s + 1)) / count;
      const mid = (phi0 + phi1) / 2;
      cells.push({ index: above + s, zTop, zBottom, phi0, phi1, centre: [r * Math.cos(mid), r * Math.sin(mid), z] });
    }
    above += count;
  }
  return cells;
}

// Cell of a direction (need not be unit length); −1 for the zero vector or non-finite input.
export function cellIndex(v: Vec3): number {
  const n = Math.hypot(v[0], v[1], v[2]);
  if (!(n > 0) || !Number.isFinite(n)) return -1;
  const z = v[2] / n;
  let phi = Math.atan2(v[1], v[0]);
  if (phi < 0) phi += 2 * Math.PI;
  let above = 0;
  for (let ring = 0; ring < RING_CELLS.length; ring++) {
    const count = RING_CELLS[ring];
    const zBottom = 1 - (2 * (above + count)) / CELL_COUNT;
    if (z >= zBottom || ring === RING_CELLS.length - 1) {
      return above + Math.min(count - 1, Math.floor((phi / (2 * Math.PI)) * count));
    }
    above += count;
  }
  return -1;
}
