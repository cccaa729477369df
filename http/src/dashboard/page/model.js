// The model page: summary, lineage, band plots with their controls, task features and similarity,
// hyperparameters and each restart's final objective.
'use strict';

const FINAL = ['ready', 'failed', 'cancelled'];
const page = { id: null, model: null, tasks: null, drawn: false };
/** Inputs marked to measure next on an adapted model's new task (the band plot's `suggest`). */
const SUGGESTED_POINTS = 5;

function resetModelView(id) {
  Object.assign(page, { id, model: null, tasks: null, drawn: false });
  document.getElementById('model-title').textContent = `model ${id}`;
  for (const sel of ['model-summary', 'band-plots', 'task-plots', 'hyperparameters', 'restarts', 'fixed-inputs']) {
    document.getElementById(sel).replaceChildren();
  }
  document.getElementById('plots-note').textContent = 'plots appear when the model is ready';
  document.getElementById('model-view').dataset.modelId = id;
}

function renderSummary(m) {
  const cfg = m.config || {};
  const sim = cfg.task_similarity ? (cfg.task_similarity.type || JSON.stringify(cfg.task_similarity)) : '';
  const obj = cfg.objective ? (cfg.objective.type || JSON.stringify(cfg.objective)) : '';
  document.getElementById('model-title').textContent = `model ${modelName(m)}`;
  const rows = [
    ['id', h('span', { class: 'mono' }, m.id)],
    ['status', statusBadge(m.status)],
    ['progress', progressCell(m)],
    ['dataset', cfg.dataset || datasetName(pick(m, 'dataset') || '')],
    ['kind', cfg.kind || ''],
    ['inputs', (cfg.inputs || []).join(', ')],
    ['outputs', (cfg.outputs || []).join(', ')],
    ['task similarity', sim],
    ['objective', obj],
    ['created', pick(m, 'created_at') || ''],
  ];
  if (m.error) rows.push(['error', h('span', { class: 'model-error' }, errorText(m.error))]);
  const shown = rows.filter(([k, v]) => k === 'progress' ? !FINAL.includes(m.status) : v !== '');
  document.getElementById('model-summary').replaceChildren(
    ...shown.flatMap(([k, v]) => [h('dt', {}, k), h('dd', { 'data-field': k }, v)]));
}

function renderLineage(m, models) {
  const parent = parentId(m);
  document.getElementById('lineage-parent').replaceChildren(parent ? modelLink(parent, parentLabel(models, parent)) : 'none');
  const kids = childrenOf(models, m.id);
  document.getElementById('lineage-children').replaceChildren(...(kids.length
    ? kids.map((c) => h('li', { class: 'lineage-child', 'data-model-id': c.id },
      modelLink(c.id, modelName(c)), ' ', statusBadge(c.status)))
    : [h('li', { class: 'empty' }, 'none')]));
}

/** Task names of `output` from `GET /v1/models/{id}/tasks`, however the body nests them. */
function taskNames(body, output) {
  const names = (list) => (Array.isArray(list) ? list.map((t) => (typeof t === 'string' ? t : t && t.name)).filter(Boolean) : null);
  if (!body) return [];
  const perOutput = (body.outputs && body.outputs[output]) || body[output];
  return names(perOutput && perOutput.tasks) || names(body.tasks) || names(listOf(body, 'tasks')) || [];
}

function buildControls(m) {
  const cfg = m.config || {};
  const outputs = cfg.outputs || Object.keys((m.training && m.training.outputs) || {});
  const inputs = cfg.inputs || [];
  const option = (v) => h('option', { value: v }, v);
  document.getElementById('plot-output').replaceChildren(...outputs.map(option));
  const inputSel = document.getElementById('plot-input');
  inputSel.replaceChildren(...inputs.map(option));
  const fixedHolder = document.getElementById('fixed-inputs');
  const rebuildFixed = () => {
    fixedHolder.replaceChildren(...inputs.filter((c) => c !== inputSel.value).map((c) =>
      h('label', {}, `${c} =`, h('input', { type: 'number', step: 'any', class: 'fixed-input', 'data-column': c, placeholder: 'mean' }))));
  };
  inputSel.onchange = rebuildFixed;
  rebuildFixed();
  document.getElementById('plot-controls').onsubmit = (ev) => { ev.preventDefault(); drawPlots(); };
}

function controlValues() {
  const fixed = {};
  for (const el of document.querySelectorAll('#fixed-inputs .fixed-input')) fixed[el.dataset.column] = el.value;
  return {
    output: document.getElementById('plot-output').value,
    input: document.getElementById('plot-input').value,
    fixed,
    grid: document.getElementById('plot-grid').value,
  };
}

function figure(cls, data, caption, url) {
  const holder = h('div', { class: 'svg-holder' });
  const fig = h('figure', { class: cls, dataset: data }, holder, h('figcaption', {}, caption));
  embedSvg(holder, url);
  return fig;
}

async function drawPlots() {
  const { output, input, fixed, grid } = controlValues();
  if (!page.tasks) {
    try { page.tasks = await api(`/v1/models/${encodeURIComponent(page.id)}/tasks`); } catch (_) { page.tasks = {}; }
  }
  const names = taskNames(page.tasks, output);
  const fixedText = formatFixed(fixed);
  document.getElementById('plots-note').textContent =
    `${output} over ${input}` + (fixedText ? `, with ${fixedText.replaceAll(':', ' = ').replaceAll(',', ', ')}` : ', other inputs at their training mean') + '; band = mean ± 2σ';
  // An adapted model marks on its new task's curve the inputs to measure next.
  const suggest = parentId(page.model) ? SUGGESTED_POINTS : undefined;
  const band = (tasks, caption, key) => figure('band-plot', { output, task: key, input },
    caption, bandUrl(page.id, { output, tasks, input, fixed, grid, suggest }));
  document.getElementById('band-plots').replaceChildren(
    band([], `${output}: all tasks`, '*'),
    ...names.map((t) => band([t], `${output}: task ${t}`, t)));
  document.getElementById('task-plots').replaceChildren(
    figure('features-plot', { output }, `${output}: learned task features`, plotUrl(page.id, 'features', { output })),
    figure('similarity-plot', { output }, `${output}: task similarity`, plotUrl(page.id, 'similarity', { output })));
}

function flatten(prefix, value, out) {
  if (value && typeof value === 'object' && !Array.isArray(value)) {
    for (const [k, v] of Object.entries(value)) flatten(prefix ? `${prefix}.${k}` : k, v, out);
  } else out.push([prefix, value]);
  return out;
}

/** One restart as flat columns: its final objective first, then the other scalar fields (the
 * start's hyperparameters are an object and are left out). */
function restartRow(r) {
  if (typeof r === 'number') return { objective: r };
  const row = { objective: pick(r, 'objective', 'final_objective') };
  for (const [k, v] of Object.entries(r || {})) {
    if (k === 'objective' || k === 'final_objective' || (v && typeof v === 'object')) continue;
    row[k] = v;
  }
  return row;
}

function renderTraining(m) {
  const outs = (m.training && m.training.outputs) || {};
  const hyper = [];
  const restarts = [];
  for (const [output, t] of Object.entries(outs)) {
    const facts = [['objective', t.objective], ['log marginal likelihood', t.log_marginal_likelihood], ['n', t.n], ['seconds', t.seconds]]
      .filter(([, v]) => v !== undefined);
    const rows = [...facts, ...flatten('', t.hyperparameters || {}, [])];
    hyper.push(h('table', { class: 'hyperparameters', 'data-output': output },
      h('caption', {}, output),
      h('tbody', {}, rows.map(([k, v]) => h('tr', {}, h('th', {}, k), h('td', { class: 'num' }, fmtValue(v)))))));
    const starts = (t.restarts || []).map(restartRow);
    const cols = [...new Set(['objective', ...starts.flatMap((r) => Object.keys(r))])];
    const best = starts.reduce((b, r, i) => (typeof r.objective === 'number' && (b < 0 || r.objective > starts[b].objective) ? i : b), -1);
    restarts.push(h('table', { class: 'restarts', 'data-output': output },
      h('caption', {}, output),
      h('thead', {}, h('tr', {}, h('th', {}, '#'), cols.map((c) => h('th', {}, c)))),
      h('tbody', {}, starts.map((r, i) => h('tr', { class: i === best ? 'restart best' : 'restart' },
        h('td', { class: 'num' }, i + 1), cols.map((c) => h('td', { class: 'num' }, fmtValue(r[c]))))))));
  }
  document.getElementById('hyperparameters').replaceChildren(...(hyper.length ? hyper : [h('p', { class: 'empty' }, 'not trained yet')]));
  document.getElementById('restarts').replaceChildren(...(restarts.length ? restarts : [h('p', { class: 'empty' }, 'not trained yet')]));
}

/**
 * Live progress from `GET /v1/models/{id}/events` when the server offers it; polling goes on
 * regardless. The server answers one change per response and asks for an immediate reconnect
 * (`retry`), which `EventSource` does itself; a `204` (final state reached) or a `404` (no stream)
 * closes it for good.
 */
function followEvents(id) {
  if (state.events || typeof EventSource === 'undefined') return;
  const es = new EventSource(`/v1/models/${encodeURIComponent(id)}/events`);
  state.events = es;
  const merge = (ev) => {
    let data;
    try { data = JSON.parse(ev.data); } catch (_) { return; }
    if (!page.model || page.id !== id) return;
    if (data && data.progress === undefined && data.status === undefined) data = { progress: data };
    if (data && data.id !== undefined && data.id !== id) return;
    delete data.id;
    Object.assign(page.model, data);
    renderSummary(page.model);
  };
  es.onmessage = merge;
  es.addEventListener('progress', merge);
  es.addEventListener('status', (ev) => { merge(ev); es.close(); });
  // A reconnecting stream is in state CONNECTING; only a refused one is CLOSED.
  es.onerror = () => { if (es.readyState === EventSource.CLOSED) es.close(); };
}

async function refreshModel(id, tick) {
  refreshHealth();
  const m = await api(`/v1/models/${encodeURIComponent(id)}`);
  page.model = m;
  renderSummary(m);
  if (tick === 1 || tick % DATASET_EVERY === 0) {
    try { state.models = listOf(await api('/v1/models'), 'models'); } catch (_) { /* lineage stays as it was */ }
  }
  renderLineage(m, state.models);
  if (!FINAL.includes(m.status)) followEvents(id);
  if (m.status === 'ready' && !page.drawn) {
    page.drawn = true;
    buildControls(m);
    renderTraining(m);
    await drawPlots();
  } else if (m.status !== 'ready' && tick === 1) {
    renderTraining(m);
  }
  showError('');
}
