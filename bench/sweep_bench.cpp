// piezo-sweep throughput: discrete-loop variants per second (closed-loop poles, margins, step
// metrics of every variant) on all cores, and co-simulated variants per second.
// Run: build/bin/sweep_bench
#include <benchmark/benchmark.h>

#include "io/config_loader.hpp"
#include "sweep/sweep.hpp"

namespace {
const std::string kConfig = std::string(PIEZO_SOURCE_DIR) + "/configs/dissertation/table4.3-notch.json";

void LoopVariants(benchmark::State& state) {
  const auto base = piezo::io::load_config(kConfig);
  const auto plan = piezo::sweep::montecarlo_plan(base, {"m=normal(0.8kg,5%)", "k=normal(90N/um,5%)"}, 2000, 1);
  piezo::sweep::Options opt;
  opt.threads = static_cast<int>(state.range(0));
  std::size_t rows = 0;
  for (auto _ : state) rows += piezo::sweep::run(plan, base, opt).rows.size();
  state.counters["variants_per_s"] = benchmark::Counter(static_cast<double>(rows), benchmark::Counter::kIsRate);
}

void CosimVariants(benchmark::State& state) {
  auto base = piezo::io::load_config(std::string(PIEZO_SOURCE_DIR) + "/configs/default.json",
                                     {"simulation.integrator=exact", "simulation.output_dt=20us"});
  const auto plan = piezo::sweep::montecarlo_plan(base, {"m=normal(0.8kg,5%)"}, 20, 1);
  piezo::sweep::Options opt;
  opt.cosim = true;
  opt.threads = static_cast<int>(state.range(0));
  std::size_t rows = 0;
  for (auto _ : state) rows += piezo::sweep::run(plan, base, opt).rows.size();
  state.counters["variants_per_s"] = benchmark::Counter(static_cast<double>(rows), benchmark::Counter::kIsRate);
}
}  // namespace

BENCHMARK(LoopVariants)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(CosimVariants)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_MAIN();
