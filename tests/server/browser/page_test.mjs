// The page in a real browser: Debian's chromium driven by playwright-core (no browser is
// downloaded). Starts a server on a free port: the test server over the in-memory
// FakeBackend (--server BIN), or `geneatlas serve --db DB` (--geneatlas BIN --db DB, e.g. on
// the demo database, served from a private copy so that the saved fit changes nothing
// else). Then it does the paper's figure-12 query by hand: select the thalamus, paint a
// hot spot in its lower-left corner, run the query and check the ranked list against the
// API's own answer; open the best gene's image, drag a control point and save with the
// token (the image is re-counted: the API then shows the new fit, marked corrected); and
// the figure-13 query: genes similar to a reference gene over the cortex, the gene found
// by search-as-you-type (--similar GENE; default Neurod6 on the test server, and on a
// database the first gene by name whose image the queries use). A screenshot of each
// step goes to --out.
//
// usage: node page_test.mjs (--server BIN | --geneatlas BIN --db DB) --out DIR [--section 6] [--similar GENE]
// exit 0 pass, 1 fail, 77 skipped (no chromium, or playwright-core cannot be installed).
import { execFileSync, spawn } from 'node:child_process';
import { copyFileSync, existsSync, mkdirSync, mkdtempSync, rmSync } from 'node:fs';
import { tmpdir } from 'node:os';
import path from 'node:path';
import { fileURLToPath, pathToFileURL } from 'node:url';

const CHROMIUM = '/usr/bin/chromium';
const TOKEN = 'browser-test-token';
const SKIP = 77;

function args() {
  const out = {};
  const argv = process.argv.slice(2);
  for (let i = 0; i < argv.length; i += 2) out[argv[i].replace(/^--/, '')] = argv[i + 1];
  if (!out.out || !(out.server || (out.geneatlas && out.db))) throw new Error('usage: --server BIN | --geneatlas BIN --db DB, and --out DIR');
  out.section = Number(out.section || 6);
  return out;
}

// playwright-core from this folder's package-lock.json, installed with `npm ci` on first
// use; null when chromium is absent or the install fails (no registry, no npm).
async function loadPlaywright() {
  if (!existsSync(CHROMIUM)) return null;
  const here = path.dirname(fileURLToPath(import.meta.url));
  const entry = path.join(here, 'node_modules', 'playwright-core', 'index.mjs');
  if (!existsSync(entry)) {
    try {
      execFileSync('npm', ['ci', '--no-audit', '--no-fund'], { cwd: here, stdio: 'inherit', timeout: 180000 });
    } catch (e) {
      console.log(`npm ci failed: ${e.message}`);
      return null;
    }
  }
  return import(pathToFileURL(entry).href);
}

// A copy of the database (and its write-ahead log) in a fresh folder.
function privateCopy(db) {
  const dir = mkdtempSync(path.join(tmpdir(), 'geneatlas-browser-db-'));
  const file = path.join(dir, path.basename(db));
  copyFileSync(db, file);
  if (existsSync(`${db}-wal`)) copyFileSync(`${db}-wal`, `${file}-wal`);
  return { dir, file };
}

function startServer(options, db) {
  const [binary, serveArgs] = db
    ? [options.geneatlas, ['serve', '--db', db]]
    : [options.server, []];
  return new Promise((resolve, reject) => {
    const child = spawn(binary, [...serveArgs, '--port', '0', '--token', TOKEN], { stdio: ['ignore', 'ignore', 'pipe'] });
    let text = '';
    child.stderr.on('data', (chunk) => {
      text += chunk;
      const m = text.match(/serving on (http:\/\/[^/]+\/)/);
      if (m) resolve({ child, url: m[1] });
    });
    child.on('error', (e) => reject(new Error(`cannot start ${binary}: ${e.message}`)));
    child.on('exit', (code) => reject(new Error(`geneatlas serve exited with ${code}: ${text}`)));
    setTimeout(() => reject(new Error(`geneatlas serve did not start: ${text}`)), 15000);
  });
}

let failures = 0, checks = 0;
function check(condition, what) {
  ++checks;
  if (condition) {
    console.log(`ok: ${what}`);
  } else {
    ++failures;
    console.log(`FAIL: ${what}`);
  }
}

async function main() {
  const options = args();
  const playwright = await loadPlaywright();
  if (!playwright) {
    console.log(`skipped: needs ${CHROMIUM} and playwright-core (npm ci in tests/server/browser)`);
    process.exit(SKIP);
  }
  mkdirSync(options.out, { recursive: true });
  const copy = options.db ? privateCopy(options.db) : null;
  const server = await startServer(options, copy && copy.file);
  // A fresh profile each run (playwright passes it as --user-data-dir).
  const browser = await playwright.chromium.launchPersistentContext(mkdtempSync(path.join(tmpdir(), 'geneatlas-chromium-')), {
    executablePath: CHROMIUM,
    headless: true,
    viewport: { width: 1400, height: 1000 },
    args: ['--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run', '--disable-background-networking',
           '--disable-component-update', '--disable-sync'],
  });
  try {
    await walkThrough(browser, server.url, options);
  } finally {
    await browser.close();
    server.child.kill('SIGTERM');
    if (copy) rmSync(copy.dir, { recursive: true, force: true });
  }
  console.log(`${checks - failures} passed, ${failures} failed`);
  process.exit(failures ? 1 : 0);
}

async function walkThrough(browser, url, { out, section, similar }) {
  const page = await browser.newPage();
  const pageErrors = [];
  page.on('pageerror', (e) => pageErrors.push(e.message));
  const shot = (name) => page.screenshot({ path: path.join(out, name), fullPage: true });
  const api = async (p, init) => {
    const r = await fetch(new URL(p, url), init);
    return { status: r.status, body: await r.json() };
  };

  // 1. The page loads and draws the first section.
  await page.goto(url);
  await page.waitForFunction(() => window.geneatlas.ready, null, { timeout: 15000 });
  await page.selectOption('#section', String(section));
  await page.waitForFunction((s) => window.geneatlas.state.section === s && window.geneatlas.state.loading === 0, section);
  const health = (await api('/api/health')).body;
  check(await page.evaluate(() => window.geneatlas.state.mesh.quad_regions.length > 0), 'atlas mesh drawn');
  await shot('01_loaded.png');

  // 2. Clicking a region selects it; then select the thalamus by typing its name; hovering
  // names the region under the pointer.
  const box = await page.locator('#atlas').boundingBox();
  const [clickQuad, clickRegion, cx, cy] = await page.evaluate(() => {
    const { state, view } = window.geneatlas;
    const q = Math.floor(state.mesh.quad_regions.length / 3);
    return [q, state.mesh.quad_regions[q], ...view.quadCentre(q)];
  });
  await page.mouse.click(box.x + cx, box.y + cy);
  check(await page.evaluate((r) => window.geneatlas.state.selected.has(r) && window.geneatlas.state.selected.size === 1, clickRegion),
        `clicking quad ${clickQuad} selects its region`);
  await page.fill('#region-name', 'Thalamus');
  await page.press('#region-name', 'Enter');
  const thalamus = (await api(`/api/sections/${section}/regions/Thalamus`)).body;
  await page.waitForFunction((id) => window.geneatlas.state.selected.has(id), thalamus.id);
  check(await page.evaluate((id) => window.geneatlas.state.selected.has(id), thalamus.id), 'thalamus selected by name');
  const quads = await page.evaluate((id) => {
    const { state, view } = window.geneatlas;
    const mine = [];
    state.mesh.quad_regions.forEach((r, q) => { if (r === id) mine.push({ q, centre: view.quadCentre(q) }); });
    return mine;
  }, thalamus.id);
  const [hx, hy] = quads[0].centre;
  await page.mouse.move(box.x + hx, box.y + hy);
  check((await page.textContent('#hover')).includes('Thalamus'), 'hover names the thalamus');
  await shot('02_thalamus_selected.png');

  // 3. Paint a hot spot in the thalamus's lower-left corner with the brush (high).
  const xs = quads.map((t) => t.centre[0]), ys = quads.map((t) => t.centre[1]);
  const [minX, maxX, minY, maxY] = [Math.min(...xs), Math.max(...xs), Math.min(...ys), Math.max(...ys)];
  const corner = quads.filter((t) => t.centre[0] <= minX + (maxX - minX) * 0.3 && t.centre[1] >= maxY - (maxY - minY) * 0.3);
  await page.check('input[name="tool"][value="brush"]');
  await page.selectOption('#brush-level', 'high');
  await page.mouse.move(box.x + corner[0].centre[0], box.y + corner[0].centre[1]);
  await page.mouse.down();
  for (const t of corner) await page.mouse.move(box.x + t.centre[0], box.y + t.centre[1], { steps: 2 });
  await page.mouse.up();
  const painted = await page.evaluate(() => [...window.geneatlas.state.painted.entries()]);
  const expected = new Set(corner.map((t) => t.q));
  check(painted.length >= corner.length && corner.every((t) => painted.some(([q, l]) => q === t.q && l === 'high')),
        `hot spot painted (${corner.length} quads high)`);
  // The eraser takes one quad out again; painting it back restores the hot spot.
  await page.check('input[name="tool"][value="eraser"]');
  await page.mouse.click(box.x + corner[0].centre[0], box.y + corner[0].centre[1]);
  check(!(await page.evaluate((q) => window.geneatlas.state.painted.has(q), corner[0].q)), 'eraser removes a quad');
  await page.check('input[name="tool"][value="brush"]');
  await page.mouse.click(box.x + corner[0].centre[0], box.y + corner[0].centre[1]);
  await shot('03_hot_spot_painted.png');

  // 4. Run the painted query; the page sends what it shows and lists the API's answer.
  await page.check('input[name="target"][value="paint"]');
  const [request] = await Promise.all([page.waitForRequest((r) => r.url().endsWith('/api/query')), page.click('#run-query')]);
  const body = JSON.parse(request.postData());
  check(body.section === section && body.regions.length === 1 && body.regions[0] === 'Thalamus', 'query names the thalamus');
  check(body.target.paint.quads.every(([q, l]) => expected.has(q) && l === 'high') &&
        body.target.paint.quads.length === expected.size, 'query target is the painted hot spot');
  const answer = await compareWithApi(page, body, api, 'figure 12');
  await shot('04_query_results.png');

  if (health.database && answer.status === 200 && answer.body.results.length) {
    await correctAFit(page, shot, answer.body.results[0].gene, api);
    const used = (await api(`/api/images?section=${section}`)).body.filter((i) => i.used).map((i) => i.gene).sort();
    await similarToGene(page, shot, api, similar || (used.includes('Neurod6') ? 'Neurod6' : used[0]));
  } else {
    console.log('note: no expression database, so images, the fit correction and gene targets were not exercised');
  }
  check(pageErrors.length === 0, `no script errors on the page ${pageErrors.join('; ')}`);
}

// The page's ranked list (or error) equals the API's answer to the same body.
async function compareWithApi(page, body, api, what) {
  const answer = await api('/api/query', { method: 'POST', headers: { 'Content-Type': 'application/json' }, body: JSON.stringify(body) });
  await page.waitForFunction(() => document.querySelector('#query-message').textContent !== 'searching…');
  if (answer.status === 200) {
    await page.waitForFunction((n) => document.querySelectorAll('#results li').length === n, answer.body.results.length);
    const shown = await page.$$eval('#results li', (items) => items.map((li) => li.dataset.gene));
    check(shown.length > 0 && JSON.stringify(shown) === JSON.stringify(answer.body.results.map((r) => r.gene)),
          `${what}: ranked list matches the API (${shown.slice(0, 3).join(', ')} ...)`);
  } else {
    check((await page.textContent('#query-message')) === answer.body.error, `${what}: page shows the API's error (${answer.status})`);
  }
  return answer;
}

// 7. Figure 13: select the cortex, find the reference gene by typing its first letters, run.
async function similarToGene(page, shot, api, reference) {
  await page.click('#clear-paint');
  await page.fill('#region-name', 'Isocortex');
  await page.press('#region-name', 'Enter');
  await page.check('input[name="target"][value="gene"]');
  await page.click('#target-gene');
  await page.keyboard.type(reference.slice(0, 3));
  await page.waitForFunction((g) => [...document.querySelectorAll('#gene-names option')].some((o) => o.value === g), reference);
  check(true, `search-as-you-type suggests ${reference}`);
  await page.fill('#target-gene', reference);
  const [request] = await Promise.all([page.waitForRequest((r) => r.url().endsWith('/api/query')), page.click('#run-query')]);
  const body = JSON.parse(request.postData());
  check(body.target.gene === reference && body.regions[0] === 'Isocortex', `query is ${reference} over the isocortex`);
  const answer = await compareWithApi(page, body, api, 'figure 13');
  check(answer.status === 200 && answer.body.results.every((r) => r.gene !== reference), `${reference} itself is left out`);
  await shot('08_similar_gene.png');
}

// 5-6. Open the gene's image, drag a control point, save with the token: re-counted.
async function correctAFit(page, shot, gene, api) {
  await page.click(`#results li[data-gene="${gene}"]`);
  await page.waitForFunction(() => window.geneatlas.state.image && window.geneatlas.editor.control);
  await shot('05_gene_image.png');
  const imageId = await page.evaluate(() => window.geneatlas.state.image.id);
  const before = (await api(`/api/images/${imageId}/fit`)).body.control_points;
  await page.check('#edit-fit');
  const stack = await page.locator('#correction').boundingBox();
  // The crease vertex nearest the middle of the mesh: crease curves follow only their own
  // control points, and a point far from the outline cannot fold the mesh with a small move.
  const [px, py] = await page.evaluate(() => {
    const { editor, state } = window.geneatlas;
    const n = editor.control.length / 2;
    let cx = 0, cy = 0;
    for (let i = 0; i < n; ++i) { cx += editor.control[2 * i] / n; cy += editor.control[2 * i + 1] / n; }
    const distance = (i) => Math.hypot(editor.control[2 * i] - cx, editor.control[2 * i + 1] - cy);
    const best = state.mesh.crease_vertices.reduce((a, b) => (distance(b) < distance(a) ? b : a));
    window.geneatlas.draggedPoint = best;
    return editor.pointPixel(best);
  });
  const curvesBefore = await page.evaluate(() => window.geneatlas.editor.curves().flat());
  await page.mouse.move(stack.x + px, stack.y + py);
  await page.mouse.down();
  await page.mouse.move(stack.x + px + 15, stack.y + py + 10, { steps: 5 });
  await page.mouse.up();
  check(await page.evaluate(() => window.geneatlas.editor.changed()), 'control point dragged');
  const curvesAfter = await page.evaluate(() => window.geneatlas.editor.curves().flat());
  check(curvesAfter.some((v, i) => Math.abs(v - curvesBefore[i]) > 0.5), 'the limit curves moved with it');
  await shot('06_fit_dragged.png');
  await page.fill('#token', TOKEN);
  const mapRefetched = page.waitForRequest((r) => r.url().includes(`/api/genes/${gene}/expression`), { timeout: 60000 });
  await page.click('#save-fit');
  await page.waitForFunction(() => /saved|rror|token/.test(document.querySelector('#fit-message').textContent), null,
                             { timeout: 60000 });
  check((await page.textContent('#fit-message')).startsWith('saved'), 'corrected fit saved with the token');
  check(Boolean(await mapRefetched.catch(() => null)), 'the large expression map is fetched again after the save');
  const after = (await api(`/api/images/${imageId}/fit`)).body.control_points;
  const moved = await page.evaluate(() => window.geneatlas.draggedPoint);
  check(Math.abs(after[2 * moved] - before[2 * moved]) > 1, 'the server stored the moved control point');
  const image = (await api(`/api/images/${imageId}`)).body;
  check(image.corrected === true && image.cells > 0, `the image is marked corrected and re-counted (${image.cells} cells, status ${image.status})`);
  await shot('07_fit_saved.png');
}

main().catch((e) => {
  console.log(`FAIL: ${e.stack || e}`);
  process.exit(1);
});
