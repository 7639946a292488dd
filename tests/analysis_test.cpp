// piezo-sim analyze on the dissertation's ch. 4 / appendix A scenarios (Tables 4.1, 4.3,
// Fig. A.3), against the independently computed values of the project guide (section 6), and
// consistency with the simulator.
#include <cctype>
#include <cmath>
#include <ostream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "test_support.hpp"

#include "io/config_loader.hpp"
#include "analysis/loop_analysis.hpp"
#include "plant/state_space.hpp"
#include "sim/simulator.hpp"

namespace analysis_cases {  // one namespace per file: the unity build of the test program joins files

using piezo::io::load_config;
using namespace piezo::lti;
using namespace piezo::analysis;
using piezo::plant::actuator_tf;
using piezo::plant::plant_state_space;

namespace {
std::string cfg(const std::string& name) { return std::string(PIEZO_SOURCE_DIR) + "/configs/dissertation/" + name; }
// "table4.3-notch.json" -> "table4_3_notch" (test names allow letters, digits and '_').
std::string test_name(std::string cfg) {
  cfg = cfg.substr(0, cfg.size() - 5);
  for (char& ch : cfg)
    if (!std::isalnum(static_cast<unsigned char>(ch))) ch = '_';
  return cfg;
}
AnalysisResult run(const std::string& name, const std::vector<std::string>& sets = {}) {
  const auto sc = load_config(cfg(name), sets);
  return analyze(sc.scenario, sc.analysis);
}
}  // namespace

// Table 4.1: open-loop normalised G(s), T = 25.5 N/V. Bandwidth within 1 % of the dissertation;
// GM within 0.3 dB, PM within 0.5 deg, frequencies within 2 % of the independent values.
struct T41 {
  const char* cfg;
  double bw, gm, f_gm, pm, f_pm;
};
void PrintTo(const T41& t, std::ostream* os) { *os << t.cfg; }
class Table41 : public ::testing::TestWithParam<T41> {};
TEST_P(Table41, BandwidthAndMargins) {
  const T41 t = GetParam();
  const auto r = run(t.cfg);
  EXPECT_NEAR(r.plant_bandwidth_hz, t.bw, 0.01 * t.bw);
  EXPECT_NEAR(r.margins.gm.value, t.gm, 0.3);
  EXPECT_NEAR(r.margins.gm.freq_hz, t.f_gm, 0.02 * t.f_gm);
  EXPECT_NEAR(r.margins.pm.value, t.pm, 0.5);
  EXPECT_NEAR(r.margins.pm.freq_hz, t.f_pm, 0.02 * t.f_pm);
  EXPECT_TRUE(r.stable);
  EXPECT_EQ(r.margins.gain.size(), 1u);
  EXPECT_EQ(r.margins.phase.size(), 1u);
}
INSTANTIATE_TEST_SUITE_P(Dissertation, Table41,
                         ::testing::Values(T41{"table4.1-415g.json", 2613, 2.95, 2609, 3.32, 2378},
                                           T41{"table4.1-230g.json", 3298, 3.01, 3301, 4.29, 3002},
                                           T41{"table4.1-3g.json", 5173, 3.24, 5219, 7.31, 4703}),
                         [](const auto& i) { return test_name(i.param.cfg); });

TEST(Table41, PlantResonances) {
  // Guide section 2: with m_total 0.8 / 0.5 / 0.2 kg the resonance is ~1690 / 2140 / 3380 Hz.
  const std::pair<const char*, double> cases[] = {
      {"table4.1-415g.json", 1690}, {"table4.1-230g.json", 2140}, {"table4.1-3g.json", 3380}};
  for (const auto& [c, f] : cases) EXPECT_NEAR(run(c).plant_peak.freq_hz, f, 0.01 * f) << c;
}

TEST(Table41, Tem27GivesTheLargerMargins) {
  // Guide section 6: with Table 3.2's T = 27 N/V, GM 3.5 dB and PM 4.1 deg for 415 g. Table 4.1
  // normalises the plant it analyses, so the x -> V map is recomputed for the new T ("auto").
  const auto r = run("table4.1-415g.json", {"actuator.T=27N/V", "chain.mapping.x_max=auto"});
  EXPECT_NEAR(r.margins.gm.value, 3.5, 0.05);
  EXPECT_NEAR(r.margins.pm.value, 4.1, 0.05);
}

// Table 4.3 (Tustin, 50 kHz, 415 g, T = 27): rise within 15 %, over/undershoot within 3 points,
// settling within 20 % of the independent values; margins at the guide's values.
struct T43 {
  const char* cfg;
  double rise, over, under, settle, gm, f_gm, pm, f_pm;
};
void PrintTo(const T43& t, std::ostream* os) { *os << t.cfg; }
class Table43 : public ::testing::TestWithParam<T43> {};
TEST_P(Table43, StepAndMargins) {
  const T43 t = GetParam();
  const auto r = run(t.cfg);
  ASSERT_TRUE(r.stable);
  EXPECT_LT(r.max_pole_radius, 1.0);
  EXPECT_NEAR(r.step.final_value, 1.0, 1e-9);  // integral action
  EXPECT_NEAR(r.step.m.rise, t.rise, 0.15 * t.rise);
  EXPECT_NEAR(r.step.m.overshoot_pct, t.over, 3.0);
  EXPECT_NEAR(r.step.m.undershoot_pct, t.under, 3.0);
  EXPECT_NEAR(r.step.m.settling, t.settle, 0.2 * t.settle);
  // Margins: the guide's independent values to their printed digits.
  EXPECT_NEAR(r.margins.gm.value, t.gm, 0.06);
  EXPECT_NEAR(r.margins.gm.freq_hz, t.f_gm, 0.01 * t.f_gm);
  EXPECT_NEAR(r.margins.pm.value, t.pm, 0.1);
  EXPECT_NEAR(r.margins.pm.freq_hz, t.f_pm, 0.01 * t.f_pm);
}
INSTANTIATE_TEST_SUITE_P(
    Dissertation, Table43,
    ::testing::Values(T43{"table4.3-notch.json", 240e-6, 8, 3.5, 0.9e-3, 14.7, 2484, 61.8, 848},
                      T43{"table4.3-lag.json", 320e-6, 34, 11, 6.1e-3, 3.5, 1601, 43.8, 436},
                      T43{"table4.3-lead.json", 1.36e-3, 5, 6, 10e-3, 2.3, 1739, 91.9, 183},
                      T43{"table4.3-pi.json", 1.92e-3, 1.5, 2, 5.6e-3, 4.06, 1676, 88.6, 161}),
    [](const auto& i) { return test_name(i.param.cfg); });

TEST(Table43, PiMarginsNearTheDissertation) {
  // Dissertation: GM 4.1 dB at 1680 Hz, PM 88 deg at 159 Hz.
  const auto r = run("table4.3-pi.json");
  EXPECT_NEAR(r.margins.gm.value, 4.1, 0.1);
  EXPECT_NEAR(r.margins.gm.freq_hz, 1680, 0.01 * 1680);
  EXPECT_NEAR(r.margins.pm.value, 88.0, 1.0);
  EXPECT_NEAR(r.margins.pm.freq_hz, 159, 0.02 * 159);
}

TEST(Table43, NoControllerSettlesAtHalfWith92PercentOvershoot) {
  const auto r = run("table4.3-none.json");
  ASSERT_TRUE(r.stable);
  EXPECT_NEAR(r.step.final_value, 0.5, 1e-9);  // unity feedback around a DC gain of 1
  EXPECT_NEAR(r.step.m.overshoot_pct, 92.0, 3.0);
}

TEST(Table43, IntegratorOnlyIsUnstable) {
  // Dissertation: GM -30 dB at 1660 Hz, PM -106 deg at 3150 Hz, unstable (Fig. A.4(b)).
  const auto r = run("table4.3-integrator.json");
  EXPECT_FALSE(r.stable);
  EXPECT_GT(r.max_pole_radius, 1.0);
  EXPECT_NEAR(r.margins.gm.value, -30.0, 0.5);
  EXPECT_NEAR(r.margins.gm.freq_hz, 1660, 0.02 * 1660);
  EXPECT_NEAR(r.margins.pm.value, -106.0, 1.0);
  EXPECT_NEAR(r.margins.pm.freq_hz, 3150, 0.02 * 3150);
  EXPECT_FALSE(r.step.bounded);
}

TEST(FigA3, ZohUnityLoopIsUnstableAndTustinStable) {
  const auto z = run("figA.3-zoh.json");
  EXPECT_FALSE(z.stable);
  EXPECT_LT(z.margins.gm.value, 0.0);  // -2.64 dB here (SciPy gives the same); the guide quotes -2.8
  EXPECT_NEAR(z.margins.gm.value, -2.64, 0.05);
  const auto t = run("table4.3-none.json");
  EXPECT_TRUE(t.stable);
  EXPECT_GT(t.margins.gm.value, 0.0);
}

TEST(Analysis, MarginsAgreeWithADenseGridOnEveryDissertationLoop) {
  // An independent check inside the test: sign changes of |L| - 1 and Im L on 400k points,
  // bisected. Every crossing found there must be in the analysis and vice versa.
  for (const char* c : {"table4.3-notch.json", "table4.3-lag.json", "table4.3-lead.json", "table4.3-pi.json",
                        "table4.3-none.json", "table4.3-integrator.json", "figA.3-zoh.json"}) {
    const auto r = run(c);
    const Rational& L = r.loop;
    auto mag = [&](double w) { return std::abs(L.at(w)) - 1.0; };
    auto im = [&](double w) { return L.at(w).imag(); };
    std::vector<double> wg, wp;
    const int n = 400000;
    const double w_lo = 2 * M_PI * 1.0, w_hi = L.nyquist() * (1 - 1e-9);
    double prev_w = w_lo;
    double pm = mag(prev_w), pi = im(prev_w);
    for (int i = 1; i <= n; ++i) {
      const double w = w_lo * std::pow(w_hi / w_lo, double(i) / n);
      const double m = mag(w), q = im(w);
      auto bisect = [&](auto f, double a, double b) {
        for (int k = 0; k < 100; ++k) {
          const double c = 0.5 * (a + b);
          (f(a) * f(c) <= 0 ? b : a) = c;
        }
        return 0.5 * (a + b);
      };
      if (pm * m < 0) wg.push_back(bisect(mag, prev_w, w));
      if (pi * q < 0) {
        const double x = bisect(im, prev_w, w);
        if (L.at(x).real() < 0 && std::abs(L.at(x)) < 1e8) wp.push_back(x);
      }
      prev_w = w, pm = m, pi = q;
    }
    ASSERT_EQ(r.margins.phase.size(), wg.size()) << c;
    ASSERT_EQ(r.margins.gain.size(), wp.size()) << c;
    for (size_t i = 0; i < wg.size(); ++i) EXPECT_NEAR(r.margins.phase[i].freq_hz * 2 * M_PI, wg[i], 1e-7 * wg[i]) << c;
    for (size_t i = 0; i < wp.size(); ++i) EXPECT_NEAR(r.margins.gain[i].freq_hz * 2 * M_PI, wp[i], 1e-7 * wp[i]) << c;
  }
}

TEST(Analysis, ZohStepEqualsTheSimulatorAtEverySample) {
  // One controller object, one plant: the ZOH-discretised analysis must reproduce the simulator
  // (exact propagation, ideal converters) sample for sample. The step of 10 um starts at 1 ms.
  // With a computation delay tau the DAC updates tau after each sample: in the simulator an event
  // inside the interval, in the analysis the modified z-transform of the held plant. Checked at
  // tau = 0, Ts/2 and Ts.
  const std::vector<std::string> sets = {"chain.adc.bits=0", "chain.dac.bits=0", "chain.dac.v_min=-7.5V",
                                         "chain.dac.v_max=7.5V", "simulation.output_dt=20us", "simulation.t_end=9ms"};
  for (const char* c : {"table4.3-notch.json", "table4.3-lag.json"}) {
    std::vector<double> undelayed;
    for (const char* tau : {"0us", "10us", "20us"}) {
      auto more = sets;
      more.push_back(std::string("controller.computation_delay=") + tau);
      const auto cf = load_config(cfg(c), more);
      const auto& sc = cf.scenario;
      AnalysisOptions o = cf.analysis;
      o.loop.method = Method::zoh;
      o.report.step_duration = 8e-3;
      const auto r = analyze(sc, o);
      const auto s = run_config(cf);
      ASSERT_EQ(s.status, piezo::sim::Status::ok) << s.message;
      double worst = 0;
      int n = 0;
      for (size_t i = 0; i < s.trace.size(); ++i) {
        const double k = std::round((s.trace.t[i] - 1e-3) / 20e-6);
        if (k < 0 || k >= r.step.y.size() || std::abs(s.trace.t[i] - 1e-3 - k * 20e-6) > 1e-9) continue;
        worst = std::max(worst, std::abs(s.trace.x[i] / 10e-6 - r.step.y[static_cast<size_t>(k)]));
        ++n;
      }
      EXPECT_GT(n, 390) << c << " " << tau;
      EXPECT_LT(worst, 1e-6) << c << " " << tau;  // 1e-6 of the step, i.e. 10 pm
      // The delay is visible: the step moves by more than 1 % of its size somewhere.
      if (undelayed.empty()) {
        undelayed = r.step.y;
      } else {
        double moved = 0;
        for (size_t k = 0; k < undelayed.size() && k < r.step.y.size(); ++k)
          moved = std::max(moved, std::abs(r.step.y[k] - undelayed[k]));
        EXPECT_GT(moved, 0.01) << c << " " << tau;
      }
    }
  }
}

TEST(Analysis, ComputationDelayOfOneSampleIsDelaySamplesOne) {
  // tau = Ts: the DAC update of sample n lands on sample n+1, i.e. one sample of delay. The
  // simulated trace (exact path) and the analysis' step and margins equal delay_samples: 1.
  const std::vector<std::string> sets = {"chain.adc.bits=0", "chain.dac.bits=0", "chain.dac.v_min=-7.5V",
                                         "chain.dac.v_max=7.5V", "simulation.t_end=9ms", "analysis.discretize=zoh"};
  auto a_sets = sets, b_sets = sets;
  a_sets.push_back("controller.computation_delay=20us");
  b_sets.push_back("controller.delay_samples=1");
  const auto ca = load_config(cfg("table4.3-notch.json"), a_sets);
  const auto cb = load_config(cfg("table4.3-notch.json"), b_sets);
  const auto& a = ca.scenario;
  const auto& b = cb.scenario;
  const auto sa = run_config(ca), sb = run_config(cb);
  ASSERT_EQ(sa.trace.size(), sb.trace.size());
  double worst = 0;
  for (size_t i = 0; i < sa.trace.size(); ++i) worst = std::max(worst, std::abs(sa.trace.x[i] - sb.trace.x[i]));
  EXPECT_LT(worst, 1e-9 * 10e-6);
  const auto ra = analyze(a, ca.analysis), rb = analyze(b, cb.analysis);
  ASSERT_EQ(ra.step.y.size(), rb.step.y.size());
  for (size_t k = 0; k < ra.step.y.size(); ++k) ASSERT_NEAR(ra.step.y[k], rb.step.y[k], 1e-9) << k;
  EXPECT_NEAR(ra.margins.pm.value, rb.margins.pm.value, 1e-6);
  EXPECT_NEAR(ra.margins.gm.value, rb.margins.gm.value, 1e-6);
  EXPECT_NEAR(ra.max_pole_radius, rb.max_pole_radius, 1e-9);
  // Tustin has no exact fractional delay, and the continuous domain none at all: refused.
  AnalysisOptions t = ca.analysis;
  t.loop.method = Method::tustin;
  EXPECT_THROW(analyze(a, t), std::invalid_argument);
  t.loop.domain = Domain::continuous;
  EXPECT_THROW(analyze(a, t), std::invalid_argument);
}

TEST(Analysis, ChainPolesAndDelayCostThePhaseTheyShould) {
  // The ch. 5 chain adds first-order poles (10 kHz sensor, 300 kHz amplifier): at the ~845 Hz
  // crossover they cost atan(f/10k) + atan(f/300k) = 5.0 deg. PSIM's sample of delay costs
  // 360 f Ts = 6.1 deg. (The crossover moves by < 1 %, hence the 0.3 deg tolerance.)
  const auto cf = load_config(std::string(PIEZO_SOURCE_DIR) + "/configs/dissertation/ch5-case2-notch.json");
  const auto& sc = cf.scenario;
  AnalysisOptions bare = cf.analysis;
  bare.loop.chain_dynamics = false;
  const auto chain = analyze(sc, cf.analysis);
  const auto none = analyze(sc, bare);
  ASSERT_TRUE(chain.stable);
  const double fc = none.margins.pm.freq_hz;
  EXPECT_NEAR(none.margins.pm.value - chain.margins.pm.value,
              (std::atan(fc / 10e3) + std::atan(fc / 300e3)) * 180 / M_PI, 0.3);
  auto sc0 = sc;
  sc0.controller = piezo::control::Controller(sc.controller.gain(), sc.controller.sections(), 20e-6);
  const auto nodelay = analyze(sc0, bare);
  EXPECT_NEAR(nodelay.margins.pm.value - none.margins.pm.value, 360.0 * fc * 20e-6, 0.3);
}

TEST(Analysis, ScaledStateSpacePlantIsTheNormalisedEq42) {
  // Without chain dynamics, the plant built in scaled state space must be V_max/x_max G(s) of
  // eq. 4.2 (Table A.1): compare the frequency responses over 10 Hz..100 kHz, and the DC gain 1.
  const auto cf = load_config(cfg("table4.3-notch.json"));
  const auto& sc = cf.scenario;
  const Rational g = to_rational(plant_state_space(sc, false));
  const Rational a = actuator_tf(sc.actuator);
  const double vmax_over_xmax = sc.chain.amp.gain * sc.chain.v_span / sc.chain.x_max;
  EXPECT_NEAR(vmax_over_xmax, 150.0 / 45e-6, 1e-6 * 150.0 / 45e-6);  // 150 V for x_max = T/k 150 V = 45 um
  for (double f = 10; f < 1e5; f *= 1.7) {
    const Complex x = g.at(2 * M_PI * f), y = vmax_over_xmax * a.at(2 * M_PI * f);
    EXPECT_NEAR(std::abs(x - y) / std::abs(y), 0.0, 1e-12) << f << " Hz";
  }
  EXPECT_NEAR(g.dc_gain(), 1.0, 1e-12);
}

TEST(Analysis, ContinuousAnalogueOfTheDigitalLoop) {
  // C(s) = C(z) at z = (1 + s Ts/2)/(1 - s Ts/2) and the Tustin plant are the same loop seen
  // through the same bilinear map, with frequencies warped by w_d = (2/Ts) atan(w_c Ts/2): the
  // margins are identical and the crossover frequencies map onto each other.
  auto cf = load_config(cfg("table4.3-notch.json"));
  auto& sc = cf.scenario;
  AnalysisOptions o = cf.analysis;
  const auto d = analyze(sc, o);
  o.loop.domain = Domain::continuous;
  const auto c = analyze(sc, o);
  ASSERT_TRUE(c.stable);
  EXPECT_NEAR(c.margins.pm.value, d.margins.pm.value, 1e-6);
  EXPECT_NEAR(c.margins.gm.value, d.margins.gm.value, 1e-6);
  const double Ts = 20e-6, wc = 2 * M_PI * c.margins.pm.freq_hz;
  EXPECT_NEAR(2 / Ts * std::atan(wc * Ts / 2), 2 * M_PI * d.margins.pm.freq_hz, 1e-6 * wc);
  // A controller delay has no rational continuous equivalent: refused.
  sc.controller = piezo::control::Controller(sc.controller.gain(), sc.controller.sections(), 20e-6,
                                             piezo::control::Structure::feedback, {}, 1);
  EXPECT_THROW(analyze(sc, o), std::invalid_argument);
}

TEST(Analysis, RootLocusStartsAtTheLoopPoles) {
  auto cf = load_config(cfg("table4.3-none.json"));
  auto& sc = cf.scenario;
  AnalysisOptions o = cf.analysis;
  o.report.root_locus = true;
  o.report.rl_gain_min = 1e-9;
  o.report.rl_points = 3;
  const auto r = analyze(sc, o);
  ASSERT_EQ(r.root_locus.size(), 3u);
  // At k -> 0 the closed-loop poles are the plant's; k = 1 (middle of 1e-9..1e9? no: last) check radius.
  double far = 0;
  for (const auto& p : r.root_locus.front().poles) {
    double best = 1e9;
    for (const auto& q : r.plant_poles) best = std::min(best, std::abs(p - q.v));
    far = std::max(far, best);
  }
  EXPECT_LT(far, 1e-6);
}

TEST(Section43, PoleRadiiUnderParameterDrift) {
  // Ch. 4.3 sensitivity. A --set of a plant value is a drift: the controller's x -> V map stays at
  // the nominal x_max = 45 um (the controller does not know the drift) without being told. Guide section 6 (independent): largest closed-loop pole
  // radius, printed to 3 decimals; the dissertation's text: notch unstable at 150 % m and at
  // 50-75 % k, lag and lead unstable at 150 % m, everything stable for 50-150 % of T and b.
  struct Case {
    const char* cfg;
    const char* set;
    double radius;
  };
  const Case cases[] = {
      {"table4.3-notch.json", "actuator.m=1.2kg", 1.010}, {"table4.3-notch.json", "actuator.m=1.0kg", 1.001},
      {"table4.3-notch.json", "actuator.k=45N/um", 1.030}, {"table4.3-notch.json", "actuator.k=67.5N/um", 1.007},
      {"table4.3-lag.json", "actuator.m=1.2kg", 1.001},    {"table4.3-lag.json", "actuator.k=45N/um", 1.014},
      {"table4.3-lead.json", "actuator.m=1.2kg", 1.001},   {"table4.3-lead.json", "actuator.k=45N/um", 1.006},
  };
  for (const auto& c : cases) {
    const auto r = run(c.cfg, {c.set});
    EXPECT_NEAR(r.max_pole_radius, c.radius, 0.0006) << c.cfg << " " << c.set;
    EXPECT_FALSE(r.stable) << c.cfg << " " << c.set;
  }
  for (const char* cfg : {"table4.3-notch.json", "table4.3-lag.json", "table4.3-lead.json"})
    for (const char* set : {"actuator.T=13.5N/V", "actuator.T=40.5N/V", "actuator.b=275Ns/m", "actuator.b=825Ns/m"}) {
      const auto r = run(cfg, {set});
      EXPECT_TRUE(r.stable) << cfg << " " << set << " radius " << r.max_pole_radius;
    }
}

TEST(Analysis, OpenLoopScenarioIsTheStablePlant) {
  // A feed-forward (open-loop) scenario has no loop: r -> y is C G = z^-1 G_d. It is stable with
  // the plant's poles (plus the delay's pole at z = 0) and a DC gain of 1; the margins are the
  // ones C G would have under unity feedback (Table 4.1's convention), which are negative here.
  const auto cf = load_config(std::string(PIEZO_SOURCE_DIR) + "/configs/dissertation/ch5-case2-open.json");
  const auto& sc = cf.scenario;
  const auto r = analyze(sc, cf.analysis);
  EXPECT_FALSE(r.feedback);
  EXPECT_TRUE(r.stable);
  EXPECT_NEAR(r.step.final_value, 1.0, 1e-9);
  ASSERT_EQ(r.poles.size(), r.plant_poles.size() + 1);
  double worst = 0;
  for (const auto& p : r.plant_poles) {
    double best = 1e9;
    for (const auto& q : r.poles) best = std::min(best, std::abs(p.v - q.v));
    worst = std::max(worst, best);
  }
  EXPECT_LT(worst, 1e-9);
  EXPECT_LT(r.margins.gm.value, 0.0);
}
}  // namespace analysis_cases
