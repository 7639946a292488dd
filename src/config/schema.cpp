#include "config/schema.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

#include <fmt/format.h>

#include "units/quantity.hpp"
#include "text/text.hpp"

namespace piezo::config {

extern const char* const kScenarioSchemaText;  // generated from configs/schema.json

const nlohmann::json& scenario_schema() {
  static const nlohmann::json s = nlohmann::json::parse(kScenarioSchemaText);
  return s;
}

namespace {

using nlohmann::json;

std::string join(const std::string& path, const std::string& key) { return path.empty() ? key : path + "." + key; }

std::string type_name(const json& v) {
  switch (v.type()) {
    case json::value_t::object: return "an object";
    case json::value_t::array: return "an array";
    case json::value_t::string: return "a string";
    case json::value_t::boolean: return "a boolean";
    case json::value_t::number_integer:
    case json::value_t::number_unsigned: return "an integer";
    case json::value_t::number_float: return "a number";
    case json::value_t::null: return "null";
    default: return "a value";
  }
}

bool has_type(const json& v, const std::string& t) {
  if (t == "object") return v.is_object();
  if (t == "array") return v.is_array();
  if (t == "string") return v.is_string();
  if (t == "boolean") return v.is_boolean();
  if (t == "integer") return v.is_number_integer() || v.is_number_unsigned() ||
                              (v.is_number_float() && std::floor(v.get<double>()) == v.get<double>());
  if (t == "number") return v.is_number();
  if (t == "null") return v.is_null();
  return false;
}

void check_range(double x, const json& s, const std::string& path, const std::string&) {
  const std::string why = range_problem(x, s);
  if (!why.empty()) throw ConfigError(path, why);
}

// An integer-typed value as an exact integer: integer JSON numbers as they are, a float only when
// it is whole and inside [-2^63, 2^64). The range is then checked without rounding through a
// double, so 2^63 is refused by a maximum of 2^63 - 1.
json check_integer(const json& v, const json& s, const std::string& path) {
  auto bound = [&](const char* key) -> std::string {
    if (!s.contains(key)) return {};
    const json& b = s[key];
    return b.is_number_float() ? fmt::format("{:g}", b.get<double>()) : b.dump();
  };
  auto range_text = [&] {
    const std::string lo = bound("minimum"), hi = bound("maximum");
    if (!lo.empty() && !hi.empty()) return fmt::format("an integer in [{}, {}]", lo, hi);
    if (!lo.empty()) return fmt::format("an integer >= {}", lo);
    if (!hi.empty()) return fmt::format("an integer <= {}", hi);
    return std::string("an integer");
  };
  auto shown = [](const json& x) {
    std::string d = x.dump();
    return d.size() <= 24 ? d : x.is_number() ? fmt::format("{:.6g}", x.get<double>()) : d.substr(0, 24) + "...";
  };
  json n = v;
  if (v.is_number_float()) {
    const double x = v.get<double>();
    if (!(x >= -9223372036854775808.0 && x < 18446744073709551616.0) || std::floor(x) != x)
      throw ConfigError(path, fmt::format("expected {}, got {}", range_text(), shown(v)));
    n = x < 0 ? json(static_cast<std::int64_t>(x)) : json(static_cast<std::uint64_t>(x));
  }
  // Compare exactly: as signed when either side is negative, else as unsigned.
  auto less = [](const json& a, const json& b) {
    // is_number_integer() is also true for unsigned values: only a signed one can be negative.
    const bool an = !a.is_number_unsigned() && a.get<std::int64_t>() < 0;
    const bool bn = !b.is_number_unsigned() && b.get<std::int64_t>() < 0;
    if (an || bn) {
      if (an && !bn) return true;
      if (!an && bn) return false;
      return a.get<std::int64_t>() < b.get<std::int64_t>();
    }
    return a.get<std::uint64_t>() < b.get<std::uint64_t>();
  };
  auto as_int = [](const json& b) {
    if (!b.is_number_float()) return b;
    const double x = b.get<double>();
    return x < 0 ? json(static_cast<std::int64_t>(std::ceil(x))) : json(static_cast<std::uint64_t>(std::floor(x)));
  };
  if (s.contains("minimum") && less(n, as_int(s["minimum"])))
    throw ConfigError(path, fmt::format("expected >= {}, got {}", bound("minimum"), shown(v)));
  if (s.contains("maximum") && less(as_int(s["maximum"]), n))
    throw ConfigError(path, fmt::format("expected <= {}, got {}", bound("maximum"), shown(v)));
  return n;
}

json walk(const json& v, const json& s, const std::string& path) {
  if (s.contains("x-kind")) {
    const auto& k = units::kind(s["x-kind"].get<std::string>());
    if (v.is_string() && s.contains("x-allow")) {
      for (const auto& a : s["x-allow"])
        if (a.get<std::string>() == v.get<std::string>()) return v;
    }
    double x = 0.0;
    if (v.is_number()) {
      x = v.get<double>();
    } else if (v.is_string()) {
      try {
        x = units::parse_as(v.get<std::string>(), k);
      } catch (const std::invalid_argument& e) {
        throw ConfigError(path, e.what());
      }
    } else {
      throw ConfigError(path, fmt::format("expected a {} (number or string with unit), got {}", k.name, type_name(v)));
    }
    if (!std::isfinite(x)) throw ConfigError(path, "expected a finite value");
    check_range(x, s, path, std::string(k.si_unit));
    return x;
  }

  if (s.contains("type")) {
    const auto& t = s["type"];
    bool ok = false;
    std::string names;
    if (t.is_string()) {
      ok = has_type(v, t.get<std::string>());
      names = t.get<std::string>();
    } else {
      for (const auto& one : t) {
        ok = ok || has_type(v, one.get<std::string>());
        names += (names.empty() ? "" : " or ") + one.get<std::string>();
      }
    }
    if (!ok) throw ConfigError(path, fmt::format("expected {}, got {}", names, type_name(v)));
  }

  if (s.contains("enum")) {
    bool ok = false;
    std::string list;
    for (const auto& e : s["enum"]) {
      ok = ok || e == v;
      list += (list.empty() ? "" : ", ") + e.dump();
    }
    if (!ok) throw ConfigError(path, fmt::format("expected one of {}, got {}", list, v.dump()));
  }

  if (v.is_string() && s.contains("maxLength") && v.get_ref<const std::string&>().size() > s["maxLength"].get<size_t>())
    throw ConfigError(path, fmt::format("expected at most {} characters, got {}", s["maxLength"].get<size_t>(),
                                        v.get_ref<const std::string&>().size()));

  if (v.is_number() && s.value("type", json()) == "integer") return check_integer(v, s, path);

  if (v.is_number()) {
    const double x = v.get<double>();
    if (!std::isfinite(x)) throw ConfigError(path, "expected a finite number");
    check_range(x, s, path, "");
    return v;
  }

  if (v.is_object()) {
    json out = json::object();
    const json empty = json::object();
    const json& props = s.contains("properties") ? s["properties"] : empty;
    for (const auto& [key, val] : v.items()) {
      const auto child = join(path, key);
      if (!props.contains(key)) {
        if (s.value("additionalProperties", true)) {
          out[key] = val;
          continue;
        }
        std::string best;
        size_t best_d = 3;
        for (const auto& [name, _] : props.items()) {
          const size_t d = text::edit_distance(key, name);
          if (d < best_d) best_d = d, best = name;
        }
        // Otherwise a key that starts with a known name ("mass" for "m") is a likely slip.
        if (best.empty())
          for (const auto& [name, _] : props.items())
            if (key.rfind(name, 0) == 0 && name.size() > best.size()) best = name;
        throw ConfigError(child, best.empty() ? std::string("unknown key")
                                              : fmt::format("unknown key (did you mean '{}'?)", best));
      }
      out[key] = walk(val, props[key], child);
    }
    if (s.contains("required"))
      for (const auto& r : s["required"])
        if (!v.contains(r.get<std::string>()))
          throw ConfigError(join(path, r.get<std::string>()), "required key is missing");
    return out;
  }

  if (v.is_array()) {
    if (s.contains("minItems") && v.size() < s["minItems"].get<size_t>())
      throw ConfigError(path, fmt::format("expected at least {} items, got {}", s["minItems"].get<size_t>(), v.size()));
    if (s.contains("maxItems") && v.size() > s["maxItems"].get<size_t>())
      throw ConfigError(path, fmt::format("expected at most {} items, got {}", s["maxItems"].get<size_t>(), v.size()));
    json out = json::array();
    for (size_t i = 0; i < v.size(); ++i)
      out.push_back(s.contains("items") ? walk(v[i], s["items"], fmt::format("{}[{}]", path, i)) : v[i]);
    return out;
  }
  return v;
}

}  // namespace

std::string range_problem(double x, const json& s) {
  const std::string unit = s.contains("x-kind") ? std::string(units::kind(s["x-kind"].get<std::string>()).si_unit) : "";
  auto fmtv = [&](double v) { return unit.empty() ? fmt::format("{:g}", v) : units::format(v, unit); };
  if (!std::isfinite(x)) return "expected a finite value";
  if (s.contains("minimum") && x < s["minimum"].get<double>())
    return fmt::format("expected >= {}, got {}", fmtv(s["minimum"]), fmtv(x));
  if (s.contains("exclusiveMinimum") && !(x > s["exclusiveMinimum"].get<double>()))
    return fmt::format("expected > {}, got {}", fmtv(s["exclusiveMinimum"]), fmtv(x));
  if (s.contains("maximum") && x > s["maximum"].get<double>())
    return fmt::format("expected <= {}, got {}", fmtv(s["maximum"]), fmtv(x));
  if (s.contains("exclusiveMaximum") && !(x < s["exclusiveMaximum"].get<double>()))
    return fmt::format("expected < {}, got {}", fmtv(s["exclusiveMaximum"]), fmtv(x));
  if (s.value("type", "") == "integer" && x != std::floor(x)) return fmt::format("expected an integer, got {:g}", x);
  return {};
}

const json* schema_node(const std::vector<std::string>& keys) {
  const json* node = &scenario_schema();
  for (const auto& k : keys) {
    if (k == "[]") {
      if (!node->contains("items")) return nullptr;
      node = &(*node)["items"];
      continue;
    }
    if (!node->contains("properties") || !(*node)["properties"].contains(k)) return nullptr;
    node = &(*node)["properties"][k];
  }
  return node;
}

json validate_and_normalise(const json& doc, const json& schema) { return walk(doc, schema, ""); }

}  // namespace piezo::config
