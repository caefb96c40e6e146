// Frame decoding of web_viewer/src/wire.js: messages made here with protobufjs and
// meshoptimizer's encoder (the codecs the server uses), decoded back.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { readFileSync } from 'node:fs';
import protobuf from 'protobufjs';
import { MeshoptDecoder, MeshoptEncoder } from 'meshoptimizer';
import { createWire } from '../src/wire.js';
import { paint } from '../src/palette.js';

const protoText = readFileSync(new URL('../../proto/bleedsim.proto', import.meta.url), 'utf8');
await MeshoptDecoder.ready;
await MeshoptEncoder.ready;
const wire = createWire(protobuf, protoText, MeshoptDecoder);
const root = protobuf.parse(protoText, { keepCase: true }).root;
const ServerMessage = root.lookupType('bleedsim.wire.ServerMessage');
const ClientMessage = root.lookupType('bleedsim.wire.ClientMessage');

// A small closed mesh: an octahedron with per-vertex hardening.
const positions = new Float32Array([1, 0, 0, -1, 0, 0, 0, 1, 0, 0, -1, 0, 0, 0, 1, 0, 0, -1].map((v) => 0.01 * v));
const normals = new Float32Array([1, 0, 0, -1, 0, 0, 0, 1, 0, 0, -1, 0, 0, 0, 1, 0, 0, -1]);
const hardening = new Float32Array([0, 0.2, 0.4, 0.6, 0.8, 1]);
const indices = new Uint32Array([0, 2, 4, 2, 1, 4, 1, 3, 4, 3, 0, 4, 2, 0, 5, 1, 2, 5, 3, 1, 5, 0, 3, 5]);
const bytes = (a) => new Uint8Array(a.buffer, a.byteOffset, a.byteLength);

function frame(blood) {
  return ServerMessage.encode(ServerMessage.fromObject({
    frame: { seq: 7, sim_time: 0.25, finished_unix: 1.5e9, blood,
      stats: { frame: 7, sim_time: 0.25, particles: 42, triangles: 8, stages: [{ name: 'surface', seconds: 0.01 }] } },
  })).finish();
}

test('a RAW frame decodes to the same arrays', () => {
  const m = wire.decodeServerMessage(frame({ encoding: 0, vertex_count: 6, index_count: 24, positions: bytes(positions),
    normals: bytes(normals), indices: bytes(indices), hardening: bytes(hardening) }));
  assert.equal(m.kind, 'frame');
  assert.equal(m.seq, 7);
  assert.equal(m.simTime, 0.25);
  assert.equal(m.finishedUnix, 1.5e9);
  assert.equal(m.stats.particles, 42);
  assert.equal(m.stats.stages[0].name, 'surface');
  assert.deepEqual(Array.from(m.mesh.positions), Array.from(positions));
  assert.deepEqual(Array.from(m.mesh.normals), Array.from(normals));
  assert.deepEqual(Array.from(m.mesh.indices), Array.from(indices));
  assert.deepEqual(Array.from(m.mesh.hardening), Array.from(hardening));
});

test('a MESHOPT frame decodes within its quantisation', () => {
  const lo = [-0.01, -0.01, -0.01], scale = 0.02;
  const q = new Uint16Array(24);
  const n4 = new Float32Array(24);
  for (let i = 0; i < 6; ++i) {
    for (let c = 0; c < 3; ++c) {
      q[4 * i + c] = Math.round(((positions[3 * i + c] - lo[c]) / scale) * 65535);
      n4[4 * i + c] = normals[3 * i + c];
    }
    q[4 * i + 3] = Math.round(hardening[i] * 255) << 8;
  }
  const vertexStream = MeshoptEncoder.encodeVertexBuffer(bytes(q), 6, 8);
  const oct = MeshoptEncoder.encodeFilterOct(n4, 6, 4, 7);
  const normalStream = MeshoptEncoder.encodeVertexBuffer(oct, 6, 4);
  const indexStream = MeshoptEncoder.encodeIndexBuffer(bytes(indices), 24, 4);
  const m = wire.decodeServerMessage(frame({ encoding: 1, vertex_count: 6, index_count: 24, vertex_stream: vertexStream,
    normal_stream: normalStream, index_stream: indexStream, position_min: lo, position_scale: scale, vertex_size: 8,
    normal_size: 4 }));
  assert.equal(m.mesh.encoding, 'meshopt');
  for (let k = 0; k < 18; ++k) assert.ok(Math.abs(m.mesh.positions[k] - positions[k]) < scale / 65535, `position ${k}`);
  for (let k = 0; k < 18; ++k) assert.ok(Math.abs(m.mesh.normals[k] - normals[k]) < 0.02, `normal ${k}`);
  for (let i = 0; i < 6; ++i) assert.ok(Math.abs(m.mesh.hardening[i] - hardening[i]) < 1 / 255, `hardening ${i}`);
  // The index codec may rotate a triangle's corners, never change the triangle.
  const tri = (a, t) => [a[3 * t], a[3 * t + 1], a[3 * t + 2]];
  for (let t = 0; t < 8; ++t) {
    const got = tri(m.mesh.indices, t), want = tri(indices, t);
    const rotations = [want, [want[1], want[2], want[0]], [want[2], want[0], want[1]]];
    assert.ok(rotations.some((r) => r.every((v, k) => v === got[k])), `triangle ${t}`);
  }
});

test('problems and session states decode; client messages encode', () => {
  const p = wire.decodeServerMessage(ServerMessage.encode(ServerMessage.fromObject({
    problem: { type: 'about:blank', title: 'Gone', status: 410, detail: 'the session was deleted' } })).finish());
  assert.deepEqual(p, { kind: 'problem', status: 410, title: 'Gone', detail: 'the session was deleted' });
  const s = wire.decodeServerMessage(ServerMessage.encode(ServerMessage.fromObject({
    session_state_json: JSON.stringify({ id: 'abc', state: 'paused' }) })).finish());
  assert.deepEqual(s, { kind: 'state', state: { id: 'abc', state: 'paused' } });
  const run = ClientMessage.decode(wire.encodeClientMessage({ run: { until: 2.5 } }));
  assert.equal(run.run.until, 2.5);
  const cut = ClientMessage.decode(wire.encodeClientMessage({ wound: { stroke: [[0, 0, 0], [1, 0, 0]] } }));
  assert.deepEqual(JSON.parse(cut.wound.json), { stroke: [[0, 0, 0], [1, 0, 0]] });
  assert.throws(() => wire.encodeClientMessage({ jump: {} }));
  assert.throws(() => wire.decodeServerMessage(new Uint8Array([0xff, 0xff])));
});

test('the palettes: realistic red to brown, the hardening map translucent red to opaque blue', () => {
  const out = paint('hardening', [0, 1], new Float32Array(8));
  assert.deepEqual(Array.from(out.slice(0, 4)).map((v) => Math.round(v * 100) / 100), [1, 0, 0, 0.45]);
  assert.deepEqual(Array.from(out.slice(4)), [0, 0, 1, 1]);
  const real = paint('realistic', [0, 1], new Float32Array(8));
  assert.ok(real[0] > 5 * real[1] && real[0] > real[4], 'fresh blood is red, dried blood darker');
  assert.ok(real[3] > 0.9 && real[7] === 1);
});
