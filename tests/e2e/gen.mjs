// Seeded generator of magnetometer batches with known ground truth, for the e2e test's seed data.
//
// raw = S·(F·u) + b + n, with u a direction on the unit sphere, S a symmetric soft-iron distortion
// near I, b the hard-iron offset, F the field strength, n Gaussian noise of standard deviation
// `noise` per axis. `coverage` picks the directions: 'full' (uniform on the sphere, what a good
// calibration tumble gives), 'planar' (yaw only: u in the horizontal plane plus noise — the set a
// calibration service must refuse), or 'cap' (only the upper hemisphere).

// mulberry32: tiny, fast, good enough to make reproducible test data.
export function rng(seed) {
  let a = seed >>> 0;
  return () => {
    a = (a + 0x6d2b79f5) >>> 0;
    let t = a;
    t = Math.imul(t ^ (t >>> 15), t | 1);
    t ^= t + Math.imul(t ^ (t >>> 7), t | 61);
    return ((t ^ (t >>> 14)) >>> 0) / 4294967296;
  };
}

function gaussian(rand) {
  const u = Math.max(rand(), 1e-12), v = rand();
  return Math.sqrt(-2 * Math.log(u)) * Math.cos(2 * Math.PI * v);
}

function direction(rand, coverage) {
  if (coverage === 'planar') {
    const t = 2 * Math.PI * rand();
    return [Math.cos(t), Math.sin(t), 0];
  }
  const z = coverage === 'cap' ? rand() : 2 * rand() - 1;
  const t = 2 * Math.PI * rand();
  const r = Math.sqrt(1 - z * z);
  return [r * Math.cos(t), r * Math.sin(t), z];
}

export const DEFAULT_TRUTH = {
  field: 48,                       // µT, mid-latitude Earth field
  offset: [12.5, -7.25, 20],       // µT
  softIron: [[1.08, 0.03, -0.02], [0.03, 0.94, 0.015], [-0.02, 0.015, 1.01]],
  noise: 0.15,                     // µT per axis, an MPU-9250 class sensor at rest
};

// Returns { samples: [[x,y,z], …], directions: [[ux,uy,uz], …] }: `count` samples and the true
// unit field direction of each (the ground truth the expectations below are computed from).
export function batchWithDirections({ seed, count = 400, coverage = 'full', truth = DEFAULT_TRUTH }) {
  const rand = rng(seed);
  const { field, offset, softIron: s, noise } = truth;
  const samples = [], directions = [];
  for (let k = 0; k < count; k++) {
    const u = direction(rand, coverage);
    const h = u.map((c) => c * field);
    directions.push(u);
    samples.push([0, 1, 2].map((r) =>
      s[r][0] * h[0] + s[r][1] * h[1] + s[r][2] * h[2] + offset[r] + noise * gaussian(rand)));
  }
  return { samples, directions };
}

// Returns [[x,y,z], …] of `count` samples.
export function batch(options) {
  return batchWithDirections(options).samples;
}

// The coverage cell of a direction in the layout fit.hpp documents (9 rings of constant z from the
// +z pole holding 3, 9, 14, 16, 16, 16, 14, 9, 3 equal-area cells; ring boundaries at z = 1 − 2C/100
// with C the cells above; sectors of φ = atan2(y, x) ∈ [0, 2π) from φ = 0). Written here from that
// description, independently of the engine and of the dashboard's copy.
const RINGS = [3, 9, 14, 16, 16, 16, 14, 9, 3];
export function coverageCell([x, y, z]) {
  const n = Math.hypot(x, y, z);
  let ring = 0, first = 0;
  while (ring < RINGS.length - 1 && z / n < 1 - 2 * (first + RINGS[ring]) / 100) first += RINGS[ring++];
  let phi = Math.atan2(y, x);
  if (phi < 0) phi += 2 * Math.PI;
  return first + Math.min(RINGS[ring] - 1, Math.floor(phi / (2 * Math.PI) * RINGS[ring]));
}

// The cells holding none of `directions`, ascending.
export function emptyCells(directions) {
  const filled = new Set(directions.map(coverageCell));
  return Array.from({ length: 100 }, (_, k) => k).filter((k) => !filled.has(k));
}

export function toCsv(samples) {
  return 'x,y,z\n' + samples.map((p) => p.map((v) => v.toFixed(6)).join(',')).join('\n') + '\n';
}

// The 6-column upload (docs/api-contract.md "Accelerometer samples"): the header, then the
// magnetometer's three values and the accelerometer's on each line.
export function toImuCsv(samples, accel) {
  return 'mx,my,mz,ax,ay,az\n' + samples.map((m, k) => [...m, ...accel[k]].map((v) => v.toFixed(6)).join(',')).join('\n') + '\n';
}

// What a calibration service must answer for a batch generated here, derived from how it was
// generated (ground truth), never from the server's answer. For the default truth (F ≈ 48 µT,
// σ = 0.15 µT, 400 samples):
//   full    directions uniform on the sphere: coverage ≈ 100 %, residual ≈ σ = 0.3 % of F, offset
//           1σ ≈ σ·√(3/N) = 0.013 µT (0.03 % of F), soft-iron axis ratio 1.15 → accepted;
//   cap     the upper hemisphere (z ≥ 0): no sample in rings 5–8 (z < −0.16, cells 58–99), about 8
//           per cell above, so ≈ 58 % of the cells hold samples (≥ 25 %); the offset along z is the
//           worst determined, σ·√(12/N) = 0.026 µT (0.05 % of F, limit 1 %) → accepted;
//   planar  yaw only (z = 0 plus noise): no ellipsoid is determined → refused, for
//           insufficient_coverage and/or degenerate_geometry.
// `emptyCells` are the cells the true directions miss (the calibrated directions of an accepted fit
// are the true ones to within its error, ≪ the 20° cells).
export function expectedFit(coverage, directions) {
  const empty = directions ? emptyCells(directions) : undefined;
  switch (coverage) {
    case 'full':
    case 'cap': return { accepted: true, reasons: [], emptyCells: empty };
    case 'planar': return { accepted: false, reasonsAnyOf: ['insufficient_coverage', 'degenerate_geometry'] };
    default: throw new Error(`no expectation for coverage '${coverage}'`);
  }
}

// The drift verdict of a second calibration whose offset moved by `moved` µT from the first, both
// `full` batches of the default truth: the change's D² = |Δb|²/(2σ_b² + s²) with the fits' offset
// 1σ σ_b ≈ 0.013 µT and the drift floor s = 0.1 % of F ≈ 0.048 µT, i.e. D² ≈ |Δb|²/0.0027:
// below 7.8 (stable) for |Δb| < 0.15 µT, above 16.3 (recalibrate) for |Δb| > 0.21 µT.
export function expectedDrift(moved) {
  const d2 = (moved * moved) / (2 * 0.013 * 0.013 + 0.048 * 0.048);
  return d2 >= 16.266 ? 'recalibrate' : d2 >= 7.815 ? 'drifting' : 'stable';
}

// ---- accelerometer + magnetometer (an MPU-9250-like IMU at rest in many attitudes) -------------
//
// World frame NED (x north, y east, z down). The Earth field h = F·(cos dip, 0, sin dip); at rest
// the accelerometer reads the specific force, +1 g up: a = Q·(0, 0, −1) in g, with Q the attitude
// (world → accelerometer frame), uniform over rotations. The magnetometer's axes sit at
// R = E·P from the accelerometer's (R maps magnetometer → accelerometer frame, as the server's
// `alignment.matrix`): P the signed axis permutation (MPU-9250's AK8963: accelerometer x = mag y,
// y = mag x, z = −mag z, "+y,+x,-z") and E a small mounting rotation. The magnetometer reads
// raw = S·Rᵀ·Q·h + b + n as the magnetometer-only generator above. Every `disturbEvery`-th sample
// (none by default) is taken mid-motion: its accelerometer reading is turned by `tiltDeg` (10°)
// about a random axis at the same |a| (a sideways jerk the |a| test cannot see), so its dip
// disagrees with the others by up to that much while its field magnitude is as good as any.

function matMul(a, b) {
  return a.map((row) => [0, 1, 2].map((c) => row[0] * b[0][c] + row[1] * b[1][c] + row[2] * b[2][c]));
}
function matVec(m, v) { return m.map((row) => row[0] * v[0] + row[1] * v[1] + row[2] * v[2]); }
function transpose(m) { return [0, 1, 2].map((r) => [0, 1, 2].map((c) => m[c][r])); }

// Rotation by `angle` radians about the unit `axis` (Rodrigues).
export function axisAngle(axis, angle) {
  const [x, y, z] = axis, c = Math.cos(angle), s = Math.sin(angle), t = 1 - c;
  return [[t * x * x + c, t * x * y - s * z, t * x * z + s * y],
    [t * x * y + s * z, t * y * y + c, t * y * z - s * x],
    [t * x * z - s * y, t * y * z + s * x, t * z * z + c]];
}

// Uniform random rotation (Shoemake's uniform unit quaternion).
function randomRotation(rand) {
  const u1 = rand(), u2 = 2 * Math.PI * rand(), u3 = 2 * Math.PI * rand();
  const a = Math.sqrt(1 - u1), b = Math.sqrt(u1);
  const [w, x, y, z] = [a * Math.sin(u2), a * Math.cos(u2), b * Math.sin(u3), b * Math.cos(u3)];
  return [[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
    [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
    [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]];
}

// "+y,+x,-z" → the signed permutation P whose row r picks the magnetometer axis of accelerometer r.
export function axisMapMatrix(map) {
  return map.split(',').map((term) => {
    const row = [0, 0, 0];
    row['xyz'.indexOf(term[1])] = term[0] === '-' ? -1 : 1;
    return row;
  });
}

export const MPU9250_TRUTH = {
  ...DEFAULT_TRUTH,
  noise: 0.5,                      // µT per axis (the simulated MPU-9250)
  dipDeg: 60,                      // a mid-latitude dip, north
  axisMap: '+y,+x,-z',             // AK8963 relative to the MPU-9250's accelerometer
  mountingDeg: 2,                  // the mounting error E: 2° (boards add 1–3°)
  mountingAxis: [0.48, -0.6, 0.64], // about this (unit) axis
  accelNoise: 0.003,               // g per axis (3 mg)
};

// Returns { samples: [[mx,my,mz], …], accel: [[ax,ay,az], …] (g, specific force), matrix: R,
// misalignmentDeg, disturbed: [indices] }: `count` static samples in uniform random attitudes.
export function imuBatch({ seed, count = 400, truth = MPU9250_TRUTH, disturbEvery = 0, tiltDeg = 10 }) {
  const rand = rng(seed);
  const { field, offset, softIron: s, noise, dipDeg, axisMap, mountingDeg, mountingAxis, accelNoise } = truth;
  const dip = (dipDeg * Math.PI) / 180;
  const earth = [field * Math.cos(dip), 0, field * Math.sin(dip)];
  const norm = Math.hypot(...mountingAxis);
  const mounting = axisAngle(mountingAxis.map((c) => c / norm), (mountingDeg * Math.PI) / 180);
  const matrix = matMul(mounting, axisMapMatrix(axisMap));
  const accelToMag = transpose(matrix);
  const samples = [], accel = [], disturbed = [];
  for (let k = 0; k < count; k++) {
    const q = randomRotation(rand);
    const disturb = disturbEvery > 0 && k % disturbEvery === disturbEvery - 1;
    const hMag = matVec(accelToMag, matVec(q, earth));
    samples.push([0, 1, 2].map((r) =>
      s[r][0] * hMag[0] + s[r][1] * hMag[1] + s[r][2] * hMag[2] + offset[r] + noise * gaussian(rand)));
    const up = matVec(q, [0, 0, -1]);
    const jerk = disturb ? axisAngle(direction(rand, 'full'), (tiltDeg * Math.PI) / 180) : null;
    if (disturb) disturbed.push(k);
    accel.push((jerk ? matVec(jerk, up) : up).map((c) => c + accelNoise * gaussian(rand)));
  }
  return { samples, accel, matrix, misalignmentDeg: mountingDeg, disturbed };
}
