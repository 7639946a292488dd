#include "sweep/plan.hpp"

#include <cmath>
#include <stdexcept>

#include <fmt/format.h>

#include "batch/random.hpp"
#include "config/range.hpp"
#include "text/text.hpp"
#include "units/quantity.hpp"

namespace piezo::sweep {

std::string to_string(Mode m) {
  switch (m) {
    case Mode::sensitivity: return "sensitivity";
    case Mode::grid: return "grid";
    case Mode::montecarlo: return "montecarlo";
  }
  return "sensitivity";
}

namespace {

using text::trim;

bool is_percent(const std::string& t) { return !t.empty() && t.back() == '%'; }

/// A value of parameter p: with units of its kind, or a plain number for kind-less ones.
double quantity(const config::Param& p, const std::string& text, const std::string& spec) {
  try {
    if (!p.info().kind.empty()) return units::parse_as(text, units::kind(p.info().kind));
    const units::Quantity q = units::parse(text);
    if (q.dim != units::Dimension{}) throw std::invalid_argument("expected a plain number");
    return q.si;
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(fmt::format("'{}': {}", spec, e.what()));
  }
}

double percent(const std::string& text, const std::string& spec) {
  try {
    return units::parse(text).si;  // "150%" -> 1.5
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(fmt::format("'{}': {}", spec, e.what()));
  }
}

std::pair<std::string, std::string> name_and_rest(const std::string& spec, const char* example) {
  const auto eq = spec.find('=');
  if (eq == std::string::npos || eq == 0)
    throw std::invalid_argument(fmt::format("'{}': expected name=..., e.g. {}", spec, example));
  return {std::string(trim(spec.substr(0, eq))), std::string(trim(spec.substr(eq + 1)))};
}

config::Param resolve(const Config& base, const std::string& name, const std::string& spec) {
  try {
    config::Param p = config::param(base, name);
    // A linear plant stands in for the actuator and chain: their parameters change nothing.
    const std::string& path = p.path();
    if (base.scenario.linear_plant && (path.rfind("actuator.", 0) == 0 || path.rfind("chain.", 0) == 0))
      throw std::invalid_argument(fmt::format("{}: the scenario's linear plant (plant.type {}) replaces the actuator and "
                                              "chain, so it changes nothing; sweep the controller's parameters",
                                              path, base.scenario.linear_plant->type));
    return p;
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(fmt::format("'{}': {}", spec, e.what()));
  }
}


}  // namespace

Range parse_range(const std::string& spec, const Config& base) {
  config::RangeRules rules;
  rules.steps = config::RangeRules::Steps::required;
  rules.one_point = true;
  rules.check_values = false;  // check_plan checks every value with the whole config
  rules.form = "name=lo:hi:steps, e.g. m=0.4kg:1.2kg:9 or k=50%:150%:11";
  const config::Range c = config::parse_range(base, spec, rules);
  Range r;
  r.name = c.name;
  r.lo = c.interval.lo;
  r.hi = c.interval.hi;
  r.steps = c.interval.steps;
  r.relative = c.interval.relative;
  return r;
}

Distribution parse_distribution(const std::string& spec, const Config& base) {
  const auto [name, rest] = name_and_rest(spec, "m=normal(0.8kg,5%)");
  const config::Param p = resolve(base, name, spec);
  const auto open = rest.find('(');
  if (open == std::string::npos || rest.back() != ')')
    throw std::invalid_argument(
        fmt::format("'{}': expected normal(mean,sd), uniform(lo,hi) or lognormal(median,sigma)", spec));
  const std::string kind(trim(rest.substr(0, open)));
  const auto args = text::split_copy(std::string_view(rest).substr(open + 1, rest.size() - open - 2), ',', text::kBlanks);
  if (args.size() != 2 || args[0].empty() || args[1].empty())
    throw std::invalid_argument(fmt::format("'{}': expected two arguments, e.g. {}=normal(0.8kg,5%)", spec, name));
  Distribution d;
  d.name = name;
  const double nominal = p.get(base);
  const bool of_nominal = is_percent(args[0]) || (kind == "uniform" && is_percent(args[1]));
  if (of_nominal && (nominal == 0.0 || !std::isfinite(nominal)))
    throw std::invalid_argument(fmt::format("'{}': a value in % needs a nonzero nominal value, and {} is {:g} here: "
                                            "give it with units", config::printable(spec), p.path(), nominal));
  if (kind == "normal" || kind == "lognormal") {
    d.kind = kind == "normal" ? Distribution::Kind::normal : Distribution::Kind::lognormal;
    d.a = is_percent(args[0]) ? percent(args[0], spec) * nominal : quantity(p, args[0], spec);
    if (d.kind == Distribution::Kind::normal && is_percent(args[1]) && d.a == 0.0)
      throw std::invalid_argument(fmt::format("'{}': a spread in % of a zero mean is zero: give it with units",
                                              config::printable(spec)));
    if (d.kind == Distribution::Kind::normal)
      d.b = is_percent(args[1]) ? percent(args[1], spec) * std::fabs(d.a) : quantity(p, args[1], spec);
    else if (is_percent(args[1]))
      d.b = percent(args[1], spec);
    else
      throw std::invalid_argument(fmt::format("'{}': the lognormal spread is the sigma of ln(x), in %, e.g. 3%", spec));
    if (!(d.b >= 0.0) || !std::isfinite(d.b)) throw std::invalid_argument(fmt::format("'{}': the spread must be >= 0", spec));
    if (d.kind == Distribution::Kind::lognormal && !(d.a > 0.0))
      throw std::invalid_argument(fmt::format("'{}': a lognormal median must be > 0", spec));
  } else if (kind == "uniform") {
    d.kind = Distribution::Kind::uniform;
    d.a = is_percent(args[0]) ? percent(args[0], spec) * nominal : quantity(p, args[0], spec);
    d.b = is_percent(args[1]) ? percent(args[1], spec) * nominal : quantity(p, args[1], spec);
    if (!(d.b >= d.a)) throw std::invalid_argument(fmt::format("'{}': expected lo <= hi", spec));
  } else {
    throw std::invalid_argument(
        fmt::format("'{}': unknown distribution '{}' (expected normal, uniform or lognormal)", spec, kind));
  }
  return d;
}

std::size_t Plan::variants() const {
  switch (mode) {
    case Mode::sensitivity: return params.size() * static_cast<std::size_t>(ranges.at(0).steps);
    case Mode::grid: {
      std::size_t n = 1;
      for (const auto& r : ranges) n *= static_cast<std::size_t>(r.steps);
      return params.empty() ? 0 : n;
    }
    case Mode::montecarlo: return samples;
  }
  return 0;
}

namespace {
double range_value(const Range& r, int k, double nominal) {
  const double x = r.steps == 1 ? r.lo : r.lo + (r.hi - r.lo) * k / (r.steps - 1);
  return r.relative ? x * nominal : x;
}
}  // namespace

Variant Plan::variant(std::size_t i) const {
  Variant v;
  v.index = i;
  v.values = nominal;
  switch (mode) {
    case Mode::sensitivity: {
      const auto& r = ranges.at(0);
      const std::size_t steps = static_cast<std::size_t>(r.steps);
      v.param = static_cast<int>(i / steps);
      const int k = static_cast<int>(i % steps);
      const double x = r.steps == 1 ? r.lo : r.lo + (r.hi - r.lo) * k / (r.steps - 1);
      v.factor = x;
      v.values[static_cast<std::size_t>(v.param)] = x * nominal[static_cast<std::size_t>(v.param)];
      break;
    }
    case Mode::grid: {
      // The last parameter runs fastest.
      std::size_t rest = i;
      for (std::size_t j = params.size(); j-- > 0;) {
        const std::size_t steps = static_cast<std::size_t>(ranges[j].steps);
        v.values[j] = range_value(ranges[j], static_cast<int>(rest % steps), nominal[j]);
        rest /= steps;
      }
      break;
    }
    case Mode::montecarlo: {
      batch::Rng g(batch::derive_seed(seed, i));  // sample i depends on (seed, i) only
      for (std::size_t j = 0; j < dists.size(); ++j) {
        const auto& d = dists[j];
        switch (d.kind) {
          case Distribution::Kind::normal: v.values[j] = d.a + d.b * g.normal(); break;
          case Distribution::Kind::uniform: v.values[j] = d.a + (d.b - d.a) * g.uniform(); break;
          case Distribution::Kind::lognormal: v.values[j] = d.a * std::exp(d.b * g.normal()); break;
        }
      }
      break;
    }
  }
  return v;
}

std::string Plan::fingerprint(const Config& base) const {
  std::string s = fmt::format("{}|{}|{}|{}|", to_string(mode), samples, seed, remap);
  for (std::size_t j = 0; j < params.size(); ++j) s += fmt::format("{}={:.17g};", params[j].path(), nominal[j]);
  for (const auto& r : ranges) s += fmt::format("{}:{:.17g}:{:.17g}:{}:{};", r.name, r.lo, r.hi, r.steps, r.relative);
  for (const auto& d : dists) s += fmt::format("{}:{}:{:.17g}:{:.17g};", d.name, static_cast<int>(d.kind), d.a, d.b);
  for (const auto& c : controllers) s += c.name + ";";
  s += base.scenario.name;
  // FNV-1a 64: short, stable across platforms.
  std::uint64_t h = 1469598103934665603ull;
  for (unsigned char ch : s) h = (h ^ ch) * 1099511628211ull;
  return fmt::format("{:016x}", h);
}

namespace {
Plan base_plan(const Config& base, Mode mode) {
  Plan p;
  p.mode = mode;
  p.branches = !base.scenario.chain.branches.empty();
  p.controllers.push_back({base.scenario.name, base.scenario.controller.design()});
  return p;
}
void add_param(Plan& p, const Config& base, const std::string& name, const std::string& spec) {
  const config::Param par = resolve(base, name, spec);
  for (const auto& q : p.params)
    if (q.path() == par.path()) throw std::invalid_argument(fmt::format("'{}': {} is given twice", spec, par.path()));
  p.params.push_back(par);
  p.nominal.push_back(par.get(base));
}
}  // namespace

Plan sensitivity_plan(const Config& base, const std::vector<std::string>& params, const std::string& range, int steps) {
  Plan p = base_plan(base, Mode::sensitivity);
  if (params.empty()) throw std::invalid_argument("parameters: expected at least one parameter, e.g. m,k,T,b");
  for (const auto& n : params) add_param(p, base, n, n);
  Range r;
  try {
    config::RangeRules rules;
    rules.steps = config::RangeRules::Steps::required;
    rules.one_point = true;
    rules.absolute = false;
    const config::Interval i = config::parse_interval(range + ":" + std::to_string(steps), "", rules);
    r.name = params.front();
    r.lo = i.lo;
    r.hi = i.hi;
    r.steps = i.steps;
    r.relative = true;
  } catch (const std::invalid_argument& e) {
    const std::string w = e.what();
    throw std::invalid_argument(fmt::format("range '{}' with {} steps: {}", config::printable(range), steps,
                                            w.substr(w.find("': ") + 3)));
  }
  // A factor of a zero nominal value is zero whatever the range.
  for (std::size_t j = 0; j < p.params.size(); ++j)
    if (p.nominal[j] == 0.0 || !std::isfinite(p.nominal[j]))
      throw std::invalid_argument(fmt::format("parameters: {} is {:g} here: a sensitivity range in % of it is empty; "
                                              "sweep it with grid and bounds with units", p.params[j].path(), p.nominal[j]));
  p.ranges.push_back(r);
  return p;
}

Plan grid_plan(const Config& base, const std::vector<std::string>& ranges) {
  Plan p = base_plan(base, Mode::grid);
  if (ranges.empty()) throw std::invalid_argument("ranges: expected at least one range, e.g. m=0.4kg:1.2kg:9");
  for (const auto& s : ranges) {
    Range r = parse_range(s, base);
    add_param(p, base, r.name, s);
    p.ranges.push_back(r);
  }
  if (p.variants() > 50'000'000) throw std::invalid_argument(fmt::format("ranges: {} variants is more than 5e7", p.variants()));
  return p;
}

Plan montecarlo_plan(const Config& base, const std::vector<std::string>& dists, std::size_t samples, std::uint64_t seed) {
  Plan p = base_plan(base, Mode::montecarlo);
  if (dists.empty()) throw std::invalid_argument("distributions: expected at least one distribution, e.g. m=normal(0.8kg,5%)");
  if (samples < 1 || samples > 50'000'000) throw std::invalid_argument("samples: expected 1..5e7");
  for (const auto& s : dists) {
    Distribution d = parse_distribution(s, base);
    add_param(p, base, d.name, s);
    p.dists.push_back(d);
  }
  p.samples = samples;
  p.seed = seed;
  return p;
}

void check_plan(const Plan& plan, const Config& base) {
  for (std::size_t j = 0; j < plan.params.size(); ++j) {
    const config::Param& p = plan.params[j];
    std::vector<double> extremes;
    const double nom = plan.nominal[j];
    switch (plan.mode) {
      case Mode::sensitivity: extremes = {plan.ranges[0].lo * nom, plan.ranges[0].hi * nom}; break;
      case Mode::grid: {
        const auto& r = plan.ranges[j];
        extremes = {r.relative ? r.lo * nom : r.lo, r.relative ? r.hi * nom : r.hi};
        break;
      }
      case Mode::montecarlo: {
        const auto& d = plan.dists[j];
        if (d.kind == Distribution::Kind::normal) extremes = {d.a - 6 * d.b, d.a + 6 * d.b};
        else if (d.kind == Distribution::Kind::uniform) extremes = {d.a, d.b};
        else extremes = {d.a * std::exp(-6 * d.b), d.a * std::exp(6 * d.b)};
        break;
      }
    }
    for (double x : extremes) {
      std::string why = p.check(x);
      if (why.empty()) {
        // What only the whole config can tell (a branch delay beyond t_end, v_out_max below v_out_min).
        Config probe = base;
        why = p.try_set(probe, x);
        if (why.empty())
          if (const auto problems = probe.problems(); !problems.empty()) why = problems.front();
      }
      if (!why.empty())
        throw std::invalid_argument(fmt::format("the {} of {} reaches {}{}: {}", to_string(plan.mode), p.path(),
                                                p.info().unit.empty() ? fmt::format("{:g}", x) : units::format(x, p.info().unit),
                                                plan.mode == Mode::montecarlo ? " (within 6 sigma)" : "", why));
    }
  }
}

std::string make_variant(const Plan& plan, const Config& base, std::size_t controller, const Variant& v, Config& out) {
  out = base;
  if (!(plan.controllers.at(controller).design == base.scenario.controller.design())) {
    try {
      out.scenario.controller = control::Controller(plan.controllers.at(controller).design);
    } catch (const std::invalid_argument& e) {
      return fmt::format("controller {}: {}", plan.controllers[controller].name, e.what());
    }
  }
  for (std::size_t j = 0; j < plan.params.size(); ++j) {
    if (v.values[j] == plan.nominal[j]) continue;
    const std::string why = plan.params[j].try_set(out, v.values[j]);
    if (!why.empty()) return why;
  }
  if (plan.remap) {
    const double x = out.scenario.chain.span_displacement(out.scenario.actuator.dc_gain());
    if (!(x > 0.0)) return "chain.mapping.x_max: 'auto' needs a positive span";
    out.scenario.chain.x_max = x;
  }
  // The values together (a swept t_end below a swept branch delay): refused as a load would be.
  if (const auto problems = out.problems(); !problems.empty()) return problems.front();
  return {};
}

}  // namespace piezo::sweep
