// The peers' published margin test cases run through piezo-sim analyze's generic linear plant
// (config key "plant"): each scenario is a JSON document loaded by the config loader and analysed
// by analysis::analyze, as the command line does. Every expected value names its source:
//  - python-control, control/tests/margin_test.py (fixtures tsys, test_stability_margins_discrete,
//    test_siso_disk_margin; its stability_margins returns gm (ratio), pm, sm, wpc, wgc, wms [rad/s]);
//  - MATLAB Control System Toolbox, allmargin documentation example (L = 25/(s^3+10s^2+10s+10));
//  - Octave control package, margin.m built-in tests.
// Where a peer is wrong or loose, the test says so and checks the independent computation.
#include <cmath>
#include <complex>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "analysis/loop_analysis.hpp"
#include "io/config_loader.hpp"
#include "lti/discretize.hpp"
#include "lti/disk_margin.hpp"
#include "lti/expression.hpp"
#include "lti/margins.hpp"
#include "sweep/plan.hpp"

namespace margin_suite_cases {  // one namespace per file: the unity build of the test program joins files

using nlohmann::json;
using namespace piezo;

namespace {
constexpr double kRad = 2.0 * M_PI;  // [rad/s] per Hz

analysis::AnalysisResult analyse(const json& doc) {
  const Config cfg = io::config_from_json(doc, ".", "suite.json");
  return analysis::analyze(cfg.scenario, cfg.analysis);
}

json unity(json plant, json analysis = {{"domain", "continuous"}}) {
  return {{"plant", std::move(plant)}, {"controller", {{"type", "feedback"}, {"tf", "1"}}}, {"analysis", std::move(analysis)}};
}

// python-control's stated values have 4 decimals and its test compares them with atol 1.5e-2;
// some are off by ~1e-4 from the crossing itself (97.5941 for 97.59398, -157.7844 for -157.78448,
// 147.0743 for 147.07425, 134.7359 for 134.73257), so they are checked to kPeer and every phase
// margin is checked to 1e-9 on L itself (expect_phase_crossing).
constexpr double kPeer = 5e-3;

// |L| = 1 at the crossing and the phase margin is 180 deg + arg L there (wrapped to (-180, 180]).
void expect_phase_crossing(const lti::Rational& L, const lti::MarginPoint& m) {
  const lti::Complex l = L.at(m.freq_hz * kRad);
  EXPECT_NEAR(std::abs(l), 1.0, 1e-12);
  double pm = 180.0 + std::arg(l) * 180.0 / M_PI;
  if (pm > 180.0) pm -= 360.0;
  EXPECT_NEAR(m.value, pm, 1e-9);
}

double ratio(double db) { return std::pow(10.0, db / 20.0); }
double modulus_margin(const analysis::AnalysisResult& r) { return 1.0 / r.sensitivity_peak.value; }

// |1 + L(jw)| minimised on a dense grid with golden-section refinement: the stability margin
// computed without any lti code.
std::pair<double, double> dense_stability_margin(const lti::Rational& L, double w_lo, double w_hi) {
  auto f = [&](double w) {
    const std::complex<double> x = L.domain == lti::Domain::discrete ? std::polar(1.0, w * L.Ts) : std::complex<double>(0.0, w / L.w0);
    std::complex<double> n = 0.0, d = 0.0;
    for (double c : L.num) n = n * x + c;
    for (double c : L.den) d = d * x + c;
    return std::abs(1.0 + n / d);
  };
  const int N = 200000;
  double best = HUGE_VAL, wb = w_lo;
  for (int i = 0; i <= N; ++i) {
    const double w = w_lo * std::pow(w_hi / w_lo, double(i) / N);
    if (f(w) < best) best = f(w), wb = w;
  }
  double a = wb / std::pow(w_hi / w_lo, 1.0 / N), b = wb * std::pow(w_hi / w_lo, 1.0 / N);
  const double g = 0.5 * (std::sqrt(5.0) - 1.0);
  for (int it = 0; it < 200; ++it) {
    const double c = b - g * (b - a), e = a + g * (b - a);
    (f(c) < f(e) ? b : a) = f(c) < f(e) ? e : c;
  }
  return {std::min(best, f(0.5 * (a + b))), 0.5 * (a + b)};
}
}  // namespace

// python-control tsys: TransferFunction([1], [1, 2, 3, 4]) -> (2., inf, 0.4170, 1.7321, nan,
// 1.6620); returnall: gm [2.], sm local minima [1.2500, 0.4170] at [0.1690, 1.6620]. The issue's
// criterion: GM 2.0 (6.02 dB) at 1.7321 rad/s, stability margin 0.417 at 1.662 rad/s.
TEST(MarginSuite, PythonControlThirdOrderTf) {
  const auto r = analyse(unity({{"type", "tf"}, {"num", {1}}, {"den", {1, 2, 3, 4}}}));
  ASSERT_EQ(r.margins.gain.size(), 1u);
  EXPECT_NEAR(ratio(r.margins.gm.value), 2.0, 1e-9);  // exact: L(j sqrt 3) = -1/2
  EXPECT_NEAR(r.margins.gm.freq_hz * kRad, std::sqrt(3.0), 1e-9);
  EXPECT_TRUE(r.margins.phase.empty());  // |L| < 1 everywhere: PM inf
  EXPECT_TRUE(std::isinf(r.margins.pm.value));
  EXPECT_NEAR(modulus_margin(r), 0.4170, 5e-5);
  EXPECT_NEAR(r.sensitivity_peak.freq_hz * kRad, 1.6620, 5e-5);
  const auto [sm, wsm] = dense_stability_margin(r.loop, 1e-3, 1e3);
  EXPECT_NEAR(modulus_margin(r), sm, 1e-9);
  EXPECT_NEAR(r.sensitivity_peak.freq_hz * kRad, wsm, 1e-5);
  EXPECT_TRUE(r.stable);
  // The S-based disk margin (skew +1) is the stability margin (python-control test_siso_disk_margin
  // checks the same identity).
  EXPECT_NEAR(lti::disk_margin(r.loop, 1.0).alpha, modulus_margin(r), 1e-9);
}

// python-control tsys: the same plant as zpk, ss and expr give the same margins.
TEST(MarginSuite, ThePlantFormsAgree) {
  const double gm_ref = 20.0 * std::log10(2.0);
  // 1/(s^3 + 2 s^2 + 3 s + 4): one real pole and a complex pair, from the expression's roots.
  const auto e = analyse(unity({{"type", "expr"}, {"tf", "1/(s^3+2s^2+3s+4)"}}));
  EXPECT_NEAR(e.margins.gm.value, gm_ref, 1e-9);
  std::vector<lti::Complex> p = lti::poly_roots({1, 2, 3, 4});
  json poles = json::array();
  for (const auto& z : p) poles.push_back(z.imag() == 0.0 ? json(z.real()) : json{z.real(), z.imag()});
  const auto z = analyse(unity({{"type", "zpk"}, {"zeros", json::array()}, {"poles", poles}, {"gain", 1.0}}));
  EXPECT_NEAR(z.margins.gm.value, gm_ref, 1e-9);
  // Controllable canonical form of the same plant.
  const auto s = analyse(unity({{"type", "ss"}, {"A", {{-2, -3, -4}, {1, 0, 0}, {0, 1, 0}}}, {"B", {1, 0, 0}}, {"C", {{0, 0, 1}}}, {"D", 0}}));
  EXPECT_NEAR(s.margins.gm.value, gm_ref, 1e-9);
  EXPECT_NEAR(modulus_margin(s), modulus_margin(e), 1e-9);
  EXPECT_NEAR(modulus_margin(z), modulus_margin(e), 1e-9);
}

// python-control tsys: StateSpace([[1, 4], [3, 2]], [[1], [-4]], [[1, 0]], [[0]]) -> (inf,
// 147.0743, inf, nan, 2.5483, nan): an unstable open loop (poles 5, -2) whose unity-feedback loop
// is unstable too (A - BC has eigenvalues 1 +- sqrt(29)); python-control's sm "inf" is the
// minimum over crossings it did not find, not a margin: |1 + L| has a minimum 0.9 at DC.
TEST(MarginSuite, PythonControlUnstableOpenLoopSs) {
  const auto r = analyse(unity({{"type", "ss"}, {"A", {{1, 4}, {3, 2}}}, {"B", {{1}, {-4}}}, {"C", {{1, 0}}}, {"D", 0}}));
  EXPECT_TRUE(r.margins.gain.empty());
  ASSERT_EQ(r.margins.phase.size(), 1u);
  EXPECT_NEAR(r.margins.pm.value, 147.0743, kPeer);
  EXPECT_NEAR(r.margins.pm.freq_hz * kRad, 2.5483, 5e-5);
  expect_phase_crossing(r.loop, r.margins.pm);
  EXPECT_FALSE(r.stable);
  EXPECT_NEAR(r.max_pole_real, 1.0 + std::sqrt(29.0), 1e-9);
  EXPECT_EQ(r.disk_margin.alpha, 0.0);  // no disk margin of an unstable loop
}

// python-control tsys: 8.75 (4s^2 + 0.4s + 1) / ((100s + 1)(s^2 + 0.22s + 1)) / (s^2/10^2 +
// 2 0.04 s/10 + 1) -> (2.2716, 97.5941, 0.5591, 10.0053, 0.0850, 9.9918); returnall: gm [2.2716],
// pm [97.5941, -157.7844, 134.7359] at [0.0850, 0.9373, 1.0919], sm [1.0381, 0.5591] at [0.4064,
// 9.9918]. The expression form, of degree 5 (above the controller parser's 2).
TEST(MarginSuite, PythonControlSeveralCrossings) {
  const auto r = analyse(unity({{"type", "expr"}, {"tf", "8.75*(4s^2+0.4s+1)/((100s+1)(s^2+0.22s+1))/(s^2/10^2+2*0.04*s/10+1)"}}));
  ASSERT_EQ(r.margins.gain.size(), 1u);
  EXPECT_NEAR(ratio(r.margins.gain[0].value), 2.2716, 5e-5);
  EXPECT_NEAR(r.margins.gain[0].freq_hz * kRad, 10.0053, 5e-5);
  ASSERT_EQ(r.margins.phase.size(), 3u);
  const double pm[] = {97.5941, -157.7844, 134.7359}, wp[] = {0.0850, 0.9373, 1.0919};
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(r.margins.phase[i].value, pm[i], kPeer) << i;
    EXPECT_NEAR(r.margins.phase[i].freq_hz * kRad, wp[i], 5e-5) << i;
    expect_phase_crossing(r.loop, r.margins.phase[i]);
  }
  EXPECT_NEAR(r.margins.pm.value, 97.5941, kPeer);
  EXPECT_NEAR(modulus_margin(r), 0.5591, 5e-5);
  EXPECT_NEAR(r.sensitivity_peak.freq_hz * kRad, 9.9918, 5e-5);
  const auto [sm, wsm] = dense_stability_margin(r.loop, 1e-4, 1e3);
  EXPECT_NEAR(modulus_margin(r), sm, 1e-9);
  EXPECT_TRUE(r.stable);
}

// python-control tsys: 0.01 (10 - s)/((2 + s)(1 + s)) -> (300.0, inf, 0.9917, 5.6569, nan,
// 2.3171): no gain crossing, a non-minimum-phase zero. And 1/(1 + s), 3 (10 + s)/(2 + s): no
// crossing at all.
TEST(MarginSuite, PythonControlNoCrossings) {
  const auto r = analyse(unity({{"type", "expr"}, {"tf", "0.01*(10-s)/(2+s)/(1+s)"}}));
  EXPECT_NEAR(ratio(r.margins.gm.value), 300.0, 1e-9);  // exact: L(j sqrt 32) = -1/300
  EXPECT_NEAR(r.margins.gm.freq_hz * kRad, std::sqrt(32.0), 1e-9);
  EXPECT_TRUE(r.margins.phase.empty());
  EXPECT_NEAR(modulus_margin(r), 0.9917, 5e-5);
  EXPECT_NEAR(r.sensitivity_peak.freq_hz * kRad, 2.3171, 5e-5);
  for (const char* tf : {"1/(1+s)", "3*(10+s)/(2+s)"}) {
    const auto n = analyse(unity({{"type", "expr"}, {"tf", tf}}));
    EXPECT_TRUE(n.margins.gain.empty() && n.margins.phase.empty()) << tf;
    EXPECT_TRUE(std::isinf(n.margins.gm.value) && std::isinf(n.margins.pm.value)) << tf;
  }
}

// python-control test_stability_margins_discrete: TransferFunction(cnum, cden).sample(dt) (ZOH)
// -> [gm, pm, sm, wpc, wgc, wms], rtol 1e-5 / 1e-4. Through the scenario: the continuous plant,
// the controller's rate 1/dt and analysis.discretize zoh.
TEST(MarginSuite, PythonControlDiscreteZoh) {
  struct Case {
    json num, den;
    double dt;
    double ref[6];
    double rtol;
  };
  const Case cases[] = {
      {{2}, {1, 3, 2, 0}, 1e-2, {2.955761, 32.398492, 0.429535, 1.403725, 0.749367, 0.923898}, 1e-5},  // gh-465
      {{2}, {1, 3, 3, 1}, 0.1, {3.4927, 65.4212, 0.5763, 1.6283, 0.76625, 1.2019}, 1e-4},
      {{1.1 * 4 * M_PI * M_PI}, {1, 2 * 0.2 * 2 * M_PI, 4 * M_PI * M_PI}, 0.05,
       {2.3842, 18.161, 0.26953, 11.712, 8.7478, 9.1504}, 1e-4},  // gh-523 a
      {{5e4}, {1., 101., 10101., 10100., 10000.}, 1e-3, {18.8766, 26.3564, 0.406841, 9.76358, 2.32933, 2.55986}, 1e-5},
  };
  for (const auto& c : cases) {
    json doc = unity({{"type", "tf"}, {"num", c.num}, {"den", c.den}},
                     {{"domain", "discrete"}, {"discretize", "zoh"}, {"step_duration", 10.0}});
    doc["controller"]["sample_rate"] = 1.0 / c.dt;
    const auto r = analyse(doc);
    const std::string what = "dt " + std::to_string(c.dt);
    auto near = [&](double got, double ref, const char* name) { EXPECT_NEAR(got, ref, c.rtol * std::abs(ref)) << what << " " << name; };
    near(ratio(r.margins.gm.value), c.ref[0], "gm");
    near(r.margins.pm.value, c.ref[1], "pm");
    near(modulus_margin(r), c.ref[2], "sm");
    near(r.margins.gm.freq_hz * kRad, c.ref[3], "wpc");
    near(r.margins.pm.freq_hz * kRad, c.ref[4], "wgc");
    near(r.sensitivity_peak.freq_hz * kRad, c.ref[5], "wms");
    // The same loop given directly in z ("dt" on the plant) gives the same margins.
    json zdoc = unity({{"type", "tf"}, {"num", r.plant.num}, {"den", r.plant.den}, {"dt", c.dt}},
                      {{"domain", "discrete"}, {"step_duration", 10.0}});
    const auto z = analyse(zdoc);
    EXPECT_NEAR(z.margins.gm.value, r.margins.gm.value, 1e-9) << what;
    EXPECT_NEAR(z.margins.pm.value, r.margins.pm.value, 1e-9) << what;
    EXPECT_NEAR(modulus_margin(z), modulus_margin(r), 1e-12) << what;
  }
}

// MATLAB allmargin documentation: L = tf(25,[1 10 10 10]) -> GainMargin 3.6000 at 3.1623,
// PhaseMargin 29.1104 at 1.7844, DelayMargin 0.2847 at 1.7844, Stable 1. python-control
// test_siso_disk_margin on the same loop: disk margin 0.46, 4.05 dB, 25.8 deg (atol 0.1).
TEST(MarginSuite, MatlabAllmarginExampleAndItsDiskMargin) {
  const auto r = analyse(unity({{"type", "tf"}, {"num", {25}}, {"den", {1, 10, 10, 10}}}));
  EXPECT_NEAR(ratio(r.margins.gm.value), 3.6, 1e-9);  // exact: L(j sqrt 10) = -25/90
  EXPECT_NEAR(r.margins.gm.freq_hz * kRad, std::sqrt(10.0), 1e-9);
  EXPECT_NEAR(r.margins.pm.value, 29.1104, 5e-5);
  EXPECT_NEAR(r.margins.pm.freq_hz * kRad, 1.7844, 5e-5);
  EXPECT_NEAR(r.margins.dm.value, 0.2847, 5e-5);
  EXPECT_TRUE(r.stable);
  EXPECT_NEAR(r.disk_margin.alpha, 0.46, 0.1);
  EXPECT_NEAR(r.disk_margin.gm_hi_db, 4.05, 0.1);
  EXPECT_NEAR(r.disk_margin.pm_deg, 25.8, 0.1);
  // The disk-based margins are below the classic ones.
  EXPECT_LT(r.disk_margin.gm_hi_db, r.margins.gm.value);
  EXPECT_LT(r.disk_margin.pm_deg, r.margins.pm.value);
}

// Octave control package (LTI Syncope), margin.m built-in tests: sysc = tf([24], [1, 6, 11, 6])
// -> gamma 2.5, phi 35.4254199887541, w_gamma 3.31662479035540, w_phi 2.06385145800825 (tol
// 256 eps); sysd = c2d(sysc, 0.3) (ZOH) -> gamma 1.41205400689315, phi 18.6021379182828, w_gamma
// 2.47750745165538, w_phi 2.04369751003386 (tol 2976 eps). The continuous gain margin is exact:
// L(j sqrt 11) = 24 / (6 - 6 * 11) = -0.4.
TEST(MarginSuite, OctaveMarginContinuousAndZoh) {
  const auto r = analyse(unity({{"type", "tf"}, {"num", {24}}, {"den", {1, 6, 11, 6}}}));
  EXPECT_NEAR(ratio(r.margins.gm.value), 2.5, 1e-12);
  EXPECT_NEAR(r.margins.gm.freq_hz * kRad, std::sqrt(11.0), 1e-12);
  EXPECT_NEAR(r.margins.pm.value, 35.4254199887541, 1e-10);
  EXPECT_NEAR(r.margins.pm.freq_hz * kRad, 2.06385145800825, 1e-12);
  json doc = unity({{"type", "tf"}, {"num", {24}}, {"den", {1, 6, 11, 6}}},
                   {{"domain", "discrete"}, {"discretize", "zoh"}, {"step_duration", 30.0}});
  doc["controller"]["sample_rate"] = 1.0 / 0.3;
  const auto d = analyse(doc);
  EXPECT_NEAR(ratio(d.margins.gm.value), 1.41205400689315, 1e-9);
  EXPECT_NEAR(d.margins.gm.freq_hz * kRad, 2.47750745165538, 1e-9);
  EXPECT_NEAR(d.margins.pm.value, 18.6021379182828, 1e-8);
  EXPECT_NEAR(d.margins.pm.freq_hz * kRad, 2.04369751003386, 1e-9);
}

// The plant's expression parser: any degree, implicit products, powers, sums of fractions.
TEST(PlantExpression, AnyDegreeAndOneLineErrors) {
  const auto e = lti::parse_rational("8.75*(4s^2+0.4s+1)/((100s+1)(s^2+0.22s+1))", 's');
  // den (100 s + 1)(s^2 + 0.22 s + 1) = 100 s^3 + 23 s^2 + 100.22 s + 1, monic.
  ASSERT_EQ(e.den.size(), 4u);
  EXPECT_NEAR(e.den[1], 23.0 / 100.0, 1e-15);
  EXPECT_NEAR(e.den[2], 100.22 / 100.0, 1e-15);
  EXPECT_NEAR(e.num[0], 8.75 * 4.0 / 100.0, 1e-15);
  const auto p = lti::parse_rational("(s+1)^10", 's');
  EXPECT_EQ(p.num.size(), 11u);
  EXPECT_DOUBLE_EQ(p.num[5], 252.0);  // C(10, 5)
  const auto sum = lti::parse_rational("1/(z-1) + 1/(z+1)", 'z');  // 2z / (z^2 - 1)
  ASSERT_EQ(sum.den.size(), 3u);
  EXPECT_DOUBLE_EQ(sum.num.front(), 2.0);
  EXPECT_DOUBLE_EQ(sum.den.back(), -1.0);
  const auto inv = lti::parse_rational("z^-2", 'z');
  EXPECT_EQ(inv.den.size(), 3u);
  for (const auto& [text, want] : std::initializer_list<std::pair<const char*, const char*>>{
           {"(s+1", "expected ')'"}, {"s+x", "unexpected 'x'"}, {"1/(s-s)", "division by zero"}, {"s^", "integer exponent"},
           {"(s+1)^99", "exponent above 64"}}) {
    try {
      lti::parse_rational(text, 's');
      ADD_FAILURE() << text;
    } catch (const std::invalid_argument& ex) {
      EXPECT_NE(std::string(ex.what()).find(want), std::string::npos) << text << ": " << ex.what();
    }
  }
}

// Bad plant sections are refused in one line naming the key.
TEST(PlantConfig, RefusesBadPlantsNamingTheKey) {
  const std::pair<json, const char*> bad[] = {
      {{{"type", "tf"}, {"num", {1}}}, "plant.den: required"},
      {{{"type", "tf"}, {"num", {1, 0, 0}}, {"den", {1, 1}}}, "plant"},
      {{{"type", "zpk"}, {"poles", {{-1, 2}}}}, "plant.poles[0]: a complex root needs its conjugate"},
      {{{"type", "ss"}, {"A", {{1, 2}}}, {"B", {1}}, {"C", {1}}}, "plant.A[0]"},
      {{{"type", "expr"}, {"tf", "1/(s+"}}, "plant.tf: at character"},
      {{{"type", "tf"}, {"num", {1}}, {"den", {1, -0.5}}, {"dt", 0.1}, {"tf", "1"}}, "plant.tf: not used"},
  };
  for (const auto& [plant, want] : bad) {
    try {
      io::config_from_json(unity(plant), ".", "bad.json");
      ADD_FAILURE() << plant.dump();
    } catch (const std::exception& ex) {
      EXPECT_NE(std::string(ex.what()).find(want), std::string::npos) << plant.dump() << ": " << ex.what();
    }
  }
  // A discrete plant sets the controller's rate; another rate is refused.
  json doc = unity({{"type", "tf"}, {"num", {1}}, {"den", {1, -0.5}}, {"dt", 0.1}}, {{"domain", "discrete"}});
  EXPECT_DOUBLE_EQ(io::config_from_json(doc, ".", "d.json").scenario.controller.sample_time(), 0.1);
  doc["controller"]["sample_rate"] = 50.0;
  EXPECT_THROW(io::config_from_json(doc, ".", "d.json"), std::exception);
  // A sweep of the actuator's parameters changes nothing on a linear plant: refused; the
  // controller's are swept.
  const Config lin = io::config_from_json(unity({{"type", "tf"}, {"num", {1}}, {"den", {1, 2, 3, 4}}}), ".", "l.json");
  EXPECT_THROW(sweep::sensitivity_plan(lin, {"m"}, "50%:150%", 3), std::invalid_argument);
  EXPECT_NO_THROW(sweep::sensitivity_plan(lin, {"controller.gain"}, "50%:150%", 3));
}
}  // namespace margin_suite_cases
