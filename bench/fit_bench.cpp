// piezo-fit estimation core: the damped-sinusoid fit y = A exp(-t/tau) sin(2 pi f t + phi) with
// 25 000 samples (10 ms at 2.5 MS/s, noise sigma 0.05) from the deliberately poor start (every
// parameter x2 or x0.5), through all stages (Sobol samples, BOBYQA multi-start, BOBYQA
// refinement, Levenberg-Marquardt polish, covariance).
// Run: build/bin/fit_bench
#include <benchmark/benchmark.h>

#include <cmath>
#include <numbers>
#include <random>
#include <vector>

#include "fit/least_squares.hpp"

namespace {

void DampedSinusoidFit(benchmark::State& state) {
  const auto n = static_cast<std::size_t>(state.range(0));
  const double A = 2.0, tau = 1.5e-3, f = 800.0, phi = 0.6, sigma = 0.05;
  std::mt19937_64 rng(1);
  std::vector<double> t(n), y(n);
  for (std::size_t i = 0; i < n; ++i) {
    t[i] = 10e-3 * static_cast<double>(i) / static_cast<double>(n);
    const double u1 = (static_cast<double>(rng() >> 11) + 0.5) * 0x1p-53, u2 = static_cast<double>(rng() >> 11) * 0x1p-53;
    y[i] = A * std::exp(-t[i] / tau) * std::sin(2 * std::numbers::pi * f * t[i] + phi) +
           sigma * std::sqrt(-2 * std::log(u1)) * std::cos(2 * std::numbers::pi * u2);
  }
  piezo::fit::Problem p;
  p.parameters = {{"A", 2 * A, 0.1, 20.0}, {"tau", 0.5 * tau, 1e-4, 2e-2}, {"f", 2 * f, 100.0, 8000.0},
                  {"phi", 0.5 * phi, -std::numbers::pi, std::numbers::pi}};
  p.num_residuals = n;
  p.residuals = [&](const double* th, double* r) {
    for (std::size_t i = 0; i < n; ++i)
      r[i] = (y[i] - th[0] * std::exp(-t[i] / th[1]) * std::sin(2 * std::numbers::pi * th[2] * t[i] + th[3])) / sigma;
    return true;
  };
  long evals = 0;
  double f_err = 0;
  for (auto _ : state) {
    const auto s = piezo::fit::solve(p);
    evals = s.evaluations.total();
    f_err = std::abs(s.theta[2] - f) / s.parameters[2].std_error;
    benchmark::DoNotOptimize(s.cost);
  }
  state.counters["evaluations"] = static_cast<double>(evals);
  state.counters["f_error_in_stderr"] = f_err;
}

}  // namespace

BENCHMARK(DampedSinusoidFit)->Arg(25000)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_MAIN();
