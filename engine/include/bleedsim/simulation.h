// A simulation: one scene's particles, skin and stage pipeline, stepped to frame times.
#pragma once

#include <bleedsim/particles.h>
#include <bleedsim/scene.h>
#include <bleedsim/skin.h>
#include <bleedsim/surface.h>
#include <bleedsim/wounds.h>

#include <nlohmann/json.hpp>

#include <functional>
#include <iosfwd>
#include <memory>
#include <string>
#include <utility>
#include <vector>

namespace bleedsim {

/// @brief Figures of one frame, with the names of DESIGN §3 (stats.jsonl, session state).
struct FrameStats {
  long frame = 0;
  double sim_time = 0.0;            ///< s
  double wall_time = 0.0;           ///< s spent stepping this frame
  double frame_wall_time = 0.0;     ///< s for the whole frame: stepping, the surface and these stats
                                    ///< (overlapped: finishing the last frame's surface, starting its own)
  long steps = 0;                   ///< steps in this frame
  double dt_min = 0.0;              ///< s
  double dt_mean = 0.0;             ///< s
  std::size_t particles = 0;
  std::size_t congealed = 0;        ///< of the particles, those frozen as scab (they no longer move)
  std::size_t emitted = 0;          ///< total so far (blocks and wounds)
  std::size_t removed = 0;          ///< total so far (left the domain)
  double bled_volume = 0.0;         ///< m³, blood emitted by wounds so far
  std::size_t inside_skin = 0;      ///< particles inside the skin (must be 0)
  double density_error_mean = 0.0;  ///< mean of max(ρ − ρ0, 0)/ρ0 over the moving particles (not scab)
  double density_error_max = 0.0;   ///< max of the same
  std::size_t triangles = 0;        ///< blood-surface triangles (0 without a surface stage, or overlapped)
  double kinetic_energy = 0.0;      ///< J
  double energy = 0.0;              ///< J, kinetic + gravitational (relative to the origin)
  double max_speed = 0.0;           ///< m/s
  int viscosity_iterations = 0;     ///< most conjugate-gradient iterations of a step (implicit viscosity)
  int pressure_iterations = 0;      ///< most iterations of a DFSPH solve
  std::vector<std::pair<std::string, double>> stages;  ///< seconds per stage in this frame

  nlohmann::json ToJson() const;
};

/// @brief Options that belong to the run, not the scene.
struct SimulationOptions {
  int threads = 0;  ///< worker threads for this simulation (0: all cores)
  /// @brief A skin built by BuildSkin() for this scene, to share one field between
  /// simulations; nullptr: the simulation builds its own.
  std::shared_ptr<const Skin> skin;
};

/// @brief Builds the skin field a scene needs (nullptr when the scene has no skin).
/// @throw MeshError for a mesh that cannot be read, is empty or degenerate.
std::shared_ptr<const Skin> BuildSkin(const Scene& scene);

namespace detail {
struct SimState;
class Stage;
}  // namespace detail

/// @brief One running scene. No globals: many Simulation objects may live in one process.
/// @code
///   bleedsim::Simulation sim(bleedsim::LoadScene(bleedsim::DefaultSceneJson()));
///   while (sim.Time() < 1.0) std::cout << sim.AdvanceFrame().ToJson() << "\n";
/// @endcode
class Simulation {
 public:
  /// @throw InputError for a scene the engine cannot set up (e.g. a periodic axis shorter
  /// than three kernel radii); MeshError for a bad skin.
  explicit Simulation(Scene scene, SimulationOptions options = {});
  ~Simulation();
  Simulation(const Simulation&) = delete;
  Simulation& operator=(const Simulation&) = delete;

  /// @brief Steps to the next frame time exactly and returns that frame's stats.
  /// @throw DivergenceError on NaN or Inf; Cancelled when the interrupter asks to stop.
  FrameStats AdvanceFrame();
  /// @brief Takes one step of at most `t_limit − Time()` seconds.
  void Step(double t_limit);

  double Time() const;
  long Frame() const;
  long TotalSteps() const;
  /// @brief The time of frame k: k / fps.
  double FrameTime(long k) const;
  const ParticleStore& Particles() const;
  const Scene& GetScene() const;
  /// @brief The skin's distance field; nullptr when the scene has no skin.
  const Skin* SkinField() const;
  double ParticleMass() const;      ///< kg
  double KernelRadius() const;      ///< h, m
  double SpeedOfSound() const;      ///< m/s, the one the pressure model uses
  /// @brief Bytes the particle columns and the neighbour grid hold (capacity).
  std::size_t MemoryBytes() const;
  /// @brief Mean number of neighbours per moving particle in the last grid build (congealed scab
  /// has no list of its own).
  double MeanNeighbors() const;
  /// @brief Names of the stages this scene assembled, in step order.
  std::vector<std::string> StageNames() const;
  /// @brief Computes density and layers of the current state without stepping (for tests).
  void UpdateDerived();
  /// @brief Adds a wound to the running simulation (the object of one `wounds` entry); it
  /// opens at its `start` (at once when that has passed). Call it between steps, from the
  /// thread that steps.
  /// @return the wound with its projected path.
  /// @throw SceneError naming the bad key or stroke point ("/wounds/3/stroke/1"), or a scene
  /// without a skin.
  WoundInfo AddWound(const nlohmann::json& wound);
  /// @brief The blood surface of the last frame (empty before the first, or without a
  /// `surface` section).
  const SurfaceMesh& Surface() const;
  /// @brief Builds the blood surface of the current state now and returns it (also what
  /// Surface() returns next), for a mesh asked for while frames build none
  /// (SetSurfaceWanted(false)). Empty without a `surface` section.
  const SurfaceMesh& BuildSurface();
  /// @brief Whether frames build the surface (when the scene has one); a server turns it off
  /// while no one watches. On by default.
  void SetSurfaceWanted(bool wanted);
  /// @brief Builds each frame's surface while the next frame steps, on the same threads (they
  /// take its work where the steps leave them waiting; 8–14 % less wall time a frame in the
  /// default scene at 45 s on 2 threads). AdvanceFrame() then copies the frame's particles, starts its
  /// surface and first finishes the last frame's: after it returns, Surface() is the surface of
  /// the frame before (SurfaceFrame()), and the frame's own stats have no triangles and no
  /// "surface" stage (SurfaceSeconds() has its build time once it is finished). FinishSurface()
  /// finishes the last one. The stages' seconds then include the surface work their threads
  /// took while waiting. Off by default; on one thread it stays off.
  void SetSurfaceOverlap(bool overlap);
  bool SurfaceOverlapped() const;
  /// @brief Waits for the frame's surface that is building (SetSurfaceOverlap) and makes it
  /// Surface(); returns Surface() at once when none is.
  /// @throw what building it threw.
  const SurfaceMesh& FinishSurface();
  /// @brief The frame whose surface Surface() is (0 before the first).
  long SurfaceFrame() const;
  /// @brief Wall time, s, that building Surface() took.
  double SurfaceSeconds() const;
  /// @brief Every wound, in the order they were made.
  std::vector<WoundInfo> Wounds() const;
  /// @brief A function polled between stages; returning true cancels the step.
  void SetInterrupter(std::function<bool()> interrupted);

  /// @brief Writes what is needed to resume this simulation exactly: time, frame and step
  /// counters, emitted/removed/bled counters, next particle id, every particle column, and each
  /// wound model's internal state (in-vivo particles, held volumes, open fractions, its
  /// counters). Binary, little-endian, versioned with a magic header (version 2; version 1, without
  /// the viscous_a column, is read with it zero); about 110 bytes a particle and 36 an in-vivo
  /// particle. The scene is not written: keep GetScene().resolved
  /// beside it. Call it between steps.
  /// @code
  ///   std::ostringstream out;
  ///   sim.SaveState(out);
  ///   bleedsim::Simulation copy(bleedsim::LoadScene(sim.GetScene().resolved));
  ///   std::istringstream in(out.str());
  ///   copy.RestoreState(in);  // copy now steps on as sim does
  /// @endcode
  void SaveState(std::ostream& out) const;
  /// @brief Restores a state SaveState() wrote, into a simulation built from the same scene (the
  /// same wounds, in the same order, including wounds added with AddWound — their params are in
  /// GetScene()). What each step derives (the neighbour grid) is rebuilt; the last frame's
  /// surface is dropped (Surface() is empty until the next frame or BuildSurface()). On error
  /// the simulation is left as it was.
  /// @throw InputError naming what does not match (magic, version, particle spacing, particle
  /// count vs columns, wound count, a wound's cut) or a truncated stream.
  void RestoreState(std::istream& in);
  /// @brief Applies a scene that differs from GetScene() only in live keys (see NonLiveChanges
  /// and the `live` column of docs/scene.md), between steps. Stages are rebuilt from the new
  /// values; wound models and particle state are kept, except that every particle's μ follows
  /// a new /fluid/viscosity or hardening curve at once. The speed of sound stays the one chosen
  /// at construction (see /gravity).
  /// @param next a scene from LoadScene(), e.g. of GetScene().resolved merge-patched with the
  /// change; its wounds must equal the running ones (AddWound's included).
  /// @throw SceneError (an InputError) naming the first key that differs and may not change
  /// live; the simulation is then left as it was.
  void UpdateParams(const Scene& next);

 private:
  void AddWoundModel(const WoundParams& wound, int index);
  /// @brief Copies the frame's particles and starts building their surface (SetSurfaceOverlap).
  void StartSurface();
  /// @brief Creates the scene's stage pipeline anew, keeping the wounds stage (it holds the
  /// wound models), links the implicit solvers into the integration, and sets what steps take
  /// from the scene (the freeze threshold).
  void AssembleStages();
  /// @brief One step of Step(), the wounds' models left running beside the next one.
  void StepStages(double t_limit);
  /// @brief Waits for the wounds' models (see StepStages()).
  void JoinWounds();

  std::unique_ptr<detail::SimState> state_;
  std::vector<std::unique_ptr<detail::Stage>> stages_;
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// @brief Projects every wound of a scene onto its skin, as a Simulation would, without setting
/// one up (no distance field, no particles): for checking a scene.
/// @return each wound with its projected path (rates zero).
/// @throw SceneError naming a stroke point off the skin, or wounds without a skin; MeshError.
std::vector<WoundInfo> ProjectWounds(const Scene& scene);

/// @brief Writes the particles as binary little-endian PLY: x y z vx vy vz hardening layer mu.
/// @throw Error when the file cannot be written.
void WriteParticlesPly(const std::string& path, const ParticleStore& particles,
                       const HardeningParams& hardening);

/// @brief The exported hardening value of paper §2.3: clamp((timer − t_start)/(t_c − t_start)).
double HardeningValue(double timer, const HardeningParams& hardening);

}  // namespace bleedsim
