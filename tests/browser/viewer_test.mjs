// The viewer in real Chromium (Debian's, through playwright-core) against the real server: it
// opens without page errors, draws the skin, cuts a wound by dragging, shows blood, switches the
// palette, PATCHes from a slider, shows server errors in its banner, and stops reconnecting to a
// session that is gone.
//   BLEEDSIM_SERVER=... [BLEEDSIM_SCREENSHOTS=docs/screenshots] node --test tests/browser/viewer_test.mjs
import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import { createRequire } from 'node:module';
import { mkdirSync } from 'node:fs';
import path from 'node:path';
import { api, root, startServer, stopServer, tempDir, waitFor } from '../api/lib.mjs';

const require = createRequire(path.join(root, 'web_viewer/package.json'));
const { chromium } = require('playwright-core');
const shots = process.env.BLEEDSIM_SCREENSHOTS || tempDir('bleedsim-shots-');
mkdirSync(shots, { recursive: true });

let server, browser;
const pageErrors = [];
const socketLog = [];  // the viewer's streams, for a failure's message

before(async () => {
  server = await startServer([]);
  browser = await chromium.launch({
    executablePath: process.env.CHROMIUM || '/usr/bin/chromium',
    args: ['--headless', '--no-sandbox', '--disable-gpu', '--use-angle=swiftshader', '--enable-unsafe-swiftshader',
      '--disable-background-networking', '--disable-component-update', '--no-first-run'],
  });
});
after(async () => {
  await browser?.close();
  await stopServer(server);
});

async function open(url) {
  const page = await browser.newPage({ viewport: { width: 1100, height: 720 } });
  page.on('pageerror', (e) => pageErrors.push(e.message));
  page.on('console', (m) => { if (m.type() === 'error') pageErrors.push(m.text()); });
  page.on('websocket', (ws) => {
    const t0 = Date.now();
    socketLog.push(`open ${ws.url().replace(/\?.*/, '')}`);
    ws.on('close', () => socketLog.push(`close after ${Date.now() - t0} ms`));
    ws.on('socketerror', (e) => socketLog.push(`error ${e}`));
  });
  await page.goto(new URL(url, server.url).toString());
  return page;
}

// Pixels of the canvas that pass `pred(r, g, b)`, from a screenshot of #viewer.
async function countPixels(page, pred) {
  return page.evaluate((src) => {
    const fn = new Function('r', 'g', 'b', `return (${src})(r, g, b);`);
    const c = document.querySelector('#viewer canvas');
    const probe = document.createElement('canvas');
    probe.width = c.width;
    probe.height = c.height;
    const ctx = probe.getContext('2d');
    ctx.drawImage(c, 0, 0);
    const d = ctx.getImageData(0, 0, c.width, c.height).data;
    let n = 0;
    for (let i = 0; i < d.length; i += 4) if (fn(d[i], d[i + 1], d[i + 2])) ++n;
    return n;
  }, pred.toString());
}
const skinTone = (r, g, b) => r > 110 && g > 60 && b > 40 && r > g + 20 && g > b - 5 && r - b < 140;
const bloodRed = (r, g, b) => r > 70 && r > 2.2 * g && r > 2.2 * b;
const scabBlue = (r, g, b) => b > 60 && b > 1.5 * r && b > 1.3 * g;

test('the page opens on a new default session, draws the skin, with no page errors', async () => {
  const page = await open('/');
  await page.waitForFunction(() => document.querySelector('#session-label').textContent.startsWith('session'));
  await page.waitForTimeout(1500);
  assert.ok(await countPixels(page, skinTone) > 20000, 'skin-coloured pixels');
  for (const id of ['#viewer', '#cut', '#blade', '#play', '#palette', '#stats']) assert.ok(await page.$(id), id);
  assert.ok((await page.$$eval('#blade option', (o) => o.map((x) => x.value))).includes('scalpel'));
  // It runs the default scene: the knife cut bleeds and the stats move.
  await page.waitForFunction(() => /particles\s+[1-9]/.test(document.querySelector('#stats').textContent), null, { timeout: 60000 });
  await page.waitForTimeout(2500);
  await page.screenshot({ path: path.join(shots, 'default_session.png') });
  assert.ok(await countPixels(page, bloodRed) > 50, 'blood-red pixels');
  assert.deepEqual(pageErrors, []);
  await page.close();
});

test('a drag in cut mode makes a wound on the server, and blood appears', async () => {
  const scene = {
    skin: { shape: 'plane', size: [0.1, 0.1] },
    fluid: { spacing: 0.001, pressure: 'dfsph' },
    hardening: { t_start: 0.0, t_congealed: 1.5, mu_congealed: 0.5 },
    surface: {},
    time: { duration: 60 },
  };
  const id = (await api(server, 'POST', '/api/v1/sessions', scene)).body.id;
  const page = await open(`/?session=${id}`);
  await page.waitForFunction(() => document.querySelector('#session-label').textContent.includes('session'));
  await page.waitForTimeout(800);
  assert.equal(await countPixels(page, bloodRed), 0, 'no blood before the cut');
  await page.selectOption('#blade', 'knife');
  await page.selectOption('#bleeding', 'arterial');
  await page.click('#cut');
  const box = await page.locator('#viewer canvas').boundingBox();
  const cx = box.x + box.width * 0.45, cy = box.y + box.height * 0.5;
  await page.mouse.move(cx - 90, cy + 10);
  await page.mouse.down();
  for (let k = 0; k <= 20; ++k) await page.mouse.move(cx - 90 + 9 * k, cy + 10 - 2 * k);
  await page.mouse.up();
  await waitFor(async () => (await api(server, 'GET', `/api/v1/sessions/${id}`)).body.wounds.length === 1, 10000, 'the wound');
  const w = (await api(server, 'GET', `/api/v1/sessions/${id}`)).body.wounds[0];
  assert.equal(w.blade, 'knife');
  assert.equal(w.bleeding, 'arterial');
  assert.ok(w.length > 0.01, `a cut of ${w.length} m`);
  await page.click('#cut');
  await waitFor(async () => (await countPixels(page, bloodRed)) > 400, 60000, 'blood-red pixels');
  await page.screenshot({ path: path.join(shots, 'cut_realistic.png') });

  // The hardening map: as the blood congeals it turns from red to blue.
  await waitFor(async () => (await api(server, 'GET', `/api/v1/sessions/${id}`)).body.sim_time > 1.6, 120000, 'hardening');
  // (Polled: on a loaded machine SwiftShader may take a while to draw the next frame.)
  const blueRealistic = await countPixels(page, scabBlue);
  await page.click('#palette');
  let blue = 0;
  await waitFor(async () => {
    blue = await countPixels(page, scabBlue);
    return blue > 200 && blue > 10 * (blueRealistic + 1);
  }, 15000, 'the hardening map').catch((e) => {
    throw new Error(`${e.message}: scab-blue pixels: ${blue} in the map, ${blueRealistic} before`);
  });
  await page.screenshot({ path: path.join(shots, 'cut_hardening_map.png') });
  await page.click('#palette');
  await waitFor(async () => (await countPixels(page, scabBlue)) < blue / 4, 15000, 'the realistic palette again');

  // A slider PATCHes the session.
  const slider = page.locator('input[data-pointer="/fluid/viscosity"]');
  await slider.evaluate((el) => { el.value = '0.8'; el.dispatchEvent(new Event('input')); });
  await waitFor(async () => (await api(server, 'GET', `/api/v1/sessions/${id}`)).body.scene.fluid.viscosity > 0.01, 30000,
    'the patched viscosity');

  // A server error reaches the banner in words: the session is deleted under the page. The
  // stream's 410 says it; a page whose stream had dropped learns it when it tries to reconnect.
  await api(server, 'DELETE', `/api/v1/sessions/${id}`);
  const bannerText = () => page.$eval('#banner', (b) => (b.hidden ? '(hidden) ' : '') + b.textContent);
  await waitFor(async () => /^[^(].*(deleted|no longer on the server)/.test(await bannerText()), 30000, 'the deletion in the banner')
    .catch(async (e) => {
      throw new Error(`${e.message}: the banner reads "${await bannerText()}"; streams: ${socketLog.join(', ')}`);
    });
  await page.screenshot({ path: path.join(shots, 'banner.png') });
  assert.deepEqual(pageErrors, []);
  await page.close();
});

test('a viewer whose server comes back without its session says so and stops reconnecting', async () => {
  // A server of its own, restarted on the same port with none of its sessions (no --data-dir).
  const first = await startServer([]);
  const port = new URL(first.url).port;
  const id = (await api(first, 'POST', '/api/v1/sessions', { skin: { shape: 'plane', size: [0.05, 0.05] } })).body.id;
  const page = await browser.newPage({ viewport: { width: 800, height: 500 } });
  const errors = [];
  page.on('pageerror', (e) => errors.push(e.message));
  // The server goes away while the page is still starting: its parameter schema is held back
  // until the server is gone, and the page must notice all the same.
  let releaseSchema;
  const schemaHeld = new Promise((resolve) => { releaseSchema = resolve; });
  await page.route('**/api/v1/schema', async (route) => {
    await schemaHeld;
    await route.continue().catch(() => route.abort().catch(() => {}));
  });
  await page.goto(new URL(`/?session=${id}`, first.url).toString());
  await page.waitForFunction(() => document.querySelector('#session-label').textContent.includes('session'));
  await stopServer(first);
  releaseSchema();
  const second = await startServer(['--port', port]);
  try {
    const text = await waitFor(async () => {
      const t = await page.$eval('#banner', (b) => (b.hidden ? '' : b.textContent));
      return /no longer on the server/.test(t) && t;
    }, 30000, 'the banner about the lost session');
    assert.match(text, new RegExp(`no session '${id}'`));
    // It no longer tries: no stream opens to the new server.
    const opened = [];
    page.on('websocket', (ws) => opened.push(ws.url()));
    await page.waitForTimeout(3000);
    assert.deepEqual(opened, []);
    assert.deepEqual(errors, []);
  } finally {
    await page.close();
    await stopServer(second);
  }
});
