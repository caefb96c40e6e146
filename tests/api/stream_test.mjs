// The WebSocket stream: frames in both encodings, control over the socket, slow readers that
// skip frames without growing the server, and many sessions with many viewers at once.
import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import { readFileSync } from 'node:fs';
import { api, openStream, rssKiB, smallScene, startServer, stopServer, waitFor, wire } from './lib.mjs';

let server;
before(async () => { server = await startServer(['--max-sessions', '16']); });
after(async () => stopServer(server));

async function session(scene = smallScene) {
  const res = await api(server, 'POST', '/api/v1/sessions', scene);
  assert.equal(res.status, 201, JSON.stringify(res.body));
  return res.body.id;
}

function checkMesh(mesh) {
  assert.equal(mesh.positions.length, 3 * mesh.vertexCount);
  assert.equal(mesh.normals.length, 3 * mesh.vertexCount);
  assert.equal(mesh.hardening.length, mesh.vertexCount);
  assert.equal(mesh.indices.length, mesh.indexCount);
  for (const i of mesh.indices) assert.ok(i < mesh.vertexCount, 'indices address vertices');
  for (let i = 0; i < mesh.vertexCount; ++i) {
    const n = Math.hypot(mesh.normals[3 * i], mesh.normals[3 * i + 1], mesh.normals[3 * i + 2]);
    assert.ok(Math.abs(n - 1) < 0.02, `unit normals (${n})`);
  }
  for (const h of mesh.hardening) assert.ok(h >= 0 && h <= 1);
  for (const x of mesh.positions) assert.ok(Math.abs(x) < 0.2, 'positions near the skin');
}

test('frames decode in both encodings and describe the same surface', async () => {
  const id = await session();
  const raw = openStream(server, id, { encoding: 'raw' });
  const opt = openStream(server, id, { encoding: 'meshopt' });
  await Promise.all([raw.opened, opt.opened]);
  await Promise.all([raw.until((s) => s.states.length > 0, 5000, 'state'), opt.until((s) => s.states.length > 0, 5000, 'state')]);
  assert.equal(raw.states[0].id, id);
  assert.match(raw.ws.extensions, /permessage-deflate/, 'the server accepted permessage-deflate');
  raw.send({ run: { until: 0.5 } });
  const last = (s) => s.frames.length && s.frames[s.frames.length - 1].simTime >= 0.5 - 1e-9;
  await Promise.all([raw.until(last, 60000, 'raw frames'), opt.until(last, 60000, 'meshopt frames')]);
  const a = raw.frames.at(-1), b = opt.frames.at(-1);
  assert.equal(a.seq, b.seq);
  assert.equal(a.seq, 15);
  assert.equal(a.mesh.encoding, 'raw');
  assert.equal(b.mesh.encoding, 'meshopt');
  assert.ok(a.mesh.indexCount > 0, 'the blood has a surface');
  checkMesh(a.mesh);
  checkMesh(b.mesh);
  assert.equal(a.mesh.indexCount, b.mesh.indexCount);
  // Same bounding box within the quantisation: a sixth of the 0.5 mm voxel, so at most 42 µm off.
  const box = (m) => { const lo = [1, 1, 1], hi = [-1, -1, -1];
    for (let i = 0; i < m.vertexCount; ++i) for (let c = 0; c < 3; ++c) {
      lo[c] = Math.min(lo[c], m.positions[3 * i + c]); hi[c] = Math.max(hi[c], m.positions[3 * i + c]); }
    return [...lo, ...hi]; };
  box(a.mesh).forEach((v, k) => assert.ok(Math.abs(v - box(b.mesh)[k]) <= 0.0005 / 12 + 1e-6, `same bounds (${v} vs ${box(b.mesh)[k]})`));
  assert.equal(a.stats.particles, b.stats.particles);
  assert.equal(a.stats.triangles * 3, a.mesh.indexCount);
  assert.ok(a.stats.stages.some((st) => st.name === 'surface'), 'the surface stage ran while watched');
  assert.ok(b.bytes < a.bytes / 2.5, `meshopt frames are smaller (${b.bytes} vs ${a.bytes} bytes)`);
  // Frames increase; the final state says paused.
  for (let k = 1; k < raw.frames.length; ++k) assert.ok(raw.frames[k].seq > raw.frames[k - 1].seq);
  await raw.until((s) => s.states.at(-1).state === 'paused', 10000, 'paused state');
  raw.ws.close();
  opt.ws.close();
});

test('control over the socket: wound, patch, pause, and problems for bad commands', async () => {
  const id = await session();
  const s = openStream(server, id);
  await s.opened;
  s.send({ wound: { stroke: [[0.01, 0, -0.004], [0.01, 0, 0.004]], blade: 'razor' } });
  await s.until((st) => st.states.some((x) => x.wounds.length === 2), 10000, 'the wound');
  s.send({ wound: { stroke: [[0, 0, 0], [0.02, 0.03, 0]] } });
  await s.until((st) => st.problems.some((p) => p.status === 422 && /\/stroke\/1/.test(p.detail)), 10000, 'a 422');
  s.send({ patch: { fluid: { surface_tension: 0.04 } } });
  await s.until((st) => st.states.some((x) => x.scene.fluid.surface_tension === 0.04), 10000, 'the patch');
  s.send({ patch: { fluid: { rest_density: 1000 } } });
  await s.until((st) => st.problems.some((p) => p.status === 409 && /rest_density/.test(p.detail)), 10000, 'a 409');
  s.ws.send(wire.encodeClientMessage({ patch: { fluid: { viscosity: 1 } } }).slice(0, 0));
  s.ws.send(Buffer.from('\x22\x0e\x0a\x0c{"a": 1e999}', 'latin1'));
  await s.until((st) => st.problems.some((p) => p.status === 400 && /overflow/.test(p.detail)), 10000, 'a 400 for a huge number');
  s.ws.send(Buffer.from([0xff, 0xff, 0xff]));
  await s.until((st) => st.problems.some((p) => p.status === 400), 10000, 'a 400 for garbage');
  s.send({ run: { until: 10 } });
  await s.until((st) => st.frames.length >= 3, 30000, 'frames');
  s.send({ pause: {} });
  await s.until((st) => st.states.at(-1).state === 'paused', 10000, 'paused');
  const t = (await api(server, 'GET', `/api/v1/sessions/${id}`)).body.sim_time;
  assert.ok(t < 10);
  await new Promise((r) => setTimeout(r, 300));
  assert.equal((await api(server, 'GET', `/api/v1/sessions/${id}`)).body.sim_time, t, 'paused stays paused');
  // Deleting the session closes its streams.
  await api(server, 'DELETE', `/api/v1/sessions/${id}`);
  assert.equal(await s.closed, 1000);
  assert.ok(s.problems.some((p) => p.status === 410));
});

// A running session of the small scene in raw frames, watched by a reader that never reads and
// by one that does.
async function stalledAndLive() {
  const id = await session({ ...smallScene, time: { duration: 100 } });
  const stalled = openStream(server, id, { encoding: 'raw', paused: true, deflate: false });
  const live = openStream(server, id, { encoding: 'raw' });
  await Promise.all([stalled.opened, live.opened]);
  await api(server, 'POST', `/api/v1/sessions/${id}/run`, { until: 100 });
  return { id, stalled, live };
}

test('a reader that stops reading skips frames and does not grow the server', async (t) => {
  const { id, stalled, live } = await stalledAndLive();
  await live.until((s) => s.frames.length >= 20, 60000, 'warm-up frames');
  const before = rssKiB(server.proc.pid);
  await live.until((s) => s.frames.length >= 400, 120000, 'frames while one reader is stalled');
  const after = rssKiB(server.proc.pid);
  const metrics = (await api(server, 'GET', '/metrics')).body;
  const dropped = Number(metrics.match(/^bleedsim_frames_dropped_total (\d+)$/m)[1]);
  // Loopback buffers hold some frames; past them, nearly every frame is skipped.
  assert.ok(dropped > 200, `the stalled reader skipped frames (${dropped} of 400)`);
  assert.ok(after - before < 30 * 1024, `server memory grew by ${after - before} KiB`);
  t.diagnostic(`stalled reader: ${dropped} frames skipped, server RSS ${before} -> ${after} KiB`);
  // The live reader kept getting fresh frames, in order.
  for (let k = 1; k < live.frames.length; ++k) assert.ok(live.frames[k].seq > live.frames[k - 1].seq);
  await api(server, 'DELETE', `/api/v1/sessions/${id}`);
  stalled.ws.terminate();
  live.ws.close();
});

test('a reader that falls behind is sent little stale data before a deletion\'s 410', async (t) => {
  // What the server sent the stalled reader sits in the loopback buffers; past them, frames are
  // skipped at the server.
  const { id, stalled, live } = await stalledAndLive();
  // Well inside the server's 60 s idle timeout, which would drop the stalled reader.
  await live.until((s) => s.frames.length >= 90, 40000, 'frames while one reader is stalled');
  const frameBytes = live.bytes / live.frames.length;
  await api(server, 'DELETE', `/api/v1/sessions/${id}`);
  stalled.ws.resume();
  await stalled.until((s) => s.problems.some((p) => p.status === 410), 15000, 'the 410 at the stalled reader');
  const stale = stalled.bytes;
  const sysctl = (f) => readFileSync(`/proc/sys/net/ipv4/${f}`, 'utf8').trim().replace(/\s+/g, ' ');
  const buffers = ['tcp_rmem', 'tcp_wmem'].map((f) => `${f} ${sysctl(f)}`);
  t.diagnostic(`before the 410: ${stalled.frames.length} frames, ${(stale / 1024).toFixed(0)} KiB ` +
    `(frames of about ${(frameBytes / 1024).toFixed(0)} KiB; ${buffers.join(', ')})`);
  // Without a cap the kernel grows the send buffer to megabytes of frames seconds old.
  assert.ok(stale < 1024 * 1024, `${(stale / 1024).toFixed(0)} KiB of stale frames came before the 410`);
  assert.equal(await stalled.closed, 1000);
  live.ws.close();
});

test('8 sessions with 4 viewers each run together', async () => {
  const ids = [];
  for (let k = 0; k < 8; ++k) ids.push(await session({ ...smallScene, time: { duration: 0.5 } }));
  const streams = [];
  for (const id of ids) for (let v = 0; v < 4; ++v) streams.push(openStream(server, id, { encoding: v % 2 ? 'raw' : 'meshopt' }));
  await Promise.all(streams.map((s) => s.opened));
  await Promise.all(ids.map((id) => api(server, 'POST', `/api/v1/sessions/${id}/run`, {})));
  await Promise.all(streams.map((s) => s.until((st) => st.frames.length && st.frames.at(-1).simTime >= 0.5 - 1e-9, 120000, 'all frames')));
  for (const s of streams) {
    assert.equal(s.frames.at(-1).seq, 15);
    assert.ok(s.frames.at(-1).mesh.indexCount > 0);
  }
  for (const id of ids) {
    const st = (await api(server, 'GET', `/api/v1/sessions/${id}`)).body;
    assert.equal(st.state, 'paused');
    assert.ok(Math.abs(st.sim_time - 0.5) < 1e-9);
    assert.equal(st.viewers, 4);
  }
  for (const s of streams) s.ws.close();
  for (const id of ids) await api(server, 'DELETE', `/api/v1/sessions/${id}`);
});
