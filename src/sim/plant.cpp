#include "sim/plant.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <tuple>
#include <vector>

#include <fmt/format.h>

namespace piezo::sim {

namespace pl = piezo::plant;

Plant::Plant(const Scenario& sc, pl::InputAt at)
    : d_(pl::describe(sc.actuator, sc.chain, at)),
      p_(sc.actuator),
      d_force_(sc.disturbance.force),
      d_base_(sc.disturbance.base) {
  const auto& c = sc.chain;
  if (at == pl::InputAt::amplifier_target) {
    amp_ = c.amp;
    std::tie(i_hi_, i_lo_) = amp_.limits_at(0.0);
    envelope_ = !amp_.envelope.empty();
  }
  inductor_ = d_.active[pl::kIout];
  // With an output inductance the drive-loop current is a state: a limit holds it (constant
  // limits only: an envelope or a chopped limit would make the state jump), and an isolation
  // switch cannot interrupt it.
  if (inductor_ && (envelope_ || amp_.chop_slew > 0.0))
    throw std::invalid_argument(
        "chain.amplifier.l_out: an output inductance is not supported together with a V-I envelope or "
        "current chopping");
  if (inductor_ && c.driver == chain::DriverKind::dc_supply)
    throw std::invalid_argument("chain.amplifier.l_out: an output inductance is not supported with driver dc_supply");
  const double v = std::max({std::fabs(p_.v_max), std::fabs(p_.v_min), 1.0});
  const double sg = c.sensor.enabled ? std::fabs(c.sensor.gain) : 1.0;
  const double dr = c.divider.enabled ? c.divider.ratio : 1.0;
  const double vs = sg * p_.stroke + (c.sensor.enabled ? std::fabs(c.sensor.offset) : 0.0);
  scale_ << v, v, p_.stroke * std::sqrt(p_.k / p_.m), p_.stroke, vs, dr * vs, v / d_.r_loop;
  if (p_.asymmetric()) {
    // The compression side's description: the same with k_compression in the v row (eq. 5.2),
    // for its static equilibria.
    dk_ = p_.k_compression - p_.k;
    d_comp_ = d_;
    d_comp_.A(kVel, kPos) -= dk_ / p_.m;
  }
  if (p_.hysteresis == model::Hysteresis::maxwell) {
    if (at == pl::InputAt::terminals)
      throw std::invalid_argument(
          "actuator.hysteresis: a drive at the terminals imposes Vc, but H(q) lies between the terminals and the "
          "capacitance (eq. 5.1); drive the amplifier output (drive.at) instead");
    if (p_.elements.empty() || p_.elements.size() > static_cast<std::size_t>(kMaxElements))
      throw std::invalid_argument(fmt::format("actuator.hysteresis.elements: expected 1 to {} elements", kMaxElements));
    n_el_ = static_cast<int>(p_.elements.size());
    hs0_.n = n_el_;
    const std::vector<double> s0 = model::maxwell::initial_slips(p_);
    for (int i = 0; i < n_el_; ++i) hs0_.s[static_cast<std::size_t>(i)] = s0[static_cast<std::size_t>(i)];
  }
}

double Plant::hysteresis_voltage(double q, const HystState* hs) const {
  if (!hs) return 0.0;
  double h = 0.0;
  for (int i = 0; i < hs->n; ++i) {
    const auto& e = p_.elements[static_cast<std::size_t>(i)];
    const Slip m = hs->mode[static_cast<std::size_t>(i)];
    h += m == Slip::stick ? e.k * (q - hs->s[static_cast<std::size_t>(i)]) : m == Slip::up ? e.v_break : -e.v_break;
  }
  return h;
}

double Plant::sticking_stiffness(const HystState* hs) const {
  double k = 0.0;
  if (hs)
    for (int i = 0; i < hs->n; ++i)
      if (hs->mode[static_cast<std::size_t>(i)] == Slip::stick) k += p_.elements[static_cast<std::size_t>(i)].k;
  return k;
}

bool Plant::hysteresis_active(const State& y, const HystState& hs) const {
  const double q = charge(y);
  for (int i = 0; i < hs.n; ++i) {
    const auto& e = p_.elements[static_cast<std::size_t>(i)];
    if (hs.mode[static_cast<std::size_t>(i)] != Slip::stick ||
        std::fabs(e.k * (q - hs.s[static_cast<std::size_t>(i)])) > 1e-9 * e.v_break)
      return true;
  }
  return false;
}

double Plant::charge_rate(double t, const State& y, const Held& h, AmpMode mode) const {
  State dy;
  derivatives(t, y, h, mode, dy);
  return p_.C * dy[kVc] + p_.T * y[kVel];
}

namespace {
constexpr double kEdge = 1e-9;  // break-away root at v (1 + kEdge): a sticking element at +-v is strictly inside
}

void Plant::element_roots(double t, const State& y, const Held& h, AmpMode mode, const HystState& hs, double* g) const {
  const double q = charge(y);
  bool rate_known = false;
  double rate = 0.0;
  for (int i = 0; i < hs.n; ++i) {
    const auto& e = p_.elements[static_cast<std::size_t>(i)];
    if (hs.mode[static_cast<std::size_t>(i)] == Slip::stick) {
      const double r = e.k * (q - hs.s[static_cast<std::size_t>(i)]) / (e.v_break * (1.0 + kEdge));
      g[i] = 1.0 - r * r;
    } else {
      if (!rate_known) rate = charge_rate(t, y, h, mode) / scale_[pl::kIout], rate_known = true;
      g[i] = rate;
    }
  }
}

void Plant::switch_element(int i, const State& y, HystState& hs) const {
  const auto k = static_cast<std::size_t>(i);
  const auto& e = p_.elements[k];
  const double q = charge(y);
  if (hs.mode[k] == Slip::stick) {
    hs.mode[k] = e.k * (q - hs.s[k]) >= 0.0 ? Slip::up : Slip::down;
  } else {
    hs.s[k] = q - (hs.mode[k] == Slip::up ? 1.0 : -1.0) * e.v_break / e.k;
    hs.mode[k] = Slip::stick;
  }
}

bool Plant::settle_elements(double t, const State& y, const Held& h, AmpMode mode, HystState& hs) const {
  if (hs.n == 0) return false;
  const double q = charge(y);
  // dq/dt with the modes as they are: the slipping elements' voltages are constant and the
  // sticking ones' are continuous in q, so the sign of dq/dt does not depend on the modes here.
  const double rate = charge_rate(t, y, h, mode);
  bool changed = false;
  for (int i = 0; i < hs.n; ++i) {
    const auto k = static_cast<std::size_t>(i);
    const auto& e = p_.elements[k];
    if (hs.mode[k] == Slip::stick) {
      const double v = e.k * (q - hs.s[k]);
      if ((v >= e.v_break * (1.0 - kEdge) && rate > 0.0) || (v <= -e.v_break * (1.0 - kEdge) && rate < 0.0) ||
          std::fabs(v) > e.v_break * (1.0 + kEdge)) {
        hs.mode[k] = v > 0.0 ? Slip::up : Slip::down;
        changed = true;
      }
    } else if ((hs.mode[k] == Slip::up && rate < 0.0) || (hs.mode[k] == Slip::down && rate > 0.0)) {
      switch_element(i, y, hs);
      changed = true;
    }
  }
  return changed;
}

double Plant::raw_current(const State& y, const InputVector& u, const HystState* hs) const {
  // Eq. 5.1: I = (V_amp - H(q) - Vc)/R, q = C Vc + T x (H = 0 unless a hysteresis model is set),
  // R = R_damp + r_out. With an output inductance I is the state (H enters its derivative).
  if (inductor_) return y[pl::kIout];
  const double I = d_.output(pl::kOutCurrent, y, u);
  return hs ? I - hysteresis_voltage(charge(y), hs) / d_.r_loop : I;
}

double Plant::static_current(const State& y, const InputVector& u, const HystState* hs) const {
  return (d_.output(pl::kOutVamp, y, u) - hysteresis_voltage(charge(y), hs) - y[kVc]) / d_.r_loop;
}

AmpMode Plant::mode_at(const State& y, const InputVector& u, double sink_cap, const HystState* hs) const {
  const auto [hi, lo] = limits(y, u, sink_cap);
  if (!inductor_) {
    const double raw = raw_current(y, u, hs);
    return raw > hi ? AmpMode::source : raw < lo ? AmpMode::sink : AmpMode::free;
  }
  // The inductor current reaches a limit continuously and stays there while the loop voltage
  // V_amp - H - R I_lim - Vc would drive it further out (its sign is that of static_current - I_lim).
  // The held current may drift from the limit by the integration error: a relative 1e-4 band.
  const double I = y[pl::kIout], s = static_current(y, u, hs);
  if (std::isfinite(hi) && I >= hi - 1e-4 * std::fabs(hi) && s > hi) return AmpMode::source;
  if (std::isfinite(lo) && I <= lo + 1e-4 * std::fabs(lo) && s < lo) return AmpMode::sink;
  return AmpMode::free;
}

void Plant::project(double t, State& y, const Held& h, AmpMode from, AmpMode to) const {
  if (!inductor_ || from == to) return;
  const auto [hi, lo] = limits(y, input(t, h), h.sink_cap);
  const AmpMode m = to != AmpMode::free ? to : from;
  y[pl::kIout] = m == AmpMode::source ? hi : lo;
}

double Plant::current(double t, const State& y, const Held& h) const {
  return h.isolated ? 0.0 : current(y, input(t, h), voltage_slope(t, h), nullptr, h.sink_cap, h.hyst);
}

double Plant::current(const State& y, const InputVector& u, double v_slope, bool* limited, double sink_cap,
                      const HystState* hs) const {
  if (limited) *limited = false;
  if (d_.at == pl::InputAt::terminals) return d_.output(pl::kOutCurrent, y, u) + p_.C * v_slope;
  const double raw = raw_current(y, u, hs);
  const auto [hi, lo] = limits(y, u, sink_cap);
  if (inductor_) {
    const AmpMode m = has_current_limit() ? mode_at(y, u, sink_cap, hs) : AmpMode::free;
    if (limited) *limited = m != AmpMode::free;
    return m == AmpMode::source ? hi : m == AmpMode::sink ? lo : raw;
  }
  const double I = std::clamp(raw, lo, hi);
  if (limited) *limited = I != raw;
  return I;
}

bool Plant::current_limited(double t, const State& y, const Held& h) const {
  return !h.isolated && current_limited(y, input(t, h), h.sink_cap, h.hyst);
}

bool Plant::current_limited(const State& y, const InputVector& u, double sink_cap, const HystState* hs) const {
  if (!has_current_limit()) return false;
  const double raw = raw_current(y, u, hs);
  const auto [hi, lo] = limits(y, u, sink_cap);
  // With the inductor: beyond a limit (the exact path, which does not hold it) or held there.
  return raw > hi || raw < lo || (inductor_ && mode_at(y, u, sink_cap, hs) != AmpMode::free);
}

std::pair<double, double> Plant::limits(const State& y, const InputVector& u, double sink_cap) const {
  auto l = envelope_ ? amp_.limits_at(d_.output(pl::kOutVamp, y, u)) : std::pair<double, double>{i_hi_, i_lo_};
  l.second = std::max(l.second, -sink_cap);  // chopped sink limit (ch. 7.3.1)
  return l;
}

double Plant::output(int which, double t, const State& y, const Held& h) const {
  if (which == pl::kOutCurrent) return current(t, y, h);
  return d_.output(which, y, input(t, h));
}

AmpMode Plant::mode_of(double t, const State& y, const Held& h) const {
  if (!has_current_limit() || d_.at == pl::InputAt::terminals || h.isolated) return AmpMode::free;
  return mode_at(y, input(t, h), h.sink_cap, h.hyst);
}

void Plant::limit_roots(double t, const State& y, const Held& h, double g[2]) const {
  limit_roots(t, y, h, mode_of(t, y, h), g);
}

void Plant::limit_roots(double t, const State& y, const Held& h, AmpMode mode, double g[2]) const {
  const InputVector u = input(t, h);
  const auto [hi, lo] = limits(y, u, h.sink_cap);
  // Without an inductor both crossings are those of I_raw. With it, in free mode the state I
  // reaches a limit; held at the source (sink) limit, the mode ends where the loop voltage
  // V_amp - H - R I_lim - Vc changes sign, i.e. static_current - I_lim does; the other limit
  // cannot be reached from there.
  const double raw = inductor_ && mode != AmpMode::free ? static_current(y, u, h.hyst) : raw_current(y, u, h.hyst);
  g[0] = std::isfinite(hi) && !(inductor_ && mode == AmpMode::sink) ? raw - hi : -1.0;
  g[1] = std::isfinite(lo) && !(inductor_ && mode == AmpMode::source) ? raw - lo : 1.0;
}

void Plant::derivatives(double t, const State& y, const Held& h, State& dy) const {
  if (dk_ != 0.0 && h.compressed != compressed(y)) {  // the spring's side from x
    Held hs = h;
    hs.compressed = !h.compressed;
    derivatives(t, y, hs, mode_of(t, y, hs), dy);
    return;
  }
  derivatives(t, y, h, mode_of(t, y, h), dy);
}

void Plant::derivatives(double t, const State& y, const Held& h, AmpMode mode, State& dy) const {
  const InputVector u = input(t, h);
  dy.noalias() = d_.A * y + d_.B * u;
  if (inductor_) {
    // The Vc row carries I_out / C already; H(q) is a voltage in the loop: L I' loses it. At a
    // limit the amplifier holds the current (I' = 0) and C Vc' sees the limit. (No isolation with
    // an inductor: refused in the constructor.)
    if (mode == AmpMode::free) {
      if (h.hyst) dy[pl::kIout] -= hysteresis_voltage(charge(y), h.hyst) / d_.l_out;
    } else {
      // I' = 0 on the limit. The state is pulled back onto it at the loop's own rate R/L: the
      // anchored integrator carries y_I = w + phi with phi on the free dynamics, and its error
      // would otherwise let y_I drift off the limit over a long limited stretch. C Vc' sees the
      // limit itself.
      const auto [hi, lo] = limits(y, u, h.sink_cap);
      const double lim = mode == AmpMode::source ? hi : lo;
      dy[pl::kIout] = -(d_.r_loop / d_.l_out) * (y[pl::kIout] - lim);
      dy[kVc] += (lim - y[pl::kIout]) / p_.C;
    }
    dy[kVc] -= h.g_branch * y[kVc] / p_.C;
  } else if (d_.at != pl::InputAt::terminals) {
    // Vc' carries I_lin/C; replace it by the limited current or the one with H(q).
    const double lin = d_.output(pl::kOutCurrent, y, u);
    double I = 0.0;
    if (!h.isolated) {
      const auto [hi, lo] = limits(y, u, h.sink_cap);  // on the envelope the limit follows V_amp
      I = mode == AmpMode::source ? hi : mode == AmpMode::sink ? lo : raw_current(y, u, h.hyst);
    }
    // Closed discharge branches across C (ch. 7.3.2): C Vc' loses g_branch Vc.
    dy[kVc] += (I - lin - h.g_branch * y[kVc]) / p_.C;
  }
  // The two-slope spring (eq. 5.2 with k_compression below x = 0): m v' loses (k_c - k) x.
  if (h.compressed && dk_ != 0.0) dy[kVel] -= dk_ / p_.m * y[kPos];
}

void Plant::jacobian(double t, const State& y, const Held& h, StateMatrix& J) const {
  if (dk_ != 0.0 && h.compressed != compressed(y)) {
    Held hs = h;
    hs.compressed = !h.compressed;
    jacobian(t, y, hs, mode_of(t, y, hs), J);
    return;
  }
  jacobian(t, y, h, mode_of(t, y, h), J);
}

void Plant::jacobian(double t, const State& y, const Held& h, AmpMode mode, StateMatrix& J) const {
  J = d_.A;
  if (h.compressed && dk_ != 0.0) J(kVel, kPos) -= dk_ / p_.m;
  if (inductor_ && mode != AmpMode::free) {  // I held at a constant limit (pulled back at R/L)
    J.row(pl::kIout).setZero();
    J(pl::kIout, pl::kIout) = -d_.r_loop / d_.l_out;
    J(kVc, pl::kIout) = 0.0;
  }
  if ((mode != AmpMode::free || h.isolated) && d_.at != pl::InputAt::terminals && !inductor_) {
    J.row(kVc) -= d_.C.row(pl::kOutCurrent) / p_.C;  // dI/dy = 0 at a constant limit or isolated
    if (envelope_ && !h.isolated) {  // I = limit(V_amp): dI/dy = limit' dV_amp/dy
      const auto [shi, slo] = amp_.limit_slopes_at(d_.output(pl::kOutVamp, y, input(t, h)));
      J.row(kVc) += (mode == AmpMode::source ? shi : slo) * d_.C.row(pl::kOutVamp) / p_.C;
    }
  }
  if (d_.at != pl::InputAt::terminals) J(kVc, kVc) -= h.g_branch / p_.C;
  // H(q) with the sticking elements' stiffness K = dH/dq, q = C Vc + T x: the free current
  // (V_amp - H - Vc)/R loses K (C, T)/R, the inductor's voltage K (C, T).
  const double K = sticking_stiffness(h.hyst);
  if (K > 0.0 && mode == AmpMode::free && !h.isolated) {
    if (inductor_) {
      J(pl::kIout, kVc) -= K * p_.C / d_.l_out;
      J(pl::kIout, kPos) -= K * p_.T / d_.l_out;
    } else {
      J(kVc, kVc) -= K / d_.r_loop;
      J(kVc, kPos) -= K * p_.T / (d_.r_loop * p_.C);
    }
  }
}

State Plant::scale() const { return scale_; }

State Plant::initial_state() const { return equilibrium(0.0, 0.0); }

State Plant::equilibrium(double v, double f, HystState* hs) const {
  State y = equilibrium_on(false, v, f, hs);
  // The two-slope spring: a static position below x = 0 is that of k_compression.
  if (dk_ != 0.0 && y[kPos] < 0.0) y = equilibrium_on(true, v, f, hs);
  return y;
}

State Plant::equilibrium_on(bool compression, double v, double f, HystState* hs) const {
  const pl::Description& d = compression ? d_comp_ : d_;
  if (!has_hysteresis()) return d.equilibrium(pl::input(v, f));
  // Eq. 5.1 at rest: I = 0, so Vc = V - H(q) with q = c Vc + T F/k (k x = T Vc + F): the linear
  // equilibrium at V - H, the amplifier's output at V.
  const double k = compression ? p_.k_comp() : p_.k;
  std::vector<double> s(hs0_.s.begin(), hs0_.s.begin() + n_el_);
  const double q0 = p_.T * f / k;
  const double q = model::maxwell::static_charge(p_.elements, s, p_.C + p_.T * p_.T / k, q0, v);
  const double H = model::maxwell::voltage(p_.elements, s, q);
  State y = d.equilibrium(pl::input(v - H, f));
  if (d.active[kVamp]) y[kVamp] = v;
  if (hs) {
    *hs = hs0_;
    for (int i = 0; i < n_el_; ++i) hs->s[static_cast<std::size_t>(i)] = s[static_cast<std::size_t>(i)];
  }
  return y;
}

}  // namespace piezo::sim
