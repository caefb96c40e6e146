// bleedsim validate stability: stiff and extreme cases, each run to its end or a wall-clock
// budget, with what a reader needs to judge it: stable or not, steps, speed, density error and
// solver iterations. Prints a Markdown table (the stability section of docs/VALIDATION.md).
#include "commands.h"
#include "progress.h"

#include <bleedsim/errors.h>
#include <bleedsim/simulation.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <fstream>
#include <iostream>
#include <limits>
#include <memory>
#include <sstream>

namespace bleedsim::cli {
namespace {

using nlohmann::json;

struct Case {
  std::string group, name;
  json scene;
  double duration;
};

// A 10 × 5 × 10 mm block of blood resting on a plane skin.
json Block(const std::string& pressure, const std::string& viscosity) {
  return {{"skin", {{"shape", "plane"}, {"size", {0.1, 0.1}}}},
          {"fluid", {{"pressure", pressure}, {"viscosity_solver", viscosity}}},
          {"blocks", {{{"min", {-0.005, 0.0005, -0.005}}, {"max", {0.005, 0.0055, 0.005}}}}},
          {"adsorption", json::object()}};
}

std::vector<Case> Cases(bool quick) {
  std::vector<Case> cases;
  const double t = quick ? 0.05 : 0.5;
  for (const double ratio : {1.0, 1e2, 1e4, 1e6}) {
    for (const char* visc : {"explicit", "implicit"}) {
      for (const char* pressure : {"tait", "dfsph"}) {
        json s = Block(pressure, visc);
        // Hardening reaches μ_congealed = ratio × μ_fresh at once and keeps integrating it.
        s["hardening"] = {{"t_start", 0.0}, {"t_congealed", 1e-3}, {"mu_congealed", 0.0035 * ratio},
                          {"curve", "loglinear"}, {"time_scale", 1.0}, {"freeze_congealed", false},
                          {"rates", {{"surface", 1.0}, {"subsurface", 1.0}, {"interior", 1.0}}}};
        std::ostringstream name;
        name << "μ ratio " << ratio << ", " << visc << " viscosity, " << pressure;
        cases.push_back({"viscosity", name.str(), s, t});
      }
    }
  }
  for (const double strength : {1.0, 10.0, 100.0, 1000.0}) {
    for (const char* pressure : {"tait", "dfsph"}) {
      json s = Block(pressure, "explicit");
      s["adsorption"] = {{"k", 2.5e-18 * strength}, {"a_adsorb", 20.0 * strength}};
      std::ostringstream name;
      name << "adsorption × " << strength << ", " << pressure;
      cases.push_back({"adsorption", name.str(), s, t});
    }
  }
  for (const char* pressure : {"tait", "dfsph"}) {
    json fine = Block(pressure, "explicit");
    fine["fluid"]["spacing"] = 0.00025;
    fine["blocks"][0] = {{"min", {-0.0025, 0.0002, -0.0025}}, {"max", {0.0025, 0.0027, 0.0025}}};
    cases.push_back({"extreme", std::string("spacing 0.25 mm, ") + pressure, fine, t / 5});
    json arterial = {{"skin", {{"shape", "forearm"}}},
                     {"fluid", {{"pressure", pressure}}},
                     {"adsorption", json::object()},
                     {"wounds", {{{"stroke", {{-0.035, 0.026, -0.012}, {0.005, 0.029, 0.012}}},
                                  {"bleeding", "arterial"}, {"drive", 0.4}}}}};
    cases.push_back({"extreme", std::string("arterial at twice the drive, ") + pressure, arterial, 2 * t});
    json splash = Block(pressure, "explicit");
    splash["blocks"][0] = {{"min", {-0.004, 0.01, -0.004}}, {"max", {0.004, 0.018, 0.004}},
                           {"velocity", {0.0, -2.0, 0.0}}};
    cases.push_back({"extreme", std::string("2 m/s splash onto the skin, ") + pressure, splash, t});
    json big_step = Block(pressure, "explicit");
    big_step["time"] = {{"cfl", 4.0}, {"max_dt", 0.01}};
    cases.push_back({"extreme", std::string("steps 10 × the CFL step (cfl 4), ") + pressure, big_step, t});
  }
  return cases;
}

struct Result {
  bool stable = true;
  std::string why;
  double sim = 0, wall = 0, dt_min = std::numeric_limits<double>::infinity(), dt_sum = 0;
  long steps = 0;
  double error_max = 0, speed_max = 0;
  int visc_it = 0, press_it = 0;
};

std::string Fmt(double v, const char* f = "%.3g") {
  if (!std::isfinite(v)) return "—";  // e.g. no frame completed, so no step minimum
  char s[32];
  std::snprintf(s, sizeof(s), f, v);
  return s;
}

Result RunCase(const Case& c, double budget_s) {
  Result r;
  const auto start = std::chrono::steady_clock::now();
  auto elapsed = [&] { return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count(); };
  std::unique_ptr<Simulation> sim;
  try {
    sim = std::make_unique<Simulation>(LoadScene(c.scene));
    // A case too slow for the budget stops mid-frame; what it reached is still reported.
    sim->SetInterrupter([&] { return elapsed() > budget_s; });
    double e0 = std::numeric_limits<double>::quiet_NaN();
    while (sim->Time() < c.duration - 1e-12) {
      const FrameStats st = sim->AdvanceFrame();
      if (std::isnan(e0)) e0 = st.energy;  // the first frame sets the energy scale
      if (st.steps > 0) r.dt_min = std::min(r.dt_min, st.dt_min);
      r.error_max = std::max(r.error_max, st.density_error_max);
      r.speed_max = std::max(r.speed_max, st.max_speed);
      r.visc_it = std::max(r.visc_it, st.viscosity_iterations);
      r.press_it = std::max(r.press_it, st.pressure_iterations);
      if (st.inside_skin > 0) {
        r.stable = false;
        r.why = std::to_string(st.inside_skin) + " inside the skin";
      } else if (st.max_speed > 20.0) {
        r.stable = false;
        r.why = "speed " + Fmt(st.max_speed) + " m/s";
      } else if (st.energy > std::abs(e0) + 1.0) {
        r.stable = false;
        r.why = "energy grew";
      }
      if (!r.stable) break;
    }
  } catch (const Cancelled&) {
    r.why = "stopped after " + Fmt(budget_s) + " s of wall clock";
  } catch (const DivergenceError&) {
    r.stable = false;
    r.why = "NaN";
  }
  r.wall = elapsed();
  if (sim) {
    r.sim = sim->Time();
    r.steps = sim->TotalSteps();
    r.dt_sum = r.sim;
  }
  return r;
}

}  // namespace

int StabilityStudy(bool quick, const std::string& csv_path) {
  const auto cases = Cases(quick);
  const double budget = quick ? 3.0 : 60.0;
  std::ofstream csv;
  if (!csv_path.empty()) {
    csv.open(csv_path);
    if (!csv) throw InputError("--csv '" + csv_path + "' cannot be written");
    csv << "group,case,stable,note,sim_s,steps,dt_mean_s,dt_min_s,wall_s_per_sim_s,density_error_max,"
           "max_speed,viscosity_iterations,pressure_iterations\n";
  }
  std::cout << "| case | stable | simulated | steps | dt mean | dt min | wall s / sim s | density error max "
               "| speed max | CG its | DFSPH its |\n|---|---|---|---|---|---|---|---|---|---|---|\n";
  Progress progress(static_cast<double>(cases.size()));
  int unstable = 0;
  for (std::size_t k = 0; k < cases.size(); ++k) {
    const Case& c = cases[k];
    const Result r = RunCase(c, budget);
    const double dt_mean = r.steps ? r.dt_sum / static_cast<double>(r.steps) : 0.0;
    const double per_sim = r.sim > 0 ? r.wall / r.sim : 0.0;
    if (!r.stable) ++unstable;
    const std::string stable = r.stable ? (r.why.empty() ? "yes" : "yes (" + r.why + ")") : "**no**: " + r.why;
    std::cout << "| " << c.name << " | " << stable << " | " << Fmt(r.sim) << " of " << Fmt(c.duration) << " s | "
              << r.steps << " | " << Fmt(dt_mean) << " | " << Fmt(r.steps ? r.dt_min : 0.0) << " | " << Fmt(per_sim)
              << " | " << Fmt(r.error_max) << " | " << Fmt(r.speed_max) << " | " << r.visc_it << " | " << r.press_it
              << " |" << std::endl;
    if (csv) {
      csv << c.group << ",\"" << c.name << "\"," << (r.stable ? 1 : 0) << ",\"" << r.why << "\"," << r.sim << ","
          << r.steps << "," << dt_mean << "," << (r.steps ? r.dt_min : 0.0) << "," << per_sim << "," << r.error_max
          << "," << r.speed_max << "," << r.visc_it << "," << r.press_it << "\n";
    }
    progress.Update(static_cast<double>(k + 1), c.name);
  }
  progress.Finish();
  std::cerr << cases.size() - static_cast<std::size_t>(unstable) << " of " << cases.size() << " cases stable\n";
  return 0;
}

}  // namespace bleedsim::cli
