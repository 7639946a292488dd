// Multi-stack stress-wave model (ch. 7.4): five stacks, 1 ms simulated from the sequential
// config (0.25 us output grid kept in memory), CVODE with the banded and with the dense direct
// solver at 16 and 64 elements per stack. Run: build/bin/stacks_bench
#include <benchmark/benchmark.h>

#include "io/config_loader.hpp"
#include "config/stack_options.hpp"
#include "stacks/stack_simulation.hpp"

namespace {
void run(benchmark::State& state, piezo::stacks::LinearSolver solver, int elements) {
  const auto cfg = piezo::io::load_config(std::string(PIEZO_SOURCE_DIR) + "/configs/dissertation/ch7-stacks-sequential.json");
  auto a = *cfg.scenario.stacks;
  a.elements = elements;
  auto opt = piezo::config::stack_options(cfg);
  opt.solver = solver;
  piezo::stacks::StackResult r;
  for (auto _ : state) {
    r = piezo::stacks::simulate(a, opt);
    benchmark::DoNotOptimize(r.trace.t.data());
  }
  state.counters["states"] = r.stats.states;
  state.counters["bandwidth"] = r.stats.mu;
  state.counters["steps"] = static_cast<double>(r.stats.steps);
  state.counters["lu"] = static_cast<double>(r.stats.lin_setups);
  state.counters["overshoot_pct"] = r.top.overshoot_pct;
  state.counters["nonzeros"] = static_cast<double>(r.stats.nonzeros);
}
void FiveStacks1msBand16(benchmark::State& s) { run(s, piezo::stacks::LinearSolver::band, 16); }
void FiveStacks1msDense16(benchmark::State& s) { run(s, piezo::stacks::LinearSolver::dense, 16); }
void FiveStacks1msSparse16(benchmark::State& s) { run(s, piezo::stacks::LinearSolver::sparse, 16); }
void FiveStacks1msSparse64(benchmark::State& s) { run(s, piezo::stacks::LinearSolver::sparse, 64); }
void FiveStacks1msBand64(benchmark::State& s) { run(s, piezo::stacks::LinearSolver::band, 64); }
void FiveStacks1msDense64(benchmark::State& s) { run(s, piezo::stacks::LinearSolver::dense, 64); }
}  // namespace

BENCHMARK(FiveStacks1msBand16)->Unit(benchmark::kMillisecond);
BENCHMARK(FiveStacks1msDense16)->Unit(benchmark::kMillisecond);
BENCHMARK(FiveStacks1msSparse16)->Unit(benchmark::kMillisecond);
BENCHMARK(FiveStacks1msBand64)->Unit(benchmark::kMillisecond);
BENCHMARK(FiveStacks1msDense64)->Unit(benchmark::kMillisecond);
BENCHMARK(FiveStacks1msSparse64)->Unit(benchmark::kMillisecond);
BENCHMARK_MAIN();
