#include "sim/plant.hpp"

#include <algorithm>
#include <cmath>

namespace piezo::sim {

Plant::Plant(const Scenario& sc) : p_(sc.actuator), c_(sc.chain), d_(sc.disturbance) {
  wa_ = 2.0 * M_PI * c_.amp.bandwidth_hz;
  ws_ = c_.sensor.enabled ? 2.0 * M_PI * c_.sensor.bandwidth_hz : 0.0;
  wd_ = c_.divider.enabled ? 2.0 * M_PI * c_.divider.bandwidth_hz : 0.0;
  if (c_.amp.i_source_max > 0.0) i_hi_ = c_.amp.i_source_max;
  if (c_.amp.i_sink_max > 0.0) i_lo_ = -c_.amp.i_sink_max;
}

double Plant::current(const State& y) const {
  const double q = p_.C * y[kVc] + p_.T * y[kPos];
  const double raw = (y[kVamp] - model::hysteresis_voltage(p_, q) - y[kVc]) / p_.R;
  return std::clamp(raw, i_lo_, i_hi_);
}

bool Plant::current_limited(const State& y) const {
  const double raw = (y[kVamp] - y[kVc]) / p_.R;
  return raw > i_hi_ || raw < i_lo_;
}

double Plant::measured_position(double t, const State& y, const Held& h) const {
  return d_.base ? y[kPos] + d_.base->at(t, h.base_t0) : y[kPos];
}

double Plant::sensor_output(double t, const State& y, const Held& h) const {
  if (ws_ > 0.0) return y[kVsen];
  return c_.sensor_voltage(measured_position(t, y, h));
}

double Plant::adc_input(double t, const State& y, const Held& h) const {
  if (wd_ > 0.0) return y[kVdiv];
  return c_.divider_voltage(sensor_output(t, y, h));
}

void Plant::settle_ideal_states(State& y, const Held& h) const {
  // Ideal sensor/divider outputs are algebraic (sensor_output, adc_input); only an ideal
  // amplifier's output is a state the actuator equations read.
  if (wa_ == 0.0) y[kVamp] = h.v_target;
}

State Plant::initial_state() const {
  State y = State::Zero();
  y[kVsen] = c_.sensor_voltage(0.0);
  y[kVdiv] = c_.divider_voltage(y[kVsen]);
  return y;
}

void Plant::derivatives(double t, const State& y, const Held& h, State& dy) const {
  const double I = current(y);
  const double F = d_.force ? d_.force->at(t) : 0.0;
  dy[kVamp] = wa_ > 0.0 ? wa_ * (h.v_target - y[kVamp]) : 0.0;
  dy[kVc] = I / p_.C - p_.T / p_.C * y[kVel];                              // eq. 3.4 row 1
  dy[kVel] = (p_.T * y[kVc] - p_.b * y[kVel] - p_.k * y[kPos] + F) / p_.m;  // eq. 5.2
  dy[kPos] = y[kVel];
  dy[kVsen] = ws_ > 0.0 ? ws_ * (c_.sensor_voltage(measured_position(t, y, h)) - y[kVsen]) : 0.0;
  dy[kVdiv] = wd_ > 0.0 ? wd_ * (c_.divider_voltage(sensor_output(t, y, h)) - y[kVdiv]) : 0.0;
}

void Plant::jacobian(const State& y, StateMatrix& J) const {
  J.setZero();
  const bool limited = current_limited(y);
  const double g = limited ? 0.0 : 1.0 / p_.R;  // dI/dV_amp, -dI/dVc
  if (wa_ > 0.0) J(kVamp, kVamp) = -wa_;
  J(kVc, kVamp) = g / p_.C;
  J(kVc, kVc) = -g / p_.C;
  J(kVc, kVel) = -p_.T / p_.C;
  J(kVel, kVc) = p_.T / p_.m;
  J(kVel, kVel) = -p_.b / p_.m;
  J(kVel, kPos) = -p_.k / p_.m;
  J(kPos, kVel) = 1.0;
  const double sg = c_.sensor.enabled ? c_.sensor.gain : 1.0;
  const double dr = c_.divider.enabled ? c_.divider.ratio : 1.0;
  if (ws_ > 0.0) {
    J(kVsen, kPos) = ws_ * sg;
    J(kVsen, kVsen) = -ws_;
  }
  if (wd_ > 0.0) {
    if (ws_ > 0.0) J(kVdiv, kVsen) = wd_ * dr;
    else J(kVdiv, kPos) = wd_ * dr * sg;
    J(kVdiv, kVdiv) = -wd_;
  }
}

void Plant::linear(StateMatrix& A, InputMatrix& B) const {
  State zero = State::Zero();
  jacobian(zero, A);
  B.setZero();
  if (wa_ > 0.0) B(kVamp, 0) = wa_;
  B(kVel, 1) = 1.0 / p_.m;
  const double off = c_.sensor.enabled ? c_.sensor.offset : 0.0;
  const double dr = c_.divider.enabled ? c_.divider.ratio : 1.0;
  if (ws_ > 0.0) B(kVsen, 2) = ws_ * off;
  else if (wd_ > 0.0) B(kVdiv, 2) = wd_ * dr * off;
}

State Plant::scale() const {
  State s;
  const double v = std::max({std::fabs(p_.v_max), std::fabs(p_.v_min), 1.0});
  const double sg = c_.sensor.enabled ? std::fabs(c_.sensor.gain) : 1.0;
  const double dr = c_.divider.enabled ? c_.divider.ratio : 1.0;
  const double vs = sg * p_.stroke + (c_.sensor.enabled ? std::fabs(c_.sensor.offset) : 0.0);
  s << v, v, p_.stroke * std::sqrt(p_.k / p_.m), p_.stroke, vs, dr * vs;
  return s;
}

}  // namespace piezo::sim
