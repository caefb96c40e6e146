// Sessions, their worker pool and their checkpoints.
#include "session.h"

#include <bleedsim/errors.h>
#include <bleedsim/params.h>

#include <boost/crc.hpp>

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <random>
#include <sstream>

namespace bleedsim::server {
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

constexpr char kCheckpointMagic[] = "BLEEDSIM-CHECKPOINT 1\n";

std::string NewId() {
  static std::mutex mu;
  static std::mt19937_64 rng{std::random_device{}()};
  std::lock_guard lock(mu);
  char id[17];
  std::snprintf(id, sizeof(id), "%016llx", static_cast<unsigned long long>(rng()));
  return std::string(id, 12);
}

std::string NowIso() {
  const std::time_t t = std::chrono::system_clock::to_time_t(std::chrono::system_clock::now());
  char buf[32];
  std::tm tm{};
  gmtime_r(&t, &tm);
  std::strftime(buf, sizeof(buf), "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

void LogEvent(json event) {
  event["ts"] = NowIso();
  std::cerr << event.dump() + "\n" << std::flush;
}

// A mesh name must stay inside its folder: relative, no "..", and no link leading outside.
std::string ResolveMeshName(const std::string& name, const MeshFolders& folders) {
  const fs::path p(name);
  if (p.is_absolute() || name.empty()) throw SceneError("/skin/mesh", "a mesh is named relative to the assets folder");
  for (const auto& part : p) {
    if (part == "..") throw SceneError("/skin/mesh", "a mesh name may not contain '..'");
  }
  const bool upload = *p.begin() == "uploads";
  const std::string base = upload ? folders.uploads : folders.assets;
  if (base.empty()) {
    throw SceneError("/skin/mesh", "this server reads no mesh files (start it with --assets DIR, or upload one)");
  }
  const fs::path full = upload ? fs::path(base) / p.lexically_relative("uploads") : fs::path(base) / p;
  std::error_code ec;
  const fs::path real = fs::weakly_canonical(full, ec), root = fs::weakly_canonical(base, ec);
  const auto rel = real.lexically_relative(root);
  if (ec || rel.empty() || *rel.begin() == "..") {
    throw SceneError("/skin/mesh", "'" + name + "' leads outside the mesh folder");
  }
  if (!fs::is_regular_file(real, ec)) throw SceneError("/skin/mesh", "no mesh named '" + name + "'");
  return real.string();
}

std::size_t BlockParticles(const Scene& sc) {
  double n = 0.0;
  for (const auto& b : sc.blocks) {
    const Eigen::Vector3d e = ((b.max - b.min) / sc.fluid.spacing).array().floor().max(1.0);
    n += e.x() * e.y() * e.z();
  }
  return n > 1e15 ? std::size_t(1e15) : static_cast<std::size_t>(n);
}

// A blood surface needs positions no finer than a sixth of its voxel (at most a twelfth off).
float MeshPrecision(const Simulation& sim) {
  const auto& surface = sim.GetScene().surface;
  return surface.enabled ? static_cast<float>(surface.voxel / 6.0) : kMeshPrecision;
}

std::string WoundPointerToBody(const std::string& pointer) {
  // "/wounds/3/stroke/1" → "/stroke/1": the body of POST .../wounds is one wound.
  if (pointer.rfind("/wounds/", 0) != 0) return pointer;
  const auto slash = pointer.find('/', 8);
  return slash == std::string::npos ? "" : pointer.substr(slash);
}

void WriteAll(int fd, const std::string& data, const std::string& path) {
  std::size_t done = 0;
  while (done < data.size()) {
    const ssize_t n = ::write(fd, data.data() + done, data.size() - done);
    if (n < 0) {
      if (errno == EINTR) continue;
      throw Error("cannot write '" + path + "': " + std::strerror(errno));
    }
    done += static_cast<std::size_t>(n);
  }
}

// temporary file, fsync, rename, fsync of the folder: a reader sees the old file or the new one.
void WriteAtomically(const std::string& path, const std::string& data) {
  const std::string tmp = path + ".tmp";
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) throw Error("cannot write '" + tmp + "': " + std::strerror(errno));
  try {
    WriteAll(fd, data, tmp);
    if (::fsync(fd) != 0) throw Error("cannot sync '" + tmp + "': " + std::strerror(errno));
  } catch (...) {
    ::close(fd);
    throw;
  }
  ::close(fd);
  if (std::rename(tmp.c_str(), path.c_str()) != 0) throw Error("cannot rename '" + tmp + "': " + std::strerror(errno));
  const int dir = ::open(fs::path(path).parent_path().c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dir >= 0) {
    ::fsync(dir);
    ::close(dir);
  }
}

std::uint32_t Crc32(const std::string& data) {
  boost::crc_32_type crc;
  crc.process_bytes(data.data(), data.size());
  return crc.checksum();
}

void PutU64(std::string& out, std::uint64_t v) {
  for (int k = 0; k < 8; ++k) out.push_back(static_cast<char>((v >> (8 * k)) & 0xFF));
}

std::uint64_t GetU64(const std::string& in, std::size_t at) {
  if (at + 8 > in.size()) throw InputError("truncated");
  std::uint64_t v = 0;
  for (int k = 0; k < 8; ++k) v |= static_cast<std::uint64_t>(static_cast<unsigned char>(in[at + k])) << (8 * k);
  return v;
}

}  // namespace

json ProblemJson(int status, const std::string& detail, const std::string& pointer) {
  static const std::map<int, const char*> titles = {
      {400, "Bad Request"},       {401, "Unauthorized"},          {403, "Forbidden"},
      {404, "Not Found"},         {405, "Method Not Allowed"},    {406, "Not Acceptable"},
      {408, "Request Timeout"},   {409, "Conflict"},              {413, "Content Too Large"},
      {415, "Unsupported Media Type"}, {422, "Unprocessable Content"}, {429, "Too Many Requests"},
      {431, "Request Header Fields Too Large"}, {500, "Internal Server Error"},
      {503, "Service Unavailable"}};
  const auto it = titles.find(status);
  json p = {{"type", "about:blank"}, {"title", it != titles.end() ? it->second : "Error"}, {"status", status},
            {"detail", detail}};
  if (!pointer.empty()) p["pointer"] = pointer;
  return p;
}

Reply ProblemReply(int status, const std::string& detail, const std::string& pointer) {
  return Reply{status, ProblemJson(status, detail, pointer), ""};
}

Scene LoadClientScene(const json& doc, const MeshFolders& folders) {
  if (!doc.is_object()) throw SceneError("", "a scene is a JSON object");
  json d = doc;
  std::string mesh_path;
  if (d.contains("skin") && d["skin"].is_object() && d["skin"].contains("mesh") && d["skin"]["mesh"].is_string() &&
      !d["skin"]["mesh"].get<std::string>().empty()) {
    mesh_path = ResolveMeshName(d["skin"]["mesh"].get<std::string>(), folders);
  }
  // LoadScene reads a relative mesh name from its base folder: give it the checked file's folder.
  const std::string base = mesh_path.empty() ? "." : fs::path(mesh_path).parent_path().string();
  if (!mesh_path.empty()) d["skin"]["mesh"] = fs::path(mesh_path).filename().string();
  Scene sc = LoadScene(d, base);
  if (!mesh_path.empty()) sc.resolved["skin"]["mesh"] = doc["skin"]["mesh"];
  return sc;
}

// ---------------------------------------------------------------------------------------------
// Session

Session::Session(std::string id, std::unique_ptr<Simulation> sim, std::string created)
    : id_(std::move(id)), created_(std::move(created)), sim_(std::move(sim)) {
  if (sim_->SkinField()) skin_ = SkinSurface(sim_->SkinField()->Mesh());
  sim_->SetSurfaceWanted(false);
  RefreshSnapshot();
}

void Session::RefreshSnapshot() {
  json wounds = json::array();
  for (const auto& w : sim_->Wounds()) wounds.push_back(w.ToJson());
  json snap = {{"id", id_},
               {"created", created_},
               {"sim_time", sim_->Time()},
               {"frame", sim_->Frame()},
               {"steps", sim_->TotalSteps()},
               {"particles", sim_->Particles().Size()},
               {"wounds", std::move(wounds)},
               {"scene", sim_->GetScene().resolved}};
  std::lock_guard lock(mu_);
  snap["stats"] = last_stats_ ? last_stats_->ToJson() : json(nullptr);
  snapshot_ = std::move(snap);
}

json Session::State() const {
  std::lock_guard lock(mu_);
  json s = snapshot_;
  s["state"] = run_state_ == RunState::kRunning ? "running" : run_state_ == RunState::kFailed ? "failed" : "paused";
  if (run_state_ == RunState::kRunning) {
    s["run"] = json::object();
    if (std::isfinite(target_.until)) s["run"]["until"] = target_.until;
    if (target_.steps >= 0) s["run"]["steps_until"] = target_.steps;
  } else {
    s["run"] = nullptr;
  }
  s["problem"] = problem_;
  std::size_t watching = 0;
  for (const auto& v : viewers_) watching += v.expired() ? 0 : 1;
  s["viewers"] = watching;
  return s;
}

json Session::Summary() const {
  const json s = State();
  return {{"id", s["id"]}, {"state", s["state"]}, {"sim_time", s["sim_time"]}, {"frame", s["frame"]},
          {"particles", s["particles"]}, {"viewers", s["viewers"]}, {"created", s["created"]}};
}

void Session::AddViewer(const std::shared_ptr<Viewer>& viewer) {
  std::lock_guard lock(mu_);
  viewers_.push_back(viewer);
}

void Session::RemoveViewer(const Viewer* viewer) {
  // A viewer's last reference must not drop while mu_ is held: its destructor comes back here.
  std::vector<std::shared_ptr<Viewer>> held;
  std::lock_guard lock(mu_);
  std::erase_if(viewers_, [&](const std::weak_ptr<Viewer>& w) {
    auto v = w.lock();
    const bool gone = !v || v.get() == viewer;
    held.push_back(std::move(v));
    return gone;
  });
}

void Session::Post(std::function<void(Simulation&)> command) {
  std::lock_guard lock(mu_);
  commands_.push_back(std::move(command));
}

bool Session::HasWork() const {
  return !deleted_ && (!commands_.empty() || (run_state_ == RunState::kRunning && !waiting_));
}

void Session::Broadcast(const std::string& message) {
  auto shared = std::make_shared<const std::string>(message);
  std::vector<std::shared_ptr<Viewer>> live;
  {
    std::lock_guard lock(mu_);
    for (const auto& w : viewers_) {
      if (auto v = w.lock()) live.push_back(std::move(v));
    }
  }
  for (const auto& v : live) v->SendControl(shared);
}

void Session::Publish(const FrameStats* stats) {
  std::vector<std::shared_ptr<Viewer>> live;
  {
    std::lock_guard lock(mu_);
    if (stats) last_stats_ = *stats;
    for (const auto& w : viewers_) {
      if (auto v = w.lock()) live.push_back(std::move(v));
    }
  }
  RefreshSnapshot();
  const SurfaceMesh& surface = sim_->Surface();
  const bool fresh = !live.empty() && last_stats_;
  if (!fresh) return;
  // One encoding per format a viewer wants, shared by all of them.
  auto mesh = std::make_shared<const SurfaceMesh>(surface);
  std::map<StreamFormat, std::shared_ptr<const std::string>> encoded;
  for (const auto& v : live) {
    const StreamFormat f = v->Format();
    auto& e = encoded[f];
    if (!e) {
      e = std::make_shared<const std::string>(
          EncodeFrameMessage(static_cast<std::uint64_t>(sim_->Frame()), *last_stats_, *mesh, f.encoding,
                             MeshPrecision(*sim_), f.particles ? &sim_->Particles() : nullptr));
    }
  }
  {
    std::lock_guard lock(mu_);
    mesh_ = mesh;
    mesh_frame_ = sim_->Frame();
    last_frame_ = encoded;
  }
  for (const auto& v : live) v->SendFrame(encoded[v->Format()]);
}

bool Session::Work(Registry& registry) {
  std::deque<std::function<void(Simulation&)>> commands;
  {
    std::lock_guard lock(mu_);
    if (deleted_) return false;
    commands.swap(commands_);
  }
  for (auto& c : commands) c(*sim_);
  bool running;
  {
    std::lock_guard lock(mu_);
    running = run_state_ == RunState::kRunning;
  }
  if (running) {
    bool watched = false;
    std::vector<std::shared_ptr<Viewer>> held;  // released after mu_ (see RemoveViewer)
    {
      std::lock_guard lock(mu_);
      waiting_ = false;
      for (const auto& w : viewers_) {
        auto v = w.lock();
        if (!v) continue;
        held.push_back(v);
        watched = true;
        // A lossless viewer with a full window holds the session until it catches up (Resume).
        if (v->Lossless() && v->Backlog() >= Viewer::kLosslessWindow) waiting_ = true;
      }
      if (waiting_) return false;
    }
    sim_->SetSurfaceWanted(watched);
    std::string stop_reason;
    int stop_status = 0;
    try {
      const FrameStats st = sim_->AdvanceFrame();
      registry.metrics_.frames += 1;
      registry.metrics_.steps += static_cast<std::uint64_t>(st.steps);
      if (st.steps > 0) registry.metrics_.ObserveSteps(st.wall_time / static_cast<double>(st.steps), st.steps);
      Publish(&st);
      if (st.particles > registry.limits_.max_particles) {
        stop_status = 409;
        stop_reason = "the session has " + std::to_string(st.particles) + " particles, more than this server's " +
                      std::to_string(registry.limits_.max_particles) + " (--max-particles); it is paused";
      }
    } catch (const DivergenceError& e) {
      stop_status = 500;
      stop_reason = std::string("the simulation diverged and stopped: ") + e.what();
    } catch (const std::exception& e) {
      stop_status = 500;
      stop_reason = std::string("the simulation stopped: ") + e.what();
    }
    bool paused_now = false;
    {
      std::lock_guard lock(mu_);
      if (stop_status) {
        run_state_ = stop_status == 500 ? RunState::kFailed : RunState::kPaused;
        problem_ = ProblemJson(stop_status, stop_reason);
        paused_now = true;
      } else if (sim_->Time() >= target_.until - 1e-12 ||
                 (target_.steps >= 0 && sim_->TotalSteps() >= target_.steps)) {
        if (run_state_ == RunState::kRunning) run_state_ = RunState::kPaused;
        paused_now = true;
      }
    }
    if (stop_status) Broadcast(EncodeProblemMessage(stop_status, ProblemJson(stop_status, "")["title"], stop_reason));
    if (paused_now) {
      registry.Checkpoint(*this);
      Broadcast(EncodeStateMessage(State()));
    } else if (registry.limits_.checkpoint_every > 0 &&
               sim_->Time() - last_checkpoint_ >= registry.limits_.checkpoint_every) {
      registry.Checkpoint(*this);
    }
  }
  std::lock_guard lock(mu_);
  return HasWork();
}

// ---------------------------------------------------------------------------------------------
// Registry

Registry::Registry(SessionLimits limits, MeshFolders folders, std::string data_dir, Metrics& metrics)
    : limits_(limits), folders_(std::move(folders)), data_dir_(std::move(data_dir)), metrics_(metrics) {
  if (!data_dir_.empty()) fs::create_directories(fs::path(data_dir_) / "sessions");
}

Registry::~Registry() {
  {
    std::lock_guard lock(mu_);
    stopping_ = true;
  }
  cv_.notify_all();
  for (auto& t : workers_) {
    if (t.joinable()) t.join();
  }
}

void Registry::Start(int workers) {
  for (int k = 0; k < std::max(1, workers); ++k) workers_.emplace_back([this] { WorkerLoop(); });
}

void Registry::WorkerLoop() {
  for (;;) {
    std::shared_ptr<Session> s;
    std::function<void()> task;
    {
      std::unique_lock lock(mu_);
      cv_.wait(lock, [this] { return stopping_ || !tasks_.empty() || !ready_.empty(); });
      if (stopping_) return;
      if (!tasks_.empty()) {
        task = std::move(tasks_.front());
        tasks_.pop_front();
      } else {
        s = std::move(ready_.front());
        ready_.pop_front();
      }
    }
    if (task) {
      task();
      continue;
    }
    bool more = false;
    try {
      more = s->Work(*this);
    } catch (const std::exception& e) {
      LogEvent({{"event", "session_error"}, {"session", s->Id()}, {"error", e.what()}});
    }
    std::lock_guard lock(mu_);
    {
      std::lock_guard slock(s->mu_);
      more = s->HasWork();  // commands may have come in while it worked
      s->queued_ = more;
    }
    if (more) {
      ready_.push_back(std::move(s));  // to the back: sessions take turns a frame at a time
      cv_.notify_one();
    }
  }
}

void Registry::Wake(const std::shared_ptr<Session>& s) {
  std::lock_guard lock(mu_);
  {
    std::lock_guard slock(s->mu_);
    if (s->queued_ || !s->HasWork()) return;
    s->queued_ = true;
  }
  ready_.push_back(s);
  cv_.notify_one();
}

std::size_t Registry::Count() const {
  std::lock_guard lock(mu_);
  return sessions_.size();
}

std::shared_ptr<Session> Registry::Find(const std::string& id) const {
  std::lock_guard lock(mu_);
  const auto it = sessions_.find(id);
  return it == sessions_.end() ? nullptr : it->second;
}

std::vector<std::shared_ptr<Session>> Registry::List() const {
  std::lock_guard lock(mu_);
  std::vector<std::shared_ptr<Session>> out;
  for (const auto& [id, s] : sessions_) out.push_back(s);
  return out;
}

void Registry::Create(const json& scene_doc, ReplyFn reply) {
  {
    std::lock_guard lock(mu_);
    if (sessions_.size() + creating_ >= limits_.max_sessions) {
      return reply(ProblemReply(429, "this server hosts " + std::to_string(limits_.max_sessions) +
                                         " sessions already (--max-sessions); delete one first"));
    }
    ++creating_;
    tasks_.push_back([this, scene_doc, reply = std::move(reply)] {
      Reply r;
      try {
        Scene sc = scene_doc.is_null() ? LoadScene(DefaultSceneJson()) : LoadClientScene(scene_doc, folders_);
        const std::size_t n = BlockParticles(sc);
        if (n > limits_.max_particles) {
          throw SceneError("/blocks", "the blocks hold " + std::to_string(n) + " particles, more than this server's " +
                                          std::to_string(limits_.max_particles) + " (--max-particles)");
        }
        auto sim = std::make_unique<Simulation>(std::move(sc), SimulationOptions{limits_.threads, nullptr});
        auto s = std::make_shared<Session>(NewId(), std::move(sim), NowIso());
        Checkpoint(*s);
        {
          std::lock_guard inner(mu_);
          sessions_[s->Id()] = s;
          metrics_.sessions = sessions_.size();
        }
        r = Reply{201, s->State(), "/api/v1/sessions/" + s->Id()};
      } catch (const SceneError& e) {
        r = ProblemReply(422, e.what(), e.Pointer().empty() ? "/" : e.Pointer());
      } catch (const InputError& e) {
        r = ProblemReply(422, e.what(), "/skin");
      } catch (const std::exception& e) {
        r = ProblemReply(500, std::string("the session could not be set up: ") + e.what());
      }
      {
        std::lock_guard inner(mu_);
        --creating_;
      }
      reply(std::move(r));
    });
  }
  cv_.notify_one();
}

bool Registry::Delete(const std::string& id) {
  std::shared_ptr<Session> s;
  {
    std::lock_guard lock(mu_);
    const auto it = sessions_.find(id);
    if (it == sessions_.end()) return false;
    s = it->second;
    sessions_.erase(it);
    metrics_.sessions = sessions_.size();
  }
  {
    std::lock_guard slock(s->mu_);
    s->deleted_ = true;
  }
  s->Broadcast(EncodeProblemMessage(410, "Gone", "the session was deleted"));
  std::vector<std::shared_ptr<Viewer>> live;
  {
    std::lock_guard slock(s->mu_);
    for (const auto& w : s->viewers_) {
      if (auto v = w.lock()) live.push_back(std::move(v));
    }
    s->viewers_.clear();
  }
  for (const auto& v : live) v->Finish();
  if (!data_dir_.empty()) {
    std::error_code ec;
    fs::remove(CheckpointPath(id), ec);
  }
  return true;
}

void Registry::Run(const std::shared_ptr<Session>& s, const json& body, ReplyFn reply) {
  if (!body.is_object()) return reply(ProblemReply(422, "the body is {\"until\": seconds} or {\"steps\": n}", "/"));
  for (const auto& [key, value] : body.items()) {
    if (key != "until" && key != "steps") return reply(ProblemReply(422, "unknown key '" + key + "'", "/" + key));
  }
  if (body.contains("until") && body.contains("steps")) {
    return reply(ProblemReply(422, "give either until or steps, not both", "/steps"));
  }
  double until = -1.0;
  long steps = -1;
  if (body.contains("until")) {
    const auto& u = body["until"];
    if (!u.is_number() || !std::isfinite(u.get<double>()) || u.get<double>() < 0 || u.get<double>() > 1e6) {
      return reply(ProblemReply(422, "until is a simulated time in seconds, 0 … 1e6", "/until"));
    }
    until = u.get<double>();
  }
  if (body.contains("steps")) {
    const auto& n = body["steps"];
    if (!n.is_number_integer() || n.get<long long>() < 1 || n.get<long long>() > 100000000) {
      return reply(ProblemReply(422, "steps is a whole number of time steps, 1 … 1e8", "/steps"));
    }
    steps = static_cast<long>(n.get<long long>());
  }
  {
    std::lock_guard lock(s->mu_);
    if (s->run_state_ == Session::RunState::kFailed) {
      return reply(ProblemReply(409, "the session failed and cannot run: " + s->problem_.value("detail", std::string())));
    }
  }
  s->Post([this, s, until, steps, reply](Simulation& sim) {
    {
      std::lock_guard lock(s->mu_);
      s->target_.until = until >= 0 ? until
                         : steps >= 0 ? std::numeric_limits<double>::infinity()
                                      : sim.GetScene().time.duration;
      s->target_.steps = steps >= 0 ? sim.TotalSteps() + steps : -1;
      const bool reached = sim.Time() >= s->target_.until - 1e-12;
      s->run_state_ = reached ? Session::RunState::kPaused : Session::RunState::kRunning;
      s->problem_ = nullptr;
      s->waiting_ = false;  // Work() looks at the lossless viewers again
    }
    const json state = s->State();
    s->Broadcast(EncodeStateMessage(state));
    reply(Reply{200, state, ""});
  });
  Wake(s);
}

void Registry::Pause(const std::shared_ptr<Session>& s, ReplyFn reply) {
  s->Post([this, s, reply](Simulation&) {
    {
      std::lock_guard lock(s->mu_);
      if (s->run_state_ == Session::RunState::kRunning) s->run_state_ = Session::RunState::kPaused;
    }
    Checkpoint(*s);
    const json state = s->State();
    s->Broadcast(EncodeStateMessage(state));
    reply(Reply{200, state, ""});
  });
  Wake(s);
}

void Registry::AddWound(const std::shared_ptr<Session>& s, const json& wound, ReplyFn reply) {
  if (!wound.is_object()) return reply(ProblemReply(422, "a wound is a JSON object with a stroke", "/"));
  s->Post([this, s, wound, reply](Simulation& sim) {
    Reply r;
    try {
      const WoundInfo info = sim.AddWound(wound);
      s->RefreshSnapshot();
      Checkpoint(*s);
      r = Reply{201, info.ToJson(), "/api/v1/sessions/" + s->Id()};
      s->Broadcast(EncodeStateMessage(s->State()));
    } catch (const SceneError& e) {
      // The body is one wound: name its fields from there ("/stroke/1", not "/wounds/3/stroke/1").
      std::string p = WoundPointerToBody(e.Pointer());
      if (p.empty()) p = "/";
      const std::string what = e.what();
      const std::string prefix = (e.Pointer().empty() ? std::string("/") : e.Pointer()) + ": ";
      r = ProblemReply(422, p + ": " + (what.rfind(prefix, 0) == 0 ? what.substr(prefix.size()) : what), p);
    } catch (const InputError& e) {
      r = ProblemReply(422, e.what(), "/");
    }
    reply(std::move(r));
  });
  Wake(s);
}

void Registry::Patch(const std::shared_ptr<Session>& s, const json& patch, ReplyFn reply) {
  if (!patch.is_object()) return reply(ProblemReply(422, "a merge patch (RFC 7396) of the scene is a JSON object", "/"));
  s->Post([this, s, patch, reply](Simulation& sim) {
    Reply r;
    try {
      json merged = sim.GetScene().resolved;
      merged.merge_patch(patch);
      const Scene next = LoadClientScene(merged, folders_);
      const auto fixed = NonLiveChanges(sim.GetScene().resolved, next.resolved);
      if (!fixed.empty()) {
        r = ProblemReply(409, fixed.front() + " cannot change while a session exists; create a new session for it",
                         fixed.front());
      } else {
        sim.UpdateParams(next);
        s->RefreshSnapshot();
        Checkpoint(*s);
        r = Reply{200, s->State(), ""};
        s->Broadcast(EncodeStateMessage(r.body));
      }
    } catch (const SceneError& e) {
      r = ProblemReply(422, e.what(), e.Pointer().empty() ? "/" : e.Pointer());
    } catch (const InputError& e) {
      r = ProblemReply(422, e.what(), "/");
    }
    reply(std::move(r));
  });
  Wake(s);
}

void Registry::Mesh(const std::shared_ptr<Session>& s, std::function<void(std::shared_ptr<const SurfaceMesh>)> done) {
  s->Post([s, done](Simulation& sim) {
    {
      std::lock_guard lock(s->mu_);
      if (s->mesh_ && s->mesh_frame_ == sim.Frame()) {
        auto m = s->mesh_;
        return done(m);
      }
    }
    auto m = std::make_shared<const SurfaceMesh>(sim.BuildSurface());
    {
      std::lock_guard lock(s->mu_);
      s->mesh_ = m;
      s->mesh_frame_ = sim.Frame();
      s->last_frame_.clear();
    }
    done(m);
  });
  Wake(s);
}

void Registry::Watch(const std::shared_ptr<Session>& s, const std::shared_ptr<Viewer>& viewer) {
  viewer->SendControl(std::make_shared<const std::string>(EncodeStateMessage(s->State())));
  s->AddViewer(viewer);
  std::weak_ptr<Viewer> weak = viewer;
  s->Post([s, weak](Simulation& sim) {
    auto v = weak.lock();
    if (!v) return;
    std::shared_ptr<const std::string> frame;
    std::shared_ptr<const SurfaceMesh> mesh;
    std::optional<FrameStats> stats;
    {
      std::lock_guard lock(s->mu_);
      if (s->mesh_frame_ == sim.Frame()) {
        const auto it = s->last_frame_.find(v->Format());
        if (it != s->last_frame_.end()) frame = it->second;
        mesh = s->mesh_;
      }
      stats = s->last_stats_;
    }
    if (!frame) {
      if (!mesh) mesh = std::make_shared<const SurfaceMesh>(sim.BuildSurface());
      FrameStats st = stats.value_or(FrameStats{});
      st.frame = sim.Frame();
      st.sim_time = sim.Time();
      st.particles = sim.Particles().Size();
      st.triangles = mesh->triangles.size();
      const StreamFormat f = v->Format();
      frame = std::make_shared<const std::string>(EncodeFrameMessage(static_cast<std::uint64_t>(sim.Frame()), st, *mesh,
                                                                     f.encoding, MeshPrecision(sim),
                                                                     f.particles ? &sim.Particles() : nullptr));
      std::lock_guard lock(s->mu_);
      s->mesh_ = mesh;
      s->mesh_frame_ = sim.Frame();
      s->last_frame_[f] = frame;
    }
    v->SendFrame(frame);
  });
  Wake(s);
}

void Registry::Resume(const std::shared_ptr<Session>& s) {
  {
    std::lock_guard lock(s->mu_);
    if (!s->waiting_) return;
    s->waiting_ = false;
  }
  Wake(s);
}

// ---------------------------------------------------------------------------------------------
// Checkpoints: magic, header JSON, engine state, CRC-32 of all before it.

std::string Registry::CheckpointPath(const std::string& id) const {
  return (fs::path(data_dir_) / "sessions" / (id + ".ckpt")).string();
}

void Registry::Checkpoint(Session& s) {
  if (data_dir_.empty()) return;
  try {
    std::ostringstream state;
    s.sim_->SaveState(state);
    const json header = {{"id", s.id_}, {"created", s.created_}, {"scene", s.sim_->GetScene().resolved},
                         {"sim_time", s.sim_->Time()}, {"written", NowIso()}};
    std::string data = kCheckpointMagic;
    const std::string h = header.dump(), blob = state.str();
    PutU64(data, h.size());
    data += h;
    PutU64(data, blob.size());
    data += blob;
    const std::uint32_t crc = Crc32(data);
    for (int k = 0; k < 4; ++k) data.push_back(static_cast<char>((crc >> (8 * k)) & 0xFF));
    WriteAtomically(CheckpointPath(s.id_), data);
    s.last_checkpoint_ = s.sim_->Time();
    metrics_.checkpoints += 1;
  } catch (const std::exception& e) {
    LogEvent({{"event", "checkpoint_failed"}, {"session", s.id_}, {"error", e.what()}});
  }
}

std::size_t Registry::Restore() {
  if (data_dir_.empty()) return 0;
  std::size_t restored = 0;
  for (const auto& entry : fs::directory_iterator(fs::path(data_dir_) / "sessions")) {
    if (entry.path().extension() != ".ckpt") continue;
    const std::string path = entry.path().string();
    try {
      std::ifstream in(path, std::ios::binary);
      const std::string data((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
      const std::size_t magic = sizeof(kCheckpointMagic) - 1;
      if (data.size() < magic + 20 || data.compare(0, magic, kCheckpointMagic) != 0) {
        throw InputError("not a bleedsim checkpoint");
      }
      std::uint32_t crc = 0;
      for (int k = 0; k < 4; ++k) crc |= static_cast<std::uint32_t>(static_cast<unsigned char>(data[data.size() - 4 + k])) << (8 * k);
      if (Crc32(data.substr(0, data.size() - 4)) != crc) throw InputError("checksum mismatch");
      const std::uint64_t hlen = GetU64(data, magic);
      if (magic + 8 + hlen + 8 > data.size() - 4) throw InputError("truncated");
      const json header = json::parse(data.substr(magic + 8, hlen));
      const std::uint64_t blen = GetU64(data, magic + 8 + hlen);
      if (magic + 16 + hlen + blen != data.size() - 4) throw InputError("truncated");
      std::istringstream blob(data.substr(magic + 16 + hlen, blen));
      const std::string id = header.at("id").get<std::string>();
      auto sim = std::make_unique<Simulation>(LoadClientScene(header.at("scene"), folders_),
                                              SimulationOptions{limits_.threads, nullptr});
      sim->RestoreState(blob);
      auto s = std::make_shared<Session>(id, std::move(sim), header.value("created", NowIso()));
      s->last_checkpoint_ = s->sim_->Time();
      std::lock_guard lock(mu_);
      sessions_[id] = s;
      metrics_.sessions = sessions_.size();
      ++restored;
      LogEvent({{"event", "session_restored"}, {"session", id}, {"sim_time", header.value("sim_time", 0.0)}});
    } catch (const std::exception& e) {
      metrics_.checkpoints_skipped += 1;
      LogEvent({{"event", "checkpoint_skipped"}, {"file", path}, {"reason", e.what()}});
    }
  }
  return restored;
}

void Registry::Drain() {
  {
    std::lock_guard lock(mu_);
    stopping_ = true;
  }
  cv_.notify_all();
  for (auto& t : workers_) {
    if (t.joinable()) t.join();
  }
  workers_.clear();
  for (const auto& s : List()) {
    {
      std::lock_guard lock(s->mu_);
      if (s->run_state_ == Session::RunState::kRunning) s->run_state_ = Session::RunState::kPaused;
    }
    Checkpoint(*s);
  }
}

}  // namespace bleedsim::server
