// Browser test of the dashboard: Debian's chromium, driven headless by playwright-core, against
// `spreadsense serve --demo` on a free loopback port with a fresh database. Checks that every
// progress bar reaches 100 %, that each plot has the number of traces the API's data calls for,
// that plots without data say so, that the submit form's design inputs are those GET
// /api/designs lists for each design, that a campaign can be submitted through the form, that a
// calibration submitted through its form gets its misfit, parameter-trace, residual and
// uncertainty plots with one point per evaluation (parameter, target), and that the console
// stays free of errors. Screenshots go to SS_SCREENSHOTS (build/screenshots).
//
// usage: node dashboard.mjs SPREADSENSE_BINARY SOURCE_DIR SCREENSHOT_DIR
import { spawn } from 'node:child_process';
import { mkdtempSync, mkdirSync, rmSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { chromium } from 'playwright-core';

const [binary, sourceDir, shotDir] = process.argv.slice(2);
if (!binary || !sourceDir || !shotDir) {
  console.error('usage: node dashboard.mjs SPREADSENSE_BINARY SOURCE_DIR SCREENSHOT_DIR');
  process.exit(2);
}
mkdirSync(shotDir, { recursive: true });
const work = mkdtempSync(join(tmpdir(), 'ss-browser-'));
const started = Date.now();
const elapsed = () => `${((Date.now() - started) / 1000).toFixed(1)} s`;
let failures = 0;
let checks = 0;
function check(ok, what) {
  checks += 1;
  if (ok) {
    console.log(`ok   ${what}`);
  } else {
    failures += 1;
    console.log(`FAIL ${what}`);
  }
}

// ---------------------------------------------------------------- the server
const server = spawn(binary, ['serve', '--demo', '--db', join(work, 'demo.db'), '--port', '0', '--workers', '2',
                              '--static', join(sourceDir, 'web_static')], { stdio: ['ignore', 'pipe', 'pipe'] });
let serverLog = '';
server.stderr.on('data', (d) => { serverLog += d; });
const base = await new Promise((resolve, reject) => {
  let out = '';
  const timer = setTimeout(() => reject(new Error(`no dashboard URL after 30 s; stderr:\n${serverLog}`)), 30000);
  server.stdout.on('data', (d) => {
    out += d;
    const m = out.match(/dashboard at (http:\/\/\S+)/);
    if (m) {
      clearTimeout(timer);
      resolve(m[1]);
    }
  });
  server.on('exit', (code) => reject(new Error(`server exited with ${code}:\n${serverLog}`)));
});
console.log(`server at ${base} (${elapsed()})`);
const api = async (path) => {
  const r = await fetch(new URL(path, base));
  if (!r.ok) throw new Error(`${path}: HTTP ${r.status}`);
  return r.json();
};

// ---------------------------------------------------------------- the browser
const context = await chromium.launchPersistentContext(join(work, 'profile'), {
  executablePath: '/usr/bin/chromium',
  headless: true,
  args: ['--headless', '--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run', '--disable-background-networking',
         '--disable-component-update', '--disable-sync', '--disable-dev-shm-usage'],
  viewport: { width: 1400, height: 1000 },
  // playwright-core 1.48 (the newest that runs on Debian 12's Node 18) polls waitForFunction
  // predicates through eval, which the dashboard's CSP (script-src 'self') rightly forbids.
  bypassCSP: true,
});
const page = context.pages()[0] || (await context.newPage());
const consoleErrors = [];
page.on('console', (msg) => { if (msg.type() === 'error') consoleErrors.push(`${page.url()}: ${msg.text()}`); });
page.on('pageerror', (err) => consoleErrors.push(`${page.url()}: uncaught ${err.message}`));
page.on('response', (res) => { if (res.status() >= 400) consoleErrors.push(`${res.url()}: HTTP ${res.status()}`); });

// What each figure should hold, from the API's data (the page builds its figures on its own).
const KEY = ['H_mean_um', 'phi_mean', 'RA_attack_deg', 'RA_HL_deg', 'y'];
function expectedPlots(c, runs, report) {
  const want = new Map(); // plot id -> trace count (0: a "no data" note)
  let metrics = KEY.filter((m) => runs.metric_keys.includes(m));
  if (!metrics.length) metrics = (c.metrics || []).filter((m) => runs.metric_keys.includes(m));
  if (!metrics.length) metrics = runs.metric_keys.slice(0, 4);
  const done = runs.runs.filter((r) => r.status === 'done');
  if (report.oat) {
    for (const m of metrics) {
      if (!report.oat[m]) continue;
      const perParam = new Map();
      for (const f of Object.keys(report.oat[m])) {
        const p = f.split('@')[0];
        perParam.set(p, (perParam.get(p) || 0) + 1);
      }
      for (const [p, n] of perParam) want.set(`effect:${m}:${p}`, n);
    }
  } else {
    for (const m of metrics) for (const f of runs.factors)
      if (done.some((r) => r.metrics[m] != null)) want.set(`scatter:${m}:${f}`, 1);
  }
  const withSeries = (key) => done.filter((r) => r.series && Array.isArray(r.series[key]) && r.series[key].length);
  const d43 = withSeries('D43_profile');
  const perPoint = new Map();
  for (const r of d43) perPoint.set(r.point_index, (perPoint.get(r.point_index) || 0) + 1);
  want.set('d43', [...perPoint.values()].reduce((s, n) => s + 1 + (n > 1 ? 1 : 0), 0));
  want.set('ra', 2 * withSeries('RA_series').length);
  for (const [m, by] of Object.entries(report.oat || {}))
    want.set(`oat-rank:${m}`, 1 + (Object.values(by).some((e) => e.noise_std != null) ? 1 : 0));
  for (const [m, by] of Object.entries(report.factorial || {}))
    want.set(`factorial:${m}`, 1 + (Object.values(by).some((e) => e.noise_std != null) ? 1 : 0));
  for (const m of Object.keys(report.regression || {})) want.set(`regression:${m}`, 2);
  for (const m of Object.keys(report.morris || {})) want.set(`morris:${m}`, 1);
  for (const m of Object.keys(report.sobol || {})) want.set(`sobol:${m}`, 2);
  return want;
}

// The submit form's design inputs as the page shows them, and the design object of its file.
async function formDesign() {
  const inputs = await page.$$eval('[data-design-field]', (es) => es.map((e) => ({
    name: e.dataset.designField, label: e.parentElement.firstChild.textContent, min: e.min, max: e.max, step: e.step, value: e.value })));
  const spec = JSON.parse(await page.inputValue('textarea[name=campaign_json]'));
  return { inputs, spec };
}

// Switching the design shows the fields /api/designs lists for it (labels, ranges, starting
// values: the suggested one, else the default), and the file follows: its design object holds
// those fields, its factors levels or bounds as the design says; a value typed in stays when
// the design changes to another with that field.
async function checkDesignInputs(designs) {
  const options = await page.$$eval('select[name=design] option', (os) => os.map((o) => o.value));
  check(JSON.stringify(options) === JSON.stringify(designs.map((d) => d.name)), `the form offers the designs of /api/designs (${options.join(', ')})`);
  const kinds = await page.evaluate(async () => Object.keys((await import(new URL('plots.js', location.href).href)).PLOT_KINDS));
  for (const d of designs) {
    check(d.plots.every((k) => kinds.includes(k)), `plots.js draws every figure of ${d.name} (${d.plots.join(', ')})`);
    await page.selectOption('select[name=design]', d.name);
    const { inputs, spec } = await formDesign();
    const want = d.fields.map((f) => ({ name: f.name, label: f.label, min: String(f.min), max: String(f.max), step: f.even ? '2' : '',
                                        value: String(f.suggested ?? f.default) }));
    check(JSON.stringify(inputs) === JSON.stringify(want), `design ${d.name}: the form shows the fields [${d.fields.map((f) => f.label).join(', ')}] (got ${JSON.stringify(inputs)})`);
    const object = { type: d.name, ...Object.fromEntries(want.map((f) => [f.name, Number(f.value)])) };
    check(JSON.stringify(spec.design) === JSON.stringify(object), `design ${d.name}: the file's design is ${JSON.stringify(object)} (got ${JSON.stringify(spec.design)})`);
    const other = d.factors === 'levels' ? 'bounds' : 'levels';
    check(spec.factors.length > 0 && spec.factors.every((f) => d.factors in f && !(other in f)), `design ${d.name}: the factors give ${d.factors}`);
    if (d.fields.length) await page.locator('form[aria-label="submit a campaign"]').screenshot({ path: join(shotDir, `form-${d.name}.png`) });
  }
  const withSeed = designs.filter((d) => d.fields.some((f) => f.name === 'seed'));
  if (withSeed.length >= 2) {
    await page.selectOption('select[name=design]', withSeed[0].name);
    await page.fill('input[data-design-field=seed]', '11');
    await page.selectOption('select[name=design]', withSeed[1].name);
    const { inputs, spec } = await formDesign();
    check(inputs.find((f) => f.name === 'seed').value === '11' && spec.design.seed === 11, `a typed seed stays from ${withSeed[0].name} to ${withSeed[1].name}`);
  }
}

async function drawnPlots() {
  return page.evaluate(() => Object.fromEntries([...document.querySelectorAll('[data-plot]')].map((e) => [
    e.dataset.plot, e.dataset.empty === 'true' ? 0 : (e.data ? e.data.length : -1)])));
}

async function checkPlots(label, want) {
  const got = await drawnPlots();
  for (const [id, n] of want) {
    check(id in got, `${label}: plot ${id} is on the page`);
    if (id in got) check(got[id] === n, `${label}: ${id} has ${n} trace(s)${n === 0 ? ' (says there is no data)' : ''}, got ${got[id]}`);
  }
  for (const id of Object.keys(got)) if (!want.has(id)) check(false, `${label}: unexpected plot ${id}`);
}

try {
  // Campaigns page, and a campaign submitted through its form.
  await page.goto(base);
  await page.waitForSelector('body[data-ready="campaigns"]');
  const demo = await api('api/campaigns');
  check(demo.length === 4, `the demo submitted 4 campaigns (got ${demo.length})`);
  // The fidelity study's verdict beside the preset: standard is the default for sensitivity.
  const presetInfo = await api('api/presets');
  for (const name of ['spreading-standard', 'spreading-quick']) {
    await page.selectOption('select[name=preset]', name);
    const note = (await page.textContent('.preset-note')) || '';
    const want = presetInfo.presets.find((p) => p.name === name).use.note;
    check(note === want, `the form shows ${name}'s use beside the preset ("${note.slice(0, 40)}...")`);
  }
  const standardLabel = await page.textContent('select[name=preset] option[value="spreading-standard"]');
  check(standardLabel.includes('default for sensitivity'), `spreading-standard is labelled the default for sensitivity (${standardLabel})`);
  await page.selectOption('select[name=preset]', 'function');
  check(((await page.textContent('.preset-note')) || '') === '', 'no note for a preset the study did not judge');
  await checkDesignInputs(await api('api/designs'));
  await page.selectOption('select[name=design]', 'oat');
  await page.fill('input[name=same_initial_state]', '2');
  await page.fill('input[name=name]', 'browser-form-oat');
  await page.click('button[type=submit]');
  await page.waitForSelector('body[data-ready^="campaign:"]');
  const formId = Number(new URL(page.url()).hash.split('/')[2]);
  const formCampaign = await api(`api/campaigns/${formId}`);
  check(formCampaign.name === 'browser-form-oat' && formCampaign.design === 'oat', `the form created campaign ${formId} (oat)`);

  await page.goto(base);
  await page.waitForSelector('body[data-ready="campaigns"]');
  await page.screenshot({ path: join(shotDir, 'campaigns-running.png'), fullPage: true });
  // Every bar to 100 % (the DEM campaign takes the longest).
  await page.waitForFunction(() => {
    const bars = [...document.querySelectorAll('.bar[role=progressbar]')];
    return bars.length === 5 && bars.every((b) => b.getAttribute('aria-valuenow') === '100');
  }, null, { timeout: 420000, polling: 500 });
  check(true, `all 5 progress bars reached 100 % (${elapsed()})`);
  await page.waitForTimeout(1200); // one more poll: statuses settle to done
  await page.screenshot({ path: join(shotDir, 'campaigns-done.png'), fullPage: true });

  for (const c of await api('api/campaigns')) {
    check(c.status === 'done', `campaign ${c.id} ${c.name} is done (status ${c.status}, ${c.failed} failed)`);
    await page.goto(`${base}#/campaigns/${c.id}`);
    await page.waitForSelector(`body[data-ready^="campaign:${c.id}:"]`, { timeout: 60000 });
    const withSeries = c.base_preset !== 'function';
    const [detail, runs, report] = await Promise.all([api(`api/campaigns/${c.id}`),
      api(`api/campaigns/${c.id}/runs${withSeries ? '?series=D43_profile,RA_series' : ''}`), api(`api/campaigns/${c.id}/sensitivity`)]);
    const rows = await page.locator('table[aria-label=runs] tbody tr').count();
    check(rows === runs.runs.length, `campaign ${c.id}: runs table has ${runs.runs.length} rows (got ${rows})`);
    await checkPlots(`campaign ${c.id} ${c.name}`, expectedPlots(detail, runs, report));
    await page.screenshot({ path: join(shotDir, `campaign-${c.id}-${c.name}.png`), fullPage: true });

    // The run page of the first finished run.
    const first = runs.runs.find((r) => r.status === 'done');
    if (first) {
      await page.goto(`${base}#/runs/${first.run_hash}`);
      await page.waitForSelector(`body[data-ready="run:${first.run_hash}"]`);
      const run = await api(`api/runs/${first.run_hash}`);
      const grid = (g) => (g && Array.isArray(g.values) && g.nx && g.ny ? 1 : 0);
      await checkPlots(`run ${first.run_hash.slice(0, 8)} of ${c.name}`,
        new Map([['hmap', grid(run.series.H_map_um)], ['phimap', grid(run.series.phi_map)]]));
      if (withSeries) {
        check(grid(run.series.H_map_um) === 1, `${c.name}: the run has an H_map_um to draw`);
        const healthText = await page.locator('dl.kv').first().innerText();
        check(healthText.includes('max_overlap_ratio') && healthText.includes('blade_force_max_N'), `${c.name}: the run page shows the run's health`);
      }
      await page.screenshot({ path: join(shotDir, `run-${c.name}.png`), fullPage: true });
    }
  }
  // The CSV link works from the page's origin.
  const csv = await page.evaluate(async (id) => (await fetch(`api/campaigns/${id}/results.csv`)).text(), formId);
  check(csv.startsWith('point_index,replicate_kind,replicate_index,run_hash,status,'), 'results.csv downloads from the dashboard');

  // Calibrations: the form's example (two linear function scenes, instant runs), submitted
  // through the page, then its plots against the API's history and result.
  await page.goto(`${base}#/calibrations`);
  await page.waitForSelector('body[data-ready="calibrations"]');
  await page.click('form[aria-label="submit a calibration"] button[type=submit]');
  await page.waitForSelector('body[data-ready^="calibration:"]');
  const calId = Number(new URL(page.url()).hash.split('/')[2]);
  await page.waitForSelector(`body[data-ready^="calibration:${calId}:done:"]`, { timeout: 120000 });
  const cal = await api(`api/calibrations/${calId}`);
  check(cal.status === 'done', `calibration ${calId} is done (${cal.status} ${cal.reason})`);
  const n = cal.history.length;
  check(n > 4 && n === cal.result.evaluations, `calibration ${calId}: ${n} evaluations in its history`);
  const figs = await page.evaluate(() => Object.fromEntries([...document.querySelectorAll('[data-plot]')].map((e) => [e.dataset.plot, {
    empty: e.dataset.empty === 'true',
    traces: e.data ? e.data.map((t) => ({ type: t.type, x: t.x ? t.x.length : 0, y: t.y ? t.y.length : 0, ys: t.y ? [...t.y] : [], xs: t.x ? [...t.x] : [] })) : [],
    shapes: e.layout && e.layout.shapes ? e.layout.shapes.map((sh) => [sh.type, sh.y0, sh.y1]) : [],
  }])));
  const misfit = figs['calib-misfit'];
  check(misfit && misfit.traces.length === 2 && misfit.traces[0].x === n && misfit.traces[1].x === n,
    `misfit plot: evaluations and best so far, ${n} points each (got ${JSON.stringify(misfit && misfit.traces.map((t) => t.x))})`);
  if (misfit) {
    const want = cal.history.map((e) => e.misfit);
    check(misfit.traces[0].ys.every((v, i) => v === want[i]), 'misfit plot: the values are the history\'s misfits');
    const running = misfit.traces[1].ys;
    check(running.every((v, i) => i === 0 || v <= running[i - 1]), 'misfit plot: best so far never rises');
    check(Math.abs(running[n - 1] - cal.best_misfit) <= 1e-12 * (1 + cal.best_misfit), 'misfit plot: best so far ends at the best misfit');
  }
  for (const f of cal.free) {
    const fig = figs[`calib-param:${f.name}`];
    check(fig && fig.traces.length === 1 && fig.traces[0].x === n, `parameter trace ${f.name}: ${n} points (got ${fig && fig.traces.map((t) => t.x)})`);
    if (!fig) continue;
    check(fig.traces[0].ys.every((v, i) => v === cal.history[i].params[f.name]), `parameter trace ${f.name}: the history's values`);
    const lines = fig.shapes.filter((sh) => sh[0] === 'line').map((sh) => sh[1]);
    check(lines.includes(f.bounds[0]) && lines.includes(f.bounds[1]), `parameter trace ${f.name}: bounds ${f.bounds} drawn`);
    const band = fig.shapes.find((sh) => sh[0] === 'rect');
    const b = cal.best[f.name], sd = cal.uncertainty[f.name];
    if (sd == null) check(!band, `parameter trace ${f.name}: no band for a parameter without a std`);
    else check(band && Math.abs(band[1] - (b - sd)) < 1e-12 && Math.abs(band[2] - (b + sd)) < 1e-12, `parameter trace ${f.name}: best ± std band`);
  }
  check(Object.keys(figs).filter((k) => k.startsWith('calib-param:')).length === cal.free.length, `one parameter trace per free parameter (${cal.free.length})`);
  const res = figs['calib-residuals'];
  const targetNames = Object.keys(cal.result.targets);
  check(res && res.traces.length === 1 && res.traces[0].type === 'bar' && res.traces[0].y === targetNames.length,
    `residual bars: one per target (${targetNames.length})`);
  if (res) check(res.traces[0].ys.every((v, i) => v === cal.result.targets[targetNames[i]].normalised_residual), 'residual bars: the normalised residuals');
  const unc = figs['calib-uncertainty'];
  check(unc && unc.traces.length === 1 && unc.traces[0].x === cal.free.length, `uncertainty plot: one point per free parameter (${cal.free.length})`);
  // The example's x3 enters neither target: the page must say it is not identifiable.
  check(cal.free.length === 3 && cal.identifiable.x1 === true && cal.identifiable.x2 === true && cal.identifiable.x3 === false,
    `the example: x1, x2 identifiable, x3 not (${JSON.stringify(cal.identifiable)})`);
  check(Math.abs(cal.best.x1 - 0.3) < cal.uncertainty.x1 && Math.abs(cal.best.x2 - 0.7) < cal.uncertainty.x2,
    `the example recovers x1 = 0.3, x2 = 0.7 within their std (${JSON.stringify(cal.best)} ± ${JSON.stringify(cal.uncertainty)})`);
  const verdicts = await page.locator('table[aria-label=parameters] .verdict').allInnerTexts();
  check(verdicts.length === cal.free.length && verdicts.every((v, i) => v === (cal.identifiable[cal.free[i].name] ? 'identifiable' : 'NOT identifiable')),
    `the identifiable verdicts are shown (${verdicts.join(', ')})`);
  await page.screenshot({ path: join(shotDir, `calibration-${calId}.png`), fullPage: true });
  await page.goto(`${base}#/calibrations`);
  await page.waitForSelector('body[data-ready="calibrations"]');
  const calRows = await page.locator('table[aria-label=calibrations] tbody tr').count();
  check(calRows === 1, `the calibrations page lists 1 calibration (got ${calRows})`);
  await page.screenshot({ path: join(shotDir, 'calibrations.png'), fullPage: true });
} catch (e) {
  failures += 1;
  console.log(`FAIL ${e.stack || e}`);
  try { await page.screenshot({ path: join(shotDir, 'failure.png'), fullPage: true }); } catch { /* already closed */ }
} finally {
  check(consoleErrors.length === 0, `no console errors${consoleErrors.length ? `:\n  ${consoleErrors.join('\n  ')}` : ''}`);
  await context.close();
  server.kill('SIGTERM');
  const code = await new Promise((resolve) => { server.on('exit', (c) => resolve(c)); setTimeout(() => resolve('timeout'), 15000); });
  check(code === 0, `the server stopped cleanly on SIGTERM (exit ${code})`);
  rmSync(work, { recursive: true, force: true });
}
console.log(`browser test took ${elapsed()}`);
console.log(`browser: ${checks - failures} passed, ${failures} failed`);
process.exit(failures ? 1 : 0);
