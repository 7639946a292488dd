// One ch. 5 case-2 run: 40 ms simulated, PI + notch, full chain, 1 us output grid kept in memory,
// no file writing. Run: build/bin/sim_bench
#include <benchmark/benchmark.h>

#include "io/config_loader.hpp"
#include "sim/simulator.hpp"

namespace {
const std::string kConfig = std::string(PIEZO_SOURCE_DIR) + "/configs/dissertation/ch5-case2-notch.json";

void run(benchmark::State& state, const std::vector<std::string>& sets) {
  const auto sc = piezo::io::load_config(kConfig, sets);
  piezo::sim::SimResult r;  // reused across iterations, as tune/sweep loops do
  for (auto _ : state) {
    piezo::sim::simulate(sc.scenario, sc.sim, r);
    benchmark::DoNotOptimize(r.metrics.data());
  }
  state.counters["steps"] = static_cast<double>(r.stats.integrator.steps);
  state.counters["restarts"] = static_cast<double>(r.stats.integrator.restarts);
  state.counters["t_sw_us"] = r.metrics.at(1).t_sw * 1e6;
}

void Case2NotchCvode(benchmark::State& s) { run(s, {}); }
void Case2NotchExactZoh(benchmark::State& s) { run(s, {"simulation.integrator=exact"}); }
void Case2NotchCvodeRtol1e4(benchmark::State& s) { run(s, {"simulation.rtol=1e-4", "simulation.atol=1e-6"}); }
void Case2NotchFreshResult(benchmark::State& state) {  // allocating a new result each run
  const auto sc = piezo::io::load_config(kConfig, {"simulation.integrator=exact"});
  for (auto _ : state) benchmark::DoNotOptimize(piezo::sim::simulate(sc.scenario, sc.sim).metrics.size());
}
}  // namespace

BENCHMARK(Case2NotchCvode)->Unit(benchmark::kMillisecond);
BENCHMARK(Case2NotchCvodeRtol1e4)->Unit(benchmark::kMillisecond);
BENCHMARK(Case2NotchExactZoh)->Unit(benchmark::kMillisecond);
BENCHMARK(Case2NotchFreshResult)->Unit(benchmark::kMillisecond);
BENCHMARK_MAIN();
