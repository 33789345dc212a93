// Upload a CSV from the page: the server fits and stores it; the verdict, the coverage map and
// the before/after projections of the uploaded samples appear at once below the form. A file with
// accelerometer columns (the mx,my,mz,ax,ay,az header) also gets the accelerometer's sign
// convention asked and sent as `accel_convention`; a magnetometer-only file is sent as before,
// without it.
import { ApiError, uploadCsv } from '../api';
import { accelColumns, parseCsv, type AccelColumns } from '../csv';
import { clear, h } from '../dom';
import { coverageMap } from '../plots/coverage';
import { projections } from '../plots/projections';
import type { BatchResponse, Vec3 } from '../types';
import { badge } from '../verdict';
import { alignmentBlock } from './alignment';
import { errorBox, factList, reasonList } from './common';

const UNITS = [['uT', 'µT'], ['nT', 'nT'], ['mG', 'mG'], ['G', 'G'], ['counts', 'counts']];
const MODELS = [['auto', 'auto (best the data supports)'], ['full', 'full soft iron'],
  ['diagonal', 'diagonal'], ['offset', 'offset only']];
const DEVICE_ID_PATTERN = '[A-Za-z0-9._:\\-]{1,64}';
// The accelerometer's sign conventions of the contract (docs/alignment.md "What you record"), the
// server's default first: [value, label, what it means]. The data cannot tell them apart.
const ACCEL_CONVENTIONS = [
  ['specific_force', 'Specific force (default)', 'what a MEMS accelerometer reads at rest: +1 g on the axis pointing up'],
  ['gravity', 'Gravity', 'drivers that negate the reading: −1 g on the axis pointing up'],
];

let formCount = 0;

function select(id: string, name: string, options: string[][]): HTMLSelectElement {
  return h('select', { id, name }, ...options.map(([value, label]) => h('option', { value }, label)));
}

// The accelerometer sign choice, hidden until a file with accelerometer columns is chosen; `read()`
// gives the chosen value, `show()` shows or hides it for a file's columns.
function accelConventionChoice(idPrefix: string) {
  const radios = ACCEL_CONVENTIONS.map(([value], k) => h('input', { type: 'radio', id: `${idPrefix}-${value}`,
    name: 'accel_convention', value, checked: k === 0, 'aria-describedby': `${idPrefix}-${value}-hint` }));
  const warning = h('p', { class: 'alert alert-warn', 'data-testid': 'accel-header-warning', hidden: true },
    '6 columns without the header line mx,my,mz,ax,ay,az: the server refuses such a file (it never guesses ' +
    'which three columns are the magnetometer’s). Add that header line first.');
  const element = h('fieldset', { class: 'accel-convention', 'data-testid': 'accel-convention', hidden: true },
    h('legend', null, 'Accelerometer sign'),
    ...ACCEL_CONVENTIONS.map(([value, label, hint], k) => h('div', { class: 'choice' }, radios[k],
      h('label', { for: `${idPrefix}-${value}` }, label),
      h('small', { class: 'muted', id: `${idPrefix}-${value}-hint` }, ` — ${hint}`))),
    h('small', { class: 'muted' }, 'The data cannot tell the two apart: say which your driver uses.'),
    warning);
  return {
    element,
    show(columns: AccelColumns) { element.hidden = columns === 'none'; warning.hidden = columns !== 'unlabelled'; },
    read(): string { return radios.find((r) => r.checked)?.value ?? ACCEL_CONVENTIONS[0][0]; },
  };
}

function field(id: string, label: string, control: HTMLElement, hint?: string): HTMLElement {
  return h('div', { class: 'field' }, h('label', { for: id }, label), control,
    hint ? h('small', { class: 'muted', id: `${id}-hint` }, hint) : null);
}

export function resultPanel(res: BatchResponse, samples: Vec3[]): HTMLElement {
  const cal = res.calibration;
  const drift = res.drift;
  return h('div', { class: `upload-result ${cal.accepted ? 'is-accepted' : 'is-refused'}`, 'data-testid': 'upload-result' },
    h('div', { class: 'result-head' },
      badge(cal.accepted ? 'ready' : 'refused', cal.accepted ? 'Accepted' : 'Refused'),
      h('p', { class: 'result-title' },
        `Batch #${res.batch_id} for ${res.device_id}: `,
        cal.accepted
          ? (res.current === false ? 'accepted, but not the current calibration (an older recording).'
            : 'accepted — now the device’s current calibration.')
          : 'refused — stored in the history, not used.')),
    reasonList(cal),
    drift && h('p', { class: 'drift-line' }, h('strong', null, 'Drift against the previous calibration: '),
      drift.reason && drift.reason.startsWith(drift.verdict) ? drift.reason
        : `${drift.verdict}${drift.reason ? ` — ${drift.reason}` : ''}`),
    h('div', { class: 'result-grid' },
      h('div', null, h('h3', null, 'Fit'), factList(cal)),
      h('div', null, h('h3', null, 'Coverage'), coverageMap(cal, samples))),
    cal.alignment && h('h3', null, 'Alignment with the accelerometer'),
    alignmentBlock(cal),
    h('h3', null, 'Raw vs calibrated'),
    projections(samples, cal));
}

export interface UploadOptions {
  deviceId?: string;  // fixed device (device page); absent → the form asks for one
  onUploaded?: (res: BatchResponse) => void;
  resultTarget?: HTMLElement;  // where the verdict appears (default: under the form)
}

export function uploadForm(options: UploadOptions): HTMLElement {
  const n = ++formCount;
  const ids = { device: `up${n}-device`, file: `up${n}-file`, unit: `up${n}-unit`, model: `up${n}-model`,
    ref: `up${n}-ref`, at: `up${n}-at`, temp: `up${n}-temp`, accel: `up${n}-accel` };
  const deviceInput = options.deviceId ? null : h('input', { id: ids.device, name: 'device_id',
    required: true, pattern: DEVICE_ID_PATTERN, autocomplete: 'off', placeholder: 'imu-07',
    'aria-describedby': `${ids.device}-hint` });
  const fileInput = h('input', { id: ids.file, name: 'file', type: 'file', accept: '.csv,text/csv,text/plain',
    required: true, 'aria-describedby': `${ids.file}-hint` });
  const convention = accelConventionChoice(ids.accel);
  // Shows the sign choice for the chosen file (the last one chosen wins if reads overlap).
  let chosen = 0;
  fileInput.addEventListener('change', async () => {
    const mine = ++chosen;
    const file = fileInput.files?.[0];
    const columns = file ? accelColumns(await file.text()) : 'none';
    if (mine === chosen) convention.show(columns);
  });
  const unit = select(ids.unit, 'unit', UNITS);
  const model = select(ids.model, 'model', MODELS);
  const ref = h('input', { id: ids.ref, name: 'reference_field', type: 'number', step: 'any', min: '0', inputmode: 'decimal' });
  const at = h('input', { id: ids.at, name: 'recorded_at', type: 'datetime-local', step: '1' });
  const temp = h('input', { id: ids.temp, name: 'temperature_c', type: 'number', step: 'any', inputmode: 'decimal' });
  const button = h('button', { type: 'submit', class: 'primary' }, 'Upload and fit');
  const status = h('div', { class: 'upload-status', role: 'status', 'aria-live': 'polite' });
  const result = options.resultTarget ?? h('div', { class: 'upload-output' });

  const form = h('form', { class: 'upload-form', novalidate: false },
    h('div', { class: 'fields' },
      deviceInput && field(ids.device, 'Device id', deviceInput, '1–64 of A–Z a–z 0–9 . _ : -'),
      field(ids.file, 'Samples (CSV)', fileInput, 'x,y,z per line, a header line allowed; or the header mx,my,mz,ax,ay,az with the accelerometer'),
      field(ids.unit, 'Unit', unit),
      field(ids.model, 'Model', model)),
    convention.element,
    h('details', { class: 'more' }, h('summary', null, 'More options'),
      h('div', { class: 'fields' },
        field(ids.ref, 'Reference field (same unit)', ref, 'e.g. from the World Magnetic Model'),
        field(ids.at, 'Recorded at (UTC)', at, 'default: now'),
        field(ids.temp, 'Temperature (°C)', temp))),
    h('div', { class: 'actions' }, button, status));

  form.addEventListener('submit', async (event) => {
    event.preventDefault();
    const deviceId = options.deviceId ?? deviceInput?.value.trim() ?? '';
    const file = fileInput.files?.[0];
    if (!deviceId || !file) { form.reportValidity(); return; }
    button.disabled = true;
    status.textContent = `Uploading ${file.name}…`;
    clear(result);
    try {
      const text = await file.text();
      const { samples } = parseCsv(text);
      const columns = accelColumns(text);
      convention.show(columns);
      const res = await uploadCsv(deviceId, text, {
        accel_convention: columns === 'none' ? undefined : convention.read(),
        unit: unit.value, model: model.value, reference_field: ref.value,
        recorded_at: at.value ? new Date(`${at.value}Z`).toISOString() : undefined,
        temperature_c: temp.value,
      });
      status.textContent = `Batch #${res.batch_id} ${res.calibration.accepted ? 'accepted' : 'refused'}.`;
      result.appendChild(resultPanel(res, samples));
      if (options.resultTarget) {
        const dismiss = h('button', { type: 'button', class: 'dismiss', 'aria-label': `Dismiss the result of batch #${res.batch_id}` }, 'Dismiss');
        dismiss.addEventListener('click', () => { clear(result); result.hidden = true; button.focus(); });
        result.querySelector('.result-head')?.appendChild(dismiss);
      }
      options.onUploaded?.(res);
    } catch (err) {
      status.textContent = err instanceof ApiError ? `Upload rejected (${err.status}).` : 'Upload failed.';
      result.appendChild(errorBox(err, 'upload the batch'));
      result.hidden = false;
    } finally {
      button.disabled = false;
    }
  });
  return h('div', { class: 'upload' }, form, options.resultTarget ? null : result);
}
