#include "tune/spec.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string_view>

#include <fmt/format.h>

#include "text/text.hpp"
#include "units/quantity.hpp"

namespace piezo::tune {

namespace {
struct Name {
  Quantity q;
  const char* name;
};
constexpr Name kNames[] = {{Quantity::rise, "rise"},         {Quantity::t_sw, "t_sw"},
                           {Quantity::overshoot, "overshoot"}, {Quantity::undershoot, "undershoot"},
                           {Quantity::settling, "settling"}, {Quantity::gm, "gm"},
                           {Quantity::pm, "pm"},             {Quantity::bandwidth, "bandwidth"},
                           {Quantity::peak_s, "peak_s"},     {Quantity::disk_alpha, "disk_alpha"}};

using text::trim;

/// "<number><suffix>" with one of the given suffixes (empty text after the number refused).
double number_with_suffix(const std::string& text, std::initializer_list<std::string_view> suffixes,
                          const char* what) {
  double v = 0;
  const std::size_t used = units::scan_number(text, v);
  if (used == 0) throw std::invalid_argument(fmt::format("expected {}", what));
  std::string rest(trim(text.substr(used)));
  for (auto s : suffixes)
    if (rest == s) {
      if (!std::isfinite(v)) throw std::invalid_argument("number out of range");
      return v;
    }
  throw std::invalid_argument(fmt::format("expected {}", what));
}

double value_for(Quantity q, const std::string& text) {
  switch (q) {
    case Quantity::rise:
    case Quantity::t_sw:
    case Quantity::settling: {
      const double v = units::parse_as(text, units::kind("time"));
      if (units::parse(text).bare) throw std::invalid_argument("expected a time with its unit, e.g. 250us");
      if (!(v > 0.0) || !std::isfinite(v)) throw std::invalid_argument("expected a positive time");
      return v;
    }
    case Quantity::overshoot:
    case Quantity::undershoot: {
      const double v = number_with_suffix(text, {"%"}, "a percentage, e.g. 10%");
      if (!(v >= 0.0)) throw std::invalid_argument("expected a percentage >= 0");
      return v;
    }
    case Quantity::gm:
    case Quantity::peak_s: {
      const double v = number_with_suffix(text, {"dB", "db"}, "a level in dB, e.g. 6dB");
      if (q == Quantity::peak_s && !(v > 0.0)) throw std::invalid_argument("expected a peak above 0 dB (Ms >= 1)");
      return v;
    }
    case Quantity::pm: {
      const double v = number_with_suffix(text, {"deg", "°"}, "an angle in degrees, e.g. 40deg");
      if (!(v >= 0.0 && v < 180.0)) throw std::invalid_argument("expected a phase margin in [0, 180) deg");
      return v;
    }
    case Quantity::disk_alpha: {
      char* end = nullptr;
      const double v = std::strtod(text.c_str(), &end);
      if (text.empty() || end != text.c_str() + text.size()) throw std::invalid_argument("expected a number, e.g. 0.5");
      if (!(v > 0.0 && v <= 2.0)) throw std::invalid_argument("expected a disk margin alpha in (0, 2]");
      return v;
    }
    case Quantity::bandwidth: {
      const double v = units::parse_as(text, units::kind("frequency"));
      if (units::parse(text).bare) throw std::invalid_argument("expected a frequency with its unit, e.g. 1500Hz");
      if (!(v > 0.0) || !std::isfinite(v)) throw std::invalid_argument("expected a positive frequency");
      return v;
    }
  }
  throw std::invalid_argument("unknown quantity");
}
}  // namespace

std::string to_string(Quantity q) {
  for (const auto& n : kNames)
    if (n.q == q) return n.name;
  return "rise";
}

Quantity parse_quantity(const std::string& name) {
  for (const auto& n : kNames)
    if (name == n.name) return n.q;
  throw std::invalid_argument(fmt::format(
      "unknown quantity '{}' (expected rise, t_sw, overshoot, undershoot, settling, gm, pm, bandwidth, peak_s or "
      "disk_alpha)", name));
}

bool time_domain(Quantity q) {
  return q == Quantity::rise || q == Quantity::t_sw || q == Quantity::overshoot || q == Quantity::undershoot ||
         q == Quantity::settling;
}
bool upper_limit(Quantity q) { return time_domain(q) || q == Quantity::peak_s; }

std::string unit_of(Quantity q) {
  switch (q) {
    case Quantity::rise:
    case Quantity::t_sw:
    case Quantity::settling: return "s";
    case Quantity::overshoot:
    case Quantity::undershoot: return "%";
    case Quantity::gm:
    case Quantity::peak_s: return "dB";
    case Quantity::pm: return "deg";
    case Quantity::bandwidth: return "Hz";
    case Quantity::disk_alpha: return "";
  }
  return "";
}

std::string format_value(Quantity q, double v) {
  if (std::isnan(v)) return "undefined";
  if (std::isinf(v)) return time_domain(q) ? "not within the response window" : v > 0 ? "unbounded" : "-unbounded";
  const std::string u = unit_of(q);
  if (u == "s" || u == "Hz") return units::format(v, u, 3);
  if (u.empty()) return fmt::format("{:.3g}", v);
  return fmt::format("{:.3g} {}", v, u);
}

std::string to_string(Response r) { return r == Response::step ? "step" : "reference"; }

Response parse_response(const std::string& text) {
  if (text == "step") return Response::step;
  if (text == "reference") return Response::reference;
  throw std::invalid_argument(fmt::format("response '{}': expected step or reference", text));
}

bool Target::met(double value) const {
  if (std::isnan(value)) return false;
  return upper() ? value <= limit : value >= limit;
}

Target parse_target(const std::string& text) {
  const auto eq = text.find('=');
  if (eq == std::string::npos || eq == 0)
    throw std::invalid_argument(fmt::format("target '{}': expected name=value, e.g. rise=250us", text));
  Target t;
  t.text = text;
  const std::string name(trim(text.substr(0, eq))), value(trim(text.substr(eq + 1)));
  try {
    t.quantity = parse_quantity(name);
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(fmt::format("target '{}': {}", text, e.what()));
  }
  try {
    t.limit = value_for(t.quantity, value);
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(fmt::format("target '{}': {}", text, e.what()));
  }
  return t;
}

Target limit_target(Quantity q, const std::string& value) {
  Target t;
  t.quantity = q;
  t.text = fmt::format("{}{}{}", to_string(q), upper_limit(q) ? "<=" : ">=", value);
  try {
    t.limit = value_for(q, std::string(trim(value)));
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(fmt::format("{} limit '{}': {}", to_string(q), value, e.what()));
  }
  return t;
}

void Spec::validate() const {
  for (std::size_t i = 0; i < targets.size(); ++i)
    for (std::size_t j = 0; j < i; ++j)
      if (targets[i].quantity == targets[j].quantity)
        throw std::invalid_argument(fmt::format("target '{}': {} is already limited by '{}'", targets[i].text,
                                                to_string(targets[i].quantity), targets[j].text));
  if (!upper_limit(objective))
    throw std::invalid_argument(fmt::format(
        "objective {}: expected a quantity to minimise (rise, t_sw, overshoot, undershoot, settling, peak_s)",
        to_string(objective)));
}

void add_default_floors(Spec& spec) {
  auto has = [&](Quantity q) {
    return std::any_of(spec.targets.begin(), spec.targets.end(), [&](const Target& t) { return t.quantity == q; });
  };
  if (!has(Quantity::gm)) {
    Target t;
    t.quantity = Quantity::gm;
    t.limit = kFloorGmDb;
    t.text = fmt::format("gm>={:g}dB", kFloorGmDb);
    t.floor = true;
    spec.targets.push_back(t);
  }
  if (!has(Quantity::pm)) {
    Target t;
    t.quantity = Quantity::pm;
    t.limit = kFloorPmDeg;
    t.text = fmt::format("pm>={:g}deg", kFloorPmDeg);
    t.floor = true;
    spec.targets.push_back(t);
  }
}

std::string describe_limits(const Spec& spec) {
  std::string s;
  for (const auto& t : spec.targets)
    s += fmt::format("  {} {} {}{}\n", to_string(t.quantity), t.upper() ? "<=" : ">=", format_value(t.quantity, t.limit),
                     t.floor ? " (default floor; a gm / pm limit replaces it)" : "");
  return s;
}

}  // namespace piezo::tune
