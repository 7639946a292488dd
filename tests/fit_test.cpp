// Estimation core of piezo-fit: weighted nonlinear least squares with covariance, and the T_em
// loading-curve estimate. Every expected value is independent of the code under test: true
// parameters of synthetic data, closed-form linear least squares, counting arguments for Sobol.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <numbers>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "fit/least_squares.hpp"
#include "fit/loading_curve.hpp"

namespace fit_cases {  // one namespace per file: the unity build of the test program joins files

namespace fit = piezo::fit;
namespace solvers = piezo::solvers;

namespace {

// Gaussian noise from mt19937_64 (whose output the standard fixes) through Box-Muller, so the
// data are the same with every standard library.
class Noise {
 public:
  explicit Noise(std::uint64_t seed) : rng_(seed) {}
  double operator()() {
    const double u1 = (static_cast<double>(rng_() >> 11) + 0.5) * 0x1p-53;
    const double u2 = static_cast<double>(rng_() >> 11) * 0x1p-53;
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * std::numbers::pi * u2);
  }

 private:
  std::mt19937_64 rng_;
};

// y = A exp(-t/tau) sin(2 pi f t + phi)
struct Sinusoid {
  double A = 2.0, tau = 1.5e-3, f = 800.0, phi = 0.6;
  static double eval(const double* th, double t) {
    return th[0] * std::exp(-t / th[1]) * std::sin(2.0 * std::numbers::pi * th[2] * t + th[3]);
  }
};

struct SinusoidData {
  std::vector<double> t, y;
  double sigma = 0.05;
};

SinusoidData sinusoid_data(std::size_t n, double sigma, std::uint64_t seed) {
  SinusoidData d;
  d.sigma = sigma;
  Noise noise(seed);
  const Sinusoid s;
  const double th[4] = {s.A, s.tau, s.f, s.phi};
  const double dt = 10e-3 / static_cast<double>(n);
  for (std::size_t i = 0; i < n; ++i) {
    const double t = static_cast<double>(i) * dt;
    d.t.push_back(t);
    d.y.push_back(Sinusoid::eval(th, t) + sigma * noise());
  }
  return d;
}

// The deliberately poor start: every parameter x2 or x0.5 of the true value.
fit::Problem sinusoid_problem(const SinusoidData& d) {
  const Sinusoid s;
  fit::Problem p;
  p.parameters = {{"A", 2 * s.A, 0.1, 20.0},
                  {"tau", 0.5 * s.tau, 1e-4, 2e-2},
                  {"f", 2 * s.f, 100.0, 8000.0},
                  {"phi", 0.5 * s.phi, -std::numbers::pi, std::numbers::pi}};
  p.num_residuals = d.t.size();
  p.residuals = [&d](const double* th, double* r) {
    for (std::size_t i = 0; i < d.t.size(); ++i) r[i] = (d.y[i] - Sinusoid::eval(th, d.t[i])) / d.sigma;
    return true;
  };
  p.blocks = {{"y", 0, d.y, {d.sigma}}};
  return p;
}

bool has_warning(const fit::Summary& s, const std::string& text) {
  for (const auto& w : s.warnings)
    if (w.find(text) != std::string::npos) return true;
  return false;
}

}  // namespace

TEST(Sobol, OneDimensionalProjectionsAreStratified) {
  // Points 1 .. 2^m - 1 plus the skipped origin form a (0, m, 1)-net in every coordinate: each
  // interval [k 2^-m, (k+1) 2^-m) holds exactly one of them.
  const int m = 8, count = (1 << m) - 1, dim = 31;
  const auto pts = fit::sobol_points(dim, count);
  for (int d = 0; d < dim; ++d) {
    std::vector<int> hits(1 << m, 0);
    hits[0] = 1;  // the origin
    for (int i = 0; i < count; ++i) ++hits[static_cast<std::size_t>(pts[static_cast<std::size_t>(i * dim + d)] * (1 << m))];
    for (int k = 0; k < (1 << m); ++k) ASSERT_EQ(hits[static_cast<std::size_t>(k)], 1) << "dimension " << d << " interval " << k;
  }
}

TEST(Sobol, FirstTwoDimensionsFormATwoDimensionalNet) {
  // Dimensions 1 and 2 of Sobol's sequence are a (0, m, 2)-net: every elementary box of area 2^-m
  // (2^a by 2^(m-a) cells) holds exactly one of the first 2^m points.
  const int m = 6, count = (1 << m) - 1;
  const auto pts = fit::sobol_points(2, count);
  EXPECT_EQ(pts[0], 0.5);
  EXPECT_EQ(pts[1], 0.5);
  for (int a = 0; a <= m; ++a) {
    std::vector<int> hits(1 << m, 0);
    hits[0] = 1;
    for (int i = 0; i < count; ++i) {
      const int cx = static_cast<int>(pts[static_cast<std::size_t>(2 * i)] * (1 << a));
      const int cy = static_cast<int>(pts[static_cast<std::size_t>(2 * i + 1)] * (1 << (m - a)));
      ++hits[static_cast<std::size_t>(cx * (1 << (m - a)) + cy)];
    }
    for (int h : hits) ASSERT_EQ(h, 1) << "a = " << a;
  }
  EXPECT_THROW(fit::sobol_points(32, 4), std::invalid_argument);
  // A seed shifts the points deterministically.
  EXPECT_EQ(fit::sobol_points(3, 10, 7), fit::sobol_points(3, 10, 7));
  EXPECT_NE(fit::sobol_points(3, 10, 7), fit::sobol_points(3, 10));
}

TEST(Nrmse, MatlabConvention) {
  // y = (1, 2, 3), yhat = (1, 2, 4): ||e|| = 1, ||y - mean|| = sqrt(2) -> 100 (1 - 1/sqrt 2).
  EXPECT_NEAR(fit::nrmse_fit_percent({1, 2, 3}, {1, 2, 4}), 100.0 * (1.0 - 1.0 / std::sqrt(2.0)), 1e-12);
  EXPECT_DOUBLE_EQ(fit::nrmse_fit_percent({1, 2, 3}, {1, 2, 3}), 100.0);
  EXPECT_DOUBLE_EQ(fit::nrmse_fit_percent({1, 2, 3}, {2, 2, 2}), 0.0);  // the mean is 0 %
  EXPECT_THROW(fit::nrmse_fit_percent({1, 1}, {1, 1}), std::invalid_argument);
  EXPECT_THROW(fit::nrmse_fit_percent({1, 2}, {1}), std::invalid_argument);
}

// (a) Damped sinusoid from the poor start: the global stage finds the optimum, the estimates lie
// within 3 standard errors of the truth, and the reported standard errors match the scatter of
// the estimates over 30 noise realisations.
TEST(LeastSquares, DampedSinusoidFromPoorStartWithHonestStandardErrors) {
  const Sinusoid s;
  const double truth[4] = {s.A, s.tau, s.f, s.phi};
  const int runs = 30;
  std::vector<std::vector<double>> est(4), se(4);
  for (int k = 0; k < runs; ++k) {
    const auto d = sinusoid_data(2000, 0.05, 1000 + static_cast<std::uint64_t>(k));
    const auto sum = fit::solve(sinusoid_problem(d));
    ASSERT_EQ(sum.termination, solvers::Termination::converged) << sum.full_report();
    ASSERT_EQ(sum.parameters.size(), 4u);
    for (int j = 0; j < 4; ++j) {
      const auto& e = sum.parameters[static_cast<std::size_t>(j)];
      ASSERT_TRUE(std::isfinite(e.std_error) && e.std_error > 0) << e.name;
      // 3 standard errors: a miss has probability 0.27 % per parameter and run.
      EXPECT_LT(std::abs(e.value - truth[j]), 3.0 * e.std_error) << "run " << k << " " << e.name << "\n" << sum.full_report();
      est[static_cast<std::size_t>(j)].push_back(e.value);
      se[static_cast<std::size_t>(j)].push_back(e.std_error);
    }
    // With the right sigma the reduced chi-square is 1 within its sampling error sqrt(2/(n-p)).
    EXPECT_NEAR(sum.residual_variance, 1.0, 4.0 * std::sqrt(2.0 / 1996.0));
    EXPECT_GT(sum.blocks.at(0).nrmse_pct, 80.0);
    if (k == 0) {
      EXPECT_GT(sum.evaluations.global_samples, 128);
      EXPECT_GT(sum.evaluations.global_local, 0);
      EXPECT_GT(sum.initial_cost, 100.0 * sum.cost);  // the start is far from the optimum
    }
  }
  for (int j = 0; j < 4; ++j) {
    const auto& v = est[static_cast<std::size_t>(j)];
    double mean = 0, sd = 0, mse = 0;
    for (double x : v) mean += x / runs;
    for (double x : v) sd += (x - mean) * (x - mean) / (runs - 1);
    sd = std::sqrt(sd);
    for (double x : se[static_cast<std::size_t>(j)]) mse += x / runs;
    // The sd of 30 samples scatters by about 1/sqrt(2 * 29) = 13 %; +-35 % is 2.7 of that.
    EXPECT_GT(sd, 0.65 * mse) << "parameter " << j;
    EXPECT_LT(sd, 1.35 * mse) << "parameter " << j;
  }
}

// (b) A model linear in its parameters: covariance s^2 (X^T X)^-1 in closed form.
TEST(LeastSquares, LinearModelCovarianceEqualsClosedForm) {
  const std::size_t n = 200;
  Noise noise(42);
  std::vector<double> t(n), y(n), sig(n);
  const double c0 = 0.3, c1 = 2.5, c2 = -1.2;
  for (std::size_t i = 0; i < n; ++i) {
    t[i] = static_cast<double>(i) / (n - 1);
    sig[i] = 0.02 * (1.0 + t[i]);  // per-sample weights
    y[i] = c0 + c1 * t[i] + c2 * t[i] * t[i] + sig[i] * noise();
  }
  fit::Problem p;
  // c1 has positive bounds: optimised in log space; the covariance is still that of theta.
  p.parameters = {{"c0", 0.0, -10, 10}, {"c1", 1.0, 0.01, 100}, {"c2", 0.0, -10, 10}};
  p.num_residuals = n;
  p.residuals = [&](const double* th, double* r) {
    for (std::size_t i = 0; i < n; ++i) r[i] = (y[i] - (th[0] + th[1] * t[i] + th[2] * t[i] * t[i])) / sig[i];
    return true;
  };
  p.blocks = {{"y", 0, y, sig}};
  fit::Options o;
  o.correlated_residuals = false;  // the closed form is the one for independent residuals
  const auto sum = fit::solve(p, o);
  ASSERT_EQ(sum.termination, solvers::Termination::converged) << sum.full_report();
  EXPECT_TRUE(sum.parameters[1].log_scale);
  EXPECT_FALSE(sum.parameters[0].log_scale);

  Eigen::MatrixXd X(n, 3);
  Eigen::VectorXd yw(n);
  for (std::size_t i = 0; i < n; ++i) {
    const auto r = static_cast<Eigen::Index>(i);
    X(r, 0) = 1.0 / sig[i];
    X(r, 1) = t[i] / sig[i];
    X(r, 2) = t[i] * t[i] / sig[i];
    yw(r) = y[i] / sig[i];
  }
  const Eigen::MatrixXd XtX = X.transpose() * X;
  const Eigen::VectorXd beta = XtX.ldlt().solve(X.transpose() * yw);
  const double s2 = (yw - X * beta).squaredNorm() / static_cast<double>(n - 3);
  const Eigen::MatrixXd cov = s2 * XtX.inverse();
  EXPECT_NEAR(sum.residual_variance, s2, 1e-9 * s2);
  for (int i = 0; i < 3; ++i) {
    // The optimum itself: to a millionth of a standard error.
    EXPECT_NEAR(sum.theta[static_cast<std::size_t>(i)], beta(i), 1e-6 * std::sqrt(cov(i, i))) << i;
    for (int j = 0; j < 3; ++j) {
      const double scale = std::sqrt(cov(i, i) * cov(j, j));
      EXPECT_NEAR(sum.covariance(i, j), cov(i, j), 1e-6 * scale) << i << "," << j;
      EXPECT_NEAR(sum.correlation(i, j), cov(i, j) / scale, 1e-6) << i << "," << j;
    }
    EXPECT_NEAR(sum.parameters[static_cast<std::size_t>(i)].std_error, std::sqrt(cov(i, i)), 1e-6 * std::sqrt(cov(i, i)));
  }
  // NRMSE from the weighted residuals and sigma equals the direct computation.
  std::vector<double> yhat(n);
  for (std::size_t i = 0; i < n; ++i) yhat[i] = beta(0) + beta(1) * t[i] + beta(2) * t[i] * t[i];
  EXPECT_NEAR(sum.blocks.at(0).nrmse_pct, fit::nrmse_fit_percent(y, yhat), 1e-6);
}

// (c) y = (a b) t: only the product is identifiable; the warning names both.
TEST(LeastSquares, PerfectlyCorrelatedPairIsNamed) {
  const std::size_t n = 100;
  Noise noise(7);
  std::vector<double> t(n), y(n);
  double sty = 0, stt = 0;
  for (std::size_t i = 0; i < n; ++i) {
    t[i] = 0.01 * static_cast<double>(i + 1);
    y[i] = 6.0 * t[i] + 0.01 * noise();
    sty += t[i] * y[i];
    stt += t[i] * t[i];
  }
  fit::Problem p;
  p.parameters = {{"a", 1.0, 0.1, 10}, {"b", 1.0, 0.1, 10}};
  p.num_residuals = n;
  p.residuals = [&](const double* th, double* r) {
    for (std::size_t i = 0; i < n; ++i) r[i] = (y[i] - th[0] * th[1] * t[i]) / 0.01;
    return true;
  };
  const auto sum = fit::solve(p);
  // The product is the closed-form slope sum(t y) / sum(t^2).
  EXPECT_NEAR(sum.theta[0] * sum.theta[1], sty / stt, 1e-8 * sty / stt);
  EXPECT_TRUE(has_warning(sum, "parameters a and b are correlated")) << sum.full_report();
  EXPECT_TRUE(has_warning(sum, "rank-deficient")) << sum.full_report();
  // Increasing a with b fixed is undone by decreasing b: correlation -1.
  EXPECT_LT(sum.correlation(0, 1), -0.95);
}

// (d) A callback that fails in part of the box: counted, no crash, same optimum.
TEST(LeastSquares, FailingRegionOfTheBoxIsSurvived) {
  const auto d = sinusoid_data(500, 0.05, 5);
  auto clean = sinusoid_problem(d);
  const auto ref = fit::solve(clean);
  auto p = sinusoid_problem(d);
  const auto inner = p.residuals;
  p.residuals = [inner](const double* th, double* r) {
    if (th[2] > 2500.0) return false;   // "unstable" above 2.5 kHz
    if (th[1] > 8e-3) {                 // non-finite output for long time constants
      r[0] = std::numeric_limits<double>::quiet_NaN();
      return true;
    }
    return inner(th, r);
  };
  const auto sum = fit::solve(p);
  EXPECT_EQ(sum.termination, solvers::Termination::converged) << sum.full_report();
  EXPECT_GT(sum.evaluations.failed, 0);
  for (std::size_t j = 0; j < 4; ++j)
    EXPECT_NEAR(sum.theta[j], ref.theta[j], 1e-6 * ref.parameters[j].std_error) << sum.parameters[j].name;
  EXPECT_NEAR(sum.cost, ref.cost, 1e-9 * ref.cost);
}

TEST(LeastSquares, DeterministicBitForBit) {
  const auto d = sinusoid_data(500, 0.05, 9);
  const auto a = fit::solve(sinusoid_problem(d));
  const auto b = fit::solve(sinusoid_problem(d));
  EXPECT_EQ(a.theta, b.theta);
  EXPECT_EQ(a.cost, b.cost);
  EXPECT_EQ(a.parameters, b.parameters);
  EXPECT_EQ(a.evaluations, b.evaluations);
  EXPECT_EQ(a.blocks, b.blocks);
  EXPECT_EQ(a.warnings, b.warnings);
  EXPECT_EQ(a.message, b.message);
  EXPECT_TRUE(a.covariance.cwiseEqual(b.covariance).all());
  EXPECT_EQ(a.residuals, b.residuals);
  // Another seed shifts the global samples; the optimum is the same.
  fit::Options o;
  o.seed = 3;
  const auto c = fit::solve(sinusoid_problem(d), o);
  for (std::size_t j = 0; j < 4; ++j) EXPECT_NEAR(c.theta[j], a.theta[j], 1e-6 * a.parameters[j].std_error);
}

TEST(LeastSquares, ParameterAtBoundIsReported) {
  // y = c t with c = 2, but c <= 1.5 allowed: the estimate sits at the upper bound.
  std::vector<double> t{1, 2, 3, 4, 5};
  fit::Problem p;
  p.parameters = {{"c", 1.0, 0.5, 1.5}, {"d", 0.0, -5, 5}};
  p.num_residuals = t.size();
  p.residuals = [&](const double* th, double* r) {
    for (std::size_t i = 0; i < t.size(); ++i) r[i] = 2.0 * t[i] + 0.1 * std::sin(static_cast<double>(i)) - (th[0] * t[i] + th[1]);
    return true;
  };
  const auto sum = fit::solve(p);
  EXPECT_EQ(sum.theta[0], 1.5);
  EXPECT_TRUE(sum.parameters[0].at_bound);
  EXPECT_FALSE(sum.parameters[1].at_bound);
  EXPECT_TRUE(has_warning(sum, "parameter c = 1.5 is at its upper bound")) << sum.full_report();
}

TEST(LeastSquares, OneParameterHasClosedFormAnswer) {
  // y = c t: c = sum(t y) / sum(t^2), stderr = sqrt(s^2 / sum(t^2)) (unit weights).
  std::vector<double> t, y;
  Noise noise(11);
  double sty = 0, stt = 0;
  for (int i = 1; i <= 50; ++i) {
    t.push_back(0.1 * i);
    y.push_back(3.0 * t.back() + 0.2 * noise());
    sty += t.back() * y.back();
    stt += t.back() * t.back();
  }
  const double c = sty / stt;
  double ssr = 0;
  for (std::size_t i = 0; i < t.size(); ++i) ssr += std::pow(y[i] - c * t[i], 2);
  fit::Problem p;
  p.parameters = {{"c", 1.0, 0.1, 10.0}};
  p.num_residuals = t.size();
  p.residuals = [&](const double* th, double* r) {
    for (std::size_t i = 0; i < t.size(); ++i) r[i] = y[i] - th[0] * t[i];
    return true;
  };
  const auto sum = fit::solve(p);
  const double se = std::sqrt(ssr / 49.0 / stt);
  EXPECT_NEAR(sum.theta[0], c, 1e-6 * se);
  EXPECT_NEAR(sum.parameters[0].std_error, se, 1e-6 * se);
  EXPECT_DOUBLE_EQ(sum.correlation(0, 0), 1.0);
}

TEST(LeastSquares, BadProblemsAndOptionsGiveOneLine) {
  const auto d = sinusoid_data(50, 0.05, 1);
  auto expect_error = [](const fit::Problem& p, const fit::Options& o, const std::string& text) {
    try {
      fit::solve(p, o);
      ADD_FAILURE() << "no error, expected: " << text;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(text), std::string::npos) << e.what();
      EXPECT_EQ(std::string(e.what()).find('\n'), std::string::npos);
    }
  };
  auto p = sinusoid_problem(d);
  p.parameters[2].start = 9000;
  expect_error(p, {}, "start 9000 of parameter f is outside its bounds");
  p = sinusoid_problem(d);
  p.parameters[1].lower = 3e-2;
  expect_error(p, {}, "parameter tau needs finite bounds");
  p = sinusoid_problem(d);
  p.parameters[3].scale = fit::Scale::log;
  expect_error(p, {}, "parameter phi is on a log scale");
  p = sinusoid_problem(d);
  p.parameters[3].name = "A";
  expect_error(p, {}, "parameter A is given twice");
  p = sinusoid_problem(d);
  p.blocks[0].begin = 10;
  expect_error(p, {}, "residual block y");
  p = sinusoid_problem(d);
  fit::Options o;
  o.jacobian_relative_step = 0;
  expect_error(p, o, "jacobian_relative_step");
  o = {};
  o.global_starts = -1;
  expect_error(p, o, "global_starts");
}

TEST(LeastSquares, CallbackExceptionPropagatesUnchanged) {
  const auto d = sinusoid_data(50, 0.05, 1);
  auto p = sinusoid_problem(d);
  int calls = 0;
  p.residuals = [&calls](const double*, double*) -> bool {
    if (++calls > 20) throw std::runtime_error("simulation exploded");
    return false;
  };
  try {
    fit::solve(p);
    ADD_FAILURE() << "no exception";
  } catch (const std::runtime_error& e) {
    EXPECT_STREQ(e.what(), "simulation exploded");
  }
}

// (e) Loading curve: x = V T / k + x0 on the top 10 % of the rising ramp, a hysteretic lower part
// with a smaller slope, and a falling branch on another curve that must be ignored.
namespace {
struct Ramp {
  std::vector<double> v, x;
};
Ramp loading_ramp(double T, double k, double noise_sd, std::uint64_t seed) {
  Ramp r;
  Noise noise(seed);
  const double g = T / k, c = 0.35 * g / 135.0, x0 = -c * 135.0 * 135.0;
  const int up = 20000, down = 10000;
  for (int i = 0; i <= up; ++i) {
    const double v = 150.0 * i / up;
    const double x = v >= 135.0 ? g * v + x0 : g * v + c * ((135.0 - v) * (135.0 - v) - 135.0 * 135.0);
    r.v.push_back(v);
    r.x.push_back(x + noise_sd * noise());
  }
  const double xtop = g * 150.0 + x0;
  for (int i = 1; i <= down; ++i) {
    const double v = 150.0 * (1.0 - static_cast<double>(i) / down);
    r.v.push_back(v);
    r.x.push_back(xtop - 1.6 * g * (150.0 - v) * (1.0 - (150.0 - v) / 400.0) + noise_sd * noise());
  }
  return r;
}
}  // namespace

TEST(LoadingCurve, NoiseFreeSlopeGivesTExactly) {
  const double T = 25.5, k = 90e6;
  const auto r = loading_ramp(T, k, 0.0, 1);
  const auto res = fit::loading_curve(r.v, r.x, k);
  EXPECT_NEAR(res.T_em, T, 1e-9 * T);
  EXPECT_NEAR(res.slope, T / k, 1e-9 * T / k);
  EXPECT_EQ(res.points, 2001u);  // V = 135 .. 150 V of 0 .. 150 V in 20000 steps
  EXPECT_DOUBLE_EQ(res.v_from, 135.0);
  EXPECT_DOUBLE_EQ(res.v_to, 150.0);
  // The whole rising branch would be biased low by the hysteretic part.
  fit::LoadingCurveOptions all;
  all.top_fraction = 1.0;
  EXPECT_LT(fit::loading_curve(r.v, r.x, k, all).T_em, 0.9 * T);
}

TEST(LoadingCurve, NoisyCaptureWithinThreeStandardErrors) {
  const double T = 25.5, k = 90e6, sd = 50e-9;
  for (std::uint64_t seed = 1; seed <= 5; ++seed) {
    const auto r = loading_ramp(T, k, sd, seed);
    fit::LoadingCurveOptions o;
    o.stiffness_std_error = 0.0;
    const auto res = fit::loading_curve(r.v, r.x, k, o);
    EXPECT_LT(std::abs(res.T_em - T), 3.0 * res.T_em_std_error) << seed;
    // Closed form: se(slope) = sd / sqrt(S_vv); S_vv of 2001 uniform steps over 15 V.
    double svv = 0;
    for (int i = 18000; i <= 20000; ++i) svv += std::pow(150.0 * i / 20000 - 142.5, 2);
    EXPECT_NEAR(res.slope_std_error, sd / std::sqrt(svv), 0.1 * sd / std::sqrt(svv)) << seed;
    EXPECT_NEAR(res.residual_rms, sd, 0.1 * sd);
  }
  // The stiffness uncertainty adds in quadrature.
  const auto r = loading_ramp(T, k, sd, 1);
  fit::LoadingCurveOptions o;
  o.stiffness_std_error = 9e6;  // 10 %
  const auto a = fit::loading_curve(r.v, r.x, k);
  const auto b = fit::loading_curve(r.v, r.x, k, o);
  EXPECT_NEAR(b.T_em_std_error, std::hypot(a.T_em_std_error, a.slope * 9e6), 1e-12);
}

TEST(LoadingCurve, BadCapturesGiveOneClearLine) {
  auto expect_error = [](std::vector<double> v, std::vector<double> x, double k, const fit::LoadingCurveOptions& o,
                         const std::string& text) {
    try {
      fit::loading_curve(v, x, k, o);
      ADD_FAILURE() << "no error, expected: " << text;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(text), std::string::npos) << e.what();
    }
  };
  const fit::LoadingCurveOptions def;
  std::vector<double> v, x;
  for (int i = 0; i < 100; ++i) {
    v.push_back(1.5 * i);
    x.push_back(3e-7 * 1.5 * i);
  }
  std::vector<double> falling(v.rbegin(), v.rend());
  expect_error(falling, x, 90e6, def, "the drive voltage does not rise");
  expect_error(std::vector<double>(100, 5.0), x, 90e6, def, "the drive voltage does not rise");
  auto vn = v;
  vn[42] = std::nan("");
  expect_error(vn, x, 90e6, def, "sample 42 is not finite");
  expect_error(v, std::vector<double>(99, 0.0), 90e6, def, "100 voltage and 99 displacement samples");
  fit::LoadingCurveOptions narrow;
  narrow.top_fraction = 0.02;  // 148.5 V .. above: 1 sample
  expect_error(v, x, 90e6, narrow, "at least 5 needed");
  std::vector<double> xneg;
  for (double xi : x) xneg.push_back(-xi);
  expect_error(v, xneg, 90e6, def, "check the sensor polarity");
  expect_error(v, x, 0.0, def, "stiffness k = 0 N/m must be > 0");
  fit::LoadingCurveOptions badf;
  badf.top_fraction = 0.0;
  expect_error(v, x, 90e6, badf, "top_fraction");
}

// Residuals correlated in time: AR(1) noise e_k = phi e_{k-1} + w_k. The mean of n samples has
// the standard error sigma / sqrt(n) * sqrt((1 + phi) / (1 - phi)) (long-run variance of an
// AR(1)); the independent formula is too small by that factor, the default (Newey-West) is not.
TEST(LeastSquares, CorrelatedResidualsWidenTheStandardError) {
  const std::size_t n = 20000;
  const double phi = 0.9, sigma_w = 0.1;
  const double sigma_e = sigma_w / std::sqrt(1 - phi * phi);
  Noise noise(5);
  std::vector<double> y(n);
  double e = 0;
  for (std::size_t k = 0; k < n; ++k) {
    e = phi * e + sigma_w * noise();
    y[k] = 3.0 + e;
  }
  fit::Problem p;
  p.parameters = {{"level", 2.0, 0.0, 10.0}, {"slope", 0.0, -1.0, 1.0}};
  p.num_residuals = n;
  p.residuals = [&](const double* th, double* r) {
    for (std::size_t k = 0; k < n; ++k) r[k] = (y[k] - th[0] - th[1] * (static_cast<double>(k) / n - 0.5)) / sigma_e;
    return true;
  };
  p.blocks = {{"y", 0, y, {sigma_e}}};
  const auto robust = fit::solve(p);
  fit::Options iid;
  iid.correlated_residuals = false;
  const auto plain = fit::solve(p, iid);
  const double expected = sigma_e / std::sqrt(static_cast<double>(n)) * std::sqrt((1 + phi) / (1 - phi));
  // Bartlett-window estimates of a long-run variance carry a few % of sampling error at n = 20000.
  EXPECT_NEAR(robust.parameters[0].std_error, expected, 0.15 * expected);
  EXPECT_NEAR(plain.parameters[0].std_error, expected / std::sqrt((1 + phi) / (1 - phi)), 0.05 * expected);
  EXPECT_GT(robust.blocks[0].correlation_time, 5.0);  // tau = (1 + phi) / (1 - phi) = 19 for the residuals
  EXPECT_EQ(robust.theta, plain.theta);  // only the statistics differ
}

// A reading quantised far more coarsely than its noise sits on one level: its rounding error is
// one unknown number, uniform over a step, not n independent draws. The level's standard error
// is then at least step / sqrt(12), however many samples there are.
TEST(LeastSquares, QuantisedReadingsCarryTheirRoundingError) {
  const std::size_t n = 5000;
  const double step = 0.1;
  std::vector<double> y(n, std::round(1.234 / step) * step);  // 1.2: the true 1.234 rounded
  fit::Problem p;
  p.parameters = {{"level", 1.0, 0.0, 10.0}};
  p.num_residuals = n;
  const double sigma = step / std::sqrt(12.0);
  p.residuals = [&](const double* th, double* r) {
    for (std::size_t k = 0; k < n; ++k) r[k] = (y[k] - th[0]) / sigma;
    return true;
  };
  p.blocks = {{"y", 0, y, {sigma}, step}};
  const auto s = fit::solve(p);
  EXPECT_NEAR(s.theta[0], 1.2, 1e-9);
  EXPECT_NEAR(s.parameters[0].std_error, step / std::sqrt(12.0), 1e-6);
  EXPECT_LT(std::fabs(s.theta[0] - 1.234), 2 * s.parameters[0].std_error);  // the truth is covered
}

// Issue 21, 4: a Gaussian prior on one parameter of a linear model. The optimum is the closed-form
// solution of the least squares augmented by the row (theta_1 - mean) / sigma; the covariance is
// (Cov_data^-1 + e e^T / sigma^2)^-1 with Cov_data = s^2 (X^T X)^-1 of the data alone; the
// data-alone covariance and correlations are kept beside it.
TEST(LeastSquares, GaussianPriorIsTheAugmentedClosedForm) {
  const std::size_t n = 200;
  Noise noise(7);
  std::vector<double> t(n), y(n);
  for (std::size_t i = 0; i < n; ++i) {
    t[i] = static_cast<double>(i) / (n - 1);
    y[i] = 0.3 + 2.5 * t[i] - 1.2 * t[i] * t[i] + 0.02 * noise();
  }
  fit::Problem p;
  p.parameters = {{"c0", 0.0, -10, 10}, {"c1", 1.0, 0.01, 100}, {"c2", 0.0, -10, 10}};
  p.num_residuals = n;
  p.residuals = [&](const double* th, double* r) {
    for (std::size_t i = 0; i < n; ++i) r[i] = (y[i] - (th[0] + th[1] * t[i] + th[2] * t[i] * t[i])) / 0.02;
    return true;
  };
  const double mu = 2.45, sp = 0.01;  // the data alone give c1 +- 0.019
  p.priors = {{1, mu, sp}};
  fit::Options o;
  o.correlated_residuals = false;
  const auto sum = fit::solve(p, o);
  ASSERT_EQ(sum.termination, solvers::Termination::converged) << sum.full_report();
  Eigen::MatrixXd X(n + 1, 3);
  Eigen::VectorXd yw(n + 1);
  for (std::size_t i = 0; i < n; ++i) {
    const auto r = static_cast<Eigen::Index>(i);
    X.row(r) << 1.0 / 0.02, t[i] / 0.02, t[i] * t[i] / 0.02;
    yw(r) = y[i] / 0.02;
  }
  X.row(static_cast<Eigen::Index>(n)) << 0, 1.0 / sp, 0;
  yw(static_cast<Eigen::Index>(n)) = mu / sp;
  const Eigen::VectorXd beta = (X.transpose() * X).ldlt().solve(X.transpose() * yw);
  const Eigen::MatrixXd Xd = X.topRows(static_cast<Eigen::Index>(n));
  const double s2 = (yw.head(static_cast<Eigen::Index>(n)) - Xd * beta).squaredNorm() / static_cast<double>(n - 3);
  const Eigen::MatrixXd cov_data = s2 * (Xd.transpose() * Xd).inverse();
  Eigen::MatrixXd info = cov_data.inverse();
  info(1, 1) += 1.0 / (sp * sp);
  const Eigen::MatrixXd cov = info.inverse();
  EXPECT_NEAR(sum.residual_variance, s2, 1e-9 * s2);
  EXPECT_NEAR(sum.prior_ssr, std::pow((beta(1) - mu) / sp, 2), 1e-6);
  EXPECT_EQ(sum.num_residuals, n);
  EXPECT_EQ(sum.residuals.size(), n);
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(sum.theta[static_cast<std::size_t>(i)], beta(i), 1e-6 * std::sqrt(cov(i, i))) << i;
    EXPECT_NEAR(sum.parameters[static_cast<std::size_t>(i)].std_error, std::sqrt(cov(i, i)), 1e-6 * std::sqrt(cov(i, i))) << i;
    EXPECT_NEAR(sum.parameters[static_cast<std::size_t>(i)].std_error_data, std::sqrt(cov_data(i, i)), 1e-6 * std::sqrt(cov_data(i, i))) << i;
    for (int j = 0; j < 3; ++j) {
      EXPECT_NEAR(sum.covariance(i, j), cov(i, j), 1e-6 * std::sqrt(cov(i, i) * cov(j, j))) << i << "," << j;
      EXPECT_NEAR(sum.correlation_data(i, j), cov_data(i, j) / std::sqrt(cov_data(i, i) * cov_data(j, j)), 1e-6);
    }
  }
  // The prior narrows c1; |r(c1, c2)| drops.
  EXPECT_LT(sum.parameters[1].std_error, 0.7 * sum.parameters[1].std_error_data);
  EXPECT_LT(std::abs(sum.correlation(1, 2)), std::abs(sum.correlation_data(1, 2)));
  // A prior twice on one parameter, or a sigma of 0, is refused in one line.
  p.priors = {{1, mu, sp}, {1, mu, sp}};
  EXPECT_THROW(fit::solve(p, o), std::invalid_argument);
  p.priors = {{1, mu, 0.0}};
  EXPECT_THROW(fit::solve(p, o), std::invalid_argument);
}
}  // namespace fit_cases
