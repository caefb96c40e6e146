// bleedsim validate [CASE...] [--quick] [--csv FILE]: the accuracy cases of DESIGN §6 at three or
// more resolutions each, printed as a Markdown table of error against wall time with the observed
// order of convergence, and the stability study (stability_study.cpp).
#include "commands.h"
#include "progress.h"

#include "validation/validation.h"

#include <bleedsim/errors.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>

namespace bleedsim::cli {
namespace {

std::string Fmt(double v, const char* f = "%.3g") {
  if (!std::isfinite(v)) return "—";
  char s[32];
  std::snprintf(s, sizeof(s), f, v);
  return s;
}

// FILE.csv → FILE_stability.csv, for the stability table beside the accuracy cases.
std::string StabilityCsv(const std::string& csv) {
  const std::filesystem::path p(csv);
  return (p.parent_path() / (p.stem().string() + "_stability" + p.extension().string())).string();
}

}  // namespace

int ValidateCommand(const ValidateOptions& o) {
  std::vector<std::string> names = o.cases;
  if (names.empty()) {
    for (const auto& c : validation::Cases()) names.push_back(c.name);
    names.emplace_back("stability");
  }
  std::vector<const validation::Case*> cases;
  bool stability = false;
  for (const auto& name : names) {
    if (name == "stability") {
      stability = true;
    } else if (const auto* c = validation::FindCase(name)) {
      cases.push_back(c);
    } else {
      std::string known;
      for (const auto& k : validation::Cases()) known += k.name + ", ";
      throw InputError("validate: unknown case '" + name + "' (cases: " + known + "stability)");
    }
  }
  std::ofstream csv;
  if (!o.csv.empty() && !cases.empty()) {
    csv.open(o.csv);
    if (!csv) throw InputError("--csv '" + o.csv + "' cannot be written");
  }
  std::vector<validation::Row> all;
  double runs = 0;
  for (const auto* c : cases) runs += static_cast<double>((o.quick ? c->quick : c->full).size());
  if (!cases.empty()) {
    std::cout << "| case | resolution | particles | steps | wall s | error | further errors |\n"
                 "|---|---|---|---|---|---|---|\n";
    Progress progress(runs);
    double done = 0;
    for (const auto* c : cases) {
      std::vector<validation::Row> rows;
      for (const int n : o.quick ? c->quick : c->full) {
        progress.Update(done, c->name + " at " + std::to_string(n));
        rows.push_back(c->run(n, o.quick));
        const auto& r = rows.back();
        std::string extra;
        for (const auto& [name, value] : r.extra) extra += (extra.empty() ? "" : ", ") + name + " " + Fmt(value);
        std::cout << "| " << r.case_name << " | " << r.resolution << " | " << r.particles << " | " << r.steps
                  << " | " << Fmt(r.wall_s) << " | " << Fmt(r.error) << " | " << extra << " |" << std::endl;
        done += 1;
      }
      std::cout << "| " << c->name << ": observed order " << Fmt(validation::ObservedOrder(rows), "%.2f")
                << " | | | | | | " << c->error_meaning << " |" << std::endl;
      all.insert(all.end(), rows.begin(), rows.end());
    }
    progress.Finish();
    if (csv) validation::WriteCsv(csv, all);
  }
  if (stability) {
    if (!cases.empty()) std::cout << "\n";
    StabilityStudy(o.quick, o.csv.empty() ? "" : (cases.empty() ? o.csv : StabilityCsv(o.csv)));
  }
  return 0;
}

}  // namespace bleedsim::cli
