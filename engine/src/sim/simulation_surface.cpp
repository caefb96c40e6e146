// The blood surface of a Simulation's frames: built at the frame time, or from a copy of the
// frame's particles while the next frame steps (SetSurfaceOverlap).
#include <bleedsim/simulation.h>

#include "sim/simulation_impl.h"

#include <chrono>
#include <limits>

namespace bleedsim {
namespace {

// What the surface of the state now is built from: positions, hardening (none without the
// stage) and the scab's still marks (none where nothing freezes).
void GatherSurfaceInput(const detail::SimState& s, const Scene& sc, detail::SurfaceInput& in) {
  in.x = s.ps.x;
  in.hardening.clear();
  if (sc.hardening.enabled) {
    in.hardening.resize(s.ps.Size());
    for (std::size_t i = 0; i < s.ps.Size(); ++i) {
      in.hardening[i] = static_cast<float>(HardeningValue(s.ps.timer[i], sc.hardening));
    }
  }
  // Scab stays put: the surface keeps its share of the field apart.
  in.still.clear();
  if (s.freeze_threshold < std::numeric_limits<float>::infinity()) {
    in.still.resize(s.ps.Size());
    for (std::size_t i = 0; i < s.ps.Size(); ++i) in.still[i] = s.IsFrozen(i) ? 1 : 0;
  }
  in.options = SurfaceOptions{sc.surface.voxel, sc.surface.particle_radius, sc.surface.support,
                              sc.surface.smoothing, sc.surface.skin_overlap};
  in.skin = s.skin.get();
}

SurfaceMesh Extract(const detail::SurfaceInput& in, SurfaceFieldCache& cache) {
  return ExtractSurface(in.x, in.hardening, in.options, in.skin, &cache, in.still.empty() ? nullptr : &in.still);
}

double SecondsSince(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace

const SurfaceMesh& Simulation::Surface() const { return impl_->surface; }
long Simulation::SurfaceFrame() const { return impl_->surface_frame; }
double Simulation::SurfaceSeconds() const { return impl_->surface_seconds; }

const SurfaceMesh& Simulation::BuildSurface() {
  FinishSurface();  // a frame's surface still building shares the field cache
  impl_->surface_frame = impl_->frame;
  impl_->surface_seconds = 0.0;
  if (!impl_->scene.surface.enabled) {
    impl_->surface = SurfaceMesh{};
    return impl_->surface;
  }
  const auto t0 = std::chrono::steady_clock::now();
  detail::SurfaceInput& in = impl_->surface_input;
  GatherSurfaceInput(*state_, impl_->scene, in);
  impl_->surface_cache.Recycle(std::move(impl_->surface));
  impl_->surface = impl_->arena.execute([&] { return Extract(in, impl_->surface_cache); });
  impl_->surface_seconds = SecondsSince(t0);
  return impl_->surface;
}

void Simulation::SetSurfaceWanted(bool wanted) { impl_->surface_wanted = wanted; }

void Simulation::SetSurfaceOverlap(bool overlap) {
  FinishSurface();
  // On one thread there is nothing to build it beside the steps.
  impl_->surface_overlap = overlap && impl_->arena.max_concurrency() > 1;
}

bool Simulation::SurfaceOverlapped() const { return impl_->surface_overlap; }

void Simulation::StartSurface() {
  Impl& impl = *impl_;
  GatherSurfaceInput(*state_, impl.scene, impl.surface_input);
  impl.surface_input.frame = impl.frame;
  // The steps' threads take its work where they would wait; it touches the copy, the skin (read
  // only) and the field cache, which nothing else does until FinishSurface().
  impl.arena.execute([&impl] {
    impl.surface_task.run([&impl] {
      const auto t0 = std::chrono::steady_clock::now();
      impl.surface_built = Extract(impl.surface_input, impl.surface_cache);
      impl.surface_built_seconds = SecondsSince(t0);
    });
  });
  impl.surface_building = true;  // only once it runs: a failed start leaves nothing to finish
}

const SurfaceMesh& Simulation::FinishSurface() {
  Impl& impl = *impl_;
  if (!impl.surface_building) return impl.surface;
  impl.surface_building = false;
  impl.arena.execute([&impl] { impl.surface_task.wait(); });  // rethrows the build's error
  // The mesh before it goes back to the cache: its buffers take the next one.
  impl.surface_cache.Recycle(std::move(impl.surface));
  impl.surface = std::move(impl.surface_built);
  impl.surface_built = SurfaceMesh{};
  impl.surface_frame = impl.surface_input.frame;
  impl.surface_seconds = impl.surface_built_seconds;
  return impl.surface;
}

}  // namespace bleedsim
