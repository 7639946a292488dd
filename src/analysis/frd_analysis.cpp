// The loop on a measured frequency response (plant type "frd"): margins and peaks from the data.
#include <cmath>
#include <algorithm>
#include <limits>
#include <utility>
#include <stdexcept>

#include <fmt/format.h>

#include "analysis/loop_analysis.hpp"
#include "lti/discretize.hpp"

namespace piezo::analysis {
namespace {

constexpr double kDeg = 180.0 / M_PI;

// Phase in degrees, unwrapped along the grid (steps below 180 deg), starting in (-180, 180].
std::vector<double> unwrapped_phase(const std::vector<BodeRow>& rows) {
  std::vector<double> ph(rows.size());
  for (std::size_t i = 0; i < rows.size(); ++i) {
    double p = std::arg(rows[i].L) * kDeg;
    if (i > 0) p += 360.0 * std::round((ph[i - 1] - p) / 360.0);
    ph[i] = p;
  }
  return ph;
}

// The cubic through the four points around [x_i, x_i+1] (Lagrange; fewer points on a shorter
// grid), at xq: the data between its points, to O(h^4) in the spacing h.
double interp(const std::vector<double>& x, const std::vector<double>& y, std::size_t i, double xq) {
  const std::size_t n = x.size();
  std::size_t a = i > 0 ? i - 1 : 0;
  const std::size_t b = std::min(n - 1, a + 3);
  if (b - a < 3) a = b >= 3 ? b - 3 : 0;
  double sum = 0.0;
  for (std::size_t j = a; j <= b; ++j) {
    double l = 1.0;
    for (std::size_t k = a; k <= b; ++k)
      if (k != j) l *= (xq - x[k]) / (x[j] - x[k]);
    sum += y[j] * l;
  }
  return sum;
}

// Where the interpolated y crosses `target` in [x_i, x_i+1] (y_i and y_i+1 on either side): bisection.
double crossing(const std::vector<double>& x, const std::vector<double>& y, std::size_t i, double target) {
  double lo = x[i], hi = x[i + 1];
  const bool rising = y[i + 1] > y[i];
  for (int k = 0; k < 100 && hi - lo > 1e-15 * std::fabs(hi) + 1e-15; ++k) {
    const double mid = 0.5 * (lo + hi);
    ((interp(x, y, i, mid) < target) == rising ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

// The largest g(L) and where it is (x = ln f): the largest point, refined by golden sections
// between its neighbours on L interpolated by cubics (its real and imaginary parts; L is smoother
// than |S| or |T|, whose peaks are sharper than L's features).
template <class G>
std::pair<double, double> peak(const std::vector<double>& x, const std::vector<double>& re, const std::vector<double>& im,
                               G g) {
  std::size_t k = 0;
  std::vector<double> y(x.size());
  for (std::size_t i = 0; i < x.size(); ++i) {
    y[i] = g(lti::Complex(re[i], im[i]));
    if (y[i] > y[k]) k = i;
  }
  if (k == 0 || k + 1 == y.size()) return {y[k], x[k]};
  auto f = [&](double xq) {
    const std::size_t i = xq < x[k] ? k - 1 : k;
    return g(lti::Complex(interp(x, re, i, xq), interp(x, im, i, xq)));
  };
  double a = x[k - 1], b = x[k + 1];
  const double gr = 0.5 * (std::sqrt(5.0) - 1.0);
  for (int it = 0; it < 100 && b - a > 1e-14 * std::fabs(b) + 1e-14; ++it) {
    const double c = b - gr * (b - a), d = a + gr * (b - a);
    if (f(c) > f(d)) b = d;
    else a = c;
  }
  const double xm = 0.5 * (a + b), ym = f(xm);
  return ym > y[k] ? std::pair{ym, xm} : std::pair{y[k], x[k]};
}

// Crossings between neighbouring points, interpolated by cubics in log f: |L| in dB through 0
// (phase margins) and the unwrapped phase through -180 + 360 k (gain margins).
lti::Margins data_margins(const std::vector<BodeRow>& rows) {
  lti::Margins m;
  const std::vector<double> ph = unwrapped_phase(rows);
  std::vector<double> db(rows.size()), lf(rows.size());
  for (std::size_t i = 0; i < rows.size(); ++i) {
    db[i] = 20.0 * std::log10(std::abs(rows[i].L));
    lf[i] = std::log(rows[i].f_hz);
  }
  for (std::size_t i = 0; i + 1 < rows.size(); ++i) {
    if ((db[i] >= 0.0) != (db[i + 1] >= 0.0)) {
      const double x = crossing(lf, db, i, 0.0), f = std::exp(x);
      double pm = 180.0 + interp(lf, ph, i, x);
      pm -= 360.0 * std::ceil((pm - 180.0) / 360.0);  // to (-180, 180]
      m.phase.push_back({pm, f});
      m.delay.push_back({pm / kDeg / (2.0 * M_PI * f), f});
    }
    const double lo = std::min(ph[i], ph[i + 1]), hi = std::max(ph[i], ph[i + 1]);
    if (hi == lo) continue;
    for (double k = std::ceil((lo + 180.0) / 360.0); -180.0 + 360.0 * k <= hi; k += 1.0) {
      const double target = -180.0 + 360.0 * k;
      if (target == ph[i + 1]) continue;  // counted with the next interval
      const double x = crossing(lf, ph, i, target);
      m.gain.push_back({-interp(lf, db, i, x), std::exp(x)});
    }
  }
  const double inf = std::numeric_limits<double>::infinity();
  m.gm = m.pm = m.dm = {inf, NAN};
  for (const auto& g : m.gain)
    if (std::fabs(g.value) < std::fabs(m.gm.value)) m.gm = g;
  for (const auto& p : m.phase)
    if (std::fabs(p.value) < std::fabs(m.pm.value)) m.pm = p;
  for (const auto& d : m.delay)
    if (d.value < m.dm.value) m.dm = d;
  return m;
}

}  // namespace

FrdAnalysis analyze_frd(const Scenario& sc, const AnalysisOptions& opt) {
  if (!sc.linear_plant || !sc.linear_plant->measured())
    throw std::invalid_argument("analyze_frd: the plant is not a measured frequency response (plant.type frd)");
  opt.validate();
  const LinearPlant& lp = *sc.linear_plant;
  const control::Controller& ctrl = sc.controller;
  if (ctrl.structure() != control::Structure::feedback)
    throw std::invalid_argument("controller: a feed-forward controller closes no loop; the margins of a measured plant need feedback");
  FrdAnalysis r;
  r.options = opt;
  const bool discrete = opt.loop.domain == lti::Domain::discrete;
  const double Ts = ctrl.sample_time(), tau = ctrl.computation_delay(), nyquist_hz = 0.5 / Ts;
  const int d = opt.loop.plant_delay_samples;
  if (!discrete && (tau > 0.0 || d != 0 || ctrl.delay_samples() != 0))
    throw std::invalid_argument("analysis.domain continuous: delays (controller.computation_delay, delay_samples) need the "
                                "discrete domain");
  const lti::Rational Cz = ctrl.transfer_function();
  const lti::Rational C = discrete ? Cz : lti::d2c_tustin(Cz, 1.0);
  std::size_t above = 0;
  for (std::size_t i = 0; i < lp.frd_f_hz.size(); ++i) {
    const double f = lp.frd_f_hz[i], w = 2.0 * M_PI * f;
    if (discrete && f >= nyquist_hz) {
      ++above;
      continue;
    }
    BodeRow b;
    b.f_hz = f;
    b.Gc = lp.frd_G[i];
    b.G = b.Gc;
    if (discrete) {  // ZOH, computation delay, whole-sample delays
      const lti::Complex jwT(0.0, w * Ts);
      b.G *= (1.0 - std::exp(-jwT)) / jwT * std::exp(lti::Complex(0.0, -w * (tau + d * Ts)));
    }
    b.C = C.at(w);
    b.L = b.C * b.G;
    b.S = 1.0 / (1.0 + b.L);
    b.T = b.L * b.S;
    r.bode.push_back(b);
  }
  if (r.bode.size() < 2)
    throw std::invalid_argument(fmt::format("plant.file: fewer than two points below the Nyquist frequency {:g} Hz", nyquist_hz));
  r.f_min_hz = r.bode.front().f_hz;
  r.f_max_hz = r.bode.back().f_hz;
  r.margins = data_margins(r.bode);
  // Peaks of |S|, |T| and |S + (sigma - 1)/2| (the disk margin's alpha_max is 1 over the last).
  const double sigma = opt.report.disk_skew;
  std::vector<double> lf, re, im;
  for (const auto& b : r.bode) {
    lf.push_back(std::log(b.f_hz));
    re.push_back(b.L.real());
    im.push_back(b.L.imag());
  }
  const auto ps = peak(lf, re, im, [](lti::Complex L) { return std::abs(1.0 / (1.0 + L)); });
  const auto pt = peak(lf, re, im, [](lti::Complex L) { return std::abs(L / (1.0 + L)); });
  const auto ph = peak(lf, re, im, [sigma](lti::Complex L) { return std::abs(1.0 / (1.0 + L) + (sigma - 1.0) / 2.0); });
  r.sensitivity_peak = {ps.first, std::exp(ps.second)};
  r.closed_loop_peak = {pt.first, std::exp(pt.second)};
  // With a stable open loop a negative margin means an unstable closed loop (Nyquist): the
  // peaks then mean nothing and the disk margin is 0, as the model path reports it.
  r.margins_positive = !(r.margins.gm.value < 0.0) && !(r.margins.pm.value < 0.0);
  r.disk_margin = lti::disk_of(r.margins_positive ? 1.0 / ph.first : 0.0, sigma);
  if (r.margins_positive) r.disk_margin.w_rad_s = 2.0 * M_PI * std::exp(ph.second);
  r.notes.push_back(fmt::format(
      "measured plant ({} points, {:g} to {:g} Hz): margins and peaks from the data, interpolated between its points "
      "by cubics in log f; they assume a stable open loop (stability, poles and step responses need a model)",
      r.bode.size(), r.f_min_hz, r.f_max_hz));
  if (!r.margins_positive)
    r.notes.push_back("a negative margin: with a stable open loop the closed loop is unstable (disk margin 0)");
  if (discrete)
    r.notes.push_back(fmt::format("discrete loop: G(jw) times the ZOH (1 - e^(-jwTs))/(jwTs) and the delays{}", 
                                  above ? fmt::format("; {} point(s) at or above Nyquist ({:g} Hz) left out", above, nyquist_hz) : ""));
  return r;
}

}  // namespace piezo::analysis
