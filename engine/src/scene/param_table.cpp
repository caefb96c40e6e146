// The one declaration of every scene key: default, unit, range, description (DESIGN §3).
#include <bleedsim/params.h>
#include <bleedsim/wounds.h>

#include <algorithm>
#include <sstream>

namespace bleedsim {
namespace {

using nlohmann::json;

template <class List>
std::vector<std::string> NamesOf(const List& list) {
  std::vector<std::string> names;
  for (const auto& e : list) names.push_back(e.name);
  return names;
}

// Marks a key as one that may change while a simulation runs.
ParamSpec Live(ParamSpec spec) {
  spec.live = true;
  return spec;
}

std::vector<ParamSpec> MakeTable() {
  using T = ParamType;
  return {
      // skin
      {"/skin/enabled", T::kBool, true, "", 0, 0, {}, "Switches the skin (and its boundary) on."},
      {"/skin/shape", T::kString, "forearm", "", 0, 0, {"forearm", "plane", "sphere", "box"},
       "Built-in procedural skin, used when `mesh` is empty. plane: centred at the origin in the "
       "xz-plane, normal +y; box: centred at the origin; sphere: centred at the origin; forearm: "
       "a tapered elliptic cylinder along x, wrist at −x, elbow at +x."},
      {"/skin/mesh", T::kString, "", "", 0, 0, {},
       "A mesh file assimp reads (OBJ, PLY, STL, glTF, FBX, Collada, .blend), in metres; all "
       "meshes of the file are merged. Relative paths are relative to the scene file."},
      {"/skin/size", T::kNumberList, json::array(), "m", 1e-4, 100, {},
       "Shape size. plane: [sx, sz] (default [0.2, 0.2]); box: [sx, sy, sz] (default 0.1 each); "
       "sphere: [radius] (default 0.05); forearm: [length, wrist half-width, wrist half-height, "
       "elbow half-width, elbow half-height] (default [0.26, 0.030, 0.021, 0.045, 0.038]). Empty: "
       "the default."},
      {"/skin/transform/translate", T::kVec3, json::array({0, 0, 0}), "m", -1e3, 1e3, {},
       "Translation, applied last."},
      {"/skin/transform/rotate_deg", T::kVec3, json::array({0, 0, 0}), "deg", -3600, 3600, {},
       "Rotation about x, then y, then z, applied after scaling."},
      {"/skin/transform/scale", T::kNumber, 1.0, "", 1e-6, 1e6, {},
       "Uniform scale, applied first (e.g. 0.01 for a mesh modelled in centimetres)."},
      {"/skin/voxel", T::kNumber, 0.0, "m", 0, 1, {},
       "Voxel of the skin's narrow-band distance field; 0: the kernel radius."},
      Live({"/skin/wetting", T::kNumber, 1.0, "", 0, 1, {},
            "How far blood wets the skin, for surface tension: 1 hides the blood's surface "
            "toward the skin (complete wetting, films spread), 0 treats the skin like air "
            "(blood beads up); between, the contact line holds a drop as a puddle."}),
      // fluid
      {"/fluid/spacing", T::kNumber, 0.001, "m", 2e-5, 0.05, {},
       "Particle spacing; a particle carries spacing³ of blood."},
      {"/fluid/kernel_ratio", T::kNumber, 2.0, "", 1.5, 4.0, {},
       "Kernel support radius h over the spacing."},
      {"/fluid/rest_density", T::kNumber, 1060.0, "kg/m³", 100, 20000, {},
       "Rest density ρ0 (whole blood ≈ 1060)."},
      Live({"/fluid/viscosity", T::kNumber, 0.0035, "Pa·s", 0, 1e4, {},
            "Dynamic viscosity of fresh blood μ_fresh (whole blood 3–4 mPa·s at 37 °C). A live "
            "change sets every particle's μ at once (through the hardening curve when hardening "
            "is on)."}),
      Live({"/fluid/surface_tension", T::kNumber, 0.055, "N/m", 0, 1, {},
            "Surface tension σ (blood ≈ 0.052 at 37 °C, 0.056 at 22 °C); 0 switches the stage "
            "off."}),
      {"/fluid/pressure", T::kString, "tait", "", 0, 0, {"mcg03", "tait", "dfsph"},
       "Pressure: mcg03 is p = k(ρ − ρ0) of Müller et al. 2003 (the paper's); tait is the weakly "
       "compressible p = B((ρ/ρ0)⁷ − 1) of Becker & Teschner 2007; dfsph is the implicit, "
       "divergence-free SPH of Bender & Koschier 2017, whose steps are limited by the flow speed "
       "(CFL), not a sound speed."},
      Live({"/fluid/pressure_tolerance", T::kNumber, 0.001, "", 1e-6, 0.1, {},
            "dfsph: mean relative density error at which the constant-density solve stops (0.1 %)."}),
      Live({"/fluid/divergence_tolerance", T::kNumber, 0.001, "", 1e-6, 0.1, {},
            "dfsph: mean relative density change over a step, dt·(Dρ/Dt)/ρ0, at which the "
            "divergence-free solve stops (0.1 %, SPlisHSPlasH's default for that solve)."}),
      Live({"/fluid/pressure_max_iterations", T::kInteger, 100, "", 1, 10000, {},
            "dfsph: iteration cap of each solve."}),
      {"/fluid/viscosity_solver", T::kString, nullptr, "", 0, 0, {"explicit", "implicit"},
       "Viscosity integration. explicit: paper eq. (4), limits the step to 0.125 spacing²ρ/μ; "
       "implicit: Weiler et al. 2018 solved backward by conjugate gradients, no step limit (scab "
       "of any viscosity). null: implicit when hardening is on, else explicit."},
      Live({"/fluid/viscosity_tolerance", T::kNumber, 1e-4, "", 1e-12, 0.1, {},
            "Implicit viscosity: relative residual at which conjugate gradients stop."}),
      Live({"/fluid/viscosity_max_iterations", T::kInteger, 100, "", 1, 10000, {},
            "Implicit viscosity: iteration cap of conjugate gradients per step."}),
      {"/fluid/stiffness", T::kNumber, 0.0, "m²/s²", 0, 1e9, {},
       "mcg03 gas constant k; 0: the square of the speed of sound."},
      {"/fluid/speed_of_sound", T::kNumber, 0.0, "m/s", 0, 1e4, {},
       "Numerical speed of sound; 0: ten times the scene's expected speed (from the fall height "
       "along gravity and the initial velocities), at least 2 m/s."},
      Live({"/fluid/artificial_viscosity", T::kNumber, 0.05, "", 0, 1, {},
            "Monaghan's artificial viscosity α on approaching particles: damps the acoustic "
            "noise of the weakly compressible pressure (effective kinematic viscosity about "
            "α·c·spacing/10). 0 for validation against viscous closed forms."}),
      // blocks
      {"/blocks/*/min", T::kVec3, nullptr, "m", -1e3, 1e3, {}, "Lower corner of a box of blood.", true},
      {"/blocks/*/max", T::kVec3, nullptr, "m", -1e3, 1e3, {}, "Upper corner of a box of blood.", true},
      {"/blocks/*/velocity", T::kVec3, json::array({0, 0, 0}), "m/s", -1e3, 1e3, {},
       "Initial velocity of the box's blood."},
      // adsorption
      {"/adsorption/enabled", T::kBool, true, "", 0, 0, {}, "Switches adsorption (eq. 3) on."},
      Live({"/adsorption/k", T::kNumber, 2.5e-18, "m⁸/s²", 0, 1e-3, {},
            "Van der Waals strength k of eq. (3): acceleration k/(d − d_adsorb)⁷."}),
      Live({"/adsorption/d_adsorb", T::kNumber, -0.002, "m", -1, 0, {},
            "Distance constant of eq. (3); ≤ 0 keeps the force bounded, since particles keep at "
            "least half a spacing from the skin."}),
      Live({"/adsorption/a_adsorb", T::kNumber, 20.0, "m/s²", 0, 1e5, {},
            "Constant acceleration toward the skin within the cut-off (eq. 3). About 2 g: it "
            "holds a 3.5 mm film under an overhang against gravity and the pull of the film's "
            "rim."}),
      {"/adsorption/cutoff", T::kNumber, 0.004, "m", 0, 0.1, {},
       "Adsorption acts only on particles within this distance of the skin."},
      // hardening
      {"/hardening/enabled", T::kBool, true, "", 0, 0, {}, "Switches hardening (paper §2.3) on."},
      Live({"/hardening/t_start", T::kNumber, 300.0, "s", 0, 1e6, {},
            "Timer value where μ starts to rise (Lee–White clotting time 5–10 min)."}),
      Live({"/hardening/t_congealed", T::kNumber, 600.0, "s", 0, 1e6, {},
            "Timer value where μ reaches mu_congealed; must exceed t_start."}),
      Live({"/hardening/mu_congealed", T::kNumber, 3.5, "Pa·s", 0, 1e7, {},
            "Viscosity of fully congealed blood (scab)."}),
      Live({"/hardening/curve", T::kString, "linear", "", 0, 0, {"linear", "loglinear"},
            "μ between t_start and t_congealed: linear (paper fig. 1a) or log-linear."}),
      Live({"/hardening/rates/surface", T::kNumber, 1.0, "", 0, 1e3, {},
            "Timer rate of surface particles (layer 0)."}),
      Live({"/hardening/rates/subsurface", T::kNumber, 0.5, "", 0, 1e3, {},
            "Timer rate of subsurface particles (layer 1)."}),
      Live({"/hardening/rates/interior", T::kNumber, 0.1, "", 0, 1e3, {},
            "Timer rate of interior particles (layer 2)."}),
      Live({"/hardening/time_scale", T::kNumber, 1.0, "", 0, 1e6, {},
            "Multiplies every rate: 60 makes a minute of clotting take a simulated second "
            "(demos)."}),
      Live({"/hardening/freeze_congealed", T::kBool, true, "", 0, 0, {},
            "Fully congealed particles (scab) stop moving and act as a solid for fresh blood."}),
      // wounds
      {"/wounds/*/stroke", T::kPointList, nullptr, "m", -1e3, 1e3, {},
       "The cut as drawn: two or more points, each projected to the closest point of the skin "
       "and the path between them resampled along the skin at the particle spacing.", true},
      {"/wounds/*/blade", T::kString, "knife", "", 0, 0, NamesOf(Blades()),
       "The blade (`bleedsim blades`, docs/wounds.md): it sets width, depth and how the width "
       "varies along the cut."},
      {"/wounds/*/width", T::kNumber, nullptr, "m", 5e-5, 0.02, {},
       "Gaping width of the opening at the middle of the cut; null: the blade's. The width "
       "tapers to a quarter at the ends (a spindle)."},
      {"/wounds/*/depth", T::kNumber, nullptr, "m", 2e-4, 0.03, {},
       "Depth of the internal model at the middle of the cut; null: the blade's."},
      {"/wounds/*/bleeding", T::kString, "venous", "", 0, 0, NamesOf(BleedingPresets()),
       "Bleeding preset: capillary (slow ooze), venous (steady), arterial (pulsatile)."},
      {"/wounds/*/drive", T::kNumber, nullptr, "m/s²", 0, 100, {},
       "Mean blood-pressure acceleration of the internal model along the skin normal (the "
       "pressure gradient over the density); null: the preset's."},
      {"/wounds/*/pulsation", T::kNumber, nullptr, "", 0, 1, {},
       "Relative amplitude of the cardiac wave on the drive; null: the preset's (arterial 0.8)."},
      {"/wounds/*/heart_rate", T::kNumber, nullptr, "1/min", 20, 250, {},
       "Heart rate of the cardiac wave; null: the preset's (72)."},
      {"/wounds/*/start", T::kNumber, 0.0, "s", 0, 1e6, {},
       "Simulated time the wound opens (its internal model starts)."},
      {"/wounds/*/stop", T::kNumber, nullptr, "s", 0, 1e6, {},
       "Simulated time the wound stops bleeding; null: never."},
      {"/wounds/*/max_projection_distance", T::kNumber, 0.005, "m", 0, 0.1, {},
       "A stroke point farther than this from the skin is an error."},
      // gravity, domain, time
      Live({"/gravity", T::kVec3, json::array({0, -9.81, 0}), "m/s²", -1e3, 1e3, {},
            "Gravitational acceleration. A live change keeps the speed of sound chosen at the "
            "start (/fluid/speed_of_sound 0 derives it from the scene's gravity), so a much "
            "stronger gravity compresses the blood more; give /fluid/speed_of_sound for runs "
            "whose gravity will grow."}),
      {"/domain/min", T::kVec3, nullptr, "m", -1e3, 1e3, {},
       "Lower corner; null: the bounds of skin and blood, less the margin."},
      {"/domain/max", T::kVec3, nullptr, "m", -1e3, 1e3, {},
       "Upper corner; null: the bounds of skin and blood, plus the margin."},
      {"/domain/boundary", T::kStringList, json::array({"open", "open", "open"}), "", 0, 0,
       {"open", "wall", "periodic"},
       "Per axis x, y, z: open removes and counts particles that leave, wall reflects them, "
       "periodic wraps them."},
      {"/domain/wall_velocity", T::kVec3, json::array({0.0, 0.0, 0.0}), "m/s", -1e3, 1e3, {},
       "Velocity of the wall faces at the domain's upper corner (their part along the face; the "
       "faces at the lower corner stay at rest): a plane Couette flow between two walls."},
      {"/domain/margin", T::kNumber, 0.05, "m", 0, 100, {},
       "Margin of the computed domain around skin and blood."},
      Live({"/time/duration", T::kNumber, 5.0, "s", 0, 1e6, {}, "Simulated time of a run."}),
      // surface
      {"/surface/enabled", T::kBool, true, "", 0, 0, {},
       "Switches the blood surface (paper §2.5) on: a mesh per frame, for exports and the viewer."},
      Live({"/surface/voxel", T::kNumber, nullptr, "m", 1e-6, 0.05, {},
            "Marching-cubes grid step; null: half the particle spacing."}),
      Live({"/surface/particle_radius", T::kNumber, nullptr, "m", 1e-6, 0.1, {},
            "Radius each particle gives the blood in the distance field of Zhu & Bridson 2005; "
            "null: 0.75 spacing (a film one particle thick meshes 1.5 spacings thick)."}),
      Live({"/surface/support", T::kNumber, nullptr, "m", 1e-6, 0.2, {},
            "Radius of the particles averaged into the field at a point; null: the kernel "
            "radius."}),
      Live({"/surface/smoothing", T::kInteger, 2, "", 0, 50, {},
            "Taubin λ|μ smoothing passes over the mesh against the blobby look of particle "
            "surfaces (docs/surface.md measures it); 0: the raw marching-cubes mesh."}),
      Live({"/surface/skin_overlap", T::kNumber, nullptr, "m", 0, 0.01, {},
            "The blood surface continues this far into the skin and stops there, so blood lying "
            "on the skin meets it with neither a gap nor coincident faces; null: a quarter "
            "spacing."}),
      {"/time/fps", T::kNumber, 30.0, "1/s", 0.1, 1e4, {}, "Frames per simulated second."},
      Live({"/time/cfl", T::kNumber, 0.4, "", 0.01, 10.0, {},
            "Courant number: dt ≤ cfl·spacing/(c + v_max) (dfsph: spacing/v_max, v the velocity "
            "after a step of the non-pressure acceleration, in place of the force limit "
            "0.25·√(spacing/|a|) the others take). Above 1 is for stability studies."}),
      Live({"/time/cfl_speed", T::kString, "absolute", "", 0, 0, {"absolute", "relative", "approach"},
            "The v_max of the CFL. absolute: the fastest particle's speed, as most SPH codes take "
            "it. relative: each particle's speed against its neighbours, and its own speed where "
            "it could reach the skin's or a wall's kernel support within max_dt (the sliding part "
            "weighted by the sine of the skin's sharpest edge; SPH's forces "
            "depend on relative motion only, so a drop falling clear of everything steps as long "
            "as its inner motion allows; with an equation of state only where the flow exceeds a "
            "tenth of the sound speed). approach: of those speeds only the part that closes a gap, "
            "as in Monaghan's signal velocity: (v_i − v_j)·x̂_ij where a pair approaches, the "
            "speed toward the skin or a wall, and the sliding speed along the skin only where the "
            "skin has valleys (weighted by the sine of its sharpest one); a drop pinching off, or "
            "a film sliding round a convex arm, sets no step. Neither relative nor approach is for scenes where separate bodies of fluid "
            "meet: two that approach from farther than h apart do not see each other until they "
            "are neighbours."}),
      Live({"/time/max_dt", T::kNumber, 0.002, "s", 1e-9, 1.0, {}, "Largest step."}),
  };
}

const char* TypeName(ParamType t) {
  switch (t) {
    case ParamType::kNumber: return "number";
    case ParamType::kInteger: return "integer";
    case ParamType::kBool: return "boolean";
    case ParamType::kString: return "string";
    case ParamType::kVec3: return "[x, y, z]";
    case ParamType::kNumberList: return "[number, ...]";
    case ParamType::kStringList: return "[string, string, string]";
    case ParamType::kPointList: return "[[x, y, z], ...]";
  }
  return "?";
}

bool HasRange(ParamType t) {
  return t == ParamType::kNumber || t == ParamType::kInteger || t == ParamType::kVec3 ||
         t == ParamType::kNumberList || t == ParamType::kPointList;
}

}  // namespace

bool IsStageSection(const std::string& section) {
  return section == "skin" || section == "adsorption" || section == "hardening" ||
         section == "surface";
}

const std::vector<ParamSpec>& ParamTable() {
  static const std::vector<ParamSpec> table = MakeTable();
  return table;
}

nlohmann::json ParamTableJson() {
  json out = json::array();
  for (const auto& p : ParamTable()) {
    json e = {{"pointer", p.pointer}, {"type", TypeName(p.type)}, {"default", p.default_value},
              {"unit", p.unit}, {"description", p.description}, {"live", p.live}};
    if (HasRange(p.type)) {
      e["min"] = p.min;
      e["max"] = p.max;
    }
    if (!p.choices.empty()) e["choices"] = p.choices;
    out.push_back(std::move(e));
  }
  return out;
}

std::string ParamTableMarkdown() {
  std::ostringstream md;
  md << "# Scene file reference\n\n"
     << "Generated by `bleedsim scene --markdown` from the engine's parameter table; do not edit.\n\n"
     << "A scene is one JSON object. Units are SI. Unknown keys are an error naming their JSON "
     << "pointer. The stage sections `skin`, `adsorption`, `hardening` and `surface` switch their stage on "
     << "when present (unless `\"enabled\": false`) and off when absent; keys they omit take the "
     << "defaults below. `fluid`, `gravity`, `domain` and `time` always take defaults for what they "
     << "omit. `wounds` is a list: each entry is one wound, and an empty or absent list has no "
     << "wound stage. `*` stands for an index into the `blocks` or `wounds` list; `required` keys "
     << "must be given, `null` defaults are computed as the description says. "
     << "`bleedsim scene --print-default` "
     << "prints the built-in default scene with every key. Keys marked `live` may change while a "
     << "simulation runs (a session's update): the stages are rebuilt from the new values and the "
     << "particles and wounds kept; the others need a new simulation.\n\n"
     << "| key | type | default | unit | range | live | description |\n"
     << "|---|---|---|---|---|---|---|\n";
  for (const auto& p : ParamTable()) {
    std::string range;
    if (HasRange(p.type)) {
      std::ostringstream r;
      r << "[" << p.min << ", " << p.max << "]";
      range = r.str();
    } else if (!p.choices.empty()) {
      for (std::size_t i = 0; i < p.choices.size(); ++i) {
        range += (i ? " \\| " : "") + std::string("`") + p.choices[i] + "`";
      }
    }
    const std::string def = p.required ? "required" : p.default_value.dump();
    md << "| `" << p.pointer << "` | " << TypeName(p.type) << " | `" << def << "` | " << p.unit
       << " | " << range << " | " << (p.live ? "live" : "") << " | " << p.description << " |\n";
  }
  return md.str();
}

std::vector<std::string> NonLiveChanges(const json& before, const json& after) {
  std::vector<std::string> out;
  const auto add = [&out](const std::string& pointer) {
    if (std::find(out.begin(), out.end(), pointer) == out.end()) out.push_back(pointer);
  };
  for (const json& op : json::diff(before, after)) {
    const std::string path = op["path"].get<std::string>();
    // A list entry changes as a whole: its index shifts what the simulation set up from it.
    const std::string top = path.substr(0, path.find('/', 1));
    if (top == "/blocks" || top == "/wounds") {
      add(top);
      continue;
    }
    // The declared key at or above the changed path (an element of /gravity is /gravity) ...
    const ParamSpec* key = nullptr;
    for (const auto& spec : ParamTable()) {
      if (path == spec.pointer || path.starts_with(spec.pointer + "/")) key = &spec;
    }
    if (key) {
      if (!key->live) add(key->pointer);
      continue;
    }
    // ... or a whole section added or removed: live only when every key in it is.
    bool live = false;
    for (const auto& spec : ParamTable()) {
      if (!spec.pointer.starts_with(path + "/")) continue;
      live = spec.live;
      if (!live) break;
    }
    if (!live) add(path.empty() ? "/" : path);
  }
  return out;
}

}  // namespace bleedsim
