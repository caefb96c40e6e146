// The built-in default scene: a knife cut on a forearm, bleeding.
#include <bleedsim/scene.h>

namespace bleedsim {

nlohmann::json DefaultSceneJson() {
  // A forearm (axis along x) held level, with a 4.7 cm kitchen-knife cut across its top that
  // bleeds venous blood from the start: it wells up from the cut, runs around the arm, sticks
  // and drips from the underside. Hardening runs 200 times faster than real clotting, so that
  // blood at the surface starts to harden 1.5 s after it comes out and is scab 1.5 s later.
  // DFSPH keeps the blood within 0.1 % of its density at steps the flow sets (about 1 ms), where
  // an equation of state needs a sound speed ten times the fastest flow (0.04 ms steps). The
  // CFL takes relative speeds: the fastest blood is drops falling clear of the arm into open
  // space, and blood on the skin or on scab counts its speed against the skin. The implicit
  // viscosity stops at a residual of 0.1 % of the velocities (the key's default is 0.01 %;
  // SPlisHSPlasH's for the same solver 1 %): a third fewer iterations for hardening blood.
  return {
      {"skin", {{"shape", "forearm"}}},
      {"fluid",
       {{"spacing", 0.001}, {"rest_density", 1060.0}, {"viscosity", 0.0035},
        {"surface_tension", 0.055}, {"pressure", "dfsph"}, {"viscosity_tolerance", 1e-3}}},
      {"wounds",
       {{{"stroke", {{-0.035, 0.026, -0.012}, {-0.015, 0.029, 0.0}, {0.005, 0.029, 0.012}}},
         {"blade", "knife"},
         {"bleeding", "venous"},
         {"start", 0.0}}}},
      {"adsorption", {{"enabled", true}}},
      {"hardening", {{"enabled", true}, {"time_scale", 200.0}}},
      {"surface", {{"enabled", true}}},
      {"gravity", {0.0, -9.81, 0.0}},
      {"time", {{"duration", 5.0}, {"fps", 30.0}, {"cfl_speed", "approach"}}},
  };
}

}  // namespace bleedsim
