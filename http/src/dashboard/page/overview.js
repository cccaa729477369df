// The overview: service health, datasets with their tasks, models with live status and progress,
// failed models with their error.
'use strict';

async function refreshHealth() {
  const el = document.getElementById('health');
  let stateName = 'unreachable';
  try {
    const res = await fetch('/readyz', { headers: authHeaders() });
    stateName = res.ok ? 'ready' : 'not-ready';
  } catch (_) { /* stays unreachable */ }
  el.dataset.state = stateName;
  el.textContent = `health: ${stateName.replace('-', ' ')}`;
}

function modelName(m) {
  return pick(m, 'name') || pick(m.config, 'name') || m.id;
}

function modelLink(id, text) {
  return h('a', { href: `#/models/${encodeURIComponent(id)}`, class: 'model-link', 'data-model-id': id }, text || id);
}

function statusBadge(status) {
  return h('span', { class: 'model-status', 'data-status': status || 'unknown' }, status || 'unknown');
}

function progressCell(m) {
  const live = m.status === 'training' || m.status === 'queued';
  const text = live ? formatProgress(m.progress) : '';
  const frac = live ? progressFraction(m.progress) : null;
  const bar = frac === null ? null
    : h('span', { class: 'progress-bar' }, h('span', { style: `width:${Math.round(frac * 100)}%` }));
  return h('span', { class: 'model-progress', 'data-model-id': m.id }, bar, text);
}

function errorText(err) {
  if (!err) return '';
  if (typeof err === 'string') return err;
  return pick(err, 'message', 'detail', 'title') || JSON.stringify(err);
}

/** A dataset's name for its id, once the dataset list has been read. */
function datasetName(key) {
  return (state.datasetNames && state.datasetNames[key]) || key;
}

function parentLabel(models, id) {
  const p = models.find((m) => m.id === id);
  return p ? `${modelName(p)} (${shortId(id)})` : shortId(id);
}

function renderModels(models) {
  const body = document.querySelector('#models tbody');
  if (models.length === 0) {
    body.replaceChildren(h('tr', {}, h('td', { colspan: 7, class: 'empty' }, 'no models yet')));
  } else {
    body.replaceChildren(...models.map((m) => {
      const cfg = m.config || {};
      const parent = parentId(m);
      return h('tr', { class: 'model-row', 'data-model-id': m.id, 'data-status': m.status },
        h('td', {}, modelLink(m.id, modelName(m))),
        h('td', { class: 'mono model-id', title: m.id }, shortId(m.id)),
        h('td', {}, datasetName(pick(m, 'dataset') || pick(cfg, 'dataset') || '')),
        h('td', {}, (pick(m, 'outputs') || cfg.outputs || []).join(', ')),
        h('td', {}, statusBadge(m.status)),
        h('td', { class: 'progress-cell' }, progressCell(m)),
        h('td', {}, parent ? modelLink(parent, parentLabel(models, parent)) : ''));
    }));
  }
  const failed = models.filter((m) => m.status === 'failed');
  const list = document.getElementById('failed-models');
  if (failed.length === 0) list.replaceChildren(h('li', { class: 'empty' }, 'none'));
  else {
    list.replaceChildren(...failed.map((m) => h('li', { class: 'failed-model', 'data-model-id': m.id },
      modelLink(m.id, modelName(m)), ': ', h('span', { class: 'model-error' }, errorText(m.error)))));
  }
}

function taskRows(t) {
  return pick(t, 'rows', 'row_count', 'observation_count', 'observations', 'n');
}

async function renderDatasets() {
  const datasets = listOf(await api('/v1/datasets'), 'datasets');
  state.datasetNames = Object.fromEntries(datasets.map((d) => [d.id, d.name]));
  const holder = document.getElementById('datasets');
  if (datasets.length === 0) { holder.replaceChildren(h('p', { class: 'empty' }, 'no datasets yet')); return; }
  const cards = await Promise.all(datasets.map(async (d) => {
    let tasks = [];
    try { tasks = listOf(await api(`/v1/datasets/${encodeURIComponent(d.id)}/tasks`), 'tasks'); } catch (_) { /* shown as none */ }
    const rows = tasks.map((t) => h('tr', { class: 'task-row', 'data-task': t.name },
      h('td', {}, t.name),
      h('td', { class: 'num task-rows' }, fmtNum(taskRows(t))),
      h('td', { class: 'mono' }, t.attributes && Object.keys(t.attributes).length ? JSON.stringify(t.attributes) : '')));
    return h('div', { class: 'dataset', 'data-dataset-id': d.id },
      h('h4', {}, d.name),
      h('p', { class: 'note' },
        `${fmtNum(pick(d, 'task_count') ?? tasks.length)} tasks · ${fmtNum(pick(d, 'observation_count') ?? '?')} rows · columns ${(d.columns || []).join(', ')}`),
      tasks.length ? h('table', { class: 'tasks' },
        h('thead', {}, h('tr', {}, h('th', {}, 'task'), h('th', {}, 'rows'), h('th', {}, 'attributes'))),
        h('tbody', {}, rows)) : h('p', { class: 'empty' }, 'no tasks'));
  }));
  holder.replaceChildren(...cards);
}

/** Live models whose list entry carries no progress get it from `GET /v1/models/{id}`. */
async function withProgress(models) {
  const live = models.filter((m) => (m.status === 'training' || m.status === 'queued') && !m.progress);
  const details = await Promise.all(live.map((m) =>
    api(`/v1/models/${encodeURIComponent(m.id)}`).catch(() => null)));
  details.forEach((d, i) => { if (d) Object.assign(live[i], { status: d.status, progress: d.progress, error: d.error }); });
  return models;
}

async function refreshOverview(tick) {
  const jobs = [refreshHealth(), api('/v1/models').then(async (b) => {
    state.models = await withProgress(listOf(b, 'models'));
    renderModels(state.models);
  })];
  if (tick === 1 || tick % DATASET_EVERY === 0) jobs.push(renderDatasets());
  const results = await Promise.allSettled(jobs);
  const failed = results.find((r) => r.status === 'rejected');
  showError(failed ? String(failed.reason.message || failed.reason) : '');
}
