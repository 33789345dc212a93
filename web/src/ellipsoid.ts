// Geometry of a calibration for plotting.
//
// The fitted raw-reading ellipsoid is {x : (x−b)ᵀ Σ⁻¹ (x−b) = 1} with shape matrix
// Σ = R·diag(r²)·Rᵀ (R = `axes`, columns are the unit semi-axes, r = `radii`); equivalently
// Σ = F²·(AᵀA)⁻¹ from the soft-iron matrix A, since |A(x−b)| = F on the surface.
// Its outline seen along a coordinate axis (the shadow on the plane of the other two axes i, j)
// is the ellipse whose 2×2 shape matrix is the (i, j) sub-block of Σ — like the marginal of a
// Gaussian. A Cholesky factor L of that block maps the unit circle onto the outline.
import type { Calibration, Mat3, Vec3 } from './types';

export function applyCalibration(cal: Calibration, raw: Vec3): Vec3 {
  const d = [raw[0] - cal.offset[0], raw[1] - cal.offset[1], raw[2] - cal.offset[2]];
  const a = cal.soft_iron;
  return [
    a[0][0] * d[0] + a[0][1] * d[1] + a[0][2] * d[2],
    a[1][0] * d[0] + a[1][1] * d[1] + a[1][2] * d[2],
    a[2][0] * d[0] + a[2][1] * d[1] + a[2][2] * d[2],
  ];
}

function inverse3(m: Mat3): Mat3 | null {
  const [[a, b, c], [d, e, f], [g, h, i]] = m;
  const A = e * i - f * h, B = -(d * i - f * g), C = d * h - e * g;
  const det = a * A + b * B + c * C;
  if (!Number.isFinite(det) || Math.abs(det) < 1e-300) return null;
  const s = 1 / det;
  return [
    [A * s, -(b * i - c * h) * s, (b * f - c * e) * s],
    [B * s, (a * i - c * g) * s, -(a * f - c * d) * s],
    [C * s, -(a * h - b * g) * s, (a * e - b * d) * s],
  ];
}

export function shapeMatrix(cal: Calibration): Mat3 | null {
  const { radii, axes } = cal;
  const out: Mat3 = [[0, 0, 0], [0, 0, 0], [0, 0, 0]];
  if (radii && axes) {
    for (let r = 0; r < 3; r++) {
      for (let c = 0; c < 3; c++) {
        let sum = 0;
        for (let k = 0; k < 3; k++) sum += axes[r][k] * radii[k] * radii[k] * axes[c][k];
        out[r][c] = sum;
      }
    }
    return out;
  }
  const a = cal.soft_iron;
  const ata: Mat3 = [[0, 0, 0], [0, 0, 0], [0, 0, 0]];
  for (let r = 0; r < 3; r++) {
    for (let c = 0; c < 3; c++) {
      ata[r][c] = a[0][r] * a[0][c] + a[1][r] * a[1][c] + a[2][r] * a[2][c];
    }
  }
  const inv = inverse3(ata);
  if (!inv) return null;
  const f2 = cal.field_strength * cal.field_strength;
  return inv.map((row) => row.map((x) => x * f2)) as Mat3;
}

// Points of the closed outline of an ellipse with 2×2 shape block of `sigma` at (i, j), centred
// at (ci, cj). Returns [] when the block is not positive definite (a broken calibration).
export function outline(sigma: Mat3, i: number, j: number, ci: number, cj: number,
  steps = 160): [number, number][] {
  const sii = sigma[i][i], sij = sigma[i][j], sjj = sigma[j][j];
  if (!(sii > 0)) return [];
  const l11 = Math.sqrt(sii), l21 = sij / l11, rest = sjj - l21 * l21;
  if (!(rest > 0)) return [];
  const l22 = Math.sqrt(rest);
  const points: [number, number][] = [];
  for (let s = 0; s <= steps; s++) {
    const t = (2 * Math.PI * s) / steps;
    const u = Math.cos(t), v = Math.sin(t);
    points.push([ci + l11 * u, cj + l21 * u + l22 * v]);
  }
  return points;
}

export function sphereShape(radius: number): Mat3 {
  const r2 = radius * radius;
  return [[r2, 0, 0], [0, r2, 0], [0, 0, r2]];
}
