// The channel cases: a hydrostatic column, Poiseuille and Couette start-up flows, and hardening
// blood in a Poiseuille channel. Each is a box of fluid between walls along y, periodic along x
// and z, so the reference is one-dimensional.
#include "validation/cases.h"

#include <bleedsim/simulation.h>

#include <algorithm>
#include <cmath>
#include <numbers>

namespace bleedsim::validation {
namespace {

using nlohmann::json;

// A channel of height `height` at n particles across, six spacings wide in x and z (the periodic
// axes' least: three kernel radii), filled to `fill` of its height.
json Channel(int n, double height, double fill) {
  const double dx = height / n, w = 6.0 * dx;
  return {{"fluid", {{"spacing", dx}, {"surface_tension", 0.0}, {"artificial_viscosity", 0.0}}},
          {"blocks", {{{"min", {0.0, 0.0, 0.0}}, {"max", {w, fill * height, w}}}}},
          {"gravity", {0.0, 0.0, 0.0}},
          {"domain", {{"min", {0.0, 0.0, 0.0}}, {"max", {w, height, w}}, {"boundary", {"periodic", "wall", "periodic"}}}}};
}

// Relative L2 distance of the particles' x velocities from u(y), accumulated over several times.
struct ProfileError {
  double num = 0.0, den = 0.0;
  void Add(const ParticleStore& ps, const std::function<double(double)>& u) {
    for (std::size_t i = 0; i < ps.Size(); ++i) {
      const double ref = u(ps.x[i].y());
      num += (ps.v[i].x() - ref) * (ps.v[i].x() - ref);
      den += ref * ref;
    }
  }
  double Value() const { return den > 0 ? std::sqrt(num / den) : 0.0; }
};

// The flows of Morris, Fox & Zhu 1997: L = 1 mm, ν = 10⁻⁶ m²/s, ρ = 1000 kg/m³, and F = 10⁻⁴ m/s²
// (Poiseuille, u_max = F L²/(8ν) = 12.5 µm/s) or U = 12.5 µm/s (Couette). The profiles are
// compared at Morris's times 0.0225, 0.045 and 0.1125 s, and at 0.225 and 0.5 s (within e⁻⁵ of
// steady).
constexpr double kLength = 1e-3, kNu = 1e-6, kRho = 1000.0;
constexpr double kTimes[] = {0.0225, 0.045, 0.1125, 0.225, 0.5};

json ViscousChannel(int n) {
  json doc = Channel(n, kLength, 1.0);
  doc["fluid"]["rest_density"] = kRho;
  doc["fluid"]["viscosity"] = kNu * kRho;
  doc["fluid"]["viscosity_solver"] = "explicit";
  // A speed of sound 800 times the flow's: its step matches the viscous one, the density varies
  // by 10⁻⁶.
  doc["fluid"]["speed_of_sound"] = 0.01;
  doc["time"] = {{"fps", 400.0}, {"duration", kTimes[std::size(kTimes) - 1]}};
  return doc;
}

Row RunStartUp(const std::string& name, int n, const json& doc, const std::function<double(double, double)>& u) {
  Timer timer;
  Simulation sim(LoadScene(doc));
  ProfileError all, last;
  for (const double t : kTimes) {
    while (sim.Time() < t - 1e-12) sim.AdvanceFrame();
    all.Add(sim.Particles(), [&](double y) { return u(y, t); });
  }
  last.Add(sim.Particles(), [&](double y) { return u(y, kTimes[std::size(kTimes) - 1]); });
  Row row{name, n, sim.Particles().Size(), sim.TotalSteps(), timer.Seconds(), all.Value(), {}};
  row.extra = {{"error_final", last.Value()}};
  return row;
}

}  // namespace

double PoiseuilleSeries(double y, double t, double force, double nu, double length) {
  double u = force / (2.0 * nu) * y * (length - y);
  for (int k = 1; k < 400; k += 2) {
    const double kk = k;
    u -= 4.0 * force * length * length / (nu * std::pow(std::numbers::pi, 3) * kk * kk * kk) *
         std::sin(std::numbers::pi * kk * y / length) *
         std::exp(-kk * kk * std::numbers::pi * std::numbers::pi * nu * t / (length * length));
  }
  return u;
}

double CouetteSeries(double y, double t, double wall_speed, double nu, double length) {
  double u = wall_speed * y / length;
  for (int k = 1; k < 400; ++k) {
    const double kk = k;
    u += 2.0 * wall_speed / (kk * std::numbers::pi) * (k % 2 ? -1.0 : 1.0) *
         std::sin(kk * std::numbers::pi * y / length) *
         std::exp(-kk * kk * std::numbers::pi * std::numbers::pi * nu * t / (length * length));
  }
  return u;
}

Row RunPoiseuille(int n, bool) {
  constexpr double kForce = 1e-4;
  json doc = ViscousChannel(n);
  doc["gravity"] = {kForce, 0.0, 0.0};
  return RunStartUp("poiseuille", n, doc,
                    [](double y, double t) { return PoiseuilleSeries(y, t, kForce, kNu, kLength); });
}

Row RunCouette(int n, bool) {
  constexpr double kSpeed = 1.25e-5;
  json doc = ViscousChannel(n);
  doc["domain"]["wall_velocity"] = {kSpeed, 0.0, 0.0};
  return RunStartUp("couette", n, doc,
                    [](double y, double t) { return CouetteSeries(y, t, kSpeed, kNu, kLength); });
}

// A 1 cm column of blood at rest under gravity, between a floor and periodic sides. Released
// from the uncompressed lattice it would ring with its sound wave for minutes; a viscosity of
// 10 Pa·s (implicit) damps that in tens of milliseconds and does nothing at rest. The drift is
// the change of the column's height over the second half of the run, the compression its
// change from the start (weakly compressible: about ρ0gH/(2ρ0c²)).
Row RunHydrostatic(int n, bool quick) {
  constexpr double kHeight = 0.01, kG = 9.81;
  const double dx = kHeight / n;
  json doc = Channel(n, 2.0 * kHeight, 0.5);
  doc["fluid"]["spacing"] = dx;
  doc["blocks"][0]["max"][0] = 8.0 * dx;
  doc["blocks"][0]["max"][2] = 8.0 * dx;
  doc["domain"]["max"] = {8.0 * dx, 2.0 * kHeight, 8.0 * dx};
  doc["fluid"]["viscosity"] = 10.0;
  doc["fluid"]["viscosity_solver"] = "implicit";
  doc["fluid"]["artificial_viscosity"] = 0.05;
  doc["gravity"] = {0.0, -kG, 0.0};
  const double duration = quick ? 0.1 : 0.2;
  doc["time"] = {{"fps", 50.0}, {"duration", duration}};
  Timer timer;
  Simulation sim(LoadScene(doc));
  const double rho0 = sim.GetScene().fluid.rest_density;
  auto top = [&] {
    double y = 0.0;
    for (const auto& x : sim.Particles().x) y = std::max(y, x.y());
    return y;
  };
  const double top0 = top();
  double top_half = top0;
  bool halfway = false;
  while (sim.Time() < duration - 1e-12) {
    sim.AdvanceFrame();
    if (!halfway && sim.Time() >= 0.5 * duration - 1e-9) {
      top_half = top();
      halfway = true;
    }
  }
  const auto& ps = sim.Particles();
  const double top_end = top(), surface = top_end + 0.5 * dx;
  // The pressure at probes on a vertical line, every half spacing from the floor to three
  // spacings below the surface, each the Shepard-normalized poly6 average of the particles'
  // pressures over a kernel radius (as pressure probes in SPH benchmarks are read).
  const double h = sim.KernelRadius();
  double num = 0.0, den = 0.0;
  for (double y = 0.5 * dx; y <= surface - 3.0 * dx + 1e-12; y += 0.5 * dx) {
    const Eigen::Vector3d probe(4.0 * dx, y, 4.0 * dx);
    double pw = 0.0, w = 0.0;
    for (std::size_t i = 0; i < ps.Size(); ++i) {
      const double r2 = (ps.x[i] - probe).squaredNorm();
      if (r2 >= h * h) continue;
      const double q = h * h - r2, wi = q * q * q;
      pw += wi * ps.p[i];
      w += wi;
    }
    const double ref = rho0 * kG * (surface - y);
    num += (pw / w - ref) * (pw / w - ref);
    den += ref * ref;
  }
  Row row{"hydrostatic", n, ps.Size(), sim.TotalSteps(), timer.Seconds(), std::sqrt(num / den), {}};
  row.extra = {{"height_drift", std::abs(top_end - top_half) / kHeight},
               {"compression", (top0 - top_end) / kHeight}};
  return row;
}

// Blood hardening in the Poiseuille channel (L = 1 mm, F = 0.01 m/s²): its timer runs at 1 for
// every particle, μ rises log-linearly from μ_fresh = 3.5 mPa·s at t_start = 0.2 s to 100 μ_fresh
// at t_congealed = 1.2 s, slowly against the channel's viscous time L²/(π²ν) ≤ 0.03 s, so the
// flow follows its steady profile and its peak speed gives the viscosity. The peak is fitted to
// the particles' velocities as a parabola. Measured against the same channel's flow of fresh
// blood before t_start, μ(t) = μ_fresh u_fresh / u(t), the channel's own discretization error
// cancels (Poiseuille measures that); measured against the closed form μ = ρ F L²/(8 u) it does
// not (the further column). Once congealed the blood freezes: the flow must stop.
Row RunHardening(int n, bool) {
  constexpr double kForce = 0.01, kMuFresh = 0.0035, kStart = 0.2, kCongealed = 1.2, kEnd = 1.4;
  json doc = Channel(n, kLength, 1.0);
  doc["fluid"]["viscosity"] = kMuFresh;
  doc["fluid"]["viscosity_solver"] = "implicit";
  doc["fluid"]["speed_of_sound"] = 0.05;
  doc["gravity"] = {kForce, 0.0, 0.0};
  doc["hardening"] = {{"t_start", kStart}, {"t_congealed", kCongealed}, {"mu_congealed", 100.0 * kMuFresh},
                      {"curve", "loglinear"}, {"freeze_congealed", true},
                      {"rates", {{"surface", 1.0}, {"subsurface", 1.0}, {"interior", 1.0}}}};
  doc["time"] = {{"fps", 50.0}, {"duration", kEnd}};
  Timer timer;
  Simulation sim(LoadScene(doc));
  const double rho0 = sim.GetScene().fluid.rest_density;
  auto peak = [&] {
    const auto& ps = sim.Particles();
    double num = 0.0, den = 0.0;
    for (std::size_t i = 0; i < ps.Size(); ++i) {
      const double y = ps.x[i].y() / kLength, phi = 4.0 * y * (1.0 - y);
      num += ps.v[i].x() * phi;
      den += phi * phi;
    }
    return num / den;
  };
  double fresh_sum = 0.0, err2 = 0.0, abs2 = 0.0, worst = 0.0, fastest = 0.0;
  int fresh_frames = 0, samples = 0;
  while (sim.Time() < kEnd - 1e-12) {
    sim.AdvanceFrame();
    const double t = sim.Time(), u = peak();
    if (t > 0.12 - 1e-9 && t < kStart + 1e-9) {
      fresh_sum += u;
      ++fresh_frames;
    }
    if (t > kCongealed + 0.1) {
      for (const auto& v : sim.Particles().v) fastest = std::max(fastest, v.norm());
    }
    // Past the curve's first tenth of a second (the flow has caught up), before congealing.
    if (t < kStart + 0.1 || t > kCongealed - 0.05 || fresh_frames == 0) continue;
    const double curve = kMuFresh * std::pow(100.0, (t - kStart) / (kCongealed - kStart));
    const double e = kMuFresh * (fresh_sum / fresh_frames) / u / curve - 1.0;
    const double e_abs = rho0 * kForce * kLength * kLength / (8.0 * u) / curve - 1.0;
    err2 += e * e;
    abs2 += e_abs * e_abs;
    worst = std::max(worst, std::abs(e));
    ++samples;
  }
  Row row{"hardening", n, sim.Particles().Size(), sim.TotalSteps(), timer.Seconds(),
          samples ? std::sqrt(err2 / samples) : 0.0, {}};
  row.extra = {{"viscosity_error_max", worst},
               {"viscosity_error_closed_form", samples ? std::sqrt(abs2 / samples) : 0.0},
               {"speed_after_congealing", fastest}};
  return row;
}

}  // namespace bleedsim::validation
