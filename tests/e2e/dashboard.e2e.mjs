// End-to-end test of the dashboard: a real magcald (port 0, temp SQLite file, --web-root
// web/dist), seed data uploaded over the API from a seeded ellipsoid generator with known ground
// truth, and headless Debian Chromium driven by playwright-core.
//
// Checks: the overview lists every seeded device with the verdict its generation implies (ready
// for the good tumbles, refused for the planar yaw-only batch, drifting for the moved offset — from
// gen.mjs's expectedFit/expectedDrift, never from the server's answers); a device page draws its
// three projections, coverage map and history charts (pixel sampling of each canvas, not just its presence); an upload
// through the device page and one through the overview show the verdict the server stored; the
// coverage map's cells agree with the server's (empty cells computed in the browser from the
// documented layout = coverage.empty_cells); keyboard-only navigation reaches a device page; the
// overview gives the axis map of each device (and suit member) with an alignment and nothing for a
// magnetometer-only one; the upload form asks for the accelerometer's sign convention only for a
// 6-column file and sends the one chosen (gravity-negated data uploaded as `gravity` is fitted with
// the generated axis map, and the server stores `accel_convention: gravity`).
// Measures page weight and first-render time of the overview (cold cache, loopback) and prints them;
// weight over 1 MB fails, render time over 1 s is reported as a warning, not a failure (team rule:
// speed targets are not asserted by timed tests on a shared 2-core machine).
//
// Usage: node dashboard.e2e.mjs --magcald BIN --dist WEB_DIST --web WEB_DIR [--chromium PATH]
// Exit: 0 all passed, 1 a check failed, 77 skipped (Chromium could not be launched).
import { spawn } from 'node:child_process';
import { mkdirSync, mkdtempSync, rmSync, writeFileSync, createWriteStream } from 'node:fs';
import { createRequire } from 'node:module';
import { tmpdir } from 'node:os';
import { dirname, join, resolve } from 'node:path';
import { fileURLToPath } from 'node:url';
import { batch, batchWithDirections, imuBatch, toCsv, toImuCsv, DEFAULT_TRUTH, MPU9250_TRUTH, expectedFit, expectedDrift } from './gen.mjs';

const SKIP = 77;
// Page weight budget of the dashboard, everything the overview transfers (HTML, JS, CSS, API JSON).
const MAX_TRANSFER_BYTES = 1_000_000;
// First-render target of the dashboard (navigation start → overview table with verdicts drawn).
const FIRST_RENDER_TARGET_MS = 1000;
// A drawn projection holds hundreds of samples, each a ring or dot of ~10–20 pixels; an empty or
// failed canvas has 0 coloured pixels. 200 is far below the first and far above the second.
const MIN_SAMPLE_PIXELS = 200;
// A chart with at least one line or point in series colour; axes and grid are grey.
const MIN_SERIES_PIXELS = 20;
const SERVER_START_TIMEOUT_MS = 20_000;
// Cold-cache loads timed; the median is reported (one load is at the mercy of the other core).
const TIMING_RUNS = 5;

const here = dirname(fileURLToPath(import.meta.url));
const args = Object.fromEntries(process.argv.slice(2).reduce((pairs, arg, k, all) =>
  (arg.startsWith('--') ? [...pairs, [arg.slice(2), all[k + 1]]] : pairs), []));
const magcald = resolve(args.magcald);
const dist = resolve(args.dist);
const web = resolve(args.web ?? join(here, '../../web'));
const chromiumPath = args.chromium ?? '/usr/bin/chromium';
const artifacts = resolve(here, '../../test-artifacts/e2e');
mkdirSync(artifacts, { recursive: true });

let passed = 0, failed = 0;
function check(ok, what, detail = '') {
  if (ok) { passed++; console.log(`ok   ${what}`); } else { failed++; console.log(`FAIL ${what}${detail ? `: ${detail}` : ''}`); }
  return ok;
}

// ---- magcald ---------------------------------------------------------------------------------
async function stopServer(server) {
  server.child.kill('SIGTERM');
  await new Promise((r) => { const t = setTimeout(() => { server.child.kill('SIGKILL'); r(); }, 5000); server.child.on('exit', () => { clearTimeout(t); r(); }); });
}

// With tokens configured the page loads (static files are open) but /v1 answers 401:
// the page must say so and offer the token dialog; with the token entered, the data appears.
async function tokenFlow(browser, dir) {
  const token = 'e2eDashboardToken0123456789abcdef';
  const file = join(dir, 'tokens');
  writeFileSync(file, `write:${token} dashboard-e2e\n`);
  const server = await startServer(dir, ['--tokens', file], 'magcald-auth');
  try {
    const context = await browser.newContext({ viewport: { width: 1280, height: 900 } });
    const page = await context.newPage();
    await page.goto(`${server.base}/`);
    await page.waitForSelector('body[data-rendered]', { timeout: 15_000 });
    const alert = await page.locator('.alert-error').first().innerText().catch(() => '');
    check(alert.includes('401'), 'with tokens configured and none given, the overview says 401', alert.slice(0, 120));
    const suits = await page.locator('section[aria-labelledby=suits-title]').innerText();
    check(suits.includes('An access token is needed') && !suits.includes('does not list suits'),
      'with tokens and none given, the suits say a token is needed (not that the server lists no suits)', suits.slice(0, 200));
    const ask = page.getByRole('button', { name: 'Enter an access token' }).first();
    if (check(await ask.count() === 1, 'the 401 offers the token dialog')) {
      await ask.click();
      await page.fill('#token-input', token);
      await page.getByRole('button', { name: 'Save' }).click();
      await page.waitForSelector('.empty-state, [data-testid=devices]', { timeout: 10_000 }).catch(() => {});
      check(await page.locator('.alert-error').count() === 0 && await page.locator('.empty-state').count() > 0,
        'with the token entered, the overview loads (no devices on this server)');
      await page.screenshot({ path: join(artifacts, 'token.png'), fullPage: true });
    }
    await context.close();
  } finally {
    await stopServer(server);
  }
}

function startServer(dir, extra = [], name = 'magcald') {
  const log = createWriteStream(join(artifacts, `${name}.log`));
  const child = spawn(magcald, ['--listen', '127.0.0.1:0', '--db', join(dir, `${name}.db`), '--web-root', dist, ...extra],
    { stdio: ['ignore', 'pipe', 'pipe'] });
  child.stderr.pipe(log);
  return new Promise((resolveUrl, reject) => {
    let out = '';
    const timer = setTimeout(() => reject(new Error(`magcald printed no "listening on" line in ${SERVER_START_TIMEOUT_MS} ms; stdout: ${out}`)), SERVER_START_TIMEOUT_MS);
    child.stdout.on('data', (chunk) => {
      out += chunk;
      const m = out.match(/listening on (http:\/\/\S+)/);
      if (m) { clearTimeout(timer); resolveUrl({ child, base: m[1].replace(/\/$/, '') }); }
    });
    child.on('exit', (code, signal) => { clearTimeout(timer); reject(new Error(`magcald exited (${code ?? signal}) before listening; stdout: ${out}; see ${join(artifacts, 'magcald.log')}`)); });
  });
}

async function api(base, method, path, body, type = 'application/json') {
  const res = await fetch(base + path, { method, headers: body === undefined ? {} : { 'Content-Type': type },
    body: body === undefined ? undefined : (typeof body === 'string' ? body : JSON.stringify(body)) });
  const text = await res.text();
  let json = null;
  try { json = JSON.parse(text); } catch { /* not JSON */ }
  return { status: res.status, json, text };
}

const DAY_MS = 86_400_000;
function isoDaysAgo(days) { return new Date(Date.now() - days * DAY_MS).toISOString().replace(/\.\d+Z$/, 'Z'); }

// Seed devices, each with the verdict its generation implies (gen.mjs: expectedFit, expectedDrift):
//   imu-01  4 full tumbles, same sensor, days apart → accepted each time, drift stable → "ready"
//   imu-02  one planar yaw-only batch → refused (insufficient_coverage / degenerate_geometry)
//   imu-03  a good tumble, then one whose offset moved 6 µT → drift recalibrate → "drifting"
//   imu-04  8 tumbles at 5…40 °C (5 °C apart, shuffled) whose x offset moves 0.2 µT/°C and nothing
//           else → a thermal model (linear needs 4 calibrations over 8 °C) to plot with its curve
//           and band; the drift analysis compares offsets compensated by it → stable → "ready"
//   imu-06  a full tumble in gauss (readings ≈ ±0.6 G: tick steps of 0.2, where adding the step up
//           gave −5.55e-17 for 0) → "ready"
//   imu-07  a full tumble in counts at 2000 counts/µT (readings ≈ ±150,000: wide tick labels) →
//           "ready" (counts have no plausible-field test)
//   imu-08  a full tumble recorded 400 days ago: older than the page's max age (30 d), so the drift
//           route, asked with it, flags it stale, and a stale calibration is `recalibrate`
//           (docs/api-contract.md) → "drifting" with the badge "Recalibrate"
//   imu-09  an MPU-9250-like IMU (gen.mjs imuBatch: axis map "+y,+x,-z", 2° mounting error,
//           σ 0.5 µT), two JSON uploads with `accel` a day apart, the newest with every 25th sample
//           taken mid-motion (accelerometer turned 10°) → accepted, alignment identified, same
//           mounting both times → "ready"
//   imu-10  the same IMU with every 3rd sample mid-motion, its accelerometer turned 60°: a third of
//           the samples disagree on the dip by tens of degrees, so the alignment cannot be
//           identified (more than 25 % rejected → inconsistent_dip, or a robust scale so inflated
//           that the misalignment 1σ exceeds 0.5° → alignment_unobservable); the magnetometer
//           calibration is judged alone and is good → accepted, "ready"
const MOVED_UT = 6;
const THERMAL_SLOPE_X = 0.2;  // µT/°C
const THERMAL_TEMPERATURES = [25, 5, 40, 15, 30, 10, 35, 20];
const SEEDS = [
  ...[0, 1, 2, 3].map((k) => ({ id: 'imu-01', seed: 100 + k, coverage: 'full', daysAgo: 4 - k })),
  { id: 'imu-02', seed: 200, coverage: 'planar', daysAgo: 1 },
  { id: 'imu-03', seed: 300, coverage: 'full', daysAgo: 2 },
  { id: 'imu-03', seed: 301, coverage: 'full', daysAgo: 1, moved: MOVED_UT },
  { id: 'imu-06', seed: 600, coverage: 'full', daysAgo: 1, unit: 'G', scale: 0.01 },
  { id: 'imu-07', seed: 700, coverage: 'full', daysAgo: 1, unit: 'counts', scale: 2000 },
  { id: 'imu-08', seed: 800, coverage: 'full', daysAgo: 400 },
];
// The page's max age as it states it (web/src/verdict.ts MAX_AGE_TEXT).
const PAGE_MAX_AGE_TEXT = '30 d';
// The overview verdict (web/src/verdict.ts rules) each device must show, from the truth above.
const EXPECTED_OVERVIEW = {
  'imu-01': 'ready',
  'imu-02': 'refused',
  'imu-03': expectedDrift(MOVED_UT) === 'stable' ? 'ready' : 'drifting',
  'imu-04': 'ready',
  'imu-06': 'ready',
  'imu-07': 'ready',
  'imu-08': 'drifting',
  'imu-09': 'ready',
  'imu-10': 'ready',
};
const UNIDENTIFIED_IMU = { seed: 1000, disturbEvery: 3, tiltDeg: 60 };
const UNIDENTIFIED_REASONS = ['inconsistent_dip', 'alignment_unobservable'];
// imu-09's two batches: [seed, days ago, every how many-th sample is mid-motion (0: none)].
const IMU_SEEDS = [[900, 2, 0], [901, 1, 25]];
// What the alignment of an imuBatch must be, derived from how it was generated. Per sample, the
// field direction's noise is σ/F = 0.5/48 = 0.0104 rad per axis; its component that moves
// ĝ·m̂ = sin(dip) is that × cos(dip) = 0.0052 (dip 60°), and the accelerometer's 3 mg adds
// 0.003 × 0.5, so the dot-product residual σ_r ≈ 0.0054 and the dip residual σ_r/cos(dip) ≈ 0.62°.
// A rotation δθ changes ĝ·m̂ by δθ·(m̂ × ĝ), |m̂ × ĝ| = cos(dip) = 0.5, spread over 3 axes by the
// random attitudes: each angle's 1σ ≈ σ_r/(cos(dip)·√(N/3)) = 0.0054/(0.5·√(400/3)) = 0.054°, so the
// misalignment's magnitude (3 angles) is off by ≈ √3·0.054 = 0.09° at 1σ; 0.3° is 3.3σ of that.
const IMU_MISALIGNMENT_TOLERANCE_DEG = 0.3;
// The upload answer of each seeded device's last batch (its stored calibration, cells included).
const seeded = {};
// imu-09's newest generated batch (its ground truth: which samples were taken mid-motion).
let seededImu = null;

function reasonsMatch(want, reasons) {
  if (want.reasonsAnyOf) return reasons.some((r) => want.reasonsAnyOf.includes(r));
  return JSON.stringify(reasons) === JSON.stringify(want.reasons);
}

async function seed(base) {
  const upload = (id, samples, days, unit) => api(base, 'POST',
    `/v1/devices/${id}/batches?unit=${unit}&recorded_at=${encodeURIComponent(isoDaysAgo(days))}`, toCsv(samples), 'text/csv');
  for (const s of SEEDS) {
    const truth = s.moved ? { ...DEFAULT_TRUTH, offset: [DEFAULT_TRUTH.offset[0] + s.moved, DEFAULT_TRUTH.offset[1], DEFAULT_TRUTH.offset[2]] } : DEFAULT_TRUTH;
    const scale = s.scale ?? 1;
    const samples = batch({ seed: s.seed, coverage: s.coverage, truth }).map((p) => p.map((v) => v * scale));
    const res = await upload(s.id, samples, s.daysAgo, s.unit ?? 'uT');
    if (res.status !== 201) throw new Error(`seed upload for ${s.id} answered ${res.status}: ${res.text.slice(0, 300)}`);
    seeded[s.id] = res.json;
    const want = expectedFit(s.coverage);
    const cal = res.json.calibration;
    check(cal.accepted === want.accepted && reasonsMatch(want, cal.reasons),
      `server judges the ${s.coverage} batch of ${s.id} (seed ${s.seed}) as its generation implies (${want.accepted ? 'accepted' : 'refused'})`,
      `accepted ${cal.accepted}, reasons ${JSON.stringify(cal.reasons)}`);
  }
  for (const [k, t] of THERMAL_TEMPERATURES.entries()) {
    const warm = { ...DEFAULT_TRUTH, offset: [DEFAULT_TRUTH.offset[0] + THERMAL_SLOPE_X * (t - 25), DEFAULT_TRUTH.offset[1], DEFAULT_TRUTH.offset[2]] };
    const res = await api(base, 'POST', `/v1/devices/imu-04/batches?unit=uT&temperature_c=${t}&recorded_at=${encodeURIComponent(isoDaysAgo(8 - k))}`,
      toCsv(batch({ seed: 400 + k, truth: warm })), 'text/csv');
    if (res.status !== 201) throw new Error(`seed upload for imu-04 answered ${res.status}: ${res.text.slice(0, 300)}`);
  }
  for (const [seedValue, days, disturbEvery] of IMU_SEEDS) {
    const imu = imuBatch({ seed: seedValue, disturbEvery });
    const res = await api(base, 'POST', '/v1/devices/imu-09/batches',
      { samples: imu.samples, accel: imu.accel, unit: 'uT', recorded_at: isoDaysAgo(days) });
    if (res.status !== 201) throw new Error(`seed upload for imu-09 answered ${res.status}: ${res.text.slice(0, 300)}`);
    seeded['imu-09'] = res.json;
    seededImu = imu;
    const al = res.json.calibration.alignment;
    check(res.json.calibration.accepted === true && al?.identified === true && al?.axis_map === MPU9250_TRUTH.axisMap,
      `server fits imu-09 (seed ${seedValue}) as generated: accepted, alignment identified, axis map ${MPU9250_TRUTH.axisMap}`,
      `accepted ${res.json.calibration.accepted}, alignment ${JSON.stringify(al && { axis_map: al.axis_map, identified: al.identified, reasons: al.reasons })}`);
  }
  const unidentified = imuBatch(UNIDENTIFIED_IMU);
  const res10 = await api(base, 'POST', '/v1/devices/imu-10/batches',
    { samples: unidentified.samples, accel: unidentified.accel, unit: 'uT', recorded_at: isoDaysAgo(1) });
  if (res10.status !== 201) throw new Error(`seed upload for imu-10 answered ${res10.status}: ${res10.text.slice(0, 300)}`);
  seeded['imu-10'] = res10.json;
  const al10 = res10.json.calibration.alignment;
  check(res10.json.calibration.accepted === true && al10?.identified === false && al10.reasons.some((r) => UNIDENTIFIED_REASONS.includes(r)),
    'server accepts imu-10\'s magnetometer calibration and leaves its alignment unidentified, as its generation implies',
    `accepted ${res10.json.calibration.accepted}, alignment ${JSON.stringify(al10 && { identified: al10.identified, reasons: al10.reasons })}`);
  const suit = await api(base, 'PUT', '/v1/suits/suit-a', { devices: [{ device_id: 'imu-01', name: 'left_forearm' }, { device_id: 'imu-02', name: 'right_forearm' }, { device_id: 'imu-09', name: 'chest' }] });
  check(suit.status === 200, 'PUT /v1/suits/suit-a defines the suit', `${suit.status} ${suit.text.slice(0, 200)}`);
}

// ---- browser helpers -------------------------------------------------------------------------
// Counts pixels of each canvas matching a predicate on (r, g, b, a), inside the page.
function countPixels(page, selector, kind) {
  return page.$$eval(selector, (canvases, kind) => canvases.map((c) => {
    const ctx = c.getContext('2d');
    if (!ctx || c.width === 0 || c.height === 0) return 0;
    const { data } = ctx.getImageData(0, 0, c.width, c.height);
    let n = 0;
    for (let i = 0; i < data.length; i += 4) {
      const r = data[i], g = data[i + 1], b = data[i + 2], a = data[i + 3];
      if (a < 40) continue;
      const grey = Math.max(r, g, b) - Math.min(r, g, b) < 24;
      if (kind === 'coloured' ? !grey : (kind === 'blue' ? b > r + 40 && b > g + 20 : r > b + 60 && r > g + 20)) n++;
    }
    return n;
  }), kind);
}

async function uploadThroughPage(page, csvPath, deviceId) {
  if (deviceId) await page.fill('input[name=device_id]', deviceId);
  await page.setInputFiles('form.upload-form input[type=file]', csvPath);
  await page.click('form.upload-form button[type=submit]');
  await page.waitForSelector('[data-testid=upload-result], .upload-card-result .alert-error', { timeout: 15_000 });
  const result = page.locator('[data-testid=upload-result]').first();
  if (await result.count() === 0) return { verdict: null, error: await page.locator('.upload-card-result').innerText() };
  return { verdict: (await result.locator('.result-head .badge').first().innerText()).trim(), text: await result.innerText() };
}

// ---- the test --------------------------------------------------------------------------------
async function main() {
  const require = createRequire(join(web, 'package.json'));
  const { chromium } = require('playwright-core');
  const dir = mkdtempSync(join(tmpdir(), 'magcal-e2e-'));
  let server = null, browser = null;
  try {
    try {
      browser = await chromium.launch({ executablePath: chromiumPath, headless: true, args: [
        '--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run', '--disable-background-networking',
        '--disable-component-update', '--disable-sync', '--disable-dev-shm-usage'] });
    } catch (err) {
      console.log(`SKIP: Chromium at ${chromiumPath} could not be launched: ${String(err.message).split('\n')[0]}`);
      return SKIP;
    }
    server = await startServer(dir);
    const { base } = server;
    console.log(`magcald at ${base}, web root ${dist}`);
    await seed(base);

    const errors = [];
    // Timing: one page, a warm-up load (Chromium's renderer process start-up is browser cost, not
    // page cost), then TIMING_RUNS loads each after clearing the HTTP cache (CDP
    // Network.clearBrowserCache), so every load fetches HTML, JS, CSS and API afresh over loopback;
    // the median is reported.
    const timingContext = await browser.newContext({ viewport: { width: 1280, height: 900 } });
    const p = await timingContext.newPage();
    p.on('pageerror', (e) => errors.push(e.message));
    const cdp = await timingContext.newCDPSession(p);
    await cdp.send('Network.enable');
    await cdp.send('Performance.enable');
    // Renderer main-thread task and script time (CDP Performance metrics, cumulative per renderer
    // process, so taken as the difference across one load): where the page's own time goes. They
    // are wall times too, so contention for the cores inflates them as well.
    const perf = async () => Object.fromEntries((await cdp.send('Performance.getMetrics')).metrics.map((m) => [m.name, m.value]));
    const measure = async () => {
      await cdp.send('Network.clearBrowserCache');
      await p.goto('about:blank');
      const before = await perf();
      await p.goto(`${base}/`);
      await p.waitForSelector('body[data-rendered]', { timeout: 15_000 });
      const after = await perf();
      const metrics = { TaskDuration: after.TaskDuration - before.TaskDuration, ScriptDuration: after.ScriptDuration - before.ScriptDuration };
      const t = await p.evaluate(() => {
        const nav = performance.getEntriesByType('navigation')[0];
        const mark = performance.getEntriesByName('magcal:first-render')[0];
        const res = performance.getEntriesByType('resource');
        const size = (e) => e.transferSize || e.encodedBodySize || 0;
        const isApi = (e) => new URL(e.name).pathname.startsWith('/v1/');
        return {
          firstRender: mark ? mark.startTime : null,
          htmlResponseEnd: nav.responseEnd, domContentLoaded: nav.domContentLoadedEventEnd, load: nav.loadEventEnd,
          htmlBytes: size(nav),
          staticBytes: res.filter((e) => !isApi(e)).reduce((s, e) => s + size(e), 0),
          apiBytes: res.filter(isApi).reduce((s, e) => s + size(e), 0),
          requests: res.length + 1,
        };
      });
      return { ...t, taskMs: metrics.TaskDuration * 1000, scriptMs: metrics.ScriptDuration * 1000 };
    };
    await measure();
    const runs = [];
    for (let k = 0; k < TIMING_RUNS; k++) runs.push(await measure());
    runs.sort((a, b) => (a.firstRender ?? Infinity) - (b.firstRender ?? Infinity));
    const timing = runs[Math.floor(runs.length / 2)];
    await timingContext.close();
    const total = timing.htmlBytes + timing.staticBytes + timing.apiBytes;
    console.log(`measure: overview first render ${timing.firstRender?.toFixed(0)} ms after navigation start, median of ${TIMING_RUNS} loads with the HTTP cache cleared ` +
      `(all: ${runs.map((r) => r.firstRender?.toFixed(0)).join(', ')} ms; html received ${timing.htmlResponseEnd.toFixed(0)} ms, DOMContentLoaded ${timing.domContentLoaded.toFixed(0)} ms, load ${timing.load.toFixed(0)} ms); ` +
      `renderer main-thread tasks ${timing.taskMs.toFixed(0)} ms (script ${timing.scriptMs.toFixed(0)} ms); ` +
      `transferred ${(total / 1024).toFixed(1)} KiB in ${timing.requests} requests ` +
      `(html ${(timing.htmlBytes / 1024).toFixed(1)} KiB, js+css ${(timing.staticBytes / 1024).toFixed(1)} KiB, api ${(timing.apiBytes / 1024).toFixed(1)} KiB)`);
    writeFileSync(join(artifacts, 'timing.json'), JSON.stringify({ median: { ...timing, totalBytes: total }, runs }, null, 2));
    check(total > 0 && total < MAX_TRANSFER_BYTES, `overview transfers under 1 MB (${(total / 1024).toFixed(1)} KiB)`);
    if (timing.firstRender === null || timing.firstRender > FIRST_RENDER_TARGET_MS) {
      console.log(`WARN first render ${timing.firstRender?.toFixed(0)} ms is over the ${FIRST_RENDER_TARGET_MS} ms target (reported, not asserted; load average ${(await import('node:os')).loadavg()[0].toFixed(1)})`);
    }

    const context = await browser.newContext({ viewport: { width: 1280, height: 900 }, acceptDownloads: true });
    const page = await context.newPage();
    page.on('pageerror', (e) => errors.push(e.message));
    await page.goto(`${base}/`);
    await page.waitForSelector('body[data-rendered]');

    // Overview lists every seeded device with the verdict its generation implies, and no other.
    const listed = await api(base, 'GET', '/v1/devices');
    check(JSON.stringify(listed.json.devices.map((d) => d.device_id).sort()) === JSON.stringify(Object.keys(EXPECTED_OVERVIEW).sort()),
      'the server lists exactly the seeded devices', JSON.stringify(listed.json.devices.map((d) => d.device_id)));
    for (const [id, want] of Object.entries(EXPECTED_OVERVIEW)) {
      const row = page.locator(`tr[data-device="${id}"]`);
      const shown = (await row.count()) ? await row.locator('.badge').first().getAttribute('data-verdict') : null;
      check(shown === want, `overview shows ${id} as ${want}`, `shown ${shown}`);
    }
    check(await page.locator('tr[data-device="imu-01"] .badge').innerText() === 'Ready', 'imu-01 reads "Ready" (text, not colour alone)');
    check((await page.locator('tr[data-device="imu-02"] .badge').innerText()).includes('Refused'), 'imu-02 reads "Refused"');
    // The summary counts the badges' own words ("1 recalibrate" beside a "Recalibrate" badge, never
    // "drifting"), and states the page's max age.
    const words = await page.$$eval('tr[data-device] td .badge', (els) => els.map((e) => e.textContent.trim().toLowerCase()));
    const tally = await page.locator('[data-testid=tally]').innerText();
    const wordCounts = words.reduce((m, w) => m.set(w, (m.get(w) ?? 0) + 1), new Map());
    check([...wordCounts].every(([w, n]) => tally.includes(`${n} ${w}`)) && (wordCounts.has('drifting') || !tally.includes('drifting')),
      'the summary counts the words the badges show', `${tally} vs badges ${words.join(', ')}`);
    check(tally.includes(`more than ${PAGE_MAX_AGE_TEXT} ago`), 'the overview states the max age it judges staleness by', tally);

    // Alignment on the overview: the aligned IMU's axis map and misalignment, the unidentified one
    // says so, and a magnetometer-only device has nothing in that column.
    const briefOf = async (id) => (await page.locator(`tr[data-device="${id}"] [data-testid=alignment-brief]`).allInnerTexts()).join(' | ');
    const brief9 = await briefOf('imu-09');
    check(brief9.startsWith(MPU9250_TRUTH.axisMap) && /misalignment [\d.]+ ± [\d.]+°/.test(brief9),
      `the overview gives imu-09's axis map ${MPU9250_TRUTH.axisMap} and misalignment`, brief9 || '(nothing shown)');
    const brief10 = await briefOf('imu-10');
    check(brief10.startsWith(MPU9250_TRUTH.axisMap) && brief10.includes('not identified') && !brief10.includes('misalignment'),
      'the overview says imu-10\'s alignment is not identified', brief10 || '(nothing shown)');
    const brief1 = await briefOf('imu-01');
    const overviewHeads = await page.locator('table.devices thead th').allTextContents();
    check(brief1 === '' && overviewHeads.some((t) => t.startsWith('Alignment')),
      'the overview has an alignment column, empty for the magnetometer-only imu-01', `imu-01: "${brief1}"; columns ${overviewHeads.join(', ')}`);

    // Suits: suit-a lists imu-02, whose only batch was refused, so it is not ready.
    if (await page.locator('#suit-open').count()) {
      await page.fill('#suit-open', 'suit-a');
      await page.press('#suit-open', 'Enter');
    }
    await page.waitForSelector('[data-suit="suit-a"]', { timeout: 15_000 }).catch(() => {});
    const suitText = await page.locator('[data-suit="suit-a"]').innerText().catch(() => '');
    check(suitText.includes('Not ready') && suitText.includes('left_forearm'), 'suit-a shows "Not ready" with its members', suitText.slice(0, 120));
    const memberBriefs = await page.$$eval('[data-suit="suit-a"] .members li', (els) => els.map((li) =>
      [li.querySelector('a')?.textContent ?? '', li.querySelector('[data-testid=alignment-axis-map]')?.textContent ?? '']));
    check(JSON.stringify(memberBriefs.map(([, map]) => map)) === JSON.stringify(['', '', MPU9250_TRUTH.axisMap]),
      'suit-a gives the axis map of its aligned member (chest = imu-09) only', JSON.stringify(memberBriefs));
    await page.screenshot({ path: join(artifacts, 'overview.png'), fullPage: true });

    // Keyboard only: Tab to the imu-01 link and press Enter.
    await page.focus('body');
    let reached = false;
    for (let k = 0; k < 40 && !reached; k++) {
      await page.keyboard.press('Tab');
      reached = await page.evaluate(() => document.activeElement?.textContent === 'imu-01' && document.activeElement.tagName === 'A');
    }
    if (check(reached, 'keyboard: Tab reaches the imu-01 link')) {
      await page.keyboard.press('Enter');
    } else {
      await page.goto(`${base}/#/device/imu-01`);
    }
    await page.waitForFunction(() => location.hash === '#/device/imu-01');
    await page.waitForSelector('.projection canvas', { timeout: 15_000 });
    await page.waitForSelector('.history-chart canvas', { timeout: 15_000 });
    await page.waitForTimeout(300);  // ResizeObserver-driven paints
    check(await page.evaluate(() => document.activeElement?.tagName) === 'H1', 'keyboard: focus moves to the new page heading');

    const rawPixels = await countPixels(page, '.device-data .projection canvas', 'blue');
    const calPixels = await countPixels(page, '.device-data .projection canvas', 'orange');
    check(rawPixels.length === 3 && rawPixels.every((n) => n > MIN_SAMPLE_PIXELS), 'three projections draw the raw samples', `blue pixels ${rawPixels}`);
    check(calPixels.length === 3 && calPixels.every((n) => n > MIN_SAMPLE_PIXELS), 'three projections draw the calibrated samples', `orange pixels ${calPixels}`);
    const skyPixels = await countPixels(page, '.device-data .sky canvas', 'coloured');
    check(skyPixels.length === 1 && skyPixels[0] > MIN_SAMPLE_PIXELS, 'coverage map is drawn', `coloured pixels ${skyPixels}`);
    const chartPixels = await countPixels(page, '.history-chart canvas', 'coloured');
    check(chartPixels.length >= 3 && chartPixels.every((n) => n > MIN_SERIES_PIXELS), 'offset, radii and rmse history charts are drawn', `coloured pixels ${chartPixels}`);
    const historyRows = await page.locator('table.history tbody tr').count();
    check(historyRows === 4, 'history table lists the 4 batches of imu-01', `rows ${historyRows}`);
    const alignmentShown = await page.locator('[data-testid=alignment], section[aria-labelledby=alignment-title], [data-testid=dip-plot]').count();
    const historyHeads = await page.locator('table.history thead th').allTextContents();
    check(alignmentShown === 0 && !historyHeads.includes('Axis map'),
      'a magnetometer-only device shows no alignment section and no alignment columns', `${alignmentShown} alignment elements; columns ${historyHeads.join(', ')}`);
    const driftText = await page.locator('section[aria-labelledby=drift-title]').innerText();
    check(driftText.includes('Stable'), 'drift section of imu-01 (four tumbles of one unchanged sensor) reads "Stable"', driftText.slice(0, 100));
    check(/Repeatability[^\n]*\n?offset [-\d.]+ \/ /.test(driftText), 'drift section shows the repeatability (modelled 1σ of a repeat calibration)', driftText.slice(0, 300));
    const noThermal = await page.locator('section[aria-labelledby=thermal-title]').innerText();
    check(noThermal.includes('No thermal model: '), 'a device without temperatures says "no thermal model" and why', noThermal.slice(0, 200));
    const unlabelled = await page.$$eval('input, select, textarea', (els) => els
      .filter((e) => e.type !== 'hidden' && !(e.labels && e.labels.length) && !e.getAttribute('aria-label')).map((e) => e.name || e.id));
    check(unlabelled.length === 0, 'every form control has a label', unlabelled.join(', '));
    const undescribed = await page.$$eval('canvas', (els) => els
      .filter((c) => !(c.getAttribute('aria-label') || c.closest('[role=img][aria-label]'))).length);
    check(undescribed === 0, 'every canvas carries a text label (role=img + aria-label)', `${undescribed} without`);
    await page.screenshot({ path: join(artifacts, 'device.png'), fullPage: true });

    // Export menu: Betaflight (offsets only) → a download named by the server and the loss shown.
    await page.selectOption('[data-testid=export-target]', 'betaflight');
    await page.fill('#export-counts', '6.67');
    const [download] = await Promise.all([
      page.waitForEvent('download', { timeout: 10_000 }).catch(() => null),
      page.click('[data-testid=export-menu] button[type=submit]'),
    ]);
    check(download?.suggestedFilename() === 'imu-01-betaflight.txt', 'export menu downloads the server\'s file', download?.suggestedFilename() ?? 'no download');
    const lostText = await page.locator('[data-testid=export-lost]').innerText({ timeout: 10_000 }).catch(() => '');
    check(/soft iron/.test(lostText), 'export menu shows what Betaflight cannot hold', lostText.slice(0, 120));

    // Upload through the device page: a fifth good tumble → the page shows the stored verdict.
    const good = join(dir, 'imu-01-new.csv');
    writeFileSync(good, toCsv(batch({ seed: 104 })));
    const up = await uploadThroughPage(page, good);
    const newest = (await api(base, 'GET', '/v1/devices/imu-01/calibrations?limit=1')).json.items[0];
    check(up.verdict === (newest.accepted ? 'Accepted' : 'Refused'), 'device-page upload shows the verdict the server stored',
      `page ${up.verdict ?? up.error}, server ${newest.accepted}`);
    check(newest.accepted === true, 'the uploaded good tumble is accepted');
    await page.waitForTimeout(300);
    const upPixels = await countPixels(page, '.upload-card-result .projection canvas', 'orange');
    check(upPixels.length === 3 && upPixels.every((n) => n > MIN_SAMPLE_PIXELS), 'upload result draws its projections at once', `${upPixels}`);
    await page.screenshot({ path: join(artifacts, 'device-upload.png'), fullPage: true });

    // A device whose only batch was refused: its raw samples and the reasons, in words.
    await page.goto(`${base}/#/device/imu-02`);
    await page.waitForSelector('section[aria-labelledby=proj-title] canvas', { timeout: 15_000 });
    await page.waitForTimeout(300);
    const refusedRaw = await countPixels(page, '.device-data .projection canvas', 'blue');
    check(refusedRaw.length === 3 && refusedRaw.every((n) => n > MIN_SAMPLE_PIXELS), 'refused device page draws the raw samples', `${refusedRaw}`);
    const refusedText = await page.locator('section[aria-labelledby=proj-title]').innerText();
    check(refusedText.includes('Refused:'), 'refused device page says why in words', refusedText.slice(0, 120));
    // Its coverage map: the cells of the stored (refused) fit, as its upload answered them.
    await page.waitForSelector('.device-data figure.sky canvas', { timeout: 15_000 }).catch(() => {});
    await page.waitForTimeout(300);
    const refusedSky = await page.locator('.device-data figure.sky').getAttribute('data-server-empty').catch(() => null);
    const storedEmpty = (seeded['imu-02']?.calibration?.coverage?.empty_cells ?? []).join(',');
    check(refusedSky === storedEmpty, 'a device whose batches were all refused shows the coverage map of the stored cells',
      `page ${refusedSky} vs stored ${storedEmpty}`);
    const refusedSkyPixels = await countPixels(page, '.device-data .sky canvas', 'coloured');
    check(refusedSkyPixels.length === 1 && refusedSkyPixels[0] > MIN_SAMPLE_PIXELS, 'the refused device\'s coverage map is drawn', `${refusedSkyPixels}`);
    await page.screenshot({ path: join(artifacts, 'device-refused.png'), fullPage: true });

    // The device whose offset moved: the drift section carries the server's verdict.
    const drift3 = await api(base, 'GET', '/v1/devices/imu-03/drift');
    const wantDrift = expectedDrift(MOVED_UT);
    check(drift3.status === 200 && drift3.json.verdict === wantDrift,
      `the server's drift verdict for a ${MOVED_UT} µT offset move is ${wantDrift}`, `${drift3.status} ${drift3.json?.verdict}: ${drift3.json?.reason}`);
    await page.goto(`${base}/#/device/imu-03`);
    await page.waitForSelector('[data-testid=drift]', { timeout: 15_000 }).catch(() => {});
    const label = await page.locator('[data-testid=drift] .badge').innerText().catch(() => '(no drift badge)');
    const wantLabel = wantDrift === 'stable' ? 'Stable' : wantDrift === 'recalibrate' ? 'Recalibrate' : 'Drifting';
    check(label.startsWith(wantLabel), `drift verdict of imu-03 reads "${wantLabel}"`, `shown ${label}`);
    await page.waitForTimeout(300);
    await page.screenshot({ path: join(artifacts, 'device-drifting.png'), fullPage: true });

    // The device calibrated at eight temperatures: offset vs temperature per axis, the model's
    // curve and its ±1σ band, drawn (pixels), and the slope the server found.
    const thermal4 = await api(base, 'GET', '/v1/devices/imu-04/thermal');
    check(thermal4.status === 200 && thermal4.json.identified && thermal4.json.order >= 1,
      'imu-04 has a thermal model of order ≥ 1', JSON.stringify(thermal4.json).slice(0, 200));
    await page.goto(`${base}/#/device/imu-04`);
    await page.waitForSelector('[data-testid=thermal-x] canvas', { timeout: 15_000 });
    await page.waitForTimeout(300);
    const thermalPixels = await countPixels(page, '[data-testid=thermal] .chart canvas', 'coloured');
    check(thermalPixels.length === 3 && thermalPixels.every((n) => n > MIN_SERIES_PIXELS),
      'offset vs temperature is drawn for each axis', `coloured pixels ${thermalPixels}`);
    const thermalText = await page.locator('[data-testid=thermal]').innerText();
    check(thermalText.includes('b1 (µT/°C)') && thermalText.includes('±'), 'the model coefficients are given with units and ±1σ', thermalText.slice(0, 300));
    await page.screenshot({ path: join(artifacts, 'device-thermal.png'), fullPage: true });

    // Axis ticks: plain decimals with the step's digits (0 is "0", never -5.55e-17 or 1.00e+5), and
    // neighbouring labels apart by at least the gap (web/src/plots/canvas.ts TICK_LABEL_GAP_PX = 8)
    // on the x axis and clear of the y axis title (18 px + 4 px) — for a device in gauss (steps of
    // 0.2) and one in counts (labels of six digits and a sign).
    for (const id of ['imu-06', 'imu-07']) {
      await page.goto(`${base}/#/device/${id}`);
      await page.waitForSelector('.device-data .projection canvas[data-x-ticks]', { timeout: 15_000 }).catch(() => {});
      const axes = await page.$$eval('.device-data .projection canvas', (els) => els.map((c) => ({ ...c.dataset })));
      const bad = axes.flatMap((a, k) => {
        const labels = `${a.xTicks ?? ''} ${a.yTicks ?? ''}`.trim().split(' ');
        const problems = [];
        if (!a.xTicks || labels.some((l) => !/^-?\d+(\.\d+)?$/.test(l) || /^-0(\.0*)?$/.test(l))) problems.push(`labels ${labels.join(' ')}`);
        if (!labels.includes('0')) problems.push(`no 0 among ${labels.join(' ')}`);
        if (!(Number(a.tickSpacingPx) >= Number(a.widestTickPx) + 8)) problems.push(`spacing ${a.tickSpacingPx} px for labels ${a.widestTickPx} px wide`);
        if (!(Number(a.leftMarginPx) >= Number(a.widestYTickPx) + 22)) problems.push(`left margin ${a.leftMarginPx} px for y labels ${a.widestYTickPx} px wide`);
        return problems.map((p) => `plane ${k}: ${p}`);
      });
      check(axes.length === 3 && bad.length === 0, `${id}: projection ticks are plain, include 0 and do not overlap`, bad.join('; ') || `${axes.length} planes`);
    }
    await page.screenshot({ path: join(artifacts, 'device-counts.png'), fullPage: true });

    // The aligned IMU: the alignment section with the axis map, misalignment and dip as generated,
    // the per-sample dip residual plot drawn with the rejected samples marked, and the misalignment
    // and dip over time.
    await page.goto(`${base}/#/device/imu-09`);
    await page.waitForSelector('[data-testid=dip-plot] canvas', { timeout: 15_000 }).catch(() => {});
    await page.waitForSelector('.history-chart canvas', { timeout: 15_000 }).catch(() => {});
    await page.waitForTimeout(300);
    const alignText = async (id) => (await page.locator(`[data-testid=alignment] [data-testid=${id}]`).innerText().catch(() => '')).trim();
    const axisMap = await alignText('axis-map');
    check(axisMap.startsWith(MPU9250_TRUTH.axisMap) && axisMap.includes('right-handed'),
      `imu-09 shows the axis map ${MPU9250_TRUTH.axisMap} (right-handed)`, axisMap || '(no axis map shown)');
    const misalignment = await alignText('misalignment');
    const misMatch = /^([\d.]+) ± ([\d.]+)°$/.exec(misalignment);
    check(misMatch !== null && Math.abs(Number(misMatch[1]) - MPU9250_TRUTH.mountingDeg) <= IMU_MISALIGNMENT_TOLERANCE_DEG,
      `imu-09 shows a misalignment "x ± σ°" within ${IMU_MISALIGNMENT_TOLERANCE_DEG}° of the generated ${MPU9250_TRUTH.mountingDeg}°`, misalignment || '(none shown)');
    const dipShown = await alignText('dip');
    const dipMatch = /^([\d.]+) ± ([\d.]+)°$/.exec(dipShown);
    // The dip's own 1σ is ≈ 0.62°/√N = 0.03°; 0.3° is the same generous bound as the misalignment's.
    check(dipMatch !== null && Math.abs(Number(dipMatch[1]) - MPU9250_TRUTH.dipDeg) <= IMU_MISALIGNMENT_TOLERANCE_DEG,
      `imu-09 shows a dip "x ± σ°" near the generated ${MPU9250_TRUTH.dipDeg}°`, dipShown || '(none shown)');
    const headingShown = await alignText('heading-std');
    check(/^[\d.]+°/.test(headingShown), 'imu-09 shows the predicted heading 1σ in degrees', headingShown || '(none shown)');
    const dipPixels = await countPixels(page, '[data-testid=dip-plot] canvas', 'coloured');
    check(dipPixels.length === 1 && dipPixels[0] > MIN_SAMPLE_PIXELS, 'the per-sample dip residual plot is drawn', `coloured pixels ${dipPixels}`);
    const marked = await page.locator('[data-testid=dip-plot] canvas').getAttribute('data-rejected').catch(() => null);
    const serverRejected = seeded['imu-09'].calibration.alignment.rejected ?? [];
    const disturbed = new Set(seededImu.disturbed);
    // Of 16 samples whose accelerometer was turned 10° about a random axis, the dip of most moves by
    // more than the 4.685 robust σ (≈ 2.9°) rejection bound: at least one is rejected, and only
    // disturbed samples are (an undisturbed sample 4.685σ out happens once in ~10⁵).
    check(serverRejected.length > 0 && serverRejected.every((k) => disturbed.has(k)),
      'the server rejects only samples generated mid-motion (and some)', `rejected ${serverRejected.join(',')}; disturbed ${seededImu.disturbed.join(',')}`);
    check(marked === serverRejected.join(','), 'the dip plot marks exactly the samples the server rejected', `marked ${marked} vs server ${serverRejected.join(',')}`);
    const angleCharts = await page.$$eval('.history-chart', (els) => els.filter((e) => /Misalignment|Dip/.test(e.querySelector('h3')?.textContent ?? ''))
      .map((e) => e.querySelector('canvas') ? 1 : 0));
    const anglePixels = await countPixels(page, '.history-chart:has(h3:text-matches("Misalignment|^Dip")) canvas', 'coloured');
    check(angleCharts.length === 2 && anglePixels.length === 2 && anglePixels.every((n) => n > MIN_SERIES_PIXELS),
      'imu-09 charts its misalignment and dip over time', `${angleCharts.length} charts, coloured pixels ${anglePixels}`);
    const imuHeads = await page.locator('table.history thead th').allTextContents();
    const imuCells = await page.locator('table.history tbody tr').first().locator('td').allInnerTexts();
    check(imuHeads.includes('Axis map') && imuCells.includes(MPU9250_TRUTH.axisMap), 'imu-09\'s history table gives each batch\'s axis map',
      `${imuHeads.join(', ')} / ${imuCells.join(', ')}`);
    const driftMap = await page.locator('[data-testid=drift-axis-map]').innerText().catch(() => '');
    const driftMis = await page.locator('[data-testid=drift-misalignment]').innerText().catch(() => '');
    check(driftMap.startsWith(MPU9250_TRUTH.axisMap) && /change [-\d.]+°/.test(driftMis),
      'imu-09\'s drift section follows the mounting and the misalignment', `${driftMap} / ${driftMis}`);
    await page.screenshot({ path: join(artifacts, 'device-aligned.png'), fullPage: true });

    // An alignment that is not identified: the page says so and why, in the server's words and in
    // plain words, says the IMU frame is not usable yet, and charts no misalignment or dip.
    await page.goto(`${base}/#/device/imu-10`);
    await page.waitForSelector('[data-testid=alignment]', { timeout: 15_000 }).catch(() => {});
    await page.waitForSelector('.history-chart canvas', { timeout: 15_000 }).catch(() => {});
    await page.waitForSelector('.device-data .projection canvas', { timeout: 15_000 }).catch(() => {});
    const reasons10 = seeded['imu-10'].calibration.alignment.reasons;
    const identified10 = await alignText('alignment-identified');
    const block10 = await page.locator('[data-testid=alignment]').innerText().catch(() => '');
    check(identified10 === `no (${reasons10.join(', ')})` && reasons10.every((r) => block10.includes(`${r} — `)) &&
      block10.includes('not usable yet'),
      'imu-10 says its alignment is not identified, why, and that the IMU frame is not usable yet', `${identified10} / ${block10.slice(0, 300)}`);
    const angleCharts10 = await page.$$eval('.history-chart h3', (els) => els.filter((e) => /Misalignment|^Dip/.test(e.textContent ?? '')).length);
    check(angleCharts10 === 0, 'an unidentified alignment is not charted over time', `${angleCharts10} angle charts`);
    await page.screenshot({ path: join(artifacts, 'device-unidentified.png'), fullPage: true });

    // A calibration older than the page's max age: the drift section says stale, and by which age.
    await page.goto(`${base}/#/device/imu-08`);
    await page.waitForSelector('[data-testid=stale]', { timeout: 15_000 }).catch(() => {});
    const stale = await page.locator('[data-testid=stale]').innerText().catch(() => '');
    check(stale.startsWith('yes') && stale.includes(`max age ${PAGE_MAX_AGE_TEXT}`), 'a 400-day-old calibration reads "Stale: yes" with the max age shown', stale);

    // Upload through the overview for a new device, upper hemisphere only: gen.mjs's expectation
    // (accepted; empty = the cells its true directions miss), the page must say what the server
    // stored, and its map must mark exactly those empty cells.
    await page.goto(`${base}/#/`);
    await page.waitForSelector('tr[data-device="imu-01"]');
    const cap = join(dir, 'imu-05-cap.csv');
    const capBatch = batchWithDirections({ seed: 500, coverage: 'cap' });
    const capWant = expectedFit('cap', capBatch.directions);
    writeFileSync(cap, toCsv(capBatch.samples));
    const uploadUrls = [];
    page.on('request', (r) => { if (r.method() === 'POST' && /\/batches\b/.test(r.url())) uploadUrls.push(new URL(r.url())); });
    const up2 = await uploadThroughPage(page, cap, 'imu-05');
    const conventionShown = await page.locator('form.upload-form [data-testid=accel-convention]').isVisible().catch(() => false);
    const capQuery = uploadUrls.find((u) => u.pathname.endsWith('/imu-05/batches'))?.searchParams;
    check(!conventionShown && capQuery !== undefined && !capQuery.has('accel_convention'),
      'a magnetometer-only file gets no accelerometer sign choice and the upload sends no accel_convention',
      `choice shown ${conventionShown}; query ${capQuery}`);
    const stored = (await api(base, 'GET', '/v1/devices/imu-05/calibrations?limit=1')).json.items[0];
    check(stored.accepted === capWant.accepted, 'the server accepts the upper-hemisphere batch, as its generation implies', JSON.stringify(stored.reasons));
    check(up2.verdict === (stored.accepted ? 'Accepted' : 'Refused'), 'overview upload for a new device shows the stored verdict',
      `page ${up2.verdict ?? up2.error}, server ${stored.accepted}`);
    const sky = page.locator('.upload-card-result figure.sky');
    const serverEmpty = await sky.getAttribute('data-server-empty');
    const browserEmpty = await sky.getAttribute('data-browser-empty');
    check(serverEmpty === capWant.emptyCells.join(','), 'the server\'s empty cells are the ones the true directions miss',
      `server ${serverEmpty} vs truth ${capWant.emptyCells.join(',')}`);
    check(serverEmpty === browserEmpty, 'coverage map cells match the server (browser layout = fit.hpp layout)',
      `server ${serverEmpty} vs browser ${browserEmpty}`);
    check((up2.text ?? '').includes('cells empty'), 'upload result states the empty cells in words');
    await page.waitForSelector('tr[data-device="imu-05"]', { timeout: 15_000 }).catch(() => {});
    check(await page.locator('tr[data-device="imu-05"]').count() === 1, 'overview refreshes to list the new device');
    await page.screenshot({ path: join(artifacts, 'overview-upload.png'), fullPage: true });

    // A 6-column file through the overview's form, its accelerometer negated as a `gravity` driver
    // writes it: the form asks for the sign convention (after warning about a 6-column file without
    // the header), sends the one chosen, and the server stores it with the batch. Negating the
    // accelerometer mirrors the axis map the data implies (with the wrong convention the server
    // finds "-y,-x,+z", left-handed), so the generated "+y,+x,-z" (right-handed) comes back only
    // when `gravity` reached the fit.
    await page.goto(`${base}/#/`);
    await page.waitForSelector('tr[data-device="imu-01"]');
    const driverImu = imuBatch({ seed: 1100 });
    const negated = driverImu.accel.map((a) => a.map((c) => -c));
    const noHeader = join(dir, 'imu-11-no-header.csv');
    writeFileSync(noHeader, toImuCsv(driverImu.samples, negated).split('\n').slice(1).join('\n'));
    await page.fill('input[name=device_id]', 'imu-11');
    await page.setInputFiles('form.upload-form input[type=file]', noHeader);
    const warned = await page.waitForSelector('form.upload-form [data-testid=accel-header-warning]', { state: 'visible', timeout: 5000 })
      .then(() => true, () => false);
    check(warned, 'a 6-column file without the header gets the sign choice and a warning that the header is needed');
    const withHeader = join(dir, 'imu-11.csv');
    writeFileSync(withHeader, toImuCsv(driverImu.samples, negated));
    await page.setInputFiles('form.upload-form input[type=file]', withHeader);
    const asked = await page.waitForSelector('form.upload-form [data-testid=accel-convention]', { state: 'visible', timeout: 5000 })
      .then(() => true, () => false);
    const headerWarningGone = !(await page.locator('form.upload-form [data-testid=accel-header-warning]').isVisible().catch(() => false));
    const hints = asked ? await page.locator('form.upload-form [data-testid=accel-convention]').innerText() : '';
    const defaultChoice = asked ? await page.locator('form.upload-form input[name=accel_convention]:checked').getAttribute('value') : null;
    check(asked && headerWarningGone && defaultChoice === 'specific_force' && hints.includes('+1 g') && hints.includes('−1 g'),
      'a 6-column file with the header gets the sign choice (specific force by default) with what each means',
      `shown ${asked}, header warning gone ${headerWarningGone}, default ${defaultChoice}: ${hints.slice(0, 200)}`);
    if (asked) await page.check('form.upload-form input[name=accel_convention][value=gravity]');
    await page.click('form.upload-form button[type=submit]');
    await page.waitForSelector('[data-testid=upload-result], .upload-card-result .alert-error', { timeout: 15_000 });
    const imuQuery = uploadUrls.find((u) => u.pathname.endsWith('/imu-11/batches'))?.searchParams;
    check(imuQuery?.get('accel_convention') === 'gravity', 'the form sends the chosen accel_convention=gravity', `query ${imuQuery}`);
    const imuStored = (await api(base, 'GET', '/v1/devices/imu-11/calibrations?limit=1')).json?.items?.[0];
    const imuSamples = imuStored ? await api(base, 'GET', `/v1/devices/imu-11/batches/${imuStored.batch_id}/samples`) : null;
    check(imuSamples?.json?.accel_convention === 'gravity' && imuSamples.json.accel?.length === negated.length,
      'the server stores the batch\'s accelerometer samples with accel_convention gravity (samples route)',
      `${imuSamples?.status} accel_convention ${imuSamples?.json?.accel_convention}, ${imuSamples?.json?.accel?.length} accel rows`);
    const imuCal = (await api(base, 'GET', '/v1/devices/imu-11/calibration')).json?.calibration;
    check(imuCal?.alignment?.axis_map === MPU9250_TRUTH.axisMap && imuCal.alignment.handedness === 'right',
      `with gravity sent, the stored alignment has the generated axis map ${MPU9250_TRUTH.axisMap} (right-handed)`,
      JSON.stringify(imuCal?.alignment && { axis_map: imuCal.alignment.axis_map, handedness: imuCal.alignment.handedness }));
    const resultMap = await page.locator('.upload-card-result [data-testid=alignment] [data-testid=axis-map]').innerText().catch(() => '');
    check(resultMap.startsWith(MPU9250_TRUTH.axisMap), 'the upload result shows that axis map', resultMap || '(none shown)');
    await page.screenshot({ path: join(artifacts, 'overview-upload-imu.png'), fullPage: true });

    check(errors.length === 0, 'no script errors in the page', errors.join(' | '));
    await context.close();
    await tokenFlow(browser, dir);
  } finally {
    if (browser) await browser.close().catch(() => {});
    if (server) await stopServer(server);
    rmSync(dir, { recursive: true, force: true });
  }
  console.log(`screenshots: ${artifacts}`);
  console.log(`${passed} passed, ${failed} failed`);
  return failed === 0 ? 0 : 1;
}

main().then((code) => process.exit(code), (err) => {
  console.log(`FAIL ${err.stack ?? err}`);
  console.log(`${passed} passed, ${failed + 1} failed`);
  process.exit(1);
});
