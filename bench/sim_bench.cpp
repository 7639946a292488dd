// Simulation benchmarks. Closed loop: one ch. 5 case-2 run, 40 ms simulated, PI + notch, full
// chain, 1 us output grid kept in memory, no file writing. Driven: a 10 ms measured-style drive of
// 25 000 samples (0.4 us) replayed in front of R_damp with outputs at its own sample times, as a
// fitter calls it. Code in the loop: the same closed-loop runs with the emitted C ISR compiled
// and loaded (sim::CompiledController) in place of the library controller, and the host cost of
// one piezo_isr_step() call (a host figure, not a C2000 one). Run: build/bin/sim_bench
#include <algorithm>
#include <cmath>
#include <vector>

#include <benchmark/benchmark.h>

#include <filesystem>
#include <fstream>
#include <memory>

#include <unistd.h>

#include "codegen/isr_code.hpp"
#include "io/config_loader.hpp"
#include "sim/compiled_controller.hpp"
#include "sim/simulator.hpp"

namespace {
const std::string kConfig = std::string(PIEZO_SOURCE_DIR) + "/configs/dissertation/ch5-case2-notch.json";

// Largest |x - x_exact| over the trace, as a fraction of the stroke, against the exact path on
// the same scenario.
double error_vs_exact(const piezo::Config& cf, const piezo::sim::SimResult& r) {
  auto opt = cf.sim;
  opt.integrator = piezo::sim::IntegratorKind::exact;
  const auto ex = piezo::sim::simulate(cf.scenario, opt);
  double e = 0.0;
  for (std::size_t i = 0; i < std::min(ex.trace.size(), r.trace.size()); ++i)
    e = std::max(e, std::fabs(ex.trace.x[i] - r.trace.x[i]));
  return e / cf.scenario.actuator.stroke;
}

// Times simulate() on the config; the result is reused across iterations, as tune/sweep loops do.
piezo::sim::SimResult time_runs(benchmark::State& state, const piezo::Config& sc) {
  piezo::sim::SimResult r;
  for (auto _ : state) {
    piezo::sim::simulate(sc.scenario, sc.sim, r);
    benchmark::DoNotOptimize(r.metrics.data());
  }
  return r;
}

void run(benchmark::State& state, const std::vector<std::string>& sets) {
  const auto sc = piezo::io::load_config(kConfig, sets);
  const auto r = time_runs(state, sc);
  const auto& is = r.stats.integrator;
  state.counters["steps"] = static_cast<double>(is.steps);
  state.counters["restarts"] = static_cast<double>(is.restarts);
  state.counters["rhs"] = static_cast<double>(is.rhs_evals);
  state.counters["jac"] = static_cast<double>(is.jac_evals);
  state.counters["lu"] = static_cast<double>(is.lin_setups);
  state.counters["err_fails"] = static_cast<double>(is.error_test_fails);
  state.counters["t_sw_us"] = r.metrics.at(1).t_sw * 1e6;
  state.counters["cvode_segments"] = static_cast<double>(r.stats.segments_cvode);
  if (sc.sim.integrator != piezo::sim::IntegratorKind::exact) state.counters["err_vs_exact"] = error_vs_exact(sc, r);
}

void Case2NotchCvode(benchmark::State& s) { run(s, {}); }
// The same 40 ms run with H(q) as four MRC elements (the elements of data/hysteresis, docs/model.md
// "Hysteresis") under CVODE: every stick/slip change a root function, a restart at every DAC
// update. dx_vs_linear: largest |x - x_without_H| over the run, as a fraction of the stroke.
void Case2NotchHysteresis4Cvode(benchmark::State& state) {
  auto cf = piezo::io::load_config(kConfig);
  cf.sim.integrator = piezo::sim::IntegratorKind::cvode;
  auto lin = cf;
  auto& a = cf.scenario.actuator;
  a.hysteresis = piezo::model::Hysteresis::maxwell;
  a.elements = {{3.0e4, 2.0}, {1.2e4, 2.5}, {6.0e3, 2.5}, {3.0e3, 3.0}};
  const auto r = time_runs(state, cf);
  const auto& is = r.stats.integrator;
  state.counters["steps"] = static_cast<double>(is.steps);
  state.counters["restarts"] = static_cast<double>(is.restarts);
  state.counters["rhs"] = static_cast<double>(is.rhs_evals);
  state.counters["slip_changes"] = static_cast<double>(is.slip_changes);
  state.counters["t_sw_us"] = r.metrics.at(1).t_sw * 1e6;
  const auto l = piezo::sim::simulate(lin.scenario, lin.sim);
  double e = 0.0;
  for (std::size_t i = 0; i < std::min(l.trace.size(), r.trace.size()); ++i) e = std::max(e, std::fabs(l.trace.x[i] - r.trace.x[i]));
  state.counters["dx_vs_linear"] = e / a.stroke;
}
void Case2NotchExactZoh(benchmark::State& s) { run(s, {"simulation.integrator=exact"}); }
void Case2NotchCvodeRtol1e4(benchmark::State& s) { run(s, {"simulation.rtol=1e-4", "simulation.atol=1e-6"}); }
// The same loop with ideal converters: linear, so the exact path is the reference and
// err_vs_exact is CVODE's own error (as a fraction of the stroke; the goal is < 1e-6).
void Case2NotchLinearCvode(benchmark::State& s) { run(s, {"chain.adc.bits=0", "chain.dac.bits=0"}); }
void Case2NotchAuto(benchmark::State& s) { run(s, {"simulation.integrator=auto"}); }
// Tight tolerances. On this linear loop CVODE integrates a zero remainder (docs/model.md, "CVODE
// formulation"), so this is the default run again; it was the first to reach 1e-6 before.
void Case2NotchLinearCvodeRtol1e7(benchmark::State& s) {
  run(s, {"chain.adc.bits=0", "chain.dac.bits=0", "simulation.rtol=1e-7", "simulation.atol=1e-9"});
}
void Case2NotchLinearExact(benchmark::State& s) {
  run(s, {"chain.adc.bits=0", "chain.dac.bits=0", "simulation.integrator=exact"});
}
void Case2NotchComputationDelayExact(benchmark::State& s) {
  run(s, {"simulation.integrator=exact", "controller.computation_delay=7.74us"});
}
// Chapter 7 runs in which CVODE integrates a non-zero remainder: the 7224's 25 A sink limit
// active after the release (two corners), and a 1 Ohm discharge branch closing 15 us after it.
void ch7(benchmark::State& state, const std::string& name) {
  const auto sc = piezo::io::load_config(std::string(PIEZO_SOURCE_DIR) + "/configs/dissertation/" + name);
  const auto r = time_runs(state, sc);
  const auto& is = r.stats.integrator;
  state.counters["steps"] = static_cast<double>(is.steps);
  state.counters["restarts"] = static_cast<double>(is.restarts);
  state.counters["rhs"] = static_cast<double>(is.rhs_evals);
  state.counters["corners"] = static_cast<double>(is.limit_corners);
  state.counters["limited_rows"] = static_cast<double>(r.stats.current_limited);
}
void Ch7LimitedCvode(benchmark::State& s) { ch7(s, "ch7-branch-off.json"); }
void Ch7BranchOnCvode(benchmark::State& s) { ch7(s, "ch7-branch-on.json"); }
// The tune's co-simulation stage: the same run, metrics only (rows kept from the release move
// on, four columns, a segment's rows projected as one block), integrator auto as the tune runs
// it; beside Case2NotchAuto (full trace). Goal <= 0.5 ms; measured 0.42 ms CPU (0.77 ms before
// the block projection), see docs/tune.md "Cost".
void Case2NotchMetricsOnly(benchmark::State& state) {
  const auto sc = piezo::io::load_config(kConfig, {"simulation.integrator=auto"});
  piezo::sim::SimResult full = piezo::sim::simulate(sc.scenario, sc.sim);
  piezo::sim::MetricsRun lean;
  lean.from = full.moves.back().t_start;
  lean.cache = piezo::sim::make_run_cache();
  piezo::sim::SimResult r;
  for (auto _ : state) {
    piezo::sim::simulate(sc.scenario, sc.sim, r, lean);
    benchmark::DoNotOptimize(r.metrics.data());
  }
  state.counters["t_sw_us"] = r.metrics.back().t_sw * 1e6;
  state.counters["t_sw_full_us"] = full.metrics.back().t_sw * 1e6;
  state.counters["rows_kept"] = static_cast<double>(r.trace.size());
}
void Case2NotchFreshResult(benchmark::State& state) {  // allocating a new result each run
  const auto sc = piezo::io::load_config(kConfig, {"simulation.integrator=exact"});
  for (auto _ : state) benchmark::DoNotOptimize(piezo::sim::simulate(sc.scenario, sc.sim).metrics.size());
}

// The scenario's ISR (float32 or Q31) written to a scratch folder, compiled and loaded once.
std::unique_ptr<piezo::sim::CompiledController> compiled(const piezo::Config& cf, piezo::codegen::CFormat f) {
  const auto dir = std::filesystem::temp_directory_path() /
                   ("sim_bench_isr_" + std::to_string(::getpid()) + piezo::codegen::format_name(f));
  std::filesystem::create_directories(dir);
  for (const auto& file : piezo::codegen::isr_code(cf.scenario.controller, cf.scenario.chain, f))
    std::ofstream(dir / file.name) << file.text;
  auto c = std::make_unique<piezo::sim::CompiledController>(dir.string(), cf.scenario.chain);
  std::filesystem::remove_all(dir);
  return c;
}

// The closed-loop run with the compiled controller (compare with the same run's library
// benchmark: Case2NotchCvode, Case2NotchExactZoh).
void run_c(benchmark::State& state, const std::vector<std::string>& sets, piezo::codegen::CFormat f) {
  const auto sc = piezo::io::load_config(kConfig, sets);
  const auto cc = compiled(sc, f);
  piezo::sim::SimResult r;
  for (auto _ : state) {
    piezo::sim::simulate(sc.scenario, sc.sim, *cc, r);
    benchmark::DoNotOptimize(r.metrics.data());
  }
  state.counters["t_sw_us"] = r.metrics.at(1).t_sw * 1e6;
  state.counters["samples"] = static_cast<double>(r.stats.samples);
}
void Case2NotchCvodeCompiledC(benchmark::State& s) { run_c(s, {}, piezo::codegen::CFormat::float32); }
void Case2NotchExactZohCompiledC(benchmark::State& s) {
  run_c(s, {"simulation.integrator=exact"}, piezo::codegen::CFormat::float32);
}
void Case2NotchExactZohCompiledQ31(benchmark::State& s) {
  run_c(s, {"simulation.integrator=exact"}, piezo::codegen::CFormat::q31);
}
// The library controller through the same interface, as the digital loop calls it.
void Case2NotchExactZohLibraryInterface(benchmark::State& state) {
  const auto sc = piezo::io::load_config(kConfig, {"simulation.integrator=exact"});
  piezo::sim::LibraryController lib(sc.scenario.controller, sc.scenario.chain);
  piezo::sim::SimResult r;
  for (auto _ : state) {
    piezo::sim::simulate(sc.scenario, sc.sim, lib, r);
    benchmark::DoNotOptimize(r.metrics.data());
  }
}

// One piezo_isr_step() call on the host (through the loader's function pointer), on a sweep of
// ADC codes. Host nanoseconds: says nothing about the C2000's 7.74 us.
void isr_step(benchmark::State& state, piezo::codegen::CFormat f) {
  const auto sc = piezo::io::load_config(kConfig);
  const auto cc = compiled(sc, f);
  long k = 0;
  double acc = 0.0;
  for (auto _ : state) {
    acc += cc->call(4e-6, static_cast<double>(6000 + (k++ & 1023)));
    benchmark::DoNotOptimize(acc);
  }
  state.counters["per_call"] = benchmark::Counter(1.0, benchmark::Counter::kIsIterationInvariantRate | benchmark::Counter::kInvert);
}
void IsrStepFloatHost(benchmark::State& s) { isr_step(s, piezo::codegen::CFormat::float32); }
void IsrStepQ31Host(benchmark::State& s) { isr_step(s, piezo::codegen::CFormat::q31); }
void LibraryControllerStep(benchmark::State& state) {  // the library's sample, for reference
  const auto sc = piezo::io::load_config(kConfig);
  piezo::sim::LibraryController lib(sc.scenario.controller, sc.scenario.chain);
  long k = 0;
  double acc = 0.0;
  for (auto _ : state) {
    acc += lib.step(4e-6, 1.0 + 1e-4 * static_cast<double>(k++ & 1023));
    benchmark::DoNotOptimize(acc);
  }
}

// A release-like drive: 150 V held, a 150 us ramp to 15 V at 1 ms, held, with a 1 % ripple at
// 20 kHz standing in for measurement noise; 25 000 samples over 10 ms.
piezo::sim::Drive bench_drive() {
  piezo::sim::Drive d;
  const int n = 25000;
  for (int i = 0; i < n; ++i) {
    const double t = 10e-3 * i / n;
    const double a = std::clamp((t - 1e-3) / 150e-6, 0.0, 1.0);
    d.t.push_back(t);
    d.v.push_back(150.0 - 135.0 * a + 1.5 * std::sin(2 * M_PI * 20e3 * t));
  }
  return d;
}

void driven(benchmark::State& state, piezo::sim::IntegratorKind kind) {
  const auto sc_cf = piezo::io::load_config(std::string(PIEZO_SOURCE_DIR) + "/configs/dissertation/ch5-case2-open.json");
  const auto& sc = sc_cf.scenario;
  const auto d = bench_drive();
  piezo::sim::SimOptions opt = sc_cf.sim;
  opt.integrator = kind;
  piezo::sim::DrivenRun r;  // buffers reused across calls
  for (auto _ : state) {
    piezo::sim::run_driven(sc, d, d.t, opt, r);
    benchmark::DoNotOptimize(r.x.data());
  }
  state.counters["samples"] = static_cast<double>(d.t.size());
  state.counters["steps"] = static_cast<double>(r.stats.steps);
  // CPU time per drive sample (printed with an SI prefix: 50n = 50 ns).
  state.counters["per_sample"] = benchmark::Counter(static_cast<double>(d.t.size()),
                                                    benchmark::Counter::kIsIterationInvariantRate | benchmark::Counter::kInvert);
}
void Drive10ms25kSamplesExact(benchmark::State& s) { driven(s, piezo::sim::IntegratorKind::exact); }
void Drive10ms25kSamplesCvode(benchmark::State& s) { driven(s, piezo::sim::IntegratorKind::cvode); }
}  // namespace

BENCHMARK(Case2NotchCvode)->Unit(benchmark::kMillisecond);
BENCHMARK(Case2NotchCvodeRtol1e4)->Unit(benchmark::kMillisecond);
BENCHMARK(Case2NotchHysteresis4Cvode)->Unit(benchmark::kMillisecond);
BENCHMARK(Case2NotchExactZoh)->Unit(benchmark::kMillisecond);
BENCHMARK(Case2NotchLinearCvode)->Unit(benchmark::kMillisecond);
BENCHMARK(Case2NotchLinearCvodeRtol1e7)->Unit(benchmark::kMillisecond);
BENCHMARK(Case2NotchLinearExact)->Unit(benchmark::kMillisecond);
BENCHMARK(Case2NotchAuto)->Unit(benchmark::kMillisecond);
BENCHMARK(Case2NotchMetricsOnly)->Unit(benchmark::kMillisecond);
BENCHMARK(Case2NotchComputationDelayExact)->Unit(benchmark::kMillisecond);
BENCHMARK(Case2NotchFreshResult)->Unit(benchmark::kMillisecond);
BENCHMARK(Ch7LimitedCvode)->Unit(benchmark::kMillisecond);
BENCHMARK(Ch7BranchOnCvode)->Unit(benchmark::kMillisecond);
BENCHMARK(Case2NotchCvodeCompiledC)->Unit(benchmark::kMillisecond);
BENCHMARK(Case2NotchExactZohLibraryInterface)->Unit(benchmark::kMillisecond);
BENCHMARK(Case2NotchExactZohCompiledC)->Unit(benchmark::kMillisecond);
BENCHMARK(Case2NotchExactZohCompiledQ31)->Unit(benchmark::kMillisecond);
BENCHMARK(IsrStepFloatHost);
BENCHMARK(IsrStepQ31Host);
BENCHMARK(LibraryControllerStep);
BENCHMARK(Drive10ms25kSamplesExact)->Unit(benchmark::kMicrosecond);
BENCHMARK(Drive10ms25kSamplesCvode)->Unit(benchmark::kMillisecond);
BENCHMARK_MAIN();
