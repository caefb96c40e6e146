// Validation of whole runs: a resting drop, the overhanging film with and without adsorption,
// and every scene file in scenes/ loads and steps.
#include <bleedsim/simulation.h>

#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <vector>

namespace bleedsim {
namespace {

using nlohmann::json;

std::filesystem::path ScenesDir() { return std::filesystem::path(BLEEDSIM_SOURCE_DIR) / "scenes"; }

json ReadScene(const std::string& name) {
  std::ifstream in(ScenesDir() / name);
  return json::parse(in);
}

// Particles within `reach` of the skin.
std::size_t Held(const Simulation& sim, double reach) {
  const auto& ps = sim.Particles();
  std::size_t held = 0;
  for (std::size_t i = 0; i < ps.Size(); ++i) {
    const SkinSample q = sim.SkinField()->Query(ps.x[i]);
    if (q.near && std::abs(q.distance) < reach) ++held;
  }
  return held;
}

TEST(Validation, RestingDropStaysOutsideTheSkinAndNearlyIncompressible) {
  json doc = ReadScene("drop_on_plane.json");
  Simulation sim(LoadScene(doc));
  const std::size_t n0 = sim.Particles().Size();
  FrameStats st;
  while (sim.Time() < 0.5) {
    st = sim.AdvanceFrame();
    ASSERT_EQ(st.inside_skin, 0u) << "t = " << st.sim_time;
  }
  EXPECT_EQ(st.removed, 0u);
  EXPECT_EQ(st.particles, n0);
  EXPECT_LT(st.density_error_mean, 0.01);
  EXPECT_LT(st.density_error_max, 0.01);
}

TEST(Validation, FilmUnderAnOverhangStaysWithAdsorptionAndFallsWithout) {
  const double cutoff = LoadScene(ReadScene("overhang_film.json")).adsorption.cutoff;
  double held[2] = {0, 0};
  for (int with = 0; with < 2; ++with) {
    json doc = ReadScene("overhang_film.json");
    doc["adsorption"]["enabled"] = with == 1;
    Simulation sim(LoadScene(doc));
    const std::size_t n0 = sim.Particles().Size();
    FrameStats st;
    while (sim.Time() < 1.0) {
      st = sim.AdvanceFrame();
      ASSERT_EQ(st.inside_skin, 0u);
    }
    held[with] = static_cast<double>(Held(sim, cutoff + 0.001)) / static_cast<double>(n0);
  }
  EXPECT_LT(held[0], 0.05) << "without adsorption the film falls";
  EXPECT_GT(held[1], 0.95) << "with adsorption the film stays for 1 s";
}

TEST(Validation, FreeDropHoldsTogetherWithItsLaplacePressure) {
  // A 1 cm cube of blood in zero gravity rounds into a ball of R ≈ 6.2 mm; inside it the
  // pressure is the Laplace pressure 2σ/R. Nothing is flung off.
  const double half = 0.005;
  json doc = {{"fluid", {{"speed_of_sound", 5.0}}},
              {"gravity", {0, 0, 0}},
              {"blocks", {{{"min", {-half, -half, -half}}, {"max", {half, half, half}}}}},
              {"time", {{"fps", 20}}}};
  Simulation sim(LoadScene(doc));
  FrameStats st;
  while (sim.Time() < 0.5) st = sim.AdvanceFrame();
  const auto& ps = sim.Particles();
  Eigen::Vector3d c = Eigen::Vector3d::Zero();
  for (const auto& x : ps.x) c += x;
  c /= static_cast<double>(ps.Size());
  double r2 = 0, rmax = 0;
  for (const auto& x : ps.x) {
    r2 += (x - c).squaredNorm();
    rmax = std::max(rmax, (x - c).norm());
  }
  const double radius = std::sqrt(r2 / static_cast<double>(ps.Size()) / 0.6);  // of a uniform ball
  double p_in = 0;
  int inside = 0;
  for (std::size_t i = 0; i < ps.Size(); ++i) {
    if ((ps.x[i] - c).norm() < 0.5 * radius) {
      p_in += ps.p[i];
      ++inside;
    }
  }
  p_in /= inside;
  const double laplace = 2.0 * sim.GetScene().fluid.surface_tension / radius;
  EXPECT_NEAR(p_in, laplace, 0.35 * laplace) << "R = " << radius;
  EXPECT_LT(rmax, 1.2 * radius) << "a particle left the drop";
  EXPECT_LT(st.max_speed, 0.05);
}

TEST(Validation, EverySceneFileLoadsAndSteps) {
  int scenes = 0;
  for (const auto& entry : std::filesystem::directory_iterator(ScenesDir())) {
    if (entry.path().extension() != ".json") continue;
    ++scenes;
    SCOPED_TRACE(entry.path().filename().string());
    Scene scene = LoadSceneFile(entry.path().string());
    Simulation sim(std::move(scene));
    ASSERT_TRUE(sim.Particles().Size() > 0 || !sim.Wounds().empty()) << "no blood and no wound";
    for (int k = 0; k < 5; ++k) sim.Step(1.0);
    for (const auto& x : sim.Particles().x) ASSERT_TRUE(x.allFinite());
    const FrameStats st = sim.AdvanceFrame();
    EXPECT_EQ(st.inside_skin, 0u);
  }
  EXPECT_GE(scenes, 4);
}

}  // namespace
}  // namespace bleedsim

namespace bleedsim {
namespace {

// Plane Poiseuille flow: a channel H = 8 mm between walls (y), periodic along x and z, driven by
// g along x; the steady profile is u(y) = g/(2ν)·y(H − y).
std::vector<double> PoiseuilleProfile(const std::string& solver, double& u_max_analytic, int& iterations) {
  const double H = 0.008, g = 1.0, mu = 1.0, rho = 1060.0;
  json doc = {{"fluid", {{"viscosity", mu}, {"surface_tension", 0.0}, {"artificial_viscosity", 0.0},
                         {"viscosity_solver", solver}}},
              {"blocks", {{{"min", {0.0, 0.0, 0.0}}, {"max", {0.01, H, 0.01}}}}},
              {"gravity", {g, 0.0, 0.0}},
              {"domain", {{"min", {0.0, 0.0, 0.0}}, {"max", {0.01, H, 0.01}}, {"boundary", {"periodic", "wall", "periodic"}}}},
              {"time", {{"fps", 100.0}}}};
  Simulation sim(LoadScene(doc));
  iterations = 0;
  while (sim.Time() < 0.05 - 1e-9) iterations = std::max(iterations, sim.AdvanceFrame().viscosity_iterations);
  u_max_analytic = g * H * H / (8.0 * mu / rho);
  std::vector<double> sum(8, 0.0), count(8, 0.0);
  for (std::size_t i = 0; i < sim.Particles().Size(); ++i) {
    const int bin = std::clamp(static_cast<int>(sim.Particles().x[i].y() / H * 8), 0, 7);
    sum[bin] += sim.Particles().v[i].x();
    count[bin] += 1;
  }
  for (int b = 0; b < 8; ++b) sum[b] /= std::max(1.0, count[b]);
  return sum;
}

TEST(Validation, ImplicitViscosityReproducesTheExplicitPoiseuilleProfile) {
  double u_max = 0;
  int it_explicit = 0, it_implicit = 0;
  const auto ex = PoiseuilleProfile("explicit", u_max, it_explicit);
  const auto im = PoiseuilleProfile("implicit", u_max, it_implicit);
  const double H = 0.008;
  for (int b = 0; b < 8; ++b) {
    const double y = (b + 0.5) / 8 * H;
    const double analytic = 4.0 * u_max * y * (H - y) / (H * H);
    std::cout << "y " << y * 1e3 << " mm: explicit " << ex[b] * 1e3 << ", implicit " << im[b] * 1e3
              << ", analytic " << analytic * 1e3 << " mm/s\n";
    EXPECT_NEAR(im[b], ex[b], 0.05 * u_max) << "bin " << b;
  }
  // The parabola's rise from the wall bin to the centre bin: both solvers within 10 %. (Both
  // slip at the walls by about a third of u_max; the wall model is the validation work.)
  const double rise = 4.0 * u_max * (3.5 * 4.5 - 0.5 * 7.5) / 64.0;
  EXPECT_NEAR(ex[3] - ex[0], rise, 0.1 * rise);
  EXPECT_NEAR(im[3] - im[0], rise, 0.1 * rise);
  EXPECT_EQ(it_explicit, 0);
  EXPECT_GT(it_implicit, 0);
  std::cout << "implicit viscosity: at most " << it_implicit << " CG iterations a step\n";
}

}  // namespace
}  // namespace bleedsim

namespace bleedsim {
namespace {

struct DropRun {
  double dt_mean = 0, error_mean = 0, error_max = 0, max_speed = 0;
  std::size_t inside = 0;
};
DropRun RestingDrop(const std::string& pressure, double gravity = -9.81) {
  json doc = ReadScene("drop_on_plane.json");
  doc["fluid"]["pressure"] = pressure;
  doc["gravity"] = {0.0, gravity, 0.0};
  Simulation sim(LoadScene(doc));
  DropRun out;
  int frames = 0;
  while (sim.Time() < 0.5 - 1e-9) {
    const FrameStats st = sim.AdvanceFrame();
    if (st.sim_time <= 0.2) continue;  // after the drop has landed
    ++frames;
    out.dt_mean += st.dt_mean;
    out.error_mean += st.density_error_mean;
    out.error_max = std::max(out.error_max, st.density_error_max);
    out.inside += st.inside_skin;
    out.max_speed = st.max_speed;
  }
  out.dt_mean /= frames;
  out.error_mean /= frames;
  return out;
}

// The mean density error is DFSPH's target. Its largest is one particle's, briefly, and chaotic:
// over runs with gravity changed by 0.1 % steps it spreads from 0.4 % to 2.1 % (ten runs: median
// 0.5–1.2 % across builds whose viscosity sums differ by 10⁻⁴), against tait's 0.38 %. So it is
// taken over five such runs: their median within 1.5 %, none beyond 2.5 %.
TEST(Validation, DfsphTakesThreeTimesTheTaitStepOnARestingDropAtNoWorseMeanDensityError) {
  const DropRun tait = RestingDrop("tait"), dfsph = RestingDrop("dfsph");
  std::cout << "resting drop: tait dt " << tait.dt_mean << " s, density error mean " << tait.error_mean
            << " max " << tait.error_max << "; dfsph dt " << dfsph.dt_mean << " s, mean " << dfsph.error_mean
            << "\n";
  EXPECT_GT(dfsph.dt_mean, 3.0 * tait.dt_mean);
  EXPECT_LE(dfsph.error_mean, tait.error_mean);
  std::vector<double> maxima;
  for (int k = 0; k < 5; ++k) {
    const DropRun run = k == 0 ? dfsph : RestingDrop("dfsph", -9.81 * (1.0 + 1e-3 * k));
    std::cout << "dfsph, gravity ×(1 + " << k << "·10⁻³): largest density error " << run.error_max << "\n";
    maxima.push_back(run.error_max);
    EXPECT_LT(run.error_max, 0.025);
    EXPECT_EQ(run.inside, 0u);
    EXPECT_LT(run.max_speed, 0.2);
  }
  std::nth_element(maxima.begin(), maxima.begin() + 2, maxima.end());
  EXPECT_LT(maxima[2], 0.015);
}

}  // namespace
}  // namespace bleedsim
