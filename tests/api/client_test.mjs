// bleedsim submit, cut and sessions against the real server: the files match a local run, bad
// input exits 2 with the server's detail, a dead server exits 1 quickly, and a server killed in
// the middle of a submit is rejoined once it is back.
import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import { spawn, spawnSync } from 'node:child_process';
import { existsSync, readFileSync, readdirSync, writeFileSync } from 'node:fs';
import net from 'node:net';
import path from 'node:path';
import { api, smallScene, startServer, stopServer, tempDir, waitFor } from './lib.mjs';

const cli = process.env.BLEEDSIM_CLI;
if (!cli) throw new Error('set BLEEDSIM_CLI to the bleedsim binary');
const token = 'sesame';
let server, dir;

// An explicit (tait) scene on one thread steps the same on the server and here, bit for bit.
const scene = { ...smallScene, fluid: { spacing: 0.001 }, time: { duration: 0.5 } };

function bleedsim(args, env = {}) {
  const t0 = Date.now();
  const r = spawnSync(cli, args, { encoding: 'utf8', env: { ...process.env, ...env }, timeout: 120000 });
  return { code: r.status, stdout: r.stdout, stderr: r.stderr, seconds: (Date.now() - t0) / 1000 };
}
const lines = (file) => readFileSync(file, 'utf8').trim().split('\n').map((l) => JSON.parse(l));

before(async () => {
  dir = tempDir();
  writeFileSync(path.join(dir, 'scene.json'), JSON.stringify(scene));
  server = await startServer(['--token', token, '--threads', '1', '--data-dir', tempDir()]);
});
after(async () => stopServer(server));

test('submit writes the frames and stats a local run writes', () => {
  const out = path.join(dir, 'submitted'), local = path.join(dir, 'local');
  const s = bleedsim(['submit', path.join(dir, 'scene.json'), '--server', server.url, '--out', out, '--particles',
    '--token', token]);
  assert.equal(s.code, 0, s.stderr);
  assert.match(s.stdout, /wrote 15 frames/);
  const r = bleedsim(['run', path.join(dir, 'scene.json'), '--out', local, '--particles', '--format', 'ply', '--threads', '1']);
  assert.equal(r.code, 0, r.stderr);
  const a = lines(path.join(out, 'stats.jsonl')), b = lines(path.join(local, 'stats.jsonl'));
  assert.equal(a.length, 15);
  assert.equal(a.length, b.length);
  for (let k = 0; k < a.length; ++k) {
    assert.equal(a[k].frame, b[k].frame);
    assert.equal(a[k].sim_time, b[k].sim_time);
    assert.equal(a[k].particles, b[k].particles, `particles of frame ${k + 1}`);
    assert.equal(a[k].bled_volume, b[k].bled_volume);
  }
  assert.ok(a.at(-1).particles > 0);
  for (const name of ['frame_0015.ply', 'particles_0000.ply', 'particles_0015.ply', 'wounds.json']) {
    assert.ok(existsSync(path.join(out, name)), name);
  }
  assert.deepEqual(readFileSync(path.join(out, 'particles_0015.ply')), readFileSync(path.join(local, 'particles_0015.ply')),
    'the same particles, bit for bit');
  assert.deepEqual(readFileSync(path.join(out, 'frame_0015.ply')), readFileSync(path.join(local, 'frame_0015.ply')),
    'the same surface, bit for bit');
});

test('submit with the token from BLEEDSIM_TOKEN, meshopt on the wire, glTF files, --json', () => {
  const out = path.join(dir, 'glb');
  const s = bleedsim(['submit', path.join(dir, 'scene.json'), '--server', server.url, '--out', out, '--format', 'glb',
    '--encoding', 'meshopt', '--duration', '0.2', '--json'], { BLEEDSIM_TOKEN: token });
  assert.equal(s.code, 0, s.stderr);
  const summary = JSON.parse(s.stdout);
  assert.equal(summary.frames, 6);
  assert.equal(readFileSync(path.join(out, 'frame_0006.glb')).subarray(0, 4).toString(), 'glTF');
});

test('cut adds a wound and prints it; sessions lists, shows and deletes', async () => {
  const id = (await api(server, 'POST', '/api/v1/sessions', scene, { Authorization: `Bearer ${token}` })).body.id;
  const c = bleedsim(['cut', '--server', server.url, '--session', id, '--blade', 'scalpel', '--stroke',
    '0.01,0,-0.005;0.01,0,0.005', '--token', token, '--json']);
  assert.equal(c.code, 0, c.stderr);
  const wound = JSON.parse(c.stdout);
  assert.equal(wound.blade, 'scalpel');
  assert.equal((await api(server, 'GET', `/api/v1/sessions/${id}`)).body.wounds.length, 2);
  const human = bleedsim(['cut', '--server', server.url, '--session', id, '--stroke', '-0.01,0,-0.005;-0.01,0,0.005',
    '--token', token]);
  assert.equal(human.code, 0, human.stderr);
  assert.match(human.stdout, /^wound 2 on session/);
  const list = bleedsim(['sessions', '--server', server.url, '--json']);
  assert.ok(JSON.parse(list.stdout).sessions.some((s) => s.id === id));
  assert.match(bleedsim(['sessions', 'list', '--server', server.url]).stdout, new RegExp(id));
  assert.equal(JSON.parse(bleedsim(['sessions', 'show', id, '--server', server.url, '--json']).stdout).wounds.length, 3);
  const del = bleedsim(['sessions', 'delete', id, '--server', server.url, '--token', token]);
  assert.equal(del.code, 0, del.stderr);
  const gone = bleedsim(['sessions', 'show', id, '--server', server.url]);
  assert.equal(gone.code, 2);
  assert.match(gone.stderr, /404: no session/);
});

test('bad input exits 2 with the server\'s detail', async () => {
  const id = (await api(server, 'POST', '/api/v1/sessions', scene, { Authorization: `Bearer ${token}` })).body.id;
  const off = bleedsim(['cut', '--server', server.url, '--session', id, '--stroke', '0,0,0;0.02,0.03,0', '--token', token]);
  assert.equal(off.code, 2);
  assert.match(off.stderr, /422: \/stroke\/1: this point is \d+ mm from the skin.*\(at \/stroke\/1\)/);
  const wrong = bleedsim(['submit', path.join(dir, 'scene.json'), '--server', server.url, '--out', path.join(dir, 'x'),
    '--token', 'wrong']);
  assert.equal(wrong.code, 2);
  assert.match(wrong.stderr, /401: .*token/);
  writeFileSync(path.join(dir, 'typo.json'), JSON.stringify({ ...scene, colour: 'red' }));
  const typo = bleedsim(['submit', path.join(dir, 'typo.json'), '--server', server.url, '--out', path.join(dir, 'y'),
    '--token', token]);
  assert.equal(typo.code, 2);
  assert.match(typo.stderr, /unknown.*\(at \/colour\)/);
  assert.equal(bleedsim(['cut', '--server', server.url, '--session', id, '--stroke', '0,0']).code, 2);
  assert.equal(bleedsim(['sessions', 'show', '--server', server.url]).code, 2);
  assert.equal(bleedsim(['sessions', '--server', 'ftp://nowhere']).code, 2);
});

test('a dead server exits 1 with a message within 10 s, also one that never answers', async () => {
  const refused = bleedsim(['sessions', '--server', 'http://127.0.0.1:9']);
  assert.equal(refused.code, 1);
  assert.match(refused.stderr, /cannot reach/);
  assert.ok(refused.seconds < 10);
  const silent = net.createServer(() => {}).listen(0, '127.0.0.1');
  await new Promise((r) => silent.on('listening', r));
  const port = silent.address().port;
  const r = await new Promise((resolve) => {
    const t0 = Date.now();
    const p = spawn(cli, ['submit', path.join(dir, 'scene.json'), '--server', `http://127.0.0.1:${port}`, '--out',
      path.join(dir, 'z')]);
    let err = '';
    p.stderr.on('data', (d) => { err += d; });
    p.on('exit', (code) => resolve({ code, err, seconds: (Date.now() - t0) / 1000 }));
  });
  silent.close();
  assert.equal(r.code, 1);
  assert.match(r.err, /no answer within 10/);
  assert.ok(r.seconds < 12, `took ${r.seconds} s`);
});

test('the server killed in the middle of a submit: submit rejoins and finishes', async () => {
  const data = tempDir();
  let srv = await startServer(['--data-dir', data, '--threads', '1', '--checkpoint-every', '0.2']);
  const port = new URL(srv.url).port;
  const out = path.join(dir, 'resumed');
  writeFileSync(path.join(dir, 'long.json'), JSON.stringify({ ...scene, time: { duration: 3 } }));
  const done = new Promise((resolve) => {
    const p = spawn(cli, ['submit', path.join(dir, 'long.json'), '--server', srv.url, '--out', out]);
    let err = '';
    p.stderr.on('data', (d) => { err += d; });
    p.on('exit', (code) => resolve({ code, err }));
  });
  await waitFor(() => existsSync(path.join(out, 'frame_0020.ply')), 60000, 'twenty frames');
  srv.proc.kill('SIGKILL');
  await srv.exited;
  await new Promise((r) => setTimeout(r, 1500));
  srv = await startServer(['--data-dir', data, '--threads', '1', '--port', port]);
  const r = await done;
  await stopServer(srv);
  assert.equal(r.code, 0, r.err);
  assert.match(r.err, /reconnecting/);
  const frames = lines(path.join(out, 'stats.jsonl')).map((l) => l.frame);
  assert.deepEqual(frames, Array.from({ length: 90 }, (_, k) => k + 1), 'every frame once, in order');
  assert.equal(readdirSync(out).filter((f) => f.startsWith('frame_')).length, 90);
});
