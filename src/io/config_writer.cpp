#include "io/config_writer.hpp"

#include <cmath>
#include <filesystem>
#include <functional>

#include <fmt/format.h>

#include "config/parameters.hpp"
#include "io/atomic_file.hpp"
#include "units/quantity.hpp"

namespace piezo::io {

using nlohmann::json;

namespace {

std::string relative_to(const std::string& file, const std::string& dir) {
  namespace fs = std::filesystem;
  std::error_code ec;
  const fs::path base = fs::absolute(dir.empty() ? fs::path(".") : fs::path(dir), ec);
  const fs::path rel = fs::path(file).lexically_relative(base.lexically_normal());
  return rel.empty() ? file : rel.string();
}

json trigger(const reference::TriggerSignal& s) {
  using K = reference::TriggerSignal::Kind;
  const char* type = s.kind == K::high ? "high" : s.kind == K::low ? "low" : s.kind == K::step ? "step"
                     : s.kind == K::square ? "square" : "edges";
  json j = {{"type", type}, {"t", s.t}, {"period", s.period}, {"duty", s.duty}};
  if (s.until < 1e300) j["until"] = s.until;  // 1e300: the default, "never"
  if (s.kind == K::edges) j["times"] = s.times;
  return j;
}

json section(const control::SectionDesign& d) {
  json j = {{"type", control::to_string(d.type)}};
  if (d.gain != 1.0) j["gain"] = d.gain;
  auto put = [&](const char* key, const std::optional<double>& v) {
    if (v) j[key] = *v;
  };
  put("zero", d.zero);
  put("pole", d.pole);
  put("frequency", d.frequency);
  put("pole_frequency", d.pole_frequency);
  put("zeta_z", d.zeta_z);
  put("zeta_p", d.zeta_p);
  if (d.type == control::SectionType::first_order || d.type == control::SectionType::second_order) {
    const int n = d.type == control::SectionType::first_order ? 2 : 3;
    j["num"] = std::vector<double>(d.num.begin(), d.num.begin() + n);
    j["den"] = std::vector<double>(d.den.begin(), d.den.begin() + n);
  }
  return j;
}

}  // namespace

json stacks_to_json(const Config& c) {
  const auto& a = *c.scenario.stacks;
  json t = {{"start", a.trigger.start}, {"delay", a.trigger.delay}, {"order", a.trigger.top_down ? "top_down" : "bottom_up"}};
  if (!a.trigger.times.empty()) t["times"] = a.trigger.times;
  json st = {{"count", a.count}, {"elements", a.elements}, {"length", a.length}, {"area", a.area},
             {"youngs_modulus", a.youngs}, {"density", a.density}, {"stroke", a.stroke}, {"v_nominal", a.v_nominal},
             {"capacitance", a.capacitance}, {"coupling", a.coupling}, {"quality_factor", a.quality_factor},
             {"load", a.load}, {"v_supply", a.v_supply}, {"r_switch", a.r_switch},
             {"idle", a.idle_shorted ? "shorted" : "open"},
             {"linear_solver", model::stack_solver_name(c.scenario.stack_solver)}, {"trigger", t}};
  const auto& s = c.sim;
  return {{"name", c.scenario.name},
          {"stacks", st},
          {"metrics", {{"settling_band", c.scenario.metrics.settling_band}}},
          {"simulation", {{"t_end", s.t_end}, {"output_dt", s.output_dt}, {"rtol", s.rtol}, {"atol", s.atol}, {"max_steps", s.max_steps}}}};
}

json config_to_json(const Config& c, const std::string& target_dir) {
  const Scenario& sc = c.scenario;
  if (sc.stacks) return stacks_to_json(c);
  json j;
  j["name"] = sc.name;
  const auto& a = sc.actuator;
  j["actuator"] = {{"R", a.R}, {"C", a.C}, {"T", a.T}, {"m", a.m}, {"k", a.k}, {"b", a.b},
                   {"stroke", a.stroke}, {"v_min", a.v_min}, {"v_max", a.v_max}};
  if (a.k_compression > 0.0) j["actuator"]["k_compression"] = a.k_compression;
  if (a.hysteresis == model::Hysteresis::maxwell) {
    json el = json::array();
    for (const auto& e : a.elements) el.push_back({{"k", e.k}, {"v_break", e.v_break}});
    j["actuator"]["hysteresis"] = {{"model", "maxwell"}, {"elements", el}, {"history", model::history_name(a.history)}};
  }
  const auto& ch = sc.chain;
  json chain;
  chain["amplifier"] = {{"gain", ch.amp.gain}, {"bandwidth", ch.amp.bandwidth_hz}, {"v_out_min", ch.amp.v_out_min},
                        {"v_out_max", ch.amp.v_out_max}, {"i_source_max", ch.amp.i_source_max},
                        {"i_sink_max", ch.amp.i_sink_max}};
  if (ch.amp.r_out != 0.0) chain["amplifier"]["r_out"] = ch.amp.r_out;
  if (ch.amp.l_out != 0.0) chain["amplifier"]["l_out"] = ch.amp.l_out;
  if (ch.amp.chop_slew > 0.0) {
    chain["amplifier"]["chop_slew"] = ch.amp.chop_slew;
    chain["amplifier"]["chop_fraction"] = ch.amp.chop_fraction;
    chain["amplifier"]["chop_onset"] = ch.amp.chop_onset;
  }
  if (!ch.amp.envelope.empty()) {
    json e = json::array();
    for (const auto& p : ch.amp.envelope) e.push_back({{"v", p.v}, {"i_source", p.i_source}, {"i_sink", p.i_sink}});
    chain["amplifier"]["envelope"] = e;
  }
  chain["sensor"] = {{"enabled", ch.sensor.enabled}, {"gain", ch.sensor.gain}, {"offset", ch.sensor.offset},
                     {"bandwidth", ch.sensor.bandwidth_hz}, {"noise_rms", ch.sensor.noise_rms},
                     {"seed", ch.sensor.seed}};
  chain["divider"] = {{"enabled", ch.divider.enabled}, {"ratio", ch.divider.ratio},
                      {"bandwidth", ch.divider.bandwidth_hz}};
  chain["adc"] = {{"v_min", ch.adc.v_min}, {"v_max", ch.adc.v_max}, {"bits", ch.adc.bits}};
  chain["dac"] = {{"v_min", ch.dac.conv.v_min}, {"v_max", ch.dac.conv.v_max}, {"bits", ch.dac.conv.bits},
                  {"linear_min", ch.dac.linear_min}, {"linear_max", ch.dac.linear_max}};
  chain["level_shift"] = {{"enabled", ch.shift.enabled}, {"gain", ch.shift.gain}, {"offset", ch.shift.offset}};
  if (!ch.branches.empty()) {
    json b = json::array();
    for (const auto& br : ch.branches) b.push_back({{"resistance", br.resistance}, {"delay", br.delay}});
    chain["branches"] = b;
  }
  if (ch.driver == chain::DriverKind::dc_supply) chain["driver"] = "dc_supply";
  chain["mapping"] = {{"x_max", ch.x_max}, {"v_span", ch.v_span}};
  j["chain"] = chain;

  const auto& d = sc.controller.design();
  json cj;
  cj["type"] = d.structure == control::Structure::feedforward ? "open_loop" : "feedback";
  cj["sample_rate"] = d.sample_rate;
  cj["gain"] = d.gain;
  if (d.structure == control::Structure::feedback) {
    cj["sections"] = json::array();
    for (const auto& s : d.sections) cj["sections"].push_back(section(s));
  }
  cj["delay_samples"] = d.delay_samples;
  if (d.computation_delay != 0.0) cj["computation_delay"] = d.computation_delay;
  json sat = {{"anti_windup", d.saturation.anti_windup}};
  if (d.saturation.min) sat["min"] = *d.saturation.min;
  if (d.saturation.max) sat["max"] = *d.saturation.max;
  cj["saturation"] = sat;
  j["controller"] = cj;
  j["description"] = "C(z) = " + control::printed_form(sc.controller, 6);

  if (const auto* tz = std::get_if<reference::Trapezoid>(&sc.reference)) {
    j["reference"] = {{"type", "trapezoid"}, {"x_start", tz->x_start}, {"x_high", tz->x_high}, {"x_low", tz->x_low},
                      {"t_charge", tz->t_charge}, {"t_lead", tz->t_lead}, {"t_hold", tz->t_hold},
                      {"t_tail", tz->t_tail}};
    json tj = {{"qualification_samples", sc.triggers.qualification_samples}};
    if (sc.triggers.safety) tj["safety"] = trigger(*sc.triggers.safety);
    if (sc.triggers.charge) tj["charge"] = trigger(*sc.triggers.charge);
    if (sc.triggers.release) tj["release"] = trigger(*sc.triggers.release);
    j["triggers"] = tj;
  } else if (const auto* st = std::get_if<reference::Step>(&sc.reference)) {
    j["reference"] = {{"type", "step"}, {"t", st->t}, {"x0", st->x0}, {"x1", st->x1}};
  } else {
    const auto& pw = std::get<reference::Pwl>(sc.reference);
    j["reference"] = {{"type", "pwl"}, {"file", relative_to(pw.file, target_dir)}};
  }
  if (sc.drive) {
    const auto& dv = *sc.drive;
    j["reference"] = {{"type", "drive"}, {"file", relative_to(dv.file, target_dir)},
                      {"at", dv.at == reference::DriveAt::terminals ? "terminals" : "amplifier_output"},
                      {"hold", dv.hold == reference::DriveHold::zoh ? "zoh" : "linear"}};
    j.erase("triggers");
  }

  json dist = json::object();
  if (const auto& b = sc.disturbance.base) {
    json bj = {{"frequency", b->frequency}, {"amplitude_pp", b->amplitude_pp}, {"phase_deg", b->phase_rad * 180.0 / M_PI}};
    if (b->decay > 0.0) bj["decay"] = b->decay;  // 0 = no decay (the default)
    if (b->start_at_release) bj["start"] = "release";
    else bj["start"] = b->start;
    dist["base_vibration"] = bj;
  }
  if (const auto& f = sc.disturbance.force) {
    using K = disturbance::Force::Kind;
    json fj = {{"type", f->kind == K::constant ? "constant" : f->kind == K::step ? "step" : "pwl"},
               {"value", f->value}, {"t", f->t}};
    if (f->kind == K::pwl) fj["file"] = relative_to(f->curve.file, target_dir);
    dist["force"] = fj;
  }
  if (!dist.empty()) j["disturbance"] = dist;
  if (sc.hcb) j["hcb"] = {{"v_dc", sc.hcb->v_dc}, {"l_s", sc.hcb->l_s}, {"i_0", sc.hcb->i_0}};
  j["metrics"] = {{"settling_band", sc.metrics.settling_band}};
  if (sc.linear_plant) j["plant"] = json::parse(sc.linear_plant->config);

  const auto& s = c.sim;
  j["simulation"] = {{"t_end", s.t_end}, {"output_dt", s.output_dt},
                     {"integrator", sim::integrator_name(s.integrator)},
                     {"rtol", s.rtol}, {"atol", s.atol}, {"max_steps", s.max_steps}, {"max_step", s.max_step},
                     {"max_order", s.max_order}, {"initial_step", s.initial_step},
                     {"divergence_factor", s.divergence_factor}};
  const auto& o = c.analysis.loop;
  const auto& rp = c.analysis.report;
  json an = {{"domain", o.domain == lti::Domain::continuous ? "continuous" : "discrete"},
             {"discretize", lti::to_string(o.method)}, {"prewarp", o.prewarp_hz},
             {"chain_dynamics", o.chain_dynamics}, {"delay_samples", o.plant_delay_samples},
             {"f_min", rp.f_min_hz}, {"step_duration", rp.step_duration}};
  if (rp.f_max_hz > 0) an["f_max"] = rp.f_max_hz;  // 0 = automatic
  if (rp.bode_points > 0) an["bode_points"] = rp.bode_points;  // 0 (none) is the default, not a schema value
  if (rp.disk_skew != 0.0) an["disk_skew"] = rp.disk_skew;
  if (rp.root_locus) an["root_locus"] = {{"gain_min", rp.rl_gain_min}, {"gain_max", rp.rl_gain_max}, {"points", rp.rl_points}};
  j["analysis"] = an;
  return j;
}

void write_config(const std::string& path, const Config& c) {
  const std::string dir = std::filesystem::path(path).parent_path().string();
  const json j = config_to_json(c, dir);
  write_atomically(path, [&](std::ostream& o) { o << j.dump(2) << '\n'; });
}

std::string parameter_table(const Config& cfg) {
  std::string s;
  if (cfg.scenario.is_stacks()) {
    std::function<void(const json&, const std::string&)> walk = [&](const json& j, const std::string& at) {
      if (j.is_object()) {
        for (const auto& [k, v] : j.items()) walk(v, at.empty() ? k : at + "." + k);
      } else if (j.is_array()) {
        for (std::size_t i = 0; i < j.size(); ++i) walk(j[i], fmt::format("{}[{}]", at, i));
      } else {
        s += fmt::format("{:<40} {:>14}\n", at, j.is_string() ? j.get<std::string>() : j.dump());
      }
    };
    const json doc = config_to_json(cfg, ".");
    for (const char* section : {"stacks", "simulation", "metrics"})
      if (doc.contains(section)) walk(doc[section], section);
    return s;
  }
  for (const auto& name : config::parameter_names(cfg)) {
    const config::Param p = config::param(cfg, name);
    const double v = p.get(cfg);
    const std::string text = std::isnan(v)            ? std::string("unset")
                             : p.info().unit.empty() ? fmt::format("{:g}", v)
                                                     : units::format(v, p.info().unit);
    s += fmt::format("{:<40} {:>14}{}\n", name, text, p.info().plant ? "   (plant)" : "");
  }
  return s;
}

}  // namespace piezo::io
