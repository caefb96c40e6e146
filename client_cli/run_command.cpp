// bleedsim run: steps a scene to its duration, writing stats.jsonl and per-frame outputs.
#include "commands.h"
#include "outputs.h"
#include "progress.h"

#include <bleedsim/errors.h>
#include <bleedsim/simulation.h>

#include <chrono>
#include <cmath>
#include <optional>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>

namespace bleedsim::cli {
namespace {

}  // namespace

int RunCommand(const RunOptions& o) {
  SceneOptions so = o.scene;
  std::optional<MeshFormat> format;
  if (!o.format.empty()) {
    format = ParseMeshFormat(o.format);
    so.sets.insert(so.sets.begin(), "surface.enabled=true");  // meshes asked for: build them
  }
  Scene scene = LoadSceneWithOptions(so);
  std::error_code ec;
  std::filesystem::create_directories(o.out_dir, ec);
  if (ec) throw InputError("--out '" + o.out_dir + "' cannot be created: " + ec.message());
  std::ofstream stats(std::filesystem::path(o.out_dir) / "stats.jsonl");
  if (!stats) throw InputError("cannot write stats.jsonl in '" + o.out_dir + "'");

  const double duration = scene.time.duration;
  const HardeningParams hardening = scene.hardening;
  Simulation sim(std::move(scene), SimulationOptions{o.threads, nullptr});
  const long frames = static_cast<long>(std::llround(duration * sim.GetScene().time.fps));
  if (o.particles) WriteParticlesPly(FrameName(o.out_dir, "particles", 0, "ply"), sim.Particles(), hardening);
  // The wounds with their projected paths, once; each stats line carries their rates.
  nlohmann::json wounds = nlohmann::json::array();
  for (const auto& w : sim.Wounds()) wounds.push_back(w.ToJson());
  WriteWoundsJson(o.out_dir, wounds);

  // The camera of POV-Ray frames frames the wounds (or the initial blood), the same every frame.
  std::vector<Eigen::Vector3d> points(sim.Particles().x);
  for (const auto& w : sim.Wounds()) points.insert(points.end(), w.path.begin(), w.path.end());
  const CameraFocus focus = FocusOn(points);
  Progress progress(duration);
  double wall = 0.0;
  // Each frame's surface is built while the next frame steps: its stats line (with the surface's
  // triangles and build time) and its mesh are written once it is finished, a frame later; its
  // particles at once.
  sim.SetSurfaceOverlap(sim.GetScene().surface.enabled);
  struct Pending {
    long frame = 0;
    nlohmann::json line;
  };
  std::optional<Pending> pending;
  auto write = [&](long f, nlohmann::json& line, bool with_surface = true) {
    if (with_surface && sim.SurfaceOverlapped()) {
      line["triangles"] = sim.Surface().triangles.size();
      line["stages"]["surface"] = sim.SurfaceSeconds();
    }
    stats << line.dump() << "\n";
    stats.flush();
    if (format && with_surface) {
      WriteSurface(FrameName(o.out_dir, "frame", f, MeshFormatExtension(*format)), *format, sim.Surface(),
                   sim.SkinField() ? &sim.SkinField()->Mesh() : nullptr, focus);
    }
  };
  for (long f = 1; f <= frames; ++f) {
    FrameStats st;
    try {
      st = sim.AdvanceFrame();
    } catch (...) {
      // The frame before is whole: its line is written before the error goes out, with its mesh
      // where its surface was built (the frame may have finished it before the error came).
      if (pending) {
        try {
          if (sim.SurfaceFrame() != pending->frame) sim.FinishSurface();
        } catch (const std::exception&) {
          // Its surface failed too; the step's error is the one to report.
        }
        write(pending->frame, pending->line, sim.SurfaceFrame() == pending->frame);
      }
      throw;
    }
    wall += st.frame_wall_time;  // stepping, meshing and the figures: what the user waits for
    if (pending) write(pending->frame, pending->line);  // Surface() is now that frame's
    nlohmann::json line = st.ToJson();
    for (const auto& w : sim.Wounds()) {
      line["wounds"].push_back({{"index", w.index}, {"active", w.active}, {"rate", w.rate},
                                {"model_rate", w.model_rate}, {"bled_volume", w.bled_volume},
                                {"emitted", w.emitted}, {"in_vivo", w.in_vivo},
                                {"open_fraction", w.open_fraction}, {"held_volume", w.held_volume}});
    }
    if (o.particles) WriteParticlesPly(FrameName(o.out_dir, "particles", f, "ply"), sim.Particles(), hardening);
    pending = Pending{f, std::move(line)};
    if (!sim.SurfaceOverlapped()) {
      write(pending->frame, pending->line);
      pending.reset();
    }
    char detail[160];
    std::snprintf(detail, sizeof(detail), "t=%.3f/%.3f s frame %ld/%ld %zu particles %.2f s wall",
                  st.sim_time, duration, f, frames, st.particles, wall);
    progress.Update(st.sim_time, detail);
  }
  if (pending) {
    const auto t0 = std::chrono::steady_clock::now();
    sim.FinishSurface();  // the last frame's: the user waits for it too
    const double waited = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    wall += waited;
    pending->line["frame_wall_time"] = pending->line["frame_wall_time"].get<double>() + waited;
    write(pending->frame, pending->line);
  }
  progress.Finish();
  std::cout << "wrote " << frames << " frames to " << o.out_dir << " (" << wall << " s)\n";
  return 0;
}

}  // namespace bleedsim::cli
