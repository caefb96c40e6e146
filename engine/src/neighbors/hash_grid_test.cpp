// Neighbour search against brute force: open and periodic axes, and after a reorder.
#include "neighbors/hash_grid.h"

#include <bleedsim/errors.h>
#include <bleedsim/particles.h>

#include <gtest/gtest.h>

#include <algorithm>
#include <random>

namespace bleedsim::detail {
namespace {

std::vector<Eigen::Vector3d> RandomPoints(std::size_t n, const Vec3& lo, const Vec3& hi, unsigned seed) {
  std::mt19937 rng(seed);
  std::vector<Eigen::Vector3d> x(n);
  for (auto& p : x) {
    for (int a = 0; a < 3; ++a) p[a] = std::uniform_real_distribution<double>(lo[a], hi[a])(rng);
  }
  return x;
}

void ExpectMatchesBruteForce(const HashGrid& grid, const std::vector<Eigen::Vector3d>& x, double h) {
  for (std::size_t i = 0; i < x.size(); ++i) {
    std::vector<std::uint32_t> want;
    for (std::size_t j = 0; j < x.size(); ++j) {
      if (j != i && grid.Delta(x[i], x[j]).norm() < h * (1 - 1e-6)) want.push_back(static_cast<std::uint32_t>(j));
    }
    auto got_span = grid.Neighbors(i);
    std::vector<std::uint32_t> got(got_span.begin(), got_span.end());
    std::sort(got.begin(), got.end());
    // Pairs within float rounding of h may go either way; all others must match.
    for (auto j : want) EXPECT_TRUE(std::binary_search(got.begin(), got.end(), j)) << i << " misses " << j;
    for (auto j : got) EXPECT_LT(grid.Delta(x[i], x[j]).norm(), h * (1 + 1e-6));
  }
}

TEST(HashGrid, MatchesBruteForceOnOpenAxes) {
  // With the AVX2 filter where the CPU has it, and with the portable one.
  const double h = 0.002;
  const Vec3 lo(0, 0, 0), hi(0.02, 0.015, 0.01);
  for (const bool vector : {true, false}) {
    const auto x = RandomPoints(3000, lo, hi, vector ? 1 : 4);
    HashGrid grid(lo, hi, {AxisBoundary::kOpen, AxisBoundary::kWall, AxisBoundary::kOpen}, h);
    grid.SetVectorFilter(vector);
    grid.Build(x);
    EXPECT_EQ(grid.LastPath(), HashGrid::Path::kDense);
    ExpectMatchesBruteForce(grid, x, h);
  }
}

TEST(HashGrid, TheVectorFilterGivesThePortableListsInTheirOrder) {
  // The same points through the AVX2 filter (its masked last step for a range's last one to seven
  // candidates) and the portable one: a block (its box held whole) and a film with drops below
  // (its rows cut), the lists the same element by element.
  const double h = 0.002;
  const Vec3 lo(-0.2, -0.2, -0.2), hi(0.2, 0.2, 0.2);
  auto film = RandomPoints(1500, Vec3(0, 0, 0), Vec3(0.04, 0.002, 0.02), 7);
  const auto drops = RandomPoints(200, Vec3(0, -0.1, 0), Vec3(0.04, -0.03, 0.02), 8);
  film.insert(film.end(), drops.begin(), drops.end());
  const std::vector<std::vector<Eigen::Vector3d>> sets = {RandomPoints(3000, Vec3(0, 0, 0), Vec3(0.02, 0.015, 0.01), 3),
                                                          film};
  const HashGrid::Path want[] = {HashGrid::Path::kDense, HashGrid::Path::kDenseRows};
  for (std::size_t k = 0; k < sets.size(); ++k) {
    const auto& x = sets[k];
    HashGrid vector(lo, hi, {AxisBoundary::kOpen, AxisBoundary::kOpen, AxisBoundary::kOpen}, h);
    HashGrid portable(lo, hi, {AxisBoundary::kOpen, AxisBoundary::kOpen, AxisBoundary::kOpen}, h);
    portable.SetVectorFilter(false);
    vector.Build(x);
    portable.Build(x);
    EXPECT_EQ(vector.LastPath(), want[k]);
    EXPECT_EQ(portable.LastPath(), want[k]);
    std::size_t pairs = 0;
    for (std::size_t i = 0; i < x.size(); ++i) {
      const auto a = vector.Neighbors(i), b = portable.Neighbors(i);
      ASSERT_EQ(a.size(), b.size()) << "particle " << i;
      ASSERT_TRUE(std::equal(a.begin(), a.end(), b.begin())) << "particle " << i;
      pairs += a.size();
    }
    EXPECT_GT(pairs, 10 * x.size());
  }
}

TEST(HashGrid, SparseParticlesInAHugeDomainMatchBruteForce) {
  // Two clusters at opposite corners of a metre cube: the box of cells between them is too big
  // to hold densely, so the search goes through the hash table.
  const double h = 0.002;
  const Vec3 lo(0, 0, 0), hi(1, 1, 1);
  auto x = RandomPoints(800, lo, Vec3(0.01, 0.01, 0.01), 5);
  const auto far = RandomPoints(800, Vec3(0.99, 0.99, 0.99), hi, 6);
  x.insert(x.end(), far.begin(), far.end());
  HashGrid grid(lo, hi, {AxisBoundary::kOpen, AxisBoundary::kOpen, AxisBoundary::kOpen}, h);
  grid.Build(x);
  EXPECT_EQ(grid.LastPath(), HashGrid::Path::kHash);
  ExpectMatchesBruteForce(grid, x, h);
  EXPECT_GT(grid.PairCount(), 800u);
}

TEST(HashGrid, AFilmAndFarDropsMatchBruteForce) {
  // A thin film on a slope, 4 cm along x, and drops 3 to 11 cm below it: most rows of cells are
  // empty or hold a short run of the film, and rows far apart hold a drop each. The box is too
  // sparse to hold whole, so its rows are cut to their particles.
  const double h = 0.002;
  const Vec3 lo(-0.2, -0.2, -0.2), hi(0.2, 0.2, 0.2);
  std::mt19937 rng(9);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::vector<Eigen::Vector3d> x;
  for (int i = 0; i < 1000; ++i) {
    const double px = 0.04 * u(rng), pz = 0.02 * u(rng);
    x.emplace_back(px, 0.3 * px + 0.002 * u(rng), pz);
  }
  for (int d = 0; d < 6; ++d) {
    const Eigen::Vector3d c(0.007 * d, -0.03 - 0.015 * d, 0.003 * d);
    for (int i = 0; i < 30; ++i) x.push_back(c + 0.0015 * Eigen::Vector3d(u(rng), u(rng), u(rng)));
  }
  HashGrid grid(lo, hi, {AxisBoundary::kOpen, AxisBoundary::kOpen, AxisBoundary::kOpen}, h);
  grid.Build(x);
  EXPECT_EQ(grid.LastPath(), HashGrid::Path::kDenseRows);
  ExpectMatchesBruteForce(grid, x, h);
  // And with the film's lower half passive (scab), which keeps no list but is in the others'.
  std::vector<std::uint8_t> passive(x.size(), 0);
  for (std::size_t i = 0; i < 1000; ++i) passive[i] = x[i].x() < 0.02;
  grid.Build(x, passive);
  EXPECT_EQ(grid.LastPath(), HashGrid::Path::kDenseRows);
  for (std::size_t i = 0; i < x.size(); ++i) {
    if (passive[i]) {
      EXPECT_EQ(grid.Neighbors(i).size(), 0u);
      continue;
    }
    std::vector<std::uint32_t> want;
    for (std::size_t j = 0; j < x.size(); ++j) {
      if (j != i && (x[i] - x[j]).norm() < h * (1 - 1e-6)) want.push_back(static_cast<std::uint32_t>(j));
    }
    const auto span = grid.Neighbors(i);
    std::vector<std::uint32_t> got(span.begin(), span.end());
    std::sort(got.begin(), got.end());
    for (auto j : want) EXPECT_TRUE(std::binary_search(got.begin(), got.end(), j)) << i << " misses " << j;
  }
}

TEST(HashGrid, MatchesBruteForceWithPeriodicAxes) {
  const double h = 0.002;
  const Vec3 lo(-0.01, 0, 0), hi(0.0105, 0.01, 0.007);
  const auto x = RandomPoints(2500, lo, hi, 2);
  HashGrid grid(lo, hi, {AxisBoundary::kPeriodic, AxisBoundary::kWall, AxisBoundary::kPeriodic}, h);
  grid.Build(x);
  ExpectMatchesBruteForce(grid, x, h);
  // A pair across the periodic seam is found.
  std::vector<Eigen::Vector3d> pair = {{-0.0099, 0.005, 0.003}, {0.0104, 0.005, 0.003}};
  grid.Build(pair);
  ASSERT_EQ(grid.Neighbors(0).size(), 1u);
  EXPECT_NEAR(grid.Delta(pair[0], pair[1]).x(), 0.0002, 1e-12);  // across the 20.5 mm period
}

TEST(HashGrid, MatchesBruteForceAfterReorder) {
  const double h = 0.002;
  const Vec3 lo(0, 0, 0), hi(0.012, 0.012, 0.012);
  ParticleStore ps;
  ps.Resize(2000);
  ps.x = RandomPoints(2000, lo, hi, 3);
  for (std::uint32_t i = 0; i < 2000; ++i) ps.id[i] = i;
  const auto before = ps.x;
  HashGrid grid(lo, hi, {AxisBoundary::kOpen, AxisBoundary::kOpen, AxisBoundary::kOpen}, h);
  grid.Sort(ps.x);
  ps.Permute(grid.MortonOrder());
  // Every column moved together: ids still name their positions.
  for (std::size_t k = 0; k < ps.Size(); ++k) EXPECT_EQ(ps.x[k], before[ps.id[k]]);
  grid.Build(ps.x);
  ExpectMatchesBruteForce(grid, ps.x, h);
}

TEST(HashGrid, PassiveParticlesHaveNoListButAreInTheActiveOnes) {
  // A slab of passive particles (scab) with active ones (blood) over part of it, on the dense
  // path, the hash path and a periodic one: the active lists are complete, scab included; the
  // passive particles have none of their own.
  const double h = 0.002;
  struct Case {
    Vec3 hi;
    std::array<AxisBoundary, 3> boundary;
  };
  for (const Case& c : {Case{Vec3(0.02, 0.01, 0.01), {AxisBoundary::kOpen, AxisBoundary::kOpen, AxisBoundary::kOpen}},
                        Case{Vec3(0.02, 0.01, 0.01), {AxisBoundary::kPeriodic, AxisBoundary::kOpen, AxisBoundary::kOpen}},
                        Case{Vec3(1, 1, 1), {AxisBoundary::kOpen, AxisBoundary::kOpen, AxisBoundary::kOpen}}}) {
    auto x = RandomPoints(2000, Vec3(0, 0, 0), Vec3(0.02, 0.004, 0.01), 7);
    const auto blood = RandomPoints(300, Vec3(0, 0.004, 0), Vec3(0.006, 0.006, 0.01), 8);
    x.insert(x.end(), blood.begin(), blood.end());
    if (c.hi.x() > 0.5) x.push_back(Vec3(0.99, 0.99, 0.99));  // sparse: the hash table
    std::vector<std::uint8_t> passive(x.size(), 1);
    for (std::size_t i = 2000; i < 2300; ++i) passive[i] = 0;
    HashGrid grid(Vec3::Zero(), c.hi, c.boundary, h);
    grid.Build(x, passive);
    std::size_t scab_seen = 0;
    for (std::size_t i = 0; i < x.size(); ++i) {
      if (passive[i]) {
        EXPECT_EQ(grid.Neighbors(i).size(), 0u) << i;
        continue;
      }
      std::vector<std::uint32_t> want;
      for (std::size_t j = 0; j < x.size(); ++j) {
        if (j != i && grid.Delta(x[i], x[j]).norm() < h) want.push_back(static_cast<std::uint32_t>(j));
      }
      std::vector<std::uint32_t> got(grid.Neighbors(i).begin(), grid.Neighbors(i).end());
      std::sort(got.begin(), got.end());
      EXPECT_EQ(got, want) << i;
      for (const std::uint32_t j : got) scab_seen += passive[j];
    }
    EXPECT_GT(scab_seen, 1000u);  // the blood next to the scab finds it
  }
  // Marks that do not match the particles are refused.
  HashGrid grid(Vec3::Zero(), Vec3(0.01, 0.01, 0.01), {AxisBoundary::kOpen, AxisBoundary::kOpen, AxisBoundary::kOpen}, h);
  EXPECT_THROW(grid.Build(RandomPoints(10, Vec3::Zero(), Vec3(0.01, 0.01, 0.01), 9), std::vector<std::uint8_t>(3, 1)),
               InputError);
}

TEST(HashGrid, SettledScabKeepsItsCellsAndTheListsStayComplete) {
  // Scab first in the store and named settled: the lists match those of a build that sorts
  // everything, on the first build, on a build that reuses the settled cells, after a settled
  // particle moved (the cells are sorted again), and where more is named settled than leads.
  const double h = 0.002;
  auto x = RandomPoints(2000, Vec3(0, 0, 0), Vec3(0.02, 0.004, 0.01), 7);
  const auto blood = RandomPoints(300, Vec3(0, 0.004, 0), Vec3(0.006, 0.006, 0.01), 8);
  x.insert(x.end(), blood.begin(), blood.end());
  std::vector<std::uint8_t> passive(x.size(), 1);
  for (std::size_t i = 2000; i < 2300; ++i) passive[i] = i % 7 == 0;  // some blood congealed since
  const std::array<AxisBoundary, 3> open{AxisBoundary::kOpen, AxisBoundary::kOpen, AxisBoundary::kOpen};
  HashGrid grid(Vec3::Zero(), Vec3(0.02, 0.01, 0.01), open, h), all(Vec3::Zero(), Vec3(0.02, 0.01, 0.01), open, h);
  auto expect_same = [&](const char* what) {
    SCOPED_TRACE(what);
    all.Build(x, passive);
    std::size_t scab_seen = 0;
    for (std::size_t i = 0; i < x.size(); ++i) {
      std::vector<std::uint32_t> got(grid.Neighbors(i).begin(), grid.Neighbors(i).end());
      std::vector<std::uint32_t> want(all.Neighbors(i).begin(), all.Neighbors(i).end());
      std::sort(got.begin(), got.end());
      std::sort(want.begin(), want.end());
      ASSERT_EQ(got, want) << i;
      for (const std::uint32_t j : got) scab_seen += j < 2000;
    }
    EXPECT_GT(scab_seen, 1000u);  // the blood next to the settled scab finds it
    EXPECT_EQ(grid.PairCount(), all.PairCount());
  };
  grid.Build(x, passive, 2000);
  expect_same("first build");
  for (std::size_t i = 2000; i < 2300; ++i) x[i].y() += 0.0003;  // the blood moves, the scab stays
  grid.Build(x, passive, 2000);
  expect_same("settled cells kept");
  x[10] = Eigen::Vector3d(0.003, 0.0041, 0.005);  // a settled particle moves under the blood
  grid.Build(x, passive, 2000);
  expect_same("settled cells sorted again");
  grid.Build(x, passive, 2300);  // only the 2,000 passive ones lead
  expect_same("more named than lead");
  std::fill(passive.begin(), passive.end(), 1);  // everything congealed: no lists at all
  grid.Build(x, passive, x.size());
  EXPECT_EQ(grid.PairCount(), 0u);
}

TEST(HashGrid, ShortPeriodicAxisIsAnError) {
  EXPECT_ANY_THROW(HashGrid(Vec3(0, 0, 0), Vec3(0.005, 0.1, 0.1),
                            {AxisBoundary::kPeriodic, AxisBoundary::kOpen, AxisBoundary::kOpen}, 0.002));
}

}  // namespace
}  // namespace bleedsim::detail
