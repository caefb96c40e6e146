// bleedsim: offline runs, scene checks and benchmarks on the embedded engine.
#include "commands.h"

#include <bleedsim/errors.h>
#include <bleedsim/params.h>
#include <bleedsim/simulation.h>
#include <bleedsim/wounds.h>

#include <CLI/CLI.hpp>

#include <cstdlib>
#include <fstream>
#include <iostream>

namespace bleedsim::cli {

nlohmann::json DambreakJson(double radius) {
  // The comparison scene: water in a closed 4 × 3 × 1.5 m box, a cube of it at rest in a corner.
  // r = 0.025 m: a 19³ lattice with centres x ∈ {−1.90 … −1.00}, y ∈ {0.10 … 1.00},
  // z ∈ {−0.45 … 0.45}; r = 0.0125 m: a 39³ lattice, x ∈ {−1.925 … −0.975}, y ∈ {0.075 … 1.025},
  // z ∈ {−0.475 … 0.475}. A block's particles sit at its corner plus (k + ½) spacings.
  const double dx = 2.0 * radius;
  const bool coarse = radius >= 0.02;
  const int n = coarse ? 19 : 39;
  const double x0 = coarse ? -1.90 : -1.925, y0 = coarse ? 0.10 : 0.075, z0 = coarse ? -0.45 : -0.475;
  const double side = n * dx;
  // With --set fluid.pressure="dfsph", DFSPH's constant-density solve stops at a mean density
  // error of 0.05 %, the target of the SPlisHSPlasH figures it is compared with, and its
  // divergence-free solve at a mean dt·(Dρ/Dt)/ρ0 of 0.1 %, SPlisHSPlasH's default for that solve.
  return {{"fluid", {{"spacing", dx}, {"rest_density", 1000.0}, {"viscosity", 10.0}, {"surface_tension", 0.0},
                     {"pressure_tolerance", 0.0005}, {"divergence_tolerance", 0.001}}},
          {"blocks", {{{"min", {x0 - 0.5 * dx, y0 - 0.5 * dx, z0 - 0.5 * dx}},
                       {"max", {x0 - 0.5 * dx + side, y0 - 0.5 * dx + side, z0 - 0.5 * dx + side}}}}},
          {"gravity", {0.0, -9.81, 0.0}},
          {"domain", {{"min", {-2.0, 0.0, -0.75}}, {"max", {2.0, 3.0, 0.75}}, {"boundary", {"wall", "wall", "wall"}}}},
          {"time", {{"duration", 2.0}, {"fps", 30.0}}}};
}

Scene LoadSceneWithOptions(const SceneOptions& o) {
  nlohmann::json doc;
  std::string base = ".";
  if (!o.builtin.is_null()) {
    doc = o.builtin;
  } else if (o.scene_path.empty()) {
    doc = DefaultSceneJson();
  } else {
    std::ifstream in(o.scene_path);
    if (!in) throw InputError("scene file '" + o.scene_path + "' cannot be read");
    try {
      doc = nlohmann::json::parse(in);
    } catch (const nlohmann::json::exception& e) {
      throw InputError("scene file '" + o.scene_path + "' is not valid JSON: " + e.what());
    }
    const auto parent = std::filesystem::path(o.scene_path).parent_path();
    if (!parent.empty()) base = parent.string();
  }
  for (const auto& s : o.sets) ApplySetOverride(doc, s);
  if (o.duration >= 0) doc["time"]["duration"] = o.duration;
  return LoadScene(doc, base);
}

}  // namespace bleedsim::cli

int main(int argc, char** argv) {
  using namespace bleedsim;
  CLI::App app{"bleedsim: blood running out of a wound and down a skin surface"};
  app.require_subcommand(1);

  auto* scene_cmd = app.add_subcommand("scene", "print the default scene or check a scene file");
  bool print_default = false, markdown = false, schema = false;
  std::string check_path;
  scene_cmd->add_flag("--print-default", print_default, "print the built-in default scene, every key");
  scene_cmd->add_option("--check", check_path, "validate a scene file");
  scene_cmd->add_flag("--markdown", markdown, "print the parameter table as Markdown (docs/scene.md)");
  scene_cmd->add_flag("--schema", schema, "print the parameter table as JSON");

  auto* blades_cmd = app.add_subcommand("blades", "print the blade catalogue as JSON");

  cli::RunOptions run;
  auto* run_cmd = app.add_subcommand("run", "run a scene offline and write frames and stats.jsonl");
  run_cmd->add_option("scene", run.scene.scene_path, "scene file (default: the built-in scene)");
  run_cmd->add_option("--out", run.out_dir, "output folder")->required();
  run_cmd->add_option("--duration", run.scene.duration, "simulated seconds (overrides time.duration)")
      ->check(CLI::NonNegativeNumber);
  run_cmd->add_flag("--particles", run.particles, "write particles_NNNN.ply per frame");
  run_cmd->add_option("--format", run.format, "write the blood surface per frame: frame_NNNN.ply|obj|glb|pov")
      ->check(CLI::IsMember({"ply", "obj", "glb", "pov"}));
  run_cmd->add_option("--threads", run.threads, "worker threads (0: all cores)")->check(CLI::NonNegativeNumber);
  run_cmd->add_option("--set", run.scene.sets, "override one scene value: KEY=JSON (dotted key)");

  cli::BenchOptions bench;
  auto* bench_cmd = app.add_subcommand("bench", "throughput, real-time factor, memory, seconds per stage");
  bench_cmd->add_option("case", bench.bench_case,
                        "'default', 'dambreak' (6,859 particles of water, r = 0.025 m), 'dambreak_fine' "
                        "(59,319, r = 0.0125 m), 'neighbors' (a cube of --size³ at rest: the neighbour search "
                        "and how a step's cost grows with the particle count) or a scene file")->required();
  bench_cmd->add_option("--duration", bench.scene.duration, "simulated seconds (default 0.1)")
      ->check(CLI::NonNegativeNumber);
  bench_cmd->add_option("--threads", bench.threads, "worker threads (0: all cores)")->check(CLI::NonNegativeNumber);
  bench_cmd->add_option("--size", bench.size, "neighbors: particles along the cube's edge (default 40: 64,000)")
      ->check(CLI::Range(4, 400));
  bench_cmd->add_option("--set", bench.scene.sets, "override one scene value: KEY=JSON (dotted key)");
  bench_cmd->add_flag("--json", bench.json, "print JSON");

  cli::RenderOptions render;
  auto* render_cmd = app.add_subcommand("render", "render a run's frame_NNNN.pov with POV-Ray, all cores busy");
  render_cmd->add_option("dir", render.in_dir, "a run's --out folder (written with --format pov)")->required();
  render_cmd->add_option("--out", render.out_dir, "folder for frame_NNNN.png")->required();
  render_cmd->add_option("--palette", render.palette, "realistic (default) or hardening (the paper's map)")
      ->check(CLI::IsMember({"realistic", "hardening"}));
  render_cmd->add_option("--width", render.width, "pixels")->check(CLI::Range(16, 8192));
  render_cmd->add_option("--height", render.height, "pixels")->check(CLI::Range(16, 8192));
  render_cmd->add_option("--jobs", render.jobs, "POV-Ray processes at once (0: one per core)")
      ->check(CLI::NonNegativeNumber);

  cli::ValidateOptions validate;
  auto* validate_cmd = app.add_subcommand(
      "validate", "error against run time: hydrostatic, poiseuille, couette, spreading, adsorption, hardening "
                  "(each at several resolutions), and stability on stiff and extreme cases; none named: all");
  validate_cmd->add_option("case", validate.cases, "cases to run")
      ->check(CLI::IsMember({"hydrostatic", "poiseuille", "couette", "spreading", "adsorption", "hardening",
                             "stability"}));
  validate_cmd->add_flag("--quick", validate.quick, "the small resolutions (all cases in about two minutes)");
  validate_cmd->add_option("--csv", validate.csv,
                           "also write the table as CSV (stability beside it, as FILE_stability.csv)");

  const char* env_token = std::getenv("BLEEDSIM_TOKEN");
  const std::string default_token = env_token ? env_token : "";
  // --server and --token, as every command that talks to a server takes them.
  auto server_options = [&default_token](CLI::App* cmd, std::string& server, std::string& token) {
    token = default_token;
    cmd->add_option("--server", server, "http://HOST:PORT")->required();
    cmd->add_option("--token", token, "the server's token (default: BLEEDSIM_TOKEN)");
  };
  cli::SubmitOptions submit;
  auto* submit_cmd = app.add_subcommand("submit", "run a scene on a bleedsim-server and write its frames here");
  submit_cmd->add_option("scene", submit.scene_path, "scene file")->required();
  server_options(submit_cmd, submit.server, submit.token);
  submit_cmd->add_option("--out", submit.out_dir, "output folder")->required();
  submit_cmd->add_option("--duration", submit.duration, "simulated seconds (overrides time.duration)")
      ->check(CLI::NonNegativeNumber);
  submit_cmd->add_option("--format", submit.format, "frame_NNNN.ply|obj|glb|pov")
      ->check(CLI::IsMember({"ply", "obj", "glb", "pov"}));
  submit_cmd->add_option("--encoding", submit.encoding, "mesh encoding on the wire: raw (exact) or meshopt (small)")
      ->check(CLI::IsMember({"raw", "meshopt"}));
  submit_cmd->add_flag("--particles", submit.particles, "write particles_NNNN.ply per frame");
  submit_cmd->add_flag("--keep", submit.keep, "keep the session on the server when done");
  submit_cmd->add_flag("--json", submit.json, "print a JSON summary");
  cli::CutOptions cut;
  auto* cut_cmd = app.add_subcommand("cut", "add a wound to a live session and print the projected wound");
  server_options(cut_cmd, cut.server, cut.token);
  cut_cmd->add_option("--session", cut.session, "session id")->required();
  cut_cmd->add_option("--stroke", cut.stroke, "points on the skin, metres: \"x,y,z;x,y,z;...\"")->required();
  cut_cmd->add_option("--blade", cut.blade, "a blade of `bleedsim blades` (default knife)");
  cut_cmd->add_option("--bleeding", cut.bleeding, "capillary, venous or arterial");
  cut_cmd->add_flag("--json", cut.json, "print the wound as JSON");
  cli::SessionsOptions sessions;
  auto* sessions_cmd = app.add_subcommand("sessions", "list, show or delete a server's sessions");
  sessions_cmd->add_option("action", sessions.action, "list (default), show or delete")
      ->check(CLI::IsMember({"list", "show", "delete"}));
  sessions_cmd->add_option("id", sessions.id, "session id (show, delete)");
  server_options(sessions_cmd, sessions.server, sessions.token);
  sessions_cmd->add_flag("--json", sessions.json, "print JSON");
  try {
    app.parse(argc, argv);
    if (sessions_cmd->parsed() && sessions.action != "list" && sessions.id.empty()) {
      throw CLI::ValidationError("id", "sessions " + sessions.action + " needs a session id");
    }
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;
  }

  try {
    if (scene_cmd->parsed()) {
      if (markdown) {
        std::cout << ParamTableMarkdown();
      } else if (schema) {
        std::cout << ParamTableJson().dump(2) << "\n";
      } else if (print_default) {
        std::cout << LoadScene(DefaultSceneJson()).resolved.dump(2) << "\n";
      } else if (!check_path.empty()) {
        const Scene s = LoadSceneFile(check_path);
        ProjectWounds(s);  // every stroke point must lie near the skin
        std::cout << check_path << ": ok (" << s.blocks.size() << " blocks, " << s.wounds.size()
                  << " wounds, skin "
                  << (s.skin.enabled ? (s.skin.mesh.empty() ? s.skin.shape : s.skin.mesh) : "off")
                  << ")\n";
      } else {
        std::cerr << "scene: give --print-default, --check FILE, --markdown or --schema\n";
        return 2;
      }
      return 0;
    }
    if (blades_cmd->parsed()) {
      std::cout << BladesJson().dump(2) << "\n";
      return 0;
    }
    if (run_cmd->parsed()) return cli::RunCommand(run);
    if (render_cmd->parsed()) return cli::RenderCommand(render);
    if (validate_cmd->parsed()) return cli::ValidateCommand(validate);
    if (bench_cmd->parsed()) return cli::BenchCommand(bench);
    if (submit_cmd->parsed()) return cli::SubmitCommand(submit);
    if (cut_cmd->parsed()) return cli::CutCommand(cut);
    if (sessions_cmd->parsed()) return cli::SessionsCommand(sessions);
  } catch (const std::invalid_argument& e) {
    std::cerr << "bleedsim: " << e.what() << "\n";
    return 2;
  } catch (const InputError& e) {
    std::cerr << "bleedsim: " << e.what() << "\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "bleedsim: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
