// The page in a real browser: Debian's chromium driven by playwright-core (no browser is
// downloaded). Starts `geneatlas serve` on a free port over the server tests' atlas (and a
// database when --db is given), then walks the paper's figure-12 query by hand: select the
// thalamus, paint a hot spot in its lower-left corner, run the query and check the ranked
// list against the API's own answer; with a database, open the best gene's image, drag a
// control point and save with the token. A screenshot of each step goes to --out.
//
// usage: node page_test.mjs --geneatlas BIN --write-atlas BIN --out DIR [--db DB]
// exit 0 pass, 1 fail, 77 skipped (no chromium, or playwright-core cannot be installed).
import { spawn, execFileSync } from 'node:child_process';
import { existsSync, mkdirSync, mkdtempSync } from 'node:fs';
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
  for (const key of ['geneatlas', 'write-atlas', 'out'])
    if (!out[key]) throw new Error(`missing --${key}`);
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

function startServer(binary, serveArgs) {
  return new Promise((resolve, reject) => {
    const child = spawn(binary, ['serve', ...serveArgs, '--port', '0', '--token', TOKEN], { stdio: ['ignore', 'ignore', 'pipe'] });
    let text = '';
    child.stderr.on('data', (chunk) => {
      text += chunk;
      const m = text.match(/serving on (http:\/\/[^/]+\/)/);
      if (m) resolve({ child, url: m[1] });
    });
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
  const atlasFile = path.join(options.out, 'atlas.json');
  execFileSync(options['write-atlas'], [atlasFile]);
  const serveArgs = ['--atlas', atlasFile];
  if (options.db) serveArgs.push('--db', options.db);
  const server = await startServer(options.geneatlas, serveArgs);
  // A fresh profile each run (playwright passes it as --user-data-dir).
  const browser = await playwright.chromium.launchPersistentContext(mkdtempSync(path.join(tmpdir(), 'geneatlas-chromium-')), {
    executablePath: CHROMIUM,
    headless: true,
    viewport: { width: 1400, height: 1000 },
    args: ['--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run', '--disable-background-networking',
           '--disable-component-update', '--disable-sync'],
  });
  try {
    await walkThrough(browser, server.url, options.out);
  } finally {
    await browser.close();
    server.child.kill('SIGTERM');
  }
  console.log(`${checks - failures} passed, ${failures} failed`);
  process.exit(failures ? 1 : 0);
}

async function walkThrough(browser, url, out) {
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
  const health = (await api('/api/health')).body;
  check(await page.evaluate(() => window.geneatlas.state.mesh.quad_regions.length > 0), 'atlas mesh drawn');
  await shot('01_loaded.png');

  // 2. Select the thalamus by typing its name; hovering names the region under the pointer.
  await page.fill('#region-name', 'Thalamus');
  await page.press('#region-name', 'Enter');
  await page.waitForFunction(() => window.geneatlas.state.selected.size === 1);
  const thalamus = (await api('/api/sections/6/regions/Thalamus')).body;
  check(await page.evaluate((id) => window.geneatlas.state.selected.has(id), thalamus.id), 'thalamus selected by name');
  const box = await page.locator('#atlas').boundingBox();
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
  check(body.section === 6 && body.regions.length === 1 && body.regions[0] === 'Thalamus', 'query names the thalamus');
  check(body.target.paint.quads.every(([q, l]) => expected.has(q) && l === 'high') &&
        body.target.paint.quads.length === expected.size, 'query target is the painted hot spot');
  const answer = await api('/api/query', { method: 'POST', headers: { 'Content-Type': 'application/json' }, body: JSON.stringify(body) });
  await page.waitForFunction(() => document.querySelector('#query-message').textContent !== 'searching…');
  if (answer.status === 200) {
    await page.waitForFunction((n) => document.querySelectorAll('#results li').length === n, answer.body.results.length);
    const shown = await page.$$eval('#results li', (items) => items.map((li) => li.dataset.gene));
    check(JSON.stringify(shown) === JSON.stringify(answer.body.results.map((r) => r.gene)), 'ranked list matches the API');
  } else {
    check((await page.textContent('#query-message')) === answer.body.error, `page shows the API's error (${answer.status})`);
  }
  await shot('04_query_results.png');

  if (health.database && answer.status === 200 && answer.body.results.length) {
    await correctAFit(page, shot, answer.body.results[0].gene, api);
  } else {
    console.log('note: no expression database, so opening an image and correcting its fit were not exercised');
  }
  check(pageErrors.length === 0, `no script errors on the page ${pageErrors.join('; ')}`);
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
  const [px, py] = await page.evaluate(() => window.geneatlas.editor.pointPixel(0));
  await page.mouse.move(stack.x + px, stack.y + py);
  await page.mouse.down();
  await page.mouse.move(stack.x + px + 15, stack.y + py + 10, { steps: 5 });
  await page.mouse.up();
  check(await page.evaluate(() => window.geneatlas.editor.changed()), 'control point dragged');
  await shot('06_fit_dragged.png');
  await page.fill('#token', TOKEN);
  await page.click('#save-fit');
  await page.waitForFunction(() => /saved|rror|token/.test(document.querySelector('#fit-message').textContent));
  check((await page.textContent('#fit-message')).startsWith('saved'), 'corrected fit saved with the token');
  const after = (await api(`/api/images/${imageId}/fit`)).body.control_points;
  check(Math.abs(after[0] - before[0]) > 1, 'the server stored the moved control point');
  await shot('07_fit_saved.png');
}

main().catch((e) => {
  console.log(`FAIL: ${e.stack || e}`);
  process.exit(1);
});
