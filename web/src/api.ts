// Client of the magcald HTTP API (docs/api-contract.md). Same origin: the server that serves these
// files serves /v1 too, so every path is relative to the page's origin.
//
// Contract of each function:
//   takes   plain values (device id, suit id, CSV text and its query parameters);
//   returns the parsed JSON body, or null where the contract defines a 404 as "none" (no
//           calibration yet, no drift history), or UNAVAILABLE where the route itself is missing
//           (an older server without the drift and suit routes), so the page can say so
//           instead of failing;
//   can fail with ApiError carrying the RFC 9457 problem (status, type, detail) for any other
//           non-2xx answer, or a TypeError from fetch when the server cannot be reached.
import type {
  BatchResponse, Calibration, CalibrationFetch, DeviceSummary, Drift, HistoryItem, Problem, SuitCalibration, Thermal,
  Vec3,
} from './types';

export const UNAVAILABLE = Symbol('route unavailable');
export type Maybe<T> = T | null | typeof UNAVAILABLE;

// Upper bound on history pages followed for the charts: 20 × 100 = 2,000 calibrations is far more
// than a chart can show legibly, and keeps a device page to a bounded number of requests.
const MAX_HISTORY_PAGES = 20;
const HISTORY_PAGE_SIZE = 100;

// Bearer token for servers started with --tokens: read role to look, write role to
// upload. Kept in sessionStorage: gone when the tab closes, never written into a URL or a log.
const TOKEN_KEY = 'magcal.token';

export function getToken(): string {
  try { return sessionStorage.getItem(TOKEN_KEY) ?? ''; } catch { return ''; }
}

export function setToken(token: string): void {
  try {
    if (token) sessionStorage.setItem(TOKEN_KEY, token); else sessionStorage.removeItem(TOKEN_KEY);
  } catch { /* storage disabled: the token lasts only for this page */ }
}

function headers(extra: Record<string, string>): Record<string, string> {
  const token = getToken();
  return token ? { ...extra, Authorization: `Bearer ${token}` } : extra;
}

export class ApiError extends Error {
  constructor(readonly status: number, readonly problem: Problem) {
    super(problem.detail || problem.title || `HTTP ${status}`);
  }
  get slug(): string {
    return (this.problem.type ?? '').split('/problems/').pop() ?? '';
  }
}

// Device ids are 1–64 of [A-Za-z0-9._:-]: only ':' would be touched by encodeURIComponent, and it
// is legal in a path segment, so valid ids pass unchanged and anything else is escaped.
export function idPath(id: string): string {
  return /^[A-Za-z0-9._:-]+$/.test(id) ? id : encodeURIComponent(id);
}

async function problemOf(res: Response): Promise<Problem> {
  const text = await res.text();
  try {
    const body = JSON.parse(text);
    if (body && typeof body === 'object') return body as Problem;
  } catch { /* not JSON: fall through */ }
  return { status: res.status, title: res.statusText, detail: text.slice(0, 200) || res.statusText };
}

async function request<T>(path: string, init?: RequestInit): Promise<T> {
  const res = await fetch(path, { ...init, headers: headers({ Accept: 'application/json', ...(init?.headers as Record<string, string> | undefined) }) });
  if (!res.ok) throw new ApiError(res.status, await problemOf(res));
  return await res.json() as T;
}

// A 404 whose problem type is the generic `not-found` (or none at all) means the route is not
// served; the specific `no-calibration` means the route exists but holds nothing for this device.
function isMissingRoute(err: unknown): boolean {
  return err instanceof ApiError && (err.status === 405 ||
    (err.status === 404 && (err.slug === 'not-found' || err.slug === '')));
}

async function orNone<T>(call: Promise<T>): Promise<Maybe<T>> {
  try {
    return await call;
  } catch (err) {
    if (isMissingRoute(err)) return UNAVAILABLE;
    if (err instanceof ApiError && err.status === 404) return null;
    throw err;
  }
}

// Every device, following the pages.
export async function listDevices(): Promise<DeviceSummary[]> {
  const devices: DeviceSummary[] = [];
  let cursor: string | null | undefined;
  do {
    const query = cursor ? `?limit=1000&cursor=${encodeURIComponent(cursor)}` : '?limit=1000';
    const body = await request<{ devices: DeviceSummary[]; next_cursor?: string | null }>(
      `/v1/devices${query}`,
    );
    devices.push(...(body.devices ?? []));
    cursor = body.next_cursor;
  } while (cursor);
  return devices;
}

export async function getCalibration(id: string): Promise<CalibrationFetch | null> {
  try {
    return await request<CalibrationFetch>(`/v1/devices/${idPath(id)}/calibration`);
  } catch (err) {
    if (err instanceof ApiError && err.status === 404) return null;
    throw err;
  }
}

// Full history, newest first, following the opaque cursor up to MAX_HISTORY_PAGES pages.
export async function getHistory(id: string): Promise<HistoryItem[]> {
  const items: HistoryItem[] = [];
  let cursor: string | null = null;
  for (let page = 0; page < MAX_HISTORY_PAGES; page++) {
    const query = new URLSearchParams({ limit: String(HISTORY_PAGE_SIZE) });
    if (cursor) query.set('cursor', cursor);
    const body: { items: HistoryItem[]; next_cursor?: string | null } =
      await request(`/v1/devices/${idPath(id)}/calibrations?${query}`);
    items.push(...(body.items ?? []));
    cursor = body.next_cursor ?? null;
    if (!cursor) break;
  }
  return items;
}

// `maxAgeSeconds`: the age beyond which the server flags the calibration stale (?max_age=).
export function getDrift(id: string, maxAgeSeconds: number): Promise<Maybe<Drift>> {
  const query = new URLSearchParams({ max_age: String(maxAgeSeconds) });
  return orNone(request<Drift>(`/v1/devices/${idPath(id)}/drift?${query}`));
}

// A 401 or 403: the server wants a (better) token. Views that turn other failures into "not
// available" must let these through, so the page asks for a token instead.
export function isAuthError(err: unknown): boolean {
  return err instanceof ApiError && (err.status === 401 || err.status === 403);
}

export function getThermal(id: string): Promise<Maybe<Thermal>> {
  return orNone(request<Thermal>(`/v1/devices/${idPath(id)}/thermal`));
}

// Raw samples of one batch. The JSON form is read as either a bare [[x,y,z],…] array or an object
// holding one under `samples`; CSV is the fallback when the server only offers that.
export async function getSamples(id: string, batchId: number): Promise<Vec3[]> {
  const res = await fetch(`/v1/devices/${idPath(id)}/batches/${batchId}/samples`,
    { headers: headers({ Accept: 'application/json, text/csv;q=0.5' }) });
  if (!res.ok) throw new ApiError(res.status, await problemOf(res));
  const type = res.headers.get('Content-Type') ?? '';
  if (type.includes('json')) {
    const body = await res.json();
    const rows = Array.isArray(body) ? body : body.samples;
    if (!Array.isArray(rows)) throw new Error('samples response has no sample array');
    return rows as Vec3[];
  }
  const { parseCsv } = await import('./csv');
  return parseCsv(await res.text()).samples;
}

// The fit of `samples` (POST /v1/fit: nothing is stored), for a refused batch whose stored fit no
// route serves: the same engine on the same stored samples, unit and model gives the same
// coverage cells. The route needs the write role.
export function refit(samples: Vec3[], unit: string, model: string): Promise<Calibration> {
  return request<Calibration>('/v1/fit', {
    method: 'POST',
    headers: { 'Content-Type': 'application/json' },
    body: JSON.stringify({ samples, unit, model }),
  });
}

export interface UploadParams {
  unit: string;
  model: string;
  reference_field?: string;
  recorded_at?: string;
  temperature_c?: string;
  accel_convention?: string;  // only for a file with accelerometer columns
}

export async function uploadCsv(id: string, csv: string, params: UploadParams): Promise<BatchResponse> {
  const query = new URLSearchParams();
  for (const [key, value] of Object.entries(params)) {
    if (value !== undefined && value !== '') query.set(key, value);
  }
  return request<BatchResponse>(`/v1/devices/${idPath(id)}/batches?${query}`, {
    method: 'POST',
    headers: { 'Content-Type': 'text/csv', Accept: 'application/json' },
    body: csv,
  });
}

// GET /v1/suits. An older server without the route (UNAVAILABLE): the overview shows the suits the
// operator opened by id (remembered in this browser).
export async function listSuits(): Promise<Maybe<string[]>> {
  const body = await orNone(request<{ suits: ({ suit_id: string } | string)[] }>('/v1/suits'));
  if (body === null || body === UNAVAILABLE) return body;
  return (body.suits ?? []).map((s) => (typeof s === 'string' ? s : s.suit_id));
}

export function getSuitCalibration(suitId: string): Promise<Maybe<SuitCalibration>> {
  return orNone(request<SuitCalibration>(`/v1/suits/${idPath(suitId)}/calibration`));
}

// The export targets of GET …/calibration/export (docs/export.md), in the server's order.
export const EXPORT_TARGETS = ['ardupilot', 'px4', 'fusion', 'matlab', 'slimevr', 'betaflight', 'inav', 'json'] as const;

export interface ExportedFile {
  blob: Blob;
  filename: string;
  lost: string[];  // what the target cannot represent, one sentence each
}

// The file name of a Content-Disposition the server wrote (attachment; filename="…").
function dispositionName(header: string | null, fallback: string): string {
  const match = /filename="([A-Za-z0-9._-]+)"/.exec(header ?? '');
  return match ? match[1] : fallback;
}

// One device's calibration as a target's file. Magcal-Export-Lost headers arrive joined with
// ", " by fetch; each value has ',' percent-encoded (docs/api-contract.md), so the split is exact.
export async function exportCalibration(id: string, target: string,
  options: { counts_per_ut?: string; instance?: string } = {}): Promise<ExportedFile> {
  const query = new URLSearchParams({ target });
  for (const [key, value] of Object.entries(options)) if (value) query.set(key, value);
  const res = await fetch(`/v1/devices/${idPath(id)}/calibration/export?${query}`, { headers: headers({}) });
  if (!res.ok) throw new ApiError(res.status, await problemOf(res));
  const lostHeader = res.headers.get('Magcal-Export-Lost');
  const lost = lostHeader ? lostHeader.split(', ').map((s) => decodeURIComponent(s)) : [];
  return { blob: await res.blob(), filename: dispositionName(res.headers.get('Content-Disposition'), `${id}-${target}`), lost };
}
