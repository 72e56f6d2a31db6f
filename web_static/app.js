// The dashboard: #/ campaigns (list with live progress, submit form), #/campaigns/ID (runs,
// effects, profiles, sensitivity), #/runs/HASH (bed height map, metrics, health),
// #/calibrations (list, submit form), #/calibrations/ID (misfit, parameter traces, residuals,
// uncertainty and identifiability).
import { ApiError, designsByName, getJSON, postJSON, token } from './api.js';
import * as P from './plots.js';

const app = document.getElementById('app');
const FINISHED = new Set(['done', 'failed', 'cancelled']);
const PLOT_CONFIG = { displaylogo: false, responsive: true };
let view = 0; // bumped on every navigation: timers and fetches of an older view stop
const timers = [];

function el(tag, attrs = {}, ...children) {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) {
    if (v == null || v === false) continue;
    if (k === 'class') e.className = v;
    else if (k === 'text') e.textContent = v;
    else if (k.startsWith('on')) e.addEventListener(k.slice(2), v);
    else if (k === 'dataset') Object.assign(e.dataset, v);
    else e.setAttribute(k, v === true ? '' : v);
  }
  for (const c of children.flat()) if (c != null) e.append(c.nodeType ? c : document.createTextNode(String(c)));
  return e;
}

function fmt(v, digits = 4) {
  if (v == null) return '–';
  if (typeof v !== 'number') return String(v);
  if (v === 0) return '0';
  const a = Math.abs(v);
  return a >= 1e5 || a < 1e-3 ? v.toExponential(3) : Number(v.toPrecision(digits)).toString();
}

function statusBadge(s) {
  return el('span', { class: `status ${s}`, text: s });
}

function ended(c) {
  return c.total - c.queued - c.running;
}

function progressBar(c) {
  const pct = c.total > 0 ? Math.floor((100 * ended(c)) / c.total) : 0;
  const bar = el('div', { class: `bar${pct === 100 ? ' complete' : ''}${c.failed > 0 ? ' has-failed' : ''}`, role: 'progressbar',
                          'aria-valuemin': 0, 'aria-valuemax': 100, 'aria-valuenow': pct, dataset: { campaign: c.id } },
                 el('span'), el('em', { text: `${pct} % (${ended(c)}/${c.total})` }));
  bar.firstChild.style.width = `${pct}%`;
  return bar;
}

function eta(c) {
  if (FINISHED.has(c.status)) return '';
  return c.eta_s == null ? 'ETA ?' : `ETA ${Math.round(c.eta_s)} s`;
}

function every(ms, fn) {
  const mine = view;
  const tick = async () => {
    if (mine !== view) return;
    try {
      await fn();
    } catch (e) {
      console.warn('refresh failed:', e.message);
    }
    if (mine === view) timers.push(setTimeout(tick, ms));
  };
  timers.push(setTimeout(tick, ms));
}

function showError(where, e) {
  where.replaceChildren(el('div', { class: 'error', role: 'alert', text: e instanceof ApiError ? `${e.message} [${e.code}]` : String(e.message || e) }));
}

// A Plotly figure, or a sentence saying there is nothing to draw.
async function plotInto(card, id, fig, emptyText, tall = false) {
  card.replaceChildren();
  if (!fig || !fig.data || !fig.data.length) {
    card.append(el('div', { class: 'nodata', dataset: { plot: id, empty: 'true' }, text: emptyText }));
    return;
  }
  const div = el('div', { class: `plot${tall ? ' tall' : ''}`, dataset: { plot: id } });
  card.append(div);
  await Plotly.newPlot(div, fig.data, fig.layout, PLOT_CONFIG);
}

async function plotGrid(container, figures, emptyText) {
  container.replaceChildren();
  if (!figures.length) {
    container.append(el('div', { class: 'card' }, el('div', { class: 'nodata', dataset: { empty: 'true' }, text: emptyText })));
    return;
  }
  const grid = el('div', { class: 'grid' });
  container.append(grid);
  for (const f of figures) {
    const card = el('div', { class: 'card' });
    grid.append(card);
    await plotInto(card, f.id, f.fig, '');
  }
}

// A campaign whose design the registry does not name (the runs of a calibration): its runs as a
// scatter, no report section.
const NO_DESIGN = { name: '', factors: 'bounds', fields: [], report_section: '', plots: ['scatter'] };

// ---------------------------------------------------------------- campaigns page

function defaultFactors(preset) {
  if (!preset) return [];
  if (preset.kind === 'function') return ['x1', 'x2', 'x3'].map((p) => ({ param: p, contact: '', levels: '-3, -1.5, 0, 1.5, 3', bounds: '-3.14159, 3.14159' }));
  if (preset.kind === 'spreading') return [{ param: 'sliding_friction', contact: 'po/po', levels: '0.4, 0.7, 1.0', bounds: '0.2, 1.2' }];
  const c = preset.scene.contact && preset.scene.contact['po/po'];
  if (c && c.sliding_friction != null) return [{ param: 'sliding_friction', contact: 'all', levels: `${c.sliding_friction}`, bounds: '0.2, 1.2' }];
  const numeric = Object.keys(preset.scene).find((k) => typeof preset.scene[k] === 'number' && !['seed', 'replicate'].includes(k));
  return numeric ? [{ param: numeric, contact: '', levels: `${preset.scene[numeric]}`, bounds: '' }] : [];
}

function numbers(text) {
  return text.split(',').map((s) => s.trim()).filter((s) => s !== '').map(Number);
}

function submitForm(info, designs, onCreated) {
  const presets = info.presets;
  const state = { factors: [] };
  const typed = {}; // design inputs the user changed, by field name: kept when the design changes
  const name = el('input', { name: 'name', required: true, size: 28 });
  const preset = el('select', { name: 'preset' }, presets.map((p) => el('option', {
    value: p.name, text: `${p.name} (${p.kind})${p.use && p.use.sensitivity_default ? ', default for sensitivity' : ''}`,
  })));
  // What a spreading level is for, from the fidelity study.
  const presetNote = el('small', { class: 'muted preset-note' });
  const design = el('select', { name: 'design' }, [...designs.keys()].map((d) => el('option', { value: d, text: d })));
  const mainFields = el('fieldset');
  const same = el('input', { name: 'same_initial_state', type: 'number', min: 1, value: 3, size: 4 });
  const gen = el('input', { name: 'new_generation', type: 'number', min: 0, value: 0, size: 4 });
  const everyPoint = el('input', { name: 'every_point', type: 'checkbox' });
  const factorsBox = el('div');
  const preview = el('textarea', { name: 'campaign_json', spellcheck: 'false', 'aria-label': 'campaign JSON' });
  const message = el('div', { role: 'status' });
  const paramList = el('datalist', { id: 'param-list' });

  const currentPreset = () => presets.find((p) => p.name === preset.value);
  const showNote = () => {
    const p = currentPreset();
    presetNote.textContent = p && p.use ? p.use.note : '';
  };
  preset.addEventListener('change', showNote);
  showNote();
  const currentDesign = () => designs.get(design.value);
  const usesLevels = () => currentDesign().factors === 'levels';

  // The design's own inputs, as the registry describes its fields; untouched, a field shows the
  // design's suggested value, else its default.
  const designValue = (f) => typed[f.name] ?? String(f.suggested ?? f.default ?? f.min);
  function designInput(f) {
    const input = el('input', { name: `design_${f.name}`, type: 'number', min: f.min, max: f.max, step: f.even ? 2 : null,
                                value: designValue(f), size: 6, dataset: { designField: f.name },
                                oninput: (e) => { typed[f.name] = e.target.value; } });
    return el('label', {}, f.label, input);
  }
  const nameLabel = el('label', {}, 'name', name);
  const presetLabel = el('label', {}, 'preset', preset);
  const designLabel = el('label', {}, 'design', design);
  const drawDesignFields = () => mainFields.replaceChildren(nameLabel, presetLabel, designLabel, ...currentDesign().fields.map(designInput));

  function build() {
    const spec = { name: name.value, base: { preset: preset.value }, factors: [], design: { type: design.value } };
    for (const f of state.factors) {
      const out = { param: f.param };
      if (f.contact) out.contact = f.contact;
      if (usesLevels()) out.levels = numbers(f.levels);
      else out.bounds = numbers(f.bounds);
      spec.factors.push(out);
    }
    for (const f of currentDesign().fields) spec.design[f.name] = Number(designValue(f));
    const rep = {};
    if (Number(same.value) !== 1) rep.same_initial_state = Number(same.value);
    if (Number(gen.value) !== 0) rep.new_generation = Number(gen.value);
    if (everyPoint.checked) rep.every_point = true;
    if (Object.keys(rep).length) spec.replicates = rep;
    preview.value = JSON.stringify(spec, null, 2);
  }

  function drawFactors() {
    factorsBox.replaceChildren();
    state.factors.forEach((f, i) => {
      const param = el('input', { value: f.param, list: 'param-list', size: 18, 'aria-label': `factor ${i + 1} parameter`, oninput: (e) => { f.param = e.target.value; build(); } });
      const contact = el('select', { 'aria-label': `factor ${i + 1} contact`, onchange: (e) => { f.contact = e.target.value; build(); } },
                         el('option', { value: '', text: '(no contact)' }), info.contacts.map((c) => el('option', { value: c, text: c, selected: c === f.contact })));
      const values = el('input', { value: usesLevels() ? f.levels : f.bounds, size: 28, 'aria-label': `factor ${i + 1} ${usesLevels() ? 'levels' : 'bounds'}`,
                                    oninput: (e) => { if (usesLevels()) f.levels = e.target.value; else f.bounds = e.target.value; build(); } });
      const remove = el('button', { type: 'button', class: 'secondary', text: '−', title: 'remove factor', onclick: () => { state.factors.splice(i, 1); drawFactors(); build(); } });
      factorsBox.append(el('div', { class: 'factor-row' }, el('label', {}, 'parameter', param), el('label', {}, 'contact', contact),
                           el('label', {}, usesLevels() ? 'levels (comma-separated)' : 'bounds: lo, hi', values), remove));
    });
  }

  function resetForPreset() {
    const p = currentPreset();
    state.factors = defaultFactors(p);
    const fields = Object.keys(p.scene).filter((k) => typeof p.scene[k] === 'number' && !['seed', 'replicate'].includes(k));
    paramList.replaceChildren(...info.contact_params.concat(fields).map((v) => el('option', { value: v })));
    name.value = `${p.name}-${design.value}-${new Date().toISOString().slice(11, 19).replaceAll(':', '')}`;
    drawFactors();
    build();
  }

  const form = el('form', { class: 'submit', 'aria-label': 'submit a campaign', onsubmit: async (e) => {
    e.preventDefault();
    message.replaceChildren(el('span', { class: 'muted', text: 'Submitting…' }));
    try {
      const res = await postJSON('api/campaigns', preview.value);
      message.replaceChildren(el('span', { class: 'ok', text: res.created ? `Campaign ${res.id} created (${res.total} runs).` : `Same file as campaign ${res.id}.` }));
      onCreated(res);
    } catch (err) {
      showError(message, err);
    }
  } },
  mainFields,
  presetNote,
  el('fieldset', {}, el('label', {}, 'same initial state', same), el('label', {}, 'new generations', gen), el('label', {}, 'every point', everyPoint)),
  el('h3', { text: 'Factors' }), factorsBox, paramList,
  el('p', {}, el('button', { type: 'button', class: 'secondary', text: '+ factor', onclick: () => { state.factors.push({ param: '', contact: '', levels: '', bounds: '' }); drawFactors(); build(); } })),
  el('h3', { text: 'Campaign file (edit freely before submitting)' }), preview,
  el('p', {}, el('button', { type: 'submit', text: 'Submit campaign' })), message);

  form.addEventListener('input', (e) => { if (e.target !== preview) build(); });
  preset.addEventListener('change', resetForPreset);
  design.addEventListener('change', () => { drawDesignFields(); drawFactors(); build(); });
  drawDesignFields();
  resetForPreset();
  return form;
}

function campaignRows(list) {
  return list.map((c) => el('tr', { dataset: { campaign: c.id } },
    el('td', { class: 'num', text: c.id }),
    el('td', {}, el('a', { href: `#/campaigns/${c.id}`, text: c.name })),
    el('td', {}, c.calibration_id ? el('a', { href: `#/calibrations/${c.calibration_id}`, text: `calibration ${c.calibration_id}` }) : c.design),
    el('td', { text: c.base_preset || '(scene)' }),
    el('td', {}, statusBadge(c.status)),
    el('td', {}, progressBar(c)),
    el('td', { class: 'num', text: `${c.done} / ${c.failed} / ${c.unstable}` }),
    el('td', { text: eta(c) })));
}

async function campaignsPage() {
  const [list, info, designs] = await Promise.all([getJSON('api/campaigns'), getJSON('api/presets'), designsByName()]);
  const tbody = el('tbody', {}, campaignRows(list));
  const empty = el('p', { class: 'muted', text: 'No campaign yet: submit one below.', hidden: list.length > 0 });
  const table = el('table', { 'aria-label': 'campaigns' },
    el('thead', {}, el('tr', {}, ['id', 'name', 'design', 'preset', 'status', 'progress', 'done / failed / unstable', ''].map((h) => el('th', { text: h })))), tbody);
  app.replaceChildren(el('h1', { text: 'Campaigns' }), empty, el('div', { class: 'table-wrap' }, table),
    el('h2', { text: 'Submit a campaign' }), submitForm(info, designs, (c) => { location.hash = `#/campaigns/${c.id}`; }));
  document.body.dataset.ready = 'campaigns';
  every(1000, async () => {
    const now = await getJSON('api/campaigns');
    tbody.replaceChildren(...campaignRows(now));
    empty.hidden = now.length > 0;
  });
}

// ---------------------------------------------------------------- campaign page

function runsTable(runsBody, metrics) {
  const factors = runsBody.factors;
  const head = ['point', 'replicate', 'status', ...factors, ...metrics, 'run'];
  const rows = runsBody.runs.map((r) => el('tr', {},
    el('td', { class: 'num', text: r.point_index }),
    el('td', { text: r.replicate_kind === 'none' ? '–' : `${r.replicate_kind} ${r.replicate_index}` }),
    el('td', { title: r.reason || '' }, statusBadge(r.status)),
    factors.map((f) => el('td', { class: 'num', text: fmt(r.factors ? r.factors[f] : null) })),
    metrics.map((m) => el('td', { class: 'num', text: fmt(r.metrics[m]) })),
    el('td', {}, el('a', { href: `#/runs/${r.run_hash}`, text: r.run_hash.slice(0, 10) }))));
  return el('div', { class: 'table-wrap' }, el('table', { 'aria-label': 'runs' },
    el('thead', {}, el('tr', {}, head.map((h) => el('th', { text: h })))), el('tbody', {}, rows)));
}

async function campaignPage(id) {
  const mine = view;
  const header = el('div');
  const runsBox = el('div');
  const effectsBox = el('div');
  const d43Box = el('div', { class: 'card' });
  const raBox = el('div', { class: 'card' });
  const sensBox = el('div');
  const fidelityHead = el('h2', { text: 'Accuracy against cost', hidden: true });
  const fidelityBox = el('div');
  const eventsBox = el('div', { class: 'events' });
  app.replaceChildren(header, fidelityHead, fidelityBox,
    el('h2', { text: 'Runs' }), runsBox,
    el('h2', { text: 'Metrics against factor levels' }), effectsBox,
    el('h2', { text: 'D43 along the bed' }), d43Box,
    el('h2', { text: 'Recoating angles over blade travel' }), raBox,
    el('h2', { text: 'Sensitivity' }), sensBox,
    el('h2', { text: 'Recent events' }), eventsBox);

  let lastKey = '';
  async function refresh() {
    const c = await getJSON(`api/campaigns/${id}`);
    if (mine !== view) return;
    header.replaceChildren(el('h1', {}, `Campaign ${c.id}: ${c.name} `, statusBadge(c.status)),
      el('div', { class: 'summary' }, progressBar(c),
        el('span', { text: `${c.total} runs: ${c.done} done, ${c.running} running, ${c.queued} queued, ${c.failed} failed, ${c.unstable} unstable, ${c.cancelled} cancelled` }),
        el('span', { class: 'muted', text: `${c.design} design · ${c.factors.join(', ')} · ${eta(c)}` }),
        el('a', { href: `api/campaigns/${c.id}/results.csv`, download: `campaign-${c.id}-results.csv`, text: 'results.csv' }),
        FINISHED.has(c.status) ? null : el('button', { class: 'danger', text: 'Cancel', onclick: async (e) => {
          e.target.disabled = true;
          try { await postJSON(`api/campaigns/${c.id}/cancel`, {}); } catch (err) { showError(eventsBox, err); }
          lastKey = '';
          await refresh();
        } })));
    eventsBox.replaceChildren(...c.events.slice().reverse().map((e) => el('div', {},
      el('span', { class: 'muted', text: new Date(e.ts * 1000).toLocaleTimeString() }), ` ${e.kind} `, e.message || '')));
    // Tables and plots only change when a run ends.
    const key = `${c.status}:${ended(c)}:${c.done}`;
    if (key === lastKey) return;
    lastKey = key;
    const hints = (await designsByName()).get(c.design) || NO_DESIGN;
    if (mine !== view) return;
    const kinds = [];
    for (const k of hints.plots) {
      const kind = P.PLOT_KINDS[k];
      if (!kind) console.warn(`the ${c.design} design names plot kind ${k}, which plots.js does not draw`);
      else if (!kind.applies || kind.applies(c)) kinds.push(kind);
    }
    const withSeries = c.base_preset !== 'function';
    const series = withSeries ? ['D43_profile', 'RA_series', ...kinds.flatMap((k) => k.series || [])].join(',') : '';
    const [runs, report] = await Promise.all([
      getJSON(`api/campaigns/${id}/runs${series ? `?series=${series}` : ''}`),
      getJSON(`api/campaigns/${id}/sensitivity`)]);
    if (mine !== view) return;
    const metrics = P.metricsToShow(runs.metric_keys, c.metrics);
    runsBox.replaceChildren(runsTable(runs, metrics));

    // The design's figures, by the box they go in.
    const context = { campaign: c, runs, report, section: report[hints.report_section], metrics };
    const figures = new Map();
    for (const k of kinds) figures.set(k.box, (figures.get(k.box) || []).concat(k.figures(context).filter((f) => f.fig)));
    await plotGrid(effectsBox, figures.get('effects') || [], 'No finished run has these metrics yet.');
    await plotInto(d43Box, 'd43', P.d43Figure(runs.runs), 'No D43_profile in this campaign\'s runs (only spreading scenes record one).');
    await plotInto(raBox, 'ra', P.raFigure(runs.runs), 'No RA_series in this campaign\'s runs (only spreading scenes record one).', true);

    if (figures.has('fidelity')) {
      fidelityHead.hidden = false;
      await plotGrid(fidelityBox, figures.get('fidelity'), 'Needs replicates at every setting (replicates.every_point) and finished runs.');
    }
    await plotGrid(sensBox, figures.get('sensitivity') || [], 'No sensitivity result yet.');
    if (report.notes && report.notes.length) sensBox.append(el('ul', { class: 'muted' }, report.notes.map((n) => el('li', { text: n }))));
    if (mine === view) document.body.dataset.ready = `campaign:${id}:${c.status}:${c.done}`;
  }
  await refresh();
  every(1500, async () => {
    const status = header.querySelector('.status');
    if (status && FINISHED.has(status.textContent) && lastKey.startsWith(status.textContent)) return;
    await refresh();
  });
}

// ---------------------------------------------------------------- run page

const HEALTH_KEYS = ['max_overlap_ratio', 'blade_force_max_N', 'blade_force_mean_N', 'particles_generated', 'particles_deposited',
  'particles_in_heap', 'particles_removed', 'empty_boxes'];

function kv(pairs) {
  return el('dl', { class: 'kv' }, pairs.flatMap(([k, v]) => [el('dt', { text: k }), el('dd', { text: fmt(v, 6) })]));
}

async function runPage(hash) {
  const run = await getJSON(`api/runs/${hash}`);
  const timings = run.series.timings || {};
  const metrics = Object.entries(run.metrics).filter(([k]) => !HEALTH_KEYS.includes(k));
  const health = HEALTH_KEYS.filter((k) => k in run.metrics).map((k) => [k, run.metrics[k]]);
  for (const k of ['particles', 'steps', 'dt_s', 'wall_time_s', 'particle_steps_per_s']) if (timings[k] != null) health.push([k, timings[k]]);
  const hmap = el('div', { class: 'card' });
  const phimap = el('div', { class: 'card' });
  app.replaceChildren(
    el('h1', {}, `Run ${hash.slice(0, 12)}… `, statusBadge(run.status)),
    el('p', { class: 'muted', text: `${run.scene.kind || ''} scene, seed ${run.scene.seed ?? run.seed}, replicate ${run.scene.replicate ?? 0}, ${run.attempts} attempt(s)${run.reason ? ` — ${run.reason}` : ''}` }),
    el('h2', { text: 'Bed height map' }), hmap,
    el('h2', { text: 'Bed density map' }), phimap,
    el('div', { class: 'grid' },
      el('div', {}, el('h2', { text: 'Health' }), health.length ? kv(health) : el('p', { class: 'nodata', text: 'No health values recorded.' })),
      el('div', {}, el('h2', { text: 'Metrics' }), metrics.length ? kv(metrics) : el('p', { class: 'nodata', text: 'No numeric metric.' }))),
    el('h2', { text: 'Resolved scene' }), el('details', {}, el('summary', { text: 'scene JSON' }), el('pre', { class: 'scene', text: JSON.stringify(run.scene, null, 2) })));
  await plotInto(hmap, 'hmap', P.gridFigure(run.series.H_map_um, 'Local bed height H (µm)', 'H (µm)'), 'No H_map_um in this run (only spreading scenes record the bed).', true);
  await plotInto(phimap, 'phimap', P.gridFigure(run.series.phi_map, 'Local packing fraction φ', 'φ'), 'No phi_map in this run.', true);
  document.body.dataset.ready = `run:${hash}`;
}

// ---------------------------------------------------------------- calibrations page

// Targets produced at x1 = 0.3, x2 = 0.7 by two linear functions that do not depend on x3: the
// fit recovers x1 and x2 in a second and reports x3 as not identifiable.
function exampleCalibration() {
  // The fit sets x1..x3; a non-integer placeholder keeps them continuous (JSON has no 0.0).
  const scene = (c) => ({ kind: 'function', name: 'linear', coefficients: c, noise_std: 0, seed: 1, replicate: 0, x1: 0.5, x2: 0.5, x3: 0.5 });
  return {
    name: `linear-${new Date().toISOString().slice(11, 19).replaceAll(':', '')}`,
    free: [{ param: 'x1', bounds: [0, 1], start: 0.8 }, { param: 'x2', bounds: [0, 1], start: 0.2 }, { param: 'x3', bounds: [0, 1] }],
    targets: [{ name: 'A', metric: 'y', value: 1.7, sigma: 0.02, scene: scene([1, 2, 0]) },
              { name: 'B', metric: 'y', value: 0.2, sigma: 0.02, scene: scene([3, -1, 0]) }],
    method: { type: 'direct', algorithm: 'bobyqa', max_evaluations: 40 },
    analysis: { replicates: 1 },
  };
}

function calibrationRows(list) {
  return list.map((c) => el('tr', { dataset: { calibration: c.id } },
    el('td', { class: 'num', text: c.id }),
    el('td', {}, el('a', { href: `#/calibrations/${c.id}`, text: c.name })),
    el('td', {}, statusBadge(c.status)),
    el('td', { class: 'num', text: c.evaluations }),
    el('td', { class: 'num', text: fmt(c.best_misfit) }),
    el('td', {}, c.campaign_id ? el('a', { href: `#/campaigns/${c.campaign_id}`, text: `campaign ${c.campaign_id}` }) : '–'),
    el('td', { class: 'muted', text: c.reason || '' })));
}

async function calibrationsPage() {
  const list = await getJSON('api/calibrations');
  const tbody = el('tbody', {}, calibrationRows(list));
  const empty = el('p', { class: 'muted', text: 'No calibration yet: submit one below.', hidden: list.length > 0 });
  const table = el('table', { 'aria-label': 'calibrations' },
    el('thead', {}, el('tr', {}, ['id', 'name', 'status', 'evaluations', 'best misfit', 'runs', 'reason'].map((h) => el('th', { text: h })))), tbody);
  const text = el('textarea', { name: 'calibration_json', spellcheck: 'false', 'aria-label': 'calibration JSON' });
  text.value = JSON.stringify(exampleCalibration(), null, 2);
  const message = el('div', { role: 'status' });
  const form = el('form', { class: 'submit', 'aria-label': 'submit a calibration', onsubmit: async (e) => {
    e.preventDefault();
    message.replaceChildren(el('span', { class: 'muted', text: 'Submitting…' }));
    try {
      const res = await postJSON('api/calibrations', text.value);
      message.replaceChildren(el('span', { class: 'ok', text: res.created ? `Calibration ${res.id} created.` : `Same file as calibration ${res.id}.` }));
      location.hash = `#/calibrations/${res.id}`;
    } catch (err) {
      showError(message, err);
    }
  } },
  el('p', { class: 'muted' }, 'A calibration file as in orchestrator/CALIBRATION.md: free parameters with bounds, targets (metric, value, sigma, scene), method. ',
     'The example fits three parameters of linear function scenes that do not depend on x3.'),
  text, el('p', {}, el('button', { type: 'submit', text: 'Submit calibration' })), message);
  app.replaceChildren(el('h1', { text: 'Calibrations' }), empty, el('div', { class: 'table-wrap' }, table),
    el('h2', { text: 'Submit a calibration' }), form);
  document.body.dataset.ready = 'calibrations';
  every(1500, async () => {
    const now = await getJSON('api/calibrations');
    tbody.replaceChildren(...calibrationRows(now));
    empty.hidden = now.length > 0;
  });
}

// ---------------------------------------------------------------- calibration page

function parameterTable(c) {
  const r = c.result;
  const share = r && r.identifiability ? r.identifiability.null_share : {};
  const rows = c.free.map((f) => {
    const ok = c.identifiable ? c.identifiable[f.name] : null;
    return el('tr', { dataset: { param: f.name } },
      el('td', { text: f.name }),
      el('td', { class: 'num', text: `${fmt(f.bounds[0])} – ${fmt(f.bounds[1])}` }),
      el('td', { class: 'num', text: fmt(f.start) }),
      el('td', { class: 'num', text: c.best ? fmt(c.best[f.name], 6) : '–' }),
      el('td', { class: 'num', text: c.uncertainty ? fmt(c.uncertainty[f.name], 3) : '–' }),
      el('td', {}, ok == null ? '–' : el('span', { class: `verdict ${ok ? 'yes' : 'no'}`, text: ok ? 'identifiable' : 'NOT identifiable' })),
      el('td', { class: 'num', text: share && share[f.name] != null ? fmt(share[f.name], 3) : '–' }));
  });
  return el('div', { class: 'table-wrap' }, el('table', { 'aria-label': 'parameters' },
    el('thead', {}, el('tr', {}, ['parameter', 'bounds', 'start', 'best', '± std', 'verdict', 'null share'].map((h) => el('th', { text: h })))),
    el('tbody', {}, rows)));
}

function targetTable(c) {
  const r = c.result;
  const rows = c.targets.map((t) => {
    const rt = r && r.targets ? r.targets[t.name] : null;
    return el('tr', { dataset: { target: t.name } },
      el('td', { text: t.name }), el('td', { text: t.metric }),
      el('td', { class: 'num', text: fmt(t.value, 6) }),
      el('td', { class: 'num', text: t.sigma != null ? fmt(t.sigma) : `weight ${fmt(t.weight)}` }),
      el('td', { class: 'num', text: r ? fmt(r.outputs[t.name], 6) : '–' }),
      el('td', { class: 'num', text: c.residuals ? fmt(c.residuals[t.name]) : '–' }),
      el('td', { class: 'num', text: rt ? fmt(rt.effective_sigma) : '–' }),
      el('td', { class: 'num', text: rt ? fmt(rt.normalised_residual, 3) : '–' }));
  });
  return el('div', { class: 'table-wrap' }, el('table', { 'aria-label': 'targets' },
    el('thead', {}, el('tr', {}, ['target', 'metric', 'value', 'σ', 'fitted', 'residual', 'σ_eff', 'residual / σ_eff'].map((h) => el('th', { text: h })))),
    el('tbody', {}, rows)));
}

async function calibrationPage(id) {
  const mine = view;
  const header = el('div');
  const paramsBox = el('div');
  const targetsBox = el('div');
  const misfitBox = el('div', { class: 'card' });
  const tracesBox = el('div');
  const residualBox = el('div', { class: 'card' });
  const uncertaintyBox = el('div', { class: 'card' });
  const notesBox = el('div');
  app.replaceChildren(header,
    el('h2', { text: 'Parameters' }), paramsBox,
    el('h2', { text: 'Targets' }), targetsBox,
    el('h2', { text: 'Misfit against evaluation' }), misfitBox,
    el('h2', { text: 'Parameter traces' }), tracesBox,
    el('div', { class: 'grid' },
      el('div', {}, el('h2', { text: 'Residuals' }), residualBox),
      el('div', {}, el('h2', { text: 'Uncertainty' }), uncertaintyBox)),
    notesBox);

  let lastKey = '';
  async function refresh() {
    const c = await getJSON(`api/calibrations/${id}`);
    if (mine !== view) return;
    const key = `${c.status}:${c.history.length}`;
    if (key === lastKey) return;
    lastKey = key;
    const r = c.result;
    header.replaceChildren(el('h1', {}, `Calibration ${c.id}: ${c.name} `, statusBadge(c.status)),
      el('div', { class: 'summary' },
        el('span', { text: `${c.history.length} evaluations, best misfit ${fmt(c.best_misfit)}` }),
        r ? el('span', { class: 'muted', text: `${r.method.type} ${r.method.algorithm} · χ² ${fmt(r.chi2)} · dof ${r.dof} · stop: ${r.stop_reason}` }) : null,
        c.reason && c.status !== 'done' ? el('span', { class: 'muted', text: c.reason }) : null,
        c.campaign_id ? el('a', { href: `#/campaigns/${c.campaign_id}`, text: `runs (campaign ${c.campaign_id})` }) : null,
        FINISHED.has(c.status) ? null : el('button', { class: 'danger', text: 'Cancel', onclick: async (e) => {
          e.target.disabled = true;
          try { await postJSON(`api/calibrations/${c.id}/cancel`, {}); } catch (err) { showError(notesBox, err); }
          lastKey = '';
          await refresh();
        } })));
    paramsBox.replaceChildren(parameterTable(c));
    targetsBox.replaceChildren(targetTable(c));
    await plotInto(misfitBox, 'calib-misfit', P.misfitFigure(c.history), 'No evaluation yet.');
    await plotGrid(tracesBox, P.parameterTraceFigures(c.history, c.free, c.best, c.uncertainty), 'No evaluation yet.');
    await plotInto(residualBox, 'calib-residuals', P.residualFigure(r), 'Residuals come with the result, when the fit is done.');
    await plotInto(uncertaintyBox, 'calib-uncertainty', P.uncertaintyFigure(r, c.free), 'The uncertainty comes with the result, when the fit is done.');
    notesBox.replaceChildren(...(r && r.notes && r.notes.length ? [el('h2', { text: 'Notes' }), el('ul', { class: 'muted' }, r.notes.map((n) => el('li', { text: n })))] : []));
    if (mine === view) document.body.dataset.ready = `calibration:${id}:${c.status}:${c.history.length}`;
  }
  await refresh();
  every(1500, async () => {
    const status = header.querySelector('.status');
    if (status && FINISHED.has(status.textContent)) return;
    await refresh();
  });
}

// ---------------------------------------------------------------- shell

async function header() {
  try {
    const h = await getJSON('api/health');
    document.getElementById('health').textContent = `v${h.version} · ${h.workers} workers · ${h.active_campaign ? `running campaign ${h.active_campaign}` : 'idle'}${h.active_calibration ? ` · calibration ${h.active_calibration}` : ''}`;
    const box = document.getElementById('token-box');
    box.hidden = !h.auth_required;
    const input = document.getElementById('token');
    input.value = token.get();
    input.onchange = () => token.set(input.value);
  } catch (e) {
    document.getElementById('health').textContent = `API unreachable: ${e.message}`;
  }
}

async function route() {
  view += 1;
  while (timers.length) clearTimeout(timers.pop());
  delete document.body.dataset.ready;
  const hash = location.hash || '#/';
  let m;
  try {
    if (typeof Plotly === 'undefined') throw new Error('Plotly is missing: run scripts/setup.sh (it installs web_static/node_modules).');
    if ((m = hash.match(/^#\/campaigns\/(\d+)$/))) await campaignPage(Number(m[1]));
    else if ((m = hash.match(/^#\/calibrations\/(\d+)$/))) await calibrationPage(Number(m[1]));
    else if (hash === '#/calibrations') await calibrationsPage();
    else if ((m = hash.match(/^#\/runs\/([0-9a-f]{64})$/))) await runPage(m[1]);
    else await campaignsPage();
  } catch (e) {
    showError(app, e);
    document.body.dataset.ready = 'error';
  }
}

window.addEventListener('hashchange', route);
header();
setInterval(header, 5000);
route();
