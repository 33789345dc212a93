// Pieces shared by the pages: the calibration fact list, reasons, errors, loading notes.
import { ApiError } from '../api';
import { h } from '../dom';
import { num, reasonText, unitLabel, vec } from '../format';
import type { Calibration } from '../types';

export function factList(cal: Calibration): HTMLElement {
  const u = unitLabel(cal.unit);
  const std = cal.uncertainty;
  const row = (term: string, value: string | Node) => [h('dt', null, term), h('dd', null, value)];
  return h('dl', { class: 'facts' },
    ...row('Offset (x / y / z)', `${vec(cal.offset)} ${u}`),
    ...row('Offset 1σ', std?.offset_std ? `± ${vec(std.offset_std, 2)} ${u}` : '—'),
    ...row('Field strength F', `${num(cal.field_strength)}${std?.field_std !== undefined ? ` ± ${num(std.field_std, 2)}` : ''} ${u}`),
    ...row('Radii', `${vec(cal.radii)} ${u}`),
    ...row('RMSE', `${num(cal.rmse)} ${u}${cal.rmse_pct !== undefined ? ` (${num(cal.rmse_pct, 2)} % of F)` : ''}`),
    ...row('Coverage', cal.coverage ? `${Math.round(cal.coverage.fraction * 100)} %` : '—'),
    ...row('Model', `${cal.model}${cal.requested_model && cal.requested_model !== cal.model ? ` (asked: ${cal.requested_model})` : ''}`),
    ...row('Samples used', cal.samples !== undefined
      ? `${cal.samples_used ?? cal.samples} of ${cal.samples}${cal.outliers?.length ? ` (${cal.outliers.length} outliers)` : ''}` : '—'));
}

export function reasonList(cal: Calibration): HTMLElement | null {
  const reasons = cal.reasons ?? [];
  const notes = cal.notes ?? [];
  if (reasons.length === 0 && notes.length === 0) return null;
  return h('div', { class: 'reasons' },
    reasons.length > 0 && h('ul', { class: 'reason-list' }, ...reasons.map((r) =>
      h('li', null, h('code', null, r), ' — ', reasonText(r)))),
    notes.length > 0 && h('ul', { class: 'note-list muted' }, ...notes.map((n) => h('li', null, n))));
}

export function errorBox(err: unknown, what: string): HTMLElement {
  const detail = err instanceof ApiError
    ? `${err.status} ${err.problem.title ?? ''}: ${err.problem.detail ?? ''}`.trim()
    : err instanceof Error ? err.message : String(err);
  const denied = err instanceof ApiError && (err.status === 401 || err.status === 403);
  const need = denied && (err.status === 401
    ? 'An access token is needed: this server runs with tokens. '
    : 'This token may not do that: a token with more rights is needed. ');
  return h('div', { class: 'alert alert-error', role: 'alert' },
    h('strong', null, `Could not ${what}. `), need || null, detail,
    denied && h('div', null, h('button', { type: 'button', class: 'link',
      onclick: () => document.dispatchEvent(new CustomEvent('magcal:token')) },
    err.status === 401 ? 'Enter an access token' : 'Use a token with more rights')));
}

export function loading(what: string): HTMLElement {
  return h('p', { class: 'loading muted', role: 'status' }, `Loading ${what}…`);
}

export function section(title: string, id: string, ...body: (Node | null | false)[]): HTMLElement {
  return h('section', { class: 'card', 'aria-labelledby': id },
    h('h2', { id }, title), ...body);
}
