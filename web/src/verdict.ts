// A device's verdict as the overview shows it, and the badge that carries it by icon and text
// (never colour alone).
import { h, icon } from './dom';
import type { DeviceSummary, Drift } from './types';
import { UNAVAILABLE, type Maybe } from './api';
import { ageOf } from './format';

export type Verdict = 'ready' | 'refused' | 'drifting' | 'stale' | 'none' | 'unknown';

// The page's max age of a calibration: the drift route is asked with ?max_age= this (the server
// has no default of its own unless started with one, and without it a 13-year-old calibration
// reads "Stale: no"), and a server without the drift route is judged against it in the browser.
// 30 days is the order of the seasonal temperature change that moves MEMS offsets, and an
// operator re-checks a suit at least monthly. The page says this value wherever it shows staleness.
export const MAX_AGE_SECONDS = 30 * 86400;
export const MAX_AGE_TEXT = '30 d';

const ICONS: Record<Verdict, string> = {
  ready: 'M9 16.2 4.8 12l-1.4 1.4L9 19 21 7l-1.4-1.4z',
  refused: 'M19 6.4 17.6 5 12 10.6 6.4 5 5 6.4 10.6 12 5 17.6 6.4 19 12 13.4 17.6 19 19 17.6 13.4 12z',
  drifting: 'M1 21h22L12 2zm12-3h-2v-2h2zm0-4h-2v-4h2z',
  stale: 'M12 2a10 10 0 1 0 0 20 10 10 0 0 0 0-20m0 18a8 8 0 1 1 0-16 8 8 0 0 1 0 16m.5-13H11v6l5.2 3.2.8-1.3-4.5-2.7z',
  none: 'M19 13H5v-2h14z',
  unknown: 'M11 18h2v-2h-2zm1-16a10 10 0 1 0 0 20 10 10 0 0 0 0-20m0 18a8 8 0 1 1 0-16 8 8 0 0 1 0 16m0-14a4 4 0 0 0-4 4h2a2 2 0 1 1 4 0c0 2-3 1.75-3 5h2c0-2.25 3-2.5 3-5a4 4 0 0 0-4-4',
};

const LABELS: Record<Verdict, string> = {
  ready: 'Ready', refused: 'Refused', drifting: 'Drifting', stale: 'Stale', none: 'No data',
  unknown: 'Unknown',
};

// The word a judgement's badge shows ("Ready", "Recalibrate"): the summary counts these words.
export function badgeWord(judgement: Judgement): string {
  return judgement.label ?? LABELS[judgement.verdict];
}

export function badge(verdict: Verdict, label = LABELS[verdict]): HTMLElement {
  return h('span', { class: `badge badge-${verdict}`, 'data-verdict': verdict },
    icon(ICONS[verdict]), h('span', null, label));
}

export interface Judgement {
  verdict: Verdict;
  why: string;
  label?: string;  // badge text when it says more than the verdict's name (e.g. "Recalibrate")
}

// ready: a current calibration, not drifting, not stale. refused: batches but none accepted.
// drifting: the drift route says drifting or recalibrate. stale: the drift route says stale (or,
// without that route, the calibration is older than MAX_AGE_SECONDS).
export function judge(device: DeviceSummary, drift: Maybe<Drift>): Judgement {
  if (!device.current) {
    return (device.batches ?? 0) > 0
      ? { verdict: 'refused', why: 'no batch accepted yet' }
      : { verdict: 'none', why: 'no batches' };
  }
  if (drift && drift !== UNAVAILABLE) {
    if (drift.verdict === 'drifting' || drift.verdict === 'recalibrate') {
      const reason = drift.reason ?? '';
      return { verdict: 'drifting', label: drift.verdict === 'recalibrate' ? 'Recalibrate' : 'Drifting',
        why: reason.startsWith(drift.verdict) ? reason : `${drift.verdict}: ${reason}`.trim() };
    }
    if (drift.stale) {
      return { verdict: 'stale', why: `stale (${(drift.stale_reasons ?? []).join(', ')}; max age ${MAX_AGE_TEXT})` };
    }
    return { verdict: 'ready', why: drift.reason ?? 'stable' };
  }
  const seconds = ageOf(device.current.recorded_at);
  if (seconds !== null && seconds > MAX_AGE_SECONDS) {
    return { verdict: 'stale', why: `older than the max age of ${MAX_AGE_TEXT} (judged in the browser: no drift route)` };
  }
  return { verdict: 'ready', why: drift === UNAVAILABLE ? 'drift not available on this server' : '' };
}
