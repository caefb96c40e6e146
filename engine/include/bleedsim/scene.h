// A scene: the validated, typed form of one scene JSON document (DESIGN §3).
#pragma once

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include <array>
#include <optional>
#include <string>
#include <vector>

namespace bleedsim {

using Vec3 = Eigen::Vector3d;

/// @brief Boundary behaviour of one axis of the domain.
enum class AxisBoundary { kOpen, kWall, kPeriodic };

struct SkinTransform {
  Vec3 translate = Vec3::Zero();   ///< m
  Vec3 rotate_deg = Vec3::Zero();  ///< degrees about x, then y, then z
  double scale = 1.0;
};

struct SkinParams {
  bool enabled = false;
  std::string shape;               ///< "forearm", "plane", "sphere", "box"; empty when `mesh`
  std::string mesh;                ///< a file assimp reads; empty when `shape`
  std::vector<double> size;        ///< shape size, m (meaning per shape, see docs/scene.md)
  SkinTransform transform;
  double voxel = 0.0;              ///< distance-field voxel, m (0: the kernel radius)
  double wetting = 1.0;            ///< 0 (beads up) … 1 (wets completely)
};

struct FluidParams {
  double spacing = 0.001;          ///< particle spacing, m
  double kernel_ratio = 2.0;       ///< support radius h over spacing
  double rest_density = 1060.0;    ///< kg/m³
  double viscosity = 0.0035;       ///< Pa·s
  double surface_tension = 0.055;  ///< N/m
  std::string pressure = "tait";   ///< "mcg03", "tait" or "dfsph"
  double pressure_tolerance = 0.001;  ///< dfsph: mean density error target
  double divergence_tolerance = 0.001;  ///< dfsph: divergence solve's mean dt·(Dρ/Dt)/ρ0 target
  int pressure_max_iterations = 100;  ///< dfsph: iteration cap per solve
  std::string viscosity_solver = "explicit";  ///< "explicit" or "implicit"
  double viscosity_tolerance = 1e-4;   ///< implicit: relative residual of the CG solve
  int viscosity_max_iterations = 100;  ///< implicit: CG iteration cap
  double stiffness = 0.0;          ///< mcg03 gas constant k, m²/s² (0: from the speed of sound)
  double speed_of_sound = 0.0;     ///< m/s (0: ten times the scene's expected speed)
  double artificial_viscosity = 0.05;  ///< Monaghan's α
};

struct Block {
  Vec3 min = Vec3::Zero();
  Vec3 max = Vec3::Zero();
  Vec3 velocity = Vec3::Zero();
};

struct AdsorptionParams {
  bool enabled = false;
  double k = 0.0;                  ///< m⁹/s² (acceleration × distance⁷)
  double d_adsorb = 0.0;           ///< m, < 0 keeps eq. (3) bounded
  double a_adsorb = 0.0;           ///< m/s²
  double cutoff = 0.0;             ///< m
};

struct HardeningParams {
  bool enabled = false;
  double t_start = 0.0;            ///< s of timer
  double t_congealed = 0.0;        ///< s of timer
  double mu_congealed = 0.0;       ///< Pa·s
  std::string curve = "linear";    ///< "linear" or "loglinear"
  double rate_surface = 1.0;
  double rate_subsurface = 0.5;
  double rate_interior = 0.1;
  double time_scale = 1.0;         ///< timer seconds per simulated second, besides the rates
  bool freeze_congealed = true;
};

/// @brief One wound as the scene gives it (paper §2.4): a stroke, a blade and a bleeding preset,
/// with the blade's and preset's values filled in where the scene leaves them out.
struct WoundParams {
  std::vector<Vec3> stroke;          ///< m, points near the skin, in order along the cut
  std::string blade = "knife";
  double width = 0.0;                ///< m, gaping width at the middle of the cut
  double depth = 0.0;                ///< m
  std::string bleeding = "venous";   ///< "capillary", "venous" or "arterial"
  double drive = 0.0;                ///< m/s², mean blood-pressure acceleration
  double pulsation = 0.0;            ///< relative amplitude of the cardiac wave
  double heart_rate = 72.0;          ///< beats per minute
  double start = 0.0;                ///< s
  double stop = 0.0;                 ///< s; infinity: never
  double max_projection_distance = 0.005;  ///< m
};

/// @brief The blood surface section; lengths resolved from the spacing where the scene gives null.
struct SurfaceParams {
  bool enabled = false;
  double voxel = 0.0;           ///< m
  double particle_radius = 0.0; ///< m
  double support = 0.0;         ///< m
  int smoothing = 0;            ///< Taubin passes
  double skin_overlap = 0.0;    ///< m
};

struct DomainParams {
  Vec3 min = Vec3::Zero();
  Vec3 max = Vec3::Zero();
  std::array<AxisBoundary, 3> boundary{AxisBoundary::kOpen, AxisBoundary::kOpen,
                                       AxisBoundary::kOpen};
  Vec3 wall_velocity = Vec3::Zero();  ///< m/s, of the wall faces at `max` (tangential part)
};

struct TimeParams {
  double duration = 5.0;           ///< s
  double fps = 30.0;               ///< frames per second
  double cfl = 0.4;
  /// The CFL's speed (`cfl_speed`): each particle's own; its speed against its neighbours and,
  /// within reach, the skin and the walls (a drop falling clear of everything takes long steps;
  /// bodies of fluid approaching from beyond h do not see each other); or of that only the part
  /// that closes a gap (pairs and boundaries that part or slide past each other set no step).
  enum class CflSpeed { kAbsolute, kRelative, kApproach };
  CflSpeed cfl_speed = CflSpeed::kAbsolute;
  double max_dt = 0.002;           ///< s
};

/// @brief A validated scene. Built only by LoadScene(), so every value is in range.
struct Scene {
  SkinParams skin;
  FluidParams fluid;
  std::vector<Block> blocks;
  AdsorptionParams adsorption;
  HardeningParams hardening;
  std::vector<WoundParams> wounds;
  SurfaceParams surface;
  Vec3 gravity{0.0, -9.81, 0.0};
  DomainParams domain;             ///< resolved: an absent domain is computed from skin and fluid
  bool domain_given = false;
  double domain_margin = 0.05;     ///< m, around skin and fluid when min/max are not given
  TimeParams time;
  nlohmann::json resolved;         ///< the whole scene with every key and value
};

/// @brief Validates a scene document and fills every default.
/// @param doc the scene JSON (an object).
/// @param base_dir folder that relative mesh paths are read from.
/// @throw SceneError naming the JSON pointer of an unknown key or a bad value.
/// @code
///   Scene scene = LoadScene(nlohmann::json::parse(text), ".");
/// @endcode
Scene LoadScene(const nlohmann::json& doc, const std::string& base_dir = ".");

/// @brief Validates one wound object (as in the scene's `wounds` list) and fills its defaults
/// from the blade and the bleeding preset.
/// @param pointer where the wound sits, for error messages ("/wounds/2").
/// @param resolved when not null, receives the wound with every key and value.
/// @throw SceneError naming the offending key.
WoundParams LoadWound(const nlohmann::json& wound, const std::string& pointer,
                      nlohmann::json* resolved = nullptr);

/// @brief Reads and validates a scene file. @throw InputError, SceneError.
Scene LoadSceneFile(const std::string& path);

/// @brief The built-in default scene (forearm, blood poured onto it), as a document.
nlohmann::json DefaultSceneJson();

/// @brief Applies `--set KEY=JSON`: a dotted path (e.g. "fluid.pressure") set to a JSON value.
/// @throw SceneError when the path is not a declared key or the value is not JSON.
void ApplySetOverride(nlohmann::json& doc, const std::string& assignment);

}  // namespace bleedsim
