// The built-in default scene: a forearm with blood poured onto it from above.
#include <bleedsim/scene.h>

namespace bleedsim {

nlohmann::json DefaultSceneJson() {
  // A forearm (axis along x) held level; about 20 mL of blood released just above it (the size
  // of a heavy bleed from a cut), which runs around the arm, sticks and drips from the underside.
  // Hardening runs 200 times faster than real clotting, so that in a 5 s run the surface starts
  // to harden at 1.5 s and is scab by 3 s.
  return {
      {"skin", {{"shape", "forearm"}}},
      {"fluid",
       {{"spacing", 0.001}, {"rest_density", 1060.0}, {"viscosity", 0.0035},
        {"surface_tension", 0.055}, {"pressure", "tait"}}},
      {"blocks", {{{"min", {-0.03, 0.031, -0.015}}, {"max", {0.0, 0.053, 0.015}}}}},
      {"adsorption", {{"enabled", true}}},
      {"hardening", {{"enabled", true}, {"time_scale", 200.0}}},
      {"gravity", {0.0, -9.81, 0.0}},
      {"time", {{"duration", 5.0}, {"fps", 30.0}}},
  };
}

}  // namespace bleedsim
