#include "lti/margins.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <optional>
#include <stdexcept>

namespace piezo::lti {

namespace {

// The frequency variable theta is w*Ts (discrete, z = e^{j theta}) or w/w0 (continuous,
// sigma = j theta).
struct Curve {
  RationalView r;
  bool discrete() const { return r.domain == Domain::discrete; }
  Complex point(double th) const { return discrete() ? std::polar(1.0, th) : Complex(0.0, th); }
  // N and D at the point of theta, in double-double.
  void values(double th, Complex& n, Complex& d) const { poly_eval_accurate_pair(r.num, r.den, point(th), n, d); }
  Complex value(double th) const {
    Complex n, d;
    values(th, n, d);
    return n / d;
  }
  Complex dpoint(double th) const { return discrete() ? Complex(0.0, 1.0) * std::polar(1.0, th) : Complex(0.0, 1.0); }
  double theta_max() const { return discrete() ? M_PI : std::numeric_limits<double>::infinity(); }
  double to_w(double th) const { return discrete() ? th / r.Ts : th * r.w0; }
  // N and D and their derivatives with respect to theta.
  void eval(double th, Complex& n, Complex& dn, Complex& d, Complex& dd) const {
    const Complex x = point(th), dx = dpoint(th);
    poly_eval_d(r.num, x, n, dn);
    poly_eval_d(r.den, x, d, dd);
    poly_eval_accurate_pair(r.num, r.den, x, n, d);  // the value needs the precision, the slope does not
    dn *= dx;
    dd *= dx;
  }
};

// sum_i a_i(sigma) b_i(-sigma) over the pairs, as coefficients of sigma (descending, size
// 2n - 1 for operands of size n): the products of crossing_poly without temporaries.
void cross_product(PolyView a, PolyView b, double scale, std::span<double> out) {
  const std::size_t n = a.size();
  for (std::size_t i = 0; i < n; ++i)
    for (std::size_t j = 0; j < n; ++j) {
      const double bj = ((n - 1 - j) % 2 == 1) ? -b[j] : b[j];  // b(-sigma)
      out[i + j] += scale * a[i] * bj;
    }
}

// Crossing polynomial in u = nu^2 for a rational function of sigma (sigma = j nu on the curve):
// magnitude: N(s)N(-s) - l^2 D(s)D(-s), even in sigma; phase: N(s)D(-s) - D(s)N(-s), odd in
// sigma, divided by sigma. Substituting sigma^2 = -u halves the degree, and the crossings are the
// positive real roots u. N and D have the same size n; out gets n coefficients (descending in u),
// the leading ones zero where the parity leaves no term.
void crossing_poly(PolyView N, PolyView D, bool phase, double level, std::span<double> out) {
  const std::size_t n = N.size();
  SmallBuf<double> q(2 * n - 1, 0.0);
  if (phase) {
    cross_product(N, D, 1.0, q.span());
    cross_product(D, N, -1.0, q.span());
  } else {
    cross_product(N, N, 1.0, q.span());
    cross_product(D, D, -level * level, q.span());
  }
  // q[i] multiplies sigma^(deg - i); keep the powers of the right parity.
  const std::size_t deg = q.size() - 1;
  const std::size_t shift = phase ? 1 : 0;  // odd: sigma^(2m+1) -> u^m
  const std::size_t m_count = (deg + 2) / 2 + 1;
  SmallBuf<double> by_power(m_count, 0.0);
  for (std::size_t i = 0; i < q.size(); ++i) {
    const std::size_t pw = deg - i;
    if (pw < shift || (pw - shift) % 2 != 0) continue;
    const std::size_t m = (pw - shift) / 2;
    by_power[m] = q[i] * (m % 2 == 0 ? 1.0 : -1.0);  // sigma^(2m) = (-u)^m
  }
  std::fill(out.begin(), out.end(), 0.0);
  for (std::size_t m = 0; m < m_count && m < out.size(); ++m) out[out.size() - 1 - m] = by_power[m];
}

// The caller's CurvePolys of H, or H's own built into `own`.
const CurvePolys& curve_polys(const RationalView& H, const CurvePolys* given, std::optional<CurvePolys>& own) {
  if (given == nullptr) return own.emplace(H);
  if (given->N.size() != std::max(H.num.size(), H.den.size()))
    throw std::invalid_argument("CurvePolys: size differs from the transfer function's");
  return *given;
}

// A function of u > 0 with the sign of q(u) (descending coefficients): q(u) for u <= 1,
// q(u) / u^deg (Horner on the reversed coefficients in 1/u) above, which neither overflows nor
// loses the leading terms.
double sign_value(PolyView q, double u) {
  double v = 0.0;
  if (u <= 1.0) {
    for (double c : q) v = v * u + c;
  } else {
    const double r = 1.0 / u;
    for (auto it = q.rbegin(); it != q.rend(); ++it) v = v * r + *it;
  }
  return v;
}

// sign_value at n <= 64 ascending points u[] into v[], the Horner loops running over the points
// (independent, so they vectorise).
void sign_values(PolyView q, const double* u, double* v, std::size_t n) {
  const std::size_t split = static_cast<std::size_t>(std::partition_point(u, u + n, [](double x) { return x <= 1.0; }) - u);
  std::array<double, 64> x{};
  for (std::size_t j = 0; j < n; ++j) {
    x[j] = j < split ? u[j] : 1.0 / u[j];
    v[j] = 0.0;
  }
  for (double c : q)
    for (std::size_t j = 0; j < split; ++j) v[j] = v[j] * x[j] + c;
  for (auto it = q.rbegin(); it != q.rend(); ++it)
    for (std::size_t j = split; j < n; ++j) v[j] = v[j] * x[j] + *it;
}

// The root of q in [a, b] (fa = sign_value at a, fb at b, opposite signs) by the Illinois variant
// of regula falsi, to the last bits of u.
double root_in(PolyView q, double a, double b, double fa, double fb) {
  int side = 0;
  for (int it = 0; it < 100; ++it) {
    if (fa == 0.0) return a;
    if (fb == 0.0) return b;
    if (b - a <= 1e-15 * b) break;
    double c = (a * fb - b * fa) / (fb - fa);
    if (!(c > a && c < b)) c = 0.5 * (a + b);
    const double fc = sign_value(q, c);
    if ((fc > 0.0) == (fa > 0.0)) {
      a = c;
      fa = fc;
      if (side == -1) fb *= 0.5;
      side = -1;
    } else {
      b = c;
      fb = fc;
      if (side == 1) fa *= 0.5;
      side = 1;
    }
  }
  return std::abs(fa) < std::abs(fb) ? a : b;
}

// Every distinct root of q (descending in u) bracketed by a change of sign between consecutive
// points of a sub-grid of g (only from + to - with falling_only): on_root(u). A bracket that holds
// a root already found is skipped: when the grid isolates every root in some interval (the
// premise of FeatureGrid), an interval that isolates a root and holds a found one holds that root.
// The signs are computed in blocks: the Horner loops over a block are independent and vectorise.
template <class OnRoot>
void grid_roots(PolyView q, const FeatureGrid& g, bool falling_only, OnRoot&& on_root) {
  constexpr std::size_t kBlock = 64;
  std::array<double, kBlock> vb{};
  std::array<double, 2 * kStackDegree + 2> found{};
  std::size_t nfound = 0;
  const std::span<const double> u = g.u();
  std::size_t seg = 0, next_seg = g.segment_end(0);
  double pu = NAN, pv = NAN;
  for (std::size_t k0 = 0; k0 < u.size(); k0 += kBlock) {
    const std::size_t m = std::min(kBlock, u.size() - k0);
    sign_values(q, u.data() + k0, vb.data(), m);
    for (std::size_t j = 0; j < m; ++j) {
      const std::size_t k = k0 + j;
      if (k == next_seg) {  // a new sub-grid: no bracket across the boundary
        ++seg;
        next_seg = g.segment_end(seg);
        pu = pv = NAN;
      }
      const double uk = u[k], vk = vb[j];
      const bool change = (pv > 0.0 && vk <= 0.0) || (!falling_only && pv < 0.0 && vk >= 0.0);
      if (change && uk > pu) {
        bool seen = false;
        for (std::size_t i = 0; i < nfound && !seen; ++i) seen = found[i] >= pu && found[i] <= uk;
        if (!seen) {
          const double r = root_in(q, pu, uk, pv, vk);
          if (nfound < found.size()) found[nfound++] = r;
          on_root(r);
        }
      }
      pu = uk;
      pv = vk;
    }
  }
}

// True when q (descending in u) has no root in [0, u_lo] nor in [u_hi, infinity): its constant
// (leading) term exceeds twice the sum of the other terms' bounds there (Cauchy-type bounds).
bool no_roots_beyond(PolyView q, double u_lo, double u_hi) {
  const std::size_t d = q.size() - 1;
  double low = 0.0, high = 0.0, x = u_lo, y = 1.0 / u_hi;
  for (std::size_t k = 1; k <= d; ++k, x *= u_lo, y /= u_hi) {
    low += std::abs(q[d - k]) * x;
    high += std::abs(q[k]) * y;
  }
  return std::abs(q[d]) > 2.0 * low && std::abs(q[0]) > 2.0 * high;
}

// Candidate thetas: the positive real roots u of the crossing polynomial, built from L(sigma)
// (continuous) or from L in the w-plane (discrete; theta = 2 atan(nu)). Returns the count.
// Without a grid, the roots come from the companion eigenvalues. With one, from grid_roots, in
// ascending order; the companion eigenvalues are used after all when the bounds of
// no_roots_beyond cannot exclude a root outside the grid's span. `gridded` tells which way they
// came.
std::size_t candidates(const Curve& c, const CurvePolys& sp, bool phase, double level, std::span<double> th,
                       const FeatureGrid* grid, bool& gridded) {
  gridded = false;
  SmallBuf<double> q(sp.N.size(), 0.0);
  crossing_poly(sp.N.span(), sp.D.span(), phase, level, q.span());
  const PolyView qt = poly_trim_view(q.span(), 1e-14);
  if (poly_degree(qt) <= 0) return 0;
  auto to_theta = [&](double u) {
    const double nu = std::sqrt(u);
    return c.discrete() ? 2.0 * std::atan(nu) : nu;
  };
  if (grid != nullptr && no_roots_beyond(qt, grid->lo() * grid->lo(), grid->hi() * grid->hi())) {
    // At most deg q distinct roots, fewer than th holds.
    std::size_t k = 0;
    grid_roots(qt, *grid, false, [&](double u) {
      if (k < th.size() && u > 0.0) th[k++] = u;
    });
    std::sort(th.data(), th.data() + k);
    for (std::size_t i = 0; i < k; ++i) th[i] = to_theta(th[i]);
    gridded = true;
    return k;
  }
  SmallBuf<Complex> u(qt.size());
  const std::size_t nu_count = poly_roots_to(qt, u.span());
  std::size_t k = 0;
  for (std::size_t i = 0; i < nu_count; ++i) {
    if (!(u[i].real() > 0.0) || std::abs(u[i].imag()) > 1e-3 * std::abs(u[i])) continue;
    th[k++] = to_theta(u[i].real());
  }
  return k;
}

// Sum of |coefficients| * |x|^k: bounds |p(x)| and its rounding error.
double abs_sum(PolyView p, double ax) {
  double s = 0.0, r = 1.0;
  for (auto it = p.rbegin(); it != p.rend(); ++it, r *= ax) s += std::abs(*it) * r;
  return s;
}

// Newton's method on f(theta) (magnitude: |N|^2 - l^2 |D|^2; phase: Im(N conj D)), then a check
// of the residual against the size of its terms and their rounding error. NaN if it fails; N and
// D at the returned theta in n_out, d_out.
double refine(const Curve& c, double th, bool phase, double level, Complex& n_out, Complex& d_out) {
  auto f = [&](double t, double& val, double& der, double& size) {
    Complex n, dn, d, dd;
    c.eval(t, n, dn, d, dd);
    n_out = n;
    d_out = d;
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
  // A step below 1e-15 of theta is not taken: theta has converged and f's values are at it.
  bool current = false;
  for (int it = 0; it < 60; ++it) {
    f(th, val, der, size);
    current = true;
    if (val == 0.0 || der == 0.0) break;
    double next = th - val / der;
    if (next <= 0.0) next = th / 2.0;
    if (next > tmax) next = (th + tmax) / 2.0;
    if (std::abs(next - th) <= 1e-15 * std::max(next, 1e-300)) break;
    th = next;
    current = false;
  }
  if (!current) f(th, val, der, size);
  if (!(size > 0.0) || std::abs(val) > size) return NAN;
  return th;
}

// True when |p(x)| is at the rounding level of its own evaluation (a root of p lies on the curve
// there, like Tustin's zeros at z = -1 or an integrator's pole at z = 1).
// `value` is p(x) from poly_eval_accurate.
bool vanishes(PolyView p, Complex value, Complex x) {
  return std::abs(value) <=
         16.0 * std::numeric_limits<double>::epsilon() * static_cast<double>(p.size()) * abs_sum(p, std::abs(x));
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

// Crossings strictly inside (0, theta_max], sorted and unique, written to out; returns the count.
// DC is handled by the caller (every phase polynomial vanishes there, and a loop with |L(0)| = 1
// touches the level without crossing it). Points where N or D vanish (zeros or poles on the
// curve, e.g. Tustin's zeros at z = -1) are not crossings.
// The function's value at each crossing goes to val (same size as out).
// With a grid, the candidates come from it (candidates()); with first_only as well, only
// the lowest crossing is wanted and the refinement stops at the first candidate accepted (they
// come in ascending order, and Newton's method started on a root stays on it). dc: N and D at
// theta = 0 when the caller has them.
std::size_t roots_on_curve(const Curve& c, const CurvePolys& sp, bool phase, double level, std::span<double> out,
                           std::span<Complex> val, const FeatureGrid* grid = nullptr, bool first_only = false,
                           const std::array<Complex, 2>* dc = nullptr) {
  double th_min = 1e-7 * std::min(c.theta_max(), 1.0);
  if (!phase) {
    // |L(0)| at the level (a normalised plant under unity feedback) is a touch, not a crossing; its
    // rounding error alone makes a spurious root near theta0 = sqrt(|f(0)| / f''(0)).
    Complex n0, d0;
    if (dc != nullptr) {
      n0 = (*dc)[0];
      d0 = (*dc)[1];
    } else {
      c.values(0.0, n0, d0);
    }
    const double f0 = std::norm(n0) - level * level * std::norm(d0), s0 = std::norm(n0) + level * level * std::norm(d0);
    if (s0 > 0.0 && std::abs(f0) <= 1e-9 * s0) th_min = std::max(th_min, 1e3 * std::sqrt(std::abs(f0) / s0));
  }
  SmallBuf<double> th(sp.N.size());
  SmallBuf<Complex> v(sp.N.size());
  bool gridded = false;
  const std::size_t nc = candidates(c, sp, phase, level, th.span(), grid, gridded);
  std::size_t k = 0;
  for (std::size_t i = 0; i < nc; ++i) {
    Complex n, d;
    const double t = refine(c, th[i], phase, level, n, d);
    if (!std::isfinite(t) || t <= th_min) continue;
    const Complex x = c.point(t);
    if (vanishes(c.r.num, n, x) || vanishes(c.r.den, d, x)) continue;
    th[k] = t;
    v[k++] = n / d;
    if (first_only && gridded) break;
  }
  // Sort by theta (insertion sort: a handful of entries, values follow their theta).
  for (std::size_t i = 1; i < k; ++i)
    for (std::size_t j = i; j > 0 && th[j] < th[j - 1]; --j) {
      std::swap(th[j], th[j - 1]);
      std::swap(v[j], v[j - 1]);
    }
  std::size_t m = 0;
  for (std::size_t i = 0; i < k; ++i)
    if (m == 0 || th[i] - out[m - 1] > 1e-7 * th[i]) {
      out[m] = th[i];
      val[m++] = v[i];
    }
  return m;
}

// Every gain and phase crossing of L: gain(w, GM) at each -180 deg point, phase(w, PM) at each
// |L| = 1, in increasing frequency; both lists are what all_margins and nearest_margins report.
// With a grid (FeatureGrid of the poles and zeros of L) the crossings come from it.
template <class OnGain, class OnPhase>
void margin_points(const RationalView& L, OnGain&& gain, OnPhase&& phase, const FeatureGrid* grid = nullptr,
                   const CurvePolys* polys = nullptr) {
  L.validate("loop transfer function");
  const Curve c{L};
  std::optional<CurvePolys> own;
  const CurvePolys& sp = curve_polys(L, polys, own);
  const double hz = 1.0 / (2.0 * M_PI);
  // A phase crossing more than 150 dB from 0 dB is not reported: |L| is then below the rounding
  // level of its own evaluation (typically at Nyquist after a ZOH, where |L| -> 0).
  SmallBuf<double> gw(sp.N.size() + 2), gv(sp.N.size() + 2);
  std::size_t ng = 0;
  auto add_gain = [&](double w, Complex v) {
    const double gm = -20.0 * std::log10(std::abs(v));
    if (v.real() < 0.0 && std::abs(gm) <= 150.0) {
      gw[ng] = w * hz;
      gv[ng++] = gm;
    }
  };
  // DC and Nyquist: a finite, non-zero, real negative L there is a -180 deg point too.
  std::array<Complex, 2> dc{};  // N and D at DC, for roots_on_curve too
  for (double th : {0.0, c.discrete() ? M_PI : -1.0}) {
    if (th < 0.0) continue;
    const Complex x = c.point(th);
    Complex nv, dv;
    c.values(th, nv, dv);
    if (th == 0.0) dc = {nv, dv};
    if (vanishes(L.den, dv, x) || vanishes(L.num, nv, x)) continue;
    add_gain(c.to_w(th), nv / dv);
  }
  SmallBuf<double> th(sp.N.size());
  SmallBuf<Complex> val(sp.N.size());
  std::size_t n = roots_on_curve(c, sp, true, 1.0, th.span(), val.span(), grid);
  for (std::size_t i = 0; i < n; ++i) add_gain(c.to_w(th[i]), val[i]);
  // DC first, then the crossings in (0, Nyquist) in order, then Nyquist: sort by frequency.
  for (std::size_t i = 1; i < ng; ++i)
    for (std::size_t j = i; j > 0 && gw[j] < gw[j - 1]; --j) {
      std::swap(gw[j], gw[j - 1]);
      std::swap(gv[j], gv[j - 1]);
    }
  for (std::size_t i = 0; i < ng; ++i) gain(MarginPoint{gv[i], gw[i]});
  n = roots_on_curve(c, sp, false, 1.0, th.span(), val.span(), grid, false, &dc);
  for (std::size_t i = 0; i < n; ++i) {
    const double w = c.to_w(th[i]);
    const Complex v = val[i];
    const double pm = wrap_deg(180.0 + std::arg(v) * 180.0 / M_PI);
    phase(MarginPoint{pm, w * hz}, MarginPoint{pm * M_PI / 180.0 / w, w * hz});
  }
}

}  // namespace

FeatureGrid::FeatureGrid(std::span<const Complex> features) {
  double rmin = HUGE_VAL, rmax = 0.0;
  std::size_t nf = 0;
  for (std::size_t i = 0; i < features.size(); ++i) {
    const Complex r = features[i];
    const double a = std::abs(r);
    // |r| <= 1e-12 counts as r = 0 (an integrator's pole at z = 1 after rounding): on the grid,
    // nu >= 1e-8, log|j nu - r| = log nu to 1e-4, a term without a scale of its own.
    if (!std::isfinite(a) || a <= 1e-12) continue;
    rmin = std::min(rmin, a);
    rmax = std::max(rmax, a);
    // Around a lightly damped feature: |Re r| / 2 apart within 4 |Re r| of its frequency; an
    // earlier feature equal to r or to its conjugate has given the same sub-grid.
    const double damp = std::abs(r.real());
    if (damp >= 0.5 * a || nf >= kPeakMaxFeatures) continue;
    bool twin = false;
    for (std::size_t j = 0; j < i && !twin; ++j)
      twin = std::abs(features[j].real() - r.real()) + std::abs(std::abs(features[j].imag()) - std::abs(r.imag())) <=
             1e-12 * a;
    if (twin) continue;
    ++nf;
    const double centre = std::abs(r.imag()), h = 0.5 * std::max(damp, 1e-12 * a);
    for (int k = -8; k <= 8; ++k) {
      const double nu = std::max(centre + h * k, 1e-12 * a);
      u_[n_++] = nu * nu;
    }
    seg_end_[n_seg_++] = n_;
  }
  if (rmax == 0.0) rmin = rmax = 1.0;
  lo_ = std::max(1e-8, 1e-4 * rmin);
  hi_ = std::min(1e8, 1e4 * rmax);
  // kPeakGridPerDecade a decade within a decade of the features, 3 a decade beyond.
  const double in_lo = std::max(lo_, 0.1 * rmin), in_hi = std::min(hi_, 10.0 * rmax);
  const double fine = std::pow(10.0, 1.0 / kPeakGridPerDecade), coarse = std::pow(10.0, 1.0 / 3.0);
  for (double x = lo_; n_ < u_.size(); x *= x < in_lo || x >= in_hi ? coarse : fine) {
    const double v = std::min(x, hi_);
    u_[n_++] = v * v;
    if (x >= hi_) break;
  }
  seg_end_[n_seg_++] = n_;
}

CurvePolys::CurvePolys(const RationalView& H)
    : N(std::max(H.num.size(), H.den.size()), 0.0), D(std::max(H.num.size(), H.den.size()), 0.0) {
  const std::size_t n = N.size();
  if (H.domain == Domain::discrete) {
    poly_bilinear_to(H.num, n - 1, N.span());
    poly_bilinear_to(H.den, n - 1, D.span());
  } else {
    for (std::size_t i = 0; i < H.num.size(); ++i) N[n - H.num.size() + i] = H.num[i];
    for (std::size_t i = 0; i < H.den.size(); ++i) D[n - H.den.size() + i] = H.den[i];
  }
}

CurvePolys::CurvePolys(PolyView n, PolyView d) : N(n.size()), D(d.size()) {
  if (n.size() != d.size()) throw std::invalid_argument("CurvePolys: N and D of different sizes");
  std::copy(n.begin(), n.end(), N.data());
  std::copy(d.begin(), d.end(), D.data());
}

std::vector<double> magnitude_crossings(const Rational& H, double level) {
  const Curve c{H};
  const CurvePolys sp(c.r);
  std::vector<double> w(sp.N.size());
  SmallBuf<Complex> val(sp.N.size());
  w.resize(roots_on_curve(c, sp, false, level, w, val.span()));
  for (double& t : w) t = c.to_w(t);
  return w;
}

Margins all_margins(const Rational& L) {
  Margins m;
  margin_points(
      L, [&](const MarginPoint& g) { m.gain.push_back(g); },
      [&](const MarginPoint& p, const MarginPoint& d) {
        m.phase.push_back(p);
        m.delay.push_back(d);
      });
  m.gm = nearest_zero(m.gain);
  m.pm = nearest_zero(m.phase);
  m.dm = MarginPoint{std::numeric_limits<double>::infinity(), NAN};
  for (const auto& d : m.delay)
    if (d.value < m.dm.value) m.dm = d;
  return m;
}

namespace {
/// The nearest gain, phase and delay margins among the crossings margin_points finds (on the
/// grid when one is given, else by the eigenvalue route).
NearestMargins nearest_of(const RationalView& L, const FeatureGrid* grid, const CurvePolys* polys) {
  const double inf = std::numeric_limits<double>::infinity();
  NearestMargins m{{inf, NAN}, {inf, NAN}, {inf, NAN}};
  margin_points(
      L, [&](const MarginPoint& g) { if (std::abs(g.value) < std::abs(m.gm.value)) m.gm = g; },
      [&](const MarginPoint& p, const MarginPoint& d) {
        if (std::abs(p.value) < std::abs(m.pm.value)) m.pm = p;
        if (d.value < m.dm.value) m.dm = d;
      },
      grid, polys);
  return m;
}
}  // namespace

NearestMargins nearest_margins_grid(const RationalView& L, const FeatureGrid& grid, const CurvePolys* polys) {
  return nearest_of(L, &grid, polys);
}

NearestMargins nearest_margins(const RationalView& L) { return nearest_of(L, nullptr, nullptr); }

namespace {
// p(sigma) p(-sigma) as a polynomial in u = nu^2 (sigma = j nu): |p|^2 on the curve.
void magnitude_poly(PolyView p, std::span<double> out) {
  SmallBuf<double> zero(p.size(), 0.0);
  crossing_poly(p, zero.span(), false, 0.0, out);
}
// Derivative of p (size n) into out (size n - 1, or one zero when n = 1).
void derivative(PolyView p, std::span<double> d) {
  const std::size_t n = p.size() - 1;
  if (n == 0) {
    d[0] = 0.0;
    return;
  }
  for (std::size_t i = 0; i < n; ++i) d[i] = p[i] * static_cast<double>(n - i);
}
}  // namespace

namespace {
// e = P'Q - PQ' for |H|^2 = P(u)/Q(u) (u = nu^2, section comment of peak_gain in the header):
// its positive real roots are the stationary points of |H| on the curve. Trimmed like the other
// crossing polynomials (the leading terms cancel when P and Q have the same degree).
struct StationaryPoly {
  SmallBuf<double> e;
  PolyView et;
  explicit StationaryPoly(const CurvePolys& sp) : e(2 * sp.N.size(), 0.0) {
    const std::size_t n = sp.N.size();  // |N|^2 and |D|^2 have n coefficients in u
    SmallBuf<double> P(n), Q(n), dP(std::max<std::size_t>(n - 1, 1)), dQ(std::max<std::size_t>(n - 1, 1));
    magnitude_poly(sp.N.span(), P.span());
    magnitude_poly(sp.D.span(), Q.span());
    derivative(P.span(), dP.span());
    derivative(Q.span(), dQ.span());
    e.shrink(dP.size() + n - 1);
    SmallBuf<double> t(e.size(), 0.0);
    poly_mul_to(dP.span(), Q.span(), e.span());
    poly_mul_to(P.span(), dQ.span(), t.span());
    for (std::size_t i = 0; i < e.size(); ++i) e[i] -= t[i];
    et = poly_trim_view(e.span(), 1e-14);
  }
};

// The largest |H| over the candidate thetas, DC, Nyquist (discrete) and infinity (continuous, a
// biproper H); infinite at a pole on the curve. A candidate within 1e-9 of one already seen (the
// same maximum bracketed by two sub-grids) is not evaluated again.
class PeakTracker {
 public:
  explicit PeakTracker(const Curve& c) : c_(c) {
    add(0.0);
    if (c.discrete()) add(M_PI);
  }
  void add_u(double u) {
    const double nu = std::sqrt(u);
    add(c_.discrete() ? 2.0 * std::atan(nu) : nu);
  }
  Peak result() const {
    Peak best = best_;
    if (!c_.discrete() && !std::isinf(best.value)) {  // sigma -> infinity: |H| -> |n0/d0| for a biproper H
      const PolyView nn = poly_trim_view(c_.r.num), d = poly_trim_view(c_.r.den);
      const double inf = nn.size() == d.size() ? std::abs(nn[0] / d[0]) : 0.0;
      if (inf > best.value) best = {inf, std::numeric_limits<double>::infinity()};
    }
    return best;
  }

 private:
  void add(double th) {
    if (std::isinf(best_.value)) return;
    for (std::size_t i = 0; i < n_seen_; ++i)
      if (std::abs(seen_[i] - th) <= 1e-9 * th) return;
    if (n_seen_ < seen_.size()) seen_[n_seen_++] = th;
    Complex nv, dv;
    c_.values(th, nv, dv);
    if (vanishes(c_.r.den, dv, c_.point(th))) {
      best_ = {std::numeric_limits<double>::infinity(), c_.to_w(th) / (2.0 * M_PI)};
      return;
    }
    const double v = std::abs(nv / dv);
    if (v > best_.value) best_ = {v, c_.to_w(th) / (2.0 * M_PI)};
  }
  const Curve& c_;
  Peak best_{-1.0, NAN};
  std::array<double, 64> seen_{};
  std::size_t n_seen_ = 0;
};
}  // namespace

Peak peak_gain(const RationalView& H) {
  H.validate("transfer function");
  const Curve c{H};
  const CurvePolys sp(c.r);
  const StationaryPoly st(sp);
  PeakTracker best(c);
  if (poly_degree(st.et) > 0) {
    SmallBuf<Complex> u(st.et.size());
    const std::size_t nu_count = poly_roots_to(st.et, u.span());
    for (std::size_t i = 0; i < nu_count; ++i)
      if (u[i].real() > 0.0 && std::abs(u[i].imag()) <= 1e-6 * std::abs(u[i])) {
        best.add_u(u[i].real());
      }
  }
  return best.result();
}

Peak peak_gain_grid(const RationalView& H, const FeatureGrid& grid, const CurvePolys* polys) {
  H.validate("transfer function");
  const Curve c{H};
  std::optional<CurvePolys> own;
  const CurvePolys& sp = curve_polys(H, polys, own);
  const StationaryPoly st(sp);
  PeakTracker best(c);
  if (poly_degree(st.et) <= 0) return best.result();
  // Every change of sign of e from + to - (a maximum of |H|^2 in u, hence in theta) is refined.
  grid_roots(st.et, grid, true, [&](double u) { best.add_u(u); });
  return best.result();
}

Peak peak_gain_grid(const RationalView& H, std::span<const Complex> features) {
  return peak_gain_grid(H, FeatureGrid(features));
}

double bandwidth_grid(const RationalView& H, const FeatureGrid& grid, double drop_db, const CurvePolys* polys) {
  const double dc = H.dc_gain();
  if (!std::isfinite(dc) || dc == 0.0) return NAN;
  const double level = std::abs(dc) * std::pow(10.0, -drop_db / 20.0);
  const Curve c{H};
  std::optional<CurvePolys> own;
  const CurvePolys& sp = curve_polys(H, polys, own);
  SmallBuf<double> th(sp.N.size());
  SmallBuf<Complex> val(sp.N.size());
  const std::size_t n = roots_on_curve(c, sp, false, level, th.span(), val.span(), &grid, true);
  return n == 0 ? NAN : c.to_w(th[0]);
}

double bandwidth(const RationalView& H, double drop_db) {
  const double dc = H.dc_gain();
  if (!std::isfinite(dc) || dc == 0.0) return NAN;
  const double level = std::abs(dc) * std::pow(10.0, -drop_db / 20.0);
  const Curve c{H};
  const CurvePolys sp(c.r);
  SmallBuf<double> th(sp.N.size());
  SmallBuf<Complex> val(sp.N.size());
  const std::size_t n = roots_on_curve(c, sp, false, level, th.span(), val.span());
  return n == 0 ? NAN : c.to_w(th[0]);
}

}  // namespace piezo::lti
