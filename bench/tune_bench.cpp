// piezo-tune cost, with the co-simulation stage (the verdict): a nominal `--filter auto` tune on
// the default scenario (<= 5 s, goal 2 s) and a robust tune over the 9-point box m, k = 50..150 %
// (<= 30 s on 2 cores), with the loop evaluations and co-simulations each needs. The winner's
// final full co-simulation (verify) is left out (one simulate() call, see sim_bench).
// Run: build/bin/tune_bench
#include <benchmark/benchmark.h>

#include "io/config_loader.hpp"
#include "tune/tune.hpp"

namespace {
const std::string kDir = std::string(PIEZO_SOURCE_DIR) + "/configs/";

void run(benchmark::State& state, const std::string& config, const std::vector<std::string>& targets,
         const std::vector<std::string>& robust, const std::string& filter) {
  const auto cfg = piezo::io::load_config(kDir + config);
  piezo::tune::Spec spec;
  for (const auto& t : targets) spec.targets.push_back(piezo::tune::parse_target(t));
  piezo::tune::Options opt;
  opt.families = piezo::tune::parse_families(filter);
  opt.verify = false;
  for (const auto& r : robust) opt.robust.push_back(piezo::tune::parse_robust(r, cfg));
  std::size_t evals = 0, tunes = 0, cosims = 0;
  bool feasible = true;
  for (auto _ : state) {
    const auto res = piezo::tune::tune(cfg, spec, opt);
    evals += res.evaluations;
    cosims += res.cosim_runs;
    feasible = feasible && res.termination() == piezo::solvers::Termination::converged;
    ++tunes;
  }
  state.counters["evaluations"] = static_cast<double>(evals) / static_cast<double>(tunes);
  state.counters["cosims"] = static_cast<double>(cosims) / static_cast<double>(tunes);
  state.counters["evaluations_per_s"] = benchmark::Counter(static_cast<double>(evals), benchmark::Counter::kIsRate);
  state.counters["feasible"] = feasible ? 1 : 0;
}

void NominalNotch(benchmark::State& s) {
  run(s, "dissertation/table4.3-notch.json", {"rise=250us", "undershoot=10%"}, {}, "notch");
}
void NominalAuto(benchmark::State& s) { run(s, "default.json", {"rise=250us"}, {}, "auto"); }
void Robust9(benchmark::State& s) {
  run(s, "dissertation/table4.3-notch.json", {"rise=1ms", "undershoot=10%"}, {"m=50%:150%", "k=50%:150%"}, "notch");
}
}  // namespace

BENCHMARK(NominalNotch)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(3);
BENCHMARK(NominalAuto)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(2);
BENCHMARK(Robust9)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(2);
BENCHMARK_MAIN();
