// One full linear analysis of the Table 4.3 PI + notch loop (Tustin plant, 50 kHz): c2d, every
// margin, bandwidth, closed-loop poles and zeros, 10 ms step response with its metrics; no Bode
// grid, no output. The parts are timed separately too. Run: build/bin/analysis_bench
#include <benchmark/benchmark.h>

#include "io/config_loader.hpp"
#include "analysis/loop_analysis.hpp"
#include "analysis/loop_evaluator.hpp"
#include "plant/state_space.hpp"

namespace {
const std::string kConfig = std::string(PIEZO_SOURCE_DIR) + "/configs/dissertation/table4.3-notch.json";

piezo::analysis::AnalysisOptions options(const piezo::Config& cfg) {
  auto o = cfg.analysis;
  o.report.step_duration = 10e-3;
  o.report.bode_points = 0;
  return o;
}

void FullAnalysisPiNotch(benchmark::State& state) {
  const auto cfg = piezo::io::load_config(kConfig);
  const auto& sc = cfg.scenario;
  const auto o = options(cfg);
  piezo::analysis::AnalysisResult r;
  for (auto _ : state) {
    r = piezo::analysis::analyze(sc, o);
    benchmark::DoNotOptimize(r.poles.data());  // a pointer: DoNotOptimize(double&) may clobber the value
  }
  state.counters["pm_deg"] = r.margins.pm.value;
  state.counters["gm_db"] = r.margins.gm.value;
  state.counters["rise_us"] = r.step.m.rise * 1e6;
}

// The tuner's call: the plant cached once, evaluate(C) per candidate (Table 4.3 PI + notch).
void EvaluatePiNotch(benchmark::State& state) {
  const auto cfg = piezo::io::load_config(kConfig);
  const auto& sc = cfg.scenario;
  const auto o = options(cfg);
  piezo::analysis::LoopEvaluator ev(sc, o.loop, o.report);
  const piezo::control::Controller& c = sc.controller;
  for (auto _ : state) {
    const auto& s = ev.evaluate(c);
    benchmark::DoNotOptimize(&s);
  }
  const auto& s = ev.summary();
  state.counters["pm_deg"] = s.pm.value;
  state.counters["ms"] = s.sensitivity_peak.value;
  state.counters["rise_us"] = s.step.rise * 1e6;
}

void FullAnalysisPiNotchChainZoh(benchmark::State& state) {  // ch. 5 loop: 5 plant states, delay, ZOH
  const auto cfg = piezo::io::load_config(std::string(PIEZO_SOURCE_DIR) + "/configs/dissertation/ch5-case2-notch.json");
  const auto& sc = cfg.scenario;
  auto o = options(cfg);
  o.loop.method = piezo::lti::Method::zoh;
  for (auto _ : state) benchmark::DoNotOptimize(piezo::analysis::analyze(sc, o).margins.pm.value);
}

void MarginsOnly(benchmark::State& state) {
  const auto cfg = piezo::io::load_config(kConfig);
  const auto& sc = cfg.scenario;
  const auto r = piezo::analysis::analyze(sc, options(cfg));
  for (auto _ : state) benchmark::DoNotOptimize(piezo::lti::all_margins(r.loop).pm.value);
}

void StepOnly(benchmark::State& state) {
  const auto cfg = piezo::io::load_config(kConfig);
  const auto& sc = cfg.scenario;
  const auto r = piezo::analysis::analyze(sc, options(cfg));
  for (auto _ : state) benchmark::DoNotOptimize(piezo::analysis::step_response(r.closed, 10e-3, 0.02).m.rise);
}

void C2dTustin(benchmark::State& state) {
  const auto cfg = piezo::io::load_config(kConfig);
  const auto& sc = cfg.scenario;
  const auto ss = piezo::plant::plant_state_space(sc, false);
  for (auto _ : state) benchmark::DoNotOptimize(piezo::lti::c2d_tf(ss, 20e-6, {}).den[1]);
}
}  // namespace

BENCHMARK(FullAnalysisPiNotch)->Unit(benchmark::kMicrosecond);
BENCHMARK(EvaluatePiNotch)->Unit(benchmark::kMicrosecond);
BENCHMARK(FullAnalysisPiNotchChainZoh)->Unit(benchmark::kMicrosecond);
BENCHMARK(MarginsOnly)->Unit(benchmark::kMicrosecond);
BENCHMARK(StepOnly)->Unit(benchmark::kMicrosecond);
BENCHMARK(C2dTustin)->Unit(benchmark::kMicrosecond);
BENCHMARK_MAIN();
