#include "chain/signal_chain.hpp"

#include <algorithm>
#include <cmath>

namespace piezo::chain {

double Converter::convert(double v) const {
  if (bits <= 0) return v;
  const double c = std::clamp(v, v_min, v_max);
  const double levels = std::ldexp(1.0, bits) - 1.0;
  const double lsb = (v_max - v_min) / levels;
  return v_min + std::round((c - v_min) / lsb) * lsb;
}

double SignalChain::amp_target(double v_in) const {
  return std::clamp(amp.gain * v_in, amp.v_out_min, amp.v_out_max);
}

double SignalChain::position_from_adc(double v_adc) const {
  double v = v_adc;
  if (divider.enabled) v /= divider.ratio;
  if (sensor.enabled) v = (v - sensor.offset) / sensor.gain;
  return v;
}

double SignalChain::span_displacement(double x_per_volt) const {
  const double shift_gain = shift.enabled ? shift.gain : 1.0;
  return v_span * shift_gain * amp.gain * x_per_volt;
}

}  // namespace piezo::chain
