// Device page: current calibration, upload, its alignment with the accelerometer (when the batch
// had accelerometer samples), the current batch's raw vs calibrated samples with the
// fitted outlines, its coverage map, the drift verdict and repeatability, the offset vs
// temperature with the thermal model, the export menu, and the history charts and table.
import { EXPORT_TARGETS, exportCalibration, getCalibration, getDrift, getHistory, getSamples, getThermal, isAuthError, refit, UNAVAILABLE, type Maybe } from '../api';
import { clear, h } from '../dom';
import { age, ageOf, dateTime, degrees, num, reasonText, unitLabel, vec } from '../format';
import { coverageMap } from '../plots/coverage';
import { historyCharts, type HistoryPoint } from '../plots/history';
import { projections } from '../plots/projections';
import { thermalBlock } from '../plots/thermal';
import type { AlignmentQuantity, AlignmentSummary, CalibrationFetch, DriftAlignment, Drift, HistoryItem, Thermal, Vec3 } from '../types';
import { badge, judge, MAX_AGE_SECONDS, MAX_AGE_TEXT } from '../verdict';
import { alignmentBlock, DIP_DIGITS } from './alignment';
import { errorBox, factList, loading, reasonList, section } from './common';
import { uploadForm } from './upload';

// Rows of the history table: enough to see a pattern of refusals; the charts show all.
const HISTORY_TABLE_ROWS = 50;

function toTime(rfc3339?: string | null): number | null {
  if (!rfc3339) return null;
  const t = Date.parse(rfc3339);
  return Number.isNaN(t) ? null : t / 1000;
}

// The misalignment and dip of an identified alignment (the others tell nothing about the
// mounting: the drift analysis leaves them out too, docs/alignment.md "Over time").
function alignmentPoint(al: AlignmentSummary | undefined): Partial<HistoryPoint> {
  if (!al || !al.identified) return {};
  return { misalignment: al.misalignment_deg, misalignmentStd: al.misalignment_std_deg,
    dip: al.dip_deg, dipStd: al.dip_std_deg };
}

function historyPoints(history: HistoryItem[], drift: Maybe<Drift>): HistoryPoint[] {
  if (drift && drift !== UNAVAILABLE && drift.series?.length) {
    return drift.series.flatMap((p) => {
      const time = toTime(p.recorded_at);
      return time === null ? [] : [{ time, offset: p.offset, offsetStd: p.offset_std, radii: p.radii,
        radiiStd: p.radii_std, rmse: p.rmse, ...alignmentPoint(p.alignment) }];
    });
  }
  return history.flatMap((item) => {
    const time = toTime(item.recorded_at ?? item.created_at);
    return item.accepted && item.offset && time !== null
      ? [{ time, offset: item.offset, radii: item.radii, rmse: item.rmse, ...alignmentPoint(item.alignment) }] : [];
  });
}

// One alignment quantity's step from session to session: the newest against the weighted mean of
// the earlier calibrations of its segment, with its D² and the bound it is judged by.
function alignmentChange(q: AlignmentQuantity | undefined, digits = 3): string {
  if (!q) return '—';
  if (q.count < 2) return `${degrees(q.newest_deg, null, digits)} (no earlier calibration of this mounting to compare with)`;
  return `${degrees(q.newest_deg, null, digits)}, change ${degrees(q.change_deg)} from ${degrees(q.reference_deg, null, digits)} ` +
    `(D² ${num(q.mahalanobis_squared)}, bound ${num(q.step_bound)}${q.step ? ': a step' : ''}${q.trend ? '; trending' : ''}) ` +
    `over ${q.count} calibrations, τ ${q.scatter ? degrees(q.scatter.tau) : '—'}`;
}

// The drift section's alignment rows, when the newest calibration has an identified alignment.
function alignmentDriftRows(al: DriftAlignment): HTMLElement[] {
  const mounting = al.axis_map + (al.axis_map_changed ? ` (changed from ${al.previous_axis_map ?? 'another map'})` : '') +
    (al.remounted ? ' — remounted: recalibrate' : '');
  return [
    h('dt', null, 'Mounting (axis map)'), h('dd', { 'data-testid': 'drift-axis-map' }, mounting),
    h('dt', null, 'Misalignment'), h('dd', { 'data-testid': 'drift-misalignment' }, alignmentChange(al.misalignment)),
    h('dt', null, 'Dip'), h('dd', { 'data-testid': 'drift-dip' }, alignmentChange(al.dip, DIP_DIGITS) +
      (al.environment_changed ? ' — magnetic environment changed: recalibrate where the takes are recorded' : '')),
  ];
}

function driftBlock(drift: Maybe<Drift>, unit: string): HTMLElement {
  if (drift === UNAVAILABLE) return h('p', { class: 'muted' }, 'Drift tracking is not available on this server.');
  if (drift === null || drift.count === 0) return h('p', { class: 'muted' }, 'No accepted calibrations to compare yet.');
  const verdict = drift.verdict === 'stable' ? (drift.stale ? 'stale' : 'ready') : 'drifting';
  const label = drift.verdict === 'stable' ? (drift.stale ? 'Stable but stale' : 'Stable')
    : drift.verdict === 'recalibrate' ? 'Recalibrate' : 'Drifting';
  const change = drift.latest_change;
  const rep = drift.repeatability;
  const tau = drift.scatter?.offset;
  const leftOut = (drift.left_out_units ?? 0) + (drift.left_out_temperature ?? 0);
  return h('div', { class: 'drift', 'data-testid': 'drift' },
    h('div', { class: 'result-head' }, badge(verdict, label),
      h('p', { class: 'result-title' }, drift.reason ?? '')),
    h('dl', { class: 'facts' },
      h('dt', null, 'Calibrations compared'), h('dd', null, String(drift.count) +
        (leftOut > 0 ? ` (${leftOut} left out: ${drift.left_out_units ?? 0} of another unit, ${drift.left_out_temperature ?? 0} without temperature)` : '')),
      h('dt', null, 'Repeatability (1σ of a repeat calibration)'), h('dd', { 'data-testid': 'repeatability' },
        rep?.offset_total_std ? `offset ${vec(rep.offset_total_std, 2)} ${unit}` : '—'),
      h('dt', null, 'Session scatter τ'), h('dd', null, tau ? `${num(tau.tau)} ${unit} per axis (prior ${num(tau.prior_tau)}, ` +
        `from history ${tau.history_tau === null || tau.history_tau === undefined ? 'none yet' : num(tau.history_tau)})` : '—'),
      h('dt', null, 'Temperature'), h('dd', null, drift.thermally_compensated && drift.thermal
        ? `offsets compared at ${num(drift.thermal.reference_c)} °C (thermal model)` : 'offsets compared as measured'),
      h('dt', null, 'Latest change of offset'), h('dd', null, change?.offset_delta ? `${vec(change.offset_delta)} ${unit}` : '—'),
      h('dt', null, 'Mahalanobis distance'), h('dd', null, num(change?.mahalanobis)),
      h('dt', null, 'Repeatability of offset (rms)'), h('dd', null, rep?.offset_rmse ? `${vec(rep.offset_rmse, 2)} ${unit}` : '—'),
      h('dt', null, 'Repeatability of radii (rms)'), h('dd', null, rep?.radii_rmse ? `${vec(rep.radii_rmse, 2)} ${unit}` : '—'),
      ...(drift.alignment ? alignmentDriftRows(drift.alignment) : []),
      h('dt', null, 'Stale'), h('dd', { 'data-testid': 'stale' }, (drift.stale ? `yes (${(drift.stale_reasons ?? []).join(', ')})` : 'no') +
        ` — max age ${MAX_AGE_TEXT}`)));
}

// The export menu: a target, the counts per µT the count targets (and a counts calibration) need,
// and a download; then what the target cannot represent, as the server says it.
function exportMenu(id: string): HTMLElement {
  const target = h('select', { id: 'export-target', 'data-testid': 'export-target' },
    ...EXPORT_TARGETS.map((t) => h('option', { value: t }, t)));
  const counts = h('input', { id: 'export-counts', type: 'text', inputmode: 'decimal', placeholder: 'e.g. 6.67', size: 8 });
  const result = h('div', { 'data-testid': 'export-result', 'aria-live': 'polite' });
  const download = async (event: Event) => {
    event.preventDefault();
    clear(result);
    try {
      const file = await exportCalibration(id, target.value, { counts_per_ut: counts.value.trim() });
      const url = URL.createObjectURL(file.blob);
      const link = h('a', { href: url, download: file.filename }, file.filename);
      document.body.append(link);
      link.click();
      link.remove();
      setTimeout(() => URL.revokeObjectURL(url), 60_000);
      result.append(h('p', { class: 'muted' }, `Downloaded ${file.filename}.`),
        file.lost.length > 0
          ? h('div', { class: 'alert alert-warn', role: 'note', 'data-testid': 'export-lost' },
            h('strong', null, `What ${target.value} cannot hold:`), h('ul', null, ...file.lost.map((s) => h('li', null, s))))
          : h('p', { class: 'muted', 'data-testid': 'export-lost' }, 'Nothing is lost in this format.'));
    } catch (err) {
      result.append(errorBox(err, `export to ${target.value}`));
    }
  };
  return h('form', { class: 'export-menu', 'data-testid': 'export-menu', onsubmit: download },
    h('label', { for: 'export-target' }, 'Export for '), target, ' ',
    h('label', { for: 'export-counts' }, 'counts per µT '), counts, ' ',
    h('button', { type: 'submit' }, 'Download'), result);
}

function thermalSection(thermal: Maybe<Thermal>, drift: Maybe<Drift>): HTMLElement {
  if (thermal === UNAVAILABLE) return h('p', { class: 'muted' }, 'Thermal models are not available on this server.');
  if (thermal === null) return h('p', { class: 'muted' }, 'No calibrations yet.');
  return thermalBlock(thermal, drift && drift !== UNAVAILABLE ? drift.series : []);
}

// A refused batch whose fit could not run is stored with zero rmse and field: show those as none.
function fitted(item: HistoryItem): boolean {
  return item.accepted || (item.field_strength ?? 0) > 0;
}

// The alignment cells of a history row: axis map, misalignment and dip (each ± 1σ), or why none.
function alignmentCells(item: HistoryItem): HTMLElement[] {
  const al = item.alignment;
  if (!al) return [h('td', null, '—'), h('td', { class: 'num' }, '—'), h('td', { class: 'num' }, '—')];
  return [h('td', null, al.axis_map + (al.identified ? '' : ' (not identified)')),
    h('td', { class: 'num' }, degrees(al.misalignment_deg, al.misalignment_std_deg)),
    h('td', { class: 'num' }, degrees(al.dip_deg, al.dip_std_deg, DIP_DIGITS))];
}

function historyTable(history: HistoryItem[], currentId: number | undefined): HTMLElement {
  const rows = history.slice(0, HISTORY_TABLE_ROWS);
  // Alignment columns only for a device some of whose batches carried accelerometer samples.
  const aligned = rows.some((item) => item.alignment);
  return h('div', { class: 'table-wrap' },
    h('table', { class: 'history' },
      h('caption', null, history.length > rows.length
        ? `Newest ${rows.length} of ${history.length} batches` : `All ${history.length} batches, newest first`),
      h('thead', null, h('tr', null, ...['Batch', 'Recorded', 'Verdict', 'Model', 'RMSE', 'Field F', 'Temp °C',
        ...(aligned ? ['Axis map', 'Misalignment', 'Dip'] : []), 'Reasons']
        .map((t) => h('th', { scope: 'col' }, t)))),
      h('tbody', null, ...rows.map((item) => h('tr', null,
        h('th', { scope: 'row' }, `#${item.batch_id}`, item.batch_id === currentId ? h('span', { class: 'tag' }, 'current') : null),
        h('td', null, dateTime(item.recorded_at ?? item.created_at)),
        h('td', null, badge(item.accepted ? 'ready' : 'refused', item.accepted ? 'accepted' : 'refused')),
        h('td', null, item.model ?? '—'),
        h('td', { class: 'num' }, fitted(item) ? num(item.rmse) : '—'),
        h('td', { class: 'num' }, fitted(item) ? num(item.field_strength) : '—'),
        h('td', { class: 'num' }, num(item.temperature_c ?? undefined)),
        ...(aligned ? alignmentCells(item) : []),
        h('td', null, (item.reasons ?? []).join(', ') || '—'))))));
}

async function samplesBlock(target: HTMLElement, coverageTarget: HTMLElement, id: string,
  current: CalibrationFetch): Promise<void> {
  try {
    const samples = await getSamples(id, current.batch_id);
    clear(target);
    target.append(projections(samples, current.calibration));
    clear(coverageTarget);
    coverageTarget.append(coverageMap(current.calibration, samples));
  } catch (err) {
    clear(target);
    target.append(errorBox(err, `load the samples of batch #${current.batch_id}`));
    clear(coverageTarget);
    coverageTarget.append(coverageMap(current.calibration, null));
  }
}

async function dataSections(target: HTMLElement, currentSlot: HTMLElement, id: string,
  head: HTMLElement): Promise<void> {
  const [current, history, drift, thermal] = await Promise.all([
    getCalibration(id), getHistory(id), getDrift(id, MAX_AGE_SECONDS).catch(() => UNAVAILABLE as Maybe<Drift>),
    getThermal(id).catch(() => UNAVAILABLE as Maybe<Thermal>)]);
  const cal = current?.calibration;
  const unit = unitLabel(cal?.unit);
  const judgement = judge({ device_id: id, batches: history.length,
    current: current ? { batch_id: current.batch_id, recorded_at: current.recorded_at } : null }, drift);
  clear(head);
  head.append(badge(judgement.verdict, judgement.label), judgement.why && h('span', { class: 'muted' }, judgement.why));

  const newest = history[0];
  const points = historyPoints(history, drift);
  const refusedNewer = newest && !newest.accepted && newest.batch_id !== current?.batch_id ? newest : null;
  const samples = h('div', null, current || newest ? loading('samples') : h('p', { class: 'muted' }, 'No batches yet.'));
  const coverage = h('div', null, current || newest ? loading('coverage') : h('p', { class: 'muted' }, 'No batches yet.'));
  const alignment = cal ? alignmentBlock(cal) : null;
  clear(target);
  currentSlot.replaceChildren(
    section('Current calibration', 'current-title',
      current && cal ? h('div', null,
        h('p', { class: 'muted' }, `Batch #${current.batch_id}, recorded ${dateTime(current.recorded_at)} (${age(current.age_seconds ?? ageOf(current.recorded_at))} ago)` +
          (current.temperature_c !== undefined && current.temperature_c !== null ? `, ${num(current.temperature_c)} °C` : '')),
        factList(cal), cal.model_reason && h('p', { class: 'muted small' }, `Model: ${cal.model_reason}`),
        exportMenu(id))
        : h('p', null, history.length > 0 ? 'Every batch so far was refused — see the history below.' : 'No batches yet.'),
      current && refusedNewer && h('div', { class: 'alert alert-warn', role: 'note' },
        h('strong', null, `Newest batch #${refusedNewer.batch_id} was refused`),
        ` (${dateTime(refusedNewer.recorded_at)}): ${(refusedNewer.reasons ?? []).join(', ') || 'no reason given'}. The calibration above stays in force.`)));
  target.append(
    ...(alignment ? [section('Alignment with the accelerometer', 'alignment-title', alignment)] : []),
    section(current ? `Batch #${current.batch_id}: raw vs calibrated`
      : newest ? `Batch #${newest.batch_id} (refused): raw samples` : 'Raw vs calibrated', 'proj-title', samples),
    h('div', { class: 'two-col wide-left' },
      section('Coverage', 'coverage-title', coverage, cal ? reasonList(cal) : null),
      section('Drift', 'drift-title', driftBlock(drift, unit))),
    section('Offset vs temperature', 'thermal-title', thermalSection(thermal, drift)),
    section('History', 'history-title',
      points.length > 0 ? historyCharts(points, cal?.unit)
        : h('p', { class: 'muted' }, history.length > 0 ? 'No accepted calibrations to chart yet.' : 'No history yet.'),
      history.length > 0 && historyTable(history, current?.batch_id)));
  if (current) await samplesBlock(samples, coverage, id, current);
  else if (newest) await rawOnlyBlock(samples, coverage, id, newest);
}

const FITTED_MODELS = ['offset', 'diagonal', 'full'];

// The coverage map of a refused batch: its stored fit is not served, so the server fits the stored
// samples again (POST /v1/fit, same unit and the model it fitted; nothing stored) and the map
// shows that fit's cells, said so in the caption.
async function refusedCoverage(target: HTMLElement, raw: Vec3[], newest: HistoryItem): Promise<void> {
  try {
    const model = FITTED_MODELS.includes(newest.model ?? '') ? newest.model as string : 'auto';
    const fit = await refit(raw, newest.unit ?? 'uT', model);
    clear(target);
    target.append(coverageMap(fit, raw),
      h('p', { class: 'muted small' }, `Batch #${newest.batch_id} was refused; its cells as the server’s fit finds ` +
        'them in the stored samples (fitted again on request, not stored).'));
  } catch (err) {
    clear(target);
    target.append(isAuthError(err)
      ? h('p', { class: 'muted' }, 'The coverage map of a refused batch is fitted again on request (POST /v1/fit), which needs a token with the write role.')
      : errorBox(err, `map the coverage of batch #${newest.batch_id}`));
  }
}

// A device without an accepted calibration: its newest batch's raw samples with the reasons it was
// refused (not calibrated: a refused fit is not one to calibrate with), and its coverage map.
async function rawOnlyBlock(target: HTMLElement, coverageTarget: HTMLElement, id: string,
  newest: HistoryItem): Promise<void> {
  let raw: Vec3[];
  try {
    raw = await getSamples(id, newest.batch_id);
  } catch (err) {
    clear(target);
    target.append(errorBox(err, `load the samples of batch #${newest.batch_id}`));
    clear(coverageTarget);
    return;
  }
  clear(target);
  target.append(
    h('p', { class: 'muted' }, `Refused: ${(newest.reasons ?? []).map(reasonText).join(' ') || 'no reason given'}`),
    projections(raw, null));
  await refusedCoverage(coverageTarget, raw, newest);
}

export async function renderDevice(root: HTMLElement, id: string): Promise<void> {
  const head = h('div', { class: 'device-verdict' }, loading('verdict'));
  const data = h('div', { class: 'device-data' });
  const currentSlot = h('div', { class: 'slot' }, loading('calibration'));
  const uploadResult = h('div', { class: 'card upload-card-result', hidden: true });
  const refresh = () => dataSections(data, currentSlot, id, head).catch((err) => {
    clear(currentSlot); currentSlot.append(errorBox(err, `load device ${id}`));
  });
  clear(root);
  root.append(
    h('nav', { class: 'crumbs', 'aria-label': 'Breadcrumb' }, h('a', { href: '#/' }, '← All devices')),
    h('div', { class: 'page-head' }, h('h1', { tabindex: '-1' }, h('span', { class: 'muted' }, 'Device '), id), head),
    h('div', { class: 'two-col' }, currentSlot,
      section('Upload a batch', 'upload-title', uploadForm({ deviceId: id, resultTarget: uploadResult,
        onUploaded: () => { uploadResult.hidden = false; void refresh(); } }))),
    uploadResult,
    data);
  await refresh();
}
