// Google Benchmark of whole steps: 20k particles of blood (tait): free fall, on a skin, dam break.
#include <bleedsim/simulation.h>

#include <benchmark/benchmark.h>

namespace {

// The cases: 0 a block in free fall; 1 the block on a plane skin with adsorption and hardening;
// 2 a dam break in a walled box, the case SPlisHSPlasH's WCSPH figure is quoted for.
nlohmann::json Block(int which) {
  // 27 × 27 × 27 ≈ 19.7k particles at 1 mm.
  nlohmann::json doc = {{"fluid", {{"pressure", "tait"}}},
                        {"blocks", {{{"min", {-0.0135, 0.0005, -0.0135}}, {"max", {0.0135, 0.0275, 0.0135}}}}}};
  if (which == 2) {
    doc["blocks"][0]["min"] = {0.0, 0.0, 0.0};
    doc["blocks"][0]["max"] = {0.027, 0.027, 0.027};
    doc["domain"] = {{"min", {0.0, 0.0, 0.0}}, {"max", {0.08, 0.05, 0.027}}, {"boundary", {"wall", "wall", "wall"}}};
  }
  if (which == 1) {
    doc["skin"] = {{"shape", "plane"}, {"size", {0.2, 0.2}}};
    doc["adsorption"] = nlohmann::json::object();
    doc["hardening"] = nlohmann::json::object();
  }
  return doc;
}

void BM_Step(benchmark::State& state) {
  bleedsim::Simulation sim(bleedsim::LoadScene(Block(static_cast<int>(state.range(0)))));
  for (int k = 0; k < 20; ++k) sim.Step(1.0);  // settle the first contacts and reorders
  for (auto _ : state) sim.Step(1.0);
  const auto n = static_cast<double>(sim.Particles().Size());
  state.counters["particles"] = n;
  state.counters["particle_steps_per_s"] = benchmark::Counter(n * static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_Step)->Arg(0)->Arg(1)->Arg(2)->ArgName("case")->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(3.0);

}  // namespace
