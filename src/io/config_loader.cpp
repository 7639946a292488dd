#include "io/config_loader.hpp"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <stdexcept>

#include <fmt/format.h>

#include "io/input_file.hpp"
#include "io/schema_validator.hpp"
#include "units/quantity.hpp"

namespace piezo::io {

using nlohmann::json;

namespace {

double num(const json& o, const char* key, double def) { return o.contains(key) ? o[key].get<double>() : def; }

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

control::Section section(const json& j, double Ts, size_t i, double& gain) {
  const auto type = j["type"].get<std::string>();
  const auto path = fmt::format("controller.sections[{}]", i);
  auto need = [&](const char* key) {
    if (!j.contains(key)) throw ConfigError(path + "." + key, fmt::format("required for a {} section", type));
    return j[key].get<double>();
  };
  gain *= num(j, "gain", 1.0);
  try {
    if (type == "pi") return control::pi(need("zero"));
    if (type == "lead" || type == "lag") return control::lead_lag(need("zero"), need("pole"), type == "lead");
    if (type == "notch") {
      const double f = need("frequency");
      return control::notch(f, need("zeta_z"), num(j, "pole_frequency", f), need("zeta_p"), Ts);
    }
  } catch (const std::invalid_argument& e) {
    throw ConfigError(path, e.what());
  }
  // first_order / second_order: raw coefficients in descending powers of z
  const int order = type == "first_order" ? 1 : 2;
  if (!j.contains("num") || !j.contains("den")) throw ConfigError(path, "num and den are required");
  std::vector<double> b = j["num"].get<std::vector<double>>(), a = j["den"].get<std::vector<double>>();
  if (static_cast<int>(a.size()) != order + 1)
    throw ConfigError(path + ".den", fmt::format("expected {} coefficients for a {} section", order + 1, type));
  if (static_cast<int>(b.size()) > order + 1) throw ConfigError(path + ".num", "improper section (numerator degree > denominator)");
  if (a[0] == 0.0) throw ConfigError(path + ".den", "leading coefficient must not be 0");
  control::Section s;
  s.order = order;
  s.label = "section";
  const size_t off = static_cast<size_t>(order + 1) - b.size();
  for (int k = 0; k <= order; ++k) {
    s.a[k] = a[k] / a[0];
    s.b[k] = static_cast<size_t>(k) >= off ? b[k - off] / a[0] : 0.0;
  }
  return s;
}

}  // namespace

void read_two_columns(const std::string& path, std::vector<double>& a, std::vector<double>& b) {
  parse_two_columns(read_input_file(path, kMaxTableBytes), path, a, b);
}

void parse_two_columns(const std::string& text, const std::string& path, std::vector<double>& a, std::vector<double>& b) {
  // One number filling a whole cell (spaces around it allowed), in the one number grammar.
  auto cell = [](std::string_view c, double& v) {
    while (!c.empty() && (c.front() == ' ')) c.remove_prefix(1);
    while (!c.empty() && (c.back() == ' ')) c.remove_suffix(1);
    return !c.empty() && units::scan_number(c, v) == c.size();
  };
  auto shown = [](const std::string& l) { return l.size() <= 60 ? l : l.substr(0, 60) + "..."; };
  size_t row = 0, begin = 0;
  while (begin < text.size()) {
    size_t end = text.find('\n', begin);
    if (end == std::string::npos) end = text.size();
    std::string line = text.substr(begin, end - begin);
    begin = end + 1;
    ++row;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty() || line[0] == '#') continue;
    if (line.find('\0') != std::string::npos) throw std::runtime_error(fmt::format("{}: row {}: contains a NUL byte", path, row));
    for (char& c : line)
      if (c == ';' || c == '\t') c = ',';
    const auto comma = line.find(',');
    if (comma == std::string::npos) throw std::runtime_error(fmt::format("{}: row {}: expected two columns", path, row));
    double v0 = 0.0, v1 = 0.0;
    const bool ok0 = cell(std::string_view(line).substr(0, comma), v0);
    const bool ok1 = cell(std::string_view(line).substr(comma + 1), v1);
    if (!ok0 && !ok1 && a.empty()) continue;  // header
    if (!ok0 || !ok1 || !std::isfinite(v0) || !std::isfinite(v1))
      throw std::runtime_error(fmt::format("{}: row {}: expected two finite numbers, got '{}'", path, row, shown(line)));
    if (!a.empty() && !(v0 > a.back()))
      throw std::runtime_error(fmt::format("{}: row {}: time must increase", path, row));
    a.push_back(v0);
    b.push_back(v1);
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
    const auto eq = s.find('=');
    if (eq == std::string::npos || eq == 0)
      throw ConfigError(s, "--set expects path=value, e.g. reference.t_tail=150us");
    const std::string path = s.substr(0, eq), text = s.substr(eq + 1);
    std::vector<std::string> keys;
    for (size_t b = 0;;) {
      const size_t dot = path.find('.', b);
      keys.push_back(path.substr(b, dot == std::string::npos ? std::string::npos : dot - b));
      if (keys.back().empty())
        throw ConfigError(path, "--set path has an empty key (expected keys separated by single dots, e.g. actuator.m)");
      if (dot == std::string::npos) break;
      b = dot + 1;
    }
    json value;
    bool is_json = false;
    {
      StrictSax probe;  // valid JSON (strictly, as in a config file) is taken as JSON, else as a string
      is_json = text.find('\0') == std::string::npos && json::sax_parse(text, &probe);
      if (!is_json && probe.error().rfind("number out of range", 0) == 0)
        throw ConfigError(path, fmt::format("--set value: {}", probe.error()));
      if (!is_json && probe.too_deep()) throw ConfigError(path, "--set value: nested deeper than 32 levels");
    }
    if (is_json) value = json::parse(text);
    else value = text;
    json* node = &doc;
    for (size_t i = 0; i < keys.size(); ++i) {
      const auto& k = keys[i];
      if (node->is_array()) {
        char* end = nullptr;
        const long idx = std::strtol(k.c_str(), &end, 10);
        if (*end != '\0' || idx < 0 || static_cast<size_t>(idx) >= node->size())
          throw ConfigError(path, fmt::format("'{}' is not an index of the array", k));
        node = &(*node)[static_cast<size_t>(idx)];
      } else {
        if (!node->is_object()) *node = json::object();
        node = &(*node)[k];
      }
    }
    *node = value;
  }
}

Scenario scenario_from_json(const json& raw, const std::string& base_dir, const std::string& source) {
  const json d = validate_and_normalise(raw, scenario_schema());
  Scenario sc;
  sc.source = source;
  sc.name = d.value("name", std::filesystem::path(source).stem().string());
  auto resolve = [&](const std::string& f) {
    std::filesystem::path p(f);
    return p.is_absolute() ? p.string() : (std::filesystem::path(base_dir) / p).string();
  };

  // --- actuator
  const json& a = d["actuator"];
  {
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
    p.b = num(a, "b", p.b);
    p.stroke = num(a, "stroke", p.stroke);
    p.v_min = num(a, "v_min", p.v_min);
    p.v_max = num(a, "v_max", p.v_max);
    try {
      p.validate();
    } catch (const std::invalid_argument& e) {
      throw ConfigError("", e.what());
    }
  }

  // --- signal chain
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

  // --- controller
  const json& cj = d["controller"];
  const double fs = num(cj, "sample_rate", 50e3);
  const double Ts = 1.0 / fs;
  control::Saturation sat;
  if (cj.contains("saturation")) {
    const json& s = cj["saturation"];
    if (s.contains("min")) sat.min = s["min"].get<double>();
    if (s.contains("max")) sat.max = s["max"].get<double>();
    sat.anti_windup = s.value("anti_windup", true);
  }
  const int delay = cj.value("delay_samples", 0);
  try {
    if (cj["type"] == "open_loop") {
      if (cj.contains("tf") || cj.contains("sections")) throw ConfigError("controller.tf", "an open_loop controller takes no transfer function");
      sc.controller = control::Controller(num(cj, "gain", 1.0), {}, Ts, control::Structure::feedforward, sat, delay);
    } else {
      if (cj.contains("tf") == cj.contains("sections"))
        throw ConfigError("controller", "a feedback controller needs exactly one of 'tf' or 'sections'");
      double gain = num(cj, "gain", 1.0);
      std::vector<control::Section> secs;
      if (cj.contains("tf")) {
        try {
          auto p = control::parse_tf(cj["tf"].get<std::string>());
          gain *= p.gain;
          secs = std::move(p.sections);
        } catch (const std::invalid_argument& e) {
          throw ConfigError("controller.tf", e.what());
        }
      } else {
        for (size_t i = 0; i < cj["sections"].size(); ++i) secs.push_back(section(cj["sections"][i], Ts, i, gain));
      }
      sc.controller = control::Controller(gain, std::move(secs), Ts, control::Structure::feedback, sat, delay);
    }
  } catch (const std::invalid_argument& e) {
    throw ConfigError("controller", e.what());
  }

  // --- reference and triggers
  const json& r = d["reference"];
  const auto rtype = r["type"].get<std::string>();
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
    sc.triggers = reference::Generator::default_triggers(tz);
  } else if (rtype == "step") {
    reference::Step st;
    st.t = num(r, "t", 0.0);
    st.x0 = num(r, "x0", 0.0);
    if (!r.contains("x1")) throw ConfigError("reference.x1", "required for a step");
    st.x1 = r["x1"].get<double>();
    sc.reference = st;
  } else {
    if (!r.contains("file")) throw ConfigError("reference.file", "required for a pwl reference");
    reference::Pwl pw;
    try {
      read_two_columns(resolve(r["file"].get<std::string>()), pw.t, pw.x);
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

  // --- disturbances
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
        try {
          read_two_columns(resolve(f["file"].get<std::string>()), fo.curve.t, fo.curve.x);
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

  // --- simulation options
  if (d.contains("simulation")) {
    const json& s = d["simulation"];
    sc.sim.t_end = num(s, "t_end", sc.sim.t_end);
    sc.sim.output_dt = num(s, "output_dt", sc.sim.output_dt);
    sc.sim.integrator = s.value("integrator", "cvode") == "exact" ? IntegratorKind::exact : IntegratorKind::cvode;
    sc.sim.rtol = num(s, "rtol", sc.sim.rtol);
    sc.sim.atol = num(s, "atol", sc.sim.atol);
    sc.sim.max_steps = s.value("max_steps", sc.sim.max_steps);
    sc.sim.divergence_factor = num(s, "divergence_factor", sc.sim.divergence_factor);
  }
  try {
    sc.sim.validate(sc.controller.sample_time());
  } catch (const std::invalid_argument& e) {
    throw ConfigError("", e.what());
  }

  // --- linear-analysis defaults
  sc.analysis.settling_band = sc.metrics.settling_band;
  if (d.contains("analysis")) {
    const json& a = d["analysis"];
    auto& o = sc.analysis;
    if (a.contains("domain")) o.domain = a["domain"] == "continuous" ? lti::Domain::continuous : lti::Domain::discrete;
    if (a.contains("discretize")) o.method = lti::parse_method(a["discretize"].get<std::string>());
    o.prewarp_hz = num(a, "prewarp", o.prewarp_hz);
    o.chain_dynamics = a.value("chain_dynamics", o.chain_dynamics);
    o.plant_delay_samples = a.value("delay_samples", o.plant_delay_samples);
    o.f_min_hz = num(a, "f_min", o.f_min_hz);
    o.f_max_hz = num(a, "f_max", o.f_max_hz);
    o.bode_points = a.value("bode_points", o.bode_points);
    o.step_duration = num(a, "step_duration", o.step_duration);
    if (a.contains("root_locus")) {
      const json& r = a["root_locus"];
      o.root_locus = true;
      o.rl_gain_min = num(r, "gain_min", o.rl_gain_min);
      o.rl_gain_max = num(r, "gain_max", o.rl_gain_max);
      o.rl_points = r.value("points", o.rl_points);
    }
  }
  try {
    sc.analysis.validate();
  } catch (const std::invalid_argument& e) {
    throw ConfigError("", e.what());
  }
  return sc;
}

Scenario load_scenario(const std::string& path, const std::vector<std::string>& sets) {
  json doc = parse_config_text(read_input_file(path, kMaxConfigBytes), path);
  try {
    apply_overrides(doc, sets);
    return scenario_from_json(doc, std::filesystem::path(path).parent_path().string(), path);
  } catch (const ConfigError& e) {
    throw std::runtime_error(fmt::format("{}: {}", path, e.what()));
  } catch (const std::exception& e) {
    throw std::runtime_error(fmt::format("{}: {}", path, e.what()));
  }
}

}  // namespace piezo::io
