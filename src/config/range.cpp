#include "config/range.hpp"

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <optional>
#include <stdexcept>

#include <fmt/format.h>

#include "config/parameters.hpp"
#include "text/text.hpp"
#include "units/quantity.hpp"

namespace piezo::config {

std::string printable(std::string_view text, std::size_t max) {
  std::string out;
  std::size_t n = 0;
  for (const char ch : text) {
    if (n++ == max) {
      out += "...";
      break;
    }
    const auto u = static_cast<unsigned char>(ch);
    if (u < 0x20 || u == 0x7f) out += fmt::format("\\x{:02x}", u);
    else out += ch;
  }
  return out;
}

namespace {

using text::trim;

bool is_percent(std::string_view t) { return !t.empty() && t.back() == '%'; }

[[noreturn]] void refuse(std::string_view text, const std::string& why) {
  // The reason may quote parts of the text (a unit, a name): escape those too.
  throw std::invalid_argument(fmt::format("'{}': {}", printable(text), printable(why, 600)));
}

double bound(std::string_view text, std::string_view part, std::string_view kind, bool percent) {
  try {
    if (percent) {
      const units::Quantity q = units::parse(part);  // "150%" -> 1.5
      if (q.dim != units::Dimension{}) throw std::invalid_argument("expected a number in %");
      return q.si;
    }
    if (!kind.empty()) return units::parse_as(part, units::kind(kind));
    const units::Quantity q = units::parse(part);
    if (q.dim != units::Dimension{}) throw std::invalid_argument("expected a plain number");
    return q.si;
  } catch (const std::invalid_argument& e) {
    refuse(text, e.what());
  }
}

std::vector<std::string_view> fields(std::string_view s) {
  auto out = text::split(s, ':', text::kBlanks);
  if (out.size() > 4) out.resize(4);  // too many either way
  return out;
}

std::string form_of(const RangeRules& r) {
  if (!r.form.empty()) return r.form;
  switch (r.steps) {
    case RangeRules::Steps::none: return "lo:hi";
    case RangeRules::Steps::optional: return "lo:hi or lo:hi:n";
    case RangeRules::Steps::required: return "lo:hi:n";
  }
  return "lo:hi";
}

// The interval of `body` ("lo:hi[:n]"), quoting `text` (the whole argument) in messages.
Interval interval_of(std::string_view text, std::string_view body, std::string_view kind, const RangeRules& rules) {
  const auto f = fields(body);
  const bool with_steps = f.size() == 3;
  if (f.size() < 2 || f.size() > 3 || (with_steps && rules.steps == RangeRules::Steps::none) ||
      (!with_steps && rules.steps == RangeRules::Steps::required) || f[0].empty() || f[1].empty())
    refuse(text, "expected " + form_of(rules));
  Interval r;
  const bool pa = is_percent(f[0]), pb = is_percent(f[1]);
  if (pa != pb) refuse(text, "give both bounds in % or both with units");
  r.relative = pa;
  if (r.relative && !rules.relative) refuse(text, "expected bounds with units, not in %");
  if (!r.relative && !rules.absolute) refuse(text, "expected bounds in % of the nominal value, e.g. 50%:150%");
  r.lo = bound(text, f[0], kind, pa);
  r.hi = bound(text, f[1], kind, pb);
  if (!std::isfinite(r.lo) || !std::isfinite(r.hi)) refuse(text, "expected finite bounds");
  if (with_steps) {
    const std::string n(f[2]);
    char* end = nullptr;
    errno = 0;
    const long steps = std::strtol(n.c_str(), &end, 10);
    if (n.empty() || *end != '\0' || errno == ERANGE || steps < 1 || steps > rules.max_steps)
      refuse(text, fmt::format("steps must be a whole number 1..{}, got '{}'", rules.max_steps, n));
    r.steps = static_cast<int>(steps);
  }
  if (rules.one_point && r.lo == r.hi) {
    if (r.steps > 1) refuse(text, "lo = hi needs one step");
  } else if (!(r.lo < r.hi)) {
    refuse(text, "expected lo < hi");
  } else if (r.steps == 1) {
    refuse(text, "one step needs lo = hi");
  }
  return r;
}

}  // namespace

Interval parse_interval(std::string_view text, std::string_view kind, const RangeRules& rules) {
  return interval_of(text, trim(text), kind, rules);
}

Range parse_range(const Config& base, std::string_view text, const RangeRules& rules) {
  const auto eq = text.find('=');
  if (eq == std::string_view::npos || trim(text.substr(0, eq)).empty())
    refuse(text, "expected " + (rules.form.empty() ? "name=" + form_of(rules) : rules.form));
  Range r;
  r.text = std::string(text);
  r.name = std::string(trim(text.substr(0, eq)));
  std::optional<Param> p;
  try {
    p = param(base, r.name);
  } catch (const std::invalid_argument& e) {
    refuse(text, e.what());
  }
  r.path = p->path();
  r.interval = interval_of(text, trim(text.substr(eq + 1)), p->info().kind, rules);
  r.nominal = p->get(base);
  if (r.interval.relative && (r.nominal == 0.0 || !std::isfinite(r.nominal)))
    refuse(text, fmt::format("a % range needs a nonzero nominal value, and {} is {} here: give both bounds with units",
                             r.path, p->info().unit.empty() ? fmt::format("{:g}", r.nominal) : units::format(r.nominal, p->info().unit)));
  if (rules.check_values)
    for (const double x : {r.lo_si(), r.hi_si()})
      if (const std::string why = p->check(x); !why.empty()) refuse(text, why);
  return r;
}

void refuse_repeated(const std::vector<Range>& ranges) {
  for (std::size_t i = 0; i < ranges.size(); ++i)
    for (std::size_t j = 0; j < i; ++j)
      if (ranges[i].path == ranges[j].path)
        refuse(ranges[i].text, fmt::format("{} already has a range ('{}')", ranges[i].path, printable(ranges[j].text)));
}

std::vector<Range> parse_ranges(const Config& base, const std::vector<std::string>& texts, const RangeRules& rules) {
  std::vector<Range> out;
  for (const auto& t : texts) {
    out.push_back(parse_range(base, t, rules));
    refuse_repeated(out);
  }
  return out;
}

}  // namespace piezo::config
