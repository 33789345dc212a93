// Number, time and reason formatting shared by the pages.
import type { Vec3 } from './types';

export function num(value: number | null | undefined, digits = 3): string {
  if (value === null || value === undefined || !Number.isFinite(value)) return '—';
  const abs = Math.abs(value);
  if (abs !== 0 && (abs >= 1e5 || abs < 1e-3)) return value.toExponential(digits - 1);
  return Number(value.toPrecision(digits)).toString();
}

export function vec(v: Vec3 | null | undefined, digits = 3): string {
  return v ? v.map((x) => num(x, digits)).join(' / ') : '—';
}

export function unitLabel(unit: string | undefined): string {
  if (!unit) return '';
  return unit === 'uT' ? 'µT' : unit;
}

const SECONDS = [
  [86400 * 365, 'y'], [86400 * 30, 'mo'], [86400, 'd'], [3600, 'h'], [60, 'min'], [1, 's'],
] as const;

// "3 d", "5 h", "42 s" — the coarsest unit that gives at least 1.
export function age(seconds: number | null | undefined): string {
  if (seconds === null || seconds === undefined || !Number.isFinite(seconds)) return '—';
  if (seconds < 0) return 'in the future';
  for (const [size, label] of SECONDS) {
    if (seconds >= size) return `${Math.floor(seconds / size)} ${label}`;
  }
  return '0 s';
}

export function ageOf(rfc3339: string | null | undefined, now = Date.now()): number | null {
  if (!rfc3339) return null;
  const t = Date.parse(rfc3339);
  return Number.isNaN(t) ? null : (now - t) / 1000;
}

export function dateTime(rfc3339: string | null | undefined): string {
  if (!rfc3339) return '—';
  const t = new Date(rfc3339);
  if (Number.isNaN(t.getTime())) return rfc3339;
  return t.toISOString().replace('T', ' ').replace(/\.\d+Z$|Z$/, ' UTC');
}

// Plain words for the stable reason strings of the contract, saying what to do about each.
const REASONS: Record<string, string> = {
  too_few_samples: 'Too few samples — record for longer.',
  insufficient_coverage: 'Too few orientations covered — turn the sensor toward the empty cells.',
  degenerate_geometry: 'Samples lie (nearly) in one plane — rotate about more than one axis.',
  residual_too_high: 'Residual too high — a disturbance nearby (steel, a laptop) or a noisy sensor.',
  implausible_field: 'Field strength implausible for Earth’s field or the reference given.',
  implausible_soft_iron: 'Soft-iron matrix implausible — check the mount for magnetised parts.',
  uncertainty_too_high: 'Offset or radii too uncertain — add samples and orientations.',
};

export function reasonText(reason: string): string {
  return REASONS[reason] ?? reason.replace(/_/g, ' ');
}

// The alignment's reasons (docs/alignment.md "The rule"): the same stable strings, said for the
// accelerometer alignment rather than the magnetometer fit.
const ALIGNMENT_REASONS: Record<string, string> = {
  too_few_samples: 'Fewer than 50 quasi-static samples with a consistent dip — hold the sensor still in more attitudes.',
  alignment_unobservable: 'The attitudes do not determine the rotation — turn the sensor about more than one axis (not only about the vertical).',
  inconsistent_dip: 'Too many samples disagree on the dip — a magnetic disturbance nearby, or magnetometer and accelerometer not sampled together.',
};

export function alignmentReasonText(reason: string): string {
  return ALIGNMENT_REASONS[reason] ?? reason.replace(/_/g, ' ');
}

// "2.01 ± 0.052°": an angle and its 1σ in degrees; "—" when the angle is missing.
export function degrees(value: number | null | undefined, std?: number | null, digits = 3): string {
  if (value === null || value === undefined || !Number.isFinite(value)) return '—';
  return `${num(value, digits)}${std !== null && std !== undefined && Number.isFinite(std) ? ` ± ${num(std, 2)}` : ''}°`;
}
