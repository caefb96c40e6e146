// The cases on a surface: viscous spreading of a fixed volume (Huppert 1982), and films held by
// adsorption under an overhang and an inclined underside.
#include "validation/cases.h"

#include <bleedsim/simulation.h>

#include <algorithm>
#include <cmath>
#include <numbers>

namespace bleedsim::validation {
namespace {

using nlohmann::json;

// The radius within which a fraction q of the particles lie, about their mean in x and z.
double RadiusHolding(const ParticleStore& ps, double q) {
  double cx = 0.0, cz = 0.0;
  for (const auto& x : ps.x) {
    cx += x.x();
    cz += x.z();
  }
  cx /= static_cast<double>(ps.Size());
  cz /= static_cast<double>(ps.Size());
  std::vector<double> r;
  r.reserve(ps.Size());
  for (const auto& x : ps.x) r.push_back(std::hypot(x.x() - cx, x.z() - cz));
  const auto k = static_cast<std::size_t>(q * static_cast<double>(r.size() - 1));
  std::nth_element(r.begin(), r.begin() + static_cast<std::ptrdiff_t>(k), r.end());
  return r[k];
}

}  // namespace

double HuppertRadius(double t, double volume, double g, double nu) {
  const double eta = std::pow(1024.0 / (81.0 * std::pow(std::numbers::pi, 3)), 0.125);
  return eta * std::pow(g * volume * volume * volume * t / (3.0 * nu), 0.125);
}

// A 4 mm cube of blood (64 µL) with ν = 10⁻⁴ m²/s (about 30 times fresh blood: blood on its way
// to clotting) released on a no-slip floor, without surface tension, as Huppert's current. After
// its first collapse it is a thin current (its height 0.5–0.7 mm against 5–7 mm of radius), whose
// similarity solution h ∝ (1 − (r/r_N)²)^{1/3} holds 90 % of the volume within 0.907 r_N. The
// error is the relative L2 distance of the particles' 90 % radius from 0.907 r_N(t) over the
// frames from 0.2 s on.
Row RunSpreading(int n, bool quick) {
  constexpr double kSide = 0.004, kNu = 1e-4, kG = 9.81, kRho = 1060.0;
  const double dx = kSide / n, duration = quick ? 0.6 : 1.0, reach = 0.03;
  json doc = {{"fluid", {{"spacing", dx}, {"rest_density", kRho}, {"viscosity", kNu * kRho}, {"surface_tension", 0.0},
                         {"pressure", "dfsph"}, {"viscosity_solver", "implicit"}}},
              {"blocks", {{{"min", {-0.5 * kSide, 0.0, -0.5 * kSide}}, {"max", {0.5 * kSide, kSide, 0.5 * kSide}}}}},
              {"gravity", {0.0, -kG, 0.0}},
              {"domain", {{"min", {-reach, 0.0, -reach}}, {"max", {reach, 2.0 * kSide, reach}},
                          {"boundary", {"wall", "wall", "wall"}}}},
              {"time", {{"fps", 25.0}, {"duration", duration}}}};
  Timer timer;
  Simulation sim(LoadScene(doc));
  const double volume = std::pow(kSide, 3);
  // The law's 90 % radius: 1 − (1 − ξ²)^{4/3} of the volume lies within ξ r_N.
  const double xi90 = std::sqrt(1.0 - std::pow(0.1, 0.75));
  double num = 0.0, den = 0.0, ratio = 0.0;
  while (sim.Time() < duration - 1e-12) {
    sim.AdvanceFrame();
    const double t = sim.Time();
    if (t < 0.2 - 1e-9) continue;
    const double law = xi90 * HuppertRadius(t, volume, kG, kNu);
    const double measured = RadiusHolding(sim.Particles(), 0.9);
    num += (measured - law) * (measured - law);
    den += law * law;
    ratio = measured / law;
  }
  Row row{"spreading", n, sim.Particles().Size(), sim.TotalSteps(), timer.Seconds(), std::sqrt(num / den), {}};
  row.extra = {{"radius_ratio_end", ratio}};
  return row;
}

namespace {

struct Film {
  long steps = 0;
  double held = 0.0;       // fraction within the adsorption cut-off (plus a spacing) of the skin
  double thickness = 0.0;  // m, the held particles' 95th percentile of skin distance, plus half a spacing
};

// A 12 × 12 mm film 3.5 mm thick on a plane patch (normal +y) with gravity turned `tilt_deg`
// from pointing into it: 180 hangs the film under an overhang for 0.5 s (quick) or 1 s; 150 is
// an underside inclined 30° from the overhang, down which the film slides at up to 4.9 m/s², on
// a patch wide enough (24 cm) for its 0.15 s (quick) or 0.2 s; a plane's distance field is
// exact at any voxel, so that patch's is coarse (4 mm).
Film RunFilm(int n, double tilt_deg, bool adsorb, bool quick) {
  constexpr double kThick = 0.0035, kHalf = 0.006;
  const bool overhang = tilt_deg == 180.0;
  const double dx = kThick / n, duration = overhang ? (quick ? 0.5 : 1.0) : (quick ? 0.15 : 0.2);
  const double size = overhang ? 0.04 : 0.24;
  const double a = tilt_deg * std::numbers::pi / 180.0;
  json doc = {{"skin", {{"shape", "plane"}, {"size", {size, size}}, {"voxel", overhang ? 0.0 : 0.004}}},
              {"fluid", {{"spacing", dx}}},
              {"blocks", {{{"min", {-kHalf, 0.0, -kHalf}}, {"max", {kHalf, kThick, kHalf}}}}},
              {"adsorption", {{"enabled", adsorb}}},
              {"gravity", {0.0, -9.81 * std::cos(a), 9.81 * std::sin(a)}},
              {"time", {{"fps", 20.0}, {"duration", duration}}}};
  Simulation sim(LoadScene(doc));
  const std::size_t n0 = sim.Particles().Size();
  while (sim.Time() < duration - 1e-12) sim.AdvanceFrame();
  const double reach = sim.GetScene().adsorption.cutoff + dx;
  const auto& ps = sim.Particles();
  std::vector<double> d;
  for (std::size_t i = 0; i < ps.Size(); ++i) {
    const SkinSample q = sim.SkinField()->Query(ps.x[i]);
    if (q.near && std::abs(q.distance) < reach) d.push_back(std::abs(q.distance));
  }
  Film f;
  f.steps = sim.TotalSteps();
  f.held = static_cast<double>(d.size()) / static_cast<double>(n0);
  if (!d.empty()) {
    const auto k = static_cast<std::size_t>(0.95 * static_cast<double>(d.size() - 1));
    std::nth_element(d.begin(), d.begin() + static_cast<std::ptrdiff_t>(k), d.end());
    f.thickness = d[k] + 0.5 * dx;
  }
  return f;
}

}  // namespace

// Adsorption: the film under the overhang and under the inclined underside, with and without
// adsorption. The error is the fraction of the overhanging film that adsorption failed to hold.
Row RunAdsorption(int n, bool quick) {
  Timer timer;
  const Film over = RunFilm(n, 180.0, true, quick), over_off = RunFilm(n, 180.0, false, quick);
  const Film incl = RunFilm(n, 150.0, true, quick), incl_off = RunFilm(n, 150.0, false, quick);
  const double dx = 0.0035 / n, side = 0.012;
  const auto particles = static_cast<std::size_t>(std::pow(std::floor(side / dx + 1e-9), 2) * n);
  const long steps = over.steps + over_off.steps + incl.steps + incl_off.steps;
  Row row{"adsorption", n, particles, steps, timer.Seconds(), 1.0 - over.held, {}};
  row.extra = {{"held_overhang", over.held},         {"held_overhang_without", over_off.held},
               {"held_inclined", incl.held},         {"held_inclined_without", incl_off.held},
               {"film_thickness_m", over.thickness}, {"film_thickness_inclined_m", incl.thickness}};
  return row;
}

}  // namespace bleedsim::validation
