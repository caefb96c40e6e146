// The registry of sessions: its worker pool, and the commands clients send to a session.
#include "log.h"
#include "session.h"

#include <bleedsim/errors.h>
#include <bleedsim/params.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <limits>
#include <random>

namespace bleedsim::server {
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

std::string NewId() {
  static std::mutex mu;
  static std::mt19937_64 rng{std::random_device{}()};
  std::lock_guard lock(mu);
  char id[17];
  std::snprintf(id, sizeof(id), "%016llx", static_cast<unsigned long long>(rng()));
  return std::string(id, 12);
}
std::size_t BlockParticles(const Scene& sc) {
  double n = 0.0;
  for (const auto& b : sc.blocks) {
    const Eigen::Vector3d e = ((b.max - b.min) / sc.fluid.spacing).array().floor().max(1.0);
    n += e.x() * e.y() * e.z();
  }
  return n > 1e15 ? std::size_t(1e15) : static_cast<std::size_t>(n);
}
std::string WoundPointerToBody(const std::string& pointer) {
  // "/wounds/3/stroke/1" → "/stroke/1": the body of POST .../wounds is one wound.
  if (pointer.rfind("/wounds/", 0) != 0) return pointer;
  const auto slash = pointer.find('/', 8);
  return slash == std::string::npos ? "" : pointer.substr(slash);
}
}  // namespace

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
