// Stage physics in small set-ups: adsorption (eq. 3), hardening curve and layers, guards.
#include "sph/stages.h"

#include <algorithm>
#include <bleedsim/errors.h>
#include <bleedsim/simulation.h>

#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include <cmath>
#include <thread>

namespace bleedsim {
namespace {

using nlohmann::json;

TEST(Adsorption, AccelerationFollowsEquation3WithinTheCutoff) {
  AdsorptionParams p{true, 2.5e-18, -0.002, 20.0, 0.004};
  for (double d : {0.0005, 0.001, 0.002, 0.0035}) {
    EXPECT_NEAR(detail::AdsorptionUeda::Acceleration(p, d), p.k / std::pow(d - p.d_adsorb, 7) + p.a_adsorb, 1e-9);
  }
  EXPECT_EQ(detail::AdsorptionUeda::Acceleration(p, 0.0041), 0.0);
  // Bounded at the skin when d_adsorb < 0.
  EXPECT_LT(detail::AdsorptionUeda::Acceleration(p, 0.0), 1e3);
}

TEST(Adsorption, PullsAParticleTowardTheSkinAlongItsNormal) {
  // One particle 2 mm above a plane tilted by 30°, no gravity: its first step's velocity change
  // is −a(d)·dt·n.
  json doc = {{"skin", {{"shape", "plane"}, {"transform", {{"rotate_deg", {30, 0, 0}}}}}},
              {"fluid", {{"surface_tension", 0.0}, {"viscosity", 0.0}}},
              {"adsorption", json::object()},
              {"gravity", {0, 0, 0}},
              {"blocks", {{{"min", {-0.0005, 0.0015, -0.0005}}, {"max", {0.0005, 0.0025, 0.0005}}}}}};
  // Place the particle on the rotated plane's normal.
  const Eigen::Vector3d n = Eigen::AngleAxisd(M_PI / 6, Eigen::Vector3d::UnitX()) * Eigen::Vector3d::UnitY();
  const Eigen::Vector3d c = 0.002 * n;
  doc["blocks"][0]["min"] = {c.x() - 0.0005, c.y() - 0.0005, c.z() - 0.0005};
  doc["blocks"][0]["max"] = {c.x() + 0.0005, c.y() + 0.0005, c.z() + 0.0005};
  Simulation sim(LoadScene(doc));
  ASSERT_EQ(sim.Particles().Size(), 1u);
  sim.Step(1e-4);
  const double dt = sim.Time();
  const double a = detail::AdsorptionUeda::Acceleration(sim.GetScene().adsorption, 0.002);
  const Eigen::Vector3d dv = sim.Particles().v[0];
  EXPECT_NEAR(dv.dot(n), -a * dt, 1e-3 * a * dt);
  EXPECT_LT((dv - dv.dot(n) * n).norm(), 1e-6 * a * dt);
}

TEST(Hardening, CurveRisesFromFreshToCongealed) {
  HardeningParams p;
  p.enabled = true;
  p.t_start = 100;
  p.t_congealed = 300;
  p.mu_congealed = 3.5;
  const double fresh = 0.0035;
  EXPECT_DOUBLE_EQ(detail::HardeningUeda::Viscosity(p, fresh, 0), fresh);
  EXPECT_DOUBLE_EQ(detail::HardeningUeda::Viscosity(p, fresh, 100), fresh);
  EXPECT_NEAR(detail::HardeningUeda::Viscosity(p, fresh, 200), 0.5 * (fresh + 3.5), 1e-12);
  EXPECT_DOUBLE_EQ(detail::HardeningUeda::Viscosity(p, fresh, 300), 3.5);
  EXPECT_DOUBLE_EQ(detail::HardeningUeda::Viscosity(p, fresh, 1000), 3.5);
  p.curve = "loglinear";
  EXPECT_NEAR(detail::HardeningUeda::Viscosity(p, fresh, 200), std::sqrt(fresh * 3.5), 1e-12);
  EXPECT_NEAR(HardeningValue(150, p), 0.25, 1e-12);
  EXPECT_EQ(HardeningValue(50, p), 0.0);
  EXPECT_EQ(HardeningValue(400, p), 1.0);
}

TEST(Hardening, SlabHasSurfaceOnTopSubsurfaceBelowAndInteriorAtTheSkin) {
  // A 12-layer slab on a plane, periodic sideways: an infinite film. Rows within one kernel
  // radius (two spacings) of the top row are subsurface. With DFSPH, whose pressure pass takes
  // the density, UpdateDerived computes it on its own.
  const double dx = 0.001;
  for (const std::string pressure : {"tait", "dfsph"}) {
    SCOPED_TRACE(pressure);
    json doc = {{"skin", {{"shape", "plane"}, {"size", {0.05, 0.05}}}},
                {"hardening", json::object()},
                {"domain", {{"min", {-0.006, -0.01, -0.006}}, {"max", {0.006, 0.03, 0.006}},
                            {"boundary", {"periodic", "open", "periodic"}}}},
                {"blocks", {{{"min", {-0.006, 0.0, -0.006}}, {"max", {0.006, 12 * dx, 0.006}}}}}};
    doc["fluid"]["pressure"] = pressure;
    Simulation sim(LoadScene(doc));
    sim.UpdateDerived();
    const auto& ps = sim.Particles();
    int checked[3] = {0, 0, 0};
    for (std::size_t i = 0; i < ps.Size(); ++i) {
      const int row = static_cast<int>(std::floor(ps.x[i].y() / dx));  // 0 at the skin, 11 on top
      if (row == 11) {
        EXPECT_EQ(ps.layer[i], Layer::kSurface) << ps.x[i].transpose();
        // The density was computed: the top row has half a support of blood above it empty.
        EXPECT_LT(ps.rho[i], 0.9 * sim.GetScene().fluid.rest_density);
        ++checked[0];
      } else if (row == 10) {
        EXPECT_EQ(ps.layer[i], Layer::kSubsurface) << ps.x[i].transpose();
        ++checked[1];
      } else if (row <= 8) {
        EXPECT_EQ(ps.layer[i], Layer::kInterior) << ps.x[i].transpose();
        ++checked[2];
      }
    }
    EXPECT_EQ(checked[0], 144);
    EXPECT_EQ(checked[1], 144);
    EXPECT_EQ(checked[2], 9 * 144);
  }
}

TEST(Hardening, LayersAreTheSameFromSurfaceTensionsGradient) {
  // With surface tension on and the skin fully wetted, hardening takes surface tension's colour
  // gradient of the step (before the move) instead of its own: the slab's layers after a step
  // are those without surface tension, where hardening sums the gradient itself.
  const double dx = 0.001;
  std::vector<Layer> layers[2];
  for (const double sigma : {0.0, 0.055}) {
    SCOPED_TRACE(sigma);
    json doc = {{"skin", {{"shape", "plane"}, {"size", {0.05, 0.05}}, {"wetting", 1.0}}},
                {"hardening", json::object()},
                {"time", {{"fps", 1000.0}}},
                {"domain", {{"min", {-0.006, -0.01, -0.006}}, {"max", {0.006, 0.03, 0.006}},
                            {"boundary", {"periodic", "open", "periodic"}}}},
                {"blocks", {{{"min", {-0.006, 0.0, -0.006}}, {"max", {0.006, 12 * dx, 0.006}}}}}};
    doc["fluid"]["pressure"] = "dfsph";
    doc["fluid"]["surface_tension"] = sigma;
    Simulation sim(LoadScene(doc));
    const FrameStats f = sim.AdvanceFrame();
    ASSERT_GE(f.steps, 1);
    const auto& ps = sim.Particles();
    std::vector<std::pair<std::uint32_t, Layer>> by_id;
    for (std::size_t i = 0; i < ps.Size(); ++i) by_id.emplace_back(ps.id[i], ps.layer[i]);
    std::sort(by_id.begin(), by_id.end());
    for (const auto& [id, layer] : by_id) layers[sigma > 0].push_back(layer);
    int surface = 0;
    for (std::size_t i = 0; i < ps.Size(); ++i) surface += ps.layer[i] == Layer::kSurface;
    EXPECT_EQ(surface, 144);  // the top row
  }
  EXPECT_EQ(layers[0], layers[1]);
}

TEST(Hardening, BlockThatHasAllCongealedStaysAsItFroze) {
  // Once every particle is scab, a step has nothing to move: the scab's density, layer, timer,
  // viscosity and place stay as they froze (an empty list of moving particles is not "all").
  const double dx = 0.001;
  json doc = {{"skin", {{"shape", "plane"}, {"size", {0.05, 0.05}}}},
              {"hardening", {{"time_scale", 1.0e6}, {"freeze_congealed", true}}},
              {"domain", {{"min", {-0.006, -0.01, -0.006}}, {"max", {0.006, 0.03, 0.006}},
                          {"boundary", {"periodic", "open", "periodic"}}}},
              {"blocks", {{{"min", {-0.003, 0.0, -0.003}}, {"max", {0.003, 4 * dx, 0.003}}}}}};
  doc["fluid"]["pressure"] = "dfsph";
  Simulation sim(LoadScene(doc));
  FrameStats f = sim.AdvanceFrame();
  ASSERT_EQ(f.congealed, f.particles);
  const ParticleStore before = sim.Particles();
  f = sim.AdvanceFrame();
  ASSERT_GE(f.steps, 1);
  const ParticleStore& after = sim.Particles();
  ASSERT_EQ(after.Size(), before.Size());
  for (std::size_t i = 0; i < after.Size(); ++i) {
    ASSERT_EQ(after.id[i], before.id[i]);
    EXPECT_EQ(after.rho[i], before.rho[i]) << i;
    EXPECT_EQ(after.layer[i], before.layer[i]) << i;
    EXPECT_EQ(after.timer[i], before.timer[i]) << i;
    EXPECT_EQ(after.mu[i], before.mu[i]) << i;
    EXPECT_EQ(after.x[i], before.x[i]) << i;
    EXPECT_EQ(after.v[i].squaredNorm(), 0.0) << i;
  }
}

TEST(Hardening, SurfaceTimersRunFastestAndSetMu) {
  const double dx = 0.001;
  json doc = {{"skin", {{"shape", "plane"}, {"size", {0.05, 0.05}}}},
              {"hardening", {{"t_start", 0.001}, {"t_congealed", 1.0}, {"mu_congealed", 0.35}, {"freeze_congealed", false}}},
              {"domain", {{"min", {-0.006, -0.01, -0.006}}, {"max", {0.006, 0.03, 0.006}},
                          {"boundary", {"periodic", "open", "periodic"}}}},
              {"blocks", {{{"min", {-0.006, 0.0, -0.006}}, {"max", {0.006, 8 * dx, 0.006}}}}}};
  Simulation sim(LoadScene(doc));
  for (int k = 0; k < 3; ++k) sim.AdvanceFrame();
  const auto& ps = sim.Particles();
  double t_surface = 0, t_interior = 0;
  for (std::size_t i = 0; i < ps.Size(); ++i) {
    EXPECT_NEAR(ps.mu[i], detail::HardeningUeda::Viscosity(sim.GetScene().hardening, 0.0035, ps.timer[i]), 1e-6);
    // The timer is a float column summed step by step: equal to the time to float rounding.
    EXPECT_LE(ps.timer[i], sim.Time() * (1.0 + 1e-4));
    if (ps.layer[i] == Layer::kSurface) t_surface = std::max<double>(t_surface, ps.timer[i]);
    if (ps.layer[i] == Layer::kInterior) t_interior = std::max<double>(t_interior, ps.timer[i]);
  }
  EXPECT_GT(t_surface, 0.9 * sim.Time());
  EXPECT_LT(t_interior, t_surface);
}

TEST(Simulation, FramesLandExactlyOnFrameTimes) {
  json doc = {{"fluid", {{"surface_tension", 0.0}}},
              {"time", {{"fps", 7.0}}},
              {"blocks", {{{"min", {0, 0, 0}}, {"max", {0.004, 0.004, 0.004}}}}}};
  Simulation sim(LoadScene(doc));
  for (long k = 1; k <= 3; ++k) {
    const FrameStats st = sim.AdvanceFrame();
    EXPECT_DOUBLE_EQ(st.sim_time, static_cast<double>(k) / 7.0);
    EXPECT_EQ(st.frame, k);
    EXPECT_GT(st.steps, 0);
    EXPECT_LE(st.dt_min, st.dt_mean);
  }
  EXPECT_EQ(sim.StageNames(), (std::vector<std::string>{"neighbors", "density", "pressure", "viscosity", "integrate"}));
}

// A 4 mm cube of blood moving at 3 m/s: with the relative CFL its step is max_dt clear of
// everything; heading into the skin or sliding along it, its speed counts.
struct CubeSteps {
  double first_dt;  // the first step's, from the cube's own velocity
  FrameStats frame;  // the rest of a 10 ms frame
};
CubeSteps MovingCube(const std::string& cfl_speed, const json& skin, const Eigen::Vector3d& at,
                     const Eigen::Vector3d& velocity) {
  json doc = {{"fluid", {{"surface_tension", 0.0}, {"pressure", "dfsph"}}},
              {"gravity", {0, 0, 0}},
              {"time", {{"fps", 100.0}, {"cfl_speed", cfl_speed}}},
              {"blocks", {{{"min", {at.x() - 0.002, at.y(), at.z() - 0.002}},
                           {"max", {at.x() + 0.002, at.y() + 0.004, at.z() + 0.002}},
                           {"velocity", {velocity.x(), velocity.y(), velocity.z()}}}}}};
  if (!skin.is_null()) doc["skin"] = skin;
  Simulation sim(LoadScene(doc));
  EXPECT_GT(sim.Particles().Size(), 50u);
  sim.Step(1.0);
  const double dt = sim.Time();
  return {dt, sim.AdvanceFrame()};
}

TEST(TimeStep, AFallingCubeClearOfEverythingStepsByItsInnerMotion) {
  const double cfl_dt = 0.4 * 0.001 / 3.0;
  const CubeSteps rel = MovingCube("relative", nullptr, {0, 0, 0}, {0, -3, 0});
  EXPECT_DOUBLE_EQ(rel.first_dt, 0.002);  // max_dt
  EXPECT_EQ(rel.frame.steps, 4);          // and so on through the frame
  const CubeSteps abs = MovingCube("absolute", nullptr, {0, 0, 0}, {0, -3, 0});
  EXPECT_NEAR(abs.first_dt, cfl_dt, 1e-12);
  EXPECT_GE(abs.frame.steps, 70);
}

TEST(TimeStep, TheSkinCountsTheNormalSpeedAndTheSlidingSpeedWhereItBends) {
  const json plane = {{"shape", "plane"}};
  // Falling onto the plane from 3 mm: the full speed.
  EXPECT_NEAR(MovingCube("relative", plane, {0, 0.003, 0}, {0, -3, 0}).first_dt, 0.4 * 0.001 / 3.0, 1e-12);
  // Sliding along it 1 mm up: the relative speed counts the sliding speed in full, since the
  // sheet ends (its edge turns the closest point by a right angle).
  EXPECT_NEAR(MovingCube("relative", plane, {0, 0.001, 0}, {3, 0, 0}).first_dt, 0.4 * 0.001 / 3.0, 1e-9);
}

// Two 4 mm cubes of blood side by side along x, moving at ±3 m/s: the first step's dt.
double FirstStepOfTwoCubes(const std::string& cfl_speed, double speed) {
  auto cube = [](double x0, double vx) {
    return json{{"min", {x0, 0.0, -0.002}}, {"max", {x0 + 0.004, 0.004, 0.002}}, {"velocity", {vx, 0, 0}}};
  };
  // No viscosity: its force on the velocity jump between the cubes would set the step instead.
  const json doc = {{"fluid", {{"surface_tension", 0.0}, {"viscosity", 0.0}, {"pressure", "dfsph"}}},
                    {"gravity", {0, 0, 0}},
                    {"time", {{"fps", 100.0}, {"cfl_speed", cfl_speed}}},
                    {"blocks", {cube(-0.004, -speed), cube(0.0, speed)}}};
  Simulation sim(LoadScene(doc));
  sim.Step(1.0);
  return sim.Time();
}

TEST(TimeStep, TheApproachSpeedCountsOnlyPairsThatClose) {
  const double max_dt = 0.002, cfl_dt = 0.4 * 0.001 / 6.0;  // 3 m/s each way: 6 m/s between
  // Parting: no pair closes, so nothing but max_dt limits the step; the relative speed does.
  EXPECT_DOUBLE_EQ(FirstStepOfTwoCubes("approach", 3.0), max_dt);
  EXPECT_NEAR(FirstStepOfTwoCubes("relative", 3.0), cfl_dt, 1e-6 * cfl_dt);
  // Meeting head on: the pairs across the gap close at 6 m/s along x, and both modes see it.
  EXPECT_NEAR(FirstStepOfTwoCubes("approach", -3.0), cfl_dt, 1e-6 * cfl_dt);
  EXPECT_NEAR(FirstStepOfTwoCubes("relative", -3.0), cfl_dt, 1e-6 * cfl_dt);
}

TEST(TimeStep, TheApproachSpeedCountsTheSkinOnlyWhenHeadingIntoIt) {
  const json plane = {{"shape", "plane"}};
  // Falling onto the plane from 3 mm: the full speed.
  EXPECT_NEAR(MovingCube("approach", plane, {0, 0.003, 0}, {0, -3, 0}).first_dt, 0.4 * 0.001 / 3.0, 1e-12);
  // Rising off it at 1 m/s from 1 mm: none, where the relative speed takes short steps until
  // the cube is out of the skin's reach.
  const FrameStats rising = MovingCube("approach", plane, {0, 0.001, 0}, {0, 1, 0}).frame;
  const FrameStats rising_rel = MovingCube("relative", plane, {0, 0.001, 0}, {0, 1, 0}).frame;
  EXPECT_LE(rising.steps, 5);  // max_dt, the frame's last stretch split in two
  EXPECT_GE(rising_rel.steps, 2 * rising.steps);
  // Sliding along it: a flat sheet never closes on a sliding particle.
  EXPECT_LE(MovingCube("approach", plane, {0, 0.001, 0}, {1, 0, 0}).frame.steps, 5);
}

TEST(Simulation, OpenDomainRemovesAndCountsLeavingParticles) {
  json doc = {{"fluid", {{"surface_tension", 0.0}}},
              {"domain", {{"min", {-0.01, -0.01, -0.01}}, {"max", {0.01, 0.01, 0.01}}}},
              {"blocks", {{{"min", {-0.002, -0.002, -0.002}}, {"max", {0.002, 0.002, 0.002}}}}}};
  Simulation sim(LoadScene(doc));
  const std::size_t n0 = sim.Particles().Size();
  FrameStats st;
  while (sim.Time() < 0.2) st = sim.AdvanceFrame();  // falls 0.2 m: out of the box
  EXPECT_EQ(st.particles, 0u);
  EXPECT_EQ(st.removed, n0);
  EXPECT_EQ(st.emitted, n0);
}

TEST(Simulation, NanStopsTheRunNamingStepAndParticle) {
  // The integrator's guard, fed a particle whose velocity is NaN.
  const Scene scene = LoadScene(json{{"domain", {{"min", {-1, -1, -1}}, {"max", {1, 1, 1}}}}});
  detail::SimState s(scene, 0.002);
  s.spacing = 0.001;
  s.h = 0.002;
  s.sound_speed = 2.0;
  s.t_limit = 1.0;
  s.step = 41;
  s.ps.Resize(2);
  s.ps.id = {7, 9};
  s.ps.v[1] = Eigen::Vector3d(std::nan(""), 0, 0);
  s.grid.Build(s.ps.x);  // the step's lists, as the neighbours stage leaves them
  detail::Integrate integrate;
  try {
    integrate.Run(s);
    FAIL() << "no DivergenceError";
  } catch (const DivergenceError& e) {
    EXPECT_EQ(e.Step(), 41);
    EXPECT_EQ(e.ParticleId(), 9u);
    EXPECT_NE(std::string(e.what()).find("step 41"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("particle 9"), std::string::npos) << e.what();
  }
}

TEST(Simulation, ManySimulationsShareAProcessWithoutInterfering) {
  // No globals: two copies of a scene stepped in two threads, beside a third, different scene,
  // end bit-identical to each other.
  const json doc = {{"skin", {{"shape", "plane"}}}, {"adsorption", json::object()},
                    {"hardening", json::object()},
                    {"blocks", {{{"min", {-0.003, 0.0, -0.003}}, {"max", {0.003, 0.004, 0.003}}}}}};
  json other = doc;
  other["gravity"] = {0.0, 0.0, -9.81};
  Simulation a(LoadScene(doc)), b(LoadScene(doc)), c(LoadScene(other));
  auto run = [](Simulation& sim) {
    for (int k = 0; k < 40; ++k) sim.Step(1.0);
  };
  std::thread ta(run, std::ref(a)), tc(run, std::ref(c));
  run(b);
  ta.join();
  tc.join();
  ASSERT_EQ(a.Particles().Size(), b.Particles().Size());
  EXPECT_EQ(a.Time(), b.Time());
  for (std::size_t i = 0; i < a.Particles().Size(); ++i) {
    ASSERT_EQ(a.Particles().x[i], b.Particles().x[i]) << i;
    ASSERT_EQ(a.Particles().timer[i], b.Particles().timer[i]) << i;
  }
  EXPECT_NE(a.Particles().x[0], c.Particles().x[0]);
}

TEST(Simulation, CancelsBetweenStages) {
  json doc = {{"blocks", {{{"min", {0, 0, 0}}, {"max", {0.004, 0.004, 0.004}}}}}};
  Simulation sim(LoadScene(doc));
  sim.SetInterrupter([] { return true; });
  EXPECT_THROW(sim.AdvanceFrame(), Cancelled);
}

}  // namespace
}  // namespace bleedsim
