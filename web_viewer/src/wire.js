// The wire format of bleedsim-server (proto/bleedsim.proto) on the JavaScript side: decodes
// ServerMessages (frames in the RAW and MESHOPT encodings, problems, session states) and encodes
// ClientMessages. Used by the viewer and by the API tests; it needs protobufjs and meshoptimizer's
// decoder, passed in so that the browser and node can each bring their own builds.

/**
 * @param {object} protobuf  the protobufjs module
 * @param {string} protoText the text of proto/bleedsim.proto
 * @param {object} meshopt   meshoptimizer's MeshoptDecoder (awaited `ready`)
 */
export function createWire(protobuf, protoText, meshopt) {
  const root = protobuf.parse(protoText, { keepCase: true }).root;
  const ServerMessage = root.lookupType('bleedsim.wire.ServerMessage');
  const ClientMessage = root.lookupType('bleedsim.wire.ClientMessage');
  const MeshType = root.lookupType('bleedsim.wire.Mesh');
  const MESHOPT = root.lookupEnum('bleedsim.wire.Mesh.Encoding').values.MESHOPT;

  // A bytes field as a typed array of `Type` (copied when unaligned).
  function view(bytes, Type) {
    if (!bytes || bytes.length === 0) return new Type(0);
    if (bytes.byteOffset % Type.BYTES_PER_ELEMENT === 0) {
      return new Type(bytes.buffer, bytes.byteOffset, bytes.byteLength / Type.BYTES_PER_ELEMENT);
    }
    const copy = new Uint8Array(bytes.byteLength);
    copy.set(bytes);
    return new Type(copy.buffer);
  }

  /** Decodes a Mesh message object to positions, normals, indices and hardening arrays. */
  function decodeMesh(m) {
    const n = m.vertex_count >>> 0;
    const ni = m.index_count >>> 0;
    if (m.encoding !== MESHOPT) {
      return {
        encoding: 'raw', vertexCount: n, indexCount: ni,
        positions: view(m.positions, Float32Array), normals: view(m.normals, Float32Array),
        indices: view(m.indices, Uint32Array), hardening: view(m.hardening, Float32Array),
      };
    }
    const positions = new Float32Array(3 * n), normals = new Float32Array(3 * n), hardening = new Float32Array(n);
    const indices = new Uint32Array(ni);
    if (n > 0) {
      const vs = m.vertex_size || 8;
      const raw = new Uint8Array(n * vs);
      meshopt.decodeVertexBuffer(raw, n, vs, m.vertex_stream);
      const q = new Uint16Array(raw.buffer);
      const [x0, y0, z0] = m.position_min;
      const s = m.position_scale / 65535;
      for (let i = 0; i < n; ++i) {
        positions[3 * i] = x0 + q[4 * i] * s;
        positions[3 * i + 1] = y0 + q[4 * i + 1] * s;
        positions[3 * i + 2] = z0 + q[4 * i + 2] * s;
        hardening[i] = q[4 * i + 3] / 65535;
      }
      const ns = m.normal_size || 4;
      const oct = new Uint8Array(n * ns);
      meshopt.decodeVertexBuffer(oct, n, ns, m.normal_stream, 'OCTAHEDRAL');
      const o = new Int8Array(oct.buffer);
      for (let i = 0; i < n; ++i) {
        for (let c = 0; c < 3; ++c) normals[3 * i + c] = o[4 * i + c] / 127;
      }
    }
    if (ni > 0) meshopt.decodeIndexBuffer(new Uint8Array(indices.buffer), ni, 4, m.index_stream);
    return { encoding: 'meshopt', vertexCount: n, indexCount: ni, positions, normals, indices, hardening };
  }

  /**
   * Decodes one binary ServerMessage.
   * @returns {{kind: 'frame', seq: number, simTime: number, mesh: object, stats: object, bytes: number}
   *          | {kind: 'problem', status: number, title: string, detail: string}
   *          | {kind: 'state', state: object}}
   */
  function decodeServerMessage(bytes) {
    const u8 = bytes instanceof Uint8Array ? bytes : new Uint8Array(bytes);
    const msg = ServerMessage.decode(u8);
    if (msg.frame) {
      const f = msg.frame;
      const stats = root.lookupType('bleedsim.wire.Stats').toObject(f.stats || {}, { longs: Number, defaults: true });
      return {
        kind: 'frame', seq: Number(f.seq), simTime: f.sim_time, finishedUnix: f.finished_unix,
        mesh: decodeMesh(f.blood || {}), stats, bytes: u8.byteLength,
      };
    }
    if (msg.problem) return { kind: 'problem', status: msg.problem.status, title: msg.problem.title, detail: msg.problem.detail };
    if (msg.session_state_json) return { kind: 'state', state: JSON.parse(msg.session_state_json) };
    throw new Error('an empty ServerMessage');
  }

  /** Encodes a ClientMessage: {run: {until, steps}} | {pause: {}} | {wound: obj} | {patch: obj}. */
  function encodeClientMessage(command) {
    let payload;
    if (command.run) payload = { run: command.run };
    else if (command.pause) payload = { pause: {} };
    else if (command.wound) payload = { wound: { json: JSON.stringify(command.wound) } };
    else if (command.patch) payload = { patch: { merge_patch_json: JSON.stringify(command.patch) } };
    else throw new Error('a command is run, pause, wound or patch');
    return ClientMessage.encode(ClientMessage.fromObject(payload)).finish();
  }

  /** Decodes a bare Mesh message (GET .../skin or .../mesh with Accept: application/x-protobuf). */
  function decodeMeshMessage(bytes) {
    return decodeMesh(MeshType.decode(bytes instanceof Uint8Array ? bytes : new Uint8Array(bytes)));
  }

  return { decodeServerMessage, decodeMesh, decodeMeshMessage, encodeClientMessage, MeshType };
}
