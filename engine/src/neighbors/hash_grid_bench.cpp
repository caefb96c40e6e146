// Google Benchmark of the neighbour search: a lattice block of fluid, as one step sees it.
#include "neighbors/hash_grid.h"

#include <benchmark/benchmark.h>

#include <random>

namespace bleedsim::detail {
namespace {

std::vector<Eigen::Vector3d> JitteredLattice(int n, double dx) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> jitter(-0.1 * dx, 0.1 * dx);
  std::vector<Eigen::Vector3d> x;
  for (int k = 0; k < n; ++k)
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < n; ++i)
        x.emplace_back((i + 0.5) * dx + jitter(rng), (j + 0.5) * dx + jitter(rng), (k + 0.5) * dx + jitter(rng));
  return x;
}

void BM_NeighborSearch(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0));
  const double dx = 0.001;
  const auto x = JitteredLattice(n, dx);
  HashGrid grid(Vec3::Zero(), Vec3::Constant(n * dx), {AxisBoundary::kOpen, AxisBoundary::kOpen, AxisBoundary::kOpen}, 2 * dx);
  for (auto _ : state) {
    grid.Build(x);
    benchmark::DoNotOptimize(grid.PairCount());
  }
  state.SetItemsProcessed(state.iterations() * static_cast<long>(x.size()));
  state.counters["particles"] = static_cast<double>(x.size());
}
BENCHMARK(BM_NeighborSearch)->Arg(16)->Arg(27)->Unit(benchmark::kMillisecond)->UseRealTime();

// Scab with a little blood over one end, as the default scene has it after a minute: a film
// 3 particles thick over 10 × 10 cm with blood over 1/range(0) of it; the scab is passive.
// range(1) = 1 adds a drop 0.9 m away, which sends the search through the hash table.
void BM_NeighborSearchScab(benchmark::State& state) {
  const double dx = 0.001;
  std::mt19937 rng(9);
  std::uniform_real_distribution<double> jitter(-0.1 * dx, 0.1 * dx);
  std::vector<Eigen::Vector3d> x;
  std::vector<std::uint8_t> passive;
  const int blood_columns = 100 / static_cast<int>(state.range(0));
  for (int i = 0; i < 100; ++i) {
    for (int k = 0; k < 100; ++k) {
      const int layers = i < blood_columns ? 5 : 3;
      for (int j = 0; j < layers; ++j) {
        x.emplace_back((i + 0.5) * dx + jitter(rng), (j + 0.5) * dx + jitter(rng), (k + 0.5) * dx + jitter(rng));
        passive.push_back(j < 3 ? 1 : 0);
      }
    }
  }
  if (state.range(1)) {
    x.emplace_back(0.9, 0.9, 0.9);
    passive.push_back(0);
  }
  HashGrid grid(Vec3::Zero(), Vec3::Constant(1.0), {AxisBoundary::kOpen, AxisBoundary::kOpen, AxisBoundary::kOpen}, 2 * dx);
  for (auto _ : state) {
    grid.Build(x, passive);
    benchmark::DoNotOptimize(grid.PairCount());
  }
  state.SetItemsProcessed(state.iterations() * static_cast<long>(x.size()));
  state.counters["particles"] = static_cast<double>(x.size());
}
BENCHMARK(BM_NeighborSearchScab)->Args({10, 0})->Args({10, 1})->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
}  // namespace bleedsim::detail
