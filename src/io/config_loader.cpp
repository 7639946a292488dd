#include "io/config_loader.hpp"

#include <cmath>
#include <filesystem>
#include <functional>
#include <fstream>
#include <set>
#include <sstream>
#include <stdexcept>

#include <fmt/format.h>

#include "config/parameters.hpp"
#include "config/range.hpp"
#include "config/schema.hpp"
#include "config/stack_options.hpp"
#include "io/input_file.hpp"
#include "lti/expression.hpp"
#include "lti/system.hpp"
#include "text/csv_reader.hpp"
#include "text/text.hpp"
#include "units/quantity.hpp"
#include "piezo_build_info.hpp"

namespace piezo::io {

std::string default_config_path() {
  namespace fs = std::filesystem;
  const std::string local = "configs/default.json";
  std::error_code ec;
  for (const std::string& p : {local, std::string(PIEZO_INSTALL_DATA_DIR) + "/configs/default.json",
                               std::string(PIEZO_SOURCE_TREE) + "/configs/default.json"})
    if (fs::is_regular_file(p, ec)) return p;
  return local;
}


using nlohmann::json;
using config::ConfigError;
using config::scenario_schema;
using config::validate_and_normalise;

namespace {

double num(const json& o, const char* key, double def) { return o.contains(key) ? o[key].get<double>() : def; }

// actuator.hysteresis: "none" or {"model": "maxwell", "elements": [...], "history": ...} (the
// schema checked the keys, kinds and ranges).
void read_hysteresis(const json& h, model::ActuatorParams& p) {
  if (h.is_string()) {
    if (h.get<std::string>() != "none")
      throw ConfigError("actuator.hysteresis", fmt::format("expected \"none\" or an object with model \"maxwell\", got {}", h.dump()));
    p.hysteresis = model::Hysteresis::none;
    p.elements.clear();
    return;
  }
  p.hysteresis = model::Hysteresis::maxwell;
  p.elements.clear();
  for (const auto& e : h["elements"]) p.elements.push_back({e["k"].get<double>(), e["v_break"].get<double>()});
  const std::string hist = h.value("history", "virgin");
  p.history = hist == "loaded_to_v_max" ? model::HysteresisHistory::loaded_to_v_max : model::HysteresisHistory::virgin;
}

reference::TriggerSignal trigger(const json& j) {
  using K = reference::TriggerSignal::Kind;
  reference::TriggerSignal s;
  const auto type = j["type"].get<std::string>();
  s.kind = type == "high" ? K::high : type == "low" ? K::low : type == "step" ? K::step : type == "square" ? K::square : K::edges;
  s.t = num(j, "t", 0.0);
  s.period = num(j, "period", 1e-3);
  s.duty = num(j, "duty", 0.5);
  s.until = num(j, "until", 1e300);
  if (j.contains("times"))
    for (const auto& x : j["times"]) s.times.push_back(x.get<double>());
  if (s.kind == K::edges && !std::is_sorted(s.times.begin(), s.times.end()))
    throw ConfigError("triggers", "edges: times must be increasing");
  return s;
}

control::SectionDesign section(const json& j, size_t i) {
  const auto type = j["type"].get<std::string>();
  const auto path = fmt::format("controller.sections[{}]", i);
  control::SectionDesign d;
  d.type = control::parse_section_type(type);
  d.gain = num(j, "gain", 1.0);
  auto opt = [&](const char* key) { return j.contains(key) ? std::optional<double>(j[key].get<double>()) : std::nullopt; };
  auto need = [&](const char* key) {
    if (!j.contains(key)) throw ConfigError(path + "." + key, fmt::format("required for a {} section", type));
    return std::optional<double>(j[key].get<double>());
  };
  using T = control::SectionType;
  switch (d.type) {
    case T::pi: d.zero = need("zero"); break;
    case T::lead:
    case T::lag:
      d.zero = need("zero");
      d.pole = need("pole");
      break;
    case T::notch:
      d.frequency = need("frequency");
      d.zeta_z = need("zeta_z");
      d.zeta_p = need("zeta_p");
      d.pole_frequency = opt("pole_frequency");
      break;
    case T::first_order:
    case T::second_order: {
      const int order = d.type == T::first_order ? 1 : 2;
      if (!j.contains("num") || !j.contains("den")) throw ConfigError(path, "num and den are required");
      std::vector<double> b = j["num"].get<std::vector<double>>(), a = j["den"].get<std::vector<double>>();
      if (static_cast<int>(a.size()) != order + 1)
        throw ConfigError(path + ".den", fmt::format("expected {} coefficients for a {} section", order + 1, type));
      if (static_cast<int>(b.size()) > order + 1)
        throw ConfigError(path + ".num", "improper section (numerator degree > denominator)");
      if (a[0] == 0.0) throw ConfigError(path + ".den", "leading coefficient must not be 0");
      const size_t off = static_cast<size_t>(order + 1) - b.size();
      for (int k = 0; k <= order; ++k) {
        d.den[k] = a[k] / a[0];
        d.num[k] = static_cast<size_t>(k) >= off ? b[k - off] / a[0] : 0.0;
      }
      break;
    }
  }
  return d;
}

}  // namespace

void read_two_columns(const std::string& path, std::vector<double>& a, std::vector<double>& b) {
  parse_two_columns(read_input_file(path, kMaxTableBytes), path, a, b);
}

void parse_two_columns(const std::string& text, const std::string& path, std::vector<double>& a, std::vector<double>& b) {
  parse_columns(text, path, {&a, &b}, "time");
}

void parse_columns(const std::string& text, const std::string& path, const std::vector<std::vector<double>*>& cols,
                   const char* first) {
  // One number filling a whole cell (spaces around it allowed), in the one number grammar.
  auto cell = [](std::string_view c, double& v) {
    c = text::trim(c, " ");
    return !c.empty() && units::scan_number(c, v) == c.size();
  };
  auto shown = [](std::string_view l) { return l.size() <= 60 ? std::string(l) : std::string(l.substr(0, 60)) + "..."; };
  const std::size_t n = cols.size();
  const char* expected = n == 2 ? "two" : n == 3 ? "three" : "more";
  std::vector<double>& a = *cols.front();
  std::vector<double> v(n);
  text::CsvOptions opt;  // ',', ';' or tab between cells, '#' comments, empty lines skipped
  opt.delimiters = ",;\t";
  opt.trim = " ";
  opt.comment = '#';
  opt.skip_blank = false;
  opt.skip_bom = false;
  opt.refuse_nul = true;
  text::CsvReader reader(text, opt);
  text::CsvLine l;
  for (;;) {
    try {
      if (!reader.next(l)) break;
    } catch (const text::CsvError& e) {
      throw std::runtime_error(fmt::format("{}: {}", path, e.what()));
    }
    if (l.text.empty()) continue;
    const std::size_t row = l.row;
    std::size_t cells = 0, ok = 0;  // counted, not stored: a row of any width costs no memory
    bool finite = true;
    text::for_each_cell(l.text, opt, [&](const text::CsvCell& c) {
      if (cells < n && cell(c.text, v[cells])) ++ok, finite = finite && std::isfinite(v[cells]);
      ++cells;
    });
    if (cells == 1) throw std::runtime_error(fmt::format("{}: row {}: expected {} columns", path, row, expected));
    if (ok == 0 && a.empty()) continue;  // header
    if (cells != n && n > 2)
      throw std::runtime_error(fmt::format("{}: row {}: expected {} columns, got {}", path, row, expected, cells));
    if (ok != n || !finite || (n == 2 && cells != 2))
      throw std::runtime_error(fmt::format("{}: row {}: expected {} finite numbers, got '{}'", path, row, expected, shown(l.text)));
    if (!a.empty() && !(v[0] > a.back())) throw std::runtime_error(fmt::format("{}: row {}: {} must increase", path, row, first));
    for (std::size_t k = 0; k < n; ++k) cols[k]->push_back(v[k]);
  }
  if (a.size() < 2) throw std::runtime_error(fmt::format("{}: expected at least two rows", path));
}

namespace {

// First pass over config text: tracks the key path so that a syntax error, an overflowing
// number or a duplicate key is reported with line, column and key. The DOM is built afterwards.
class StrictSax {
 public:
  using number_integer_t = json::number_integer_t;
  using number_unsigned_t = json::number_unsigned_t;
  using number_float_t = json::number_float_t;
  using string_t = json::string_t;
  using binary_t = json::binary_t;

  bool null() { return value(); }
  bool boolean(bool) { return value(); }
  bool number_integer(number_integer_t) { return value(); }
  bool number_unsigned(number_unsigned_t) { return value(); }
  bool number_float(number_float_t, const string_t&) { return value(); }
  bool string(string_t&) { return value(); }
  bool binary(binary_t&) { return value(); }
  bool start_object(std::size_t) { return push(false); }
  bool key(string_t& k) {
    auto& f = frames_.back();
    f.key = k;
    if (!f.keys.insert(k).second) {
      duplicate_ = true;
      return false;
    }
    return true;
  }
  bool end_object() {
    frames_.pop_back();
    return value();
  }
  bool start_array(std::size_t) { return push(true); }
  bool end_array() {
    frames_.pop_back();
    return value();
  }
  bool parse_error(std::size_t pos, const std::string& token, const nlohmann::detail::exception& ex) {
    position_ = pos >= token.size() ? pos - token.size() : 0;  // where the offending token starts
    std::string w = ex.what();
    if (ex.id == 406) {
      error_ = "number out of range (overflows a double)";
    } else {  // "[json.exception.parse_error.101] parse error at line 3, column 5: syntax error ..."
      const auto colon = w.find(": ", w.find("parse error"));
      error_ = colon == std::string::npos ? w : w.substr(colon + 2);
      if (error_.size() > 160) error_ = error_.substr(0, 160) + "...";
    }
    return false;
  }

  std::string path() const {
    std::string p;
    for (const auto& f : frames_) {
      if (f.array) p += fmt::format("[{}]", f.index);
      else if (!f.key.empty() || !f.keys.empty()) p += (p.empty() ? "" : ".") + f.key;
    }
    return p;
  }
  const std::string& error() const { return error_; }
  bool duplicate() const { return duplicate_; }
  bool too_deep() const { return deep_; }
  std::size_t position() const { return position_; }

 private:
  struct Frame {
    bool array;
    std::size_t index;
    std::string key;
    std::set<std::string> keys;
  };
  bool value() {
    if (!frames_.empty() && frames_.back().array) ++frames_.back().index;
    return true;
  }
  // Configs nest a few levels; a deeper document is refused before it costs memory.
  bool push(bool array) {
    if (frames_.size() >= kMaxDepth) {
      deep_ = true;
      return false;
    }
    frames_.push_back({array, 0, {}, {}});
    return true;
  }
  static constexpr std::size_t kMaxDepth = 32;
  std::vector<Frame> frames_;
  std::string error_;
  std::size_t position_ = 0;
  bool duplicate_ = false;
  bool deep_ = false;
};

std::string line_column(const std::string& text, std::size_t pos) {
  pos = std::min(pos, text.size());
  std::size_t line = 1, col = 1;
  for (std::size_t i = 0; i < pos; ++i) {
    if (text[i] == '\n') ++line, col = 1;
    else ++col;
  }
  return fmt::format("line {}, column {}", line, col);
}

}  // namespace

json parse_config_text(const std::string& text, const std::string& source) {
  if (const auto nul = text.find('\0'); nul != std::string::npos)
    throw std::runtime_error(fmt::format("{}: invalid JSON: NUL byte at {}", source, line_column(text, nul)));
  StrictSax sax;
  if (!json::sax_parse(text, &sax)) {
    const std::string key = sax.path();
    if (sax.duplicate()) throw std::runtime_error(fmt::format("{}: invalid JSON: key {} appears twice", source, key));
    if (sax.too_deep())
      throw std::runtime_error(fmt::format("{}: invalid JSON: nested deeper than 32 levels (at {})", source,
                                           key.size() <= 80 ? key : key.substr(0, 80) + "..."));
    throw std::runtime_error(fmt::format("{}: invalid JSON: {} at {}{}", source, sax.error(),
                                         line_column(text, sax.position()),
                                         key.empty() ? "" : fmt::format(" (key {})", key)));
  }
  return json::parse(text);
}

void apply_overrides(json& doc, const std::vector<std::string>& sets) {
  for (const auto& s : sets) {
    std::pair<std::string, std::string> kv;
    try {
      kv = config::split_assignment(s);
    } catch (const std::invalid_argument& e) {
      throw ConfigError("", e.what());
    }
    const auto& [path, text] = kv;
    json value;
    bool is_json = false;
    {
      StrictSax probe;  // valid JSON (strictly, as in a config file) is taken as JSON, else as a string
      is_json = text.find('\0') == std::string::npos && json::sax_parse(text, &probe);
      if (!is_json && probe.error().rfind("number out of range", 0) == 0)
        throw ConfigError(path, fmt::format("override value: {}", probe.error()));
      if (!is_json && probe.too_deep()) throw ConfigError(path, "override value: nested deeper than 32 levels");
    }
    if (is_json) value = json::parse(text);
    else value = text;
    // Keys separated by '.', array indices as [i] (or .i); empty keys are refused.
    std::vector<std::string> keys;
    std::vector<bool> bracketed;  // written as [i]: an index, never an object key
    std::string cur;
    for (std::size_t i = 0; i <= path.size(); ++i) {
      const char ch = i < path.size() ? path[i] : '.';
      if (ch == '.' || ch == '[') {
        if (cur.empty() && !(ch == '[' || (i > 0 && path[i - 1] == ']')))
          throw ConfigError(path, "override path has an empty key (expected keys separated by single dots, e.g. actuator.m)");
        if (!cur.empty()) {
          keys.push_back(cur);
          bracketed.push_back(false);
        }
        cur.clear();
      } else if (ch == ']') {
        if (cur.empty()) throw ConfigError(path, "expected an index inside []");
        keys.push_back(cur);
        bracketed.push_back(true);
        cur.clear();
      } else {
        cur += ch;
      }
    }
    json* node = &doc;
    std::string at;  // the path so far
    for (std::size_t n = 0; n < keys.size(); ++n) {
      const std::string& k = keys[n];
      if (bracketed[n] && !node->is_array())
        throw ConfigError(path, fmt::format("[{}] is a list index, but {} is {}", k, at.empty() ? "the config" : at,
                                            node->is_null() ? "not in this config" : "not a list"));
      at += bracketed[n] ? "[" + k + "]" : (at.empty() ? "" : ".") + k;
      if (node->is_array()) {
        char* end = nullptr;
        const long idx = std::strtol(k.c_str(), &end, 10);
        if (*end != '\0' || idx < 0 || static_cast<size_t>(idx) >= node->size())
          throw ConfigError(path, fmt::format("'{}' is not an index of the array (expected 0..{})", k,
                                              node->empty() ? std::string("none, it is empty") : std::to_string(node->size() - 1)));
        node = &(*node)[static_cast<size_t>(idx)];
      } else {
        if (!node->is_object()) *node = json::object();
        node = &(*node)[k];
      }
    }
    *node = value;
  }
}

namespace {
/// A root of a zpk plant: a number or [re, im].
lti::Complex zpk_root(const json& v, const std::string& key) {
  if (v.is_number()) return {v.get<double>(), 0.0};
  if (v.is_array() && v.size() == 2 && v[0].is_number() && v[1].is_number()) return {v[0].get<double>(), v[1].get<double>()};
  throw ConfigError(key, "expected a number or [re, im]");
}

/// Rows of numbers (a column [[b1], [b2]], a row [[c1, c2]] or a flat [x1, x2]) as one vector.
std::vector<double> flat_numbers(const json& v, const std::string& key) {
  std::vector<double> out;
  for (std::size_t i = 0; i < v.size(); ++i) {
    if (v[i].is_number()) {
      out.push_back(v[i].get<double>());
      continue;
    }
    if (!v[i].is_array()) throw ConfigError(fmt::format("{}[{}]", key, i), "expected a number or a row of numbers");
    for (const auto& x : v[i]) {
      if (!x.is_number()) throw ConfigError(fmt::format("{}[{}]", key, i), "expected numbers");
      out.push_back(x.get<double>());
    }
  }
  return out;
}

/// A measured frequency response: f [Hz], magnitude (dB or linear), phase [deg] per row.
void read_frd(const json& p, const std::string& file, LinearPlant& lp) {
  const bool db = p.value("magnitude", "db") == "db";
  std::vector<double> f, mag, ph;
  try {
    parse_columns(read_input_file(file, kMaxTableBytes), file, {&f, &mag, &ph}, "frequency");
  } catch (const std::runtime_error& e) {
    throw ConfigError("plant.file", e.what());
  }
  for (std::size_t i = 0; i < f.size(); ++i) {
    if (!(f[i] > 0.0)) throw ConfigError("plant.file", fmt::format("{}: frequencies must be > 0 Hz, got {:g}", file, f[i]));
    const double m = db ? std::pow(10.0, mag[i] / 20.0) : mag[i];
    if (!(m > 0.0) || !std::isfinite(m))
      throw ConfigError("plant.file", fmt::format("{}: a magnitude must be finite and > 0{}, got {:g} at {:g} Hz", file,
                                                  db ? " (in dB: finite)" : "", mag[i], f[i]));
    lp.frd_f_hz.push_back(f[i]);
    lp.frd_G.push_back(std::polar(m, ph[i] * M_PI / 180.0));
  }
}

/// The "plant" section: a linear plant in one of its forms, continuous or discrete ("dt"), or a
/// measured frequency response ("frd", its file resolved by `resolve`).
LinearPlant linear_plant(const json& p, const std::function<std::string(const std::string&)>& resolve) {
  LinearPlant lp;
  lp.type = p["type"].get<std::string>();
  lp.config = p.dump();
  const bool discrete = p.contains("dt");
  const double dt = discrete ? p["dt"].get<double>() : 0.0;
  const char* used[] = {"num", "den", "zeros", "poles", "gain", "A", "B", "C", "D", "tf", "file", "magnitude"};
  auto allowed = [&](std::initializer_list<const char*> keys) {
    for (const char* k : used) {
      bool ok = false;
      for (const char* a : keys) ok = ok || std::string(k) == a;
      if (!ok && p.contains(k)) throw ConfigError(std::string("plant.") + k, "not used by a '" + lp.type + "' plant");
    }
  };
  auto need = [&](const char* k) -> const json& {
    if (!p.contains(k)) throw ConfigError(std::string("plant.") + k, "required for a '" + lp.type + "' plant");
    return p[k];
  };
  lti::Poly num, den;
  if (lp.type == "frd") {
    allowed({"file", "magnitude"});
    if (discrete) throw ConfigError("plant.dt", "not used by a 'frd' plant (the data is G(jw) of a continuous plant)");
    const std::string file = std::filesystem::absolute(resolve(need("file").get<std::string>())).lexically_normal().string();
    read_frd(p, file, lp);
    json j = p;
    j["file"] = file;
    lp.config = j.dump();
    return lp;
  }
  if (lp.type == "tf") {
    allowed({"num", "den"});
    num = need("num").get<std::vector<double>>();
    den = need("den").get<std::vector<double>>();
  } else if (lp.type == "zpk") {
    allowed({"zeros", "poles", "gain"});
    std::vector<lti::Complex> z, q;
    if (p.contains("zeros"))
      for (std::size_t i = 0; i < p["zeros"].size(); ++i) z.push_back(zpk_root(p["zeros"][i], fmt::format("plant.zeros[{}]", i)));
    if (p.contains("poles"))
      for (std::size_t i = 0; i < p["poles"].size(); ++i) q.push_back(zpk_root(p["poles"][i], fmt::format("plant.poles[{}]", i)));
    // Complex roots come with their conjugates (a real plant).
    for (const auto* roots : {&z, &q}) {
      std::vector<bool> paired(roots->size(), false);
      for (std::size_t i = 0; i < roots->size(); ++i) {
        const lti::Complex r = (*roots)[i];
        if (r.imag() == 0.0 || paired[i]) continue;
        bool found = false;
        for (std::size_t j = 0; j < roots->size() && !found; ++j)
          if (j != i && !paired[j] && (*roots)[j] == std::conj(r)) found = paired[j] = true;
        if (!found)
          throw ConfigError(roots == &z ? fmt::format("plant.zeros[{}]", i) : fmt::format("plant.poles[{}]", i),
                            "a complex root needs its conjugate");
        paired[i] = true;
      }
    }
    num = lti::poly_from_roots(z);
    for (double& c : num) c *= p.value("gain", 1.0);
    den = lti::poly_from_roots(q);
  } else if (lp.type == "ss") {
    allowed({"A", "B", "C", "D"});
    const json& A = need("A");
    const std::size_t n = A.size();
    lti::StateSpace ss;
    ss.A.resize(static_cast<long>(n), static_cast<long>(n));
    for (std::size_t i = 0; i < n; ++i) {
      if (A[i].size() != n) throw ConfigError(fmt::format("plant.A[{}]", i), fmt::format("expected {} numbers (A is n x n)", n));
      for (std::size_t j = 0; j < n; ++j) ss.A(static_cast<long>(i), static_cast<long>(j)) = A[i][j].get<double>();
    }
    const std::vector<double> b = flat_numbers(need("B"), "plant.B"), c = flat_numbers(need("C"), "plant.C");
    if (b.size() != n) throw ConfigError("plant.B", fmt::format("expected {} numbers (n x 1, one input)", n));
    if (c.size() != n) throw ConfigError("plant.C", fmt::format("expected {} numbers (1 x n, one output)", n));
    ss.B = Eigen::Map<const Eigen::VectorXd>(b.data(), static_cast<long>(n));
    ss.C = Eigen::Map<const Eigen::RowVectorXd>(c.data(), static_cast<long>(n));
    if (p.contains("D")) {
      const json& dj = p["D"];
      const std::vector<double> dv = dj.is_number() ? std::vector<double>{dj.get<double>()}
                                     : dj.is_array() ? flat_numbers(dj, "plant.D") : std::vector<double>{};
      if (dv.size() != 1) throw ConfigError("plant.D", "expected a number or [[d]] (one input, one output)");
      ss.D = dv[0];
    }
    ss.domain = discrete ? lti::Domain::discrete : lti::Domain::continuous;
    ss.Ts = dt;
    for (long i = 0; i < ss.A.size(); ++i)
      if (!std::isfinite(ss.A.data()[i])) throw ConfigError("plant.A", "expected finite numbers");
    const lti::Rational r = lti::to_rational(ss);
    num = r.num;
    den = r.den;
  } else {
    allowed({"tf"});
    try {
      const auto e = lti::parse_rational(need("tf").get<std::string>(), discrete ? 'z' : 's');
      num = e.num;
      den = e.den;
    } catch (const std::invalid_argument& e) {
      throw ConfigError("plant.tf", e.what());
    }
  }
  try {
    lp.G = linear_plant_function(num, den, discrete ? dt : 0.0);
  } catch (const std::invalid_argument& e) {
    throw ConfigError("plant", e.what());
  }
  if (lp.type == "tf") {
    lp.num = num;
    lp.den = den;
  }
  return lp;
}

/// A multi-stack scenario (ch. 7.4): the "stacks" section plus simulation and metrics options.
Config stacks_config(const json& d, Config cfg) {
  for (const char* key : {"actuator", "chain", "controller", "reference", "triggers", "disturbance", "hcb", "analysis",
                          "plant"})
    if (d.contains(key))
      throw ConfigError(key, "not used with 'stacks' (the stacks are charged open loop by switched DC supplies); remove it");
  const json& j = d["stacks"];
  model::StackActuator a;
  a.count = j.value("count", a.count);
  a.elements = j.value("elements", a.elements);
  a.length = num(j, "length", a.length);
  a.area = num(j, "area", a.area);
  a.youngs = num(j, "youngs_modulus", a.youngs);
  a.density = num(j, "density", a.density);
  a.stroke = num(j, "stroke", a.stroke);
  a.v_nominal = num(j, "v_nominal", a.v_nominal);
  a.capacitance = num(j, "capacitance", a.capacitance);
  a.coupling = num(j, "coupling", a.coupling);
  a.quality_factor = num(j, "quality_factor", a.quality_factor);
  a.load = num(j, "load", a.load);
  a.v_supply = num(j, "v_supply", a.v_supply);
  a.r_switch = num(j, "r_switch", a.r_switch);
  a.idle_shorted = j.value("idle", "open") == "shorted";
  if (j.contains("trigger")) {
    const json& t = j["trigger"];
    a.trigger.start = num(t, "start", a.trigger.start);
    a.trigger.delay = num(t, "delay", a.trigger.delay);
    a.trigger.top_down = t.value("order", "bottom_up") == "top_down";
    if (t.contains("times")) a.trigger.times = t["times"].get<std::vector<double>>();
  }
  Scenario& sc = cfg.scenario;
  const std::string solver = j.value("linear_solver", "sparse");  // the schema checked the name
  sc.stack_solver = solver == "dense" ? model::StackSolver::dense
                    : solver == "band" ? model::StackSolver::band
                                       : model::StackSolver::sparse;
  sc.stacks = a;
  if (d.contains("metrics")) sc.metrics.settling_band = num(d["metrics"], "settling_band", 0.02);
  cfg.sim.t_end = 1e-3;
  cfg.sim.output_dt = 0.25e-6;
  if (d.contains("simulation")) {
    const json& s = d["simulation"];  // the keys a stack run does not use are refused by Config::problems()
    cfg.sim.t_end = num(s, "t_end", cfg.sim.t_end);
    cfg.sim.output_dt = num(s, "output_dt", cfg.sim.output_dt);
    cfg.sim.rtol = num(s, "rtol", cfg.sim.rtol);
    cfg.sim.atol = num(s, "atol", cfg.sim.atol);
    cfg.sim.max_steps = s.value("max_steps", cfg.sim.max_steps);
  }
  try {  // the run's own checks (actuator, output grid, trace size, solver), before any work
    stacks::validate(a, config::stack_options(cfg));
  } catch (const std::invalid_argument& e) {
    throw ConfigError("", e.what());
  }
  return cfg;
}
}  // namespace

namespace {

/// f as given when absolute, else relative to base_dir.
std::string resolve_path(const std::string& base_dir, const std::string& f) {
  std::filesystem::path p(f);
  return p.is_absolute() ? p.string() : (std::filesystem::path(base_dir) / p).string();
}

/// The "actuator" section: a preset and its overrides.
void read_actuator(const json& a, Scenario& sc) {
  std::optional<double> load;
  if (a.contains("load")) load = a["load"].get<double>();
  try {
    sc.actuator = model::preset(a.value("preset", "PPA40L"), a.contains("m") ? std::nullopt : load);
  } catch (const std::invalid_argument& e) {
    throw ConfigError("", e.what());
  }
  auto& p = sc.actuator;
  p.R = num(a, "R", p.R);
  p.C = num(a, "C", p.C);
  p.T = num(a, "T", p.T);
  p.m = num(a, "m", p.m);
  p.k = num(a, "k", p.k);
  p.k_compression = num(a, "k_compression", p.k_compression);
  p.b = num(a, "b", p.b);
  p.stroke = num(a, "stroke", p.stroke);
  p.v_min = num(a, "v_min", p.v_min);
  p.v_max = num(a, "v_max", p.v_max);
  if (a.contains("hysteresis")) read_hysteresis(a["hysteresis"], p);
  try {
    p.validate();
  } catch (const std::invalid_argument& e) {
    throw ConfigError("", e.what());
  }
}

/// The "chain" section: amplifier, sensor, divider, ADC, DAC, branches, driver, level shift and
/// the x -> V mapping (x_max 'auto' from the actuator's DC gain).
void read_chain(const json& d, Scenario& sc) {
  const json ch = d.value("chain", json::object());
  auto& c = sc.chain;
  if (ch.contains("amplifier")) {
    const json& j = ch["amplifier"];
    c.amp.gain = num(j, "gain", c.amp.gain);
    c.amp.bandwidth_hz = num(j, "bandwidth", c.amp.bandwidth_hz);
    c.amp.v_out_min = num(j, "v_out_min", c.amp.v_out_min);
    c.amp.v_out_max = num(j, "v_out_max", c.amp.v_out_max);
    c.amp.i_source_max = num(j, "i_source_max", c.amp.i_source_max);
    c.amp.i_sink_max = num(j, "i_sink_max", c.amp.i_sink_max);
    c.amp.r_out = num(j, "r_out", c.amp.r_out);
    c.amp.l_out = num(j, "l_out", c.amp.l_out);
    c.amp.chop_slew = num(j, "chop_slew", c.amp.chop_slew);
    c.amp.chop_fraction = num(j, "chop_fraction", c.amp.chop_fraction);
    c.amp.chop_onset = num(j, "chop_onset", c.amp.chop_onset);
    if (j.contains("envelope")) {
      c.amp.envelope.clear();
      for (const auto& e : j["envelope"]) {
        const chain::EnvelopePoint pt{num(e, "v", 0.0), num(e, "i_source", 0.0), num(e, "i_sink", 0.0)};
        if (!c.amp.envelope.empty() && !(pt.v > c.amp.envelope.back().v))
          throw ConfigError(fmt::format("chain.amplifier.envelope[{}].v", c.amp.envelope.size()),
                            "points must be in ascending voltage");
        c.amp.envelope.push_back(pt);
      }
    }
  }
  if (!(c.amp.v_out_max > c.amp.v_out_min)) throw ConfigError("chain.amplifier.v_out_max", "must exceed v_out_min");
  if (ch.contains("sensor")) {
    const json& j = ch["sensor"];
    c.sensor.enabled = j.value("enabled", true);
    c.sensor.gain = num(j, "gain", c.sensor.gain);
    c.sensor.offset = num(j, "offset", c.sensor.offset);
    c.sensor.bandwidth_hz = num(j, "bandwidth", c.sensor.bandwidth_hz);
    c.sensor.noise_rms = num(j, "noise_rms", c.sensor.noise_rms);
    c.sensor.seed = j.value("seed", std::uint64_t{1});
  }
  if (c.sensor.enabled && c.sensor.gain == 0.0) throw ConfigError("chain.sensor.gain", "must not be 0");
  if (ch.contains("divider")) {
    const json& j = ch["divider"];
    c.divider.enabled = j.value("enabled", true);
    c.divider.ratio = num(j, "ratio", c.divider.ratio);
    c.divider.bandwidth_hz = num(j, "bandwidth", c.divider.bandwidth_hz);
  }
  if (ch.contains("adc")) {
    const json& j = ch["adc"];
    c.adc.v_min = num(j, "v_min", c.adc.v_min);
    c.adc.v_max = num(j, "v_max", c.adc.v_max);
    c.adc.bits = j.value("bits", c.adc.bits);
  }
  if (!(c.adc.v_max > c.adc.v_min)) throw ConfigError("chain.adc.v_max", "must exceed v_min");
  if (ch.contains("dac")) {
    const json& j = ch["dac"];
    c.dac.conv.v_min = num(j, "v_min", c.dac.conv.v_min);
    c.dac.conv.v_max = num(j, "v_max", c.dac.conv.v_max);
    c.dac.conv.bits = j.value("bits", c.dac.conv.bits);
    c.dac.linear_min = num(j, "linear_min", c.dac.conv.v_min);
    c.dac.linear_max = num(j, "linear_max", c.dac.conv.v_max);
  } else {
    c.dac.linear_min = c.dac.conv.v_min;
    c.dac.linear_max = c.dac.conv.v_max;
  }
  if (!(c.dac.conv.v_max > c.dac.conv.v_min)) throw ConfigError("chain.dac.v_max", "must exceed v_min");
  if (ch.contains("branches")) {
    for (const auto& b : ch["branches"]) c.branches.push_back({num(b, "resistance", 1.0), num(b, "delay", 0.0)});
  }
  if (ch.contains("driver")) c.driver = ch["driver"] == "dc_supply" ? chain::DriverKind::dc_supply : chain::DriverKind::amplifier;
  if (ch.contains("level_shift")) {
    const json& j = ch["level_shift"];
    c.shift.enabled = j.value("enabled", true);
    c.shift.gain = num(j, "gain", 1.0);
    c.shift.offset = num(j, "offset", 0.0);
  }
  const json mp = ch.value("mapping", json::object());
  c.v_span = num(mp, "v_span", c.dac.conv.v_max - c.dac.conv.v_min);
  if (mp.contains("x_max") && mp["x_max"].is_number()) {
    c.x_max = mp["x_max"].get<double>();
  } else {
    c.x_max = c.span_displacement(sc.actuator.dc_gain());  // 'auto'
    if (!(c.x_max > 0.0))
      throw ConfigError("chain.mapping.x_max", "'auto' needs a positive span, amplifier gain and level-shift gain");
  }
}

/// The "controller" section, kept as designed; the Controller object is built from the design.
void read_controller(const json& d, Scenario& sc, bool plant_discrete) {
  const json& cj = d["controller"];
  control::ControllerDesign cd;
  // A discrete linear plant sets the default rate: the loop runs at its sample time.
  cd.sample_rate = num(cj, "sample_rate", plant_discrete ? 1.0 / d["plant"]["dt"].get<double>() : 50e3);
  if (cj.contains("saturation")) {
    const json& s = cj["saturation"];
    if (s.contains("min")) cd.saturation.min = s["min"].get<double>();
    if (s.contains("max")) cd.saturation.max = s["max"].get<double>();
    cd.saturation.anti_windup = s.value("anti_windup", true);
  }
  cd.delay_samples = cj.value("delay_samples", 0);
  cd.computation_delay = num(cj, "computation_delay", 0.0);
  cd.gain = num(cj, "gain", 1.0);
  if (cj["type"] == "open_loop") {
    if (cj.contains("tf") || cj.contains("sections"))
      throw ConfigError("controller.tf", "an open_loop controller takes no transfer function");
    cd.structure = control::Structure::feedforward;
  } else {
    if (cj.contains("tf") == cj.contains("sections"))
      throw ConfigError("controller", "a feedback controller needs exactly one of 'tf' or 'sections'");
    if (cj.contains("tf")) {
      try {
        auto p = control::parse_tf(cj["tf"].get<std::string>());
        cd.gain *= p.gain;
        for (const auto& sec : p.sections) cd.sections.push_back(control::raw_design(sec));
      } catch (const std::invalid_argument& e) {
        throw ConfigError("controller.tf", e.what());
      }
    } else {
      for (size_t i = 0; i < cj["sections"].size(); ++i) cd.sections.push_back(section(cj["sections"][i], i));
    }
  }
  if (const auto problems = cd.problems(); !problems.empty()) throw ConfigError("", problems.front());
  try {
    sc.controller = control::Controller(cd);
  } catch (const std::invalid_argument& e) {
    throw ConfigError("controller", e.what());
  }
}

/// The "plant" section: a linear plant in place of the actuator and chain (an frd file is
/// resolved against the config's folder).
void read_plant(const json& d, Scenario& sc, bool plant_discrete, const std::string& base_dir) {
  auto resolve = [&](const std::string& f) { return resolve_path(base_dir, f); };
  sc.linear_plant = linear_plant(d["plant"], resolve);
  const double Ts = sc.controller.sample_time();
  if (plant_discrete && !(std::abs(sc.linear_plant->G.Ts - Ts) <= 1e-9 * Ts))
    throw ConfigError("plant.dt", fmt::format("{} differs from the controller's sample time {} (controller.sample_rate)",
                                              units::format(sc.linear_plant->G.Ts, "s"), units::format(Ts, "s")));
}

/// The "reference" and "triggers" sections (files relative to base_dir).
void read_reference(const json& d, Scenario& sc, const std::string& base_dir) {
  auto resolve = [&](const std::string& f) { return resolve_path(base_dir, f); };
  const json& r = d["reference"];
  const auto rtype = r["type"].get<std::string>();
  if (rtype != "drive" && (r.contains("at") || r.contains("hold")))
    throw ConfigError(r.contains("at") ? "reference.at" : "reference.hold", "applies to a drive reference only");
  if (rtype == "trapezoid") {
    reference::Trapezoid tz;
    tz.x_start = num(r, "x_start", tz.x_start);
    tz.x_high = num(r, "x_high", tz.x_high);
    tz.x_low = num(r, "x_low", tz.x_low);
    tz.t_charge = num(r, "t_charge", tz.t_charge);
    tz.t_lead = num(r, "t_lead", tz.t_lead);
    tz.t_hold = num(r, "t_hold", tz.t_hold);
    tz.t_tail = num(r, "t_tail", tz.t_tail);
    sc.reference = tz;
  } else if (rtype == "step") {
    reference::Step st;
    st.t = num(r, "t", 0.0);
    st.x0 = num(r, "x0", 0.0);
    if (!r.contains("x1")) throw ConfigError("reference.x1", "required for a step");
    st.x1 = r["x1"].get<double>();
    sc.reference = st;
  } else if (rtype == "drive") {  // a sampled voltage replayed instead of the digital loop
    if (!r.contains("file")) throw ConfigError("reference.file", "required for a drive (CSV: t [s], V [V])");
    reference::Drive dv;
    dv.file = std::filesystem::absolute(resolve(r["file"].get<std::string>())).lexically_normal().string();
    try {
      read_two_columns(dv.file, dv.t, dv.v);
    } catch (const std::runtime_error& e) {
      throw ConfigError("reference.file", e.what());
    }
    dv.at = r.value("at", "amplifier_output") == "terminals" ? reference::DriveAt::terminals : reference::DriveAt::amplifier_output;
    dv.hold = r.value("hold", "linear") == "zoh" ? reference::DriveHold::zoh : reference::DriveHold::linear;
    sc.drive = std::move(dv);
  } else {
    if (!r.contains("file")) throw ConfigError("reference.file", "required for a pwl reference");
    reference::Pwl pw;
    pw.file = std::filesystem::absolute(resolve(r["file"].get<std::string>())).lexically_normal().string();
    try {
      read_two_columns(pw.file, pw.t, pw.x);
    } catch (const std::runtime_error& e) {
      throw ConfigError("reference.file", e.what());
    }
    sc.reference = pw;
  }
  if (d.contains("triggers")) {
    if (rtype != "trapezoid") throw ConfigError("triggers", "triggers drive a trapezoid reference only");
    const json& t = d["triggers"];
    sc.triggers.qualification_samples = t.value("qualification_samples", 1);
    if (t.contains("safety")) sc.triggers.safety = trigger(t["safety"]);
    if (t.contains("charge")) sc.triggers.charge = trigger(t["charge"]);
    if (t.contains("release")) sc.triggers.release = trigger(t["release"]);
  }
}

/// The "disturbance", "hcb" and "metrics" sections (files relative to base_dir).
void read_disturbances(const json& d, Scenario& sc, const std::string& base_dir) {
  auto resolve = [&](const std::string& f) { return resolve_path(base_dir, f); };
  if (d.contains("disturbance")) {
    const json& dj = d["disturbance"];
    if (dj.contains("base_vibration")) {
      const json& b = dj["base_vibration"];
      disturbance::BaseVibration bv;
      bv.frequency = b["frequency"].get<double>();
      bv.amplitude_pp = b["amplitude_pp"].get<double>();
      bv.start_at_release = !b.contains("start") || b["start"].is_string();
      if (b.contains("start") && b["start"].is_number()) bv.start = b["start"].get<double>();
      bv.decay = num(b, "decay", 0.0);
      bv.phase_rad = num(b, "phase_deg", 0.0) * M_PI / 180.0;
      sc.disturbance.base = bv;
    }
    if (dj.contains("force")) {
      const json& f = dj["force"];
      disturbance::Force fo;
      const auto ft = f["type"].get<std::string>();
      fo.kind = ft == "constant" ? disturbance::Force::Kind::constant
                : ft == "step"   ? disturbance::Force::Kind::step
                                 : disturbance::Force::Kind::pwl;
      fo.value = num(f, "value", 0.0);
      fo.t = num(f, "t", 0.0);
      if (fo.kind == disturbance::Force::Kind::pwl) {
        if (!f.contains("file")) throw ConfigError("disturbance.force.file", "required for a pwl force");
        fo.curve.file = std::filesystem::absolute(resolve(f["file"].get<std::string>())).lexically_normal().string();
        try {
          read_two_columns(fo.curve.file, fo.curve.t, fo.curve.x);
        } catch (const std::runtime_error& e) {
          throw ConfigError("disturbance.force.file", e.what());
        }
      }
      sc.disturbance.force = fo;
    }
  }
  if (d.contains("hcb")) {
    const json& h = d["hcb"];
    sc.hcb = metrics::Hcb{h["v_dc"].get<double>(), h["l_s"].get<double>(), num(h, "i_0", 0.0)};
  }
  if (d.contains("metrics")) sc.metrics.settling_band = num(d["metrics"], "settling_band", 0.02);
}

/// The "simulation" section, checked against the controller's sample time.
void read_simulation(const json& d, Config& cfg) {
  if (d.contains("simulation")) {
    const json& s = d["simulation"];
    cfg.sim.t_end = num(s, "t_end", cfg.sim.t_end);
    cfg.sim.output_dt = num(s, "output_dt", cfg.sim.output_dt);
    sim::integrator_from_name(s.value("integrator", "cvode"), cfg.sim.integrator);  // the schema checked the name
    cfg.sim.rtol = num(s, "rtol", cfg.sim.rtol);
    cfg.sim.atol = num(s, "atol", cfg.sim.atol);
    cfg.sim.max_steps = s.value("max_steps", cfg.sim.max_steps);
    cfg.sim.max_step = num(s, "max_step", cfg.sim.max_step);
    cfg.sim.max_order = s.value("max_order", cfg.sim.max_order);
    cfg.sim.initial_step = num(s, "initial_step", cfg.sim.initial_step);
    cfg.sim.divergence_factor = num(s, "divergence_factor", cfg.sim.divergence_factor);
  }
  try {
    cfg.sim.validate(cfg.scenario.controller.sample_time());
  } catch (const std::invalid_argument& e) {
    throw ConfigError("", e.what());
  }
}

/// The linear-analysis defaults and the "analysis" section.
void read_analysis(const json& d, Config& cfg) {
  const Scenario& sc = cfg.scenario;
  cfg.analysis.report.reference_end = cfg.sim.t_end;
  for (std::size_t i = 0; i < sc.chain.branches.size(); ++i)
    if (sc.chain.branches[i].delay >= cfg.sim.t_end)
      throw ConfigError(fmt::format("chain.branches[{}].delay", i),
                        fmt::format("{} is not within the simulation (t_end {})",
                                    units::format(sc.chain.branches[i].delay, "s"), units::format(cfg.sim.t_end, "s")));
  if (d.contains("analysis")) {
    const json& a = d["analysis"];
    auto& o = cfg.analysis.loop;
    auto& r = cfg.analysis.report;
    if (a.contains("domain")) o.domain = a["domain"] == "continuous" ? lti::Domain::continuous : lti::Domain::discrete;
    if (a.contains("discretize")) o.method = lti::parse_method(a["discretize"].get<std::string>());
    o.prewarp_hz = num(a, "prewarp", o.prewarp_hz);
    o.chain_dynamics = a.value("chain_dynamics", o.chain_dynamics);
    o.plant_delay_samples = a.value("delay_samples", o.plant_delay_samples);
    r.f_min_hz = num(a, "f_min", r.f_min_hz);
    r.f_max_hz = num(a, "f_max", r.f_max_hz);
    r.bode_points = a.value("bode_points", r.bode_points);
    r.step_duration = num(a, "step_duration", r.step_duration);
    r.disk_skew = num(a, "disk_skew", r.disk_skew);
    if (a.contains("root_locus")) {
      const json& rl = a["root_locus"];
      r.root_locus = true;
      r.rl_gain_min = num(rl, "gain_min", r.rl_gain_min);
      r.rl_gain_max = num(rl, "gain_max", r.rl_gain_max);
      r.rl_points = rl.value("points", r.rl_points);
    }
  }
  try {
    cfg.analysis.validate();
  } catch (const std::invalid_argument& e) {
    throw ConfigError("", e.what());
  }
}

}  // namespace

Config config_from_json(const json& raw, const std::string& base_dir, const std::string& source) {
  json d = validate_and_normalise(raw, scenario_schema());
  // A linear plant stands in for the actuator and chain: their defaults (unused by the linear
  // tools) and a unit step reference fill what the scenario leaves out.
  if (d.contains("plant")) {
    if (!d.contains("actuator")) d["actuator"] = json::object();
    if (!d.contains("reference")) d["reference"] = {{"type", "step"}, {"x1", 1.0}};
  }
  Config cfg;
  Scenario& sc = cfg.scenario;
  sc.source = source;
  sc.name = d.value("name", std::filesystem::path(source).stem().string());
  if (d.contains("stacks")) return stacks_config(d, std::move(cfg));
  for (const char* key : {"actuator", "controller", "reference"})
    if (!d.contains(key)) throw ConfigError(key, "required key is missing");
  const bool plant_discrete = d.contains("plant") && d["plant"].contains("dt");
  read_actuator(d["actuator"], sc);
  read_chain(d, sc);
  {
    const json mp = d.value("chain", json::object()).value("mapping", json::object());
    cfg.x_max_auto = !(mp.contains("x_max") && mp["x_max"].is_number());
  }
  read_controller(d, sc, plant_discrete);
  if (d.contains("plant")) read_plant(d, sc, plant_discrete, base_dir);
  read_reference(d, sc, base_dir);
  read_disturbances(d, sc, base_dir);
  read_simulation(d, cfg);
  read_analysis(d, cfg);
  return cfg;
}

Config load_config(const std::string& path, const std::vector<std::string>& sets) {
  json doc = parse_config_text(read_input_file(path, kMaxConfigBytes), path);
  try {
    // Values the parameter layer knows are set on the built config (drifts of the plant keep the
    // controller's x -> V map); anything structural (types, files, presets) edits the document.
    std::vector<std::string> typed, structural;
    for (const auto& s : sets) {
      try {
        (config::is_parameter(config::split_assignment(s).first) ? typed : structural).push_back(s);
      } catch (const std::invalid_argument& e) {
        throw ConfigError("", e.what());
      }
    }
    apply_overrides(doc, structural);
    Config cfg = config_from_json(doc, std::filesystem::path(path).parent_path().string(), path);
    for (const auto& s : typed) {
      try {
        config::apply_assignment(cfg, s);
      } catch (const std::invalid_argument& e) {
        throw ConfigError("", e.what());
      }
    }
    if (const auto problems = cfg.problems(); !problems.empty()) throw ConfigError("", problems.front());
    return cfg;
  } catch (const std::exception& e) {
    // --set text is echoed in the message: its control bytes are escaped.
    throw std::runtime_error(fmt::format("{}: {}", config::printable(path), config::printable(e.what(), 4000)));
  }
}

void require_model(const Config& cfg, const std::string& what) {
  if (!cfg.scenario.linear_plant) return;
  try {
    cfg.scenario.linear_plant->require_model(what);
  } catch (const std::invalid_argument& e) {
    throw std::runtime_error(fmt::format("{}: {}", cfg.scenario.source, e.what()));
  }
}

void require_lumped(const Config& cfg, const std::string& what) {
  if (cfg.scenario.is_stacks())
    throw std::runtime_error(fmt::format("{}: a multi-stack scenario ('stacks', ch. 7.4) has no lumped actuator or control "
                                         "loop for {}; it runs in piezo-sim run and piezo-sweep stack-delay",
                                         cfg.scenario.source, what));
}

}  // namespace piezo::io
