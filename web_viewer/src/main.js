// The bleedsim viewer: joins a session of bleedsim-server, shows its skin and live blood surface,
// cuts wounds by dragging on the skin, tunes the live parameters, plays and pauses.
//   /?session=ID   join that session; otherwise the newest session, or a new one (default scene)
//   &token=T       the server's token, for a server started with --token
import * as THREE from 'three';
import { OrbitControls } from 'three/addons/controls/OrbitControls.js';
import { RoomEnvironment } from 'three/addons/environments/RoomEnvironment.js';
import { MeshoptDecoder } from 'meshoptimizer/decoder';
import { createWire } from './wire.js';
import { paint } from './palette.js';
import { buildPanel } from './panel.js';

const query = new URLSearchParams(location.search);
const token = query.get('token') || '';
const $ = (id) => document.getElementById(id);
const ui = { play: $('play'), cut: $('cut'), blade: $('blade'), bleeding: $('bleeding'), palette: $('palette'),
  stats: $('stats'), banner: $('banner'), viewer: $('viewer'), label: $('session-label'), params: $('params') };

// ---- messages to the person ------------------------------------------------------------------
let bannerTimer = null;
function banner(text, sticky = false) {
  ui.banner.textContent = text;
  ui.banner.hidden = false;
  clearTimeout(bannerTimer);
  if (!sticky) bannerTimer = setTimeout(() => { ui.banner.hidden = true; }, 8000);
}
function problemText(p) {
  const where = p.pointer ? ` (at ${p.pointer})` : '';
  return `${p.title || 'Error'}: ${p.detail || ''}${where}`;
}

// ---- HTTP ------------------------------------------------------------------------------------
async function request(method, path, body) {
  const headers = { Accept: 'application/json' };
  if (token) headers.Authorization = `Bearer ${token}`;
  if (body !== undefined) headers['Content-Type'] = method === 'PATCH' ? 'application/merge-patch+json' : 'application/json';
  const res = await fetch(path, { method, headers, body: body === undefined ? undefined : JSON.stringify(body) });
  const text = await res.text();
  const json = text ? JSON.parse(text) : null;
  if (!res.ok) {
    const err = new Error(json ? problemText(json) : `${res.status}`);
    err.problem = json;
    err.status = res.status;
    throw err;
  }
  return json;
}

// ---- the scene ---------------------------------------------------------------------------------
const renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
renderer.setPixelRatio(Math.min(window.devicePixelRatio, 2));
renderer.toneMapping = THREE.ACESFilmicToneMapping;
renderer.toneMappingExposure = 1.0;
ui.viewer.appendChild(renderer.domElement);
const scene = new THREE.Scene();
scene.background = new THREE.Color(0x1a1516);
const pmrem = new THREE.PMREMGenerator(renderer);
scene.environment = pmrem.fromScene(new RoomEnvironment(), 0.04).texture;
scene.environmentIntensity = 0.35;
const camera = new THREE.PerspectiveCamera(35, 1, 0.001, 20);
const controls = new OrbitControls(camera, renderer.domElement);
controls.enableDamping = true;
// Warm key light, cool fill from below, a rim from behind: skin reads round and soft.
scene.add(new THREE.HemisphereLight(0xfff1e6, 0x4a2f2a, 0.7));
const key = new THREE.DirectionalLight(0xfff0e0, 2.2);
key.position.set(0.4, 1.0, 0.6);
scene.add(key);
const fill = new THREE.DirectionalLight(0xd8e4ff, 0.5);
fill.position.set(-0.6, 0.2, -0.4);
scene.add(fill);
const rim = new THREE.DirectionalLight(0xffffff, 0.8);
rim.position.set(-0.2, 0.5, -1.0);
scene.add(rim);

// Skin: a warm subsurface-ish look from sheen and a soft specular.
const skinMaterial = new THREE.MeshPhysicalMaterial({
  color: 0xd9a58f, roughness: 0.52, metalness: 0, sheen: 0.8, sheenColor: new THREE.Color(0xffc9b0),
  sheenRoughness: 0.6, clearcoat: 0.08, clearcoatRoughness: 0.6, specularIntensity: 0.35,
});
const skin = new THREE.Mesh(new THREE.BufferGeometry(), skinMaterial);
scene.add(skin);

// Blood: glossy, per-vertex colour and opacity from the palette.
const bloodMaterial = new THREE.MeshPhysicalMaterial({
  vertexColors: true, transparent: true, roughness: 0.12, metalness: 0, clearcoat: 1, clearcoatRoughness: 0.04,
  specularIntensity: 0.8, ior: 1.35, depthWrite: true,
});
const blood = new THREE.Mesh(new THREE.BufferGeometry(), bloodMaterial);
blood.renderOrder = 1;
scene.add(blood);
const wounds = new THREE.Group();
scene.add(wounds);

function resize() {
  const w = ui.viewer.clientWidth, h = ui.viewer.clientHeight;
  renderer.setSize(w, h, false);
  camera.aspect = w / Math.max(h, 1);
  camera.updateProjectionMatrix();
}
window.addEventListener('resize', resize);
resize();

function setGeometry(mesh, decoded, colours) {
  const g = new THREE.BufferGeometry();
  g.setAttribute('position', new THREE.BufferAttribute(decoded.positions, 3));
  g.setAttribute('normal', new THREE.BufferAttribute(decoded.normals, 3));
  if (colours) g.setAttribute('color', new THREE.BufferAttribute(colours, 4));
  g.setIndex(new THREE.BufferAttribute(decoded.indices, 1));
  g.computeBoundingSphere();
  mesh.geometry.dispose();
  mesh.geometry = g;
}

function frameCamera(box) {
  const centre = box.getCenter(new THREE.Vector3());
  const size = box.getSize(new THREE.Vector3()).length();
  camera.position.copy(centre).add(new THREE.Vector3(0.25, 0.55, 0.85).normalize().multiplyScalar(size * 1.3));
  camera.near = size / 200;
  camera.far = size * 20;
  camera.updateProjectionMatrix();
  controls.target.copy(centre);
  controls.update();
}

function showWound(w) {
  const points = w.path.map((p, k) => {
    const n = w.normals[k] || [0, 1, 0];
    return new THREE.Vector3(p[0] + 2e-4 * n[0], p[1] + 2e-4 * n[1], p[2] + 2e-4 * n[2]);
  });
  if (points.length < 2) return;
  const curve = new THREE.CatmullRomCurve3(points);
  const tube = new THREE.Mesh(new THREE.TubeGeometry(curve, Math.max(8, points.length * 2), Math.max(2e-4, (w.width || 1e-3) / 2), 6),
    new THREE.MeshStandardMaterial({ color: 0x3a0508, roughness: 0.4 }));
  tube.userData.index = w.index;
  wounds.add(tube);
}
function syncWounds(list) {
  const shown = new Set(wounds.children.map((c) => c.userData.index));
  for (const w of list || []) if (!shown.has(w.index)) showWound(w);
}

// ---- state, frames, stats ---------------------------------------------------------------------
let wire = null, sessionId = null, state = null, palette = 'realistic';
let latest = null, shown = null, framesThisSecond = 0, fps = 0, lastBytes = 0;
setInterval(() => { fps = framesThisSecond; framesThisSecond = 0; drawStats(); }, 1000);

function drawStats() {
  const st = (latest && latest.stats) || (state && state.stats) || {};
  const fmt = (v, d = 3) => (typeof v === 'number' ? v.toFixed(d) : '–');
  ui.stats.textContent = [
    `sim time     ${fmt(state ? Math.max(state.sim_time, latest ? latest.simTime : 0) : undefined)} s  (${state ? state.state : 'connecting'})`,
    `frames/s     ${fps}`,
    `particles    ${st.particles ?? '–'}`,
    `triangles    ${st.triangles ?? (latest ? latest.mesh.indexCount / 3 : '–')}`,
    `bytes/frame  ${lastBytes ? (lastBytes / 1024).toFixed(1) + ' KiB' : '–'}`,
    `density err  ${fmt(st.density_error_mean * 100, 2)} % mean, ${fmt(st.density_error_max * 100, 1)} % max`,
    `inside skin  ${st.inside_skin ?? '–'}`,
  ].join('\n');
}

function onState(s) {
  state = s;
  ui.play.textContent = s.state === 'running' ? 'Pause' : 'Play';
  ui.play.classList.toggle('active', s.state === 'running');
  ui.label.textContent = `session ${s.id}`;
  syncWounds(s.wounds);
  if (s.problem) banner(problemText(s.problem), true);
  drawStats();
}

function repaint() {
  if (!shown) return;
  const colours = paint(palette, shown.mesh.hardening, new Float32Array(4 * shown.mesh.vertexCount));
  setGeometry(blood, shown.mesh, colours);
}

function animate() {
  requestAnimationFrame(animate);
  // Only the newest frame is drawn: frames that arrived in between are skipped.
  if (latest && latest !== shown) {
    shown = latest;
    repaint();
  }
  controls.update();
  renderer.render(scene, camera);
}

// ---- the stream, with reconnects ------------------------------------------------------------------
let socket = null, retry = 0, encoding = 'meshopt';
function connect() {
  const q = new URLSearchParams({ encoding });
  if (token) q.set('access_token', token);
  const url = `${location.protocol === 'https:' ? 'wss' : 'ws'}://${location.host}/api/v1/sessions/${sessionId}/stream?${q}`;
  socket = new WebSocket(url);
  socket.binaryType = 'arraybuffer';
  socket.onopen = () => {
    retry = 0;
    ui.banner.hidden = true;
    loadPanel();
  };
  socket.onmessage = (ev) => {
    let m;
    try {
      m = wire.decodeServerMessage(new Uint8Array(ev.data));
    } catch (e) {
      banner(`A frame could not be decoded: ${e.message}`);
      return;
    }
    if (m.kind === 'frame') {
      latest = m;
      lastBytes = ev.data.byteLength;
      ++framesThisSecond;
    } else if (m.kind === 'state') {
      onState(m.state);
    } else {
      banner(`${m.title}: ${m.detail}`, m.status === 410);
      if (m.status === 410) retry = -1;  // the session is gone: no reconnect
    }
  };
  socket.onclose = async (ev) => {
    if (retry < 0) return;
    // A stream can end because its session is gone (deleted while this page was not connected):
    // then say so and stop, rather than reconnect for ever.
    try {
      await request('GET', `/api/v1/sessions/${sessionId}`);
    } catch (e) {
      if (e.status === 404 || e.status === 410) {
        retry = -1;
        banner(`The session is no longer on the server: ${e.message}`, true);
        return;
      }
    }
    const wait = Math.min(8000, 500 * 2 ** retry++);
    banner(`The connection to the server was lost (${ev.code}); reconnecting in ${(wait / 1000).toFixed(1)} s`, true);
    setTimeout(connect, wait);
  };
}

// ---- controls ------------------------------------------------------------------------------------
ui.play.onclick = async () => {
  try {
    if (state && state.state === 'running') onState(await request('POST', `/api/v1/sessions/${sessionId}/pause`));
    else onState(await request('POST', `/api/v1/sessions/${sessionId}/run`, { until: (state ? state.sim_time : 0) + 600 }));
  } catch (e) { banner(e.message); }
};
ui.palette.onclick = () => {
  palette = palette === 'realistic' ? 'hardening' : 'realistic';
  ui.palette.textContent = `Palette: ${palette === 'realistic' ? 'realistic' : 'hardening map'}`;
  ui.palette.classList.toggle('active', palette === 'hardening');
  repaint();
};
let cutting = false;
ui.cut.onclick = () => {
  cutting = !cutting;
  ui.cut.classList.toggle('active', cutting);
  ui.viewer.classList.toggle('cutting', cutting);
  controls.enabled = !cutting;
};
window.addEventListener('keydown', (e) => {
  if (e.target.tagName === 'INPUT' || e.target.tagName === 'SELECT') return;
  if (e.key === 'c') ui.cut.click();
  if (e.key === 'p') ui.palette.click();
  if (e.key === ' ') { e.preventDefault(); ui.play.click(); }
});

// A drag on the skin in cut mode: raycast onto the skin, one point every half millimetre.
const raycaster = new THREE.Raycaster();
let stroke = null, strokeLine = null;
function hit(ev) {
  const r = renderer.domElement.getBoundingClientRect();
  const ndc = new THREE.Vector2(((ev.clientX - r.left) / r.width) * 2 - 1, -((ev.clientY - r.top) / r.height) * 2 + 1);
  raycaster.setFromCamera(ndc, camera);
  const h = raycaster.intersectObject(skin, false)[0];
  return h ? h.point : null;
}
renderer.domElement.addEventListener('pointerdown', (ev) => {
  if (!cutting) return;
  const p = hit(ev);
  if (!p) return;
  stroke = [p];
  renderer.domElement.setPointerCapture(ev.pointerId);
  strokeLine = new THREE.Line(new THREE.BufferGeometry().setFromPoints(stroke), new THREE.LineBasicMaterial({ color: 0xffffff }));
  scene.add(strokeLine);
});
renderer.domElement.addEventListener('pointermove', (ev) => {
  if (!stroke) return;
  const p = hit(ev);
  if (p && p.distanceTo(stroke[stroke.length - 1]) > 5e-4) {
    stroke.push(p);
    strokeLine.geometry.dispose();
    strokeLine.geometry = new THREE.BufferGeometry().setFromPoints(stroke);
  }
});
renderer.domElement.addEventListener('pointerup', async () => {
  if (!stroke) return;
  const points = stroke;
  stroke = null;
  scene.remove(strokeLine);
  if (points.length < 2) return;
  // At most 64 points along the drag; the server resamples along the skin.
  const step = Math.max(1, Math.ceil(points.length / 64));
  const picked = points.filter((_, k) => k % step === 0 || k === points.length - 1);
  try {
    const w = await request('POST', `/api/v1/sessions/${sessionId}/wounds`, {
      stroke: picked.map((p) => [p.x, p.y, p.z]), blade: ui.blade.value, bleeding: ui.bleeding.value,
      start: state ? state.sim_time : 0,
    });
    showWound(w);
    if (state && state.state !== 'running') ui.play.click();  // blood follows the cut
  } catch (e) {
    banner(e.message);
  }
});

// ---- start --------------------------------------------------------------------------------------
async function start() {
  await MeshoptDecoder.ready.catch(() => { encoding = 'raw'; });
  const protoText = await (await fetch('/api/v1/wire.proto')).text();
  wire = createWire(window.protobuf, protoText, MeshoptDecoder);
  const blades = await request('GET', '/api/v1/blades');
  for (const b of blades) ui.blade.add(new Option(`${b.name} (${(b.width * 1e3).toFixed(1)} mm)`, b.name, b.name === 'knife', b.name === 'knife'));
  sessionId = query.get('session');
  let created = false;
  if (!sessionId) {
    const list = (await request('GET', '/api/v1/sessions')).sessions;
    list.sort((a, b) => (a.created < b.created ? 1 : -1));
    sessionId = list.length ? list[0].id : null;
  }
  if (!sessionId) {
    sessionId = (await request('POST', '/api/v1/sessions')).id;
    created = true;
  }
  state = await request('GET', `/api/v1/sessions/${sessionId}`);
  const skinRes = await fetch(`/api/v1/sessions/${sessionId}/skin?encoding=${encoding}`, { headers: { Accept: 'application/x-protobuf' } });
  const skinMesh = wire.decodeMeshMessage(new Uint8Array(await skinRes.arrayBuffer()));
  setGeometry(skin, skinMesh, null);
  skin.geometry.computeBoundingBox();
  // Look at the wounds from close by when there are any, else at the whole skin.
  const cuts = new THREE.Box3();
  for (const w of state.wounds || []) for (const p of w.path) cuts.expandByPoint(new THREE.Vector3(p[0], p[1], p[2]));
  frameCamera(cuts.isEmpty() ? skin.geometry.boundingBox : cuts.expandByScalar(0.03));
  onState(state);
  // The stream first: from here a server that goes away is noticed, and said, by its reconnects.
  connect();
  animate();
  if (created) ui.play.click();
  await loadPanel();
}

// The parameter panel, from the server's schema; where that fails (the server went away as the
// page started), the stream's next open tries again. While the stream is down its own banner
// says what became of the server.
let panelLoaded = false, panelLoading = null;
function loadPanel() {
  if (panelLoaded || panelLoading) return panelLoading;
  panelLoading = (async () => {
    try {
      const schema = await request('GET', '/api/v1/schema');
      buildPanel(ui.params, schema, () => state.scene, async (patch) => {
        try {
          onState(await request('PATCH', `/api/v1/sessions/${sessionId}`, patch));
        } catch (e) {
          banner(e.message);
        }
      });
      panelLoaded = true;
    } catch (e) {
      if (socket && socket.readyState === WebSocket.OPEN) banner(`The parameters could not be loaded: ${e.message}`);
    } finally {
      panelLoading = null;
    }
  })();
  return panelLoading;
}
start().catch((e) => banner(`The viewer could not start: ${e.message}`, true));
