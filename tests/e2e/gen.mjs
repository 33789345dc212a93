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

// Returns [[x,y,z], …] of `count` samples.
export function batch({ seed, count = 400, coverage = 'full', truth = DEFAULT_TRUTH }) {
  const rand = rng(seed);
  const { field, offset, softIron: s, noise } = truth;
  const out = [];
  for (let k = 0; k < count; k++) {
    const u = direction(rand, coverage);
    const h = u.map((c) => c * field);
    out.push([0, 1, 2].map((r) =>
      s[r][0] * h[0] + s[r][1] * h[1] + s[r][2] * h[2] + offset[r] + noise * gaussian(rand)));
  }
  return out;
}

export function toCsv(samples) {
  return 'x,y,z\n' + samples.map((p) => p.map((v) => v.toFixed(6)).join(',')).join('\n') + '\n';
}
