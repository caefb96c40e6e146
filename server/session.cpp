// A session: its simulation, the snapshot clients read, its viewers, and one turn of its work.
#include "session.h"

#include <bleedsim/errors.h>

#include <algorithm>

namespace bleedsim::server {
using nlohmann::json;

// A blood surface needs positions no finer than a sixth of its voxel (at most a twelfth off).
float MeshPrecision(const Simulation& sim) {
  const auto& surface = sim.GetScene().surface;
  return surface.enabled ? static_cast<float>(surface.voxel / 6.0) : kMeshPrecision;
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

}  // namespace bleedsim::server
