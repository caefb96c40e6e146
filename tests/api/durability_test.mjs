// Checkpoints: kill -9 and restart restores every session, paused, where it was; SIGTERM drains
// within 10 s with exit 0; a corrupt checkpoint is reported and skipped.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { readdirSync, writeFileSync, readFileSync } from 'node:fs';
import path from 'node:path';
import { api, openStream, smallScene, startServer, stopServer, tempDir, waitFor } from './lib.mjs';

async function runTo(server, id, t) {
  await api(server, 'POST', `/api/v1/sessions/${id}/run`, { until: t });
  return waitFor(async () => {
    const s = (await api(server, 'GET', `/api/v1/sessions/${id}`)).body;
    return s.state === 'paused' && s.sim_time >= t - 1e-9 ? s : null;
  }, 60000, `run to ${t}`);
}

test('kill -9, restart: the sessions come back paused at their last checkpoint', async () => {
  const data = tempDir();
  let server = await startServer(['--data-dir', data]);
  const a = (await api(server, 'POST', '/api/v1/sessions', smallScene)).body.id;
  const b = (await api(server, 'POST', '/api/v1/sessions', smallScene)).body.id;
  await api(server, 'POST', `/api/v1/sessions/${b}/wounds`, { stroke: [[0.01, 0, -0.004], [0.01, 0, 0.004]] });
  await api(server, 'PATCH', `/api/v1/sessions/${b}`, { fluid: { viscosity: 0.005 } });
  const sa = await runTo(server, a, 0.3);
  const sb = await runTo(server, b, 0.2);
  server.proc.kill('SIGKILL');
  await server.exited;

  server = await startServer(['--data-dir', data]);
  assert.match(server.stdout(), /2 sessions restored/);
  const ra = (await api(server, 'GET', `/api/v1/sessions/${a}`)).body;
  const rb = (await api(server, 'GET', `/api/v1/sessions/${b}`)).body;
  assert.equal(ra.state, 'paused');
  assert.equal(ra.sim_time, sa.sim_time);
  assert.equal(ra.particles, sa.particles);
  assert.equal(ra.frame, sa.frame);
  assert.equal(rb.sim_time, sb.sim_time);
  assert.equal(rb.wounds.length, 2, 'the wound added live came back');
  assert.equal(rb.scene.fluid.viscosity, 0.005, 'the patched value came back');
  assert.ok(Math.abs(rb.wounds[1].bled_volume - sb.wounds[1].bled_volume) < 1e-15, 'the wound model came back');
  // It runs on from there.
  const on = await runTo(server, a, 0.4);
  assert.ok(on.frame > sa.frame);
  await stopServer(server);
});

test('SIGTERM drains: checkpoints, closes streams, exits 0 within 10 s', async (t) => {
  const data = tempDir();
  const server = await startServer(['--data-dir', data]);
  const id = (await api(server, 'POST', '/api/v1/sessions', { ...smallScene, time: { duration: 100 } })).body.id;
  const s = openStream(server, id);
  await s.opened;
  await api(server, 'POST', `/api/v1/sessions/${id}/run`, { until: 100 });
  await s.until((st) => st.frames.length >= 5, 60000, 'frames');
  const t0 = Date.now();
  server.proc.kill('SIGTERM');
  const { code } = await server.exited;
  const took = Date.now() - t0;
  assert.equal(code, 0);
  assert.ok(took < 10000, `drained in ${took} ms`);
  t.diagnostic(`drained in ${took} ms`);
  assert.equal(await s.closed, 1001, 'the stream was told the server is going away');
  const again = await startServer(['--data-dir', data]);
  const st = (await api(again, 'GET', `/api/v1/sessions/${id}`)).body;
  assert.equal(st.state, 'paused');
  assert.ok(st.sim_time >= s.frames.at(-1).simTime - 1e-9, 'the checkpoint on shutdown is at the last frame or later');
  await stopServer(again);
});

test('a corrupt checkpoint is reported and skipped, the others load', async () => {
  const data = tempDir();
  let server = await startServer(['--data-dir', data]);
  const good = (await api(server, 'POST', '/api/v1/sessions', smallScene)).body.id;
  const bad = (await api(server, 'POST', '/api/v1/sessions', smallScene)).body.id;
  await stopServer(server);
  const file = path.join(data, 'sessions', `${bad}.ckpt`);
  const bytes = readFileSync(file);
  bytes[bytes.length - 100] ^= 0xff;
  writeFileSync(file, bytes);
  writeFileSync(path.join(data, 'sessions', 'junk.ckpt'), 'not a checkpoint');
  server = await startServer(['--data-dir', data]);
  assert.match(server.stdout(), /1 sessions restored/);
  assert.equal((await api(server, 'GET', `/api/v1/sessions/${good}`)).status, 200);
  assert.equal((await api(server, 'GET', `/api/v1/sessions/${bad}`)).status, 404);
  await waitFor(() => server.log.filter((l) => /checkpoint_skipped/.test(l)).length === 2, 5000, 'two skip reports');
  assert.ok(server.log.some((l) => /checksum mismatch/.test(l)));
  assert.match((await api(server, 'GET', '/metrics')).body, /^bleedsim_checkpoints_skipped_total 2$/m);
  assert.ok(readdirSync(path.join(data, 'sessions')).length >= 2, 'skipped files are left for a person to look at');
  await stopServer(server);
});
