// The alignment of the magnetometer with the accelerometer (calibration.alignment, docs/alignment.md):
// the axis map and its handedness, whether the alignment is identified (or why not), the
// misalignment, the dip and the dip residual, the predicted heading error, the samples it used,
// and the per-sample dip residual plot. Shown only for a calibration that has an alignment: a
// magnetometer-only calibration gets nothing (no empty box).
import { h } from '../dom';
import { alignmentReasonText, degrees, num, vec } from '../format';
import { dipResidualPlot } from '../plots/dip';
import type { Alignment, AlignmentSummary, Calibration } from '../types';

// Digits of the dip: 4 significant (a dip of 60° with a 1σ of 0.03° needs the hundredths).
export const DIP_DIGITS = 4;

function samplesText(al: Alignment): string {
  const given = al.samples ?? al.dip_residuals_deg?.length;
  const rejected = al.rejected?.length ?? 0;
  return `${al.static_samples ?? '—'} quasi-static${given !== undefined ? ` of ${given}` : ''}; ` +
    `${al.samples_used ?? '—'} used, ${rejected} rejected (dip inconsistent)`;
}

// Why the field in the IMU frame can or cannot be used: both the calibration accepted and the
// alignment identified (docs/alignment.md "The rule").
function imuFrameText(cal: Calibration, al: Alignment): string {
  if (cal.accepted && al.identified) return 'usable: calibration accepted and alignment identified';
  if (!cal.accepted) return 'not usable: the magnetometer calibration was refused';
  return 'not usable yet: the alignment is not identified (the magnetometer calibration stays usable in its own frame)';
}

export function alignmentFacts(cal: Calibration, al: Alignment): HTMLElement {
  const row = (term: string, value: string, testid?: string) =>
    [h('dt', null, term), h('dd', testid ? { 'data-testid': testid } : null, value)];
  const angles = al.misalignment_angles_deg;
  const anglesStd = al.misalignment_angles_std_deg;
  const heading = al.heading_std_alignment_deg !== undefined || al.heading_std_magnetometer_deg !== undefined
    ? ` (alignment ${degrees(al.heading_std_alignment_deg)}, magnetometer ${degrees(al.heading_std_magnetometer_deg)})` : '';
  const mapOnly = al.axis_map_dip_residual_deg !== undefined ? ` (axis map alone: ${degrees(al.axis_map_dip_residual_deg)})` : '';
  return h('dl', { class: 'facts' },
    ...row('Axis map (accelerometer x, y, z)', `${al.axis_map}${al.handedness ? ` (${al.handedness}-handed)` : ''}`, 'axis-map'),
    ...row('Identified', al.identified ? 'yes' : `no${al.reasons?.length ? ` (${al.reasons.join(', ')})` : ''}`, 'alignment-identified'),
    ...row('Misalignment', degrees(al.misalignment_deg, al.misalignment_std_deg), 'misalignment'),
    ...row('Misalignment about x / y / z', angles
      ? `${vec(angles)}${anglesStd ? ` ± ${vec(anglesStd, 2)}` : ''}°` : '—'),
    ...row('Dip', degrees(al.dip_deg, al.dip_std_deg, DIP_DIGITS), 'dip'),
    ...row('Dip residual (rms)', `${degrees(al.dip_residual_deg)}${mapOnly}`, 'dip-residual'),
    ...row('Heading 1σ (predicted)', `${degrees(al.heading_std_deg)}${heading}`, 'heading-std'),
    ...row('Samples', samplesText(al)),
    ...row('Map contrast', al.map_contrast !== undefined ? `${num(al.map_contrast)} (runner-up axis map’s dip scatter / this one’s)` : '—'),
    ...row('Field in the IMU frame', imuFrameText(cal, al)));
}

// The alignment's reasons in words and its notes, as reasonList does for the calibration.
function alignmentReasons(al: Alignment): HTMLElement | null {
  const reasons = al.reasons ?? [];
  const notes = al.notes ?? [];
  if (reasons.length === 0 && notes.length === 0) return null;
  return h('div', { class: 'reasons' },
    reasons.length > 0 && h('ul', { class: 'reason-list' }, ...reasons.map((r) =>
      h('li', null, h('code', null, r), ' — ', alignmentReasonText(r)))),
    notes.length > 0 && h('ul', { class: 'note-list muted' }, ...notes.map((n) => h('li', null, n))));
}

// Facts, reasons and the dip residual plot; null for a calibration without an alignment.
export function alignmentBlock(cal: Calibration): HTMLElement | null {
  const al = cal.alignment;
  if (!al) return null;
  return h('div', { class: 'alignment', 'data-testid': 'alignment' },
    alignmentFacts(cal, al), alignmentReasons(al), dipResidualPlot(al));
}

// One line per calibration where calibrations are listed (the overview's devices and suit
// members): the axis map, and the misalignment ± 1σ when identified or "not identified" when not.
// Null for a magnetometer-only calibration (nothing shown, not a placeholder).
export function alignmentBrief(al: AlignmentSummary | null | undefined): HTMLElement | null {
  if (!al) return null;
  return h('span', { class: 'alignment-brief', 'data-testid': 'alignment-brief',
    title: 'Axis map: accelerometer x, y, z in terms of the magnetometer’s axes' },
    h('code', { 'data-testid': 'alignment-axis-map' }, al.axis_map), ' ',
    al.identified
      ? h('span', { class: 'alignment-detail muted' }, `misalignment ${degrees(al.misalignment_deg, al.misalignment_std_deg)}`)
      : h('span', { class: 'alignment-detail not-identified' }, 'not identified'));
}
