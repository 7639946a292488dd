#include "metrics/move_metrics.hpp"

#include <algorithm>
#include <cmath>

namespace piezo::metrics {

namespace {

/// The samples' p(i) = (y_i - y0)/span as evaluate() defines them, with the scans over many
/// samples done on y: p is a monotone function of y (non-decreasing for span > 0, non-increasing
/// below), so a sample whose y lies clearly (by `margin`, far beyond the rounding of p) on one
/// side of a level's y cannot change the scan's answer, and p is computed only for the others.
/// Every answer is the one of the plain scan over p, to the bit (NaN samples included: they
/// fail every comparison in both).
struct Progress {
  const double* y;
  double y0, span, dir, margin;
  Progress(const double* y_, double y0_, double span_)
      : y(y_), y0(y0_), span(span_), dir(span_ > 0 ? 1.0 : -1.0),
        margin(1e-9 * (std::fabs(y0_) + 2.0 * std::fabs(span_))) {}
  double p(std::size_t i) const { return (y[i] - y0) / span; }
  /// y of the level L (approximately; the margin covers its rounding).
  double y_of(double L) const { return y0 + L * span; }
  /// First i in [a, b) with p(i) >= L, or b.
  std::size_t first_at_least(double L, std::size_t a, std::size_t b) const {
    const double yl = y_of(L) - dir * margin;  // dir (y - yl) < 0: p < L for certain
    for (std::size_t i = a; i < b; ++i)
      if (!(dir * (y[i] - yl) < 0.0) && p(i) >= L) return i;
    return b;
  }
  /// The first index of the largest p in [a, b) and that p (the plain scan: update on p > top).
  std::pair<std::size_t, double> top(std::size_t a, std::size_t b) const {
    std::size_t ipk = a;
    double p_top = p(a), y_top = y[a];
    for (std::size_t i = a; i < b; ++i) {
      // p(i) <= p(y_top) <= p_top unless y[i] lies beyond y_top in the direction of the move.
      if (!(dir * (y[i] - y_top) > 0.0)) continue;
      y_top = y[i];
      const double pv = p(i);
      if (pv > p_top) ipk = i, p_top = pv;
    }
    return {ipk, p_top};
  }
  /// min(start, p(i) for i in [a, b)) (std::min in index order).
  double bottom(double start, std::size_t a, std::size_t b) const {
    double pmin = start, y_bot = y[a];
    for (std::size_t i = a; i < b; ++i) {
      if (!(dir * (y[i] - y_bot) < 0.0) && i != a) continue;
      if (i != a) y_bot = y[i];
      pmin = std::min(pmin, p(i));
    }
    return pmin;
  }
  /// The last i in [a, b) with |p(i) - 1| > band, or b.
  std::size_t last_outside(double band, std::size_t a, std::size_t b) const {
    const double lo = std::min(y_of(1.0 - band), y_of(1.0 + band)) + margin;
    const double hi = std::max(y_of(1.0 - band), y_of(1.0 + band)) - margin;
    for (std::size_t i = b; i-- > a;)
      if (!(y[i] > lo && y[i] < hi) && std::fabs(p(i) - 1.0) > band) return i;
    return b;
  }
};

}  // namespace

MoveMetrics evaluate(const CurveView& c, double t0, double t_end, double y0, double y1, const Options& opt,
                     const std::optional<Hcb>& hcb) {
  MoveMetrics m;
  m.t_start = t0;
  m.x_start = y0;
  m.x_end = y1;
  const double span = y1 - y0;
  if (c.n == 0 || span == 0.0) return m;
  const auto first = static_cast<std::size_t>(std::lower_bound(c.t, c.t + c.n, t0) - c.t);
  const auto last = static_cast<std::size_t>(std::upper_bound(c.t, c.t + c.n, t_end) - c.t);  // exclusive
  if (first >= last) return m;
  const Progress pr(c.y, y0, span);
  auto p = [&](std::size_t i) { return pr.p(i); };
  // First crossing of level L, interpolated; NaN if never.
  auto crossing = [&](double L) {
    const std::size_t i = pr.first_at_least(L, first, last);
    if (i == last) return static_cast<double>(NAN);
    if (i == first) return c.t[i];
    const double a = (L - p(i - 1)) / (p(i) - p(i - 1));
    return c.t[i - 1] + a * (c.t[i] - c.t[i - 1]);
  };
  const double t10 = crossing(0.1), t90 = crossing(0.9), t100 = crossing(1.0), t02 = crossing(0.02);
  m.rise = t90 - t10;
  m.t_sw = t100 - t02;
  m.t_sw_from_ref = t100 - t0;

  const auto [ipk, p_top] = pr.top(first, last);
  m.overshoot_pct = std::max(0.0, p_top - 1.0) * 100.0;
  m.t_peak = c.t[ipk] - t0;
  const double pmin = pr.bottom(p_top, ipk, last);
  m.undershoot_pct = std::max(0.0, 1.0 - pmin) * 100.0;

  const std::size_t ilast = pr.last_outside(opt.settling_band, first, last);  // last sample outside the band
  if (ilast == last) m.settling = 0.0;
  else if (ilast + 1 < last) m.settling = c.t[ilast] - t0;

  const std::size_t ntail = std::max<std::size_t>(1, (last - first) / 20);
  double sum = 0.0;
  for (std::size_t i = last - ntail; i < last; ++i) sum += c.y[i];
  m.ss_error = y1 - sum / static_cast<double>(ntail);

  if (c.current) {
    double ipk_abs = -1.0, ppk = 0.0, e = 0.0, loss = 0.0;
    const double* drv = c.amp_current ? c.amp_current : c.current;  // through R_damp
    for (std::size_t i = first; i < last; ++i) {
      if (std::fabs(c.current[i]) > ipk_abs) ipk_abs = std::fabs(c.current[i]), m.i_peak = c.current[i];
      const double I = drv[i];
      if (c.voltage) ppk = std::max(ppk, std::fabs(c.voltage[i] * I));
      if (i > first) {
        const double dt = c.t[i] - c.t[i - 1];
        const double Ia = drv[i - 1];
        loss += 0.5 * dt * (Ia * Ia + I * I) * c.r_damp;
        if (c.voltage) e += 0.5 * dt * (std::fabs(c.voltage[i - 1] * Ia) + std::fabs(c.voltage[i] * I));
      }
    }
    m.r_loss = loss;
    if (c.voltage) m.p_peak = ppk, m.energy = e;
  }
  if (c.branch_current && c.amp_current && c.vc && last > first) {
    double ia = 0.0, ib = 0.0, eb = 0.0;
    for (std::size_t i = first; i < last; ++i) {
      if (std::fabs(c.amp_current[i]) > std::fabs(ia)) ia = c.amp_current[i];
      if (std::fabs(c.branch_current[i]) > std::fabs(ib)) ib = c.branch_current[i];
      // Trapezoid rule; an interval that starts with the switches open holds no branch energy (a
      // switch closes at the row where its current appears: rows at events are right-continuous).
      if (i > first && c.branch_current[i - 1] != 0.0)
        eb += 0.5 * (c.t[i] - c.t[i - 1]) * (c.vc[i - 1] * c.branch_current[i - 1] + c.vc[i] * c.branch_current[i]);
    }
    m.i_amp_peak = ia;
    m.i_branch_peak = ib;
    m.energy_branch = eb;
  }
  // t_discharge: with branches on every move (as before), without them on every release (a move
  // that ends with a smaller |Vc| than it starts with), so that the branch-on/off comparison is
  // one field. NaN (null) when |Vc| never falls to 2 % within the move.
  const bool with_branches = c.branch_current && c.amp_current;
  if (c.vc && last > first && (with_branches || std::fabs(c.vc[last - 1]) < std::fabs(c.vc[first]))) {
    const double v0 = std::fabs(c.vc[first]);
    m.t_discharge = NAN;
    for (std::size_t i = first; i < last; ++i)
      if (std::fabs(c.vc[i]) <= 0.02 * v0) {
        // Linear interpolation between the rows around the 2 % crossing.
        double t = c.t[i];
        if (i > first) {
          const double a = std::fabs(c.vc[i - 1]), b = std::fabs(c.vc[i]);
          if (a > b) t = c.t[i - 1] + (a - 0.02 * v0) / (a - b) * (c.t[i] - c.t[i - 1]);
        }
        m.t_discharge = t - t0;
        break;
      }
  }
  if (hcb && std::isfinite(m.t_sw)) {
    const double ip = hcb->v_dc / hcb->l_s * m.t_sw + hcb->i_0;
    m.hcb_i_peak = ip;
    m.hcb_energy = 0.5 * hcb->l_s * ip * ip;
  }
  return m;
}

MissWatch::MissWatch(double t0, double y0, double y1, const Limits& limits, const Options& opt)
    : t0_(t0), y0_(y0), span_(y1 - y0), band_(opt.settling_band), lim_(limits) {}

bool MissWatch::feed(double t, double y) {
  if (missed_ || t < t0_ || span_ == 0.0) return missed_ != nullptr;
  const double p = (y - y0_) / span_;
  // First crossings, interpolated as evaluate() does (the first sample at or after t0 counts as
  // the crossing time itself when it is already past the level).
  auto cross = [&](double level) {
    if (std::isnan(p_prev_)) return t;
    return t_prev_ + (level - p_prev_) / (p - p_prev_) * (t - t_prev_);
  };
  if (std::isnan(t02_) && p >= 0.02) t02_ = cross(0.02);
  if (std::isnan(t10_) && p >= 0.1) t10_ = cross(0.1);
  reached90_ = reached90_ || p >= 0.9;
  reached100_ = reached100_ || p >= 1.0;
  p_max_ = std::max(p_max_, p);
  p_prev_ = p;
  t_prev_ = t;
  if (!reached90_ && !std::isnan(t10_) && t - t10_ > lim_.rise) {
    missed_ = "rise";
    bound_ = t - t10_;
  } else if (!reached100_ && !std::isnan(t02_) && t - t02_ > lim_.t_sw) {
    missed_ = "t_sw";
    bound_ = t - t02_;
  } else if ((p_max_ - 1.0) * 100.0 > lim_.overshoot_pct) {
    missed_ = "overshoot";
    bound_ = (p_max_ - 1.0) * 100.0;
  } else if (std::fabs(p - 1.0) > band_ && t - t0_ > lim_.settling) {
    missed_ = "settling";
    bound_ = t - t0_;
  }
  return missed_ != nullptr;
}

}  // namespace piezo::metrics
