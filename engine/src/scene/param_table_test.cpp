// Tests of the parameter table's live marks: the JSON and Markdown carry them, and
// NonLiveChanges() names exactly the keys of a change that a running simulation cannot take.
#include <bleedsim/params.h>
#include <bleedsim/scene.h>

#include <gtest/gtest.h>

#include <algorithm>

namespace bleedsim {
namespace {

using nlohmann::json;
using Pointers = std::vector<std::string>;

bool IsLive(const std::string& pointer) {
  for (const auto& spec : ParamTable()) {
    if (spec.pointer == pointer) return spec.live;
  }
  ADD_FAILURE() << pointer << " is not declared";
  return false;
}

TEST(ParamTable, LiveMarksAreInTheJsonAndTheMarkdown) {
  for (const json& e : ParamTableJson()) ASSERT_TRUE(e.at("live").is_boolean()) << e.dump();
  EXPECT_TRUE(IsLive("/fluid/viscosity"));
  EXPECT_TRUE(IsLive("/gravity"));
  EXPECT_TRUE(IsLive("/hardening/rates/interior"));
  EXPECT_TRUE(IsLive("/surface/voxel"));
  for (const char* fixed :
       {"/fluid/spacing", "/fluid/pressure", "/fluid/speed_of_sound", "/time/fps",
        "/adsorption/enabled", "/adsorption/cutoff", "/hardening/enabled", "/surface/enabled",
        "/skin/shape", "/wounds/*/stroke", "/blocks/*/min"}) {
    EXPECT_FALSE(IsLive(fixed)) << fixed;
  }
  const std::string md = ParamTableMarkdown();
  EXPECT_NE(md.find("| key | type | default | unit | range | live | description |"),
            std::string::npos);
  EXPECT_NE(md.find("| `/fluid/viscosity` | number | `0.0035` | Pa·s | [0, 10000] | live |"),
            std::string::npos);
}

TEST(ParamTable, NonLiveChangesNamesTheKeysARunningSimulationCannotTake) {
  const json base = LoadScene({{"skin", {{"shape", "plane"}}},
                               {"adsorption", json::object()},
                               {"wounds", {{{"stroke", {{-0.01, 0, 0}, {0.01, 0, 0}}}}}}})
                        .resolved;
  const auto changed = [&](const json& patch) {
    json next = base;
    next.merge_patch(patch);
    return NonLiveChanges(base, LoadScene(next).resolved);
  };
  EXPECT_EQ(NonLiveChanges(base, base), Pointers{});
  EXPECT_EQ(changed({{"gravity", {0, -3, 0}}}), Pointers{});
  EXPECT_EQ(changed({{"fluid", {{"viscosity", 0.01}, {"surface_tension", 0}}},
                     {"time", {{"cfl", 0.2}}},
                     {"adsorption", {{"k", 1e-18}}}}),
            Pointers{});
  EXPECT_EQ(changed({{"fluid", {{"spacing", 0.002}, {"viscosity", 0.01}}}}),
            Pointers{"/fluid/spacing"});
  EXPECT_EQ(changed({{"adsorption", {{"cutoff", 0.002}}}}), Pointers{"/adsorption/cutoff"});
  EXPECT_EQ(changed({{"skin", {{"size", {0.3, 0.3}}}}}), Pointers{"/skin/size"});
  EXPECT_EQ(changed({{"time", {{"fps", 60}}}}), Pointers{"/time/fps"});
  json wounds = base["wounds"];
  wounds[0]["drive"] = 1.0;
  EXPECT_EQ(changed({{"wounds", wounds}}), Pointers{"/wounds"});
  wounds.push_back(base["wounds"][0]);
  EXPECT_EQ(changed({{"wounds", wounds}}), Pointers{"/wounds"});
  EXPECT_EQ(changed({{"blocks", {{{"min", {0, 0, 0}}, {"max", {0.01, 0.01, 0.01}}}}}}),
            Pointers{"/blocks"});
  // Switching a stage on changes its `enabled` and brings keys that are fixed once set.
  const Pointers hardening = changed({{"hardening", {{"enabled", true}}}});
  EXPECT_NE(std::find(hardening.begin(), hardening.end(), "/hardening/enabled"), hardening.end());
  // A key the table does not declare, or a section only one scene has.
  json odd = base;
  odd["extra"] = 1;
  EXPECT_EQ(NonLiveChanges(base, odd), Pointers{"/extra"});
  odd = base;
  odd.erase("surface");
  EXPECT_EQ(NonLiveChanges(base, odd), Pointers{"/surface"});
}

}  // namespace
}  // namespace bleedsim
