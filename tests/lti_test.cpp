// The lti module against closed forms, MATLAB's documented results, and the independent
// SciPy / brute-force / Octave references of tests/fixtures/lti_reference.json
// (made by scripts/gen_lti_fixtures.py).
#include <cmath>
#include <fstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "lti/discretize.hpp"
#include "lti/margins.hpp"
#include "lti/polynomial.hpp"
#include "lti/system.hpp"

namespace lti_cases {  // one namespace per file: the unity build of the test program joins files

using namespace piezo::lti;
using nlohmann::json;

namespace {
Rational make(Poly num, Poly den, Domain d, double w0, double Ts) {
  Rational r;
  r.num = std::move(num);
  r.den = std::move(den);
  r.domain = d;
  r.w0 = w0;
  r.Ts = Ts;
  return r;
}
Rational cont(Poly num, Poly den, double w0 = 1.0) { return make(std::move(num), std::move(den), Domain::continuous, w0, 0.0); }
Rational disc(Poly num, Poly den, double Ts) { return make(std::move(num), std::move(den), Domain::discrete, 1.0, Ts); }
Poly vec(const json& j) { return j.get<std::vector<double>>(); }

// |a_i - b_i| <= rel |b_i| + floor * max|b| after trimming leading zeros (den monic).
void expect_coeffs(const Poly& got_in, const Poly& ref_in, double rel, const std::string& what, double floor = 1e-12) {
  const Poly got = poly_trim(got_in, 1e-13), ref = poly_trim(ref_in, 1e-13);
  ASSERT_EQ(got.size(), ref.size()) << what;
  double mx = 0;
  for (double c : ref) mx = std::max(mx, std::abs(c));
  for (size_t i = 0; i < ref.size(); ++i)
    EXPECT_NEAR(got[i], ref[i], rel * std::abs(ref[i]) + floor * mx) << what << " coefficient " << i;
}
void normalise(Rational& r) {
  const double a = r.den[0];
  for (auto& c : r.num) c /= a;
  for (auto& c : r.den) c /= a;
}
json fixture() {
  std::ifstream f(std::string(PIEZO_SOURCE_DIR) + "/tests/fixtures/lti_reference.json");
  return json::parse(f);
}
}  // namespace

TEST(Polynomial, RootsAcrossManyDecades) {
  // (x - 1e-4)(x + 1)(x - 1e4): roots spanning 8 decades.
  const Poly p = poly_from_roots({1e-4, -1.0, 1e4});
  auto r = poly_roots(p);
  std::sort(r.begin(), r.end(), [](Complex a, Complex b) { return a.real() < b.real(); });
  EXPECT_NEAR(r[0].real(), -1.0, 1e-12);
  EXPECT_NEAR(r[1].real(), 1e-4, 1e-16);
  EXPECT_NEAR(r[2].real(), 1e4, 1e-8);
  // Trailing zeros give exact zero roots.
  const auto z = poly_roots({1.0, -2.0, 0.0, 0.0});
  EXPECT_EQ(std::count(z.begin(), z.end(), Complex(0.0, 0.0)), 2);
}

TEST(C2d, ZohOfFirstOrderIsExact) {
  // a/(s+a) held: (1 - e^{-aT}) / (z - e^{-aT}).
  const double a = 2.0 * M_PI * 1000.0, T = 20e-6;
  const Rational g = c2d(cont({1.0}, {1.0 / a, 1.0}), T, {Method::zoh, 0.0});
  const double p = std::exp(-a * T);
  ASSERT_EQ(poly_trim(g.num).size(), 1u);
  EXPECT_NEAR(poly_trim(g.num)[0] / g.den[0], 1.0 - p, 1e-14);
  EXPECT_NEAR(g.den[1] / g.den[0], -p, 1e-14);
}

TEST(C2d, TustinPrewarpMatchesAtTheWarpFrequency) {
  // A lightly damped resonance at 1.69 kHz: with prewarping at that frequency the discrete
  // response equals the continuous one there (definition of prewarping).
  const double wn = 2.0 * M_PI * 1690.0, Ts = 20e-6;
  const Rational g = cont({1.0}, {1.0, 0.2, 1.0}, wn);
  const Rational d = c2d(g, Ts, {Method::tustin, 1690.0});
  const Complex a = g.at(wn), b = d.at(wn);
  EXPECT_NEAR(std::abs(b - a) / std::abs(a), 0.0, 1e-10);
  const Rational plain = c2d(g, Ts, {Method::tustin, 0.0});
  EXPECT_GT(std::abs(plain.at(wn) - a) / std::abs(a), 1e-3);  // without it they differ
}

TEST(C2d, MatchedAgreesWithMatlab) {
  // MATLAB: c2d(tf(11,[1 1 0]), 0.1, 'matched') = 0.052339 (z+1) / ((z-1)(z-0.9048)).
  Rational d = c2d(cont({11.0}, {1.0, 1.0, 0.0}), 0.1, {Method::matched, 0.0});
  normalise(d);
  const Poly num = poly_trim(d.num);
  ASSERT_EQ(num.size(), 2u);
  EXPECT_NEAR(num[0], 0.052339, 2e-6);
  EXPECT_NEAR(num[1], 0.052339, 2e-6);
  EXPECT_NEAR(d.den[1], -(1.0 + std::exp(-0.1)), 1e-12);
  EXPECT_NEAR(d.den[2], std::exp(-0.1), 1e-12);
}

TEST(C2d, MatchedKeepsTheDcGain) {
  const Rational g = cont({0.5, 1.0}, {0.01, 0.3, 1.0, 1.0});
  const Rational d = c2d(g, 0.05, {Method::matched, 0.0});
  EXPECT_NEAR(d.dc_gain(), g.dc_gain(), 1e-12);
  EXPECT_EQ(poly_degree(d.num), poly_degree(d.den) - 1);  // one zero left at infinity
}

TEST(C2d, RejectsBadInput) {
  EXPECT_THROW(c2d(cont({1.0, 0.0, 1.0}, {1.0, 1.0}), 1e-3, {}), std::invalid_argument);
  try {
    c2d(cont({1.0, 0.0, 1.0}, {1.0, 1.0}), 1e-3, {});
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("improper"), std::string::npos) << e.what();
  }
  EXPECT_THROW(c2d(cont({1.0}, {1.0, 1.0}), 0.0, {}), std::invalid_argument);
  EXPECT_THROW(c2d(cont({1.0}, {1.0, 1.0}), 1e-3, {Method::tustin, 600.0}), std::invalid_argument);  // > Nyquist
  EXPECT_THROW(parse_method("euler"), std::invalid_argument);
  EXPECT_THROW(all_margins(disc({1.0, 0.0, 0.0}, {1.0, 0.5}, 1e-3)), std::invalid_argument);
}

TEST(Margins, TextbookThirdOrderLoop) {
  // L(s) = 1/(s(s+1)(s+2)): phase -180 deg at w = sqrt(2) where |L| = 1/6, so GM = 20 log10 6;
  // |L| = 1 at w = 0.4457 rad/s with PM = 53.41 deg (also what Octave's margin() prints).
  const Margins m = all_margins(cont({1.0}, {1.0, 3.0, 2.0, 0.0}));
  ASSERT_EQ(m.gain.size(), 1u);
  EXPECT_NEAR(m.gain[0].value, 20.0 * std::log10(6.0), 1e-9);
  EXPECT_NEAR(m.gain[0].freq_hz * 2 * M_PI, std::sqrt(2.0), 1e-9);
  ASSERT_EQ(m.phase.size(), 1u);
  EXPECT_NEAR(m.phase[0].value, 53.4108, 1e-4);
  EXPECT_NEAR(m.phase[0].freq_hz * 2 * M_PI, 0.4457, 1e-4);
  EXPECT_NEAR(m.delay[0].value, m.phase[0].value * M_PI / 180.0 / (m.phase[0].freq_hz * 2 * M_PI), 1e-12);
}

TEST(Margins, BandwidthOfFirstOrderLag) {
  // 1/(s/a + 1) is 3.0103 dB down at exactly w = a for drop = 10 log10 2.
  const double a = 2.0 * M_PI * 500.0;
  EXPECT_NEAR(bandwidth(cont({1.0}, {1.0, 1.0}, a), 10.0 * std::log10(2.0)), a, 1e-9 * a);
}

TEST(Peak, SecondOrderResonanceIsExact) {
  // 1/(s^2 + 2 zeta s + 1): the peak is 1/(2 zeta sqrt(1 - zeta^2)) at w = sqrt(1 - 2 zeta^2).
  for (double zeta : {0.05, 0.2, 0.5}) {
    const double wn = 2 * M_PI * 1690.0;
    const Peak p = peak_gain(cont({1.0}, {1.0, 2 * zeta, 1.0}, wn));
    EXPECT_NEAR(p.value, 1.0 / (2 * zeta * std::sqrt(1 - zeta * zeta)), 1e-12 * p.value) << zeta;
    EXPECT_NEAR(p.freq_hz * 2 * M_PI, wn * std::sqrt(1 - 2 * zeta * zeta), 1e-7 * wn) << zeta;
  }
  // Over-damped enough (zeta > 1/sqrt 2): the largest gain is the DC gain.
  const Peak dc = peak_gain(cont({1.0}, {1.0, 2 * 0.8, 1.0}));
  EXPECT_NEAR(dc.value, 1.0, 1e-15);
  EXPECT_EQ(dc.freq_hz, 0.0);
}

TEST(Peak, DiscreteSensitivityPeakAgreesWithADenseGrid) {
  const json fx = fixture();
  for (const auto& c : fx["cases"]) {
    const Rational L = disc(vec(c["loop"]["num"]), vec(c["loop"]["den"]), c["Ts"]);
    const Rational S = sensitivity(L);
    const Peak p = peak_gain(S);
    double grid = 0;
    for (int i = 0; i <= 50000; ++i) {
      const double w = std::pow(10.0, -3 + (std::log10(M_PI) + 3) * i / 50000.0) / L.Ts;
      grid = std::max(grid, std::abs(S.at(w)));
    }
    EXPECT_GE(p.value, grid * (1 - 1e-9)) << c["name"];  // nothing on the grid is above the peak
    EXPECT_LE(p.value, grid * (1 + 1e-3)) << c["name"];  // and the 50k-point grid comes close to it
  }
}

TEST(Fixture, C2dAgreesWithScipyAndOctave) {
  const json fx = fixture();
  ASSERT_GE(fx["cases"].size(), 20u);
  int octave_checked = 0;
  for (const auto& c : fx["cases"]) {
    const std::string name = c["name"];
    const double Ts = c["Ts"], w0 = c["w0"];
    const Rational g = cont(vec(c["plant"]["num"]), vec(c["plant"]["den"]), w0);
    for (const char* m : {"zoh", "tustin"}) {
      Rational d = c2d(g, Ts, {parse_method(m), 0.0});
      normalise(d);
      expect_coeffs(d.den, vec(c[m]["den"]), 1e-6, name + " " + m + " den (SciPy)");
      expect_coeffs(d.num, vec(c[m]["num"]), 1e-6, name + " " + m + " num (SciPy)");
      if (c.contains("octave") && c["octave"].contains(m)) {
        // Octave's smallest ZOH numerator coefficients differ from SciPy's (and ours) by up to
        // ~1e-6 of themselves; compared normwise (relative to the largest coefficient).
        expect_coeffs(d.den, vec(c["octave"][m]["den"]), 1e-6, name + " " + m + " den (Octave)");
        expect_coeffs(d.num, vec(c["octave"][m]["num"]), 0.0, name + " " + m + " num (Octave)", 1e-6);
        ++octave_checked;
      }
    }
  }
  std::printf("c2d checked against Octave on %d case/method pairs\n", octave_checked);
}

namespace {
void expect_crossings(const std::vector<MarginPoint>& got, const json& ref, const std::string& what) {
  ASSERT_EQ(got.size(), ref.size()) << what;
  for (size_t i = 0; i < got.size(); ++i) {
    const double f = ref[i][0], v = ref[i][1];
    EXPECT_NEAR(got[i].freq_hz, f, 1e-6 * f) << what << " crossing " << i;
    EXPECT_NEAR(got[i].value, v, 1e-6 * std::max(1.0, std::abs(v))) << what << " crossing " << i;
  }
}
}  // namespace

TEST(Fixture, EveryCrossingAgreesWithBruteForce) {
  // The reference finds crossings on an 8e5-point grid refined by brentq, on the same L(z). Octave's
  // margin() disagrees with it on most of these loops (PM = 180 deg, w = NaN for loops with an
  // integrator, GM taken where |L| -> 0 at Nyquist); the brute-force answer is the one tested.
  const json fx = fixture();
  int several = 0, octave_wrong = 0;
  for (const auto& c : fx["cases"]) {
    const std::string name = c["name"];
    const Rational L = disc(vec(c["loop"]["num"]), vec(c["loop"]["den"]), c["Ts"]);
    const Margins m = all_margins(L);
    expect_crossings(m.gain, c["loop_gain_margins"], name + " GM");
    expect_crossings(m.phase, c["loop_phase_margins"], name + " PM");
    several += (m.gain.size() + m.phase.size()) > 2;
    const Rational G = cont(vec(c["plant"]["num"]), vec(c["plant"]["den"]), c["w0"]);
    const Margins mg = all_margins(G);
    expect_crossings(mg.gain, c["plant_gain_margins"], name + " plant GM");
    expect_crossings(mg.phase, c["plant_phase_margins"], name + " plant PM");
    // Stability verdict from the closed-loop poles (reference: mpmath at 40 digits).
    double r = 0;
    for (const auto& p : poly_roots_z(closed_loop(L).den)) r = std::max(r, std::abs(p));
    EXPECT_NEAR(r, c["loop_max_pole_radius"].get<double>(), 1e-9) << name;
    octave_wrong += c.value("octave_margin_agrees", true) ? 0 : 1;
  }
  EXPECT_GE(several, 2) << "the fixture should hold loops with several crossings";
  std::printf("loops with more than one gain or phase crossing: %d; Octave margin() wrong on %d\n", several,
              octave_wrong);
}

namespace {
// The poles and zeros of H in the plane of its curve: w = (z-1)/(z+1) (discrete) or sigma.
std::vector<Complex> curve_features(const Rational& H) {
  std::vector<Complex> f;
  for (const Poly* p : {&H.den, &H.num})
    for (const Complex& x : H.domain == Domain::discrete ? poly_roots_z(*p) : poly_roots(*p))
      f.push_back(H.domain == Domain::discrete ? (x - 1.0) / (x + 1.0) : x);
  return f;
}
void expect_same_point(const MarginPoint& a, const MarginPoint& b, const std::string& what) {
  if (std::isinf(b.value)) {
    EXPECT_EQ(a.value, b.value) << what;
    return;
  }
  EXPECT_NEAR(a.value, b.value, 1e-9 * std::max(1.0, std::abs(b.value))) << what;
  EXPECT_NEAR(a.freq_hz, b.freq_hz, 1e-9 * b.freq_hz) << what << " freq";
}
}  // namespace

TEST(Fixture, GridMarginsAndBandwidthEqualTheRootBasedOnes) {
  // nearest_margins_grid / bandwidth_grid on the FeatureGrid of the poles and zeros against
  // nearest_margins / bandwidth (companion eigenvalues), on every fixture loop, its closed loop
  // and its continuous plant.
  const json fx = fixture();
  int bandwidths = 0;
  for (const auto& c : fx["cases"]) {
    const std::string name = c["name"];
    const Rational L = disc(vec(c["loop"]["num"]), vec(c["loop"]["den"]), c["Ts"]);
    const Rational G = cont(vec(c["plant"]["num"]), vec(c["plant"]["den"]), c["w0"]);
    for (const Rational* H : {&L, &G}) {
      const std::string what = name + (H == &L ? " loop" : " plant");
      const NearestMargins a = nearest_margins_grid(*H, FeatureGrid(curve_features(*H)));
      const NearestMargins b = nearest_margins(*H);
      expect_same_point(a.gm, b.gm, what + " GM");
      expect_same_point(a.pm, b.pm, what + " PM");
      expect_same_point(a.dm, b.dm, what + " DM");
    }
    const Rational T = closed_loop(L);
    const double bw = bandwidth(T);
    const double bw_grid = bandwidth_grid(T, FeatureGrid(curve_features(T)));
    if (std::isnan(bw)) {
      EXPECT_TRUE(std::isnan(bw_grid)) << name;
      continue;
    }
    EXPECT_NEAR(bw_grid, bw, 1e-9 * bw) << name << " bandwidth";
    ++bandwidths;
  }
  EXPECT_GE(bandwidths, 10);
}
}  // namespace lti_cases
