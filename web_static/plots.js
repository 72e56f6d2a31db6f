// Figures of the dashboard as plain data: each builder returns {data, layout} for Plotly, or
// null when the campaign or run has nothing to draw (the page then says so).

export const CONTACT_COLOURS = { 'po/po': '#1f77b4', 'po/pl': '#ff7f0e', 'po/bl': '#2ca02c', all: '#9467bd', '': '#3d4a5c' };
const PALETTE = ['#1f77b4', '#ff7f0e', '#2ca02c', '#d62728', '#9467bd', '#8c564b', '#e377c2', '#7f7f7f', '#bcbd22', '#17becf'];
export const KEY_METRICS = ['H_mean_um', 'phi_mean', 'RA_attack_deg', 'RA_HL_deg', 'y'];

export function splitFactor(name) {
  const at = name.indexOf('@');
  return at < 0 ? { param: name, contact: '' } : { param: name.slice(0, at), contact: name.slice(at + 1) };
}

export function colourAt(i) {
  return PALETTE[i % PALETTE.length];
}

function rgba(hex, alpha) {
  const n = parseInt(hex.slice(1), 16);
  return `rgba(${(n >> 16) & 255}, ${(n >> 8) & 255}, ${n & 255}, ${alpha})`;
}

function baseLayout(title, xTitle, yTitle) {
  return {
    title: { text: title, font: { size: 13 } },
    margin: { l: 60, r: 15, t: 40, b: 45 },
    xaxis: { title: { text: xTitle }, zeroline: false },
    yaxis: { title: { text: yTitle }, zeroline: false },
    legend: { orientation: 'h', y: -0.22 },
    paper_bgcolor: '#fff',
    plot_bgcolor: '#fff',
  };
}

// Metrics to draw: the key ones present, else the campaign's own list, else the first few.
export function metricsToShow(available, specMetrics) {
  const key = KEY_METRICS.filter((m) => available.includes(m));
  if (key.length) return key;
  const asked = (specMetrics || []).filter((m) => available.includes(m));
  return asked.length ? asked : available.slice(0, 4);
}

// OAT: one figure per (metric, parameter), one series per contact type, replicate std as bars.
export function oatEffectFigures(oat, metrics) {
  const out = [];
  for (const metric of metrics) {
    const byFactor = oat[metric];
    if (!byFactor) continue;
    const groups = new Map();
    for (const name of Object.keys(byFactor)) {
      const { param, contact } = splitFactor(name);
      if (!groups.has(param)) groups.set(param, []);
      groups.get(param).push({ name, contact, e: byFactor[name] });
    }
    for (const [param, factors] of groups) {
      const data = factors.map((f) => ({
        type: 'scatter',
        mode: 'lines+markers',
        name: f.contact || param,
        x: f.e.levels,
        y: f.e.mean,
        error_y: { type: 'data', array: f.e.std.map((s) => (s == null ? 0 : s)), visible: true, thickness: 1.2 },
        line: { color: CONTACT_COLOURS[f.contact] ?? CONTACT_COLOURS[''] },
        marker: { size: 7 },
      }));
      out.push({ id: `effect:${metric}:${param}`, fig: { data, layout: baseLayout(`${metric} against ${param}`, param, metric) } });
    }
  }
  return out;
}

// Sampling designs: the metric against each factor's value, one point per run.
export function scatterFigures(runs, factors, metrics) {
  const done = runs.filter((r) => r.status === 'done');
  const out = [];
  for (const metric of metrics) {
    for (const f of factors) {
      const pts = done.filter((r) => r.metrics[metric] != null && r.factors && r.factors[f] != null);
      if (!pts.length) continue;
      const { contact } = splitFactor(f);
      out.push({
        id: `scatter:${metric}:${f}`,
        fig: {
          data: [{ type: 'scatter', mode: 'markers', name: f, x: pts.map((r) => r.factors[f]), y: pts.map((r) => r.metrics[metric]),
                   marker: { size: 5, opacity: 0.7, color: CONTACT_COLOURS[contact] ?? CONTACT_COLOURS[''] } }],
          layout: baseLayout(`${metric} against ${f}`, f, metric),
        },
      });
    }
  }
  return out;
}

// Label of a design point: what differs from the reference point (OAT's point 0).
export function pointLabels(runs) {
  const byPoint = new Map();
  for (const r of runs) if (!byPoint.has(r.point_index)) byPoint.set(r.point_index, r.factors || {});
  const ref = byPoint.get(0) || {};
  const labels = new Map();
  for (const [p, f] of byPoint) {
    const diff = Object.keys(f).filter((k) => f[k] !== ref[k]).map((k) => `${k}=${f[k]}`);
    labels.set(p, p === 0 ? 'reference' : diff.length ? diff.join(', ') : `point ${p}`);
  }
  return labels;
}

function byPointWith(runs, key) {
  const groups = new Map();
  for (const r of runs) {
    const s = r.series && r.series[key];
    if (!Array.isArray(s) || !s.length) continue;
    if (!groups.has(r.point_index)) groups.set(r.point_index, []);
    groups.get(r.point_index).push({ run: r, series: s });
  }
  return groups;
}

// D43 along the bed: per point the replicates' mean, and their min-max band where there are
// several.
export function d43Figure(runs) {
  const groups = byPointWith(runs, 'D43_profile');
  if (!groups.size) return null;
  const labels = pointLabels(runs);
  const data = [];
  let i = 0;
  for (const [p, members] of [...groups].sort((a, b) => a[0] - b[0])) {
    const colour = colourAt(i++);
    const at = new Map();
    for (const { series } of members) {
      for (const b of series) {
        if (b.x_mm == null || b.d43_um == null) continue;
        const k = Number(b.x_mm).toFixed(6);
        if (!at.has(k)) at.set(k, { x: Number(b.x_mm), v: [] });
        at.get(k).v.push(b.d43_um);
      }
    }
    const bins = [...at.values()].sort((a, b) => a.x - b.x);
    if (!bins.length) continue;
    const xs = bins.map((b) => b.x);
    const mean = bins.map((b) => b.v.reduce((s, v) => s + v, 0) / b.v.length);
    if (members.length > 1) {
      const lo = bins.map((b) => Math.min(...b.v));
      const hi = bins.map((b) => Math.max(...b.v));
      data.push({ type: 'scatter', mode: 'lines', name: `${labels.get(p)} min–max (${members.length} runs)`,
                  x: xs.concat([...xs].reverse()), y: hi.concat([...lo].reverse()), fill: 'toself',
                  fillcolor: rgba(colour, 0.18), line: { width: 0, color: colour }, hoverinfo: 'skip', legendgroup: `p${p}` });
    }
    data.push({ type: 'scatter', mode: 'lines+markers', name: `${labels.get(p)}${members.length > 1 ? ' (mean)' : ''}`,
                x: xs, y: mean, line: { color: colour }, legendgroup: `p${p}` });
  }
  if (!data.length) return null;
  return { data, layout: baseLayout('D43 along the bed', 'x (mm)', 'D43 (µm)') };
}

// Recoating angles over the blade's travel: attack (solid) and H/L (dashed), per run.
export function raFigure(runs) {
  const groups = byPointWith(runs, 'RA_series');
  if (!groups.size) return null;
  const labels = pointLabels(runs);
  const data = [];
  let i = 0;
  for (const [p, members] of [...groups].sort((a, b) => a[0] - b[0])) {
    const colour = colourAt(i++);
    for (const { run, series } of members) {
      const rep = run.replicate_kind === 'none' ? '' : ` ${run.replicate_kind} ${run.replicate_index}`;
      const x = series.map((s) => (s.blade_fraction != null ? s.blade_fraction * 100 : null));
      data.push({ type: 'scatter', mode: 'lines+markers', name: `RA_attack ${labels.get(p)}${rep}`, x,
                  y: series.map((s) => s.RA_attack_deg ?? null), line: { color: colour }, legendgroup: `p${p}` });
      data.push({ type: 'scatter', mode: 'lines+markers', name: `RA_HL ${labels.get(p)}${rep}`, x,
                  y: series.map((s) => s.RA_HL_deg ?? null), line: { color: colour, dash: 'dash' },
                  marker: { symbol: 'square' }, legendgroup: `p${p}` });
    }
  }
  return { data, layout: baseLayout('Recoating angles over blade travel', 'blade travel over the plate (%)', 'angle (°)') };
}

// OAT ranking: effect (max - min of the level means) by factor, against twice the noise.
export function oatRankFigure(metric, byFactor, label = 'OAT') {
  const rows = Object.entries(byFactor).filter(([, e]) => e.effect != null).sort((a, b) => a[1].effect - b[1].effect);
  if (!rows.length) return null;
  const data = [{ type: 'bar', orientation: 'h', name: 'effect', y: rows.map(([n]) => n), x: rows.map(([, e]) => e.effect),
                  marker: { color: rows.map(([, e]) => (e.within_noise ? '#b8c0cc' : '#24476b')) } }];
  const noisy = rows.filter(([, e]) => e.noise_std != null);
  if (noisy.length) {
    data.push({ type: 'scatter', mode: 'markers', name: '2 × noise std', y: noisy.map(([n]) => n),
                x: noisy.map(([, e]) => 2 * e.noise_std), marker: { symbol: 'line-ns-open', size: 18, color: '#c0392b', line: { width: 3 } } });
  }
  const layout = baseLayout(`${label} effect on ${metric} (grey: within noise)`, `effect on ${metric}`, '');
  layout.margin.l = 150;
  layout.margin.b = 75;
  layout.legend.y = -0.35;
  return { data, layout };
}

export function morrisFigure(metric, byFactor) {
  const rows = Object.entries(byFactor).filter(([, e]) => e.mu_star != null);
  if (!rows.length) return null;
  const data = [{ type: 'scatter', mode: 'markers+text', name: 'factors', text: rows.map(([n]) => n), textposition: 'top center',
                  x: rows.map(([, e]) => e.mu_star), y: rows.map(([, e]) => e.sigma ?? 0),
                  error_x: { type: 'data', array: rows.map(([, e]) => e.mu_star_conf ?? 0), visible: true },
                  marker: { size: 10, color: '#24476b' } }];
  return { data, layout: baseLayout(`Morris on ${metric}`, 'μ* (mean |elementary effect|)', 'σ') };
}

export function sobolFigure(metric, byFactor) {
  const rows = Object.entries(byFactor).filter(([, e]) => e.ST != null || e.S1 != null).sort((a, b) => (b[1].ST ?? 0) - (a[1].ST ?? 0));
  if (!rows.length) return null;
  const names = rows.map(([n]) => n);
  const data = [
    { type: 'bar', name: 'S1', x: names, y: rows.map(([, e]) => e.S1), error_y: { type: 'data', array: rows.map(([, e]) => e.S1_conf ?? 0), visible: true }, marker: { color: '#5b8fc7' } },
    { type: 'bar', name: 'ST', x: names, y: rows.map(([, e]) => e.ST), error_y: { type: 'data', array: rows.map(([, e]) => e.ST_conf ?? 0), visible: true }, marker: { color: '#24476b' } },
  ];
  const layout = baseLayout(`Sobol indices of ${metric}`, '', 'index');
  layout.barmode = 'group';
  return { data, layout };
}

// A row-major grid {nx, ny, values, box_um, x0_um, y0_um} as a heatmap.
export function gridFigure(grid, title, unit) {
  if (!grid || !Array.isArray(grid.values) || !grid.nx || !grid.ny || grid.values.length < grid.nx * grid.ny) return null;
  const box = (grid.box_um ?? 1) / 1000;
  const z = [];
  for (let iy = 0; iy < grid.ny; ++iy) z.push(grid.values.slice(iy * grid.nx, (iy + 1) * grid.nx));
  // Cell centres by origin and step: a single row or column still gets its true size.
  const x0 = (grid.x0_um ?? 0) / 1000 + box / 2;
  const y0 = (grid.y0_um ?? 0) / 1000 + box / 2;
  const layout = baseLayout(title, 'x (mm)', 'y (mm)');
  // True aspect (square boxes); the plot area shrinks to fit rather than stretching the bed.
  Object.assign(layout.xaxis, { constrain: 'domain' });
  Object.assign(layout.yaxis, { scaleanchor: 'x', constrain: 'domain' });
  return { data: [{ type: 'heatmap', x0, dx: box, y0, dy: box, z, colorscale: 'Viridis', colorbar: { title: { text: unit } } }], layout };
}

// Standardised regression coefficients (signed) and Spearman's rho per factor, from an lhs
// campaign's `regression` section; R^2 in the title says how far the linear picture holds.
export function regressionFigure(metric, byFactor) {
  const rows = Object.entries(byFactor).filter(([, e]) => e.SRC != null).sort((a, b) => Math.abs(b[1].SRC) - Math.abs(a[1].SRC));
  if (!rows.length) return null;
  const names = rows.map(([n]) => n);
  const data = [
    { type: 'bar', name: 'SRC', x: names, y: rows.map(([, e]) => e.SRC), marker: { color: '#24476b' } },
    { type: 'bar', name: 'Spearman ρ', x: names, y: rows.map(([, e]) => e.spearman), marker: { color: '#5b8fc7' } },
  ];
  const r2 = rows[0][1].R2;
  const layout = baseLayout(`Regression on ${metric} (R² = ${r2 == null ? '–' : r2.toFixed(2)})`, '', 'coefficient');
  layout.barmode = 'group';
  return { data, layout };
}

// Fidelity knobs and which way is finer (towards the reference scene); the same table as
// experiments/accuracy/analyze.py.
export const FIDELITY_FINER = {
  dt_fraction: 'lower', 'material.E_Pa': 'higher', width_um: 'higher', supply_length_mm: 'higher',
  spreading_length_mm: 'higher', 'powder.d_min_um': 'lower', 'powder.d_max_um': 'higher',
  rest_time_ms: 'higher', settle_time_ms: 'higher', rest_ke_threshold_J: 'lower',
};

export function isFidelityCampaign(factors) {
  return factors.length > 0 && factors.every((f) => f in FIDELITY_FINER);
}

// Accuracy against cost (a Pareto view), one figure per metric: for every setting of every knob
// of an OAT fidelity campaign with replicates at each point, x = mean CPU time of its runs,
// y = |mean - mean at the knob's finest setting| / sd, sd the single-run spread pooled over the
// replicated points (the report's noise.METRIC.all.std), i.e. the deviation in replicate spreads
// (2: the line a preset must stay under). experiments/accuracy/analyze.py computes the same.
// `oat` is the report's OAT section, `noise` its noise section.
export function fidelityFigures(oat, noise, runs, metrics) {
  const ref = runs.find((r) => r.point_index === 0);
  if (!ref || !ref.factors) return [];
  const cost = new Map();  // "knob=value" -> [cpu seconds]
  for (const r of runs) {
    const t = r.series && r.series.timings;
    if (!r.factors || !t || t.cpu_time_s == null) continue;
    const moved = Object.keys(r.factors).filter((f) => r.factors[f] !== ref.factors[f]);
    const keys = moved.length ? moved.map((f) => `${f}=${r.factors[f]}`) : Object.keys(r.factors).map((f) => `${f}=${ref.factors[f]}`);
    for (const k of keys) { if (!cost.has(k)) cost.set(k, []); cost.get(k).push(t.cpu_time_s); }
  }
  const mean = (v) => (v && v.length ? v.reduce((a, b) => a + b, 0) / v.length : null);
  const figures = [];
  for (const metric of metrics) {
    const byFactor = oat && oat[metric];
    const sd = noise && noise[metric] && noise[metric].all.std;
    if (!byFactor || !(sd > 0)) continue;
    const data = [];
    Object.entries(byFactor).forEach(([knob, e], i) => {
      const lower = FIDELITY_FINER[knob] === 'lower';
      let f = 0;
      e.levels.forEach((l, k) => { if (lower ? l < e.levels[f] : l > e.levels[f]) f = k; });
      const xs = [], ys = [], text = [];
      e.levels.forEach((l, k) => {
        const c = mean(cost.get(`${knob}=${l}`));
        if (c == null || e.mean[k] == null || e.mean[f] == null) return;
        const d = k === f ? 0 : Math.abs(e.mean[k] - e.mean[f]) / sd;
        if (!Number.isFinite(d)) return;
        xs.push(c); ys.push(d); text.push(`${knob} = ${l}${k === f ? ' (finest)' : ''}`);
      });
      if (xs.length) data.push({ type: 'scatter', mode: 'lines+markers', name: knob, x: xs, y: ys, text, hovertemplate: '%{text}<br>%{x:.3g} s, %{y:.2f} spreads<extra></extra>', marker: { size: 9, color: colourAt(i) } });
    });
    if (!data.length) continue;
    const all = data.flatMap((t) => t.x);
    data.push({ type: 'scatter', mode: 'lines', name: '2 spreads', x: [Math.min(...all), Math.max(...all)], y: [2, 2], line: { dash: 'dash', color: '#c0392b' } });
    const layout = baseLayout(`${metric}: deviation from the finest setting against cost`, 'CPU time per run (s)', 'deviation (replicate spreads)');
    layout.xaxis.type = 'log';
    figures.push({ id: `fidelity:${metric}`, fig: { data, layout } });
  }
  return figures;
}

// ---------------------------------------------------------------- figures by plot kind

// One figure per metric of a report section, with the id PREFIX:METRIC.
function perMetric(section, prefix, figure) {
  return Object.entries(section || {}).map(([metric, byFactor]) => ({ id: `${prefix}:${metric}`, fig: figure(metric, byFactor) }));
}

// The kinds of figure a design's `plots` name (GET /api/designs, from the design registry), each
// drawn from the campaign's runs and its design's report section ({campaign, runs, report,
// section, metrics}). `box`: where the campaign page puts them (effects, fidelity, sensitivity);
// `applies`: whether the campaign gets them (default: always); `series`: the run series they
// need besides D43_profile and RA_series. A new kind of figure is a function above and a row here.
export const PLOT_KINDS = {
  oat_effects: { box: 'effects', figures: ({ section, metrics }) => oatEffectFigures(section || {}, metrics) },
  scatter: { box: 'effects', figures: ({ runs, metrics }) => scatterFigures(runs.runs, runs.factors, metrics) },
  fidelity: {
    box: 'fidelity',
    series: ['timings'],
    applies: (campaign) => isFidelityCampaign(campaign.factors),
    figures: ({ section, report, runs, metrics }) => fidelityFigures(section, report.noise, runs.runs, metrics),
  },
  oat_rank: { box: 'sensitivity', figures: ({ section }) => perMetric(section, 'oat-rank', (m, by) => oatRankFigure(m, by)) },
  main_effect_rank: { box: 'sensitivity', figures: ({ section }) => perMetric(section, 'factorial', (m, by) => oatRankFigure(m, by, 'Main')) },
  regression: { box: 'sensitivity', figures: ({ section }) => perMetric(section, 'regression', regressionFigure) },
  morris: { box: 'sensitivity', figures: ({ section }) => perMetric(section, 'morris', morrisFigure) },
  sobol: { box: 'sensitivity', figures: ({ section }) => perMetric(section, 'sobol', sobolFigure) },
};

// ---------------------------------------------------------------- calibrations

const PHASE_COLOURS = { fit: '#24476b', design: '#7f7f7f', confirm: '#2ca02c', explore: '#ff7f0e', sensitivity: '#9467bd', replicate: '#8c564b' };

function hline(y, colour, dash = 'dash') {
  return { type: 'line', xref: 'paper', x0: 0, x1: 1, y0: y, y1: y, line: { color: colour, width: 1.2, dash } };
}

// Misfit of every evaluation (coloured by phase) and the best so far; log scale when positive.
export function misfitFigure(history) {
  if (!history || !history.length) return null;
  const x = history.map((e) => e.seq);
  const y = history.map((e) => (e.misfit == null ? null : e.misfit));
  let best = null;
  const running = y.map((v) => { if (v != null && (best == null || v < best)) best = v; return best; });
  const finite = y.filter((v) => v != null);
  const layout = baseLayout('Misfit against evaluation', 'evaluation', 'misfit Σ((y − target)/σ)²');
  if (finite.length && finite.every((v) => v > 0)) layout.yaxis.type = 'log';
  return {
    data: [
      { type: 'scatter', mode: 'markers', name: 'evaluation', x, y, text: history.map((e) => e.phase),
        hovertemplate: '%{text} %{x}: %{y}<extra></extra>', marker: { size: 7, color: history.map((e) => PHASE_COLOURS[e.phase] ?? '#3d4a5c') } },
      { type: 'scatter', mode: 'lines', name: 'best so far', x, y: running, line: { color: '#c0392b', shape: 'hv' } },
    ],
    layout,
  };
}

// One figure per free parameter: its value at each evaluation, the bounds (dashed), and once
// the fit is done the best value with its ± std band.
export function parameterTraceFigures(history, free, best, uncertainty) {
  if (!history || !history.length) return [];
  return free.map((f, i) => {
    const colour = colourAt(i);
    const shapes = [hline(f.bounds[0], '#667085'), hline(f.bounds[1], '#667085')];
    const b = best ? best[f.name] : null;
    const s = uncertainty ? uncertainty[f.name] : null;
    if (b != null && s != null) shapes.push({ type: 'rect', xref: 'paper', x0: 0, x1: 1, y0: b - s, y1: b + s, line: { width: 0 }, fillcolor: rgba(colour, 0.15) });
    if (b != null) shapes.push(hline(b, colour, 'dot'));
    const layout = baseLayout(`${f.name} against evaluation (dashed: bounds${b != null ? ', band: best ± std' : ''})`, 'evaluation', f.name);
    layout.shapes = shapes;
    const span = f.bounds[1] - f.bounds[0];
    layout.yaxis.range = [f.bounds[0] - 0.05 * span, f.bounds[1] + 0.05 * span];
    return {
      id: `calib-param:${f.name}`,
      fig: { data: [{ type: 'scatter', mode: 'lines+markers', name: f.name, x: history.map((e) => e.seq),
                      y: history.map((e) => (e.params ? e.params[f.name] ?? null : null)), line: { color: colour, width: 1 }, marker: { size: 5 } }], layout },
    };
  });
}

// Residual per target in units of its effective sigma (sigma with the replicates' noise).
export function residualFigure(result) {
  if (!result || !result.targets) return null;
  const names = Object.keys(result.targets);
  if (!names.length) return null;
  const r = names.map((n) => result.targets[n].normalised_residual);
  const data = [{ type: 'bar', name: 'residual / σ_eff', x: names, y: r,
                  marker: { color: r.map((v) => (v == null ? '#b8c0cc' : Math.abs(v) > 2 ? '#c0392b' : '#24476b')) },
                  text: names.map((n) => `fitted ${result.outputs[n]} vs ${result.targets[n].value}`), textposition: 'none', hovertemplate: '%{x}: %{y:.3g} σ<br>%{text}<extra></extra>' }];
  const layout = baseLayout('Residual per target, in σ_eff (dashed: ±1)', '', '(fitted − target) / σ_eff');
  layout.shapes = [hline(1, '#667085'), hline(-1, '#667085'), hline(0, '#1d2430', 'solid')];
  return { data, layout };
}

// Best ± std of each parameter, scaled to its bounds (0 = lower, 1 = upper); a parameter the
// targets do not determine is drawn as a red cross without a bar.
export function uncertaintyFigure(result, free) {
  if (!result || !result.best || !free.length) return null;
  const rows = free.filter((f) => result.best[f.name] != null);
  if (!rows.length) return null;
  const span = (f) => f.bounds[1] - f.bounds[0];
  const ok = rows.map((f) => result.identifiable[f.name] === true);
  const data = [{ type: 'scatter', mode: 'markers', name: 'best ± std', y: rows.map((f) => f.name),
                  x: rows.map((f) => (result.best[f.name] - f.bounds[0]) / span(f)),
                  error_x: { type: 'data', array: rows.map((f) => (result.uncertainty[f.name] == null ? 0 : result.uncertainty[f.name] / span(f))), visible: true, thickness: 2 },
                  text: rows.map((f, i) => `${result.best[f.name]} ± ${result.uncertainty[f.name] ?? '?'}${ok[i] ? '' : ' (not identifiable)'}`),
                  hovertemplate: '%{y}: %{text}<extra></extra>',
                  marker: { size: 11, symbol: ok.map((v) => (v ? 'circle' : 'x')), color: ok.map((v) => (v ? '#2f8f4e' : '#c0392b')) } }];
  const layout = baseLayout('Best ± std within the bounds (red cross: not identifiable)', 'within bounds (0: lower, 1: upper)', '');
  layout.xaxis.range = [-0.05, 1.05];
  layout.margin.l = 170;
  return { data, layout };
}
