#include "lti/margins.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace piezo::lti {

namespace {

// The frequency variable theta is w*Ts (discrete, z = e^{j theta}) or w/w0 (continuous,
// sigma = j theta).
struct Curve {
  const Rational& r;
  bool discrete() const { return r.domain == Domain::discrete; }
  Complex point(double th) const { return discrete() ? std::polar(1.0, th) : Complex(0.0, th); }
  Complex value(double th) const {
    const Complex x = point(th);
    return poly_eval_accurate(r.num, x) / poly_eval_accurate(r.den, x);
  }
  Complex dpoint(double th) const { return discrete() ? Complex(0.0, 1.0) * std::polar(1.0, th) : Complex(0.0, 1.0); }
  double theta_max() const { return discrete() ? M_PI : std::numeric_limits<double>::infinity(); }
  double to_w(double th) const { return discrete() ? th / r.Ts : th * r.w0; }
  // N and D and their derivatives with respect to theta.
  void eval(double th, Complex& n, Complex& dn, Complex& d, Complex& dd) const {
    const Complex x = point(th), dx = dpoint(th);
    poly_eval_d(r.num, x, n, dn);
    poly_eval_d(r.den, x, d, dd);
    n = poly_eval_accurate(r.num, x);  // the value needs the precision, the slope does not
    d = poly_eval_accurate(r.den, x);
    dn *= dx;
    dd *= dx;
  }
};

Poly pad(const Poly& p, std::size_t n) {
  Poly q(n, 0.0);
  for (std::size_t i = 0; i < p.size() && i < n; ++i) q[n - p.size() + i] = p[i];
  return q;
}
// Crossing polynomial in u = nu^2 for a rational function of sigma (sigma = j nu on the curve):
// magnitude: N(s)N(-s) - l^2 D(s)D(-s), even in sigma; phase: N(s)D(-s) - D(s)N(-s), odd in
// sigma, divided by sigma. Substituting sigma^2 = -u halves the degree, and the crossings are the
// positive real roots u.
Poly crossing_poly(const Rational& r, bool phase, double level) {
  const std::size_t n = std::max(r.num.size(), r.den.size());
  const Poly N = pad(r.num, n), D = pad(r.den, n);
  const Poly Nm = poly_reflect_sign(N), Dm = poly_reflect_sign(D);
  const Poly q = phase ? poly_axpby(1.0, poly_mul(N, Dm), -1.0, poly_mul(D, Nm))
                       : poly_axpby(1.0, poly_mul(N, Nm), -level * level, poly_mul(D, Dm));
  // q[i] multiplies sigma^(deg - i); keep the powers of the right parity.
  const std::size_t deg = q.size() - 1;
  const std::size_t shift = phase ? 1 : 0;  // odd: sigma^(2m+1) -> u^m
  std::vector<double> by_power((deg + 2) / 2 + 1, 0.0);
  for (std::size_t i = 0; i < q.size(); ++i) {
    const std::size_t pw = deg - i;
    if (pw < shift || (pw - shift) % 2 != 0) continue;
    const std::size_t m = (pw - shift) / 2;
    by_power[m] = q[i] * (m % 2 == 0 ? 1.0 : -1.0);  // sigma^(2m) = (-u)^m
  }
  return Poly(by_power.rbegin(), by_power.rend());
}

// Candidate thetas: the positive real roots u of the crossing polynomial, built from L(sigma)
// (continuous) or from L in the w-plane (discrete; theta = 2 atan(nu)).
std::vector<double> candidates(const Curve& c, bool phase, double level) {
  std::vector<double> th;
  Poly q;
  if (c.discrete()) {
    const std::size_t n = std::max(c.r.num.size(), c.r.den.size()) - 1;
    Rational w = c.r;
    w.domain = Domain::continuous;
    w.num = poly_bilinear(c.r.num, n);
    w.den = poly_bilinear(c.r.den, n);
    q = crossing_poly(w, phase, level);
  } else {
    q = crossing_poly(c.r, phase, level);
  }
  q = poly_trim(q, 1e-14);
  if (poly_degree(q) <= 0) return th;
  for (const Complex& u : poly_roots(q)) {
    if (!(u.real() > 0.0) || std::abs(u.imag()) > 1e-3 * std::abs(u)) continue;
    const double nu = std::sqrt(u.real());
    th.push_back(c.discrete() ? 2.0 * std::atan(nu) : nu);
  }
  return th;
}

// Sum of |coefficients| * |x|^k: bounds |p(x)| and its rounding error.
double abs_sum(const Poly& p, double ax) {
  double s = 0.0, r = 1.0;
  for (auto it = p.rbegin(); it != p.rend(); ++it, r *= ax) s += std::abs(*it) * r;
  return s;
}

// Newton's method on f(theta) (magnitude: |N|^2 - l^2 |D|^2; phase: Im(N conj D)), then a check
// of the residual against the size of its terms and their rounding error. NaN if it fails.
double refine(const Curve& c, double th, bool phase, double level) {
  auto f = [&](double t, double& val, double& der, double& size) {
    Complex n, dn, d, dd;
    c.eval(t, n, dn, d, dd);
    const double ax = std::abs(c.point(t));
    // Error bounds of the double-double evaluation: eps |p| + n eps^2 sum|p_k x^k|.
    constexpr double eps = std::numeric_limits<double>::epsilon();
    const double en = 4.0 * eps * std::abs(n) + 16.0 * eps * eps * abs_sum(c.r.num, ax) * c.r.num.size();
    const double ed = 4.0 * eps * std::abs(d) + 16.0 * eps * eps * abs_sum(c.r.den, ax) * c.r.den.size();
    if (!phase) {
      val = std::norm(n) - level * level * std::norm(d);
      der = 2.0 * (std::conj(n) * dn).real() - level * level * 2.0 * (std::conj(d) * dd).real();
      size = 1e-8 * (std::norm(n) + level * level * std::norm(d)) + 2.0 * (std::abs(n) * en + level * level * std::abs(d) * ed);
    } else {
      val = (n * std::conj(d)).imag();
      der = (dn * std::conj(d) + n * std::conj(dd)).imag();
      size = 1e-8 * std::abs(n) * std::abs(d) + std::abs(n) * ed + std::abs(d) * en;
    }
  };
  const double tmax = c.theta_max();
  double val = 0, der = 0, size = 0;
  for (int it = 0; it < 60; ++it) {
    f(th, val, der, size);
    if (val == 0.0 || der == 0.0) break;
    double next = th - val / der;
    if (next <= 0.0) next = th / 2.0;
    if (next > tmax) next = (th + tmax) / 2.0;
    const double moved = std::abs(next - th);
    th = next;
    if (moved <= 1e-15 * std::max(th, 1e-300)) break;
  }
  f(th, val, der, size);
  if (!(size > 0.0) || std::abs(val) > size) return NAN;
  return th;
}

// True when |p(x)| is at the rounding level of its own evaluation (a root of p lies on the curve
// there, like Tustin's zeros at z = -1 or an integrator's pole at z = 1).
bool vanishes(const Poly& p, Complex x) {
  return std::abs(poly_eval_accurate(p, x)) <=
         16.0 * std::numeric_limits<double>::epsilon() * static_cast<double>(p.size()) * abs_sum(p, std::abs(x));
}

// Crossings strictly inside (0, theta_max]: DC is handled by the caller (every phase polynomial
// vanishes there, and a loop with |L(0)| = 1 touches the level without crossing it). Points where
// N or D vanish (zeros or poles on the curve, e.g. Tustin's zeros at z = -1) are not crossings.
std::vector<double> roots_on_curve(const Curve& c, bool phase, double level) {
  std::vector<double> out;
  double th_min = 1e-7 * std::min(c.theta_max(), 1.0);
  if (!phase) {
    // |L(0)| at the level (a normalised plant under unity feedback) is a touch, not a crossing; its
    // rounding error alone makes a spurious root near theta0 = sqrt(|f(0)| / f''(0)).
    const Complex n0 = poly_eval_accurate(c.r.num, c.point(0.0)), d0 = poly_eval_accurate(c.r.den, c.point(0.0));
    const double f0 = std::norm(n0) - level * level * std::norm(d0), s0 = std::norm(n0) + level * level * std::norm(d0);
    if (s0 > 0.0 && std::abs(f0) <= 1e-9 * s0) th_min = std::max(th_min, 1e3 * std::sqrt(std::abs(f0) / s0));
  }
  for (double th : candidates(c, phase, level)) {
    const double t = refine(c, th, phase, level);
    if (!std::isfinite(t) || t <= th_min) continue;
    const Complex x = c.point(t);
    if (vanishes(c.r.num, x) || vanishes(c.r.den, x)) continue;
    out.push_back(t);
  }
  std::sort(out.begin(), out.end());
  std::vector<double> uniq;
  for (double t : out)
    if (uniq.empty() || t - uniq.back() > 1e-7 * t) uniq.push_back(t);
  return uniq;
}

double wrap_deg(double a) {
  while (a > 180.0) a -= 360.0;
  while (a <= -180.0) a += 360.0;
  return a;
}

MarginPoint nearest_zero(const std::vector<MarginPoint>& v) {
  MarginPoint best{std::numeric_limits<double>::infinity(), NAN};
  for (const auto& m : v)
    if (std::abs(m.value) < std::abs(best.value)) best = m;
  return best;
}

}  // namespace

std::vector<double> magnitude_crossings(const Rational& H, double level) {
  const Curve c{H};
  std::vector<double> w;
  for (double t : roots_on_curve(c, false, level)) w.push_back(c.to_w(t));
  return w;
}

Margins all_margins(const Rational& L) {
  L.validate("loop transfer function");
  const Curve c{L};
  Margins m;
  const double hz = 1.0 / (2.0 * M_PI);
  // A phase crossing more than 150 dB from 0 dB is not reported: |L| is then below the rounding
  // level of its own evaluation (typically at Nyquist after a ZOH, where |L| -> 0).
  auto add_gain = [&](double w, Complex v) {
    const double gm = -20.0 * std::log10(std::abs(v));
    if (v.real() < 0.0 && std::abs(gm) <= 150.0) m.gain.push_back({gm, w * hz});
  };
  // DC and Nyquist: a finite, non-zero, real negative L there is a -180 deg point too.
  for (double th : {0.0, c.discrete() ? M_PI : -1.0}) {
    if (th < 0.0) continue;
    const Complex x = c.point(th);
    if (vanishes(L.den, x) || vanishes(L.num, x)) continue;
    add_gain(c.to_w(th), c.value(th));
  }
  for (double th : roots_on_curve(c, true, 1.0)) add_gain(c.to_w(th), c.value(th));
  std::sort(m.gain.begin(), m.gain.end(), [](const MarginPoint& a, const MarginPoint& b) { return a.freq_hz < b.freq_hz; });
  for (double th : roots_on_curve(c, false, 1.0)) {
    const double w = c.to_w(th);
    const Complex v = c.value(th);
    const double pm = wrap_deg(180.0 + std::arg(v) * 180.0 / M_PI);
    m.phase.push_back({pm, w * hz});
    m.delay.push_back({pm * M_PI / 180.0 / w, w * hz});
  }
  m.gm = nearest_zero(m.gain);
  m.pm = nearest_zero(m.phase);
  m.dm = MarginPoint{std::numeric_limits<double>::infinity(), NAN};
  for (const auto& d : m.delay)
    if (d.value < m.dm.value) m.dm = d;
  return m;
}

namespace {
// p(sigma) p(-sigma) as a polynomial in u = nu^2 (sigma = j nu): |p|^2 on the curve.
Poly magnitude_poly(const Poly& p) {
  Rational r;
  r.domain = Domain::continuous;
  r.num = p;
  r.den = {0.0};
  return crossing_poly(r, false, 0.0);
}
Poly derivative(const Poly& p) {
  Poly d;
  const std::size_t n = p.size() - 1;
  for (std::size_t i = 0; i < n; ++i) d.push_back(p[i] * static_cast<double>(n - i));
  return d.empty() ? Poly{0.0} : d;
}
}  // namespace

Peak peak_gain(const Rational& H) {
  H.validate("transfer function");
  const Curve c{H};
  Poly N = H.num, D = H.den;
  if (c.discrete()) {
    const std::size_t n = std::max(N.size(), D.size()) - 1;
    N = poly_bilinear(N, n);
    D = poly_bilinear(D, n);
  }
  const Poly P = magnitude_poly(N), Q = magnitude_poly(D);
  const Poly e = poly_trim(poly_axpby(1.0, poly_mul(derivative(P), Q), -1.0, poly_mul(P, derivative(Q))), 1e-14);
  std::vector<double> th{0.0};
  if (c.discrete()) th.push_back(M_PI);
  if (poly_degree(e) > 0)
    for (const Complex& u : poly_roots(e))
      if (u.real() > 0.0 && std::abs(u.imag()) <= 1e-6 * std::abs(u)) {
        const double nu = std::sqrt(u.real());
        th.push_back(c.discrete() ? 2.0 * std::atan(nu) : nu);
      }
  Peak best{-1.0, NAN};
  for (double t : th) {
    if (vanishes(H.den, c.point(t))) return {std::numeric_limits<double>::infinity(), c.to_w(t) / (2.0 * M_PI)};
    const double v = std::abs(c.value(t));
    if (v > best.value) best = {v, c.to_w(t) / (2.0 * M_PI)};
  }
  if (!c.discrete()) {  // sigma -> infinity: |H| -> |n0/d0| for a biproper H
    const Poly n = poly_trim(H.num), d = poly_trim(H.den);
    const double inf = n.size() == d.size() ? std::abs(n[0] / d[0]) : 0.0;
    if (inf > best.value) best = {inf, std::numeric_limits<double>::infinity()};
  }
  return best;
}

double bandwidth(const Rational& H, double drop_db) {
  const double dc = H.dc_gain();
  if (!std::isfinite(dc) || dc == 0.0) return NAN;
  const double level = std::abs(dc) * std::pow(10.0, -drop_db / 20.0);
  const auto w = magnitude_crossings(H, level);
  return w.empty() ? NAN : w.front();
}

}  // namespace piezo::lti
