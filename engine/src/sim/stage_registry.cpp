// The one registry of stages: which stages a scene needs, and each stage created by name.
#include "sim/stage_registry.h"

#include "sph/stages.h"
#include "wounds/wound_stage.h"

#include <bleedsim/errors.h>

#include <functional>
#include <map>

namespace bleedsim::detail {

std::vector<std::string> StageNamesFor(const Scene& scene) {
  // DFSPH computes the density in its own first pass over the pairs.
  std::vector<std::string> names = {"neighbors"};
  if (scene.fluid.pressure != "dfsph") names.push_back("density");
  names.push_back("pressure");
  if (scene.fluid.viscosity > 0 || scene.hardening.enabled) names.push_back("viscosity");
  if (scene.fluid.surface_tension > 0) names.push_back("surface_tension");
  if (scene.adsorption.enabled && scene.skin.enabled) names.push_back("adsorption");
  names.push_back("integrate");
  if (scene.hardening.enabled) names.push_back("hardening");
  // Last: bled particles join after the step's forces and moves, for the next step.
  if (!scene.wounds.empty()) names.push_back("wounds");
  return names;
}

std::unique_ptr<Stage> CreateStage(const std::string& name, const SimState& s) {
  using Factory = std::function<std::unique_ptr<Stage>(const SimState&)>;
  static const std::map<std::string, Factory> kFactories = {
      {"neighbors", [](const SimState&) { return std::make_unique<NeighborSearch>(); }},
      {"density", [](const SimState&) { return std::make_unique<DensityMueller2003>(); }},
      {"pressure",
       [](const SimState& st) -> std::unique_ptr<Stage> {
         const auto& f = st.scene.fluid;
         const double c2 = st.sound_speed * st.sound_speed;
         if (f.pressure == "mcg03") {
           return std::make_unique<PressureMueller2003>(f.stiffness > 0 ? f.stiffness : c2);
         }
         if (f.pressure == "tait") return std::make_unique<PressureTait>(st.rho0 * c2 / 7.0);
         if (f.pressure == "dfsph") {
           return std::make_unique<PressureDfsph>(f.pressure_tolerance, f.divergence_tolerance,
                                                 f.pressure_max_iterations);
         }
         throw InputError("/fluid/pressure: no pressure model named '" + f.pressure + "'");
       }},
      {"viscosity",
       [](const SimState& st) -> std::unique_ptr<Stage> {
         const auto& f = st.scene.fluid;
         if (f.viscosity_solver == "implicit") {
           return std::make_unique<ViscosityWeiler2018>(st.kernels, st.spacing, f.viscosity_tolerance,
                                                        f.viscosity_max_iterations);
         }
         return std::make_unique<ViscosityUeda>();
       }},
      {"surface_tension",
       [](const SimState& st) {
         return std::make_unique<SurfaceTensionAkinci2013>(st.scene.fluid.surface_tension,
                                                           st.scene.skin.wetting);
       }},
      {"adsorption",
       [](const SimState& st) { return std::make_unique<AdsorptionUeda>(st.scene.adsorption); }},
      {"integrate", [](const SimState&) { return std::make_unique<Integrate>(); }},
      {"wounds", [](const SimState&) { return std::make_unique<WoundsStage>(); }},
      {"hardening",
       [](const SimState& st) {
         return std::make_unique<HardeningUeda>(st.scene.hardening, st.scene.fluid.viscosity);
       }},
  };
  const auto it = kFactories.find(name);
  if (it == kFactories.end()) throw Error("no stage named '" + name + "'");
  return it->second(s);
}

}  // namespace bleedsim::detail
