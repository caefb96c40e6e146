// Tests of what a server asks of a running simulation: a saved and restored state continues as
// the original does, live keys change between steps and the others are refused, and a surface
// is built on demand.
#include <bleedsim/errors.h>
#include <bleedsim/simulation.h>

#include <gtest/gtest.h>

#include <algorithm>
#include <iostream>
#include <sstream>

namespace bleedsim {
namespace {

using nlohmann::json;

// A plane tilted 60° about x, adsorbing; blood that bleeds onto it runs off downhill.
json TiltedPlane() {
  return {
      {"skin",
       {{"shape", "plane"}, {"size", {0.12, 0.12}}, {"transform", {{"rotate_deg", {60, 0, 0}}}}}},
      {"adsorption", json::object()}};
}

const json kCut = {{"stroke", {{-0.02, 0.0, 0.0}, {0.02, 0.0, 0.0}}}};

std::string Save(const Simulation& sim) {
  std::ostringstream out;
  sim.SaveState(out);
  return out.str();
}

void Restore(Simulation& sim, const std::string& state) {
  std::istringstream in(state);
  sim.RestoreState(in);
}

// Advances both simulations `frames` frames and requires them to stay together: counts exactly,
// positions to 1e-9 m. Returns how many coordinates differed at all (0: bitwise equal).
std::size_t ExpectSameRun(Simulation& a, Simulation& b, int frames) {
  std::size_t differing = 0;
  for (int k = 0; k < frames; ++k) {
    const FrameStats sa = a.AdvanceFrame(), sb = b.AdvanceFrame();
    EXPECT_EQ(sa.frame, sb.frame);
    EXPECT_EQ(sa.sim_time, sb.sim_time);
    EXPECT_EQ(sa.steps, sb.steps);
    EXPECT_EQ(sa.particles, sb.particles);
    EXPECT_EQ(sa.emitted, sb.emitted);
    EXPECT_EQ(sa.removed, sb.removed);
    EXPECT_NEAR(sa.bled_volume, sb.bled_volume, 1e-15);
    const auto& xa = a.Particles().x;
    const auto& xb = b.Particles().x;
    if (xa.size() != xb.size()) return differing;
    for (std::size_t i = 0; i < xa.size(); ++i) {
      if (a.Particles().id[i] != b.Particles().id[i] || (xa[i] - xb[i]).norm() >= 1e-9) {
        ADD_FAILURE() << "frame " << sa.frame << ": particle " << i << " (id "
                      << a.Particles().id[i] << ", " << b.Particles().id[i] << ") is "
                      << (xa[i] - xb[i]).norm() << " m apart";
        return differing;
      }
      for (int c = 0; c < 3; ++c) differing += xa[i][c] != xb[i][c];
    }
  }
  const auto wa = a.Wounds(), wb = b.Wounds();
  EXPECT_EQ(wa.size(), wb.size());
  for (std::size_t w = 0; w < std::min(wa.size(), wb.size()); ++w) {
    EXPECT_EQ(wa[w].active, wb[w].active);
    EXPECT_EQ(wa[w].in_vivo, wb[w].in_vivo);
    EXPECT_EQ(wa[w].emitted, wb[w].emitted);
    EXPECT_NEAR(wa[w].held_volume, wb[w].held_volume, 1e-15);
    EXPECT_NEAR(wa[w].open_fraction, wb[w].open_fraction, 1e-9);
    EXPECT_NEAR(wa[w].rate, wb[w].rate, 1e-9 * std::abs(wa[w].rate) + 1e-18);
  }
  return differing;
}

TEST(Checkpoint, RestoredStateContinuesAsTheOriginalWithAnAddedWound) {
  Simulation a(LoadScene(TiltedPlane()));
  a.AdvanceFrame();
  a.AddWound(kCut);  // not in the scene file: the resolved scene carries it
  while (a.Particles().Size() < 20 && a.Time() < 0.5) a.AdvanceFrame();
  ASSERT_GE(a.Particles().Size(), 20u) << "the cut should have bled by now";
  ASSERT_GT(a.Wounds().at(0).in_vivo, 0u);
  const std::string state = Save(a);

  Simulation b(LoadScene(a.GetScene().resolved));
  ASSERT_EQ(b.Wounds().size(), 1u);
  Restore(b, state);
  EXPECT_EQ(b.Time(), a.Time());
  EXPECT_EQ(b.Frame(), a.Frame());
  EXPECT_EQ(b.TotalSteps(), a.TotalSteps());
  EXPECT_EQ(b.Particles().Size(), a.Particles().Size());
  EXPECT_EQ(b.Wounds()[0].in_vivo, a.Wounds()[0].in_vivo);
  EXPECT_EQ(Save(b), state) << "a restored state saves as it was read";

  const std::size_t n = a.Particles().Size(), in_vivo = a.Wounds()[0].in_vivo;
  const std::size_t differing = ExpectSameRun(a, b, 6);
  EXPECT_GT(a.Particles().Size(), n) << "blood should go on coming out";
  std::cout << "checkpoint: " << state.size() << " bytes for " << n << " particles and " << in_vivo
            << " in-vivo particles; " << differing
            << " coordinates not bitwise equal after 6 frames\n";
}

TEST(Checkpoint, RestoredStateContinuesAsTheOriginalWithHardeningAndImplicitViscosity) {
  // A level plane with fast clotting: timers, μ, open fractions and the implicit solver.
  json doc = {
      {"skin", {{"shape", "plane"}, {"size", {0.1, 0.1}}}},
      {"adsorption", json::object()},
      {"hardening", {{"t_start", 0.05}, {"t_congealed", 0.2}, {"rates", {{"interior", 1.0}}}}},
      {"wounds", {{{"stroke", {{-0.01, 0.0, 0.0}, {0.01, 0.0, 0.0}}}}}}};
  Simulation a(LoadScene(doc));
  ASSERT_EQ(a.GetScene().fluid.viscosity_solver, "implicit");
  while (a.Time() < 0.2 - 1e-9) a.AdvanceFrame();
  ASSERT_GT(a.Particles().Size(), 0u);
  const std::string state = Save(a);
  Simulation b(LoadScene(a.GetScene().resolved));
  Restore(b, state);
  const std::size_t differing = ExpectSameRun(a, b, 4);
  std::cout << "checkpoint with hardening: " << differing
            << " coordinates not bitwise equal after 4 frames\n";
}

TEST(Checkpoint, RestoredStateContinuesAsTheOriginalWithDfsphOnManyParticles) {
  // Enough particles that the solvers' sums split into chunks. The chunks add up in the same
  // order every run (on one thread here; on more too, Threads below), so the restored run must
  // be bitwise the original's.
  json doc = {
      {"fluid", {{"pressure", "dfsph"}, {"viscosity_solver", "implicit"}, {"viscosity", 0.05}}},
      {"blocks", {{{"min", {0, 0, 0}}, {"max", {0.012, 0.012, 0.012}}}}},
      {"domain", {{"boundary", {"open", "wall", "open"}}}}};
  const SimulationOptions one_thread{1, nullptr};
  Simulation a(LoadScene(doc), one_thread);
  for (int k = 0; k < 3; ++k) a.AdvanceFrame();
  const std::string state = Save(a);
  Simulation b(LoadScene(a.GetScene().resolved), one_thread);
  Restore(b, state);
  EXPECT_EQ(ExpectSameRun(a, b, 3), 0u) << "not bitwise equal on one thread";
}

TEST(Threads, TwoThreadsRunAsOneDoesToTheBit) {
  // The solvers' sums over enough particles to split into chunks (DFSPH's density errors, the
  // viscosity's CG dot products, the CFL): cut and combined the same way whatever the threads,
  // so a run on two threads is the one-thread run, bit for bit, and so is every run of a scene.
  json doc = {
      {"fluid", {{"pressure", "dfsph"}, {"viscosity_solver", "implicit"}, {"viscosity", 0.05}}},
      {"hardening", {{"enabled", true}, {"time_scale", 200.0}}},
      {"blocks", {{{"min", {0, 0, 0}}, {"max", {0.012, 0.012, 0.012}}}}},
      {"domain", {{"boundary", {"open", "wall", "open"}}}}};
  Simulation one(LoadScene(doc), SimulationOptions{1, nullptr});
  Simulation two(LoadScene(doc), SimulationOptions{2, nullptr});
  ASSERT_GT(one.Particles().Size(), 1024u);  // more than two chunks of the sums
  EXPECT_EQ(ExpectSameRun(one, two, 4), 0u) << "not bitwise equal on one thread and two";
}

TEST(Threads, AWoundsModelSteppedBesideTheStepsBleedsAsOnOneThread) {
  // On two threads a wound's internal model steps as a task beside the next surface step; what
  // it bleeds comes out at that step's end on any number of threads, at the same points.
  json doc = TiltedPlane();
  doc["wounds"] = json::array({kCut});
  Simulation one(LoadScene(doc), SimulationOptions{1, nullptr});
  Simulation two(LoadScene(doc), SimulationOptions{2, nullptr});
  EXPECT_EQ(ExpectSameRun(one, two, 8), 0u) << "not bitwise equal on one thread and two";
  EXPECT_GT(two.Particles().Size(), 20u) << "the cut should have bled by now";
  EXPECT_GT(two.Wounds().at(0).in_vivo, 0u);
}

TEST(Threads, StepsOneAtATimeBleedAsWholeFramesDo) {
  // Step() waits for the wounds' models at its end, AdvanceFrame() only at the frame's: the
  // emissions are the same.
  json doc = TiltedPlane();
  doc["wounds"] = json::array({kCut});
  Simulation frames(LoadScene(doc), SimulationOptions{2, nullptr});
  Simulation steps(LoadScene(doc), SimulationOptions{2, nullptr});
  for (int k = 0; k < 6; ++k) {
    frames.AdvanceFrame();
    const double target = steps.FrameTime(k + 1);
    while (steps.Time() < target) steps.Step(target);
    ASSERT_EQ(steps.Particles().Size(), frames.Particles().Size()) << "frame " << k + 1;
    ASSERT_EQ(steps.TotalSteps(), frames.TotalSteps());
    for (std::size_t i = 0; i < frames.Particles().Size(); ++i) {
      ASSERT_EQ(steps.Particles().x[i], frames.Particles().x[i]) << "frame " << k + 1 << ", particle " << i;
    }
  }
  EXPECT_GT(frames.Particles().Size(), 20u) << "the cut should have bled by now";
  EXPECT_EQ(steps.Wounds().at(0).emitted, frames.Wounds().at(0).emitted);
}

TEST(Checkpoint, GarbageOrTruncatedStreamIsRefusedAndLeavesTheSimulationAsItWas) {
  Simulation a(LoadScene({{"fluid", {{"surface_tension", 0.0}}},
                          {"blocks", {{{"min", {0, 0, 0}}, {"max", {0.004, 0.004, 0.004}}}}}}));
  a.AdvanceFrame();
  const std::string state = Save(a);
  Simulation b(LoadScene(a.GetScene().resolved));
  const auto x0 = b.Particles().x;
  const auto expect_refused = [&](const std::string& bytes, const std::string& words) {
    try {
      Restore(b, bytes);
      ADD_FAILURE() << "accepted a bad state; expected an error with '" << words << "'";
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(words), std::string::npos) << e.what();
    }
    EXPECT_EQ(b.Time(), 0.0);
    EXPECT_EQ(b.Particles().x, x0);
  };
  expect_refused("", "cut short");
  expect_refused("not a state at all, just text", "magic");
  for (const std::size_t cut :
       {std::size_t{9}, std::size_t{60}, state.size() / 2, state.size() - 1}) {
    expect_refused(state.substr(0, cut), "cut short");
  }
  std::string version = state;
  version[8] = 7;
  expect_refused(version, "version 7");
  // Another scene: a different spacing.
  Simulation coarse(LoadScene({{"fluid", {{"spacing", 0.002}}}}));
  std::istringstream in(state);
  EXPECT_THROW(coarse.RestoreState(in), InputError);
  Restore(b, state);
  EXPECT_EQ(b.Particles().x, a.Particles().x);
}

TEST(Checkpoint, AVersionOneStateIsReadWithoutTheViscousWarmStart) {
  // Version 1 had no viscous_a column (the last): such a state restores with it zero.
  Simulation a(LoadScene({{"fluid", {{"viscosity", 0.5}, {"viscosity_solver", "implicit"}}},
                          {"blocks", {{{"min", {0, 0, 0}}, {"max", {0.004, 0.004, 0.004}}}}}}));
  a.AdvanceFrame();
  const auto& dv = a.Particles().viscous_a;
  ASSERT_TRUE(std::any_of(dv.begin(), dv.end(), [](const Eigen::Vector3f& d) { return d.norm() > 0.0f; }));
  std::string state = Save(a);
  const std::string column = "viscous_a";
  const std::string name = std::string(1, static_cast<char>(column.size())) + std::string(3, '\0') + column;
  const std::size_t at = state.find(name);
  ASSERT_NE(at, std::string::npos);
  state.erase(at, name.size() + 4 + 8 + 12 * a.Particles().Size());  // entry size, count, entries
  state[8] = 1;  // the version
  state[96] = static_cast<char>(state[96] - 1);  // the column count, after the 96 bytes of header
  Simulation b(LoadScene(a.GetScene().resolved));
  Restore(b, state);
  EXPECT_EQ(b.Particles().x, a.Particles().x);
  EXPECT_EQ(b.Time(), a.Time());
  for (const auto& d : b.Particles().viscous_a) EXPECT_EQ(d, Eigen::Vector3f::Zero());
  b.AdvanceFrame();
  EXPECT_GT(b.Time(), a.Time());
}

TEST(Checkpoint, WoundCountMismatchIsRefused) {
  json doc = TiltedPlane();
  doc["wounds"] = {kCut};
  Simulation a(LoadScene(doc));
  a.AdvanceFrame();
  const std::string state = Save(a);
  Simulation none(LoadScene(TiltedPlane()));
  try {
    Restore(none, state);
    ADD_FAILURE() << "restored one wound into a simulation without";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("wound count is 1, the simulation has 0"),
              std::string::npos)
        << e.what();
  }
  doc["wounds"].push_back({{"stroke", {{-0.02, 0.00866, -0.005}, {0.02, 0.00866, -0.005}}}});
  Simulation two(LoadScene(doc));
  std::istringstream in(state);
  EXPECT_THROW(two.RestoreState(in), InputError);
  // A wound along another cut has another bucket count.
  json other = TiltedPlane();
  other["wounds"] = {{{"stroke", {{-0.04, 0.0, 0.0}, {0.04, 0.0, 0.0}}}}};
  Simulation longer(LoadScene(other));
  std::istringstream in2(state);
  EXPECT_THROW(longer.RestoreState(in2), InputError);
}

// A small block of blood falling onto the floor of the domain.
json Block() {
  return {{"blocks", {{{"min", {0, 0, 0}}, {"max", {0.006, 0.006, 0.006}}}}},
          {"domain", {{"boundary", {"open", "wall", "open"}}}}};
}

TEST(LiveParams, ViscosityChangesTheParticlesMuAndTheRunGoesOn) {
  Simulation sim(LoadScene(Block()));
  ASSERT_EQ(sim.GetScene().fluid.viscosity_solver, "explicit");
  sim.AdvanceFrame();
  const std::size_t n = sim.Particles().Size();
  const std::vector<std::string> stages = sim.StageNames();
  json next = sim.GetScene().resolved;
  next["fluid"]["viscosity"] = 0.02;
  next["gravity"] = {0.0, -5.0, 0.0};
  sim.UpdateParams(LoadScene(next));
  EXPECT_EQ(sim.GetScene().fluid.viscosity, 0.02);
  EXPECT_EQ(sim.GetScene().resolved, next);
  EXPECT_EQ(sim.StageNames(), stages);
  for (const float mu : sim.Particles().mu) ASSERT_EQ(mu, 0.02f);
  const double t = sim.Time();
  for (int k = 0; k < 2; ++k) sim.AdvanceFrame();
  EXPECT_GT(sim.Time(), t);
  EXPECT_EQ(sim.Particles().Size(), n);
  for (const float mu : sim.Particles().mu) ASSERT_EQ(mu, 0.02f);

  // Surface tension to 0 takes its stage away; back on brings it back.
  next["fluid"]["surface_tension"] = 0.0;
  sim.UpdateParams(LoadScene(next));
  const std::vector<std::string> without = sim.StageNames();
  EXPECT_EQ(std::count(without.begin(), without.end(), "surface_tension"), 0);
  sim.AdvanceFrame();
  next["fluid"]["surface_tension"] = 0.05;
  sim.UpdateParams(LoadScene(next));
  EXPECT_EQ(sim.StageNames(), stages);
  sim.AdvanceFrame();
}

TEST(LiveParams, NonLiveKeysAreRefusedNamingTheKey) {
  Simulation sim(LoadScene(Block()));
  sim.AdvanceFrame();
  json next = sim.GetScene().resolved;
  next["fluid"]["spacing"] = 0.002;
  next["fluid"]["viscosity"] = 0.02;
  try {
    sim.UpdateParams(LoadScene(next));
    ADD_FAILURE() << "changed the spacing of a running simulation";
  } catch (const SceneError& e) {
    EXPECT_EQ(e.Pointer(), "/fluid/spacing");
  }
  EXPECT_EQ(sim.GetScene().fluid.spacing, 0.001);
  EXPECT_EQ(sim.GetScene().fluid.viscosity, 0.0035);
  next = sim.GetScene().resolved;
  next["blocks"][0]["velocity"] = {0.0, 1.0, 0.0};
  next["hardening"] = json::object();
  try {
    sim.UpdateParams(LoadScene(next));
    ADD_FAILURE() << "changed a block and switched hardening on in a running simulation";
  } catch (const SceneError& e) {
    EXPECT_EQ(e.Pointer(), "/blocks");
    EXPECT_NE(std::string(e.what()).find("/hardening/enabled"), std::string::npos) << e.what();
  }
}

TEST(LiveParams, WoundsAndTheirStateAreKept) {
  Simulation sim(LoadScene(TiltedPlane()));
  sim.AddWound(kCut);
  for (int k = 0; k < 3; ++k) sim.AdvanceFrame();
  const WoundInfo before = sim.Wounds().at(0);
  ASSERT_GT(before.in_vivo, 0u);
  json next = sim.GetScene().resolved;
  next["fluid"]["viscosity"] = 0.005;
  next["adsorption"]["a_adsorb"] = 10.0;
  sim.UpdateParams(LoadScene(next));
  ASSERT_EQ(sim.Wounds().size(), 1u);
  const WoundInfo after = sim.Wounds()[0];
  EXPECT_EQ(after.in_vivo, before.in_vivo);
  EXPECT_EQ(after.emitted, before.emitted);
  EXPECT_EQ(after.held_volume, before.held_volume);
  EXPECT_EQ(sim.StageNames().back(), "wounds");
  for (int k = 0; k < 2; ++k) sim.AdvanceFrame();
  EXPECT_GT(sim.Wounds()[0].bled_volume, before.bled_volume);
}

TEST(Surface, BuiltOnDemandWhileFramesBuildNone) {
  json doc = Block();
  doc["surface"] = json::object();
  Simulation sim(LoadScene(doc));
  sim.SetSurfaceWanted(false);
  EXPECT_EQ(sim.AdvanceFrame().triangles, 0u);
  EXPECT_TRUE(sim.Surface().triangles.empty());
  const SurfaceMesh& mesh = sim.BuildSurface();
  EXPECT_FALSE(mesh.triangles.empty());
  EXPECT_EQ(&mesh, &sim.Surface());
  EXPECT_GT(mesh.Volume(), 0.5 * 0.006 * 0.006 * 0.006);
  // As a frame builds it.
  sim.SetSurfaceWanted(true);
  Simulation twin(LoadScene(doc));
  twin.AdvanceFrame();
  Simulation other(LoadScene(doc));
  other.SetSurfaceWanted(false);
  other.AdvanceFrame();
  EXPECT_EQ(other.BuildSurface().triangles.size(), twin.Surface().triangles.size());

  Simulation bare(LoadScene(Block()));
  bare.AdvanceFrame();
  EXPECT_TRUE(bare.BuildSurface().triangles.empty());
}

TEST(Surface, OverlappedFramesEachGetTheirOwnSurface) {
  // Blood bleeding onto a plane and clotting into scab, with each frame's surface built while
  // the next frame steps: after a frame, the surface is the frame before's, the mesh its saved
  // state builds at once, to the bit.
  json doc = {
      {"skin", {{"shape", "plane"}, {"size", {0.1, 0.1}}}},
      {"adsorption", json::object()},
      {"hardening", {{"t_start", 0.05}, {"t_congealed", 0.15}, {"rates", {{"interior", 1.0}}}}},
      {"wounds", {{{"stroke", {{-0.01, 0.0, 0.0}, {0.01, 0.0, 0.0}}}}}},
      {"surface", json::object()}};
  Simulation sim(LoadScene(doc), SimulationOptions{2, nullptr});
  sim.SetSurfaceOverlap(true);
  ASSERT_TRUE(sim.SurfaceOverlapped());
  std::string before;  // the state of the frame before
  std::size_t congealed = 0, compared = 0;
  while (sim.Time() < 0.45 - 1e-9) {
    const FrameStats st = sim.AdvanceFrame();
    EXPECT_EQ(st.triangles, 0u);
    EXPECT_TRUE(std::none_of(st.stages.begin(), st.stages.end(), [](const auto& e) { return e.first == "surface"; }));
    if (!before.empty()) {
      ASSERT_EQ(sim.SurfaceFrame(), st.frame - 1);
      Simulation twin(LoadScene(sim.GetScene().resolved), SimulationOptions{1, nullptr});
      Restore(twin, before);
      const SurfaceMesh& own = twin.BuildSurface();
      EXPECT_EQ(sim.Surface().triangles, own.triangles) << st.frame;
      EXPECT_EQ(sim.Surface().vertices, own.vertices) << st.frame;
      EXPECT_EQ(sim.Surface().hardening, own.hardening) << st.frame;
      EXPECT_GT(sim.SurfaceSeconds(), 0.0);
      compared += own.triangles.empty() ? 0 : 1;
    }
    congealed = st.congealed;
    before = Save(sim);
  }
  EXPECT_GT(congealed, 0u);  // the scab's still bricks were at work
  EXPECT_GE(compared, 8u);
  const long last = sim.Frame();
  EXPECT_FALSE(sim.FinishSurface().triangles.empty());
  EXPECT_EQ(sim.SurfaceFrame(), last);
  // Built on demand, and after the overlap is off, at once.
  EXPECT_EQ(sim.BuildSurface().triangles.size(), sim.Surface().triangles.size());
  sim.SetSurfaceOverlap(false);
  EXPECT_GT(sim.AdvanceFrame().triangles, 0u);
  EXPECT_EQ(sim.SurfaceFrame(), sim.Frame());
  // On one thread there is nothing to overlap.
  Simulation one(LoadScene(doc), SimulationOptions{1, nullptr});
  one.SetSurfaceOverlap(true);
  EXPECT_FALSE(one.SurfaceOverlapped());
}

}  // namespace
}  // namespace bleedsim
