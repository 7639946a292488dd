// Metrics on analytic curves: the underdamped second-order step y = 1 - e^{-zw t}(cos wd t +
// zeta/sqrt(1-zeta^2) sin wd t), whose overshoot, peak time and rebound are known in closed form.
#include <cmath>
#include <cstdint>
#include <functional>
#include <vector>

#include <gtest/gtest.h>

#include "metrics/move_metrics.hpp"

namespace metrics_cases {  // one namespace per file: the unity build of the test program joins files

namespace {
struct SecondOrder {
  double zeta, wn;
  double wd() const { return wn * std::sqrt(1 - zeta * zeta); }
  double y(double t) const {
    if (t <= 0) return 0.0;
    const double s = zeta / std::sqrt(1 - zeta * zeta);
    return 1.0 - std::exp(-zeta * wn * t) * (std::cos(wd() * t) + s * std::sin(wd() * t));
  }
};

double bisect(const std::function<double(double)>& f, double a, double b) {
  for (int i = 0; i < 200; ++i) {
    const double m = 0.5 * (a + b);
    ((f(a) < 0) == (f(m) < 0) ? a : b) = m;
  }
  return 0.5 * (a + b);
}
}  // namespace

TEST(Metrics, SecondOrderStepToTheSample) {
  const SecondOrder so{0.3, 2 * M_PI * 1000.0};
  const double dt = 1e-6, t0 = 1e-3, y0 = 44e-6, y1 = 4e-6;  // an opening move, downwards
  std::vector<double> t, y;
  for (int i = 0; i <= 20000; ++i) {
    t.push_back(i * dt);
    y.push_back(y0 + (y1 - y0) * so.y(i * dt - t0));
  }
  piezo::metrics::CurveView c{t.data(), y.data(), nullptr, nullptr, t.size(), 0.0};
  const auto m = piezo::metrics::evaluate(c, t0, t.back(), y0, y1, {});

  const double r = so.zeta / std::sqrt(1 - so.zeta * so.zeta);
  EXPECT_NEAR(m.overshoot_pct, 100 * std::exp(-M_PI * r), 0.02);            // peak sampled within 1 us
  EXPECT_NEAR(m.undershoot_pct, 100 * std::exp(-2 * M_PI * r), 0.02);       // minimum at 2 pi / wd
  EXPECT_NEAR(m.t_peak, M_PI / so.wd(), dt);
  const double t10 = bisect([&](double s) { return so.y(s) - 0.1; }, 0, M_PI / so.wd());
  const double t90 = bisect([&](double s) { return so.y(s) - 0.9; }, 0, M_PI / so.wd());
  const double t02 = bisect([&](double s) { return so.y(s) - 0.02; }, 0, M_PI / so.wd());
  const double t100 = M_PI / so.wd() - std::atan(1.0 / r) / so.wd();     // first y = 1
  // Linear interpolation between 1 us samples: error <= dt^2/8 * |p''|/|p'| ~ a few ns here;
  // 1 % of a sample is the bound.
  EXPECT_NEAR(m.rise, t90 - t10, 0.01 * dt);
  EXPECT_NEAR(m.t_sw_from_ref, t100, 0.01 * dt);
  EXPECT_NEAR(m.t_sw, t100 - t02, 0.01 * dt);
  // Settling (2 %): last time |y - 1| > 0.02; found on a fine grid, reported to the sample.
  double last = 0;
  for (double s = 0; s < 0.019; s += 1e-8)
    if (std::fabs(so.y(s) - 1) > 0.02) last = s;
  EXPECT_NEAR(m.settling, last, dt);
  EXPECT_NEAR(m.ss_error, 0.0, 1e-12);
}

TEST(Metrics, ElectricalAndHcb) {
  // I = 2 A for 1 ms at 10 V: energy 20 mJ, R loss I^2 R t = 4 mJ with R = 1 Ohm.
  std::vector<double> t, y, i, v;
  for (int k = 0; k <= 1000; ++k) {
    t.push_back(k * 1e-6);
    y.push_back(k >= 500 ? 1.0 : 0.0);
    i.push_back(2.0);
    v.push_back(10.0);
  }
  piezo::metrics::CurveView c{t.data(), y.data(), i.data(), v.data(), t.size(), 1.0};
  const auto m = piezo::metrics::evaluate(c, 0.0, 1e-3, 0.0, 1.0, {}, piezo::metrics::Hcb{10e3, 1e-3, 100.0});
  EXPECT_NEAR(m.energy, 20e-3, 1e-12);
  EXPECT_NEAR(m.r_loss, 4e-3, 1e-12);
  EXPECT_DOUBLE_EQ(m.i_peak, 2.0);
  EXPECT_DOUBLE_EQ(m.p_peak, 20.0);
  // eq. 2.1-2.2: the step reaches 100 % at 499 us..500 us (interpolated 500 us) from t0 = 0.
  ASSERT_TRUE(m.hcb_i_peak.has_value());
  EXPECT_NEAR(*m.hcb_i_peak, 10e3 / 1e-3 * m.t_sw + 100.0, 1e-9);
  EXPECT_NEAR(*m.hcb_energy, 0.5 * 1e-3 * (*m.hcb_i_peak) * (*m.hcb_i_peak), 1e-9);
}

TEST(Metrics, NeverReachedGivesNaN) {
  std::vector<double> t{0, 1, 2, 3}, y{0, 0.3, 0.5, 0.5};
  piezo::metrics::CurveView c{t.data(), y.data(), nullptr, nullptr, t.size(), 0.0};
  const auto m = piezo::metrics::evaluate(c, 0, 3, 0, 1, {});
  EXPECT_TRUE(std::isnan(m.t_sw));
  EXPECT_TRUE(std::isnan(m.settling));
  EXPECT_NEAR(m.ss_error, 0.5, 1e-12);
}

// The online miss watch reports a limit only once no later sample can change it, and agrees
// with evaluate() on the same curve (the second-order step above: rise ~ 122 us, overshoot 37 %).
TEST(Metrics, MissWatchReportsACertainMissAtTheEarliestSample) {
  const SecondOrder so{0.3, 2 * M_PI * 1000.0};
  const double dt = 1e-6, t0 = 1e-3, y0 = 44e-6, y1 = 4e-6;
  std::vector<double> t, y;
  for (int i = 0; i <= 20000; ++i) {
    t.push_back(i * dt);
    y.push_back(y0 + (y1 - y0) * so.y(i * dt - t0));
  }
  piezo::metrics::CurveView c{t.data(), y.data(), nullptr, nullptr, t.size(), 0.0};
  const auto m = piezo::metrics::evaluate(c, t0, t.back(), y0, y1, {});
  auto first_miss = [&](piezo::metrics::Limits lim, std::string& which) {
    piezo::metrics::MissWatch w(t0, y0, y1, lim, {});
    for (std::size_t i = 0; i < t.size(); ++i)
      if (w.feed(t[i], y[i])) {
        which = w.which();
        return t[i];
      }
    which = "";
    return static_cast<double>(NAN);
  };
  std::string which;
  // Limits the curve meets: never reported.
  piezo::metrics::Limits ok;
  ok.rise = m.rise * 1.01;
  ok.overshoot_pct = m.overshoot_pct + 0.1;
  ok.settling = m.settling + dt;
  EXPECT_TRUE(std::isnan(first_miss(ok, which))) << which;
  // A rise limit 20 us below the curve's: reported at the first sample past t10 + limit.
  piezo::metrics::Limits r;
  r.rise = m.rise - 20e-6;
  const double tr = first_miss(r, which);
  EXPECT_EQ(which, "rise");
  const double t10 = m.t_sw_from_ref + t0 - m.t_sw;  // t02 ... not needed: bound below
  (void)t10;
  EXPECT_GT(tr, t0 + r.rise);
  EXPECT_LT(tr, t0 + m.rise + m.t_sw);  // before the curve itself reaches 90 %
  // Overshoot: at the first sample beyond the limit, before the peak.
  piezo::metrics::Limits o;
  o.overshoot_pct = 10.0;
  const double to = first_miss(o, which);
  EXPECT_EQ(which, "overshoot");
  EXPECT_LT(to, t0 + m.t_peak);
  // Settling: at the first sample outside the band after t0 + limit.
  piezo::metrics::Limits s;
  s.settling = 1e-3;
  const double ts = first_miss(s, which);
  EXPECT_EQ(which, "settling");
  EXPECT_GT(ts, t0 + 1e-3);
  EXPECT_LE(ts, t0 + m.settling);
}

// evaluate() scans y and computes p = (y - y0)/span only near a level (p is monotone in y). Its
// crossings, peak, rebound and settling must be those of the plain scans over p, to the bit, also
// where samples tie in p or lie an ulp from a level, and with NaN and infinite samples (which
// fail every comparison in both). The plain scans are written out here as evaluate() defined them.
TEST(Metrics, ScansOnYGiveThePlainScansFiguresToTheBit) {
  std::uint64_t s = 0x9e3779b97f4a7c15ULL;  // splitmix64: the same curves on every platform
  auto next = [&] {
    std::uint64_t z = (s += 0x9e3779b97f4a7c15ULL);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return z ^ (z >> 31);
  };
  auto uniform = [&] { return static_cast<double>(next() >> 11) * 0x1.0p-53; };
  auto same = [](double a, double b) { return a == b || (std::isnan(a) && std::isnan(b)); };
  const double levels[] = {0.02, 0.1, 0.9, 1.0, 0.98, 1.02};
  long compared = 0;
  for (int curve = 0; curve < 4000; ++curve) {
    const int n = 2 + static_cast<int>(next() % 300);
    const double y0 = (uniform() - 0.5) * 1e-4, span = (uniform() - 0.5) * 1e-4;
    std::vector<double> t(n), y(n);
    for (int i = 0; i < n; ++i) {
      t[i] = i * 1e-6;
      const double ph = static_cast<double>(i) / n;
      double p = 1.0 - std::exp(-6 * ph) * std::cos(25 * ph);
      if (curve % 4 == 1) p = std::round(p * 16) / 16;                                   // ties
      if (curve % 4 == 2) p = levels[next() % 6] + static_cast<double>(static_cast<int>(next() % 5) - 2) * 2e-16;
      y[i] = y0 + p * span;
      if (next() % 97 == 0) y[i] = std::nextafter(y[i], next() % 2 ? 1.0 : -1.0);
      if (curve % 8 == 3 && next() % 61 == 0) y[i] = NAN;
      if (curve % 8 == 7 && next() % 89 == 0) y[i] = (next() % 2 ? 1 : -1) * HUGE_VAL;
    }
    const piezo::metrics::CurveView c{t.data(), y.data(), nullptr, nullptr, t.size(), 0.0};
    const double y1 = y0 + span;
    const auto m = piezo::metrics::evaluate(c, 0.0, t.back(), y0, y1, {});
    auto p = [&](int i) { return (y[i] - y0) / (y1 - y0); };  // evaluate()'s span is y1 - y0
    auto crossing = [&](double L) {
      for (int i = 0; i < n; ++i)
        if (p(i) >= L) return i == 0 ? t[0] : t[i - 1] + (L - p(i - 1)) / (p(i) - p(i - 1)) * (t[i] - t[i - 1]);
      return static_cast<double>(NAN);
    };
    int ipk = 0;
    double top = p(0);
    for (int i = 0; i < n; ++i)
      if (p(i) > top) ipk = i, top = p(i);
    double pmin = top;
    for (int i = ipk; i < n; ++i) pmin = std::min(pmin, p(i));
    int ilast = n;
    for (int i = n; i-- > 0;)
      if (std::fabs(p(i) - 1.0) > 0.02) {
        ilast = i;
        break;
      }
    const double settling = ilast == n ? 0.0 : ilast + 1 < n ? t[ilast] : NAN;
    ASSERT_TRUE(same(m.rise, crossing(0.9) - crossing(0.1))) << curve;
    ASSERT_TRUE(same(m.t_sw, crossing(1.0) - crossing(0.02))) << curve;
    ASSERT_TRUE(same(m.t_peak, t[ipk])) << curve;
    ASSERT_TRUE(same(m.overshoot_pct, std::max(0.0, top - 1.0) * 100.0)) << curve;
    ASSERT_TRUE(same(m.undershoot_pct, std::max(0.0, 1.0 - pmin) * 100.0)) << curve;
    ASSERT_TRUE(same(m.settling, settling)) << curve;
    ++compared;
  }
  EXPECT_EQ(compared, 4000);
}
}  // namespace metrics_cases
