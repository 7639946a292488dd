// Batch throughput: 1000 variants of the Table 4.3 PI + notch loop (m and k scaled by factors in
// [0.8, 1.2) drawn from each variant's seed), each a full linear analysis (c2d, margins, poles,
// 10 ms step and its metrics; no Bode grid), run through batch::run with 1 and 2 threads.
// items_per_second is variants per second (wall clock). Run: build/bin/batch_bench
#include <benchmark/benchmark.h>

#include "batch/batch.hpp"
#include "batch/random.hpp"
#include "io/config_loader.hpp"
#include "analysis/loop_analysis.hpp"

namespace {
constexpr std::size_t kVariants = 1000;

struct Row {
  bool stable = false;
  double max_pole_radius = 0, gm_db = 0, pm_deg = 0, rise_s = 0;
};

void BatchLinearAnalysis(benchmark::State& state) {
  const auto cfg = piezo::io::load_config(std::string(PIEZO_SOURCE_DIR) + "/configs/dissertation/table4.3-notch.json");
  const auto& sc = cfg.scenario;
  auto opt = cfg.analysis;
  opt.report.step_duration = 10e-3;
  opt.report.bode_points = 0;
  const int threads = static_cast<int>(state.range(0));
  auto f = [&](std::size_t i) {
    piezo::Scenario v = sc;
    piezo::batch::Rng rng(piezo::batch::derive_seed(1, i));
    v.actuator.m *= rng.uniform(0.8, 1.2);
    v.actuator.k *= rng.uniform(0.8, 1.2);
    const auto a = piezo::analysis::analyze(v, opt);
    return Row{a.stable, a.max_pole_radius, a.margins.gm.value, a.margins.pm.value, a.step.m.rise};
  };
  std::size_t failed = 0, stable = 0;
  for (auto _ : state) {
    const auto out = piezo::batch::run<Row>({0, kVariants}, f, {threads, {}});
    failed = stable = 0;
    for (const auto& o : out) {
      failed += o.ok() ? 0 : 1;
      stable += o.row.stable ? 1 : 0;
    }
    benchmark::DoNotOptimize(out.data());
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations() * kVariants));
  state.counters["failed"] = static_cast<double>(failed);
  state.counters["stable"] = static_cast<double>(stable);
}
}  // namespace

BENCHMARK(BatchLinearAnalysis)->Arg(1)->Arg(2)->ArgName("threads")->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_MAIN();
