#include "model/actuator.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include <fmt/format.h>

namespace piezo::model {


void ActuatorParams::validate() const {
  auto positive = [](double v, const char* name) {
    if (!(std::isfinite(v) && v > 0.0))
      throw std::invalid_argument(fmt::format("actuator.{}: expected a positive finite value, got {}", name, v));
  };
  positive(R, "R");
  positive(C, "C");
  positive(T, "T");
  positive(m, "m");
  positive(k, "k");
  positive(stroke, "stroke");
  if (!(std::isfinite(b) && b >= 0.0))
    throw std::invalid_argument(fmt::format("actuator.b: expected a finite value >= 0, got {}", b));
  if (!(std::isfinite(k_compression) && k_compression >= 0.0))
    throw std::invalid_argument(
        fmt::format("actuator.k_compression: expected a positive finite value (0: the same as k), got {}", k_compression));
  if (!(v_max > v_min)) throw std::invalid_argument("actuator.v_max: must exceed actuator.v_min");
  if (hysteresis == Hysteresis::maxwell) {
    if (elements.empty() || elements.size() > 16)
      throw std::invalid_argument(fmt::format("actuator.hysteresis.elements: expected 1 to 16 elements, got {}", elements.size()));
    for (std::size_t i = 0; i < elements.size(); ++i)
      if (!(std::isfinite(elements[i].k) && elements[i].k > 0.0 && std::isfinite(elements[i].v_break) &&
            elements[i].v_break > 0.0))
        throw std::invalid_argument(fmt::format(
            "actuator.hysteresis.elements[{}]: expected k > 0 V/C and v_break > 0 V, got k = {}, v_break = {}", i,
            elements[i].k, elements[i].v_break));
  }
}

const char* hysteresis_name(Hysteresis h) { return h == Hysteresis::maxwell ? "maxwell" : "none"; }

const char* history_name(HysteresisHistory h) {
  return h == HysteresisHistory::loaded_to_v_max ? "loaded_to_v_max" : "virgin";
}

namespace maxwell {

double voltage(std::span<const MaxwellElement> el, std::span<const double> s, double q) {
  double h = 0.0;
  for (std::size_t i = 0; i < el.size(); ++i) h += std::clamp(el[i].k * (q - s[i]), -el[i].v_break, el[i].v_break);
  return h;
}

void follow(std::span<const MaxwellElement> el, std::span<double> s, double q) {
  for (std::size_t i = 0; i < el.size(); ++i) {
    const double w = el[i].v_break / el[i].k;
    s[i] = std::clamp(s[i], q - w, q + w);
  }
}

double sticking_stiffness(std::span<const MaxwellElement> el, std::span<const double> s, double q) {
  double k = 0.0;
  for (std::size_t i = 0; i < el.size(); ++i)
    if (std::fabs(el[i].k * (q - s[i])) < el[i].v_break * (1.0 - 1e-9)) k += el[i].k;
  return k;
}

double static_charge(std::span<const MaxwellElement> el, std::span<double> s, double c_static, double q0, double V) {
  // f(q) = (q - q0)/c + sum clamp(k_i (q - s_i)) - V is piecewise linear and strictly increasing:
  // Newton on it, kept inside a bracket (bisection where a step leaves it); finite on the pieces.
  double vsum = 0.0;
  for (const auto& e : el) vsum += e.v_break;
  double lo = q0 + c_static * (V - vsum), hi = q0 + c_static * (V + vsum);
  double q = std::clamp(q0 + c_static * V, lo, hi);
  for (int it = 0; it < 200; ++it) {
    double f = (q - q0) / c_static - V, df = 1.0 / c_static;
    for (std::size_t i = 0; i < el.size(); ++i) {
      const double e = el[i].k * (q - s[i]);
      if (e >= el[i].v_break) f += el[i].v_break;
      else if (e <= -el[i].v_break) f -= el[i].v_break;
      else f += e, df += el[i].k;
    }
    if (f == 0.0) break;
    (f > 0.0 ? hi : lo) = q;
    double next = q - f / df;
    if (!(next > lo && next < hi)) next = 0.5 * (lo + hi);
    if (hi - lo <= 1e-15 * std::max(std::fabs(q), 1e-300) || next == q) break;
    q = next;
  }
  follow(el, s, q);
  return q;
}

std::vector<double> initial_slips(const ActuatorParams& p) {
  std::vector<double> s(p.elements.size(), 0.0);
  if (p.hysteresis != Hysteresis::maxwell || p.history == HysteresisHistory::virgin) return s;
  const double c = p.static_capacitance();
  static_charge(p.elements, s, c, 0.0, p.v_max);
  static_charge(p.elements, s, c, 0.0, 0.0);
  return s;
}

double loop_width(const ActuatorParams& p, std::span<const double> s0, double v_top, int n) {
  // x = T/k Vc = T/k (q / c): the static position for a charge (F = 0).
  std::vector<double> s(s0.begin(), s0.end());
  const double c = p.static_capacitance();
  std::vector<double> rise(static_cast<std::size_t>(n) + 1);
  for (int i = 0; i <= n; ++i) rise[static_cast<std::size_t>(i)] = static_charge(p.elements, s, c, 0.0, v_top * i / n);
  double w = 0.0;
  for (int i = n; i >= 0; --i) {
    const double q = static_charge(p.elements, s, c, 0.0, v_top * i / n);
    w = std::max(w, std::fabs(q - rise[static_cast<std::size_t>(i)]));
  }
  return p.T / p.k * w / c;
}

}  // namespace maxwell

ActuatorParams preset(const std::string& name, std::optional<double> load_kg) {
  ActuatorParams p;
  if (name == "PPA40L") {
    // Table 3.2: R 1 Ohm, C 9.6 uF (measured; datasheet 8.8), T 27 N/V, k 90 N/um, b 550 N s/m.
    p.R = 1.0; p.C = 9.6e-6; p.T = 27.0; p.k = 90e6; p.b = 550.0;
    p.stroke = 44e-6; p.v_min = -20.0; p.v_max = 150.0;
    p.m = 0.8;
    if (load_kg) {
      // m_total includes part of the actuator and fixture (ch. 3.4.2); Table 4.1 bandwidths are
      // reproduced with these three values only.
      const double g = *load_kg * 1e3;
      if (std::fabs(g - 3.0) < 0.5) p.m = 0.2;
      else if (std::fabs(g - 230.0) < 0.5) p.m = 0.5;
      else if (std::fabs(g - 415.0) < 0.5) p.m = 0.8;
      else
        throw std::invalid_argument(fmt::format(
            "actuator.load: PPA40L m_total is known for 3 g, 230 g and 415 g loads only, got {} g; "
            "give actuator.m instead", g));
    }
  } else if (name == "PPA120XL") {
    // Table 2.4: C 51 uF, k 71 N/um, stroke 130 um, blocked force 9300 N. T is not given: the
    // blocked-force rule (F_blocked / 150 V) gives 62 N/V, but the same rule gives 31.3 N/V on the
    // PPA40L (4700 N), whose identified T is 27 N/V (Table 3.2; text ~25.5). We scale the rule by
    // that identified-to-datasheet ratio: T = 62 * 27 / 31.33 = 9300 N * 27 / 4700 N = 53.43 N/V
    // (25.5 N/V would give 50.5 N/V). docs/model.md, "PPA120XL calibration".
    // Not given by the dissertation: m_total 0.8 kg calibrated (with T = 53.43 N/V) to the currents of ch. 7.3.1
    // (-51 A for a 270 us actuation, -81 A for 200 us; docs/model.md, "PPA120XL calibration"),
    // b from the PPA40L damping ratio (zeta ~ 0.032, an assumption).
    p.R = 1.0; p.C = 51e-6; p.T = 9300.0 * 27.0 / 4700.0; p.k = 71e6;
    p.stroke = 130e-6; p.v_min = -20.0; p.v_max = 150.0;
    p.m = 0.8;
    p.b = 2.0 * 0.0324 * std::sqrt(p.k * p.m);
    if (load_kg)
      throw std::invalid_argument("actuator.load: no identified m_total for PPA120XL loads; give actuator.m");
  } else {
    throw std::invalid_argument(fmt::format("actuator.preset: expected PPA40L or PPA120XL, got '{}'", name));
  }
  return p;
}

}  // namespace piezo::model
