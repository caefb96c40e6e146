// Mesh and frame encodings of the wire format. MESHOPT follows meshoptimizer's recipe for
// transmission: reorder for the vertex cache and fetch, quantize, then the vertex and index codecs.
#include "wire.h"

#include "bleedsim.pb.h"

#include <bleedsim/errors.h>

#include <meshoptimizer.h>

#include <Eigen/Geometry>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <limits>

namespace bleedsim::server {
namespace {

std::string Bytes(const void* data, std::size_t n) {
  return n ? std::string(static_cast<const char*>(data), n) : std::string();
}

void FillRaw(const SurfaceMesh& m, wire::Mesh& out) {
  out.set_encoding(wire::Mesh::RAW);
  out.set_vertex_count(static_cast<std::uint32_t>(m.vertices.size()));
  out.set_index_count(static_cast<std::uint32_t>(3 * m.triangles.size()));
  out.set_positions(Bytes(m.vertices.data(), 12 * m.vertices.size()));
  out.set_normals(Bytes(m.normals.data(), 12 * m.normals.size()));
  out.set_indices(Bytes(m.triangles.data(), 12 * m.triangles.size()));
  std::vector<float> h(m.hardening);
  h.resize(m.vertices.size(), 0.0f);
  out.set_hardening(Bytes(h.data(), 4 * h.size()));
}

void FillMeshopt(const SurfaceMesh& m, float precision, wire::Mesh& out) {
  const std::size_t nv = m.vertices.size(), ni = 3 * m.triangles.size();
  out.set_encoding(wire::Mesh::MESHOPT);
  out.set_vertex_count(static_cast<std::uint32_t>(nv));
  out.set_index_count(static_cast<std::uint32_t>(ni));
  out.set_vertex_size(8);
  out.set_normal_size(4);
  // Reorder: triangles for the vertex cache, then vertices in first-use order.
  std::vector<std::uint32_t> indices(ni);
  if (ni) std::memcpy(indices.data(), m.triangles.data(), ni * 4);
  meshopt_optimizeVertexCache(indices.data(), indices.data(), ni, nv);
  std::vector<std::uint32_t> remap(nv);
  const std::size_t used = meshopt_optimizeVertexFetchRemap(remap.data(), indices.data(), ni, nv);
  meshopt_remapIndexBuffer(indices.data(), indices.data(), ni, remap.data());

  Eigen::Vector3f lo = Eigen::Vector3f::Constant(std::numeric_limits<float>::max()), hi = -lo;
  for (const auto& v : m.vertices) {
    lo = lo.cwiseMin(v);
    hi = hi.cwiseMax(v);
  }
  if (nv == 0) lo = hi = Eigen::Vector3f::Zero();
  // Positions keep `precision` (finer steps are noise the codec would carry); the decoder needs
  // only min and scale.
  const float scale = std::max((hi - lo).maxCoeff(), 65535.0f * precision);
  out.add_position_min(lo.x());
  out.add_position_min(lo.y());
  out.add_position_min(lo.z());
  out.set_position_scale(scale);

  std::vector<std::uint16_t> vertices(4 * used, 0);
  std::vector<float> normals(4 * used, 0.0f);
  for (std::size_t i = 0; i < nv; ++i) {
    const std::uint32_t k = remap[i];
    if (k == ~0u) continue;  // not used by any triangle
    for (int c = 0; c < 3; ++c) {
      vertices[4 * k + c] = static_cast<std::uint16_t>(meshopt_quantizeUnorm((m.vertices[i][c] - lo[c]) / scale, 16));
      normals[4 * k + c] = i < m.normals.size() ? m.normals[i][c] : 0.0f;
    }
    const float h = i < m.hardening.size() ? m.hardening[i] : 0.0f;
    // Hardening keeps 8 bits (256 colours of the palettes); the low byte stays zero and costs nothing.
    vertices[4 * k + 3] = static_cast<std::uint16_t>(meshopt_quantizeUnorm(std::clamp(h, 0.0f, 1.0f), 8) << 8);
  }
  out.set_vertex_count(static_cast<std::uint32_t>(used));

  std::vector<unsigned char> buffer(meshopt_encodeVertexBufferBound(used, 8));
  buffer.resize(meshopt_encodeVertexBuffer(buffer.data(), buffer.size(), vertices.data(), used, 8));
  out.set_vertex_stream(Bytes(buffer.data(), buffer.size()));

  std::vector<std::int8_t> oct(4 * used, 0);
  // 7-bit octahedral normals: at most about 1° off, below what shading shows.
  if (used) meshopt_encodeFilterOct(oct.data(), used, 4, 7, normals.data());
  buffer.assign(meshopt_encodeVertexBufferBound(used, 4), 0);
  buffer.resize(meshopt_encodeVertexBuffer(buffer.data(), buffer.size(), oct.data(), used, 4));
  out.set_normal_stream(Bytes(buffer.data(), buffer.size()));

  meshopt_encodeIndexVersion(1);  // the better index codec, which every decoder of 0.14 on reads
  buffer.assign(meshopt_encodeIndexBufferBound(ni, used), 0);
  buffer.resize(meshopt_encodeIndexBuffer(buffer.data(), buffer.size(), indices.data(), ni));
  out.set_index_stream(Bytes(buffer.data(), buffer.size()));
}

void FillStats(const FrameStats& s, wire::Stats& out) {
  out.set_frame(static_cast<std::uint64_t>(s.frame));
  out.set_sim_time(s.sim_time);
  out.set_wall_time(s.wall_time);
  out.set_steps(static_cast<std::uint64_t>(s.steps));
  out.set_dt_min(s.dt_min);
  out.set_dt_mean(s.dt_mean);
  out.set_particles(s.particles);
  out.set_emitted(s.emitted);
  out.set_removed(s.removed);
  out.set_bled_volume(s.bled_volume);
  out.set_inside_skin(s.inside_skin);
  out.set_density_error_mean(s.density_error_mean);
  out.set_density_error_max(s.density_error_max);
  out.set_triangles(s.triangles);
  for (const auto& [name, seconds] : s.stages) {
    auto* st = out.add_stages();
    st->set_name(name);
    st->set_seconds(seconds);
  }
  out.set_kinetic_energy(s.kinetic_energy);
  out.set_energy(s.energy);
  out.set_max_speed(s.max_speed);
  out.set_viscosity_iterations(static_cast<std::uint32_t>(std::max(0, s.viscosity_iterations)));
  out.set_pressure_iterations(static_cast<std::uint32_t>(std::max(0, s.pressure_iterations)));
}

nlohmann::json StatsJson(const wire::Stats& s) {
  nlohmann::json stages = nlohmann::json::object();
  for (const auto& st : s.stages()) stages[st.name()] = st.seconds();
  return {{"frame", s.frame()}, {"sim_time", s.sim_time()}, {"wall_time", s.wall_time()}, {"steps", s.steps()},
          {"dt_min", s.dt_min()}, {"dt_mean", s.dt_mean()}, {"particles", s.particles()},
          {"emitted", s.emitted()}, {"removed", s.removed()}, {"bled_volume", s.bled_volume()},
          {"inside_skin", s.inside_skin()}, {"density_error_mean", s.density_error_mean()},
          {"density_error_max", s.density_error_max()}, {"triangles", s.triangles()},
          {"kinetic_energy", s.kinetic_energy()}, {"energy", s.energy()}, {"max_speed", s.max_speed()},
          {"viscosity_iterations", s.viscosity_iterations()}, {"pressure_iterations", s.pressure_iterations()},
          {"stages", stages}};
}

void FillParticles(const ParticleStore& ps, wire::Particles& out) {
  const std::size_t n = ps.Size();
  std::vector<float> x(3 * n), v(3 * n), timer(ps.timer), mu(ps.mu);
  std::vector<std::uint8_t> layer(n);
  for (std::size_t i = 0; i < n; ++i) {
    for (int c = 0; c < 3; ++c) {
      x[3 * i + c] = static_cast<float>(ps.x[i][c]);
      v[3 * i + c] = static_cast<float>(ps.v[i][c]);
    }
    layer[i] = static_cast<std::uint8_t>(ps.layer[i]);
  }
  out.set_count(static_cast<std::uint32_t>(n));
  out.set_positions(Bytes(x.data(), 4 * x.size()));
  out.set_velocities(Bytes(v.data(), 4 * v.size()));
  out.set_timer(Bytes(timer.data(), 4 * timer.size()));
  out.set_layer(Bytes(layer.data(), layer.size()));
  out.set_mu(Bytes(mu.data(), 4 * mu.size()));
}

template <class T>
std::vector<T> Column(const std::string& bytes, std::size_t count, const char* what) {
  if (bytes.size() != count * sizeof(T)) {
    throw InputError(std::string("the frame's ") + what + " has " + std::to_string(bytes.size()) + " bytes, not " +
                     std::to_string(count * sizeof(T)));
  }
  std::vector<T> out(count);
  if (count) std::memcpy(out.data(), bytes.data(), bytes.size());
  return out;
}

SurfaceMesh DecodeMesh(const wire::Mesh& m) {
  SurfaceMesh out;
  const std::size_t n = m.vertex_count(), ni = m.index_count();
  if (ni % 3 != 0) throw InputError("a mesh's index count is not a multiple of 3");
  if (n > (1u << 28) || ni > (1u << 30)) throw InputError("a mesh too large to decode");
  std::vector<std::uint32_t> indices;
  if (m.encoding() == wire::Mesh::RAW) {
    const auto x = Column<float>(m.positions(), 3 * n, "positions");
    const auto nr = Column<float>(m.normals(), 3 * n, "normals");
    out.hardening = Column<float>(m.hardening(), n, "hardening");
    indices = Column<std::uint32_t>(m.indices(), ni, "indices");
    for (std::size_t i = 0; i < n; ++i) {
      out.vertices.emplace_back(x[3 * i], x[3 * i + 1], x[3 * i + 2]);
      out.normals.emplace_back(nr[3 * i], nr[3 * i + 1], nr[3 * i + 2]);
    }
  } else {
    if (m.vertex_size() != 8 || m.normal_size() != 4 || m.position_min_size() != 3) {
      throw InputError("a MESHOPT mesh with an unknown vertex layout");
    }
    std::vector<std::uint16_t> q(4 * n);
    std::vector<std::int8_t> oct(4 * n);
    indices.resize(ni);
    const auto& vs = m.vertex_stream();
    const auto& ns = m.normal_stream();
    const auto& is = m.index_stream();
    if (n && (meshopt_decodeVertexBuffer(q.data(), n, 8, reinterpret_cast<const unsigned char*>(vs.data()), vs.size()) != 0 ||
              meshopt_decodeVertexBuffer(oct.data(), n, 4, reinterpret_cast<const unsigned char*>(ns.data()), ns.size()) != 0)) {
      throw InputError("a MESHOPT vertex stream does not decode");
    }
    if (n) meshopt_decodeFilterOct(oct.data(), n, 4);
    if (ni && meshopt_decodeIndexBuffer(indices.data(), ni, 4, reinterpret_cast<const unsigned char*>(is.data()), is.size()) != 0) {
      throw InputError("a MESHOPT index stream does not decode");
    }
    const float s = m.position_scale() / 65535.0f;
    for (std::size_t i = 0; i < n; ++i) {
      out.vertices.emplace_back(m.position_min(0) + q[4 * i] * s, m.position_min(1) + q[4 * i + 1] * s,
                                m.position_min(2) + q[4 * i + 2] * s);
      out.normals.emplace_back(Eigen::Vector3f(oct[4 * i], oct[4 * i + 1], oct[4 * i + 2]).normalized());
      out.hardening.push_back(q[4 * i + 3] / 65535.0f);
    }
  }
  for (std::size_t t = 0; t < ni; t += 3) {
    if (indices[t] >= n || indices[t + 1] >= n || indices[t + 2] >= n) throw InputError("a mesh index out of range");
    out.triangles.push_back({indices[t], indices[t + 1], indices[t + 2]});
  }
  return out;
}

void FillMesh(const SurfaceMesh& mesh, MeshEncoding encoding, float precision, wire::Mesh& out) {
  if (encoding == MeshEncoding::kMeshopt) {
    FillMeshopt(mesh, precision, out);
  } else {
    FillRaw(mesh, out);
  }
}

}  // namespace

bool ParseMeshEncoding(const std::string& name, MeshEncoding& out) {
  std::string n(name);
  std::transform(n.begin(), n.end(), n.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  if (n == "raw") {
    out = MeshEncoding::kRaw;
  } else if (n == "meshopt") {
    out = MeshEncoding::kMeshopt;
  } else {
    return false;
  }
  return true;
}

const char* MeshEncodingName(MeshEncoding encoding) {
  return encoding == MeshEncoding::kMeshopt ? "meshopt" : "raw";
}

std::string EncodeMeshMessage(const SurfaceMesh& mesh, MeshEncoding encoding, float precision) {
  wire::Mesh out;
  FillMesh(mesh, encoding, precision, out);
  return out.SerializeAsString();
}

std::string EncodeFrameMessage(std::uint64_t seq, const FrameStats& stats, const SurfaceMesh& mesh,
                               MeshEncoding encoding, float precision, const ParticleStore* particles) {
  wire::ServerMessage msg;
  wire::Frame* f = msg.mutable_frame();
  f->set_seq(seq);
  f->set_sim_time(stats.sim_time);
  FillMesh(mesh, encoding, precision, *f->mutable_blood());
  f->set_finished_unix(std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count());
  FillStats(stats, *f->mutable_stats());
  if (particles) FillParticles(*particles, *f->mutable_particles());
  return msg.SerializeAsString();
}

SurfaceMesh DecodeMeshMessage(const std::string& bytes) {
  wire::Mesh m;
  if (!m.ParseFromString(bytes)) throw InputError("the body is not a bleedsim.wire.Mesh");
  return DecodeMesh(m);
}

ServerEvent DecodeServerMessage(const std::string& bytes) {
  wire::ServerMessage msg;
  if (!msg.ParseFromString(bytes)) throw InputError("the message is not a bleedsim.wire.ServerMessage");
  ServerEvent e;
  e.bytes = bytes.size();
  switch (msg.kind_case()) {
    case wire::ServerMessage::kFrame: {
      const auto& f = msg.frame();
      e.kind = ServerEvent::Kind::kFrame;
      e.seq = f.seq();
      e.sim_time = f.sim_time();
      e.finished_unix = f.finished_unix();
      e.mesh = DecodeMesh(f.blood());
      e.stats = StatsJson(f.stats());
      if (f.has_particles()) {
        const auto& p = f.particles();
        const std::size_t n = p.count();
        const auto x = Column<float>(p.positions(), 3 * n, "particle positions");
        const auto v = Column<float>(p.velocities(), 3 * n, "particle velocities");
        ParticleStore ps;
        ps.Resize(n);
        ps.timer = Column<float>(p.timer(), n, "particle timers");
        ps.mu = Column<float>(p.mu(), n, "particle viscosities");
        const auto layer = Column<std::uint8_t>(p.layer(), n, "particle layers");
        for (std::size_t i = 0; i < n; ++i) {
          ps.x[i] = Eigen::Vector3d(x[3 * i], x[3 * i + 1], x[3 * i + 2]);
          ps.v[i] = Eigen::Vector3d(v[3 * i], v[3 * i + 1], v[3 * i + 2]);
          ps.layer[i] = static_cast<Layer>(std::min<std::uint8_t>(layer[i], 2));
        }
        e.particles = std::move(ps);
      }
      break;
    }
    case wire::ServerMessage::kProblem:
      e.kind = ServerEvent::Kind::kProblem;
      e.status = msg.problem().status();
      e.title = msg.problem().title();
      e.detail = msg.problem().detail();
      break;
    case wire::ServerMessage::kSessionStateJson:
      e.kind = ServerEvent::Kind::kState;
      try {
        e.state = nlohmann::json::parse(msg.session_state_json());
      } catch (const nlohmann::json::exception& ex) {
        throw InputError(std::string("a session state that is not JSON: ") + ex.what());
      }
      break;
    default:
      throw InputError("an empty ServerMessage");
  }
  return e;
}

std::string EncodeClientMessage(const ClientCommand& c) {
  wire::ClientMessage msg;
  switch (c.kind) {
    case ClientCommand::Kind::kRun:
      msg.mutable_run()->set_until(c.body.value("until", 0.0));
      msg.mutable_run()->set_steps(c.body.value("steps", std::uint64_t{0}));
      break;
    case ClientCommand::Kind::kPause: msg.mutable_pause(); break;
    case ClientCommand::Kind::kWound: msg.mutable_wound()->set_json(c.body.dump()); break;
    case ClientCommand::Kind::kPatch: msg.mutable_patch()->set_merge_patch_json(c.body.dump()); break;
  }
  return msg.SerializeAsString();
}

std::string EncodeProblemMessage(int status, const std::string& title, const std::string& detail) {
  wire::ServerMessage msg;
  wire::Problem* p = msg.mutable_problem();
  p->set_type("about:blank");
  p->set_title(title);
  p->set_status(status);
  p->set_detail(detail);
  return msg.SerializeAsString();
}

std::string EncodeStateMessage(const nlohmann::json& state) {
  wire::ServerMessage msg;
  msg.set_session_state_json(state.dump());
  return msg.SerializeAsString();
}

nlohmann::json MeshJson(const SurfaceMesh& m) {
  nlohmann::json positions = nlohmann::json::array(), normals = nlohmann::json::array(),
                 indices = nlohmann::json::array();
  for (const auto& v : m.vertices) positions.insert(positions.end(), {v.x(), v.y(), v.z()});
  for (const auto& n : m.normals) normals.insert(normals.end(), {n.x(), n.y(), n.z()});
  for (const auto& t : m.triangles) indices.insert(indices.end(), {t[0], t[1], t[2]});
  return {{"vertex_count", m.vertices.size()}, {"triangle_count", m.triangles.size()},
          {"positions", positions}, {"normals", normals}, {"indices", indices}, {"hardening", m.hardening}};
}

SurfaceMesh SkinSurface(const TriangleMesh& skin) {
  SurfaceMesh m;
  m.vertices = skin.vertices;
  m.normals.assign(skin.vertices.size(), Eigen::Vector3f::Zero());
  m.hardening.assign(skin.vertices.size(), 0.0f);
  for (const auto& t : skin.triangles) {
    const Eigen::Vector3f f = (skin.vertices[t[1]] - skin.vertices[t[0]]).cross(skin.vertices[t[2]] - skin.vertices[t[0]]);
    for (int e = 0; e < 3; ++e) m.normals[t[e]] += f;
    m.triangles.push_back({static_cast<std::uint32_t>(t[0]), static_cast<std::uint32_t>(t[1]),
                           static_cast<std::uint32_t>(t[2])});
  }
  for (auto& n : m.normals) n = n.squaredNorm() > 0 ? Eigen::Vector3f(n.normalized()) : Eigen::Vector3f::UnitY();
  return m;
}

ClientCommand DecodeClientMessage(const std::string& bytes) {
  wire::ClientMessage msg;
  if (!msg.ParseFromString(bytes)) throw InputError("the message is not a bleedsim.wire.ClientMessage");
  ClientCommand c;
  auto parse = [](const std::string& text, const char* what) {
    try {
      return nlohmann::json::parse(text);
    } catch (const nlohmann::json::exception& e) {
      throw InputError(std::string(what) + " is not valid JSON: " + e.what());
    }
  };
  switch (msg.kind_case()) {
    case wire::ClientMessage::kRun:
      c.kind = ClientCommand::Kind::kRun;
      c.body = nlohmann::json::object();
      if (msg.run().until() != 0) c.body["until"] = msg.run().until();
      if (msg.run().steps() != 0) c.body["steps"] = msg.run().steps();
      break;
    case wire::ClientMessage::kPause:
      c.kind = ClientCommand::Kind::kPause;
      break;
    case wire::ClientMessage::kWound:
      c.kind = ClientCommand::Kind::kWound;
      c.body = parse(msg.wound().json(), "the wound");
      break;
    case wire::ClientMessage::kPatch:
      c.kind = ClientCommand::Kind::kPatch;
      c.body = parse(msg.patch().merge_patch_json(), "the patch");
      break;
    default:
      throw InputError("the message carries no command (run, pause, wound or patch)");
  }
  return c;
}

}  // namespace bleedsim::server
