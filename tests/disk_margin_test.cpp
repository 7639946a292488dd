// Disk margins (lti/disk_margin.hpp) against the definition itself, evaluated independently here:
// alpha_max by a dense frequency scan of |S + (sigma - 1)/2|, the destabilising factor at the
// critical frequency, and the gain interval and phase margin by bisection on the disk's own
// membership test |delta(f)| < alpha with delta(f) = (f - 1)/(a + b f).
#include <cmath>
#include <complex>
#include <vector>

#include <gtest/gtest.h>

#include "lti/discretize.hpp"
#include "lti/disk_margin.hpp"
#include "lti/margins.hpp"
#include "lti/system.hpp"

namespace disk_margin_cases {  // one namespace per file: the unity build of the test program joins files

using namespace piezo::lti;

namespace {
Rational cont(Poly num, Poly den) {
  Rational r;
  r.num = std::move(num);
  r.den = std::move(den);
  r.domain = Domain::continuous;
  return r;
}

// L(jw) by plain complex Horner (no lti code).
Complex eval(const Rational& L, double w) {
  const Complex x = L.domain == Domain::discrete ? std::polar(1.0, w * L.Ts) : Complex(0.0, w / L.w0);
  Complex n = 0.0, d = 0.0;
  for (double c : L.num) n = n * x + c;
  for (double c : L.den) d = d * x + c;
  return n / d;
}

struct Scan {
  double alpha, w;
};
// 1 / max |1/(1 + L) + (sigma - 1)/2| on a dense logarithmic grid, refined by golden section
// around the best point.
Scan scan_alpha(const Rational& L, double skew, double w_lo, double w_hi, int n = 200000) {
  auto h = [&](double w) { return std::abs(1.0 / (1.0 + eval(L, w)) + 0.5 * (skew - 1.0)); };
  double best = -1.0, wb = w_lo;
  const double r = std::log(w_hi / w_lo);
  for (int i = 0; i <= n; ++i) {
    const double w = w_lo * std::exp(r * i / n);
    if (h(w) > best) {
      best = h(w);
      wb = w;
    }
  }
  double a = wb * std::exp(-r / n), b = wb * std::exp(r / n);
  const double g = 0.5 * (std::sqrt(5.0) - 1.0);
  for (int it = 0; it < 200; ++it) {
    const double c = b - g * (b - a), d = a + g * (b - a);
    if (h(c) > h(d)) b = d;
    else a = c;
  }
  const double w = 0.5 * (a + b);
  return {1.0 / std::max(best, h(w)), w};
}

// |delta(f)| < alpha: f is inside the disk D(alpha, sigma).
bool inside(Complex f, double alpha, double skew) {
  const double a = 0.5 * (1.0 - skew), b = 0.5 * (1.0 + skew);
  return std::abs((f - 1.0) / (a + b * f)) < alpha;
}
// The boundary between an inside point x_in and an outside point x_out along f(x).
template <class F>
double boundary(F&& f, double x_in, double x_out, double alpha, double skew) {
  for (int it = 0; it < 200; ++it) {
    const double m = 0.5 * (x_in + x_out);
    (inside(f(m), alpha, skew) ? x_in : x_out) = m;
  }
  return 0.5 * (x_in + x_out);
}

void expect_disk_geometry(const DiskMargin& d) {
  const double alpha = d.alpha, skew = d.skew;
  // Gain interval: the real axis leaves the disk at lo < 1 < hi (or never, above).
  auto real = [](double g) { return Complex(g, 0.0); };
  if (inside(real(1e-12), alpha, skew)) {
    EXPECT_TRUE(std::isinf(d.gm_lo_db) && d.gm_lo_db < 0.0) << "skew " << skew;
  } else {
    EXPECT_NEAR(d.gm_lo_db, 20.0 * std::log10(boundary(real, 1.0, 0.0, alpha, skew)), 1e-9) << "skew " << skew;
  }
  if (inside(real(1e12), alpha, skew)) {
    EXPECT_TRUE(std::isinf(d.gm_hi_db)) << "skew " << skew;
  } else {
    EXPECT_NEAR(d.gm_hi_db, 20.0 * std::log10(boundary(real, 1.0, 1e12, alpha, skew)), 1e-9) << "skew " << skew;
  }
  // Phase: the unit circle leaves the disk at theta.
  auto circle = [](double th) { return std::polar(1.0, th); };
  if (inside(circle(M_PI), alpha, skew)) EXPECT_DOUBLE_EQ(d.pm_deg, 180.0);
  else EXPECT_NEAR(d.pm_deg, boundary(circle, 0.0, M_PI, alpha, skew) * 180.0 / M_PI, 1e-9) << "skew " << skew;
}
}  // namespace

// MATLAB allmargin's documentation example and python-control's test_siso_disk_margin
// (control/tests/margin_test.py): L = 25/(s^3 + 10 s^2 + 10 s + 10). Classic margins GM 3.6
// (11.1 dB) at 3.1623 rad/s and PM 29.11 deg at 1.7844 rad/s look healthy; the balanced disk
// margin allows only +-4.05 dB together with +-25.8 deg (python-control: alpha 0.46, DGM 4.05 dB,
// DPM 25.8 deg, peak at 1.94 rad/s on its 1001-point grid, atol 0.1).
TEST(DiskMargin, SmallerThanTheClassicMarginsAndEqualToTheDefinition) {
  const Rational L = cont({25.0}, {1.0, 10.0, 10.0, 10.0});
  const Margins classic = all_margins(L);
  ASSERT_NEAR(classic.gm.value, 20.0 * std::log10(3.6), 1e-6);
  ASSERT_NEAR(classic.pm.value, 29.1104, 1e-3);
  const DiskMargin d = disk_margin(L, 0.0);
  const Scan s = scan_alpha(L, 0.0, 1e-3, 1e3);
  EXPECT_NEAR(d.alpha, s.alpha, 1e-9 * s.alpha);
  EXPECT_NEAR(d.w_rad_s, s.w, 1e-5 * s.w);
  EXPECT_NEAR(d.alpha, 0.46, 0.1);
  EXPECT_NEAR(d.gm_hi_db, 4.05, 0.1);
  EXPECT_NEAR(d.gm_lo_db, -d.gm_hi_db, 1e-12);  // sigma = 0: [1/g, g]
  EXPECT_NEAR(d.pm_deg, 25.8, 0.1);
  // python-control states 1.94 rad/s (atol 0.01), the argmin of its grid; the peak is at 1.9550
  // (the scan above), and its grid's nearest points are 1.9498 and 1.9634.
  EXPECT_NEAR(d.w_rad_s, 1.9550, 1e-4);
  // Smaller than either classic margin alone suggests.
  EXPECT_LT(d.gm_hi_db, 0.5 * classic.gm.value);
  EXPECT_LT(d.pm_deg, classic.pm.value);
  expect_disk_geometry(d);
  // The destabilising factor at the critical frequency, f0 = -1/L(jw0), lies on the disk's rim.
  const Complex f0 = -1.0 / eval(L, d.w_rad_s);
  EXPECT_NEAR(std::abs((f0 - 1.0) / (0.5 + 0.5 * f0)), d.alpha, 1e-9);
}

// Astrom & Murray, Feedback Systems (2008), section on stability margins: the loop with an infinite
// gain margin and a 70 deg phase margin whose Nyquist curve still passes near -1 (stability
// margin 0.26).
TEST(DiskMargin, InfiniteGainMarginButSmallDiskMargin) {
  const Rational L = cont(poly_mul({0.38}, {1.0, 0.1, 0.55}), poly_mul({1.0, 1.0, 0.0}, {1.0, 0.06, 0.5}));
  const Margins classic = all_margins(L);
  EXPECT_TRUE(std::isinf(classic.gm.value));
  EXPECT_GT(classic.pm.value, 60.0);
  for (double skew : {-1.0, -0.5, 0.0, 0.5, 1.0}) {
    const DiskMargin d = disk_margin(L, skew);
    const Scan s = scan_alpha(L, skew, 1e-3, 1e3);
    EXPECT_NEAR(d.alpha, s.alpha, 1e-8 * s.alpha) << skew;
    expect_disk_geometry(d);
    EXPECT_LT(d.pm_deg, 0.5 * classic.pm.value) << skew;
  }
  // sigma = +1 is the modulus margin 1/Ms.
  EXPECT_NEAR(disk_margin(L, 1.0).alpha, 1.0 / peak_gain(sensitivity(L)).value, 1e-9);
}

TEST(DiskMargin, SkewsAndTheirClosedForms) {
  // 1/(s^3 + 2 s^2 + 3 s + 4) (python-control margin_test.py): stability margin 0.4170 at 1.6620.
  const Rational L = cont({1.0}, {1.0, 2.0, 3.0, 4.0});
  const DiskMargin s_based = disk_margin(L, 1.0);
  EXPECT_NEAR(s_based.alpha, 0.4170, 1e-4);
  EXPECT_NEAR(s_based.w_rad_s, 1.6620, 1e-4);
  // sigma = -1: alpha = 1/max|T|, gain interval [1 - alpha, 1 + alpha].
  const DiskMargin t_based = disk_margin(L, -1.0);
  EXPECT_NEAR(t_based.alpha, 1.0 / peak_gain(closed_loop(L)).value, 1e-9);
  EXPECT_NEAR(t_based.gm_lo_db, 20.0 * std::log10(1.0 - t_based.alpha), 1e-9);
  EXPECT_NEAR(t_based.gm_hi_db, 20.0 * std::log10(1.0 + t_based.alpha), 1e-9);
  for (const DiskMargin& d : {s_based, t_based, disk_margin(L, 0.0)}) expect_disk_geometry(d);
  // The formulas of disk_of at the edges: alpha = 2 at sigma = 0 reaches f = 0 and infinity.
  const DiskMargin wide = disk_of(2.0, 0.0);
  EXPECT_TRUE(std::isinf(wide.gm_lo_db) && wide.gm_lo_db < 0.0);
  EXPECT_TRUE(std::isinf(wide.gm_hi_db));
  EXPECT_NEAR(wide.pm_deg, 90.0, 1e-12);
  for (double alpha : {0.1, 1.0, 1.9, 2.5, 10.0})
    for (double skew : {-1.0, -0.3, 0.0, 0.7, 1.0}) {
      DiskMargin d = disk_of(alpha, skew);
      expect_disk_geometry(d);
    }
  EXPECT_THROW(disk_of(-1.0, 0.0), std::invalid_argument);
  EXPECT_THROW(disk_margin(L, 1.5), std::invalid_argument);
}

TEST(DiskMargin, UnstableClosedLoopHasNone) {
  const Rational L = cont({25.0 * 4.0}, {1.0, 10.0, 10.0, 10.0});  // gain beyond GM 3.6
  const DiskMargin d = disk_margin(L, 0.0);
  EXPECT_EQ(d.alpha, 0.0);
  EXPECT_EQ(d.gm_lo_db, 0.0);
  EXPECT_EQ(d.gm_hi_db, 0.0);
  EXPECT_EQ(d.pm_deg, 0.0);
}

// A discrete loop (the ZOH equivalent at Ts = 0.1 s), by the root-based peak and on the grid.
TEST(DiskMargin, DiscreteLoopByBothRoutes) {
  const Rational Lc = cont({25.0}, {1.0, 10.0, 10.0, 10.0});
  const Rational L = c2d(Lc, 0.1, C2dOptions{Method::zoh, 0.0});
  for (double skew : {-1.0, 0.0, 1.0}) {
    const DiskMargin d = disk_margin(L, skew);
    const Scan s = scan_alpha(L, skew, 1e-4, M_PI / L.Ts);
    EXPECT_NEAR(d.alpha, s.alpha, 1e-8 * s.alpha) << skew;
    EXPECT_NEAR(d.w_rad_s, s.w, 1e-4 * s.w) << skew;
    expect_disk_geometry(d);
    std::vector<Complex> f;
    for (const Poly* p : {&L.num, &L.den})
      for (const Complex& z : poly_roots_z(*p)) f.push_back((z - 1.0) / (z + 1.0));
    for (const Complex& z : poly_roots_z(closed_loop(L).den)) f.push_back((z - 1.0) / (z + 1.0));
    const FeatureGrid grid(f);
    const CurvePolys pl(L);
    for (const CurvePolys* p : {static_cast<const CurvePolys*>(nullptr), &pl}) {
      const DiskMargin g = disk_margin_grid(L, grid, skew, p);
      EXPECT_NEAR(g.alpha, d.alpha, 1e-10 * d.alpha) << skew;
      EXPECT_NEAR(g.w_rad_s, d.w_rad_s, 1e-6 * d.w_rad_s) << skew;
    }
  }
}
}  // namespace disk_margin_cases
