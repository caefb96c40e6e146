// The validation cases of DESIGN §6: each runs the engine at one resolution and measures its
// error against a reference (closed form, similarity law or the behaviour the method promises),
// beside the wall-clock time it took. `bleedsim validate` and the validation tests share them.
#pragma once

#include <functional>
#include <iosfwd>
#include <string>
#include <utility>
#include <vector>

namespace bleedsim::validation {

/// @brief One run of one case at one resolution.
struct Row {
  std::string case_name;
  int resolution = 0;          ///< particles across the case's characteristic length
  std::size_t particles = 0;
  long steps = 0;
  double wall_s = 0.0;         ///< wall clock of the run, setup included
  double error = 0.0;          ///< the case's main error (relative unless the case says otherwise)
  std::vector<std::pair<std::string, double>> extra;  ///< further error columns, by name
};

/// @brief A case: its name, what its error measures, and its resolutions.
struct Case {
  std::string name;
  std::string error_meaning;
  std::vector<int> quick, full;  ///< resolutions of --quick and of the report
  std::function<Row(int resolution, bool quick)> run;
};

/// @brief Every accuracy case, in report order: hydrostatic, poiseuille, couette, spreading,
/// adsorption, hardening.
const std::vector<Case>& Cases();
const Case* FindCase(const std::string& name);

/// @brief The observed order of convergence: minus the least-squares slope of log(error) against
/// log(resolution). NaN with fewer than two rows of positive error.
double ObservedOrder(const std::vector<Row>& rows);

/// @brief CSV with the columns case, resolution, particles, steps, wall_s, error, then every
/// extra column any row has (empty where a row lacks it).
void WriteCsv(std::ostream& out, const std::vector<Row>& rows);

// The closed forms, exposed for their tests.

/// @brief Start-up of plane Poiseuille flow between walls at y = 0 and L under a body force F
/// along x, from rest (the series of Morris, Fox & Zhu 1997).
double PoiseuilleSeries(double y, double t, double force, double nu, double length);
/// @brief Start-up of plane Couette flow, the wall at y = L moving at U from t = 0 (the series of
/// Morris, Fox & Zhu 1997).
double CouetteSeries(double y, double t, double wall_speed, double nu, double length);
/// @brief Front radius of an axisymmetric viscous gravity current of fixed volume V (Huppert
/// 1982, the similarity solution for a constant volume): r_N = η_N (g V³ t / (3ν))^{1/8} with
/// η_N = (2¹⁰/(3⁴π³))^{1/8} = 0.894 (derived in docs/VALIDATION.md).
double HuppertRadius(double t, double volume, double g, double nu);

}  // namespace bleedsim::validation
