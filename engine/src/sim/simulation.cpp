// Simulation: sets up a scene (skin, domain, particles, constants), assembles its stage pipeline
// and steps it to frame times, measuring each stage.
#include <bleedsim/simulation.h>

#include "core/parallel.h"
#include "sim/simulation_impl.h"
#include "sim/stage_registry.h"
#include "sph/stages.h"
#include "wounds/wound_stage.h"

#include <bleedsim/errors.h>
#include <bleedsim/params.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <string>

namespace bleedsim {

using detail::SimState;


namespace {

// Expected speed: free fall over the scene's extent along gravity, or the fastest initial block.
double ExpectedSpeed(const Scene& scene, const Skin* skin) {
  const double g = scene.gravity.norm();
  double v = 0.0;
  double lo = std::numeric_limits<double>::max(), hi = -lo;
  const Vec3 down = g > 0 ? Vec3(scene.gravity / g) : Vec3::Zero();
  auto extend = [&](const Vec3& p) {
    lo = std::min(lo, down.dot(p));
    hi = std::max(hi, down.dot(p));
  };
  for (const auto& b : scene.blocks) {
    v = std::max(v, b.velocity.norm());
    for (int c = 0; c < 8; ++c) {
      extend(Vec3(c & 1 ? b.max.x() : b.min.x(), c & 2 ? b.max.y() : b.min.y(),
                  c & 4 ? b.max.z() : b.min.z()));
    }
  }
  if (skin) {
    Eigen::Vector3d smin, smax;
    skin->Mesh().Bounds(smin, smax);
    for (int c = 0; c < 8; ++c) {
      extend(Vec3(c & 1 ? smax.x() : smin.x(), c & 2 ? smax.y() : smin.y(),
                  c & 4 ? smax.z() : smin.z()));
    }
  }
  if (hi > lo) v = std::max(v, std::sqrt(2.0 * g * (hi - lo)));
  return v;
}

// The surface's sparse grid keys its bricks with 21 bits an axis: the voxel must not be too fine
// for the domain.
void CheckSurfaceVoxel(const SurfaceParams& surface, const DomainParams& domain) {
  if (!surface.enabled) return;
  const double reach = std::max(domain.min.cwiseAbs().maxCoeff(), domain.max.cwiseAbs().maxCoeff());
  if (reach / (8.0 * surface.voxel) > double(1 << 19)) {
    throw SceneError("/surface/voxel",
                     "is too fine for a domain reaching " + std::to_string(reach) + " m");
  }
}

}  // namespace

std::shared_ptr<const Skin> BuildSkin(const Scene& sc) {
  if (!sc.skin.enabled) return nullptr;
  const double h = sc.fluid.kernel_ratio * sc.fluid.spacing;
  const double voxel = sc.skin.voxel > 0 ? sc.skin.voxel : h;
  // The band covers the kernel and the adsorption cut-off, plus room for one step's motion.
  const double reach = std::max(h, sc.adsorption.enabled ? sc.adsorption.cutoff : 0.0);
  return std::make_shared<const Skin>(MakeSkinMesh(sc.skin, "."), voxel, reach + 2.0 * voxel);
}

std::vector<WoundInfo> ProjectWounds(const Scene& sc) {
  std::vector<WoundInfo> out;
  if (sc.wounds.empty()) return out;
  if (!sc.skin.enabled) throw SceneError("/wounds/0", "a wound needs a skin to cut; the scene has none");
  const TriangleMesh mesh = MakeSkinMesh(sc.skin, ".");
  for (std::size_t w = 0; w < sc.wounds.size(); ++w) {
    const WoundParams& p = sc.wounds[w];
    const detail::WoundPath path =
        detail::ProjectStroke(mesh, p, sc.fluid.spacing, "/wounds/" + std::to_string(w));
    out.push_back(detail::DescribeWound(static_cast<int>(w), p, path));
  }
  return out;
}

Simulation::Simulation(Scene scene, SimulationOptions options)
    : impl_(std::make_unique<Impl>(options.threads)) {
  impl_->scene = std::move(scene);
  Scene& sc = impl_->scene;
  const double spacing = sc.fluid.spacing;
  const double h = sc.fluid.kernel_ratio * spacing;

  // Skin first: the domain and the speed of sound depend on its extent.
  std::shared_ptr<const Skin> skin = options.skin ? options.skin : BuildSkin(sc);
  if (!sc.domain_given) {
    Eigen::Vector3d lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::max());
    Eigen::Vector3d hi = -lo;
    if (skin) skin->Mesh().Bounds(lo, hi);
    for (const auto& b : sc.blocks) {
      lo = lo.cwiseMin(b.min);
      hi = hi.cwiseMax(b.max);
    }
    if (!skin && sc.blocks.empty()) lo = hi = Eigen::Vector3d::Zero();
    sc.domain.min = lo - Vec3::Constant(sc.domain_margin + h);
    sc.domain.max = hi + Vec3::Constant(sc.domain_margin + h);
  }

  state_ = std::make_unique<SimState>(sc, h);
  SimState& s = *state_;
  s.skin = skin;
  s.spacing = spacing;
  s.h = h;
  s.rho0 = sc.fluid.rest_density;
  s.mass = detail::LatticeMass(s.kernels, spacing, s.rho0);
  const detail::LatticeSums sums = detail::LatticeOperatorSums(s.kernels, spacing, s.mass, s.rho0);
  s.pressure_correction = 1.0 / sums.pressure;
  s.viscosity_correction = 1.0 / sums.viscosity;
  s.min_skin_distance = 0.5 * spacing;
  s.sound_speed = sc.fluid.speed_of_sound > 0
                      ? sc.fluid.speed_of_sound
                      : std::max(2.0, 10.0 * ExpectedSpeed(sc, skin.get()));
  if (sc.fluid.pressure == "mcg03" && sc.fluid.stiffness > 0) s.sound_speed = std::sqrt(sc.fluid.stiffness);
  for (int a = 0; a < 3; ++a) s.any_wall |= sc.domain.boundary[a] == AxisBoundary::kWall;
  if (skin || s.any_wall) s.wall.emplace(s.kernels, spacing, s.mass, s.rho0);
  CheckSurfaceVoxel(sc.surface, sc.domain);

  // Fill the blocks with particles on a lattice; drop those inside or touching the skin.
  std::size_t lattice_points = 0;
  for (const auto& b : sc.blocks) {
    const Eigen::Vector3d ext = (b.max - b.min) / spacing;
    lattice_points += static_cast<std::size_t>(std::max(1.0, std::floor(ext.x() + 1e-9))) *
                      static_cast<std::size_t>(std::max(1.0, std::floor(ext.y() + 1e-9))) *
                      static_cast<std::size_t>(std::max(1.0, std::floor(ext.z() + 1e-9)));
  }
  s.ps.ForEachColumn([&](std::string_view, auto& column) { column.reserve(lattice_points); });
  for (const auto& b : sc.blocks) {
    const Eigen::Vector3d ext = b.max - b.min;
    const int nx = std::max(1, static_cast<int>(std::floor(ext.x() / spacing + 1e-9)));
    const int ny = std::max(1, static_cast<int>(std::floor(ext.y() / spacing + 1e-9)));
    const int nz = std::max(1, static_cast<int>(std::floor(ext.z() / spacing + 1e-9)));
    for (int k = 0; k < nz; ++k) {
      for (int j = 0; j < ny; ++j) {
        for (int i = 0; i < nx; ++i) {
          const Vec3 x = b.min + spacing * Vec3(i + 0.5, j + 0.5, k + 0.5);
          if (skin) {
            const SkinSample q = skin->Query(x);
            if ((q.near && !q.on_rim && std::abs(q.distance) < s.min_skin_distance) ||
                (skin->IsClosed() && q.distance < 0)) {
              continue;
            }
          }
          if (((x - sc.domain.min).array() < 0).any() || ((x - sc.domain.max).array() > 0).any()) {
            continue;
          }
          const std::size_t n = s.ps.Size();
          s.ps.Resize(n + 1);
          s.ps.x[n] = x;
          s.ps.v[n] = b.velocity;
          s.ps.rho[n] = static_cast<float>(s.rho0);
          s.ps.mu[n] = static_cast<float>(sc.fluid.viscosity);
          s.ps.layer[n] = Layer::kInterior;
          s.ps.skin_n[n] = Eigen::Vector3f::UnitY();
          s.ps.id[n] = s.next_id++;
        }
      }
    }
  }
  s.emitted = s.ps.Size();
  if (skin) {
    for (std::size_t i = 0; i < s.ps.Size(); ++i) detail::UpdateSkinContact(s, i, false);
  }

  AssembleStages();
  for (std::size_t w = 0; w < sc.wounds.size(); ++w) {
    AddWoundModel(sc.wounds[w], static_cast<int>(w));
  }
}

void Simulation::AssembleStages() {
  SimState& s = *state_;
  const Scene& sc = impl_->scene;
  // The wounds stage holds the wound models and their state: it carries over (the scene lists
  // every wound, AddWound's too, so the names below include it).
  std::unique_ptr<detail::Stage> wounds;
  for (auto& stage : stages_) {
    if (stage.get() == impl_->wounds) wounds = std::move(stage);
  }
  stages_.clear();
  impl_->integrate = nullptr;
  impl_->wounds = nullptr;
  impl_->viscosity_index = impl_->integrate_index = impl_->pressure_index = -1;
  for (const auto& name : detail::StageNamesFor(sc)) {
    stages_.push_back(name == "wounds" && wounds ? std::move(wounds)
                                                 : detail::CreateStage(name, s));
    if (name == "integrate") impl_->integrate = static_cast<detail::Integrate*>(stages_.back().get());
    if (name == "wounds") impl_->wounds = static_cast<detail::WoundsStage*>(stages_.back().get());
    if (name == "viscosity") impl_->viscosity_index = static_cast<int>(stages_.size()) - 1;
    if (name == "integrate") impl_->integrate_index = static_cast<int>(stages_.size()) - 1;
  }
  impl_->stage_seconds.assign(stages_.size(), 0.0);
  s.want_pair_length = false;
  // The pairs' offsets for surface tension, hardening's colour gradient and the implicit
  // viscosity's preconditioner: where none of them runs (a dam break), they are not written.
  s.want_pair_delta = false;
  for (const auto& stage : stages_) {
    const std::string name = stage->Name();
    s.want_pair_delta = s.want_pair_delta || name == "surface_tension" || name == "hardening";
  }
  if (impl_->viscosity_index >= 0) {
    if (auto* implicit = dynamic_cast<detail::ViscosityWeiler2018*>(stages_[impl_->viscosity_index].get())) {
      impl_->integrate->SetImplicitViscosity(implicit);
      s.want_pair_delta = true;
    } else {
      s.want_pair_length = true;  // the explicit viscosity reads the pressure stage's distances
    }
  }
  for (std::size_t k = 0; k < stages_.size(); ++k) {
    if (auto* dfsph = dynamic_cast<detail::PressureDfsph*>(stages_[k].get())) {
      impl_->integrate->SetImplicitPressure(dfsph);
      impl_->pressure_index = static_cast<int>(k);
    }
  }
  s.freeze_threshold = sc.hardening.enabled && sc.hardening.freeze_congealed
                           ? static_cast<float>(sc.hardening.t_congealed)
                           : std::numeric_limits<float>::infinity();
}

void Simulation::UpdateParams(const Scene& next) {
  FinishSurface();  // the surface building now takes the scene's options and the cache
  const std::vector<std::string> fixed = NonLiveChanges(impl_->scene.resolved, next.resolved);
  if (!fixed.empty()) {
    std::string others;
    for (std::size_t k = 1; k < fixed.size(); ++k) others += (k > 1 ? ", " : "") + fixed[k];
    throw SceneError(fixed.front(),
                     "cannot change while a simulation runs; it needs a new one" +
                         (others.empty() ? std::string() : " (so do " + others + ")"));
  }
  Scene& sc = impl_->scene;
  CheckSurfaceVoxel(next.surface, sc.domain);
  // Assign into the scene the state refers to; keep the domain the constructor computed.
  const DomainParams domain = sc.domain;
  sc = next;
  sc.domain = domain;
  // μ follows the new viscosity (or hardening curve) now, not at the next hardening stage.
  SimState& s = *state_;
  for (std::size_t i = 0; i < s.ps.Size(); ++i) {
    s.ps.mu[i] = static_cast<float>(
        sc.hardening.enabled
            ? detail::HardeningUeda::Viscosity(sc.hardening, sc.fluid.viscosity, s.ps.timer[i])
            : sc.fluid.viscosity);
  }
  AssembleStages();
  if (impl_->wounds) impl_->wounds->SetViscosity(sc.fluid.viscosity);
}

void Simulation::AddWoundModel(const WoundParams& wound, int index) {
  SimState& s = *state_;
  const std::string pointer = "/wounds/" + std::to_string(index);
  if (!s.skin) throw SceneError(pointer, "a wound needs a skin to cut; the scene has none");
  detail::WoundPath path = detail::ProjectStroke(s.skin->Mesh(), wound, s.spacing, pointer);
  if (!impl_->wounds) {
    stages_.push_back(detail::CreateStage("wounds", s));
    impl_->wounds = static_cast<detail::WoundsStage*>(stages_.back().get());
    impl_->stage_seconds.push_back(0.0);
  }
  impl_->wounds->Add(std::make_unique<detail::WoundModel>(index, wound, std::move(path), s));
}

WoundInfo Simulation::AddWound(const nlohmann::json& wound) {
  const int index = impl_->wounds ? static_cast<int>(impl_->wounds->Wounds().size()) : 0;
  nlohmann::json resolved;
  const WoundParams params = LoadWound(wound, "/wounds/" + std::to_string(index), &resolved);
  AddWoundModel(params, index);
  impl_->scene.wounds.push_back(params);
  impl_->scene.resolved["wounds"].push_back(std::move(resolved));
  return impl_->wounds->Wounds().back()->Info();
}

std::vector<WoundInfo> Simulation::Wounds() const {
  std::vector<WoundInfo> out;
  if (!impl_->wounds) return out;
  for (const auto& w : impl_->wounds->Wounds()) out.push_back(w->Info());
  return out;
}

Simulation::~Simulation() {
  try {
    JoinWounds();
  } catch (const std::exception&) {
    // Its error was the step's; the simulation goes now.
  }
  try {
    FinishSurface();  // a frame's surface still building reads the state's skin and cache
  } catch (const std::exception&) {
    // Its error was the frame's; the simulation goes now.
  }
}

void Simulation::JoinWounds() {
  if (impl_->wounds) impl_->arena.execute([&] { impl_->wounds->Join(); });
}

void Simulation::Step(double t_limit) {
  try {
    StepStages(t_limit);
  } catch (...) {
    JoinWounds();
    throw;
  }
  JoinWounds();
}

void Simulation::StepStages(double t_limit) {
  SimState& s = *state_;
  s.t_limit = t_limit;
  const double solve_before = s.viscosity_seconds;
  const double pressure_before = s.pressure_seconds;
  impl_->arena.execute([&] {
    for (std::size_t k = 0; k < stages_.size(); ++k) {
      if (impl_->interrupted && impl_->interrupted()) throw Cancelled();
      const auto t0 = std::chrono::steady_clock::now();
      stages_[k]->Run(s);
      impl_->stage_seconds[k] +=
          std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    }
  });
  // The implicit solves run inside integrate: book their time to their own stages.
  auto rebook = [&](int stage, double seconds) {
    if (stage < 0 || impl_->integrate_index < 0) return;
    impl_->stage_seconds[impl_->integrate_index] -= seconds;
    impl_->stage_seconds[stage] += seconds;
  };
  rebook(impl_->viscosity_index, s.viscosity_seconds - solve_before);
  rebook(impl_->pressure_index, s.pressure_seconds - pressure_before);
  // Particles that left an open domain are removed and counted.
  auto& leaving = impl_->integrate->Leaving();
  leaving.resize(s.ps.Size(), 0);  // particles the wounds emitted this step stay
  if (std::find(leaving.begin(), leaving.end(), 1) != leaving.end()) {
    s.removed += s.ps.EraseIf(leaving);
  }
  s.t = (t_limit - (s.t + s.dt) < 1e-12 * std::max(1.0, t_limit)) ? t_limit : s.t + s.dt;
  ++s.step;
  ++impl_->total_steps;
}

FrameStats Simulation::AdvanceFrame() {
  SimState& s = *state_;
  const double target = FrameTime(impl_->frame + 1);
  std::fill(impl_->stage_seconds.begin(), impl_->stage_seconds.end(), 0.0);
  s.viscosity_iterations = 0;
  s.pressure_iterations = 0;
  FrameStats st;
  const auto t0 = std::chrono::steady_clock::now();
  st.dt_min = std::numeric_limits<double>::infinity();
  const double t_begin = s.t;
  // The wounds' models step beside the next step (StepStages()); the frame waits for the last.
  try {
    while (s.t < target) {
      StepStages(target);
      ++st.steps;
      st.dt_min = std::min(st.dt_min, s.dt);
    }
  } catch (...) {
    JoinWounds();
    throw;
  }
  JoinWounds();
  ++impl_->frame;
  st.wall_time = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  st.frame = impl_->frame;
  st.sim_time = s.t;
  st.dt_mean = st.steps > 0 ? (s.t - t_begin) / static_cast<double>(st.steps) : 0.0;
  if (st.steps == 0) st.dt_min = 0.0;
  st.particles = s.ps.Size();
  st.emitted = s.emitted;
  st.removed = s.removed;
  st.bled_volume = s.bled_volume;
  st.viscosity_iterations = s.viscosity_iterations;
  st.pressure_iterations = s.pressure_iterations;
  for (std::size_t k = 0; k < stages_.size(); ++k) {
    st.stages.emplace_back(stages_[k]->Name(), impl_->stage_seconds[k]);
  }
  if (impl_->scene.surface.enabled && impl_->surface_wanted) {
    // The surface is built once a frame, from the state at the frame time: now, or while the
    // next frame steps (the last frame's is finished first).
    if (impl_->surface_overlap) {
      FinishSurface();
      StartSurface();
    } else {
      st.triangles = BuildSurface().triangles.size();
      st.stages.emplace_back("surface", impl_->surface_seconds);
    }
  }

  // Error indicators and energies of the state at the frame time. The density error is the
  // flowing blood's: congealed scab is a solid that the pressure does not act on.
  struct Acc {
    double err_sum = 0, err_max = 0, ke = 0, pe = 0, v2 = 0;
    std::size_t inside = 0, fluid = 0;
  };
  const auto& ps = s.ps;
  const Vec3 g = impl_->scene.gravity;
  const Acc acc = impl_->arena.execute([&] {
    return detail::ParallelReduce(
        "frame_stats", ps.Size(), Acc{},
        [&](std::size_t i) {
          Acc a;
          if (!s.IsFrozen(i)) {
            a.err_sum = a.err_max = std::max(0.0, (ps.rho[i] - s.rho0) / s.rho0);
            a.fluid = 1;
          }
          a.v2 = ps.v[i].squaredNorm();
          a.ke = 0.5 * s.mass * a.v2;
          a.pe = -s.mass * g.dot(ps.x[i]);
          // Scab does not move, and was put outside the skin when it last did.
          if (s.skin && !s.IsFrozen(i)) {
            const SkinSample q = s.skin->Query(ps.x[i]);
            const bool inside = s.skin->IsClosed()
                                    ? q.distance < 0
                                    : (q.near && !q.on_rim && ps.side[i] * q.distance < 0);
            a.inside = inside ? 1 : 0;
          }
          return a;
        },
        [](Acc a, const Acc& b) {
          a.err_sum += b.err_sum;
          a.err_max = std::max(a.err_max, b.err_max);
          a.ke += b.ke;
          a.pe += b.pe;
          a.v2 = std::max(a.v2, b.v2);
          a.inside += b.inside;
          a.fluid += b.fluid;
          return a;
        });
  });
  st.density_error_mean = acc.fluid ? acc.err_sum / static_cast<double>(acc.fluid) : 0.0;
  st.congealed = ps.Size() - acc.fluid;
  st.density_error_max = acc.err_max;
  st.inside_skin = acc.inside;
  st.kinetic_energy = acc.ke;
  st.energy = acc.ke + acc.pe;
  st.max_speed = std::sqrt(acc.v2);
  st.frame_wall_time = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return st;
}

void Simulation::UpdateDerived() {
  SimState& s = *state_;
  const double dt = s.dt;
  s.dt = 0.0;
  bool has_density = false;
  for (const auto& stage : stages_) has_density |= std::string(stage->Name()) == "density";
  impl_->arena.execute([&] {
    for (auto& stage : stages_) {
      const std::string name = stage->Name();
      if (name == "neighbors" || name == "density" || name == "hardening") stage->Run(s);
      // With DFSPH the pressure stage's first pass takes the density; here, the density alone.
      if (name == "neighbors" && !has_density) detail::DensityMueller2003().Run(s);
    }
  });
  s.dt = dt;
}

double Simulation::Time() const { return state_->t; }
long Simulation::Frame() const { return impl_->frame; }
long Simulation::TotalSteps() const { return impl_->total_steps; }
double Simulation::FrameTime(long k) const { return static_cast<double>(k) / impl_->scene.time.fps; }
const ParticleStore& Simulation::Particles() const { return state_->ps; }
const Scene& Simulation::GetScene() const { return impl_->scene; }
const Skin* Simulation::SkinField() const { return state_->skin.get(); }
double Simulation::ParticleMass() const { return state_->mass; }
double Simulation::KernelRadius() const { return state_->h; }
double Simulation::SpeedOfSound() const { return state_->sound_speed; }
void Simulation::SetInterrupter(std::function<bool()> f) { impl_->interrupted = std::move(f); }

std::size_t Simulation::MemoryBytes() const { return state_->ps.Bytes() + state_->grid.Bytes(); }
double Simulation::MeanNeighbors() const {
  const auto& s = *state_;
  std::size_t pairs = 0, moving = 0;
  // Particles a wound emitted after the build have no list yet.
  const std::size_t listed = std::min(s.ps.Size(), s.grid.Listed());
  for (std::size_t i = 0; i < listed; ++i) {
    if (s.IsFrozen(i)) continue;
    pairs += s.grid.Neighbors(i).size();
    ++moving;
  }
  return moving ? static_cast<double>(pairs) / static_cast<double>(moving) : 0.0;
}

std::vector<std::string> Simulation::StageNames() const {
  std::vector<std::string> names;
  for (const auto& st : stages_) names.emplace_back(st->Name());
  if (impl_->scene.surface.enabled) names.emplace_back("surface");
  return names;
}

nlohmann::json FrameStats::ToJson() const {
  nlohmann::json stage_json = nlohmann::json::object();
  for (const auto& [name, seconds] : stages) stage_json[name] = seconds;
  return {{"frame", frame},
          {"sim_time", sim_time},
          {"wall_time", wall_time},
          {"frame_wall_time", frame_wall_time},
          {"steps", steps},
          {"dt_min", dt_min},
          {"dt_mean", dt_mean},
          {"particles", particles},
          {"congealed", congealed},
          {"emitted", emitted},
          {"removed", removed},
          {"bled_volume", bled_volume},
          {"inside_skin", inside_skin},
          {"density_error_mean", density_error_mean},
          {"density_error_max", density_error_max},
          {"triangles", triangles},
          {"kinetic_energy", kinetic_energy},
          {"energy", energy},
          {"max_speed", max_speed},
          {"viscosity_iterations", viscosity_iterations},
          {"pressure_iterations", pressure_iterations},
          {"stages", stage_json}};
}

}  // namespace bleedsim
