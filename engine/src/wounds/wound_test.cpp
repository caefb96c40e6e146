// Wounds: the blade catalogue, the wound keys, and strokes projected onto every kind of skin.
#include "wounds/wound_path.h"
#include "wounds/wound_stage.h"

#include <bleedsim/errors.h>
#include <bleedsim/scene.h>
#include <bleedsim/simulation.h>
#include <bleedsim/wounds.h>

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>
#include <vector>

namespace bleedsim {
namespace {

using nlohmann::json;

TEST(Blades, CatalogueHasTheNamedBladesWithRealisticSizes) {
  for (const char* name : {"scalpel", "razor", "knife", "glass", "serrated"}) {
    const Blade& b = FindBlade(name);
    EXPECT_GT(b.width, 5e-5) << name;
    EXPECT_LT(b.width, 5e-3) << name;
    EXPECT_GT(b.depth, 5e-4) << name;
    EXPECT_LT(b.depth, 2e-2) << name;
  }
  EXPECT_LT(FindBlade("scalpel").width, FindBlade("knife").width);
  EXPECT_LT(FindBlade("razor").depth, FindBlade("scalpel").depth);
  EXPECT_THROW(FindBlade("sword"), InputError);
  const json j = BladesJson();
  ASSERT_EQ(j.size(), Blades().size());
  for (const auto& b : j) {
    EXPECT_TRUE(b["name"].is_string());
    EXPECT_TRUE(b["width"].is_number());
    EXPECT_TRUE(b["depth"].is_number());
  }
}

// What ForNear must give: every particle inserted whose cell is within one of x's, each cell's
// in the order inserted, the cells in ForNear's order.
std::vector<std::uint32_t> NearByBruteForce(const std::vector<Eigen::Vector3d>& x, const std::vector<std::uint32_t>& order,
                                            double cell, const Eigen::Vector3d& at) {
  auto cell_of = [cell](const Eigen::Vector3d& p) {
    return Eigen::Array3d(std::floor(p.x() / cell), std::floor(p.y() / cell), std::floor(p.z() / cell));
  };
  std::vector<std::uint32_t> out;
  const Eigen::Array3d c = cell_of(at);
  for (int a = -1; a <= 1; ++a) {
    for (int b = -1; b <= 1; ++b) {
      for (int d = -1; d <= 1; ++d) {
        for (const std::uint32_t i : order) {
          if ((cell_of(x[i]) == c + Eigen::Array3d(a, b, d)).all()) out.push_back(i);
        }
      }
    }
  }
  return out;
}

TEST(Wounds, NearbyParticlesFindEveryParticleInTheCellsAroundInOrder) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-0.01, 0.01);
  // A box of about 10³ cells, and one so large beside its particles that they are sorted instead.
  for (const double extent : {0.01, 10.0}) {
    SCOPED_TRACE(extent);
    const double cell = 0.002;
    const Eigen::Vector3d lo = Eigen::Vector3d::Constant(-extent), hi = Eigen::Vector3d::Constant(extent);
    detail::NearbyParticles near;
    near.Clear(cell, lo, hi);
    std::vector<Eigen::Vector3d> x;
    std::vector<std::uint32_t> order;
    for (std::uint32_t i = 0; i < 400; ++i) {
      x.emplace_back(u(rng), u(rng), u(rng));
      if (i % 3 == 0) continue;  // not inserted: not near the wound
      near.Insert(i, x[i]);
      order.push_back(i);
    }
    near.Seal();
    // Inserted after the seal (bled this step), inside the box and outside it.
    for (const Eigen::Vector3d& p : {Eigen::Vector3d(0.001, 0.0, -0.001), Eigen::Vector3d(0.0105, 0.0, 0.0)}) {
      x.push_back(p);
      order.push_back(static_cast<std::uint32_t>(x.size() - 1));
      near.Insert(order.back(), p);
    }
    for (int q = 0; q < 60; ++q) {
      const Eigen::Vector3d at = q < 2 ? x[x.size() - 1 - q] : Eigen::Vector3d(u(rng), u(rng), u(rng));
      std::vector<std::uint32_t> found;
      near.ForNear(at, [&](std::uint32_t i) { found.push_back(i); });
      EXPECT_EQ(found, NearByBruteForce(x, order, cell, at)) << "query " << q;
      if (q < 2) {
        EXPECT_FALSE(found.empty());
      }
    }
  }
}

TEST(Wounds, KeysTakeTheBladeAndPresetDefaultsAndCanOverrideThem) {
  json resolved;
  WoundParams w = LoadWound(json::parse(R"({"stroke": [[0,0,0],[0.01,0,0]], "blade": "razor"})"),
                            "/wounds/0", &resolved);
  EXPECT_DOUBLE_EQ(w.width, FindBlade("razor").width);
  EXPECT_DOUBLE_EQ(w.depth, FindBlade("razor").depth);
  EXPECT_EQ(w.bleeding, "venous");
  EXPECT_DOUBLE_EQ(w.drive, FindBleedingPreset("venous").drive);
  EXPECT_EQ(w.stop, std::numeric_limits<double>::infinity());
  EXPECT_DOUBLE_EQ(resolved["width"].get<double>(), w.width);
  w = LoadWound(json::parse(R"({"stroke": [[0,0,0],[0.01,0,0]], "width": 0.002, "depth": 0.006,
                               "bleeding": "arterial"})"), "/wounds/0");
  EXPECT_DOUBLE_EQ(w.width, 0.002);
  EXPECT_DOUBLE_EQ(w.depth, 0.006);
  EXPECT_GT(w.pulsation, 0.0);

  auto error_of = [](const char* text) {
    try {
      LoadScene(json::parse(text));
    } catch (const SceneError& e) {
      return e.Pointer();
    }
    return std::string("no error");
  };
  EXPECT_EQ(error_of(R"({"wounds": [{"blade": "knife"}]})"), "/wounds/0/stroke");
  EXPECT_EQ(error_of(R"({"wounds": [{"stroke": [[0,0,0]]}]})"), "/wounds/0/stroke");
  EXPECT_EQ(error_of(R"({"wounds": [{"stroke": [[0,0,0],[1,0]]}]})"), "/wounds/0/stroke/1");
  EXPECT_EQ(error_of(R"({"wounds": [{"stroke": [[0,0,0],[1,0,0]], "blade": "sword"}]})"),
            "/wounds/0/blade");
  EXPECT_EQ(error_of(R"({"wounds": [{"stroke": [[0,0,0],[1,0,0]], "start": 2, "stop": 1}]})"),
            "/wounds/0/stop");
  EXPECT_EQ(error_of(R"({"wounds": [{"stroke": [[0,0,0],[1,0,0]], "colour": 1}]})"),
            "/wounds/0/colour");
}

// Projects a stroke with the engine's own path code and checks that every path point is on the
// skin (distance ≈ 0 in the distance field), in steps of the spacing.
void ExpectOnSkin(const json& skin, const json& stroke) {
  json doc = {{"skin", skin}, {"wounds", {{{"stroke", stroke}}}}};
  const Scene scene = LoadScene(doc);
  Simulation sim(scene);
  const auto wounds = sim.Wounds();
  ASSERT_EQ(wounds.size(), 1u);
  const WoundInfo& w = wounds[0];
  ASSERT_GE(w.path.size(), 3u);
  for (std::size_t k = 0; k < w.path.size(); ++k) {
    const SkinSample q = sim.SkinField()->Query(w.path[k]);
    ASSERT_TRUE(q.near);
    EXPECT_LT(std::abs(q.distance), 2e-4) << "point " << k;
    EXPECT_GT(q.normal.dot(w.normals[k]), 0.9) << "point " << k;
    if (k > 0) {
      EXPECT_NEAR((w.path[k] - w.path[k - 1]).norm(), scene.fluid.spacing, 0.3 * scene.fluid.spacing);
    }
  }
}

TEST(Wounds, StrokesLandOnPlaneSphereForearmAndMeshFile) {
  ExpectOnSkin({{"shape", "plane"}}, {{-0.02, 0.003, 0.0}, {0.02, -0.002, 0.01}});
  // Over the sphere's pole: the path follows the curve, not the chord.
  ExpectOnSkin({{"shape", "sphere"}}, {{-0.02, 0.047, 0.0}, {0.0, 0.052, 0.0}, {0.02, 0.047, 0.0}});
  ExpectOnSkin({{"shape", "forearm"}}, {{-0.03, 0.027, -0.01}, {0.0, 0.031, 0.01}});
  const auto obj = std::filesystem::temp_directory_path() / "bleedsim_wound_box.obj";
  std::ofstream(obj) << "v -0.05 -0.05 -0.05\nv 0.05 -0.05 -0.05\nv 0.05 0.05 -0.05\n"
                        "v -0.05 0.05 -0.05\nv -0.05 -0.05 0.05\nv 0.05 -0.05 0.05\n"
                        "v 0.05 0.05 0.05\nv -0.05 0.05 0.05\n"
                        "f 1 3 2\nf 1 4 3\nf 5 6 7\nf 5 7 8\nf 1 2 6\nf 1 6 5\n"
                        "f 4 7 3\nf 4 8 7\nf 1 5 8\nf 1 8 4\nf 2 3 7\nf 2 7 6\n";
  // Across the top face of a box read from an OBJ file.
  ExpectOnSkin({{"mesh", obj.string()}}, {{-0.03, 0.053, 0.0}, {0.03, 0.051, 0.02}});
}

TEST(Wounds, StrokeOffTheSkinNamesThePointAndItsDistance) {
  json doc = {{"skin", {{"shape", "plane"}}},
              {"wounds",
               {{{"stroke", {{0.0, 0.001, 0.0}, {0.01, 0.0, 0.0}, {0.02, 0.0, 0.0}, {0.03, 0.02, 0.0}}}}}}};
  try {
    Simulation sim(LoadScene(doc));
    FAIL() << "the stroke 20 mm above the plane was accepted";
  } catch (const SceneError& e) {
    EXPECT_EQ(e.Pointer(), "/wounds/0/stroke/3");
    EXPECT_NE(std::string(e.what()).find("20 mm"), std::string::npos) << e.what();
  }
  // A running simulation rejects it the same way and keeps running.
  doc.erase("wounds");
  Simulation sim(LoadScene(doc));
  EXPECT_THROW(sim.AddWound(json::parse(R"({"stroke": [[0,0,0],[0.01,0.5,0]]})")), SceneError);
  EXPECT_TRUE(sim.Wounds().empty());
  sim.AdvanceFrame();
  // A scene without a skin has nothing to cut.
  Simulation bare(LoadScene(json::object()));
  EXPECT_THROW(bare.AddWound(json::parse(R"({"stroke": [[0,0,0],[0.01,0,0]]})")), SceneError);
}

}  // namespace
}  // namespace bleedsim
