// Helpers for the API tests: start the real bleedsim-server on a free loopback port, talk to it
// over HTTP (fetch) and WebSocket (npm ws), decode its protobuf messages with the viewer's module.
import { spawn } from 'node:child_process';
import { createRequire } from 'node:module';
import { readFileSync, mkdtempSync } from 'node:fs';
import { tmpdir } from 'node:os';
import path from 'node:path';
import { fileURLToPath } from 'node:url';

export const root = path.resolve(path.dirname(fileURLToPath(import.meta.url)), '../..');
const require = createRequire(path.join(root, 'web_viewer/package.json'));
export const WebSocket = require('ws');
const protobuf = require('protobufjs');
const { MeshoptDecoder } = require('meshoptimizer');
const { createWire } = await import(path.join(root, 'web_viewer/src/wire.js'));
await MeshoptDecoder.ready;
export const wire = createWire(protobuf, readFileSync(path.join(root, 'proto/bleedsim.proto'), 'utf8'), MeshoptDecoder);

export const serverBin = process.env.BLEEDSIM_SERVER;
if (!serverBin) throw new Error('set BLEEDSIM_SERVER to the bleedsim-server binary');

/** A small, fast scene: a tilted plane with an arterial knife cut and a blood surface. */
export const smallScene = {
  skin: { shape: 'plane', size: [0.08, 0.08], transform: { rotate_deg: [0, 0, -30] } },
  fluid: { spacing: 0.001, pressure: 'dfsph' },
  wounds: [{ stroke: [[0, 0, -0.008], [0, 0, 0.008]], blade: 'knife', bleeding: 'arterial' }],
  surface: {},
  time: { duration: 1.0 },
};

export function tempDir(prefix = 'bleedsim-api-') {
  return mkdtempSync(path.join(tmpdir(), prefix));
}

/** Starts the server; resolves when it listens. `args` are extra flags. */
export async function startServer(args = [], env = {}) {
  const port = args.includes('--port') ? [] : ['--port', '0'];
  const proc = spawn(serverBin, [...port, ...args], { env: { ...process.env, ...env }, stdio: ['ignore', 'pipe', 'pipe'] });
  const log = [];
  proc.stderr.setEncoding('utf8');
  proc.stderr.on('data', (d) => log.push(...d.split('\n').filter(Boolean)));
  let out = '';
  proc.stdout.setEncoding('utf8');
  const url = await new Promise((resolve, reject) => {
    const timer = setTimeout(() => reject(new Error('server did not start: ' + out + log.join('\n'))), 20000);
    proc.stdout.on('data', (d) => {
      out += d;
      const m = out.match(/listening on (http:\/\/[^ ]+\/)/);
      if (m) { clearTimeout(timer); resolve(m[1]); }
    });
    proc.on('exit', (code) => { clearTimeout(timer); reject(new Error(`server exited ${code}: ${out}${log.join('\n')}`)); });
  });
  const exited = new Promise((resolve) => proc.on('exit', (code, signal) => resolve({ code, signal })));
  return { proc, url, log, exited, stdout: () => out };
}

export async function stopServer(server) {
  if (server.proc.exitCode !== null || server.proc.signalCode !== null) return;
  server.proc.kill('SIGKILL');
  await server.exited;
}

/** fetch with JSON in and out: resolves {status, headers, body (parsed JSON or text)}. */
export async function api(server, method, route, body, headers = {}) {
  const init = { method, headers: { ...headers } };
  if (body !== undefined) {
    init.body = typeof body === 'string' || body instanceof Uint8Array ? body : JSON.stringify(body);
    if (!init.headers['Content-Type']) init.headers['Content-Type'] = 'application/json';
  }
  const res = await fetch(new URL(route, server.url), init);
  const type = res.headers.get('content-type') || '';
  const raw = Buffer.from(await res.arrayBuffer());
  let parsed = raw;
  if (type.includes('json')) parsed = raw.length ? JSON.parse(raw.toString('utf8')) : null;
  else if (type.startsWith('text') || type.includes('yaml')) parsed = raw.toString('utf8');
  return { status: res.status, headers: res.headers, type, body: parsed };
}

/** Opens a session's stream; collects decoded messages. */
export function openStream(server, id, { encoding = 'meshopt', token, paused = false, deflate = true } = {}) {
  const q = new URLSearchParams({ encoding });
  if (token) q.set('access_token', token);
  const ws = new WebSocket(`${server.url.replace('http', 'ws')}api/v1/sessions/${id}/stream?${q}`, { perMessageDeflate: deflate });
  const stream = { ws, frames: [], problems: [], states: [], bytes: 0, waiters: [] };
  ws.binaryType = 'nodebuffer';
  ws.on('message', (data) => {
    const m = wire.decodeServerMessage(data);
    stream.bytes += data.length;
    if (m.kind === 'frame') stream.frames.push(m);
    else if (m.kind === 'problem') stream.problems.push(m);
    else stream.states.push(m.state);
    stream.waiters = stream.waiters.filter((w) => !w(stream));
  });
  if (paused) ws.on('open', () => ws.pause());
  stream.opened = new Promise((resolve, reject) => { ws.on('open', resolve); ws.on('error', reject); });
  stream.closed = new Promise((resolve) => ws.on('close', (code) => resolve(code)));
  /** Resolves when pred(stream) holds (checked on every message), rejects after `ms`. */
  stream.until = (pred, ms = 20000, what = 'condition') => new Promise((resolve, reject) => {
    if (pred(stream)) return resolve(stream);
    const timer = setTimeout(() => reject(new Error(`timed out waiting for ${what}`)), ms);
    stream.waiters.push((s) => { if (pred(s)) { clearTimeout(timer); resolve(s); return true; } return false; });
  });
  stream.send = (command) => ws.send(wire.encodeClientMessage(command));
  return stream;
}

export async function waitFor(pred, ms = 20000, what = 'condition') {
  const t0 = Date.now();
  for (;;) {
    const v = await pred();
    if (v) return v;
    if (Date.now() - t0 > ms) throw new Error(`timed out waiting for ${what}`);
    await new Promise((r) => setTimeout(r, 50));
  }
}

export function rssKiB(pid) {
  const status = readFileSync(`/proc/${pid}/status`, 'utf8');
  return Number(status.match(/VmRSS:\s+(\d+)/)[1]);
}
