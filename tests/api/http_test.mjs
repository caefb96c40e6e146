// Every HTTP route of bleedsim-server and every class of bad input, against the real binary.
import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import { execFileSync } from 'node:child_process';
import { mkdirSync, writeFileSync, symlinkSync } from 'node:fs';
import net from 'node:net';
import path from 'node:path';
import { api, root, serverBin, smallScene, startServer, stopServer, tempDir, waitFor } from './lib.mjs';

const token = 'sesame';
const auth = { Authorization: `Bearer ${token}` };
let server, assets, data;

before(async () => {
  data = tempDir();
  assets = tempDir('bleedsim-assets-');
  // A good mesh, a broken one, and a link that leads outside the assets folder.
  writeFileSync(path.join(assets, 'patch.obj'),
    'v -0.04 0 -0.04\nv 0.04 0 -0.04\nv 0.04 0 0.04\nv -0.04 0 0.04\nf 1 3 2\nf 1 4 3\n');
  writeFileSync(path.join(assets, 'broken.obj'), 'this is not a mesh\n');
  const outside = tempDir('bleedsim-outside-');
  writeFileSync(path.join(outside, 'secret.obj'), 'v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n');
  symlinkSync(path.join(outside, 'secret.obj'), path.join(assets, 'link.obj'));
  mkdirSync(path.join(assets, 'sub'));
  server = await startServer(['--data-dir', data, '--assets', assets, '--token', token, '--body-limit', '4096',
    '--header-limit', '2048', '--max-sessions', '3', '--header-timeout', '1', '--body-timeout', '1']);
});
after(async () => stopServer(server));

function problem(res, status, pattern, pointer) {
  assert.equal(res.status, status, JSON.stringify(res.body));
  assert.match(res.type, /application\/problem\+json/);
  for (const k of ['type', 'title', 'status', 'detail']) assert.ok(k in res.body, `problem lacks ${k}`);
  assert.equal(res.body.status, status);
  if (pattern) assert.match(res.body.detail, pattern);
  if (pointer !== undefined) assert.equal(res.body.pointer, pointer);
}

test('health, readiness, metrics, schema, blades, default scene, openapi', async () => {
  assert.equal((await api(server, 'GET', '/healthz')).body.status, 'ok');
  assert.equal((await api(server, 'GET', '/readyz')).body.status, 'ready');
  const schema = (await api(server, 'GET', '/api/v1/schema')).body;
  const visc = schema.find((p) => p.pointer === '/fluid/viscosity');
  assert.equal(visc.unit, 'Pa·s');
  assert.equal(visc.live, true);
  assert.equal(schema.find((p) => p.pointer === '/fluid/spacing').live, false);
  assert.ok((await api(server, 'GET', '/api/v1/blades')).body.some((b) => b.name === 'scalpel'));
  assert.equal((await api(server, 'GET', '/api/v1/scenes/default')).body.skin.shape, 'forearm');
  const yaml = await api(server, 'GET', '/api/v1/openapi.yaml');
  assert.equal(yaml.status, 200);
  assert.match(yaml.body, /^openapi: 3\.1/m);
  const metrics = await api(server, 'GET', '/metrics');
  assert.match(metrics.body, /^bleedsim_sessions \d+$/m);
  assert.match(metrics.body, /bleedsim_http_requests_total\{route="\/api\/v1\/schema",method="GET",code="200"\} 1/);
  const head = await fetch(new URL('/healthz', server.url), { method: 'HEAD' });
  assert.equal(head.status, 200);
  assert.equal(head.headers.get('access-control-allow-origin'), null, 'CORS is off by default');
});

test('the routes the server serves are the routes docs/openapi.yaml describes', async () => {
  const served = execFileSync(serverBin, ['--print-routes'], { encoding: 'utf8' }).trim().split('\n').sort();
  const yaml = (await api(server, 'GET', '/api/v1/openapi.yaml')).body;
  const documented = [];
  let current = null;
  let inPaths = false;
  for (const line of yaml.split('\n')) {
    if (/^paths:/.test(line)) { inPaths = true; continue; }
    if (inPaths && /^\S/.test(line)) inPaths = false;
    if (!inPaths) continue;
    const p = line.match(/^ {2}(\/[^:]*):\s*$/);
    if (p) { current = p[1]; continue; }
    const m = line.match(/^ {4}(get|post|patch|delete|put):\s*$/);
    if (m && current) documented.push(`${m[1].toUpperCase()} ${current}`);
  }
  assert.deepEqual(documented.sort(), served);
});

test('a session from the default scene: create, list, state, skin, mesh, run, pause, delete', async () => {
  const created = await api(server, 'POST', '/api/v1/sessions', undefined, auth);
  assert.equal(created.status, 201, JSON.stringify(created.body));
  const id = created.body.id;
  assert.equal(created.headers.get('location'), `/api/v1/sessions/${id}`);
  assert.equal(created.body.state, 'paused');
  assert.equal(created.body.sim_time, 0);
  assert.equal(created.body.scene.skin.shape, 'forearm');
  assert.ok((await api(server, 'GET', '/api/v1/sessions')).body.sessions.some((s) => s.id === id));
  const skin = await api(server, 'GET', `/api/v1/sessions/${id}/skin`);
  assert.ok(skin.body.triangle_count > 1000, 'the forearm has a fine mesh');
  const glb = await api(server, 'GET', `/api/v1/sessions/${id}/skin`, undefined, { Accept: 'model/gltf-binary' });
  assert.equal(glb.body.subarray(0, 4).toString(), 'glTF');
  const pb = await api(server, 'GET', `/api/v1/sessions/${id}/skin?encoding=meshopt`, undefined, { Accept: 'application/x-protobuf' });
  assert.equal(pb.type, 'application/x-protobuf');
  assert.ok(pb.body.length < glb.body.length / 3, 'meshopt is far smaller than glTF');
  problem(await api(server, 'GET', `/api/v1/sessions/${id}/skin`, undefined, { Accept: 'text/html' }), 406);

  const run = await api(server, 'POST', `/api/v1/sessions/${id}/run`, { until: 0.2 }, auth);
  assert.equal(run.status, 200, JSON.stringify(run.body));
  const done = await waitFor(async () => {
    const s = (await api(server, 'GET', `/api/v1/sessions/${id}`)).body;
    return s.state === 'paused' && s.sim_time >= 0.2 - 1e-9 ? s : null;
  }, 60000, 'the run to 0.2 s');
  assert.equal(done.frame, 6);
  for (const k of ['frame', 'sim_time', 'wall_time', 'steps', 'dt_min', 'dt_mean', 'particles', 'emitted', 'removed',
    'bled_volume', 'inside_skin', 'density_error_mean', 'density_error_max', 'triangles', 'stages']) {
    assert.ok(k in done.stats, `stats lack ${k}`);
  }
  assert.ok(done.particles > 0, 'the cut bled');
  assert.ok(!('surface' in done.stats.stages), 'no one watched: the surface stage did not run');
  assert.ok(done.wounds[0].rate > 0, 'the wound reports its bleeding rate');
  const mesh = await api(server, 'GET', `/api/v1/sessions/${id}/mesh`);
  assert.ok(mesh.body.triangle_count > 0, 'a mesh is built on demand');
  assert.equal(mesh.body.hardening.length, mesh.body.vertex_count);

  const steps = await api(server, 'POST', `/api/v1/sessions/${id}/run`, { steps: 3 }, auth);
  assert.equal(steps.status, 200);
  await waitFor(async () => (await api(server, 'GET', `/api/v1/sessions/${id}`)).body.state === 'paused', 30000);
  const paused = await api(server, 'POST', `/api/v1/sessions/${id}/pause`, undefined, auth);
  assert.equal(paused.body.state, 'paused');
  assert.equal((await api(server, 'DELETE', `/api/v1/sessions/${id}`, undefined, auth)).status, 204);
  problem(await api(server, 'GET', `/api/v1/sessions/${id}`), 404, /no session/);
});

test('wounds and live parameter changes', async () => {
  const { body: s } = await api(server, 'POST', '/api/v1/sessions', smallScene, auth);
  const wound = await api(server, 'POST', `/api/v1/sessions/${s.id}/wounds`,
    { stroke: [[0.01, 0, -0.005], [0.01, 0, 0.005]], blade: 'scalpel' }, auth);
  assert.equal(wound.status, 201, JSON.stringify(wound.body));
  assert.equal(wound.body.blade, 'scalpel');
  assert.ok(wound.body.path.length >= 2);
  const state = (await api(server, 'GET', `/api/v1/sessions/${s.id}`)).body;
  assert.equal(state.wounds.length, 2);
  problem(await api(server, 'POST', `/api/v1/sessions/${s.id}/wounds`, { stroke: [[0, 0, 0], [0.02, 0.03, 0]] }, auth),
    422, /mm from the skin/, '/stroke/1');
  problem(await api(server, 'POST', `/api/v1/sessions/${s.id}/wounds`, { stroke: [[0, 0, 0], [0, 0, 0.01]], blade: 'sword' }, auth),
    422, undefined, '/blade');

  const patched = await api(server, 'PATCH', `/api/v1/sessions/${s.id}`, { fluid: { viscosity: 0.01 } },
    { ...auth, 'Content-Type': 'application/merge-patch+json' });
  assert.equal(patched.status, 200, JSON.stringify(patched.body));
  assert.equal(patched.body.scene.fluid.viscosity, 0.01);
  problem(await api(server, 'PATCH', `/api/v1/sessions/${s.id}`, { fluid: { spacing: 0.002 } }, auth), 409,
    /cannot change/, '/fluid/spacing');
  problem(await api(server, 'PATCH', `/api/v1/sessions/${s.id}`, { fluid: { viscosity: -1 } }, auth), 422, undefined,
    '/fluid/viscosity');
  problem(await api(server, 'PATCH', `/api/v1/sessions/${s.id}`, { fluid: { stickiness: 1 } }, auth), 422, /unknown/,
    '/fluid/stickiness');
  await api(server, 'DELETE', `/api/v1/sessions/${s.id}`, undefined, auth);
});

test('bad scenes: malformed JSON, unknown key, bad value, stroke off the skin, meshes', async () => {
  const post = (body) => api(server, 'POST', '/api/v1/sessions', body, auth);
  problem(await post('{"skin": '), 400, /not valid JSON/);
  problem(await post('{"time": {"duration": 1e999}}'), 400, /not valid JSON.*overflow/);
  problem(await post({ skin: { shape: 'plane' }, colour: 'red' }), 422, /unknown/, '/colour');
  problem(await post({ fluid: { spacing: -1 } }), 422, undefined, '/fluid/spacing');
  problem(await post({ fluid: { viscosity: 'thick' } }), 422, undefined, '/fluid/viscosity');
  problem(await post({ time: { duration: 1e300 } }), 422, undefined, '/time/duration');
  problem(await post({ skin: { shape: 'plane' }, wounds: [{ stroke: [[0, 0, 0], [0.02, 0.03, 0]] }] }), 422,
    /30 mm from the skin/, '/wounds/0/stroke/1');
  problem(await post({ skin: { mesh: 'missing.obj' } }), 422, /no mesh named/, '/skin/mesh');
  problem(await post({ skin: { mesh: 'broken.obj' } }), 422, undefined, '/skin');
  problem(await post({ skin: { mesh: '../secret.obj' } }), 422, /'\.\.'/, '/skin/mesh');
  problem(await post({ skin: { mesh: '/etc/passwd' } }), 422, /relative/, '/skin/mesh');
  problem(await post({ skin: { mesh: 'link.obj' } }), 422, /outside/, '/skin/mesh');
  problem(await post({ skin: { mesh: 'sub' } }), 422, /no mesh named/, '/skin/mesh');
  problem(await post({ blocks: [{ min: [0, 0, 0], max: [1, 1, 1] }], fluid: { spacing: 0.001 } }), 422,
    /particles/, '/blocks');
  const good = await post({ skin: { mesh: 'patch.obj' }, fluid: { spacing: 0.002 } });
  assert.equal(good.status, 201, JSON.stringify(good.body));
  await api(server, 'DELETE', `/api/v1/sessions/${good.body.id}`, undefined, auth);
  assert.equal((await api(server, 'POST', '/api/v1/scenes/check', { skin: { mesh: 'patch.obj' } })).status, 200);
});

test('uploaded meshes: stored, named, usable; bad ones refused', async () => {
  const obj = 'v -0.05 0 -0.05\nv 0.05 0 -0.05\nv 0.05 0 0.05\nv -0.05 0 0.05\nf 1 3 2\nf 1 4 3\n';
  const up = await api(server, 'POST', '/api/v1/meshes?name=square.obj', obj, { ...auth, 'Content-Type': 'model/obj' });
  assert.equal(up.status, 201, JSON.stringify(up.body));
  assert.match(up.body.name, /^uploads\/[0-9a-f]{8}\.obj$/);
  assert.equal(up.body.triangles, 2);
  const s = await api(server, 'POST', '/api/v1/sessions', { skin: { mesh: up.body.name }, fluid: { spacing: 0.002 } }, auth);
  assert.equal(s.status, 201, JSON.stringify(s.body));
  await api(server, 'DELETE', `/api/v1/sessions/${s.body.id}`, undefined, auth);
  problem(await api(server, 'POST', '/api/v1/meshes?name=x.obj', 'v 0 0 0\nf 1 1 1\n', auth), 422, /cannot be used/);
  problem(await api(server, 'POST', '/api/v1/meshes?name=x.exe', obj, auth), 422, /name the mesh/, '/name');
  problem(await api(server, 'POST', '/api/v1/meshes?name=x.obj', obj), 401);
});

test('tokens: mutating requests need one, reads do not', async () => {
  problem(await api(server, 'POST', '/api/v1/sessions', smallScene), 401, /token/);
  problem(await api(server, 'POST', '/api/v1/sessions', smallScene, { Authorization: 'Bearer wrong' }), 401);
  const del = await api(server, 'DELETE', '/api/v1/sessions/nothing');
  assert.equal(del.status, 401);
  assert.equal(del.headers.get('www-authenticate'), 'Bearer');
  assert.equal((await api(server, 'GET', '/api/v1/sessions')).status, 200);
});

test('limits: body, header, sessions, timeouts, unknown routes and sessions', async () => {
  problem(await api(server, 'POST', '/api/v1/sessions', 'x'.repeat(8192), auth), 413, /exceeds 4096 bytes/);
  problem(await api(server, 'GET', '/healthz', undefined, { 'X-Big': 'y'.repeat(4096) }), 431, /exceeds 2048/);
  problem(await api(server, 'GET', '/api/v1/nothing'), 404, /no route/);
  problem(await api(server, 'GET', '/api/v1/sessions/nobody'), 404, /no session 'nobody'/);
  problem(await api(server, 'POST', '/api/v1/sessions/nobody/run', {}, auth), 404);
  const wrong = await api(server, 'PUT', '/api/v1/sessions', undefined, auth);
  problem(wrong, 405);
  assert.match(wrong.headers.get('allow'), /POST/);
  problem(await api(server, 'POST', '/api/v1/sessions/x/run', undefined, auth), 404);
  // Sessions: the fourth is refused while three exist.
  const ids = [];
  for (let k = 0; k < 3; ++k) ids.push((await api(server, 'POST', '/api/v1/sessions', smallScene, auth)).body.id);
  problem(await api(server, 'POST', '/api/v1/sessions', smallScene, auth), 429, /3 sessions/);
  problem(await api(server, 'POST', `/api/v1/sessions/${ids[0]}/run`, { until: 'soon' }, auth), 422, undefined, '/until');
  problem(await api(server, 'POST', `/api/v1/sessions/${ids[0]}/run`, { until: 1, steps: 2 }, auth), 422);
  problem(await api(server, 'POST', `/api/v1/sessions/${ids[0]}/run`, { sprint: 1 }, auth), 422, /unknown/, '/sprint');
  for (const id of ids) await api(server, 'DELETE', `/api/v1/sessions/${id}`, undefined, auth);
  // A header that never ends, and a body that never comes: 408 after the 1 s timeouts.
  const slow = async (text) => new Promise((resolve) => {
    const sock = net.connect(new URL(server.url).port, '127.0.0.1', () => sock.write(text));
    let got = '';
    sock.on('data', (d) => { got += d; });
    sock.on('close', () => resolve(got));
  });
  assert.match(await slow('GET /healthz HTTP/1.1\r\nHost: x\r\n'), /^HTTP\/1\.1 408/);
  assert.match(await slow('POST /api/v1/sessions HTTP/1.1\r\nHost: x\r\nContent-Length: 100\r\n\r\n{'), /^HTTP\/1\.1 408/);
  assert.match(await slow('NOT HTTP AT ALL\r\n\r\n'), /^HTTP\/1\.1 400/);
  assert.equal((await api(server, 'GET', '/healthz')).status, 200, 'still serving');
});

test('static files: the viewer folder only, with MIME types', async () => {
  const readme = await api(server, 'GET', '/README.md');
  assert.equal(readme.status, 200);
  assert.match(readme.type, /text\/markdown/);
  problem(await api(server, 'GET', '/%2e%2e/CMakeLists.txt'), 404);
  problem(await api(server, 'GET', '/../CMakeLists.txt'), 404);
  problem(await api(server, 'GET', '/node_modules/../../CMakeLists.txt'), 404);
  problem(await api(server, 'GET', '/.hidden'), 404);
  // Raw requests, past any client-side normalisation of the path.
  for (const target of ['/../CMakeLists.txt', '/%2e%2e/CMakeLists.txt', '/..%2fCMakeLists.txt', '//etc/passwd']) {
    const got = await new Promise((resolve) => {
      const sock = net.connect(new URL(server.url).port, '127.0.0.1',
        () => sock.write(`GET ${target} HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n`));
      let text = '';
      sock.on('data', (d) => { text += d; });
      sock.on('close', () => resolve(text));
    });
    assert.match(got, /^HTTP\/1\.1 404/, target);
    assert.doesNotMatch(got, /cmake_minimum_required|root:/, target);
  }
});

test('the server and its sessions survived all of the above', async () => {
  assert.equal(server.proc.exitCode, null);
  assert.equal((await api(server, 'GET', '/healthz')).status, 200);
  assert.ok(server.log.some((l) => { try { return JSON.parse(l).route === '/api/v1/sessions'; } catch { return false; } }),
    'one JSON log line per request');
});

test('connections over the limit get a 503; idle connections are closed', async () => {
  const small = await startServer(['--max-connections', '2', '--idle-timeout', '1', '--header-timeout', '5',
    '--cors', 'http://viewer.example']);
  try {
    const port = new URL(small.url).port;
    const open = () => new Promise((resolve) => { const s = net.connect(port, '127.0.0.1', () => resolve(s)); });
    const a = await open(), b = await open();
    await new Promise((r) => setTimeout(r, 100));
    const third = await new Promise((resolve) => {
      const s = net.connect(port, '127.0.0.1');
      let text = '';
      s.on('data', (d) => { text += d; });
      s.on('close', () => resolve(text));
    });
    assert.match(third, /^HTTP\/1\.1 503/);
    assert.match(third, /too many connections/);
    a.destroy();
    b.destroy();
    // The server notices the two closes; then there is room again.
    const healthy = () => new Promise((resolve) => {
      const s = net.connect(port, '127.0.0.1', () => s.write('GET /healthz HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n'));
      let text = '';
      s.on('data', (d) => { text += d; });
      s.on('close', () => resolve(/^HTTP\/1\.1 200/.test(text)));
    });
    await waitFor(healthy, 5000, 'room for a connection');
    // A kept-alive connection that goes quiet is answered, then closed after the idle timeout (1 s).
    const c = await open();
    c.write('GET /healthz HTTP/1.1\r\nHost: x\r\n\r\n');
    const t0 = Date.now();
    let answer = '';
    await new Promise((resolve) => c.on('close', resolve).on('data', (d) => { answer += d; }));
    const idle = Date.now() - t0;
    assert.match(answer, /^HTTP\/1\.1 200/);
    assert.ok(idle > 700 && idle < 4000, `closed after ${idle} ms, the idle timeout is 1 s`);
    // CORS for the one origin given.
    const pre = await fetch(new URL('/api/v1/sessions', small.url), { method: 'OPTIONS' });
    assert.equal(pre.status, 204);
    assert.equal(pre.headers.get('access-control-allow-origin'), 'http://viewer.example');
    assert.equal((await fetch(new URL('/healthz', small.url))).headers.get('access-control-allow-origin'),
      'http://viewer.example');
  } finally {
    await stopServer(small);
  }
});
