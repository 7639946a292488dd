#include "units/quantity.hpp"

#include <cmath>
#include <cstdlib>
#include <stdexcept>
#include <string>
#include <vector>

#include <fmt/format.h>

#include "text/text.hpp"

namespace piezo::units {
namespace {

constexpr Dimension D(int kg, int m, int s, int a) { return Dimension{{kg, m, s, a}}; }

struct Symbol {
  std::string_view text;
  double scale;
  Dimension dim;
};

// Base symbols. "g" carries the kg scale; "%" and "ppm" are dimensionless ratios.
const std::vector<Symbol>& symbols() {
  static const std::vector<Symbol> s = {
      {"Ohm", 1.0, D(1, 2, -3, -2)}, {"ohm", 1.0, D(1, 2, -3, -2)}, {"Ω", 1.0, D(1, 2, -3, -2)},
      {"Hz", 1.0, D(0, 0, -1, 0)},   {"N", 1.0, D(1, 1, -2, 0)},    {"V", 1.0, D(1, 2, -3, -1)},
      {"A", 1.0, D(0, 0, 0, 1)},     {"F", 1.0, D(-1, -2, 4, 2)},   {"H", 1.0, D(1, 2, -2, -2)},
      {"W", 1.0, D(1, 2, -3, 0)},    {"J", 1.0, D(1, 2, -2, 0)},    {"C", 1.0, D(0, 0, 1, 1)},
      {"g", 1e-3, D(1, 0, 0, 0)},    {"m", 1.0, D(0, 1, 0, 0)},     {"s", 1.0, D(0, 0, 1, 0)},
  };
  return s;
}

struct Prefix {
  std::string_view text;
  double scale;
};
const std::vector<Prefix>& prefixes() {
  static const std::vector<Prefix> p = {{"G", 1e9}, {"M", 1e6}, {"k", 1e3},  {"m", 1e-3},
                                        {"u", 1e-6}, {"µ", 1e-6}, {"μ", 1e-6}, {"n", 1e-9},
                                        {"p", 1e-12}};
  return p;
}

struct Factor {
  double scale = 1.0;
  Dimension dim;
};

Factor mul(Factor a, const Factor& b, int sign) {
  a.scale *= std::pow(b.scale, sign);
  for (int i = 0; i < 4; ++i) a.dim.exp[i] += sign * b.dim.exp[i];
  return a;
}

bool parse_symbol(std::string_view t, Factor& out) {
  for (const auto& s : symbols())
    if (t == s.text) {
      out = {s.scale, s.dim};
      return true;
    }
  for (const auto& p : prefixes()) {
    if (t.size() <= p.text.size() || t.substr(0, p.text.size()) != p.text) continue;
    auto rest = t.substr(p.text.size());
    for (const auto& s : symbols())
      if (rest == s.text) {
        out = {p.scale * s.scale, s.dim};
        return true;
      }
  }
  return false;
}

// Longest prefixed symbol in bytes ("µOhm" = 2 + 3).
constexpr std::size_t kMaxSymbolBytes = 5;

// Parses the power of a token: "^n" with an optional sign and |n| <= kMaxUnitPower, or a
// trailing '2' / '3'. Returns false for a malformed power; strips it from `t`.
bool split_power(std::string_view& t, int& power) {
  power = 1;
  if (auto caret = t.find('^'); caret != std::string_view::npos) {
    std::string_view e = t.substr(caret + 1);
    t = t.substr(0, caret);
    int sign = 1;
    if (!e.empty() && (e[0] == '-' || e[0] == '+')) {
      sign = e[0] == '-' ? -1 : 1;
      e.remove_prefix(1);
    }
    if (e.empty() || e.size() > 2) return false;  // |n| <= 9 needs at most one digit (two with a 0)
    int v = 0;
    for (char c : e) {
      if (c < '0' || c > '9') return false;
      v = v * 10 + (c - '0');
    }
    if (v > kMaxUnitPower) return false;
    power = sign * v;
  } else if (!t.empty() && (t.back() == '2' || t.back() == '3')) {
    power = t.back() - '0';
    t = t.substr(0, t.size() - 1);
  }
  return true;
}

// One token may be a run of symbols without separator ("Ns", "mmmm"). The whole token as one
// prefixed symbol wins; otherwise the shortest leading symbol whose remainder still parses.
// Dynamic programming from the right: ok[i] says t[i..] is a run of symbols. O(n) work, no
// recursion, since a symbol is at most kMaxSymbolBytes long.
bool parse_token(std::string_view t, Factor& out) {
  int power = 1;
  if (!split_power(t, power) || t.empty()) return false;
  const std::size_t n = t.size();
  std::vector<char> ok(n + 1, 0);
  ok[n] = 1;
  Factor tmp;
  for (std::size_t i = n; i-- > 0;) {
    if (n - i <= kMaxSymbolBytes && parse_symbol(t.substr(i), tmp)) {
      ok[i] = 1;
      continue;
    }
    for (std::size_t len = 1; len <= kMaxSymbolBytes && i + len < n && !ok[i]; ++len)
      if (ok[i + len] && parse_symbol(t.substr(i, len), tmp)) ok[i] = 1;
  }
  if (!ok[0]) return false;
  Factor f;
  for (std::size_t i = 0; i < n;) {
    Factor a;
    if (n - i <= kMaxSymbolBytes && parse_symbol(t.substr(i), a)) {
      f = mul(f, a, 1);
      break;
    }
    std::size_t len = 1;
    while (!(i + len < n && ok[i + len] && parse_symbol(t.substr(i, len), a))) ++len;
    f = mul(f, a, 1);
    i += len;
  }
  out = Factor{};
  for (int i = 0; i < std::abs(power); ++i) out = mul(out, f, power > 0 ? 1 : -1);
  return true;
}

Factor parse_unit(std::string_view u) {
  Factor total;
  if (u.empty()) return total;
  if (u == "%") return {1e-2, {}};
  if (u == "ppm") return {1e-6, {}};
  int sign = 1;
  std::string tok;
  auto flush = [&] {
    if (tok.empty()) throw std::invalid_argument("empty unit factor");
    Factor f;
    if (!parse_token(tok, f)) throw std::invalid_argument("unknown unit '" + tok + "'");
    total = mul(total, f, sign);
    tok.clear();
  };
  for (size_t i = 0; i < u.size(); ++i) {
    char c = u[i];
    if (c == '/') {
      flush();
      if (sign < 0) throw std::invalid_argument("more than one '/' in unit");
      sign = -1;
    } else if (c == '*' || c == '.' || c == ' ') {
      flush();
    } else if (static_cast<unsigned char>(c) == 0xC2 && i + 1 < u.size() &&
               static_cast<unsigned char>(u[i + 1]) == 0xB7) {  // '·'
      flush();
      ++i;
    } else {
      tok.push_back(c);
    }
  }
  flush();
  return total;
}


// Text as echoed in an error message: long input is cut, so the message stays one short line.
std::string shown(std::string_view t) {
  constexpr std::size_t kShow = 40;
  return t.size() <= kShow ? std::string(t) : fmt::format("{}... ({} characters)", t.substr(0, kShow), t.size());
}

std::string unit_text(const Dimension& d) {
  for (const auto& s : symbols())
    if (s.dim == d && s.scale == 1.0) return std::string(s.text);
  return "SI";
}

}  // namespace

const Kind& kind(std::string_view name) {
  static const std::vector<Kind> kinds = {
      {"dimensionless", "", D(0, 0, 0, 0)},
      {"time", "s", D(0, 0, 1, 0)},
      {"frequency", "Hz", D(0, 0, -1, 0)},
      {"length", "m", D(0, 1, 0, 0)},
      {"mass", "kg", D(1, 0, 0, 0)},
      {"voltage", "V", D(1, 2, -3, -1)},
      {"current", "A", D(0, 0, 0, 1)},
      {"resistance", "Ohm", D(1, 2, -3, -2)},
      {"capacitance", "F", D(-1, -2, 4, 2)},
      {"elastance", "V/C", D(1, 2, -4, -2)},
      {"inductance", "H", D(1, 2, -2, -2)},
      {"force", "N", D(1, 1, -2, 0)},
      {"force_per_voltage", "N/V", D(0, -1, 1, 1)},
      {"stiffness", "N/m", D(1, 0, -2, 0)},
      {"damping", "N*s/m", D(1, 0, -1, 0)},
      {"voltage_per_length", "V/m", D(1, 1, -3, -1)},
      {"power", "W", D(1, 2, -3, 0)},
      {"energy", "J", D(1, 2, -2, 0)},
      {"current_slew", "A/s", D(0, 0, -1, 1)},
      {"area", "m^2", D(0, 2, 0, 0)},
      {"density", "kg/m^3", D(1, -3, 0, 0)},
      {"pressure", "N/m^2", D(1, -1, -2, 0)},
  };
  for (const auto& k : kinds)
    if (k.name == name) return k;
  throw std::invalid_argument("unknown quantity kind '" + std::string(name) + "'");
}

std::size_t scan_number(std::string_view t, double& value) {
  std::size_t i = 0;
  auto digits = [&] {
    const std::size_t b = i;
    while (i < t.size() && t[i] >= '0' && t[i] <= '9') ++i;
    return i - b;
  };
  if (i < t.size() && (t[i] == '+' || t[i] == '-')) ++i;
  std::size_t mant = digits();
  if (i < t.size() && t[i] == '.') {
    ++i;
    mant += digits();
  }
  if (mant == 0) return 0;
  if (i < t.size() && (t[i] == 'e' || t[i] == 'E')) {
    std::size_t j = i + 1;
    if (j < t.size() && (t[j] == '+' || t[j] == '-')) ++j;
    if (j < t.size() && t[j] >= '0' && t[j] <= '9') {
      i = j;
      digits();
    }
  }
  // strtod on the scanned copy only: the grammar above excludes its hex/inf/nan forms.
  const std::string copy(t.substr(0, i));
  value = std::strtod(copy.c_str(), nullptr);
  return i;
}

Quantity parse(std::string_view text) {
  if (text.size() > kMaxQuantityLength)
    throw std::invalid_argument(fmt::format("value is {} characters long (at most {})", text.size(), kMaxQuantityLength));
  std::string s(text::trim(text, text::kWhiteSpace));
  if (s.empty()) throw std::invalid_argument("empty value");
  double v = 0.0;
  const std::size_t used = scan_number(s, v);
  if (used == 0) throw std::invalid_argument("'" + s + "' does not start with a number");
  if (!std::isfinite(v)) throw std::invalid_argument("'" + s + "' is not a finite number");
  std::string unit(text::trim(std::string_view(s).substr(used), text::kWhiteSpace));
  Factor f = parse_unit(unit);
  return {v * f.scale, f.dim, unit.empty()};
}

double parse_as(std::string_view text, const Kind& k) {
  Quantity q;
  try {
    q = parse(text);
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(fmt::format("expected a {} in {}, got '{}' ({})", k.name,
                                            k.si_unit.empty() ? "plain numbers" : k.si_unit,
                                            shown(text), e.what()));
  }
  // A bare number is SI; "%" and "ppm" pass only where the kind is dimensionless.
  if (!q.bare && !(q.dim == k.dim)) {
    throw std::invalid_argument(fmt::format("expected a {} in {}, got '{}' (a quantity in {})", k.name,
                                            k.si_unit.empty() ? "plain numbers" : k.si_unit,
                                            shown(text), unit_text(q.dim)));
  }
  return q.si;
}

std::string format(double si, std::string_view unit, int significant) {
  if (!std::isfinite(si)) return fmt::format("{} {}", si, unit);
  if (unit == "%") return fmt::format("{:.{}g} %", si * 100.0, significant);
  if (unit == "kg") return format(si * 1e3, "g", significant);  // prefixes go on the gram: 800 g, 1.2 kg
  if (si == 0.0) return fmt::format("0 {}", unit);
  static const std::vector<std::pair<double, const char*>> p = {
      {1e9, "G"}, {1e6, "M"}, {1e3, "k"}, {1.0, ""}, {1e-3, "m"}, {1e-6, "u"}, {1e-9, "n"}, {1e-12, "p"}};
  double a = std::fabs(si);
  for (const auto& [scale, name] : p) {
    if (a >= scale * 0.99995) return fmt::format("{:.{}g} {}{}", si / scale, significant, name, unit);
  }
  return fmt::format("{:.{}g} {}", si, significant, unit);
}

}  // namespace piezo::units
