#include "chain/signal_chain.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>

namespace piezo::chain {

std::pair<double, double> Amplifier::limits_at(double v) const {
  if (envelope.empty())
    return {i_source_max > 0.0 ? i_source_max : HUGE_VAL, i_sink_max > 0.0 ? -i_sink_max : -HUGE_VAL};
  const auto& e = envelope;
  if (v <= e.front().v) return {e.front().i_source, -e.front().i_sink};
  if (v >= e.back().v) return {e.back().i_source, -e.back().i_sink};
  std::size_t k = 1;
  while (e[k].v < v) ++k;
  const double a = (v - e[k - 1].v) / (e[k].v - e[k - 1].v);
  return {e[k - 1].i_source + a * (e[k].i_source - e[k - 1].i_source),
          -(e[k - 1].i_sink + a * (e[k].i_sink - e[k - 1].i_sink))};
}

std::pair<double, double> Amplifier::limit_slopes_at(double v) const {
  const auto& e = envelope;
  if (e.size() < 2 || v <= e.front().v || v >= e.back().v) return {0.0, 0.0};
  std::size_t k = 1;
  while (e[k].v < v) ++k;
  const double dv = e[k].v - e[k - 1].v;
  return {(e[k].i_source - e[k - 1].i_source) / dv, -(e[k].i_sink - e[k - 1].i_sink) / dv};
}

double Converter::convert(double v) const {
  if (bits <= 0) return v;
  const double c = std::clamp(v, v_min, v_max);
  // 2^bits exactly (the shift for the usual widths saves a libm call per sample).
  const double levels = (bits < 63 ? static_cast<double>(std::uint64_t{1} << bits) : std::ldexp(1.0, bits)) - 1.0;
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
