// analysis::LoopEvaluator: the same numbers as analyze() and as the general lti functions on the
// same loop, no allocation after the first call, and the reference-move response equal to the
// co-simulation of the same scenario with an ideal linear chain.
#include <atomic>
#include <cmath>
#include <cstdlib>
#include <new>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "test_support.hpp"

#include "analysis/loop_analysis.hpp"
#include "analysis/loop_evaluator.hpp"
#include "io/config_loader.hpp"
#include "sim/simulator.hpp"

// Every heap allocation in this test binary is counted (the zero-allocation test reads it). GCC
// cannot see that the replaced new and delete pair malloc with free, hence the pragma.
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"
namespace {
std::atomic<long> g_allocations{0};
}
void* operator new(std::size_t n) {
  ++g_allocations;
  if (void* p = std::malloc(n == 0 ? 1 : n)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t n) { return operator new(n); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }

using piezo::Scenario;
using piezo::io::load_config;
using namespace piezo::analysis;

namespace {
std::string cfg(const std::string& name) { return std::string(PIEZO_SOURCE_DIR) + "/configs/dissertation/" + name; }

// Relative difference with an absolute floor for values near zero; equal infinities and NaNs
// count as equal.
void expect_same(double a, double b, const std::string& what, double rel = 1e-9) {
  if (std::isnan(a) || std::isnan(b)) {
    EXPECT_TRUE(std::isnan(a) && std::isnan(b)) << what << ": " << a << " vs " << b;
    return;
  }
  if (std::isinf(a) || std::isinf(b)) {
    EXPECT_EQ(a, b) << what;
    return;
  }
  EXPECT_LE(std::abs(a - b), rel * std::max({std::abs(a), std::abs(b), 1e-300})) << what << ": " << a << " vs " << b;
}

void expect_same_metrics(const piezo::metrics::MoveMetrics& a, const piezo::metrics::MoveMetrics& b, const std::string& what) {
  expect_same(a.rise, b.rise, what + " rise");
  expect_same(a.t_sw, b.t_sw, what + " t_sw");
  expect_same(a.overshoot_pct, b.overshoot_pct, what + " overshoot");
  expect_same(a.undershoot_pct, b.undershoot_pct, what + " undershoot");
  expect_same(a.settling, b.settling, what + " settling");
  expect_same(a.t_peak, b.t_peak, what + " t_peak");
}

// The evaluator's summary against analyze() on the same scenario, and against the general lti
// functions applied to the loop built independently from Controller::transfer_function().
void check_against_analyze(const Scenario& sc, const AnalysisOptions& o, const std::string& what) {
  const AnalysisResult r = analyze(sc, o);
  LoopEvaluator ev(sc, o.loop, o.report);
  const LoopSummary& s = ev.evaluate(sc.controller);

  // The loop itself: C(z) from the controller object times G_d(z), by lti::series.
  const auto tf = sc.controller.transfer_function();
  piezo::lti::Rational c;
  c.num = tf.num;
  c.den = tf.den;
  c.Ts = tf.Ts;
  if (o.loop.domain == piezo::lti::Domain::discrete) {
    const piezo::lti::Rational L = piezo::lti::series(c, ev.plant());
    const auto l = ev.loop();
    ASSERT_EQ(l.num.size(), piezo::lti::poly_trim(L.num).size()) << what;
    ASSERT_EQ(l.den.size(), L.den.size()) << what;
    for (std::size_t i = 0; i < l.den.size(); ++i) expect_same(l.den[i], L.den[i], what + " loop den", 1e-14);
  }

  EXPECT_EQ(s.stable, r.stable) << what;
  EXPECT_EQ(s.feedback, r.feedback) << what;
  expect_same(s.max_pole_radius, r.max_pole_radius, what + " max |z|");
  double radius = 0.0;  // from analyze's full pole list
  for (const auto& p : r.poles) radius = std::max(radius, std::abs(p.v));
  if (o.loop.domain == piezo::lti::Domain::discrete) expect_same(s.max_pole_radius, radius, what + " max |z| of the list");
  ASSERT_GE(r.dominant, 0) << what;
  expect_same(s.dominant.wn_hz, r.poles[static_cast<std::size_t>(r.dominant)].wn_hz, what + " dominant wn");
  expect_same(s.dominant.zeta, r.poles[static_cast<std::size_t>(r.dominant)].zeta, what + " dominant zeta");

  const auto m = piezo::lti::all_margins(r.loop);
  expect_same(s.gm.value, m.gm.value, what + " GM");
  expect_same(s.gm.freq_hz, m.gm.freq_hz, what + " GM freq");
  expect_same(s.pm.value, m.pm.value, what + " PM");
  expect_same(s.pm.freq_hz, m.pm.freq_hz, what + " PM freq");
  expect_same(s.dm.value, m.dm.value, what + " DM");
  expect_same(s.gm.value, r.margins.gm.value, what + " GM of analyze");
  expect_same(s.pm.value, r.margins.pm.value, what + " PM of analyze");

  if (r.stable) {
    expect_same(s.bandwidth_hz, piezo::lti::bandwidth(r.closed) / (2 * M_PI), what + " bandwidth");
    expect_same(s.bandwidth_hz, r.bandwidth_hz, what + " bandwidth of analyze");
    if (r.feedback) {
      const auto ms = piezo::lti::peak_gain(r.sens);
      expect_same(s.sensitivity_peak.value, ms.value, what + " Ms");
      // The frequency of a flat maximum: the evaluator's grid refinement and the eigenvalues of
      // P'Q - PQ' locate it within ~2e-6 of each other (the values agree to 1e-9).
      expect_same(s.sensitivity_peak.freq_hz, ms.freq_hz, what + " Ms freq", 1e-5);
    }
  }
  const piezo::lti::DiskMargin dm = piezo::lti::disk_margin(r.loop, o.report.disk_skew);
  expect_same(s.disk_margin.alpha, dm.alpha, what + " disk margin");
  expect_same(s.disk_margin.w_rad_s, dm.w_rad_s, what + " disk margin freq", 1e-5);
  expect_same(s.disk_margin.pm_deg, r.disk_margin.pm_deg, what + " disk PM of analyze");
  const StepResult st = step_response(r.closed, o.report.step_duration, r.settling_band);
  expect_same(s.final_value, st.final_value, what + " final value");
  EXPECT_EQ(s.step_bounded, st.bounded && r.stable) << what;
  if (s.step_bounded) expect_same_metrics(s.step, st.m, what + " step");
  expect_same_metrics(s.step, r.step.m, what + " step of analyze");
  EXPECT_EQ(s.has_move, r.has_move) << what;
  if (s.has_move) expect_same_metrics(s.move, r.move.m, what + " move of analyze");
}
}  // namespace

TEST(LoopEvaluator, SameNumbersAsAnalyzeOnTheDissertationLoops) {
  for (const char* c : {"table4.3-notch.json", "table4.3-lag.json", "table4.3-lead.json", "table4.3-pi.json",
                        "table4.3-none.json", "table4.3-integrator.json", "figA.3-zoh.json", "table4.1-415g.json",
                        "ch5-case2-notch.json", "ch5-case2-lag.json", "ch5-case2-open.json"}) {
    const auto cf = load_config(cfg(c));
  const Scenario& sc = cf.scenario;
    check_against_analyze(sc, cf.analysis, c);
    AnalysisOptions zoh = cf.analysis;
    zoh.loop.method = piezo::lti::Method::zoh;
    check_against_analyze(sc, zoh, std::string(c) + " zoh");
  }
  // The continuous analogue too (no controller delay there).
  const auto cf = load_config(cfg("table4.3-notch.json"));
  const Scenario& sc = cf.scenario;
  AnalysisOptions o = cf.analysis;
  o.loop.domain = piezo::lti::Domain::continuous;
  check_against_analyze(sc, o, "notch continuous");
}

TEST(LoopEvaluator, Section43RadiiUnderDriftOnTheScenarioStruct) {
  // Section 4.3, docs/reproduction.md (4 decimals): m and k changed on the Scenario itself, so the
  // controller's x -> V map (chain.x_max, fixed at load) stays at its nominal 45 um.
  struct Case {
    const char* cfg;
    double m, k, radius;
  };
  const Case cases[] = {
      {"table4.3-notch.json", 1.2, 90e6, 1.0103}, {"table4.3-notch.json", 1.0, 90e6, 1.0007},
      {"table4.3-notch.json", 0.8, 45e6, 1.0304}, {"table4.3-notch.json", 0.8, 67.5e6, 1.0074},
      {"table4.3-lag.json", 1.2, 90e6, 1.0005},   {"table4.3-lag.json", 0.8, 45e6, 1.0145},
      {"table4.3-lead.json", 1.2, 90e6, 1.0012},  {"table4.3-lead.json", 0.8, 45e6, 1.0058},
  };
  for (const auto& c : cases) {
    auto cf = load_config(cfg(c.cfg));
    Scenario& sc = cf.scenario;
    ASSERT_NEAR(sc.chain.x_max, 45e-6, 1e-12);
    ASSERT_NEAR(sc.actuator.m, 0.8, 1e-12);
    ASSERT_NEAR(sc.actuator.k, 90e6, 1e-3);
    sc.actuator.m = c.m;
    sc.actuator.k = c.k;
    const std::string what = std::string(c.cfg) + " m " + std::to_string(c.m) + " k " + std::to_string(c.k);
    LoopEvaluator ev(sc, cf.analysis.loop, cf.analysis.report);
    const LoopSummary& s = ev.evaluate(sc.controller);
    EXPECT_NEAR(s.max_pole_radius, c.radius, 5e-5) << what;
    EXPECT_FALSE(s.stable) << what;
    check_against_analyze(sc, cf.analysis, what);
    // A stable variant too: 150 % b keeps every filter stable.
    sc.actuator.b *= 1.5;
    sc.actuator.m = 0.8;
    sc.actuator.k = 90e6;
    check_against_analyze(sc, cf.analysis, what + " b 150 %");
  }
}

TEST(LoopEvaluator, NoAllocationAfterTheFirstCall) {
  const auto cf = load_config(cfg("table4.3-notch.json"));
  const Scenario& sc = cf.scenario;
  LoopEvaluator ev(sc, cf.analysis.loop, cf.analysis.report);
  // Candidate controllers a tuner would try: gain and notch poles changed (same structure).
  std::vector<piezo::control::Controller> cands;
  for (int i = 0; i < 4; ++i) {
    auto sections = sc.controller.sections();
    sections[1].a[1] -= 0.01 * i;
    cands.emplace_back(sc.controller.gain() * (1.0 + 0.1 * i), sections, sc.controller.sample_time());
  }
  ev.evaluate(cands[0]);
  const long before = g_allocations.load();
  double sum = 0.0;
  for (int i = 0; i < 100; ++i) sum += ev.evaluate(cands[static_cast<std::size_t>(i) % cands.size()]).pm.value;
  const long after = g_allocations.load();
  EXPECT_EQ(after - before, 0);
  EXPECT_TRUE(std::isfinite(sum));
  // The counter does count: a full analysis allocates.
  const long a0 = g_allocations.load();
  (void)analyze(sc, cf.analysis);
  EXPECT_GT(g_allocations.load() - a0, 10);
}

TEST(LoopEvaluator, CoefficientOverloadEqualsTheControllerOne) {
  const auto cf = load_config(cfg("table4.3-lag.json"));
  const Scenario& sc = cf.scenario;
  LoopEvaluator ev(sc, cf.analysis.loop, cf.analysis.report);
  const LoopSummary a = ev.evaluate(sc.controller);
  const auto tf = sc.controller.transfer_function();
  const LoopSummary& b = ev.evaluate(tf.num, tf.den);
  EXPECT_EQ(a.pm.value, b.pm.value);
  EXPECT_EQ(a.gm.value, b.gm.value);
  EXPECT_EQ(a.max_pole_radius, b.max_pole_radius);
  EXPECT_EQ(a.step.rise, b.step.rise);
  EXPECT_EQ(a.move.t_sw, b.move.t_sw);
}

TEST(LoopEvaluator, RefusesWhatItCannotEvaluate) {
  const auto cf = load_config(cfg("table4.3-notch.json"));
  const Scenario& sc = cf.scenario;
  LoopEvaluator ev(sc, cf.analysis.loop, cf.analysis.report);
  // Another sample time than the plant was discretised at.
  const piezo::control::Controller other(0.3, sc.controller.sections(), 10e-6);
  EXPECT_THROW(ev.evaluate(other), std::invalid_argument);
  // A loop above kMaxOrder: eight notch sections (degree 16) on a third-order plant.
  std::vector<piezo::control::Section> many(8, sc.controller.sections()[1]);
  const piezo::control::Controller big(0.3, many, sc.controller.sample_time());
  try {
    ev.evaluate(big);
    ADD_FAILURE() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("exceeds the loop evaluator's 16"), std::string::npos) << e.what();
  }
  // Improper C(z).
  const std::vector<double> num{1.0, 0.0, 0.0}, den{1.0, -1.0};
  EXPECT_THROW(ev.evaluate(num, den), std::invalid_argument);
}

TEST(LoopEvaluator, ReferenceMoveEqualsTheCoSimulationAtEverySample) {
  // Ch. 5 case 2 (trapezoid 0 -> 44 -> 4 um, t_tail 150 us, one sample of controller delay, 300 kHz
  // amplifier pole) with an ideal linear chain: no quantisation, no DAC, amplifier or current
  // limits, an ideal sensor, the exact integrator, output at the controller samples. The linear
  // response of the ZOH loop to the sampled tail ramp must be the co-simulated travel at every
  // sample of the window, to 1e-6 of the stroke.
  for (const char* c : {"ch5-case2-notch.json", "ch5-case2-lag.json", "ch5-case2-open.json"}) {
    const auto cf = load_config(
        cfg(c), {"chain.adc.bits=0", "chain.dac.bits=0", "chain.dac.v_min=-7.5V", "chain.dac.v_max=7.5V",
                 "chain.amplifier.v_out_min=-2000V", "chain.amplifier.v_out_max=2000V",
                 "chain.amplifier.i_source_max=0A", "chain.amplifier.i_sink_max=0A", "chain.sensor.bandwidth=0Hz",
                 "reference.t_hold=30ms", "simulation.integrator=exact", "simulation.output_dt=20us",
                 "simulation.t_end=50ms"});
  const Scenario& sc = cf.scenario;
    AnalysisOptions o = cf.analysis;
    o.loop.method = piezo::lti::Method::zoh;
    LoopEvaluator ev(sc, o.loop, o.report);
    const LoopSummary& s = ev.evaluate(sc.controller);
    ASSERT_TRUE(s.has_move) << c;
    ASSERT_TRUE(s.move_bounded) << c;
    const auto& mv = ev.reference_move();
    EXPECT_NEAR(mv.t_start, 40e-3, 1e-12) << c;  // t_lead + t_hold
    EXPECT_NEAR(mv.x_start, 44e-6, 1e-15) << c;
    EXPECT_NEAR(mv.x_end, 4e-6, 1e-15) << c;

    const auto r = run_config(cf);
    ASSERT_EQ(r.status, piezo::sim::Status::ok) << r.message;
    const double stroke = std::abs(mv.x_end - mv.x_start);
    const auto t = ev.move_t();
    const auto y = ev.move_y();
    double worst = 0.0;
    std::size_t compared = 0;
    for (std::size_t i = 0; i < r.trace.size(); ++i) {
      const double k = std::round((r.trace.t[i] - t[0]) / 20e-6);
      if (k < 0 || k >= static_cast<double>(t.size()) || std::abs(r.trace.t[i] - t[0] - k * 20e-6) > 1e-9) continue;
      worst = std::max(worst, std::abs(r.trace.x_travel[i] - y[static_cast<std::size_t>(k)]));
      ++compared;
    }
    EXPECT_EQ(compared, t.size()) << c;  // 10 ms window, 501 samples, all inside the run
    EXPECT_LT(worst, 1e-6 * stroke) << c;

    // The metrics of the move: the co-simulation's (same samples, its window runs to t_end).
    ASSERT_FALSE(r.metrics.empty());
    const auto& cm = r.metrics.back();
    EXPECT_NEAR(s.move.t_sw, cm.t_sw, 1e-9) << c;
    EXPECT_NEAR(s.move.rise, cm.rise, 1e-9) << c;
    EXPECT_NEAR(s.move.overshoot_pct, cm.overshoot_pct, 1e-3) << c;
    EXPECT_NEAR(s.move.undershoot_pct, cm.undershoot_pct, 1e-3) << c;
  }
}

namespace {
// Brute force on n points of the frequency axis (log-spaced from 1e-3 Hz to just below Nyquist,
// plus DC and Nyquist): max |H| refined by golden section around the best point, and the first
// crossing of |H| = level by bisection. Independent of lti's crossing polynomials.
struct Dense {
  double peak = -1.0, peak_w = NAN;
};
Dense dense_peak(const piezo::lti::Rational& H, int n = 200000) {
  const double w_lo = 2 * M_PI * 1e-3, w_hi = H.nyquist() * (1 - 1e-12);
  auto mag = [&](double w) { return std::abs(H.at(w)); };
  auto at = [&](int i) { return w_lo * std::pow(w_hi / w_lo, double(i) / n); };
  Dense d;
  int best = 0;
  for (int i = 0; i <= n; ++i) {
    const double m = mag(at(i));
    if (m > d.peak) d = {m, at(i)}, best = i;
  }
  double a = at(std::max(best - 1, 0)), b = at(std::min(best + 1, n));
  const double g = (std::sqrt(5.0) - 1) / 2;
  for (int k = 0; k < 200 && b - a > 1e-15 * b; ++k) {
    const double c = b - g * (b - a), e = a + g * (b - a);
    (mag(c) > mag(e) ? b : a) = mag(c) > mag(e) ? e : c;
  }
  const double w = 0.5 * (a + b);
  if (mag(w) > d.peak) d = {mag(w), w};
  for (double w_end : {0.0, H.nyquist()})
    if (mag(w_end) > d.peak) d = {mag(w_end), w_end};
  return d;
}
double dense_first_crossing(const piezo::lti::Rational& H, double level, int n = 200000) {
  const double w_lo = 2 * M_PI * 1e-3, w_hi = H.nyquist() * (1 - 1e-12);
  auto f = [&](double w) { return std::abs(H.at(w)) - level; };
  double pw = w_lo, pf = f(pw);
  for (int i = 1; i <= n; ++i) {
    const double w = w_lo * std::pow(w_hi / w_lo, double(i) / n), fw = f(w);
    if (pf * fw < 0) {
      double a = pw, b = w;
      for (int k = 0; k < 200 && b - a > 1e-15 * b; ++k) {
        const double c = 0.5 * (a + b);
        (f(a) * f(c) <= 0 ? b : a) = c;
      }
      return 0.5 * (a + b);
    }
    pw = w, pf = fw;
  }
  return NAN;
}
// The nearest gain and phase margins from sign changes of Im L and |L| - 1 on the same grid.
std::pair<double, double> dense_margins(const piezo::lti::Rational& L, int n = 200000) {
  const double w_lo = 2 * M_PI * 1e-3, w_hi = L.nyquist() * (1 - 1e-12);
  auto mag = [&](double w) { return std::abs(L.at(w)) - 1.0; };
  auto im = [&](double w) { return L.at(w).imag(); };
  auto bisect = [](auto f, double a, double b) {
    for (int k = 0; k < 200 && b - a > 1e-15 * b; ++k) {
      const double c = 0.5 * (a + b);
      (f(a) * f(c) <= 0 ? b : a) = c;
    }
    return 0.5 * (a + b);
  };
  double gm = HUGE_VAL, pm = HUGE_VAL;
  double pw = w_lo, pmag = mag(pw), pim = im(pw);
  for (int i = 1; i <= n; ++i) {
    const double w = w_lo * std::pow(w_hi / w_lo, double(i) / n), m = mag(w), q = im(w);
    if (pmag * m < 0) {
      const double x = bisect(mag, pw, w);
      const double v = std::remainder(180.0 + std::arg(L.at(x)) * 180 / M_PI, 360.0);
      if (std::abs(v) < std::abs(pm)) pm = v;
    }
    if (pim * q < 0) {
      const double x = bisect(im, pw, w);
      const Complex v = L.at(x);
      if (v.real() < 0 && std::abs(20 * std::log10(std::abs(v))) <= 150) {
        const double g = -20 * std::log10(std::abs(v));
        if (std::abs(g) < std::abs(gm)) gm = g;
      }
    }
    pw = w, pmag = m, pim = q;
  }
  return {gm, pm};
}
}  // namespace

TEST(LoopEvaluator, MsBandwidthAndMarginsAgreeWithADenseGrid) {
  // Ms from the refined grid (lti::peak_gain_grid), bandwidth and margins against 200 000-point
  // brute force, to 1e-6 relative: PI, PI + notch, PI + lag, PI + lead, and drifted plants
  // (m x 1.5, k x 0.5; b x 1.5 keeps them stable, the unstable ones check S directly).
  struct Case {
    const char* cfg;
    double m, k, b;
  };
  const Case cases[] = {{"table4.3-pi.json", 1, 1, 1},    {"table4.3-notch.json", 1, 1, 1},
                        {"table4.3-lag.json", 1, 1, 1},   {"table4.3-lead.json", 1, 1, 1},
                        {"table4.3-notch.json", 1.5, 1, 1}, {"table4.3-notch.json", 1, 0.5, 1},
                        {"table4.3-notch.json", 1.5, 1, 1.5}, {"table4.3-notch.json", 1, 0.5, 1.5},
                        {"table4.3-lead.json", 1.5, 1, 1.5},  {"table4.3-pi.json", 1, 0.5, 1},
                        {"ch5-case2-notch.json", 1, 1, 1}};
  int stable_count = 0;
  for (const auto& c : cases) {
    auto cf = load_config(cfg(c.cfg));
    Scenario& sc = cf.scenario;
    sc.actuator.m *= c.m;
    sc.actuator.k *= c.k;
    sc.actuator.b *= c.b;
    const std::string what = std::string(c.cfg) + " m x" + std::to_string(c.m) + " k x" + std::to_string(c.k) +
                             " b x" + std::to_string(c.b);
    LoopEvaluator ev(sc, cf.analysis.loop, cf.analysis.report);
    const LoopSummary& s = ev.evaluate(sc.controller);
    const piezo::lti::Rational L = piezo::lti::to_rational(ev.loop()), T = piezo::lti::to_rational(ev.closed()),
                               S = piezo::lti::to_rational(ev.sensitivity());
    const auto [gm, pm] = dense_margins(L);
    expect_same(s.gm.value, gm, what + " GM", 1e-6);
    expect_same(s.pm.value, pm, what + " PM", 1e-6);
    // Ms of S itself with its poles and zeros as features, stable or not.
    std::vector<piezo::lti::Complex> f;
    for (const auto& z : piezo::lti::poly_roots_z(S.den)) f.push_back((z - 1.0) / (z + 1.0));
    for (const auto& z : piezo::lti::poly_roots_z(S.num)) f.push_back((z - 1.0) / (z + 1.0));
    const Dense ds = dense_peak(S);
    const auto grid = piezo::lti::peak_gain_grid(S, f);
    expect_same(grid.value, ds.peak, what + " Ms of S", 1e-6);
    expect_same(grid.freq_hz * 2 * M_PI, ds.peak_w, what + " Ms freq of S", 1e-3);  // flat at the peak
    // peak_gain's unpolished eigenvalues of P'Q - PQ' land up to ~2e-6 below the peak here.
    expect_same(grid.value, piezo::lti::peak_gain(S).value, what + " Ms of S, all roots", 1e-5);
    if (!s.stable) continue;
    ++stable_count;
    expect_same(s.sensitivity_peak.value, ds.peak, what + " Ms", 1e-6);
    // The balanced disk margin: 1 / max |S - 1/2| = 1 / max |(S - T)/2|, on the same dense grid.
    const piezo::lti::Rational H = piezo::lti::to_rational(piezo::lti::RationalView(
        piezo::lti::poly_axpby(0.5, S.num, -0.5, L.num), S.den, S.domain, S.Ts, S.w0));
    expect_same(s.disk_margin.alpha, 1.0 / dense_peak(H).peak, what + " disk margin", 1e-6);
    const double bw = dense_first_crossing(T, std::abs(T.dc_gain()) * std::pow(10.0, -3.0 / 20.0));
    expect_same(s.bandwidth_hz * 2 * M_PI, bw, what + " bandwidth", 1e-6);
  }
  EXPECT_GE(stable_count, 6);
}
