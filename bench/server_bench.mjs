// Server benchmarks against the real binary on loopback: latency from a finished frame to a
// decoded one in a client (p50, p99, per encoding), GET session requests per second (wrk), and
// 8 sessions stepping together against one alone. Prints one JSON object.
//   BLEEDSIM_SERVER=build/release/server/bleedsim-server node bench/server_bench.mjs [--frames N]
import { execFile } from 'node:child_process';
import { promisify } from 'node:util';
import { api, openStream, smallScene, startServer, stopServer } from '../tests/api/lib.mjs';

const frames = Number(process.argv[process.argv.indexOf('--frames') + 1]) || 90;
const log = (...a) => console.error('server_bench:', ...a);
const quantile = (xs, q) => { const s = [...xs].sort((a, b) => a - b); return s[Math.min(s.length - 1, Math.floor(q * s.length))]; };

const server = await startServer(['--max-sessions', '16']);
const out = { machine: `${process.arch}, ${(await import('node:os')).cpus().length} cores`, frames };

async function waitPaused(id, t) {
  for (;;) {
    const s = (await api(server, 'GET', `/api/v1/sessions/${id}`)).body;
    if (s.state === 'paused' && s.sim_time >= t - 1e-9) return s;
    await new Promise((r) => setTimeout(r, 20));
  }
}

// Latency: the default scene, watched in one encoding at a time.
out.latency_ms = {};
for (const encoding of ['meshopt', 'raw']) {
  const id = (await api(server, 'POST', '/api/v1/sessions')).body.id;
  const s = openStream(server, id, { encoding });
  await s.opened;
  const lat = [];
  let bytes = 0, tris = 0;
  // openStream's listener decodes first; this one runs right after, on the decoded frame.
  s.ws.on('message', (data) => {
    const f = s.frames.at(-1);
    if (!f || f.counted || f.seq === 0) return;
    f.counted = true;
    lat.push(Date.now() - f.finishedUnix * 1000);
    bytes += data.length;
    tris += f.mesh.indexCount / 3;
  });
  const t = frames / 30;
  await api(server, 'POST', `/api/v1/sessions/${id}/run`, { until: t });
  await waitPaused(id, t);
  await new Promise((r) => setTimeout(r, 200));
  out.latency_ms[encoding] = { p50: quantile(lat, 0.5), p99: quantile(lat, 0.99), frames: lat.length,
    mean_triangles: Math.round(tris / lat.length), bytes_per_triangle_uncompressed: bytes / tris };
  log(encoding, JSON.stringify(out.latency_ms[encoding]));
  s.ws.close();
  await api(server, 'DELETE', `/api/v1/sessions/${id}`);
}

// GET session state with wrk.
{
  const id = (await api(server, 'POST', '/api/v1/sessions', smallScene)).body.id;
  try {
    // Asynchronously: the server's request log must keep draining into this process meanwhile.
    const { stdout: text } = await promisify(execFile)('wrk', ['-t2', '-c16', '-d5s', `${server.url}api/v1/sessions/${id}`]);
    out.wrk_get_session = {
      requests_per_s: Number(text.match(/Requests\/sec:\s+([\d.]+)/)[1]),
      latency: text.match(/Latency\s+(\S+)/)[1], connections: 16, threads: 2, seconds: 5,
    };
  } catch (e) {
    out.wrk_get_session = `wrk failed or is missing (apt-get install wrk): ${e.message.split('\n')[0]}`;
  }
  log('wrk', JSON.stringify(out.wrk_get_session));
  await api(server, 'DELETE', `/api/v1/sessions/${id}`);
}

// 8 sessions together against one alone: simulated seconds per wall second, unwatched.
async function runAll(n, t) {
  const ids = [];
  for (let k = 0; k < n; ++k) ids.push((await api(server, 'POST', '/api/v1/sessions', { ...smallScene, time: { duration: t } })).body.id);
  const t0 = Date.now();
  await Promise.all(ids.map((id) => api(server, 'POST', `/api/v1/sessions/${id}/run`, {})));
  await Promise.all(ids.map((id) => waitPaused(id, t)));
  const wall = (Date.now() - t0) / 1000;
  for (const id of ids) await api(server, 'DELETE', `/api/v1/sessions/${id}`);
  return { sessions: n, sim_seconds_each: t, wall_s: wall, sim_seconds_per_wall_second: (n * t) / wall };
}
const one = await runAll(1, 2), eight = await runAll(8, 2);
out.concurrency = { one, eight, throughput_ratio: eight.sim_seconds_per_wall_second / one.sim_seconds_per_wall_second,
  slowdown_per_session: eight.wall_s / one.wall_s };
log('concurrency', JSON.stringify(out.concurrency));
await stopServer(server);
console.log(JSON.stringify(out, null, 2));
