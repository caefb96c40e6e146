// Tests of what a server asks of a running simulation: a surface built on demand.
#include <bleedsim/simulation.h>

#include <gtest/gtest.h>

namespace bleedsim {
namespace {

using nlohmann::json;

// A small block of blood falling onto the floor of the domain.
json Block() {
  return {{"blocks", {{{"min", {0, 0, 0}}, {"max", {0.006, 0.006, 0.006}}}}},
          {"domain", {{"boundary", {"open", "wall", "open"}}}}};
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

}  // namespace
}  // namespace bleedsim
