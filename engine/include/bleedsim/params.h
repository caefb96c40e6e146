// The parameter table: every scene key declared once with default, unit, range and description.
#pragma once

#include <nlohmann/json.hpp>

#include <string>
#include <vector>

namespace bleedsim {

/// @brief The JSON type a parameter takes.
enum class ParamType {
  kNumber,     ///< a finite number within [min, max]
  kInteger,    ///< a whole number within [min, max]
  kBool,       ///< true or false
  kString,     ///< a string, one of `choices` when that is not empty
  kVec3,       ///< three finite numbers, each within [min, max]
  kNumberList, ///< one or more finite numbers, each within [min, max]
  kStringList, ///< one string per axis x, y, z, each one of `choices`
  kPointList,  ///< two or more points [x, y, z], each coordinate within [min, max]
};

/// @brief One declared scene key.
struct ParamSpec {
  std::string pointer;          ///< JSON pointer; "*" stands for an array index ("/blocks/*/min")
  ParamType type;
  nlohmann::json default_value; ///< null: computed (see the description) or required
  std::string unit;             ///< SI unit, "" when dimensionless
  double min;                   ///< smallest allowed value (numbers, per component)
  double max;                   ///< largest allowed value
  std::vector<std::string> choices;  ///< allowed strings, empty: any
  std::string description;
  bool required = false;        ///< the key must be given (list entries: blocks, wounds)
  /// @brief The key may change while a simulation runs (Simulation::UpdateParams); the others
  /// shape what a simulation sets up once (particles, skin field, stage choice) and need a new one.
  bool live = false;
};

/// @brief Sections whose presence switches a stage on ("skin", "adsorption", ...; `wounds` is a
/// list: an empty or absent list has no wound stage).
bool IsStageSection(const std::string& section);

/// @brief The table, in document order. The scene loader, docs/scene.md and the server's
/// schema are made from it.
const std::vector<ParamSpec>& ParamTable();

/// @brief The table as Markdown (the text of docs/scene.md).
std::string ParamTableMarkdown();

/// @brief The table as JSON: a list of {pointer, type, default, unit, min, max, choices,
/// description, live}.
nlohmann::json ParamTableJson();

/// @brief JSON pointers of the keys that differ between two resolved scenes (LoadScene's
/// `resolved`) and may not change live (ParamSpec::live false; whole changed list entries like
/// /wounds or /blocks count as not live). Empty: the change can be applied live.
/// A key the table does not declare counts as not live; a whole section present in one scene
/// only is named by its pointer ("/surface").
/// @code
///   json next = sim.GetScene().resolved;
///   next.merge_patch(change);
///   if (NonLiveChanges(sim.GetScene().resolved, next).empty()) sim.UpdateParams(LoadScene(next));
/// @endcode
std::vector<std::string> NonLiveChanges(const nlohmann::json& before, const nlohmann::json& after);

}  // namespace bleedsim
