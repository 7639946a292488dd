// piezo-fit estimation core: the damped-sinusoid fit y = A exp(-t/tau) sin(2 pi f t + phi) with
// 25 000 samples (10 ms at 2.5 MS/s, noise sigma 0.05) from the deliberately poor start (every
// parameter x2 or x0.5), through all stages (Sobol samples, BOBYQA multi-start, BOBYQA
// refinement, Levenberg-Marquardt polish, covariance).
// Also: the precision of the refinement with and without the polish, and the calibration of the
// reported standard errors over 300 noise realisations.
// And the whole piezo-fit identification of one shared 25 000-sample capture (FitSharedCapture).
// Run: build/bin/fit_bench
#include <benchmark/benchmark.h>

#include <cmath>
#include <numbers>
#include <random>
#include <vector>

#include <Eigen/Dense>

#include "config/parameters.hpp"
#include "fit/loading_curve.hpp"
#include "fit/least_squares.hpp"
#include "identify/identify.hpp"
#include "io/config_loader.hpp"
#include "scope/readers.hpp"

namespace {

double gauss(std::mt19937_64& rng) {
  const double u1 = (static_cast<double>(rng() >> 11) + 0.5) * 0x1p-53, u2 = static_cast<double>(rng() >> 11) * 0x1p-53;
  return std::sqrt(-2 * std::log(u1)) * std::cos(2 * std::numbers::pi * u2);
}

piezo::fit::Problem sinusoid_problem(const std::vector<double>& t, const std::vector<double>& y, double sigma) {
  const double A = 2.0, tau = 1.5e-3, f = 800.0, phi = 0.6;
  piezo::fit::Problem p;
  p.parameters = {{"A", 2 * A, 0.1, 20.0}, {"tau", 0.5 * tau, 1e-4, 2e-2}, {"f", 2 * f, 100.0, 8000.0},
                  {"phi", 0.5 * phi, -std::numbers::pi, std::numbers::pi}};
  p.num_residuals = t.size();
  p.residuals = [&t, &y, sigma](const double* th, double* r) {
    for (std::size_t i = 0; i < t.size(); ++i)
      r[i] = (y[i] - th[0] * std::exp(-t[i] / th[1]) * std::sin(2 * std::numbers::pi * th[2] * t[i] + th[3])) / sigma;
    return true;
  };
  return p;
}

// How close the refinement alone (arg 0) and refinement + Levenberg-Marquardt polish (arg 1) get
// to the closed-form optimum of a linear model, in standard errors.
void RefinePrecision(benchmark::State& state) {
  const std::size_t n = 200;
  std::mt19937_64 rng(42);
  std::vector<double> t(n), y(n);
  for (std::size_t i = 0; i < n; ++i) {
    t[i] = static_cast<double>(i) / (n - 1);
    y[i] = 0.3 + 2.5 * t[i] - 1.2 * t[i] * t[i] + 0.02 * gauss(rng);
  }
  piezo::fit::Problem p;
  p.parameters = {{"c0", 0.0, -10, 10}, {"c1", 1.0, 0.01, 100}, {"c2", 0.0, -10, 10}};
  p.num_residuals = n;
  p.residuals = [&](const double* th, double* r) {
    for (std::size_t i = 0; i < n; ++i) r[i] = (y[i] - (th[0] + th[1] * t[i] + th[2] * t[i] * t[i])) / 0.02;
    return true;
  };
  Eigen::MatrixXd X(n, 3);
  Eigen::VectorXd yv(n);
  for (std::size_t i = 0; i < n; ++i) {
    const auto r = static_cast<Eigen::Index>(i);
    X(r, 0) = 1;
    X(r, 1) = t[i];
    X(r, 2) = t[i] * t[i];
    yv(r) = y[i];
  }
  const Eigen::VectorXd beta = (X.transpose() * X).ldlt().solve(X.transpose() * yv);
  piezo::fit::Options o;
  o.polish = state.range(0) != 0;
  double worst = 0;
  long evals = 0;
  for (auto _ : state) {
    const auto s = piezo::fit::solve(p, o);
    worst = 0;
    for (int j = 0; j < 3; ++j) worst = std::max(worst, std::abs(s.theta[static_cast<std::size_t>(j)] - beta(j)) / s.parameters[static_cast<std::size_t>(j)].std_error);
    evals = s.evaluations.total();
  }
  state.counters["max_error_in_stderr"] = worst;
  state.counters["evaluations"] = static_cast<double>(evals);
}

// Reported standard errors against the scatter of the estimates over 300 noise realisations of
// the 2000-sample damped sinusoid (ratio empirical sd / mean reported stderr, 1 = honest).
void StderrCalibration(benchmark::State& state) {
  const int runs = 300;
  const char* names[4] = {"A", "tau", "f", "phi"};
  double ratio[4] = {};
  for (auto _ : state) {
    std::vector<std::vector<double>> est(4), se(4);
    for (int k = 0; k < runs; ++k) {
      std::mt19937_64 rng(1000 + static_cast<std::uint64_t>(k));
      std::vector<double> t, y;
      for (int i = 0; i < 2000; ++i) {
        const double tt = i * 10e-3 / 2000;
        t.push_back(tt);
        y.push_back(2.0 * std::exp(-tt / 1.5e-3) * std::sin(2 * std::numbers::pi * 800 * tt + 0.6) + 0.05 * gauss(rng));
      }
      const auto s = piezo::fit::solve(sinusoid_problem(t, y, 0.05));
      for (std::size_t j = 0; j < 4; ++j) {
        est[j].push_back(s.theta[j]);
        se[j].push_back(s.parameters[j].std_error);
      }
    }
    for (std::size_t j = 0; j < 4; ++j) {
      double m = 0, sd = 0, ms = 0;
      for (double x : est[j]) m += x / runs;
      for (double x : est[j]) sd += (x - m) * (x - m) / (runs - 1);
      for (double x : se[j]) ms += x / runs;
      ratio[j] = std::sqrt(sd) / ms;
    }
  }
  for (int j = 0; j < 4; ++j) state.counters[std::string("sd_over_stderr_") + names[j]] = ratio[j];
}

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

// The acceptance benchmark of piezo-fit: one shared capture (Keysight, 415 g, 25 000 samples,
// -1 ms .. 9 ms; the fit window holds the 23 000 from 100 us before the edge), fitted from the
// 415 g PPA40L preset with R fixed, C T m k b free and the base-vibration nuisance: the whole
// identify() call including the global stage and the statistics. Counters: model evaluations,
// |k / k_true - 1|.
static void FitSharedCapture(benchmark::State& state) {
  piezo::Config base = piezo::io::load_config(std::string(PIEZO_SOURCE_DIR) + "/configs/default.json");
  piezo::config::set_text(base, "R", "1ohm");
  const auto cap = piezo::scope::read_file(std::string(PIEZO_SOURCE_DIR) + "/../shared/data/scope/ppa40l-415g-tail150us.keysight.csv");
  const auto m = piezo::identify::prepare(cap, {});
  long evals = 0;
  double k = 0;
  for (auto _ : state) {
    const auto r = piezo::identify::identify(base, {m});
    evals = r.evaluations;
    k = r.captures[0].actuator.k;
  }
  state.counters["evaluations"] = static_cast<double>(evals);
  state.counters["samples"] = static_cast<double>(m.t.size());
  state.counters["k_rel_error"] = std::fabs(k / 88e6 - 1);
}

// The example capture the repository ships (data/scope/ppa40l-example.keysight.csv, 10 751 samples,
// the README's piezo-fit example), from the same preset. Counters as above against its truth.
static void FitExampleCapture(benchmark::State& state) {
  piezo::Config base = piezo::io::load_config(std::string(PIEZO_SOURCE_DIR) + "/configs/default.json");
  piezo::config::set_text(base, "R", "1ohm");
  const auto cap = piezo::scope::read_file(std::string(PIEZO_SOURCE_DIR) + "/data/scope/ppa40l-example.keysight.csv");
  const auto m = piezo::identify::prepare(cap, {});
  long evals = 0;
  double k = 0;
  for (auto _ : state) {
    const auto r = piezo::identify::identify(base, {m});
    evals = r.evaluations;
    k = r.captures[0].actuator.k;
  }
  state.counters["evaluations"] = static_cast<double>(evals);
  state.counters["samples"] = static_cast<double>(m.t.size());
  state.counters["k_rel_error"] = std::fabs(k / 85e6 - 1);
}

// piezo-fit loading-curve --hysteresis maxwell:4 on the synthetic loop of
// scripts/make_hysteresis_data.py (2001 samples, 0 -> 150 V -> 0): T_em and four MRC elements,
// all fit stages and the standard errors; width_err: |loop width / true - 1| (aim <= 10 s).
static void LoadingCurveHysteresis4(benchmark::State& state) {
  const auto caps = piezo::scope::read_captures({std::string(PIEZO_SOURCE_DIR) + "/data/hysteresis/loading-curve.csv"}, {});
  const auto& c = caps.front();
  const std::vector<double>& v = c.channel("CH1").values;
  std::vector<double> x = c.channel("CH2").values;
  for (double& y : x) y /= 8e3;
  piezo::fit::HysteresisFitResult r;
  for (auto _ : state) {
    r = piezo::fit::loading_curve_hysteresis(v, x, 90e6, {});
    double t_em = r.T_em;
    benchmark::DoNotOptimize(t_em);
  }
  state.counters["evaluations"] = static_cast<double>(r.evaluations);
  state.counters["T_em"] = r.T_em;
  state.counters["T_err"] = std::fabs(r.T_em / 27.0 - 1.0);
  state.counters["width_err"] = std::fabs(r.loop_width_m / 5.2086221631374121e-06 - 1.0);
}

BENCHMARK(LoadingCurveHysteresis4)->Unit(benchmark::kSecond)->Iterations(3)->UseRealTime();
BENCHMARK(FitExampleCapture)->Unit(benchmark::kSecond)->Iterations(3)->UseRealTime();
BENCHMARK(FitSharedCapture)->Unit(benchmark::kSecond)->Iterations(3)->UseRealTime();
BENCHMARK(DampedSinusoidFit)->Arg(25000)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(RefinePrecision)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->Iterations(1);
BENCHMARK(StderrCalibration)->Unit(benchmark::kSecond)->Iterations(1);
BENCHMARK_MAIN();
