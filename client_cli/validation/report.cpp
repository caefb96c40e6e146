// The list of cases, the observed order of convergence and the CSV.
#include "validation/cases.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <ostream>

namespace bleedsim::validation {

const std::vector<Case>& Cases() {
  static const std::vector<Case> cases = {
      {"hydrostatic", "relative L2 error of the pressure against ρg(H − y) at probes down to three spacings below the surface",
       {10, 12, 14}, {10, 14, 20, 28}, RunHydrostatic},
      {"poiseuille", "relative L2 error of the velocity profile against Morris et al.'s series, at five times",
       {10, 14, 20}, {10, 20, 30, 40}, RunPoiseuille},
      {"couette", "relative L2 error of the velocity profile against Morris et al.'s series, at five times",
       {10, 14, 20}, {10, 20, 30, 40}, RunCouette},
      {"spreading", "relative L2 error of the 90 % radius against Huppert's similarity law, from 0.2 s",
       {6, 8, 10}, {6, 8, 12, 16}, RunSpreading},
      {"adsorption", "fraction of the overhanging film that adsorption does not hold",
       {2, 3, 4}, {3, 4, 5, 6}, RunAdsorption},
      {"hardening", "relative RMS error of the viscosity measured from the flow against the timer curve",
       {6, 8, 10}, {6, 10, 16, 24}, RunHardening},
  };
  return cases;
}

const Case* FindCase(const std::string& name) {
  for (const Case& c : Cases()) {
    if (c.name == name) return &c;
  }
  return nullptr;
}

double ObservedOrder(const std::vector<Row>& rows) {
  double sx = 0, sy = 0, sxx = 0, sxy = 0;
  int k = 0;
  for (const Row& r : rows) {
    if (!(r.error > 0) || r.resolution <= 0) continue;
    const double x = std::log(r.resolution), y = std::log(r.error);
    sx += x;
    sy += y;
    sxx += x * x;
    sxy += x * y;
    ++k;
  }
  if (k < 2) return std::numeric_limits<double>::quiet_NaN();
  const double slope = (k * sxy - sx * sy) / (k * sxx - sx * sx);
  return -slope;
}

void WriteCsv(std::ostream& out, const std::vector<Row>& rows) {
  std::vector<std::string> extra;
  for (const Row& r : rows) {
    for (const auto& [name, value] : r.extra) {
      if (std::find(extra.begin(), extra.end(), name) == extra.end()) extra.push_back(name);
    }
  }
  out << "case,resolution,particles,steps,wall_s,error";
  for (const auto& name : extra) out << ',' << name;
  out << '\n';
  const auto precision = out.precision(6);
  for (const Row& r : rows) {
    out << r.case_name << ',' << r.resolution << ',' << r.particles << ',' << r.steps << ',' << r.wall_s << ','
        << r.error;
    for (const auto& name : extra) {
      out << ',';
      for (const auto& [n, value] : r.extra) {
        if (n == name) out << value;
      }
    }
    out << '\n';
  }
  out.precision(precision);
}

}  // namespace bleedsim::validation
