// mtgp dashboard: helpers, the API client, the router. No framework, no external asset.
'use strict';

/** Milliseconds between refreshes of live data (model status, training progress, health). */
const POLL_MS = 1000;
/** Datasets change rarely: refresh them every this many polls. */
const DATASET_EVERY = 5;
const TOKEN_KEY = 'mtgp-token';

/** Builds an element: h('td', {class: 'num'}, 'text', child). Text is always set as text. */
function h(tag, attrs, ...children) {
  const el = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs || {})) {
    if (v === undefined || v === null || v === false) continue;
    if (k === 'dataset') Object.assign(el.dataset, v);
    else el.setAttribute(k, v === true ? '' : String(v));
  }
  for (const c of children.flat()) {
    if (c === undefined || c === null) continue;
    el.append(c instanceof Node ? c : document.createTextNode(String(c)));
  }
  return el;
}

/** The list inside a list response, whether the body is the array itself or wraps it. */
function listOf(body, key) {
  if (Array.isArray(body)) return body;
  if (body && Array.isArray(body[key])) return body[key];
  for (const k of ['items', 'data', 'results']) if (body && Array.isArray(body[k])) return body[k];
  return [];
}

/** First defined field among `names` of `obj`. */
function pick(obj, ...names) {
  if (!obj) return undefined;
  for (const n of names) if (obj[n] !== undefined && obj[n] !== null) return obj[n];
  return undefined;
}

function fmtNum(v) {
  if (typeof v !== 'number' || !isFinite(v)) return v === undefined || v === null ? '' : String(v);
  const a = Math.abs(v);
  if (a !== 0 && (a < 1e-3 || a >= 1e5)) return v.toExponential(3);
  return String(Number(v.toPrecision(5)));
}

function fmtValue(v) {
  if (Array.isArray(v)) return '[' + v.map(fmtValue).join(', ') + ']';
  if (v && typeof v === 'object') return JSON.stringify(v);
  return fmtNum(v);
}

/** "run 3 of 12 (screening) · iteration 42 · best −12.3" ("restart 3 of 10" without a phase),
 * from a model's `progress`: a fit screens every start, then polishes the best (docs/design.md §1.6). */
function formatProgress(p) {
  if (!p || typeof p !== 'object') return '';
  const parts = [];
  if (p.output) parts.push(String(p.output));
  const total = pick(p, 'outputs_total');
  // Several outputs train at once: say how many are done, not which one is "current".
  if (typeof total === 'number' && total > 1) parts.push(`${pick(p, 'outputs_done') || 0} of ${total} outputs done`);
  const restart = pick(p, 'restart', 'current_restart');
  const restarts = pick(p, 'restarts', 'total_restarts', 'of');
  const phase = typeof p.phase === 'string' && p.phase ? p.phase : null;
  const word = phase ? 'run' : 'restart';
  if (restart !== undefined) {
    const count = restarts !== undefined ? `${word} ${restart} of ${restarts}` : `${word} ${restart}`;
    parts.push(phase ? `${count} (${phase})` : count);
  }
  const it = pick(p, 'iteration', 'iterations');
  if (it !== undefined) parts.push(`iteration ${it}`);
  const best = pick(p, 'best_objective', 'best');
  if (best !== undefined) parts.push(`best ${fmtNum(best)}`);
  return parts.join(' · ');
}

/** Share of the work finished, 0..1, or null when unknown: finished outputs plus the finished
 * runs of each running one (`outputs`, as the server sends it), over all outputs; without
 * `outputs`, the top-level run counts for the first unfinished output. */
function progressFraction(p) {
  if (p && Array.isArray(p.outputs) && p.outputs.length > 0) {
    let sum = 0;
    for (const o of p.outputs) {
      if (o && o.state === 'succeeded') sum += 1;
      else if (o && o.state === 'running' && Number(o.restarts) > 0 && isFinite(Number(o.restart))) {
        sum += Math.min(1, Math.max(0, (Number(o.restart) - 1) / Number(o.restarts)));
      }
    }
    return Math.min(1, sum / p.outputs.length);
  }
  const restart = Number(pick(p, 'restart', 'current_restart'));
  const restarts = Number(pick(p, 'restarts', 'total_restarts', 'of'));
  if (!isFinite(restart) || !isFinite(restarts) || restarts <= 0) return null;
  const total = Number(pick(p, 'outputs_total'));
  const done = Number(pick(p, 'outputs_done') || 0);
  const outputs = isFinite(total) && total >= 1 ? total : 1;
  const within = Math.min(1, Math.max(0, (restart - 1) / restarts));
  return Math.min(1, (Math.min(done, outputs - 1) + within) / outputs);
}

/** The first eight characters of an id, enough to tell models apart in a table. */
function shortId(id) {
  const s = String(id);
  return s.length > 9 ? s.slice(0, 8) + '…' : s;
}

/** `p2:1.5,p3:1.5` from {p2: 1.5, p3: 1.5}; blank or non-numeric entries are left to the server default. */
function formatFixed(fixed) {
  return Object.entries(fixed || {})
    .filter(([, v]) => v !== '' && v !== null && v !== undefined && isFinite(Number(v)))
    .map(([k, v]) => `${k}:${Number(v)}`)
    .join(',');
}

/** The URL of a plot of model `id`: kind is band, features or similarity (docs/dashboard.md). */
function plotUrl(id, kind, params) {
  const q = new URLSearchParams();
  for (const [k, v] of Object.entries(params || {})) {
    if (v === undefined || v === null || v === '') continue;
    for (const one of Array.isArray(v) ? v : [v]) q.append(k, String(one));
  }
  const s = q.toString();
  return `/v1/models/${encodeURIComponent(id)}/plots/${kind}.svg` + (s ? '?' + s : '');
}

/** The band plot URL for one output, zero or more tasks (none: all), one input on the x axis. */
function bandUrl(id, { output, tasks, input, fixed, grid, suggest }) {
  return plotUrl(id, 'band', { output, task: tasks, input, fixed: formatFixed(fixed), grid, suggest });
}

/** Route of a location hash: {view: 'overview'} or {view: 'model', id}. */
function route(hash) {
  const m = /^#\/models\/([^/?#]+)/.exec(hash || '');
  if (m) return { view: 'model', id: decodeURIComponent(m[1]) };
  return { view: 'overview' };
}

function parentId(model) {
  const p = model && model.parent;
  if (!p) return null;
  return typeof p === 'object' ? (p.id || null) : String(p);
}

function childrenOf(models, id) {
  return models.filter((m) => parentId(m) === id);
}

// ---- talking to the service ----

function authHeaders() {
  const t = (typeof localStorage !== 'undefined' && localStorage.getItem(TOKEN_KEY)) || '';
  return t ? { Authorization: `Bearer ${t}` } : {};
}

class ApiError extends Error {
  constructor(status, detail) { super(detail); this.status = status; }
}

async function api(path, accept) {
  const res = await fetch(path, { headers: { Accept: accept || 'application/json', ...authHeaders() } });
  const text = await res.text();
  if (!res.ok) {
    let detail = text;
    try { const p = JSON.parse(text); detail = p.detail || p.title || text; } catch (_) { /* plain text */ }
    throw new ApiError(res.status, `${res.status}: ${detail}`);
  }
  if ((accept || '').includes('svg')) return text;
  return text ? JSON.parse(text) : null;
}

function showError(message) {
  const b = document.getElementById('error-banner');
  if (!message) { b.hidden = true; b.textContent = ''; return; }
  b.hidden = false;
  b.textContent = message;
}

/** Places an SVG document into `holder`, or the error when the server refused. */
async function embedSvg(holder, url) {
  holder.replaceChildren(h('p', { class: 'empty' }, 'drawing…'));
  try {
    const text = await api(url, 'image/svg+xml');
    const doc = new DOMParser().parseFromString(text, 'image/svg+xml');
    const svg = doc.documentElement;
    if (!svg || svg.nodeName.toLowerCase() !== 'svg') throw new Error('the answer was not an SVG');
    holder.replaceChildren(document.importNode(svg, true));
    holder.dataset.state = 'drawn';
  } catch (e) {
    holder.replaceChildren(h('p', { class: 'plot-error' }, String(e.message || e)));
    holder.dataset.state = 'error';
  }
}

// ---- the page loop ----

const state = { route: { view: 'overview' }, timer: null, tick: 0, models: [], events: null };

async function refresh() {
  state.tick += 1;
  try {
    if (state.route.view === 'model') await refreshModel(state.route.id, state.tick);
    else await refreshOverview(state.tick);
  } catch (e) {
    showError(String(e.message || e));
  }
}

function schedule() {
  clearTimeout(state.timer);
  state.timer = setTimeout(async () => { await refresh(); schedule(); }, POLL_MS);
}

function onRoute() {
  state.route = route(location.hash);
  state.tick = 0;
  if (state.events) { state.events.close(); state.events = null; }
  document.getElementById('overview-view').hidden = state.route.view !== 'overview';
  document.getElementById('model-view').hidden = state.route.view !== 'model';
  if (state.route.view === 'model') resetModelView(state.route.id);
  showError('');
  refresh().then(schedule);
}

function start() {
  const token = document.getElementById('token');
  token.value = localStorage.getItem(TOKEN_KEY) || '';
  token.addEventListener('change', () => { localStorage.setItem(TOKEN_KEY, token.value.trim()); onRoute(); });
  window.addEventListener('hashchange', onRoute);
  onRoute();
}

if (typeof document !== 'undefined' && typeof window !== 'undefined') {
  document.addEventListener('DOMContentLoaded', start);
}
