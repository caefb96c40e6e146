// Google Benchmark of whole steps: 20k particles of blood (tait), in free fall and on a skin.
#include <bleedsim/simulation.h>

#include <benchmark/benchmark.h>

namespace {

nlohmann::json Block(bool skin) {
  // 27 × 27 × 27 ≈ 19.7k particles at 1 mm.
  nlohmann::json doc = {{"fluid", {{"pressure", "tait"}}},
                        {"blocks", {{{"min", {-0.0135, 0.0005, -0.0135}}, {"max", {0.0135, 0.0275, 0.0135}}}}}};
  if (skin) {
    doc["skin"] = {{"shape", "plane"}, {"size", {0.2, 0.2}}};
    doc["adsorption"] = nlohmann::json::object();
    doc["hardening"] = nlohmann::json::object();
  }
  return doc;
}

void BM_Step(benchmark::State& state) {
  bleedsim::Simulation sim(bleedsim::LoadScene(Block(state.range(0) != 0)));
  for (int k = 0; k < 20; ++k) sim.Step(1.0);  // settle the first contacts and reorders
  for (auto _ : state) sim.Step(1.0);
  const auto n = static_cast<double>(sim.Particles().Size());
  state.counters["particles"] = n;
  state.counters["particle_steps_per_s"] = benchmark::Counter(n * static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_Step)->Arg(0)->Arg(1)->ArgName("skin")->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(3.0);

}  // namespace
