#include "control/design.hpp"

#include <algorithm>
#include <cmath>
#include <complex>
#include <stdexcept>

#include <fmt/format.h>

namespace piezo::control {

bool Section::integrating() const {
  const double at_one = 1.0 + a[1] + (order == 2 ? a[2] : 0.0);
  return std::fabs(at_one) < 1e-12;
}

SectionType parse_section_type(const std::string& name) {
  if (name == "pi") return SectionType::pi;
  if (name == "notch") return SectionType::notch;
  if (name == "lead") return SectionType::lead;
  if (name == "lag") return SectionType::lag;
  if (name == "first_order") return SectionType::first_order;
  if (name == "second_order") return SectionType::second_order;
  throw std::invalid_argument(
      fmt::format("unknown section type '{}' (expected pi, notch, lead, lag, first_order, second_order)", name));
}

std::string to_string(SectionType t) {
  switch (t) {
    case SectionType::pi: return "pi";
    case SectionType::notch: return "notch";
    case SectionType::lead: return "lead";
    case SectionType::lag: return "lag";
    case SectionType::first_order: return "first_order";
    case SectionType::second_order: return "second_order";
  }
  return "first_order";
}

namespace {
bool finite(const std::optional<double>& v) { return v && std::isfinite(*v); }
}  // namespace

std::vector<std::string> ControllerDesign::problems() const {
  std::vector<std::string> p;
  auto bad = [&](const std::string& key, const std::string& what) { p.push_back(fmt::format("controller.{}: {}", key, what)); };
  if (!(sample_rate > 0.0) || !std::isfinite(sample_rate)) bad("sample_rate", "expected a positive, finite sample rate");
  if (!std::isfinite(gain)) bad("gain", "expected a finite number");
  if (delay_samples < 0 || delay_samples > 100) bad("delay_samples", "expected 0..100");
  if (!(computation_delay >= 0.0) || (sample_rate > 0.0 && computation_delay > 1.0 / sample_rate * (1 + 1e-12)))
    bad("computation_delay", "expected 0 <= delay <= one sample period");
  if (saturation.min && saturation.max && !(*saturation.max > *saturation.min)) bad("saturation", "max must exceed min");
  if (structure == Structure::feedforward && !sections.empty()) bad("sections", "an open_loop controller takes no sections");
  const double Ts = sample_rate > 0.0 ? 1.0 / sample_rate : NAN;
  for (std::size_t i = 0; i < sections.size(); ++i) {
    const SectionDesign& s = sections[i];
    const std::string key = fmt::format("sections[{}]", i);
    if (!std::isfinite(s.gain)) bad(key + ".gain", "expected a finite number");
    auto need = [&](const std::optional<double>& v, const char* name) {
      if (!finite(v)) bad(key + "." + name, fmt::format("required (finite) for a {} section", to_string(s.type)));
      return finite(v);
    };
    switch (s.type) {
      case SectionType::pi:
        need(s.zero, "zero");
        break;
      case SectionType::lead:
      case SectionType::lag:
        if (need(s.zero, "zero") && need(s.pole, "pole")) {
          if (s.type == SectionType::lead && !(*s.zero > *s.pole)) bad(key, "lead: the zero must exceed the pole (eq. 4.9)");
          if (s.type == SectionType::lag && !(*s.zero < *s.pole)) bad(key, "lag: the zero must be below the pole (eq. 4.9)");
          if (!(std::fabs(*s.pole) < 1.0)) bad(key + ".pole", "expected inside the unit circle (|pole| < 1)");
        }
        break;
      case SectionType::notch: {
        const bool f = need(s.frequency, "frequency"), zz = need(s.zeta_z, "zeta_z"), zp = need(s.zeta_p, "zeta_p");
        const double fp = s.pole_frequency.value_or(s.frequency.value_or(NAN));
        if (f && !(*s.frequency > 0.0)) bad(key + ".frequency", "expected > 0 Hz");
        if (s.pole_frequency && !(*s.pole_frequency > 0.0)) bad(key + ".pole_frequency", "expected > 0 Hz");
        if (f && std::isfinite(Ts) && (*s.frequency >= 0.5 / Ts || fp >= 0.5 / Ts))
          bad(key, fmt::format("notch frequency must be below Nyquist ({:g} Hz)", 0.5 / Ts));
        if (zz && !(*s.zeta_z >= 0.0)) bad(key + ".zeta_z", "expected >= 0");
        if (zp && !(*s.zeta_p > 0.0)) bad(key + ".zeta_p", "expected > 0");
        break;
      }
      case SectionType::first_order:
      case SectionType::second_order: {
        const int order = s.type == SectionType::first_order ? 1 : 2;
        for (int j = 0; j < 3; ++j)
          if (!std::isfinite(s.num[j]) || !std::isfinite(s.den[j])) bad(key, "non-finite coefficient");
        if (s.den[0] != 1.0) bad(key + ".den", "expected a leading coefficient of 1 (normalised)");
        if (order == 1 && (s.num[2] != 0.0 || s.den[2] != 0.0)) bad(key, "a first-order section has two coefficients");
        break;
      }
    }
  }
  return p;
}

// ---------------------------------------------------------------------------------------------
// Design helpers

namespace {
// z^2 + a1 z + a2 for the pair s = -zeta w +- j w sqrt(1 - zeta^2), mapped by z = exp(s Ts).
std::array<double, 2> pair_coeffs(double f_hz, double zeta, double Ts) {
  const double w = 2.0 * M_PI * f_hz;
  if (zeta >= 1.0) {  // two real poles: exp(Ts * (-zeta w +- w sqrt(zeta^2-1)))
    const double r = w * std::sqrt(zeta * zeta - 1.0);
    const double z1 = std::exp(Ts * (-zeta * w + r)), z2 = std::exp(Ts * (-zeta * w - r));
    return {-(z1 + z2), z1 * z2};
  }
  const std::complex<double> s(-zeta * w, w * std::sqrt(1.0 - zeta * zeta));
  const auto z = std::exp(s * Ts);
  return {-2.0 * z.real(), std::norm(z)};
}
}  // namespace

Section notch(double f_z_hz, double zeta_z, double f_p_hz, double zeta_p, double Ts) {
  if (!(f_z_hz > 0 && f_p_hz > 0) || !(zeta_z >= 0 && zeta_p > 0))
    throw std::invalid_argument("notch: frequencies must be > 0, zeta_z >= 0, zeta_p > 0");
  if (f_z_hz >= 0.5 / Ts || f_p_hz >= 0.5 / Ts) throw std::invalid_argument("notch: frequency above Nyquist");
  const auto zc = pair_coeffs(f_z_hz, zeta_z, Ts), pc = pair_coeffs(f_p_hz, zeta_p, Ts);
  Section s;
  s.order = 2;
  s.label = "notch";
  s.a = {1.0, pc[0], pc[1]};
  const double k = (1.0 + pc[0] + pc[1]) / (1.0 + zc[0] + zc[1]);  // unity DC gain
  s.b = {k, k * zc[0], k * zc[1]};
  return s;
}

Section pi(double zero) {
  Section s;
  s.order = 1;
  s.label = "pi";
  s.b = {1.0, -zero, 0.0};
  s.a = {1.0, -1.0, 0.0};
  return s;
}

Section lead_lag(double zero, double pole, bool lead) {
  if (lead && !(zero > pole)) throw std::invalid_argument("lead: the zero must exceed the pole (eq. 4.9)");
  if (!lead && !(zero < pole)) throw std::invalid_argument("lag: the zero must be below the pole (eq. 4.9)");
  if (std::fabs(pole) >= 1.0) throw std::invalid_argument("lead/lag: the pole must lie inside the unit circle");
  Section s;
  s.order = 1;
  s.label = lead ? "lead" : "lag";
  s.b = {1.0, -zero, 0.0};
  s.a = {1.0, -pole, 0.0};
  return s;
}

Section build_section(const SectionDesign& d, double Ts) {
  switch (d.type) {
    case SectionType::pi: return pi(d.zero.value_or(NAN));
    case SectionType::lead:
    case SectionType::lag: return lead_lag(d.zero.value_or(NAN), d.pole.value_or(NAN), d.type == SectionType::lead);
    case SectionType::notch: {
      const double f = d.frequency.value_or(NAN);
      return notch(f, d.zeta_z.value_or(NAN), d.pole_frequency.value_or(f), d.zeta_p.value_or(NAN), Ts);
    }
    case SectionType::first_order:
    case SectionType::second_order: {
      Section s;
      s.order = d.type == SectionType::first_order ? 1 : 2;
      s.label = "section";
      s.b = d.num;
      s.a = d.den;
      return s;
    }
  }
  throw std::invalid_argument("unknown section type");
}

SectionDesign raw_design(const Section& s) {
  SectionDesign d;
  d.type = s.order == 1 ? SectionType::first_order : SectionType::second_order;
  d.num = s.b;
  d.den = s.a;
  return d;
}

}  // namespace piezo::control
