// bleedsim bench: throughput, real-time factor, memory per particle and seconds per stage.
#include "commands.h"

#include <bleedsim/simulation.h>

#include <malloc.h>

#include <chrono>
#include <fstream>
#include <iostream>
#include <algorithm>
#include <map>
#include <string>

namespace bleedsim::cli {
namespace {

// Resident set size now and at its peak, from /proc/self/status, in bytes.
std::size_t ProcStatusBytes(const std::string& key) {
  std::ifstream in("/proc/self/status");
  for (std::string line; std::getline(in, line);) {
    if (line.rfind(key + ":", 0) == 0) return std::stoull(line.substr(key.size() + 1)) * 1024;
  }
  return 0;
}

}  // namespace

// A cube of size³ water particles at rest in a closed box just larger than it (spacing 1 cm).
nlohmann::json CubeJson(int size) {
  const double dx = 0.01, side = size * dx;
  return {{"fluid", {{"spacing", dx}, {"rest_density", 1000.0}, {"viscosity", 0.001}, {"surface_tension", 0.0}}},
          {"blocks", {{{"min", {0.0, 0.0, 0.0}}, {"max", {side, side, side}}}}},
          {"gravity", {0.0, -9.81, 0.0}},
          {"domain", {{"min", {0.0, 0.0, 0.0}}, {"max", {side, 1.5 * side, side}}, {"boundary", {"wall", "wall", "wall"}}}},
          {"time", {{"duration", 0.02}, {"fps", 100.0}}}};
}

int BenchCommand(const BenchOptions& o) {
  SceneOptions so = o.scene;
  if (o.bench_case == "neighbors") {
    so.builtin = CubeJson(o.size);
  } else if (o.bench_case == "dambreak" || o.bench_case == "dambreak_fine") {
    so.builtin = DambreakJson(o.bench_case == "dambreak" ? 0.025 : 0.0125);  // its own 2 s
  } else {
    if (o.bench_case != "default") so.scene_path = o.bench_case;
    if (so.duration < 0) so.duration = 0.1;
  }
  Scene scene = LoadSceneWithOptions(so);
  const double duration = scene.time.duration;
  // The skin's field is shared between simulations (and its construction's transient memory is
  // not the particles'): build it first, then measure from there with a fresh peak.
  auto skin = BuildSkin(scene);
  const std::size_t skin_bytes = skin ? skin->FieldBytes() : 0;
  malloc_trim(0);  // return the field construction's freed memory, so RSS counts new pages only
  std::ofstream("/proc/self/clear_refs") << "5";
  const std::size_t rss_before = ProcStatusBytes("VmRSS");
  Simulation sim(std::move(scene), SimulationOptions{o.threads, skin});

  std::map<std::string, double> stages;
  long steps = 0;
  double wall = 0.0, frame_wall = 0.0;
  std::size_t particle_steps = 0;
  double error_sum = 0.0, error_max = 0.0;
  long frames = 0;
  // As `run` does: each frame's surface is built while the next one steps.
  sim.SetSurfaceOverlap(sim.GetScene().surface.enabled);
  long surfaces = 0;  // the frames whose surface time is counted
  auto count_surface = [&] {
    if (!sim.SurfaceOverlapped() || sim.SurfaceFrame() <= surfaces) return;
    stages["surface"] += sim.SurfaceSeconds();
    surfaces = sim.SurfaceFrame();
  };
  while (sim.Time() < duration - 1e-12) {
    const std::size_t n = sim.Particles().Size();
    const FrameStats st = sim.AdvanceFrame();
    steps += st.steps;
    wall += st.wall_time;
    frame_wall += st.frame_wall_time;
    particle_steps += n * static_cast<std::size_t>(st.steps);
    for (const auto& [name, sec] : st.stages) stages[name] += sec;
    count_surface();
    error_sum += st.density_error_mean;
    error_max = std::max(error_max, st.density_error_max);
    ++frames;
  }
  const auto finish0 = std::chrono::steady_clock::now();
  sim.FinishSurface();  // the last frame's
  frame_wall += std::chrono::duration<double>(std::chrono::steady_clock::now() - finish0).count();
  count_surface();
  const std::size_t peak = ProcStatusBytes("VmHWM");
  const std::size_t n = sim.Particles().Size();
  nlohmann::json out = {
      {"case", o.bench_case},
      {"particles", n},
      {"steps", steps},
      {"sim_s", sim.Time()},
      {"wall_s", wall},
      {"particle_steps_per_s", wall > 0 ? static_cast<double>(particle_steps) / wall : 0.0},
      {"frame_wall_s", frame_wall},
      {"realtime_factor", frame_wall > 0 ? sim.Time() / frame_wall : 0.0},  // meshing included
      {"peak_rss_bytes", peak},
      {"rss_before_particles_bytes", rss_before},
      {"skin_field_bytes", skin_bytes},
      {"engine_bytes_per_particle", n ? static_cast<double>(sim.MemoryBytes()) / static_cast<double>(n) : 0.0},
      {"mean_neighbors", sim.MeanNeighbors()},
      {"bytes_per_particle", n ? static_cast<double>(peak - std::min(peak, rss_before)) / static_cast<double>(n) : 0.0},
      {"stages", stages},
      {"density_error_mean", frames ? error_sum / static_cast<double>(frames) : 0.0},
      {"density_error_max", error_max},
      {"dt_mean", steps ? sim.Time() / static_cast<double>(steps) : 0.0},
  };
  if (stages.count("neighbors") && steps > 0 && stages["neighbors"] > 0) {
    // The neighbour search: its share of a step, and neighbour pairs found per second.
    const double seconds = stages["neighbors"];
    out["neighbors_s_per_step"] = seconds / static_cast<double>(steps);
    out["neighbor_pairs_per_s"] = sim.MeanNeighbors() * static_cast<double>(particle_steps) / seconds;
    out["neighbors_share"] = wall > 0 ? seconds / wall : 0.0;
  }
  if (o.json) {
    std::cout << out.dump(2) << "\n";
  } else {
    std::cout << o.bench_case << ": " << n << " particles, " << steps << " steps, " << wall
              << " s wall, " << out["particle_steps_per_s"].get<double>() / 1e6
              << " M particle-steps/s, " << out["bytes_per_particle"].get<double>()
              << " bytes/particle\n";
  }
  return 0;
}

}  // namespace bleedsim::cli
