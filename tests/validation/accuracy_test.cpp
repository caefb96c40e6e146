// The accuracy cases of `bleedsim validate` at their --quick resolutions, against the bounds a
// user checks: hydrostatic pressure within 2 %, Poiseuille and Couette profiles within 5 %,
// errors shrinking with resolution; spreading on Huppert's law, films held by adsorption and
// falling without it, hardening following its curve and stopping the flow.
#include "validation/validation.h"

#include <gtest/gtest.h>

#include <iostream>

namespace bleedsim::validation {
namespace {

std::vector<Row> RunQuick(const std::string& name) {
  const Case* c = FindCase(name);
  EXPECT_NE(c, nullptr);
  std::vector<Row> rows;
  for (const int n : c->quick) {
    rows.push_back(c->run(n, true));
    std::cout << name << " at " << n << ": error " << rows.back().error << ", " << rows.back().wall_s << " s\n";
  }
  std::cout << name << ": observed order " << ObservedOrder(rows) << "\n";
  return rows;
}

double Extra(const Row& r, const std::string& name) {
  for (const auto& [n, v] : r.extra) {
    if (n == name) return v;
  }
  ADD_FAILURE() << r.case_name << " has no column " << name;
  return 0.0;
}

void ExpectBoundedAndShrinking(const std::vector<Row>& rows, double bound) {
  ASSERT_GE(rows.size(), 3u);
  for (const Row& r : rows) EXPECT_LE(r.error, bound) << r.case_name << " at " << r.resolution;
  EXPECT_LT(rows.back().error, rows.front().error) << "the error does not shrink with resolution";
}

TEST(Accuracy, HydrostaticPressureWithinTwoPercent) {
  const auto rows = RunQuick("hydrostatic");
  ExpectBoundedAndShrinking(rows, 0.02);
  for (const Row& r : rows) {
    EXPECT_LT(Extra(r, "height_drift"), 1e-3) << "the column still moves";
    EXPECT_LT(Extra(r, "compression"), 0.01);
  }
}

TEST(Accuracy, PoiseuilleProfileWithinFivePercent) { ExpectBoundedAndShrinking(RunQuick("poiseuille"), 0.05); }

TEST(Accuracy, CouetteProfileWithinFivePercent) { ExpectBoundedAndShrinking(RunQuick("couette"), 0.05); }

TEST(Accuracy, SpreadingFollowsHuppertsLaw) {
  const auto rows = RunQuick("spreading");
  EXPECT_LE(rows.back().error, 0.10);
  EXPECT_LT(rows.back().error, rows.front().error);
}

TEST(Accuracy, AdsorptionHoldsFilmsThatFallWithoutIt) {
  for (const Row& r : RunQuick("adsorption")) {
    SCOPED_TRACE(r.resolution);
    EXPECT_GT(Extra(r, "held_overhang"), 0.95);
    EXPECT_GT(Extra(r, "held_inclined"), 0.95);
    EXPECT_LT(Extra(r, "held_overhang_without"), 0.05);
    EXPECT_LT(Extra(r, "held_inclined_without"), 0.05);
    EXPECT_GT(Extra(r, "film_thickness_m"), 0.0);
    EXPECT_LT(Extra(r, "film_thickness_m"), 0.0035 + 0.002) << "the film thickened";
  }
}

TEST(Accuracy, HardeningFollowsItsCurveAndStopsTheFlow) {
  for (const Row& r : RunQuick("hardening")) {
    SCOPED_TRACE(r.resolution);
    EXPECT_LT(r.error, 0.15);
    EXPECT_LT(Extra(r, "speed_after_congealing"), 1e-9) << "congealed blood still flows";
  }
}

TEST(ClosedForms, SeriesStartAtRestAndReachTheSteadyProfiles) {
  const double L = 1e-3, nu = 1e-6, F = 1e-4, U = 1e-5;
  for (const double y : {0.1 * L, 0.5 * L, 0.9 * L}) {
    EXPECT_NEAR(PoiseuilleSeries(y, 0.0, F, nu, L), 0.0, 2e-3 * F * L * L / nu);
    EXPECT_NEAR(PoiseuilleSeries(y, 10.0, F, nu, L), F / (2 * nu) * y * (L - y), 1e-12);
    // At t = 0 the sine series of y/L converges like 1/k (400 terms); the cases start at 0.0225 s.
    EXPECT_NEAR(CouetteSeries(y, 0.0, U, nu, L), 0.0, 1e-2 * U);
    EXPECT_NEAR(CouetteSeries(y, 10.0, U, nu, L), U * y / L, 1e-15);
  }
  // Huppert's constant and the t^{1/8} law.
  EXPECT_NEAR(HuppertRadius(1.0, 1.0, 3.0, 1.0), 0.894, 5e-4);
  EXPECT_NEAR(HuppertRadius(256.0, 1.0, 3.0, 1.0) / HuppertRadius(1.0, 1.0, 3.0, 1.0), 2.0, 1e-12);
}

TEST(ClosedForms, ObservedOrderOfASecondOrderError) {
  std::vector<Row> rows;
  for (const int n : {10, 20, 40}) rows.push_back({"x", n, 0, 0, 0.0, 3.0 / (n * n), {}});
  EXPECT_NEAR(ObservedOrder(rows), 2.0, 1e-12);
}

}  // namespace
}  // namespace bleedsim::validation
