// Overview: every device with its verdict, age, rmse and 1σ of the offset, and — when any device's
// current calibration carries an accelerometer alignment — its axis map and misalignment (or "not
// identified"); the suits with their `ready` state; an upload form for any device id (a new one
// included).
import { getDrift, getSuitCalibration, isAuthError, listDevices, listSuits, UNAVAILABLE, type Maybe } from '../api';
import { append, clear, h } from '../dom';
import { age, ageOf, dateTime, num, unitLabel, vec } from '../format';
import type { DeviceSummary, Drift, SuitCalibration, SuitMember } from '../types';
import { badge, badgeWord, judge, MAX_AGE_SECONDS, MAX_AGE_TEXT, type Judgement, type Verdict } from '../verdict';
import { alignmentBrief } from './alignment';
import { errorBox, loading, section } from './common';
import { uploadForm } from './upload';

const REMEMBERED_SUITS_KEY = 'magcal.suits';
const SUIT_ID_PATTERN = '[A-Za-z0-9._:\\-]{1,64}';

export function deviceHref(id: string): string {
  return `#/device/${encodeURIComponent(id)}`;
}

function rememberedSuits(): string[] {
  try {
    const list = JSON.parse(localStorage.getItem(REMEMBERED_SUITS_KEY) ?? '[]');
    return Array.isArray(list) ? list.filter((s) => typeof s === 'string') : [];
  } catch {
    return [];
  }
}

function setRememberedSuits(list: string[]): void {
  try { localStorage.setItem(REMEMBERED_SUITS_KEY, JSON.stringify([...new Set(list)])); } catch { /* private mode */ }
}

// withAlignment: the table has the alignment column (some device has an alignment); a
// magnetometer-only device's cell in it stays empty.
function deviceRow(device: DeviceSummary, judgement: Judgement, withAlignment: boolean): HTMLElement {
  const current = device.current;
  const seconds = ageOf(current?.recorded_at);
  const u = unitLabel(current?.unit);
  return h('tr', { 'data-device': device.device_id },
    h('th', { scope: 'row' }, h('a', { href: deviceHref(device.device_id) }, device.device_id)),
    h('td', null, badge(judgement.verdict, judgement.label), judgement.why && h('div', { class: 'why muted', title: judgement.why }, judgement.why)),
    h('td', { title: current?.recorded_at ? dateTime(current.recorded_at) : '' }, age(seconds)),
    h('td', { class: 'num' }, current ? `${num(current.rmse)} ${u}` : '—',
      current?.rmse_pct !== undefined && h('div', { class: 'why muted' }, `${num(current.rmse_pct, 2)} % of F`)),
    h('td', { class: 'num' }, current?.offset_std ? `± ${vec(current.offset_std, 2)} ${u}` : '—'),
    h('td', { class: 'num' }, current ? `${num(current.field_strength)} ${u}` : '—'),
    withAlignment && h('td', { class: 'alignment-cell' }, alignmentBrief(current?.alignment)),
    h('td', { class: 'num' }, `${device.accepted_batches ?? '—'} / ${device.batches ?? '—'}`),
    h('td', null, dateTime(device.last_upload)));
}

// "3 ready, 1 refused, 1 recalibrate": the badges' own words counted (a "Recalibrate" badge is
// counted as recalibrate, not under its verdict class "drifting"), in verdict order.
function counts(judgements: Judgement[]): string {
  const order: Verdict[] = ['ready', 'refused', 'drifting', 'stale', 'none', 'unknown'];
  const sorted = [...judgements].sort((a, b) => order.indexOf(a.verdict) - order.indexOf(b.verdict));
  const tally = new Map<string, number>();
  for (const j of sorted) tally.set(badgeWord(j), (tally.get(badgeWord(j)) ?? 0) + 1);
  return [...tally].map(([word, n]) => `${n} ${word.toLowerCase()}`).join(', ');
}

async function devicesBlock(target: HTMLElement): Promise<void> {
  const devices = await listDevices();
  const drifts: Maybe<Drift>[] = await Promise.all(devices.map((d) =>
    d.current ? getDrift(d.device_id, MAX_AGE_SECONDS).catch((): Maybe<Drift> => UNAVAILABLE) : Promise.resolve(null)));
  const judgements = devices.map((d, k) => judge(d, drifts[k]));
  const withAlignment = devices.some((d) => d.current?.alignment);
  clear(target);
  if (devices.length === 0) {
    target.appendChild(h('p', { class: 'empty-state' },
      'No devices yet. Upload a first batch below (any new device id).'));
    return;
  }
  target.append(
    h('p', { class: 'tally', 'data-testid': 'tally' }, `${devices.length} device${devices.length === 1 ? '' : 's'}: ${counts(judgements)}.`,
      h('span', { class: 'muted', 'data-testid': 'max-age' }, ` Stale: calibrated more than ${MAX_AGE_TEXT} ago (this page's max age).`)),
    h('div', { class: 'table-wrap' },
      h('table', { class: 'devices', 'data-testid': 'devices' },
        h('caption', { class: 'visually-hidden' }, 'Devices and their current calibration'),
        h('thead', null, h('tr', null,
          ...['Device', 'Verdict', 'Age', 'RMSE', 'Offset 1σ (x / y / z)', 'Field F',
            ...(withAlignment ? ['Alignment (axis map)'] : []), 'Accepted / batches', 'Last upload']
            .map((t) => h('th', { scope: 'col' }, t)))),
        h('tbody', null, ...devices.map((d, k) => deviceRow(d, judgements[k], withAlignment))))));
}

// A suit member's alignment line: its calibration's alignment block (GET …/calibration's, without the
// per-sample dip residuals, which the suit route leaves out).
function alignmentLine(m: SuitMember): HTMLElement | null {
  const al = m.calibration?.alignment;
  return al ? h('div', { class: 'why' }, alignmentBrief(al)) : null;
}

function suitCard(id: string, suit: Maybe<SuitCalibration>, onForget?: () => void): HTMLElement {
  if (suit === UNAVAILABLE || suit === null) {
    return h('article', { class: 'suit' }, h('h3', null, id),
      h('p', { class: 'muted' }, suit === null ? 'No such suit on the server.' : 'Suit routes not available on this server.'),
      onForget && h('button', { type: 'button', class: 'link', onclick: onForget }, `Forget ${id}`));
  }
  const ready = suit.devices.filter((d) => d.ready).length;
  return h('article', { class: 'suit', 'data-suit': id },
    h('div', { class: 'suit-head' }, h('h3', null, id),
      badge(suit.ready ? 'ready' : 'refused', suit.ready ? 'Ready' : 'Not ready')),
    h('p', { class: 'muted' }, `${ready} of ${suit.devices.length} devices ready`),
    h('ul', { class: 'members' }, ...suit.devices.map((m) => h('li', null,
      badge(m.ready ? 'ready' : 'refused', m.ready ? 'ready' : 'not ready'), ' ',
      h('a', { href: deviceHref(m.device_id) }, m.name ? `${m.name} (${m.device_id})` : m.device_id),
      m.reason && h('span', { class: 'muted' }, ` — ${m.reason}`),
      alignmentLine(m)))),
    onForget && h('button', { type: 'button', class: 'link', onclick: onForget }, `Forget ${id}`));
}

// A failure that means "this server has no such route" becomes UNAVAILABLE; a 401/403 is thrown on,
// so the page asks for a token rather than claiming the route is missing.
function unavailableUnlessAuth<T>(err: unknown): Maybe<T> {
  if (isAuthError(err)) throw err;
  return UNAVAILABLE;
}

async function suitsBlock(target: HTMLElement): Promise<void> {
  const listed = await listSuits().catch(unavailableUnlessAuth<string[]>);
  const fromServer = Array.isArray(listed);
  const ids = fromServer ? listed : rememberedSuits();
  const suits = await Promise.all(ids.map((id) => getSuitCalibration(id).catch(unavailableUnlessAuth<SuitCalibration>)));
  clear(target);
  const input = h('input', { id: 'suit-open', name: 'suit_id', required: true, pattern: SUIT_ID_PATTERN, placeholder: 'suit-a' });
  const open = h('form', { class: 'inline-form' },
    h('label', { for: 'suit-open' }, 'Show a suit by id'), input,
    h('button', { type: 'submit' }, 'Show'));
  open.addEventListener('submit', (event) => {
    event.preventDefault();
    if (!input.checkValidity()) { open.reportValidity(); return; }
    setRememberedSuits([...rememberedSuits(), input.value.trim()]);
    void suitsBlock(target);
  });
  const forget = (id: string) => () => {
    setRememberedSuits(rememberedSuits().filter((s) => s !== id));
    void suitsBlock(target);
  };
  append(target,
    ids.length === 0
      ? h('p', { class: 'empty-state' }, fromServer ? 'No suits defined.' : 'No suits shown yet.')
      : h('div', { class: 'suits' }, ...ids.map((id, k) => suitCard(id, suits[k], fromServer ? undefined : forget(id)))),
    !fromServer && h('p', { class: 'muted small' },
      'This server does not list suits; suits you open here are remembered in this browser.'),
    !fromServer && open);
}

export async function renderOverview(root: HTMLElement): Promise<void> {
  const devices = h('div', { 'aria-busy': 'true' }, loading('devices'));
  const suits = h('div', null, loading('suits'));
  const uploadResult = h('div', { class: 'card upload-card-result', hidden: true });
  clear(root);
  root.append(
    h('div', { class: 'page-head' }, h('h1', { tabindex: '-1' }, 'Overview'),
      h('button', { type: 'button', onclick: () => void refresh() }, 'Refresh')),
    section('Devices', 'devices-title', devices),
    h('div', { class: 'two-col' },
      section('Suits', 'suits-title', suits),
      section('Upload a batch', 'upload-title',
        h('p', { class: 'muted' }, 'Any device id; a new id creates the device.'),
        uploadForm({ resultTarget: uploadResult, onUploaded: () => { uploadResult.hidden = false; void refresh(); } }))),
    uploadResult);
  const refresh = () => devicesBlock(devices).catch((err) => { clear(devices); devices.append(errorBox(err, 'load the devices')); })
    .finally(() => devices.removeAttribute('aria-busy'));
  await Promise.all([refresh(), suitsBlock(suits).catch((err) => { clear(suits); suits.append(errorBox(err, 'load the suits')); })]);
}
