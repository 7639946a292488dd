#include "config/parameters.hpp"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <limits>
#include <stdexcept>

#include <fmt/format.h>

#include "config/schema.hpp"
#include "units/quantity.hpp"
#include "text/text.hpp"

namespace piezo::config {
namespace {

using Ref = Param::Ref;

/// One parameter pattern: "controller.sections[].zero" ('[]' marks the section index).
struct Entry {
  const char* pattern;
  Param::ScenarioRef ref;
  Param::DesignRef dref;
  bool plant;
};

#define S(expr) [](Config& c, std::size_t) -> Ref { return &(expr); }
#define D(expr) [](control::ControllerDesign& d, std::size_t) -> Ref { return &(expr); }
#define SEC(field) [](control::ControllerDesign& d, std::size_t i) -> Ref { return &d.sections[i].field; }
#define BR(field) [](Config& c, std::size_t i) -> Ref { return &c.scenario.chain.branches.at(i).field; }
#define ENV(field) [](Config& c, std::size_t i) -> Ref { return &c.scenario.chain.amp.envelope.at(i).field; }

reference::Trapezoid& trapezoid(Config& c) {
  if (auto* t = std::get_if<reference::Trapezoid>(&c.scenario.reference)) return *t;
  throw std::invalid_argument("the reference is not a trapezoid");
}
reference::Step& step_ref(Config& c) {
  if (auto* t = std::get_if<reference::Step>(&c.scenario.reference)) return *t;
  throw std::invalid_argument("the reference is not a step");
}
disturbance::BaseVibration& base(Config& c) {
  if (!c.scenario.disturbance.base) throw std::invalid_argument("the scenario has no base vibration");
  return *c.scenario.disturbance.base;
}
disturbance::Force& force(Config& c) {
  if (!c.scenario.disturbance.force) throw std::invalid_argument("the scenario has no external force");
  return *c.scenario.disturbance.force;
}
LinearPlant& tf_plant(Config& c) {
  if (!c.scenario.linear_plant || c.scenario.linear_plant->type != "tf")
    throw std::invalid_argument("the scenario has no tf plant (plant.type tf)");
  return *c.scenario.linear_plant;
}
metrics::Hcb& hcb(Config& c) {
  if (!c.scenario.hcb) throw std::invalid_argument("the scenario has no hcb section");
  return *c.scenario.hcb;
}

const Entry kEntries[] = {
    {"actuator.R", S(c.scenario.actuator.R), nullptr, true},
    {"actuator.C", S(c.scenario.actuator.C), nullptr, true},
    {"actuator.T", S(c.scenario.actuator.T), nullptr, true},
    {"actuator.m", S(c.scenario.actuator.m), nullptr, true},
    {"actuator.k", S(c.scenario.actuator.k), nullptr, true},
    {"actuator.k_compression", S(c.scenario.actuator.k_compression), nullptr, true},
    {"actuator.b", S(c.scenario.actuator.b), nullptr, true},
    {"actuator.stroke", S(c.scenario.actuator.stroke), nullptr, true},
    {"actuator.v_min", S(c.scenario.actuator.v_min), nullptr, true},
    {"actuator.v_max", S(c.scenario.actuator.v_max), nullptr, true},
    {"chain.amplifier.gain", S(c.scenario.chain.amp.gain), nullptr, true},
    {"chain.amplifier.bandwidth", S(c.scenario.chain.amp.bandwidth_hz), nullptr, true},
    {"chain.amplifier.v_out_min", S(c.scenario.chain.amp.v_out_min), nullptr, true},
    {"chain.amplifier.v_out_max", S(c.scenario.chain.amp.v_out_max), nullptr, true},
    {"chain.amplifier.i_source_max", S(c.scenario.chain.amp.i_source_max), nullptr, true},
    {"chain.amplifier.i_sink_max", S(c.scenario.chain.amp.i_sink_max), nullptr, true},
    {"chain.amplifier.r_out", S(c.scenario.chain.amp.r_out), nullptr, true},
    {"chain.amplifier.l_out", S(c.scenario.chain.amp.l_out), nullptr, true},
    {"chain.amplifier.chop_slew", S(c.scenario.chain.amp.chop_slew), nullptr, true},
    {"chain.amplifier.chop_onset", S(c.scenario.chain.amp.chop_onset), nullptr, true},
    {"chain.amplifier.chop_fraction", S(c.scenario.chain.amp.chop_fraction), nullptr, true},
    {"plant.num[]", [](Config& c, std::size_t i) -> Ref { return &tf_plant(c).num.at(i); }, nullptr, true},
    {"plant.den[]", [](Config& c, std::size_t i) -> Ref { return &tf_plant(c).den.at(i); }, nullptr, true},
    {"chain.amplifier.envelope[].v", ENV(v), nullptr, true},
    {"chain.amplifier.envelope[].i_source", ENV(i_source), nullptr, true},
    {"chain.amplifier.envelope[].i_sink", ENV(i_sink), nullptr, true},
    {"chain.branches[].resistance", BR(resistance), nullptr, true},
    {"chain.branches[].delay", BR(delay), nullptr, true},
    {"chain.sensor.enabled", S(c.scenario.chain.sensor.enabled), nullptr, true},
    {"chain.sensor.gain", S(c.scenario.chain.sensor.gain), nullptr, true},
    {"chain.sensor.offset", S(c.scenario.chain.sensor.offset), nullptr, true},
    {"chain.sensor.bandwidth", S(c.scenario.chain.sensor.bandwidth_hz), nullptr, true},
    {"chain.sensor.noise_rms", S(c.scenario.chain.sensor.noise_rms), nullptr, true},
    {"chain.sensor.seed", S(c.scenario.chain.sensor.seed), nullptr, false},
    {"chain.divider.enabled", S(c.scenario.chain.divider.enabled), nullptr, true},
    {"chain.divider.ratio", S(c.scenario.chain.divider.ratio), nullptr, true},
    {"chain.divider.bandwidth", S(c.scenario.chain.divider.bandwidth_hz), nullptr, true},
    {"chain.adc.v_min", S(c.scenario.chain.adc.v_min), nullptr, false},
    {"chain.adc.v_max", S(c.scenario.chain.adc.v_max), nullptr, false},
    {"chain.adc.bits", S(c.scenario.chain.adc.bits), nullptr, false},
    {"chain.dac.v_min", S(c.scenario.chain.dac.conv.v_min), nullptr, false},
    {"chain.dac.v_max", S(c.scenario.chain.dac.conv.v_max), nullptr, false},
    {"chain.dac.bits", S(c.scenario.chain.dac.conv.bits), nullptr, false},
    {"chain.dac.linear_min", S(c.scenario.chain.dac.linear_min), nullptr, false},
    {"chain.dac.linear_max", S(c.scenario.chain.dac.linear_max), nullptr, false},
    {"chain.level_shift.enabled", S(c.scenario.chain.shift.enabled), nullptr, false},
    {"chain.level_shift.gain", S(c.scenario.chain.shift.gain), nullptr, false},
    {"chain.level_shift.offset", S(c.scenario.chain.shift.offset), nullptr, false},
    {"chain.mapping.x_max", S(c.scenario.chain.x_max), nullptr, false},
    {"chain.mapping.v_span", S(c.scenario.chain.v_span), nullptr, false},
    {"controller.sample_rate", nullptr, D(d.sample_rate), false},
    {"controller.gain", nullptr, D(d.gain), false},
    {"controller.delay_samples", nullptr, D(d.delay_samples), false},
    {"controller.computation_delay", nullptr, D(d.computation_delay), false},
    {"controller.saturation.min", nullptr, D(d.saturation.min), false},
    {"controller.saturation.max", nullptr, D(d.saturation.max), false},
    {"controller.saturation.anti_windup", nullptr, D(d.saturation.anti_windup), false},
    {"controller.sections[].gain", nullptr, SEC(gain), false},
    {"controller.sections[].zero", nullptr, SEC(zero), false},
    {"controller.sections[].pole", nullptr, SEC(pole), false},
    {"controller.sections[].frequency", nullptr, SEC(frequency), false},
    {"controller.sections[].pole_frequency", nullptr, SEC(pole_frequency), false},
    {"controller.sections[].zeta_z", nullptr, SEC(zeta_z), false},
    {"controller.sections[].zeta_p", nullptr, SEC(zeta_p), false},
    {"reference.x_start", S(trapezoid(c).x_start), nullptr, false},
    {"reference.x_high", S(trapezoid(c).x_high), nullptr, false},
    {"reference.x_low", S(trapezoid(c).x_low), nullptr, false},
    {"reference.t_charge", S(trapezoid(c).t_charge), nullptr, false},
    {"reference.t_lead", S(trapezoid(c).t_lead), nullptr, false},
    {"reference.t_hold", S(trapezoid(c).t_hold), nullptr, false},
    {"reference.t_tail", S(trapezoid(c).t_tail), nullptr, false},
    {"reference.t", S(step_ref(c).t), nullptr, false},
    {"reference.x0", S(step_ref(c).x0), nullptr, false},
    {"reference.x1", S(step_ref(c).x1), nullptr, false},
    {"disturbance.base_vibration.frequency", S(base(c).frequency), nullptr, false},
    {"disturbance.base_vibration.amplitude_pp", S(base(c).amplitude_pp), nullptr, false},
    {"disturbance.base_vibration.decay", S(base(c).decay), nullptr, false},
    {"disturbance.force.value", S(force(c).value), nullptr, false},
    {"disturbance.force.t", S(force(c).t), nullptr, false},
    {"hcb.v_dc", S(hcb(c).v_dc), nullptr, false},
    {"hcb.l_s", S(hcb(c).l_s), nullptr, false},
    {"hcb.i_0", S(hcb(c).i_0), nullptr, false},
    {"triggers.qualification_samples", S(c.scenario.triggers.qualification_samples), nullptr, false},
    {"metrics.settling_band", S(c.scenario.metrics.settling_band), nullptr, false},
    {"simulation.t_end", S(c.sim.t_end), nullptr, false},
    {"simulation.output_dt", S(c.sim.output_dt), nullptr, false},
    {"simulation.rtol", S(c.sim.rtol), nullptr, false},
    {"simulation.atol", S(c.sim.atol), nullptr, false},
    {"simulation.max_steps", S(c.sim.max_steps), nullptr, false},
    {"simulation.max_step", S(c.sim.max_step), nullptr, false},
    {"simulation.max_order", S(c.sim.max_order), nullptr, false},
    {"simulation.initial_step", S(c.sim.initial_step), nullptr, false},
    {"simulation.divergence_factor", S(c.sim.divergence_factor), nullptr, false},
    {"analysis.prewarp", S(c.analysis.loop.prewarp_hz), nullptr, false},
    {"analysis.chain_dynamics", S(c.analysis.loop.chain_dynamics), nullptr, false},
    {"analysis.delay_samples", S(c.analysis.loop.plant_delay_samples), nullptr, false},
    {"analysis.f_min", S(c.analysis.report.f_min_hz), nullptr, false},
    {"analysis.f_max", S(c.analysis.report.f_max_hz), nullptr, false},
    {"analysis.bode_points", S(c.analysis.report.bode_points), nullptr, false},
    {"analysis.step_duration", S(c.analysis.report.step_duration), nullptr, false},
};
#undef S
#undef D
#undef SEC
#undef BR
#undef ENV

/// Text-valued parameters (set_text only).
const char* const kTextParams[] = {"controller.tf", "simulation.integrator", "analysis.discretize", "analysis.domain",
                                   "chain.driver"};

/// The lists an index ('[]') steps into: the controller's design sections, the discharge
/// branches (ch. 7.3.2) and the points of the amplifier's V-I envelope (ch. 7.1).
struct IndexedList {
  const char* prefix;  ///< pattern up to and including "[]"
  const char* owner;   ///< who holds it, for messages ("the controller")
  const char* items;   ///< what the list holds ("section(s)")
  const char* none;    ///< what an empty list lacks ("design sections")
  std::size_t (*count)(const Config&);
};
const IndexedList kLists[] = {
    {"controller.sections[]", "the controller", "section(s)", "design sections",
     [](const Config& c) { return c.scenario.controller.design().sections.size(); }},
    {"chain.branches[]", "the chain", "discharge branch(es)", "discharge branches",
     [](const Config& c) { return c.scenario.chain.branches.size(); }},
    {"chain.amplifier.envelope[]", "the amplifier", "envelope point(s)", "V-I envelope",
     [](const Config& c) { return c.scenario.chain.amp.envelope.size(); }},
    {"plant.num[]", "the tf plant", "numerator coefficient(s)", "tf plant (plant.type tf)",
     [](const Config& c) { return c.scenario.linear_plant ? c.scenario.linear_plant->num.size() : std::size_t{0}; }},
    {"plant.den[]", "the tf plant", "denominator coefficient(s)", "tf plant (plant.type tf)",
     [](const Config& c) { return c.scenario.linear_plant ? c.scenario.linear_plant->den.size() : std::size_t{0}; }},
};

const IndexedList* list_of(const std::string& pattern) {
  for (const IndexedList& l : kLists)
    if (pattern.rfind(l.prefix, 0) == 0) return &l;
  return nullptr;
}

/// The actuator's short names (section 4.3, piezo-fit --free).
std::string expand_short(const std::string& p) {
  static const char* const kShort[] = {"R", "C", "T", "m", "k", "b"};
  for (const char* s : kShort)
    if (p == s) return std::string("actuator.") + s;
  return p;
}

/// Splits "a.b[2].c" (or "a.b.2.c") into a pattern "a.b[].c" and the index (npos if none).
/// Throws for empty components.
std::pair<std::string, std::size_t> normalise(const std::string& raw, std::string& canonical) {
  const std::string path = expand_short(raw);
  std::string pattern;
  std::size_t index = std::string::npos;
  canonical.clear();
  std::size_t i = 0;
  bool expect_key = true;
  while (i <= path.size()) {
    if (expect_key) {
      std::size_t j = i;
      while (j < path.size() && path[j] != '.' && path[j] != '[') ++j;
      const std::string key = path.substr(i, j - i);
      if (key.empty()) throw std::invalid_argument(fmt::format("'{}': empty key in the path", raw));
      const bool numeric = std::all_of(key.begin(), key.end(), [](char ch) { return std::isdigit(static_cast<unsigned char>(ch)); });
      if (numeric) {  // legacy "sections.1.zero"
        if (index != std::string::npos || key.size() > 6)
          throw std::invalid_argument(fmt::format("'{}': unexpected index '{}'", raw, key));
        index = std::stoul(key);
        pattern += "[]";
        canonical += fmt::format("[{}]", index);
      } else {
        if (!pattern.empty()) pattern += '.', canonical += '.';
        pattern += key;
        canonical += key;
      }
      i = j;
      expect_key = false;
      continue;
    }
    if (i == path.size()) break;
    if (path[i] == '.') {
      ++i;
      expect_key = true;
    } else if (path[i] == '[') {
      const std::size_t close = path.find(']', i);
      const std::string num = close == std::string::npos ? "" : path.substr(i + 1, close - i - 1);
      if (num.empty() || num.size() > 6 || index != std::string::npos ||
          !std::all_of(num.begin(), num.end(), [](char ch) { return std::isdigit(static_cast<unsigned char>(ch)); }))
        throw std::invalid_argument(fmt::format("'{}': expected an index like [1]", raw));
      index = std::stoul(num);
      pattern += "[]";
      canonical += fmt::format("[{}]", index);
      i = close + 1;
      if (i < path.size() && path[i] != '.') throw std::invalid_argument(fmt::format("'{}': expected '.' after ']'", raw));
    }
  }
  return {pattern, index};
}

std::string suggestion(const std::string& pattern) {
  std::string best;
  std::size_t best_d = 1000;
  auto consider = [&](const std::string& p) {
    const std::size_t d = text::edit_distance(pattern, p);
    if (d < best_d) best_d = d, best = p;
  };
  for (const Entry& e : kEntries) consider(e.pattern);
  for (const char* t : kTextParams) consider(t);
  if (best_d <= std::max<std::size_t>(3, pattern.size() / 3)) return fmt::format(" (did you mean '{}'?)", best);
  // A last key that starts with a known one ("mass" for "m") is a likely slip too.
  const std::string leaf = pattern.substr(pattern.rfind('.') == std::string::npos ? 0 : pattern.rfind('.') + 1);
  const std::string head = pattern.size() > leaf.size() ? pattern.substr(0, pattern.size() - leaf.size()) : "";
  best.clear();
  std::size_t best_len = 0;
  for (const Entry& e : kEntries) {
    const std::string p = e.pattern;
    const std::string eleaf = p.substr(p.rfind('.') + 1);
    const bool same_head = head.empty() ? p.rfind("actuator.", 0) == 0 : p.rfind(head, 0) == 0;
    if (same_head && leaf.rfind(eleaf, 0) == 0 && eleaf.size() > best_len) best = p, best_len = eleaf.size();
  }
  return best.empty() ? std::string() : fmt::format(" (did you mean '{}'?)", best);
}

const Entry* find_entry(const std::string& pattern) {
  for (const Entry& e : kEntries)
    if (pattern == e.pattern) return &e;
  return nullptr;
}

std::vector<std::string> schema_keys(const std::string& pattern) {
  std::vector<std::string> keys;
  std::size_t i = 0;
  while (i < pattern.size()) {
    std::size_t j = i;
    while (j < pattern.size() && pattern[j] != '.' && pattern[j] != '[') ++j;
    keys.push_back(pattern.substr(i, j - i));
    if (j < pattern.size() && pattern[j] == '[') {
      keys.emplace_back("[]");
      j += 2;
    }
    i = j + 1;
  }
  return keys;
}

double read(const Ref& r) {
  return std::visit(
      [](auto* p) -> double {
        using T = std::remove_pointer_t<decltype(p)>;
        if constexpr (std::is_same_v<T, std::optional<double>>) return p->value_or(NAN);
        else if constexpr (std::is_same_v<T, bool>) return *p ? 1.0 : 0.0;
        else return static_cast<double>(*p);
      },
      r);
}

void write(const Ref& r, double v) {
  std::visit(
      [v](auto* p) {
        using T = std::remove_pointer_t<decltype(p)>;
        if constexpr (std::is_same_v<T, std::optional<double>>) *p = v;
        else if constexpr (std::is_same_v<T, bool>) *p = v != 0.0;
        else *p = static_cast<T>(v);
      },
      r);
}

/// Limits of the storage type (integers must fit without undefined behaviour).
std::string type_problem(const Ref& r, double v) {
  return std::visit(
      [v](auto* p) -> std::string {
        using T = std::remove_pointer_t<decltype(p)>;
        if constexpr (std::is_same_v<T, bool>) {
          return v == 0.0 || v == 1.0 ? "" : "expected true or false";
        } else if constexpr (std::is_integral_v<T>) {
          if (v != std::floor(v)) return fmt::format("expected an integer, got {:g}", v);
          // 2^63 and 2^31 are exact doubles: compare against them, not against max() + 1 rounding.
          const double hi = std::is_same_v<T, int> ? 2147483648.0 : 9223372036854775808.0;
          const double lo = std::is_unsigned_v<T> ? 0.0 : -hi;
          if (!(v >= lo && v < hi)) return fmt::format("expected an integer in [{:g}, {:g}), got {:g}", lo, hi, v);
          return "";
        } else {
          return "";
        }
      },
      r);
}

}  // namespace

double Param::get(const Config& c) const {
  Config& m = const_cast<Config&>(c);  // the reference functions only locate the value
  if (dref_) {
    auto& d = const_cast<control::ControllerDesign&>(c.scenario.controller.design());
    return read(dref_(d, index_));
  }
  return read(ref_(m, index_));
}

std::string Param::check(double v) const {
  if (!std::isfinite(v)) return fmt::format("{}: expected a finite value", info_.path);
  if (info_.schema) {
    const std::string why = range_problem(v, *info_.schema);
    if (!why.empty()) return fmt::format("{}: {}", info_.path, why);
  }
  if (info_.integer && v != std::floor(v)) return fmt::format("{}: expected an integer, got {:g}", info_.path, v);
  return {};
}

void Param::set_json(Config& c, const nlohmann::json& value) const {
  nlohmann::json si = value;
  if (info_.schema) {
    try {
      si = validate_and_normalise(value, *info_.schema);  // units, bounds, exact integer ranges
    } catch (const ConfigError& e) {
      throw std::invalid_argument(fmt::format("{}: {}", info_.path, e.what()));
    }
  }
  if (!si.is_number()) throw std::invalid_argument(fmt::format("{}: expected a number", info_.path));
  // Integers go to their field exactly (a seed of 2^63 - 1 is not rounded through a double).
  if (ref_ && (si.is_number_integer() || si.is_number_unsigned())) {
    const Ref r = ref_(c, index_);
    if (auto* u = std::get_if<std::uint64_t*>(&r); u && si.is_number_unsigned()) {
      **u = si.get<std::uint64_t>();
      return;
    }
    if (auto* l = std::get_if<long*>(&r); l && si.is_number_integer()) {
      **l = si.get<long>();
      return;
    }
  }
  set(c, si.get<double>());
}

std::string Param::try_set(Config& c, double v) const {
  if (std::string why = check(v); !why.empty()) return why;
  if (dref_) {
    control::ControllerDesign d = c.scenario.controller.design();
    const Ref r = dref_(d, index_);
    if (std::string why = type_problem(r, v); !why.empty()) return fmt::format("{}: {}", info_.path, why);
    write(r, v);
    const auto problems = d.problems();
    if (!problems.empty()) return problems.front();
    try {
      c.scenario.controller = control::Controller(d);
    } catch (const std::invalid_argument& e) {
      return fmt::format("{}: {}", info_.path, e.what());
    }
    return {};
  }
  const Ref r = ref_(c, index_);
  if (std::string why = type_problem(r, v); !why.empty()) return fmt::format("{}: {}", info_.path, why);
  if (info_.path.rfind("plant.", 0) == 0) {  // a tf plant's coefficient: G follows
    LinearPlant& lp = *c.scenario.linear_plant;
    std::vector<double> num = lp.num, den = lp.den;
    (info_.path.rfind("plant.num", 0) == 0 ? num : den).at(index_) = v;
    try {
      lp.set_coefficients(num, den);
    } catch (const std::invalid_argument& e) {
      return fmt::format("{}: {}", info_.path, e.what());
    }
    return {};
  }
  write(r, v);
  // Copies the analysis keeps of other sections' values.
  if (info_.path == "simulation.t_end") c.analysis.report.reference_end = v;
  return {};
}

void Param::set(Config& c, double v) const {
  const std::string why = try_set(c, v);
  if (!why.empty()) throw std::invalid_argument(why);
}

bool is_parameter(const std::string& path) {
  std::string canonical;
  try {
    const auto [pattern, index] = normalise(path, canonical);
    if (find_entry(pattern)) return true;
    for (const char* t : kTextParams)
      if (pattern == t) return true;
  } catch (const std::invalid_argument&) {
  }
  return false;
}

Param param(const Config& c, const std::string& path) {
  std::string canonical;
  const auto [pattern, index] = normalise(path, canonical);
  const Entry* e = find_entry(pattern);
  if (!e) throw std::invalid_argument(fmt::format("{}: not a parameter{}", path, suggestion(pattern)));
  const bool indexed = pattern.find("[]") != std::string::npos;
  if (indexed) {
    const IndexedList* list = list_of(pattern);
    const std::size_t n = list ? list->count(c) : 0;
    if (index >= n) {
      if (n == 0)
        throw std::invalid_argument(fmt::format("{}: {} has no {}", canonical, list ? list->owner : "the config",
                                                list ? list->none : "such list"));
      throw std::invalid_argument(
          fmt::format("{}: {} has {} {} (indices 0..{})", canonical, list->owner, n, list->items, n - 1));
    }
  }
  if (indexed && e->dref) {
    const auto& sec = c.scenario.controller.design().sections[index];
    control::ControllerDesign probe = c.scenario.controller.design();
    const Ref r = e->dref(probe, index);
    if (const auto* opt = std::get_if<std::optional<double>*>(&r); opt && !**opt) {
      // Parameters a section of this type does not have (a notch has no 'zero').
      const std::string field = pattern.substr(pattern.rfind('.') + 1);
      if (!(sec.type == control::SectionType::notch && field == "pole_frequency"))
        throw std::invalid_argument(
            fmt::format("{}: a {} section has no '{}'", canonical, control::to_string(sec.type), field));
    }
  }
  ParamInfo info;
  info.path = canonical;
  info.plant = e->plant;
  info.schema = schema_node(schema_keys(pattern));
  if (info.schema && info.schema->contains("x-kind")) {
    info.kind = (*info.schema)["x-kind"].get<std::string>();
    info.unit = std::string(units::kind(info.kind).si_unit);
  }
  if (info.schema) info.integer = info.schema->value("type", "") == "integer";
  Param p(std::move(info), e->ref, e->dref, indexed ? index : 0);
  if (e->ref) {
    try {
      e->ref(const_cast<Config&>(c), indexed ? index : 0);  // probes that the value exists (a base vibration, a trapezoid)
    } catch (const std::invalid_argument& ex) {
      throw std::invalid_argument(fmt::format("{}: {}", canonical, ex.what()));
    }
  }
  return p;
}

std::vector<std::string> parameter_names(const Config& c) {
  std::vector<std::string> out;
  for (const Entry& e : kEntries) {
    const std::string pat = e.pattern;
    const auto at = pat.find("[]");
    std::vector<std::string> candidates;
    if (at == std::string::npos) {
      candidates.push_back(pat);
    } else {
      const IndexedList* list = list_of(pat);
      const std::size_t n = list ? list->count(c) : 0;
      for (std::size_t i = 0; i < n; ++i)
        candidates.push_back(pat.substr(0, at) + fmt::format("[{}]", i) + pat.substr(at + 2));
    }
    for (const auto& cand : candidates) {
      try {
        (void)param(c, cand);
        out.push_back(cand);
      } catch (const std::invalid_argument&) {
      }
    }
  }
  return out;
}

double get(const Config& c, const std::string& path) { return param(c, path).get(c); }

void set(Config& c, const std::string& path, double si) {
  const Param p = param(c, path);
  p.set(c, si);
  if (p.path() == "chain.mapping.x_max") c.x_max_auto = false;  // a value given: no longer "auto"
}

void set_text(Config& c, const std::string& path, const std::string& text) {
  std::string canonical;
  const auto [pattern, index] = normalise(path, canonical);
  (void)index;
  // Text parameters are checked by their schema entry first (length, accepted values).
  for (const char* t : kTextParams)
    if (pattern == t)
      if (const nlohmann::json* node = schema_node(schema_keys(pattern))) {
        try {
          (void)validate_and_normalise(nlohmann::json(text), *node);
        } catch (const ConfigError& e) {
          throw std::invalid_argument(fmt::format("{}: {}", pattern, e.what()));
        }
      }
  if (pattern == "controller.tf") {
    control::ParsedTf p;
    try {
      p = control::parse_tf(text);
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument(fmt::format("controller.tf: {}", e.what()));
    }
    control::ControllerDesign d = c.scenario.controller.design();
    if (d.structure != control::Structure::feedback)
      throw std::invalid_argument("controller.tf: an open_loop controller takes no transfer function");
    d.gain = p.gain;
    d.sections.clear();
    for (const auto& s : p.sections) d.sections.push_back(control::raw_design(s));
    const auto problems = d.problems();
    if (!problems.empty()) throw std::invalid_argument(problems.front());
    c.scenario.controller = control::Controller(d);
    return;
  }
  if (pattern == "simulation.integrator") {
    if (!sim::integrator_from_name(text, c.sim.integrator))
      throw std::invalid_argument(
          fmt::format("simulation.integrator: expected \"cvode\", \"exact\" or \"auto\", got \"{}\"", text));
    return;
  }
  if (pattern == "analysis.discretize") {
    try {
      c.analysis.loop.method = lti::parse_method(text);
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument(fmt::format("analysis.discretize: {}", e.what()));
    }
    return;
  }
  if (pattern == "chain.driver") {  // the schema checked the name
    c.scenario.chain.driver = text == "dc_supply" ? chain::DriverKind::dc_supply : chain::DriverKind::amplifier;
    return;
  }
  if (pattern == "analysis.domain") {
    if (text == "discrete") c.analysis.loop.domain = lti::Domain::discrete;
    else if (text == "continuous") c.analysis.loop.domain = lti::Domain::continuous;
    else throw std::invalid_argument(fmt::format("analysis.domain: expected \"discrete\" or \"continuous\", got \"{}\"", text));
    return;
  }
  const Param p = param(c, path);
  if (p.path() == "chain.mapping.x_max" && text == "auto") {
    const double x = c.scenario.chain.span_displacement(c.scenario.actuator.dc_gain());
    if (!(x > 0.0)) throw std::invalid_argument("chain.mapping.x_max: 'auto' needs a positive span, amplifier gain and level-shift gain");
    p.set(c, x);
    c.x_max_auto = true;
    return;
  }
  if (text == "true" || text == "false") {
    p.set(c, text == "true" ? 1.0 : 0.0);
    return;
  }
  // As the loader reads a config value: a JSON number, else a quantity with a unit suffix.
  nlohmann::json value;
  bool number = false;
  try {
    value = nlohmann::json::parse(text);
    number = value.is_number();
  } catch (const nlohmann::json::exception&) {
  }
  if (!number) {
    if (!p.info().kind.empty()) {
      value = text;  // the schema's x-kind parses the suffix
    } else {
      try {
        const units::Quantity q = units::parse(text);
        if (q.dim != units::Dimension{}) throw std::invalid_argument("expected a plain number");
        value = q.si;
      } catch (const std::invalid_argument& e) {
        throw std::invalid_argument(fmt::format("{}: {}", p.path(), e.what()));
      }
    }
  }
  p.set_json(c, value);
  if (p.path() == "chain.mapping.x_max") c.x_max_auto = false;
}

std::pair<std::string, std::string> split_assignment(const std::string& a) {
  const auto eq = a.find('=');
  if (eq == std::string::npos || eq == 0)
    throw std::invalid_argument(fmt::format("{}: an override expects path=value, e.g. reference.t_tail=150us", a));
  return {a.substr(0, eq), a.substr(eq + 1)};
}

void apply_assignment(Config& c, const std::string& assignment) {
  auto [path, value] = split_assignment(assignment);
  if (value.size() >= 2 && value.front() == '"' && value.back() == '"') value = value.substr(1, value.size() - 2);
  set_text(c, path, value);
}

}  // namespace piezo::config
