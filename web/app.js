// The query page: atlas view, region selection, painting, queries, results, the fitted
// image and the fit correction. All data come from the JSON API (docs/http_api.md).
import { ApiError, getJson, sendJson } from './js/api.js';
import { AtlasView, drawExpressionMap } from './js/atlas_view.js';
import { FitEditor } from './js/fit_editor.js';

const $ = (id) => document.getElementById(id);
// Levels of the live curve preview and of the small expression maps, at most.
const PREVIEW_LEVEL = 4;

const state = {
  health: null,
  section: null,
  level: 0,
  mesh: null,
  regions: [],
  regionsById: new Map(),
  selected: new Set(),       // region ids
  painted: new Map(),        // level-`level` quad -> 'high' | 'medium' | 'low' | 'none'
  results: [],
  image: null,
  loading: 0,                // section and level loads in flight
  meshCache: new Map(),
};
const view = new AtlasView($('atlas'));
const editor = new FitEditor($('correction'), (changed) => {
  $('save-fit').disabled = !changed;
  $('reset-fit').disabled = !changed;
});
// For the browser test and the console.
window.geneatlas = { state, view, editor, ready: false };

function status(text) { $('status').textContent = text; }

function message(element, text, isError) {
  element.textContent = text;
  element.classList.toggle('error', Boolean(isError));
}

async function mesh(section, level) {
  const key = `${section}/${level}`;
  if (!state.meshCache.has(key)) state.meshCache.set(key, getJson(`/api/sections/${section}/mesh?level=${level}`));
  return state.meshCache.get(key);
}

function redraw() {
  view.draw(state.selected, state.painted);
  $('painted-count').textContent = String(state.painted.size);
  const names = [...state.selected].map((id) => state.regionsById.get(id).name);
  $('selection').textContent = names.length ? `selected: ${names.join(', ')}` : 'no region selected';
}

// Runs a section or level load, counted in state.loading.
async function loading(work) {
  ++state.loading;
  try {
    return await work();
  } finally {
    --state.loading;
  }
}

const loadSection = (section) => loading(async () => {
  status('loading section…');
  const mine = ++latestView;
  const [summary, regions] = await Promise.all([
    getJson(`/api/sections/${section}`), getJson(`/api/sections/${section}/regions`)]);
  if (mine !== latestView) return;
  state.section = section;
  state.maxMeshLevel = summary.max_mesh_level;
  $('level').replaceChildren(...Array.from({ length: summary.max_mesh_level + 1 }, (_, k) =>
    Object.assign(document.createElement('option'), { value: k, textContent: String(k) })));
  state.level = Math.min(state.level, summary.max_mesh_level);
  state.regions = regions;
  state.regionsById = new Map(state.regions.map((r) => [r.id, r]));
  state.selected.clear();
  state.painted.clear();
  const names = $('region-names');
  names.replaceChildren(...state.regions.map((r) => Object.assign(document.createElement('option'), { value: r.name })));
  await setLevel(state.level);
  status('');
});

// Painting survives a level change: finer quads inherit their parent's paint; a coarser
// quad takes the highest level painted on any of its children.
function repaint(painted, from, to) {
  const out = new Map();
  const order = ['none', 'low', 'medium', 'high'];
  for (const [q, level] of painted) {
    if (to >= from) {
      const n = 4 ** (to - from);
      for (let c = q * n; c < (q + 1) * n; ++c) out.set(c, level);
    } else {
      const parent = Math.floor(q / 4 ** (from - to));
      const old = out.get(parent);
      if (!old || order.indexOf(level) > order.indexOf(old)) out.set(parent, level);
    }
  }
  return out;
}

// Only the latest section or level change is applied when several are in flight.
let latestView = 0;

const setLevel = (level) => loading(async () => {
  const mine = ++latestView;
  const m = await mesh(state.section, level);
  if (mine !== latestView) return;
  state.painted = repaint(state.painted, state.level, level);
  state.level = level;
  state.mesh = m;
  $('level').value = String(level);
  view.setMesh(m, state.regionsById);
  redraw();
});

function regionAt(q) { return q < 0 ? null : state.regionsById.get(state.mesh.quad_regions[q]); }

function canvasPixel(e) {
  const r = $('atlas').getBoundingClientRect();
  return [(e.clientX - r.left) * ($('atlas').width / r.width), (e.clientY - r.top) * ($('atlas').height / r.height)];
}

function tool() { return document.querySelector('input[name="tool"]:checked').value; }

function selectRegion(id, add) {
  if (add) {
    if (state.selected.has(id)) state.selected.delete(id); else state.selected.add(id);
  } else {
    state.selected = new Set([id]);
  }
  redraw();
}

let painting = false;
function paintAt(e) {
  const q = view.quadAtPixel(...canvasPixel(e));
  if (q < 0) return;
  if (tool() === 'brush') state.painted.set(q, $('brush-level').value);
  else state.painted.delete(q);
  redraw();
}

function wireAtlasCanvas() {
  const canvas = $('atlas');
  canvas.addEventListener('pointerdown', (e) => {
    const q = view.quadAtPixel(...canvasPixel(e));
    if (tool() === 'select') {
      const region = regionAt(q);
      if (region) selectRegion(region.id, e.shiftKey || e.ctrlKey || e.metaKey);
      return;
    }
    painting = true;
    paintAt(e);
  });
  canvas.addEventListener('pointermove', (e) => {
    const q = view.quadAtPixel(...canvasPixel(e));
    const region = regionAt(q);
    $('hover').textContent = region ? `${region.name} (${region.acronym}) · quad ${q} at level ${state.level}` : '\u00a0';
    if (painting) paintAt(e);
  });
  window.addEventListener('pointerup', () => { painting = false; });
}

async function selectRegionByName(name) {
  try {
    const region = await getJson(`/api/sections/${state.section}/regions/${encodeURIComponent(name)}`);
    selectRegion(region.id, false);
    status('');
  } catch (e) {
    status(e.message);
  }
}

function targetMode() { return document.querySelector('input[name="target"]:checked').value; }

// The POST /api/query body for what the page shows.
function queryBody() {
  const body = {
    section: state.section,
    norm: $('norm').value,
    top: Number($('top').value),
    exhaustive: $('exhaustive').checked,
  };
  const names = [...state.selected].map((id) => state.regionsById.get(id).name);
  if (names.length) body.regions = names;
  const painted = [...state.painted].sort((a, b) => a[0] - b[0]);
  if ($('restrict-to-paint').checked && painted.length)
    body.region_paint = { level: state.level, quads: painted.map(([q]) => q) };
  const mode = targetMode();
  if (mode === 'uniform') body.target = $('uniform-level').value;
  else if (mode === 'gene') body.target = { gene: $('target-gene').value.trim() };
  else body.target = { paint: { level: state.level, quads: painted, background: $('paint-background').value } };
  return body;
}

async function runQuery() {
  const list = $('results');
  list.replaceChildren();
  message($('query-message'), 'searching…', false);
  try {
    const answer = await sendJson('POST', '/api/query', queryBody());
    state.results = answer.results;
    message($('query-message'), `${answer.results.length} genes in ${answer.milliseconds.toFixed(1)} ms (${answer.engine})`, false);
    answer.results.forEach((r, i) => list.append(resultItem(r, i)));
  } catch (e) {
    state.results = [];
    message($('query-message'), e.message, true);
  }
}

function resultItem(result, index) {
  const item = document.createElement('li');
  item.dataset.gene = result.gene;
  const name = Object.assign(document.createElement('span'), { className: 'gene', textContent: result.gene });
  const error = Object.assign(document.createElement('span'), { className: 'error-value', textContent: `error ${result.error.toFixed(3)}` });
  const map = Object.assign(document.createElement('canvas'), { width: 180, height: 110 });
  item.append(name, error, map);
  expression(result.gene, Math.min(state.level, PREVIEW_LEVEL))
    .then(({ mesh: m, data }) => drawExpressionMap(map, m, data.average))
    .catch(() => {});
  item.addEventListener('click', () => openGene(result.gene, item));
  item.title = `rank ${index + 1}`;
  return item;
}

async function expression(gene, level) {
  const [m, data] = await Promise.all([
    mesh(state.section, level),
    getJson(`/api/genes/${encodeURIComponent(gene)}/expression?section=${state.section}&level=${level}`),
  ]);
  return { mesh: m, data };
}

// The gene's expression map, large; returns the id of the image it comes from.
async function showLargeMap(gene) {
  const { mesh: m, data } = await expression(gene, Math.min(Math.max(state.level, 3), state.maxMeshLevel));
  drawExpressionMap($('expression-large'), m, data.average);
  return data.image;
}

async function openGene(gene, item) {
  document.querySelectorAll('#results li.chosen').forEach((li) => li.classList.remove('chosen'));
  if (item) item.classList.add('chosen');
  $('detail').hidden = false;
  $('detail-title').textContent = `${gene} at section ${state.section}`;
  message($('fit-message'), '', false);
  try {
    const image = await getJson(`/api/images/${await showLargeMap(gene)}`);
    await showImage(image);
  } catch (e) {
    message($('fit-message'), e.message, true);
  }
}

async function showImage(image) {
  state.image = image;
  const flags = image.flags.length ? `flagged: ${image.flags.join('; ')}` : 'not flagged';
  $('image-caption').textContent = `image ${image.id} (${image.file}) · ${image.status} · ${flags}`;
  const [fit, stencils] = await Promise.all([
    getJson(`/api/images/${image.id}/fit`),
    getJson(`/api/sections/${image.section}/curve_stencils?level=${Math.min(PREVIEW_LEVEL, state.maxMeshLevel)}`),
  ]);
  const img = $('overlay');
  await new Promise((resolve, reject) => {
    img.onload = resolve;
    img.onerror = () => reject(new ApiError(0, 'cannot load the overlay picture'));
    img.src = `/api/images/${image.id}/overlay.png?v=${Date.now()}`;
  });
  editor.load(stencils, fit.control_points, fit.width, fit.height, img.clientWidth);
  editor.setEditable($('edit-fit').checked);
  $('save-fit').disabled = $('reset-fit').disabled = true;
}

async function saveFit() {
  const image = state.image;
  message($('fit-message'), 'saving…', false);
  try {
    const answer = await sendJson('PUT', `/api/images/${image.id}/fit`, { control_points: editor.control }, $('token').value);
    message($('fit-message'), `saved; image re-counted: ${answer.cells} cells, ${answer.status}`, false);
    await showImage(answer);
    await showLargeMap(answer.gene);
  } catch (e) {
    message($('fit-message'), e.message, true);
  }
}

let geneSearch = 0;
async function suggestGenes() {
  const prefix = $('target-gene').value.trim();
  const mine = ++geneSearch;
  if (!prefix) return;
  try {
    const genes = await getJson(`/api/genes?prefix=${encodeURIComponent(prefix)}&limit=20`);
    if (mine !== geneSearch) return;
    $('gene-names').replaceChildren(...genes.map((g) => Object.assign(document.createElement('option'), { value: g.name })));
  } catch (e) {
    status(e.message);
  }
}

async function start() {
  state.health = await getJson('/api/health');
  const sections = await getJson('/api/sections');
  $('section').replaceChildren(...sections.map((s) =>
    Object.assign(document.createElement('option'), { value: s.section, textContent: `${s.section}: ${s.name}` })));
  state.level = 2;
  if (!state.health.database) status('no expression database: atlas only');

  $('section').addEventListener('change', () => loadSection(Number($('section').value)));
  $('level').addEventListener('change', () => setLevel(Number($('level').value)));
  $('region-name').addEventListener('keydown', (e) => {
    if (e.key === 'Enter') selectRegionByName($('region-name').value.trim());
  });
  $('clear-paint').addEventListener('click', () => { state.painted.clear(); redraw(); });
  $('clear-selection').addEventListener('click', () => { state.selected.clear(); redraw(); });
  $('run-query').addEventListener('click', runQuery);
  $('target-gene').addEventListener('input', suggestGenes);
  $('edit-fit').addEventListener('change', () => editor.setEditable($('edit-fit').checked));
  $('save-fit').addEventListener('click', saveFit);
  $('reset-fit').addEventListener('click', () => editor.reset());
  wireAtlasCanvas();
  await loadSection(sections[0].section);
  window.geneatlas.ready = true;
}

start().catch((e) => status(`cannot start: ${e.message}`));
