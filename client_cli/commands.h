// The subcommands of the bleedsim program and what they share.
#pragma once

#include <bleedsim/scene.h>

#include <nlohmann/json.hpp>

#include <string>
#include <vector>

namespace bleedsim::cli {

/// @brief Options shared by commands that load a scene.
struct SceneOptions {
  std::string scene_path;             ///< empty: the built-in default scene
  std::vector<std::string> sets;      ///< --set KEY=JSON
  double duration = -1.0;             ///< --duration, < 0: the scene's
  nlohmann::json builtin;             ///< a built-in scene document (null: none)
};

/// @brief The dam break of docs/PERFORMANCE.md at particle radius r (0.025 or 0.0125 m).
nlohmann::json DambreakJson(double radius);

/// @brief Reads the scene (or the default), applies --set and --duration, validates it.
/// @throw InputError, SceneError.
Scene LoadSceneWithOptions(const SceneOptions& options);

struct RunOptions {
  SceneOptions scene;
  std::string out_dir;
  bool particles = false;
  std::string format;                 ///< --format ply|obj|glb|pov, empty: no meshes
  int threads = 0;
};
int RunCommand(const RunOptions& options);

struct BenchOptions {
  std::string bench_case;             ///< "default", "dambreak", "dambreak_fine", "neighbors" or a scene file
  SceneOptions scene;
  int threads = 0;
  int size = 40;                      ///< neighbors: particles along the cube's edge (size³ in all)
  bool json = false;
};
int BenchCommand(const BenchOptions& options);

struct RenderOptions {
  std::string in_dir;                 ///< a run's --out folder with frame_NNNN.pov
  std::string out_dir;
  std::string palette = "realistic";  ///< or "hardening"
  int width = 1280, height = 720;
  int jobs = 0;                       ///< POV-Ray processes at once (0: one per core)
};
int RenderCommand(const RenderOptions& options);

struct SubmitOptions {
  std::string scene_path;
  std::string server;
  std::string out_dir;
  std::string token;
  std::string format = "ply";
  std::string encoding = "raw";  ///< on the wire: raw (the files get exact vertices) or meshopt
  double duration = -1.0;        ///< < 0: the scene's
  bool particles = false;
  bool keep = false;             ///< keep the session on the server when done
  bool json = false;
};
/// @brief Runs a scene on a server, writing what `run` writes from the streamed frames.
/// @return 0 done; 1 the server unreachable or failed; 2 bad input (the server's detail printed).
int SubmitCommand(const SubmitOptions& options);

struct CutOptions {
  std::string server, session, blade, bleeding, stroke, token;
  bool json = false;
};
int CutCommand(const CutOptions& options);

struct SessionsOptions {
  std::string server, token, action = "list", id;
  bool json = false;
};
int SessionsCommand(const SessionsOptions& options);

struct ValidateOptions {
  std::vector<std::string> cases;     ///< empty: every case
  bool quick = false;
  std::string csv;
};
int ValidateCommand(const ValidateOptions& options);
/// @brief The stability study's table (stability_study.cpp); `csv` empty writes no CSV.
int StabilityStudy(bool quick, const std::string& csv);

}  // namespace bleedsim::cli
