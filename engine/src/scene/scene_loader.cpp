// Scene loading: checks a document against the parameter table, fills defaults, builds a Scene.
#include <bleedsim/errors.h>
#include <bleedsim/params.h>
#include <bleedsim/scene.h>
#include <bleedsim/wounds.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <set>
#include <sstream>

namespace bleedsim {
namespace {

using nlohmann::json;

std::string Num(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

// A key as one JSON-pointer token (RFC 6901: "~" is "~0", "/" is "~1").
std::string EscapeToken(const std::string& key) {
  std::string out;
  for (const char c : key) {
    if (c == '~') out += "~0";
    else if (c == '/') out += "~1";
    else out += c;
  }
  return out;
}

// The list sections: each entry is an object of the keys declared under "/<list>/*".
bool IsListSection(const std::string& pointer) { return pointer == "/blocks" || pointer == "/wounds"; }

// Pointers with the list index under /blocks or /wounds replaced by "*".
std::string Pattern(const std::string& pointer) {
  for (const std::string list : {"/blocks/", "/wounds/"}) {
    if (pointer.rfind(list, 0) != 0) continue;
    const auto slash = pointer.find('/', list.size());
    return list + "*" + (slash == std::string::npos ? "" : pointer.substr(slash));
  }
  return pointer;
}

const ParamSpec* FindSpec(const std::string& pattern) {
  for (const auto& p : ParamTable()) {
    if (p.pointer == pattern) return &p;
  }
  return nullptr;
}

bool IsPrefix(const std::string& pattern) {
  for (const auto& p : ParamTable()) {
    if (p.pointer.rfind(pattern + "/", 0) == 0) return true;
  }
  return false;
}

std::string ChildrenOf(const std::string& pattern) {
  std::set<std::string> names;
  for (const auto& p : ParamTable()) {
    if (p.pointer.rfind(pattern + "/", 0) != 0) continue;
    const std::string rest = p.pointer.substr(pattern.size() + 1);
    names.insert(rest.substr(0, rest.find('/')));
  }
  std::string out;
  for (const auto& n : names) out += (out.empty() ? "" : ", ") + n;
  return out;
}

void CheckNumber(const std::string& ptr, const json& v, const ParamSpec& spec) {
  if (!v.is_number()) throw SceneError(ptr, "expected a number, got " + v.dump());
  const double x = v.get<double>();
  if (!std::isfinite(x)) throw SceneError(ptr, "must be finite");
  if (x < spec.min || x > spec.max) {
    throw SceneError(ptr, Num(x) + " is out of range [" + Num(spec.min) + ", " + Num(spec.max) +
                              "]" + (spec.unit.empty() ? "" : " " + spec.unit));
  }
}

void CheckChoice(const std::string& ptr, const json& v, const ParamSpec& spec) {
  if (!v.is_string()) throw SceneError(ptr, "expected a string, got " + v.dump());
  if (spec.choices.empty()) return;
  for (const auto& c : spec.choices) {
    if (v.get<std::string>() == c) return;
  }
  std::string allowed;
  for (const auto& c : spec.choices) allowed += (allowed.empty() ? "" : ", ") + c;
  throw SceneError(ptr, "'" + v.get<std::string>() + "' is not one of: " + allowed);
}

void CheckValue(const std::string& ptr, const json& v, const ParamSpec& spec) {
  if (v.is_null() && spec.default_value.is_null() && !spec.required) {
    return;  // null selects the computed value (e.g. domain bounds, a blade's width)
  }
  switch (spec.type) {
    case ParamType::kNumber: CheckNumber(ptr, v, spec); break;
    case ParamType::kInteger:
      CheckNumber(ptr, v, spec);
      if (!v.is_number_integer()) throw SceneError(ptr, "expected a whole number");
      break;
    case ParamType::kBool:
      if (!v.is_boolean()) throw SceneError(ptr, "expected true or false, got " + v.dump());
      break;
    case ParamType::kString: CheckChoice(ptr, v, spec); break;
    case ParamType::kVec3:
      if (!v.is_array() || v.size() != 3) throw SceneError(ptr, "expected [x, y, z]");
      for (std::size_t i = 0; i < 3; ++i) CheckNumber(ptr + "/" + std::to_string(i), v[i], spec);
      break;
    case ParamType::kNumberList:
      if (!v.is_array()) throw SceneError(ptr, "expected a list of numbers");
      if (v.size() > 16) throw SceneError(ptr, "expected at most 16 numbers");
      for (std::size_t i = 0; i < v.size(); ++i) {
        CheckNumber(ptr + "/" + std::to_string(i), v[i], spec);
      }
      break;
    case ParamType::kStringList:
      if (!v.is_array() || v.size() != 3) throw SceneError(ptr, "expected one string per axis x, y, z");
      for (std::size_t i = 0; i < 3; ++i) CheckChoice(ptr + "/" + std::to_string(i), v[i], spec);
      break;
    case ParamType::kPointList:
      if (!v.is_array()) throw SceneError(ptr, "expected a list of points [x, y, z]");
      if (v.size() < 2) throw SceneError(ptr, "a stroke needs at least 2 points");
      if (v.size() > 1000) throw SceneError(ptr, "expected at most 1000 points");
      for (std::size_t i = 0; i < v.size(); ++i) {
        const std::string at = ptr + "/" + std::to_string(i);
        if (!v[i].is_array() || v[i].size() != 3) throw SceneError(at, "expected [x, y, z]");
        for (std::size_t c = 0; c < 3; ++c) CheckNumber(at + "/" + std::to_string(c), v[i][c], spec);
      }
      break;
  }
}

// Walks the document: every key must be declared, every value valid.
void Walk(const json& node, const std::string& ptr) {
  const std::string pattern = Pattern(ptr);
  if (IsListSection(ptr)) {
    const std::string what = ptr.substr(1);
    if (!node.is_array()) throw SceneError(ptr, "expected a list of " + what);
    if (node.size() > 1000) throw SceneError(ptr, "at most 1000 " + what);
    for (std::size_t i = 0; i < node.size(); ++i) Walk(node[i], ptr + "/" + std::to_string(i));
    return;
  }
  if (const ParamSpec* spec = FindSpec(pattern)) {
    CheckValue(ptr, node, *spec);
    return;
  }
  if (!node.is_object()) {
    throw SceneError(ptr, "expected an object with keys: " + ChildrenOf(pattern));
  }
  for (const auto& [key, value] : node.items()) {
    const std::string child = ptr + "/" + EscapeToken(key);
    const std::string child_pattern = Pattern(child);
    if (IsListSection(child) || FindSpec(child_pattern) || IsPrefix(child_pattern)) {
      Walk(value, child);
    } else {
      throw SceneError(child, "unknown key; allowed here: " + ChildrenOf(pattern));
    }
  }
}

// Fills the defaults of every declared key below `prefix` into `out`.
void FillDefaults(json& out, const json& given, const std::string& prefix, bool required_check,
                  const std::string& where) {
  for (const auto& spec : ParamTable()) {
    if (spec.pointer.rfind(prefix + "/", 0) != 0) continue;
    const json::json_pointer rel(spec.pointer.substr(prefix.size()));
    if (given.contains(rel)) {
      out[rel] = given[rel];
    } else if (spec.required && required_check) {
      throw SceneError(where + rel.to_string(), "required key is missing");
    } else {
      out[rel] = spec.default_value;
    }
  }
}

Vec3 V3(const json& j) { return {j[0].get<double>(), j[1].get<double>(), j[2].get<double>()}; }

double NumberOr(const json& j, double fallback) { return j.is_null() ? fallback : j.get<double>(); }

AxisBoundary Boundary(const std::string& s) {
  if (s == "wall") return AxisBoundary::kWall;
  if (s == "periodic") return AxisBoundary::kPeriodic;
  return AxisBoundary::kOpen;
}

}  // namespace

WoundParams LoadWound(const json& wound, const std::string& pointer, json* resolved) {
  if (!wound.is_object()) {
    throw SceneError(pointer, "expected a wound object with keys: " + ChildrenOf("/wounds/*"));
  }
  for (const auto& [key, value] : wound.items()) {
    const std::string child = pointer + "/" + EscapeToken(key);
    if (!FindSpec("/wounds/*/" + EscapeToken(key))) {
      throw SceneError(child, "unknown key; allowed here: " + ChildrenOf("/wounds/*"));
    }
    CheckValue(child, value, *FindSpec("/wounds/*/" + EscapeToken(key)));
  }
  json r = json::object();
  FillDefaults(r, wound, "/wounds/*", true, pointer);

  WoundParams w;
  for (const auto& p : r["stroke"]) w.stroke.emplace_back(V3(p));
  w.blade = r["blade"].get<std::string>();
  const Blade& blade = FindBlade(w.blade);
  w.width = NumberOr(r["width"], blade.width);
  w.depth = NumberOr(r["depth"], blade.depth);
  w.bleeding = r["bleeding"].get<std::string>();
  const BleedingPreset& preset = FindBleedingPreset(w.bleeding);
  w.drive = NumberOr(r["drive"], preset.drive);
  w.pulsation = NumberOr(r["pulsation"], preset.pulsation);
  w.heart_rate = NumberOr(r["heart_rate"], preset.heart_rate);
  w.start = r["start"].get<double>();
  w.stop = NumberOr(r["stop"], std::numeric_limits<double>::infinity());
  if (w.stop <= w.start) {
    throw SceneError(pointer + "/stop", "must be later than start (" + Num(w.start) + " s)");
  }
  w.max_projection_distance = r["max_projection_distance"].get<double>();
  if (resolved) {
    r["width"] = w.width;
    r["depth"] = w.depth;
    r["drive"] = w.drive;
    r["pulsation"] = w.pulsation;
    r["heart_rate"] = w.heart_rate;
    *resolved = std::move(r);
  }
  return w;
}

Scene LoadScene(const json& doc, const std::string& base_dir) {
  if (!doc.is_object()) throw SceneError("", "a scene is a JSON object");
  Walk(doc, "");

  // Resolve: value sections always take defaults; stage sections only when present.
  json r = json::object();
  std::set<std::string> sections;
  for (const auto& spec : ParamTable()) {
    sections.insert(spec.pointer.substr(1, spec.pointer.find('/', 1) - 1));
  }
  for (const auto& section : sections) {
    if (section == "blocks" || section == "wounds") continue;
    const std::string prefix = "/" + section;
    const ParamSpec* leaf = FindSpec(prefix);
    if (leaf) {
      r[section] = doc.contains(section) ? doc[section] : leaf->default_value;
      continue;
    }
    const json given = doc.contains(section) ? doc[section] : json::object();
    const bool on = doc.contains(section) && given.value("enabled", true);
    if (IsStageSection(section) && !on) {
      r[section] = {{"enabled", false}};
      continue;
    }
    json out = json::object();
    FillDefaults(out, given, prefix, false, prefix);
    r[section] = out;
  }
  r["blocks"] = json::array();
  if (doc.contains("blocks")) {
    for (std::size_t i = 0; i < doc["blocks"].size(); ++i) {
      json out = json::object();
      FillDefaults(out, doc["blocks"][i], "/blocks/*", true, "/blocks/" + std::to_string(i));
      r["blocks"].push_back(out);
    }
  }

  Scene s;
  r["wounds"] = json::array();
  if (doc.contains("wounds")) {
    for (std::size_t i = 0; i < doc["wounds"].size(); ++i) {
      json out;
      s.wounds.push_back(LoadWound(doc["wounds"][i], "/wounds/" + std::to_string(i), &out));
      r["wounds"].push_back(std::move(out));
    }
  }
  s.resolved = r;
  const json& sk = r["skin"];
  s.skin.enabled = sk["enabled"].get<bool>();
  if (s.skin.enabled) {
    s.skin.shape = sk["shape"].get<std::string>();
    s.skin.mesh = sk["mesh"].get<std::string>();
    s.skin.size = sk["size"].get<std::vector<double>>();
    s.skin.transform.translate = V3(sk["transform"]["translate"]);
    s.skin.transform.rotate_deg = V3(sk["transform"]["rotate_deg"]);
    s.skin.transform.scale = sk["transform"]["scale"].get<double>();
    s.skin.voxel = sk["voxel"].get<double>();
    s.skin.wetting = sk["wetting"].get<double>();
    if (!s.skin.mesh.empty()) {
      const std::filesystem::path path(s.skin.mesh);
      if (path.is_relative()) s.skin.mesh = (std::filesystem::path(base_dir) / path).string();
    }
    static const std::map<std::string, std::size_t> kSizes = {
        {"plane", 2}, {"box", 3}, {"sphere", 1}, {"forearm", 5}};
    if (s.skin.mesh.empty() && !s.skin.size.empty() && s.skin.size.size() != kSizes.at(s.skin.shape)) {
      throw SceneError("/skin/size", "shape '" + s.skin.shape + "' takes " +
                                         std::to_string(kSizes.at(s.skin.shape)) + " numbers");
    }
  }
  const json& fl = r["fluid"];
  s.fluid.spacing = fl["spacing"].get<double>();
  s.fluid.kernel_ratio = fl["kernel_ratio"].get<double>();
  s.fluid.rest_density = fl["rest_density"].get<double>();
  s.fluid.viscosity = fl["viscosity"].get<double>();
  s.fluid.surface_tension = fl["surface_tension"].get<double>();
  s.fluid.pressure = fl["pressure"].get<std::string>();
  s.fluid.pressure_tolerance = fl["pressure_tolerance"].get<double>();
  s.fluid.divergence_tolerance = fl["divergence_tolerance"].get<double>();
  s.fluid.pressure_max_iterations = fl["pressure_max_iterations"].get<int>();
  s.fluid.viscosity_tolerance = fl["viscosity_tolerance"].get<double>();
  s.fluid.viscosity_max_iterations = fl["viscosity_max_iterations"].get<int>();
  s.fluid.stiffness = fl["stiffness"].get<double>();
  s.fluid.speed_of_sound = fl["speed_of_sound"].get<double>();
  s.fluid.artificial_viscosity = fl["artificial_viscosity"].get<double>();

  double volume = 0.0;
  for (std::size_t i = 0; i < r["blocks"].size(); ++i) {
    const json& b = r["blocks"][i];
    Block block{V3(b["min"]), V3(b["max"]), V3(b["velocity"])};
    if ((block.max - block.min).minCoeff() <= 0) {
      throw SceneError("/blocks/" + std::to_string(i) + "/max", "must exceed min on every axis");
    }
    volume += (block.max - block.min).prod();
    s.blocks.push_back(block);
  }
  const double particles = volume / std::pow(s.fluid.spacing, 3);
  if (particles > 2e7) {
    throw SceneError("/blocks", "would create about " + Num(particles) +
                                    " particles (at most 2e7); raise /fluid/spacing");
  }

  const json& ad = r["adsorption"];
  s.adsorption.enabled = ad["enabled"].get<bool>();
  if (s.adsorption.enabled) {
    s.adsorption.k = ad["k"].get<double>();
    s.adsorption.d_adsorb = ad["d_adsorb"].get<double>();
    s.adsorption.a_adsorb = ad["a_adsorb"].get<double>();
    s.adsorption.cutoff = ad["cutoff"].get<double>();
  }
  // The implicit solver is the default whenever hardening is on (scab's viscosity).
  const bool hardening_on = r["hardening"]["enabled"].get<bool>();
  s.fluid.viscosity_solver = fl["viscosity_solver"].is_null() ? (hardening_on ? "implicit" : "explicit")
                                                               : fl["viscosity_solver"].get<std::string>();
  s.resolved["fluid"]["viscosity_solver"] = s.fluid.viscosity_solver;
  const json& hd = r["hardening"];
  s.hardening.enabled = hd["enabled"].get<bool>();
  if (s.hardening.enabled) {
    s.hardening.t_start = hd["t_start"].get<double>();
    s.hardening.t_congealed = hd["t_congealed"].get<double>();
    if (s.hardening.t_congealed <= s.hardening.t_start) {
      throw SceneError("/hardening/t_congealed", "must exceed t_start (" + Num(s.hardening.t_start) + " s)");
    }
    s.hardening.mu_congealed = hd["mu_congealed"].get<double>();
    s.hardening.curve = hd["curve"].get<std::string>();
    if (s.hardening.curve == "loglinear" && (s.hardening.mu_congealed <= 0 || s.fluid.viscosity <= 0)) {
      throw SceneError("/hardening/curve", "loglinear needs viscosity and mu_congealed > 0");
    }
    s.hardening.rate_surface = hd["rates"]["surface"].get<double>();
    s.hardening.rate_subsurface = hd["rates"]["subsurface"].get<double>();
    s.hardening.rate_interior = hd["rates"]["interior"].get<double>();
    s.hardening.time_scale = hd["time_scale"].get<double>();
    s.hardening.freeze_congealed = hd["freeze_congealed"].get<bool>();
  }
  const json& sf = r["surface"];
  s.surface.enabled = sf["enabled"].get<bool>();
  if (s.surface.enabled) {
    const double dx = s.fluid.spacing;
    s.surface.voxel = NumberOr(sf["voxel"], 0.5 * dx);
    s.surface.particle_radius = NumberOr(sf["particle_radius"], 0.75 * dx);
    s.surface.support = NumberOr(sf["support"], s.fluid.kernel_ratio * dx);
    s.surface.smoothing = sf["smoothing"].get<int>();
    s.surface.skin_overlap = NumberOr(sf["skin_overlap"], 0.25 * dx);
    if (s.surface.support < s.surface.particle_radius) {
      throw SceneError("/surface/support", "must be at least particle_radius (" +
                                               Num(s.surface.particle_radius) + " m)");
    }
  }
  s.gravity = V3(r["gravity"]);
  const json& dm = r["domain"];
  s.domain_margin = dm["margin"].get<double>();
  for (int a = 0; a < 3; ++a) s.domain.boundary[a] = Boundary(dm["boundary"][a].get<std::string>());
  s.domain.wall_velocity = V3(dm["wall_velocity"]);
  if (dm["min"].is_null() != dm["max"].is_null()) {
    throw SceneError(dm["min"].is_null() ? "/domain/min" : "/domain/max",
                     "give both domain corners, or neither");
  }
  if (!dm["min"].is_null()) {
    s.domain_given = true;
    s.domain.min = V3(dm["min"]);
    s.domain.max = V3(dm["max"]);
    if ((s.domain.max - s.domain.min).minCoeff() <= 0) {
      throw SceneError("/domain/max", "must exceed min on every axis");
    }
  } else {
    for (int a = 0; a < 3; ++a) {
      if (s.domain.boundary[a] == AxisBoundary::kPeriodic) {
        throw SceneError("/domain/boundary/" + std::to_string(a),
                         "a periodic axis needs domain min and max");
      }
    }
  }
  const json& tm = r["time"];
  s.time.duration = tm["duration"].get<double>();
  s.time.fps = tm["fps"].get<double>();
  s.time.cfl = tm["cfl"].get<double>();
  const std::string cfl_speed = tm["cfl_speed"].get<std::string>();
  s.time.cfl_speed = cfl_speed == "relative"   ? TimeParams::CflSpeed::kRelative
                     : cfl_speed == "approach" ? TimeParams::CflSpeed::kApproach
                                               : TimeParams::CflSpeed::kAbsolute;
  s.time.max_dt = tm["max_dt"].get<double>();
  return s;
}

Scene LoadSceneFile(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw InputError("scene file '" + path + "' cannot be read");
  json doc;
  try {
    doc = json::parse(in);
  } catch (const json::exception& e) {
    throw InputError("scene file '" + path + "' is not valid JSON: " + e.what());
  }
  return LoadScene(doc, std::filesystem::path(path).parent_path().string().empty()
                            ? "."
                            : std::filesystem::path(path).parent_path().string());
}

void ApplySetOverride(json& doc, const std::string& assignment) {
  const auto eq = assignment.find('=');
  if (eq == std::string::npos || eq == 0) {
    throw SceneError("", "--set expects KEY=JSON (e.g. fluid.pressure=\"tait\"), got '" + assignment + "'");
  }
  std::string pointer;
  std::stringstream keys(assignment.substr(0, eq));
  for (std::string part; std::getline(keys, part, '.');) pointer += "/" + part;
  json value;
  try {
    value = json::parse(assignment.substr(eq + 1));
  } catch (const json::exception&) {
    throw SceneError(pointer, "the value '" + assignment.substr(eq + 1) +
                                  "' is not JSON (strings need quotes: '\"tait\"')");
  }
  try {
    doc[json::json_pointer(pointer)] = value;
  } catch (const json::exception& e) {
    throw SceneError(pointer, std::string("cannot be set: ") + e.what());
  }
}

}  // namespace bleedsim
