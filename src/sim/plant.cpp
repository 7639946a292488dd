#include "sim/plant.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <tuple>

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
  // With an output inductance the drive-loop current is a state; the limited modes (the current
  // held at a limit, left where the free dynamics pull it back) are not implemented for it, nor
  // is an isolation switch interrupting it.
  if (inductor_ && has_current_limit())
    throw std::invalid_argument(
        "chain.amplifier.l_out: an output inductance is not supported together with current limits "
        "(set i_source_max and i_sink_max to 0 and no envelope)");
  if (inductor_ && c.driver == chain::DriverKind::dc_supply)
    throw std::invalid_argument("chain.amplifier.l_out: an output inductance is not supported with driver dc_supply");
  const double v = std::max({std::fabs(p_.v_max), std::fabs(p_.v_min), 1.0});
  const double sg = c.sensor.enabled ? std::fabs(c.sensor.gain) : 1.0;
  const double dr = c.divider.enabled ? c.divider.ratio : 1.0;
  const double vs = sg * p_.stroke + (c.sensor.enabled ? std::fabs(c.sensor.offset) : 0.0);
  scale_ << v, v, p_.stroke * std::sqrt(p_.k / p_.m), p_.stroke, vs, dr * vs, v / d_.r_loop;
}

double Plant::raw_current(const State& y, const InputVector& u) const {
  // Eq. 5.1: I = (V_amp - H(q) - Vc)/R, q = C Vc + T x (H = 0 unless a hysteresis model is set),
  // R = R_damp + r_out. With an output inductance I is the state (H enters its derivative).
  if (inductor_) return y[pl::kIout];
  const double q = p_.C * y[kVc] + p_.T * y[kPos];
  return d_.output(pl::kOutCurrent, y, u) - model::hysteresis_voltage(p_, q) / d_.r_loop;
}

double Plant::current(double t, const State& y, const Held& h) const {
  return h.isolated ? 0.0 : current(y, input(t, h), voltage_slope(t, h), nullptr, h.sink_cap);
}

double Plant::current(const State& y, const InputVector& u, double v_slope, bool* limited, double sink_cap) const {
  if (limited) *limited = false;
  if (d_.at == pl::InputAt::terminals) return d_.output(pl::kOutCurrent, y, u) + p_.C * v_slope;
  const double raw = raw_current(y, u);
  const auto [hi, lo] = limits(y, u, sink_cap);
  const double I = std::clamp(raw, lo, hi);
  if (limited) *limited = I != raw;
  return I;
}

bool Plant::current_limited(double t, const State& y, const Held& h) const {
  return !h.isolated && current_limited(y, input(t, h), h.sink_cap);
}

bool Plant::current_limited(const State& y, const InputVector& u, double sink_cap) const {
  if (!has_current_limit()) return false;
  const double raw = raw_current(y, u);
  const auto [hi, lo] = limits(y, u, sink_cap);
  return raw > hi || raw < lo;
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
  const InputVector u = input(t, h);
  const double raw = raw_current(y, u);
  const auto [hi, lo] = limits(y, u, h.sink_cap);
  return raw > hi ? AmpMode::source : raw < lo ? AmpMode::sink : AmpMode::free;
}

void Plant::limit_roots(double t, const State& y, const Held& h, double g[2]) const {
  const InputVector u = input(t, h);
  const double raw = raw_current(y, u);
  const auto [hi, lo] = limits(y, u, h.sink_cap);
  g[0] = std::isfinite(hi) ? raw - hi : -1.0;
  g[1] = std::isfinite(lo) ? raw - lo : 1.0;
}

void Plant::derivatives(double t, const State& y, const Held& h, State& dy) const {
  derivatives(t, y, h, mode_of(t, y, h), dy);
}

void Plant::derivatives(double t, const State& y, const Held& h, AmpMode mode, State& dy) const {
  const InputVector u = input(t, h);
  dy.noalias() = d_.A * y + d_.B * u;
  if (inductor_) {
    // The Vc row carries I_out / C already; H(q) is a voltage in the loop: L I' loses it. (No
    // limited mode and no isolation with an inductor: refused in the constructor.)
    const double q = p_.C * y[kVc] + p_.T * y[kPos];
    dy[pl::kIout] -= model::hysteresis_voltage(p_, q) / d_.l_out;
    dy[kVc] -= h.g_branch * y[kVc] / p_.C;
  } else if (d_.at != pl::InputAt::terminals) {
    // Vc' carries I_lin/C; replace it by the limited current or the one with H(q).
    const double lin = d_.output(pl::kOutCurrent, y, u);
    double I = 0.0;
    if (!h.isolated) {
      const auto [hi, lo] = limits(y, u, h.sink_cap);  // on the envelope the limit follows V_amp
      I = mode == AmpMode::source ? hi : mode == AmpMode::sink ? lo : raw_current(y, u);
    }
    // Closed discharge branches across C (ch. 7.3.2): C Vc' loses g_branch Vc.
    dy[kVc] += (I - lin - h.g_branch * y[kVc]) / p_.C;
  }
}

void Plant::jacobian(double t, const State& y, const Held& h, StateMatrix& J) const {
  jacobian(t, y, h, mode_of(t, y, h), J);
}

void Plant::jacobian(double t, const State& y, const Held& h, AmpMode mode, StateMatrix& J) const {
  J = d_.A;
  if ((mode != AmpMode::free || h.isolated) && d_.at != pl::InputAt::terminals && !inductor_) {
    J.row(kVc) -= d_.C.row(pl::kOutCurrent) / p_.C;  // dI/dy = 0 at a constant limit or isolated
    if (envelope_ && !h.isolated) {  // I = limit(V_amp): dI/dy = limit' dV_amp/dy
      const auto [shi, slo] = amp_.limit_slopes_at(d_.output(pl::kOutVamp, y, input(t, h)));
      J.row(kVc) += (mode == AmpMode::source ? shi : slo) * d_.C.row(pl::kOutVamp) / p_.C;
    }
  }
  if (d_.at != pl::InputAt::terminals) J(kVc, kVc) -= h.g_branch / p_.C;
  // (A hysteresis model adds -dH/dq (C, T) / (R C) to the Vc row here; H = 0 has none.)
}

State Plant::scale() const { return scale_; }

State Plant::initial_state() const { return equilibrium(0.0, 0.0); }

State Plant::equilibrium(double v, double f) const { return d_.equilibrium(pl::input(v, f)); }

}  // namespace piezo::sim
