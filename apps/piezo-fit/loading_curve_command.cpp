// `piezo-fit loading-curve FILE`: T_em = (dx/dV) k near the top of a slow-ramp loading curve.
#include <cstdio>
#include <filesystem>
#include <memory>
#include <string>

#include <fmt/format.h>

#include "commands.hpp"
#include "common/tool.hpp"
#include "fit/loading_curve.hpp"
#include "identify/loading_curve.hpp"
#include "io/atomic_file.hpp"
#include "io/config_loader.hpp"
#include "io/config_writer.hpp"
#include "io/fit_output.hpp"
#include "io/output_set.hpp"
#include "scope/readers.hpp"
#include "units/quantity.hpp"

namespace piezo::app {

namespace {

struct CurveArgs {
  std::vector<std::string> files;
  std::string format = "auto", input = "CH2", displacement = "CH3", sensor_gain = "8mV/um", offset = "0V";
  std::string stiffness = "90N/um", stiffness_se = "0N/um", top = "10%";
  std::string hysteresis, config = io::default_config_path(), out;
  bool invert = false, json = false;
};

/// "maxwell:N" -> N (1..16); throws naming the option.
int parse_hysteresis(const std::string& s) {
  const std::string pre = "maxwell:";
  if (s.rfind(pre, 0) == 0) {
    const std::string n = s.substr(pre.size());
    if (!n.empty() && n.size() <= 2 && n.find_first_not_of("0123456789") == std::string::npos) {
      const int v = std::stoi(n);
      if (v >= 1 && v <= 16) return v;
    }
  }
  throw std::invalid_argument(fmt::format("--hysteresis '{}': expected maxwell:N with N = 1 to 16 elements", s));
}

nlohmann::json hysteresis_json(const fit::HysteresisFitResult& h) {
  nlohmann::json el = nlohmann::json::array();
  for (std::size_t i = 0; i < h.elements.size(); ++i)
    el.push_back({{"k", h.elements[i].k}, {"k_stderr", h.k_std_error[i]}, {"v_break", h.elements[i].v_break},
                  {"v_break_stderr", h.v_break_std_error[i]}, {"unit_k", "V/C"}, {"unit_v_break", "V"}});
  return {{"model", "maxwell"}, {"elements", el}, {"loop_width_m", h.loop_width_m}, {"loop_width_pct", h.loop_width_pct},
          {"measured_loop_width_m", h.measured_loop_width_m}, {"residual_rms_m", h.residual_rms},
          {"termination", solvers::termination_name(h.termination)}, {"evaluations", h.evaluations}, {"warnings", h.warnings}};
}

/// The MRC fit (--hysteresis): T_em and the elements together; --out writes fitted.json (the
/// --config scenario with actuator.T, k and hysteresis) and fit.json.
int run_hysteresis(const CurveArgs& a, const std::vector<double>& v, const std::vector<double>& x, double k,
                   const std::string& file) {
  const int n = parse_hysteresis(a.hysteresis);
  Config base = io::load_config(a.config);
  namespace fs = std::filesystem;
  io::OutputSet outputs(a.out);
  outputs.set_owner("piezo-fit loading-curve");
  std::string fitted_path, fit_path;
  if (!a.out.empty()) {
    fitted_path = (fs::path(a.out) / "fitted.json").string();
    fit_path = (fs::path(a.out) / "fit.json").string();
    outputs.add(fitted_path);
    outputs.add(fit_path);
  }
  fit::HysteresisFitOptions ho;
  ho.elements = n;
  ho.capacitance = base.scenario.actuator.C;
  ho.stroke = base.scenario.actuator.stroke;
  fit::HysteresisFitResult h;
  try {
    h = fit::loading_curve_hysteresis(v, x, k, ho);
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(fmt::format("{}: {}", file, e.what()));
  }
  const nlohmann::json j = {{"T_em", {{"value", h.T_em}, {"stderr", h.T_em_std_error}, {"unit", "N/V"}}},
                            {"method", fmt::format("joint fit of T_em and {} MRC elements (quasi-static loop)", n)},
                            {"k", k}, {"C", ho.capacitance}, {"points", h.points}, {"hysteresis", hysteresis_json(h)}};
  if (!a.out.empty()) {
    Config fc = base;
    auto& p = fc.scenario.actuator;
    p.T = h.T_em;
    p.k = k;
    p.hysteresis = model::Hysteresis::maxwell;
    p.elements = h.elements;
    p.history = model::HysteresisHistory::virgin;
    fc.scenario.name = fs::path(file).stem().string() + "-fitted";
    io::write_config(outputs.staging(fitted_path), fc);
    io::write_atomically(outputs.staging(fit_path), [&](std::ostream& o) { o << j.dump(2) << '\n'; });
    outputs.commit();
  }
  if (a.json) {
    std::fputs((j.dump() + "\n").c_str(), stdout);
    return 0;
  }
  std::string s = fmt::format("T_em = {} +- {} (joint fit with {} MRC elements, {} points, residual {} rms)\n",
                              units::format(h.T_em, "N/V"), units::format(h.T_em_std_error, "N/V"), n, h.points,
                              units::format(h.residual_rms, "m"));
  for (std::size_t i = 0; i < h.elements.size(); ++i)
    s += fmt::format("  element {}: k = {:.5g} +- {:.3g} V/C, v_break = {} +- {}\n", i + 1, h.elements[i].k,
                     h.k_std_error[i], units::format(h.elements[i].v_break, "V"), units::format(h.v_break_std_error[i], "V"));
  s += fmt::format("loop width {} ({:.2f} % of the {} stroke; read from the data: {})\n", units::format(h.loop_width_m, "m"),
                   h.loop_width_pct, units::format(ho.stroke, "m"), units::format(h.measured_loop_width_m, "m"));
  for (const auto& w : h.warnings) s += "warning: " + w + "\n";
  if (!a.out.empty()) s += fmt::format("wrote {} {}\n", fitted_path, fit_path);
  std::fputs(s.c_str(), stdout);
  return 0;
}

int run_curve(const CurveArgs& a) {
  try {
    auto q = [](const std::string& opt, const std::string& s, const char* kind) {
      try {
        return units::parse_as(s, units::kind(kind));
      } catch (const std::exception& e) {
        throw std::invalid_argument(fmt::format("{} '{}': {}", opt, s, e.what()));
      }
    };
    identify::LoadingCurveSetup setup;
    setup.input = a.input;
    setup.displacement = a.displacement;
    setup.sensor_gain = q("--sensor-gain", a.sensor_gain, "voltage_per_length");
    setup.offset = q("--offset", a.offset, "voltage");
    setup.invert = a.invert;
    setup.fit.stiffness_std_error = q("--k-stderr", a.stiffness_se, "stiffness");
    setup.fit.top_fraction = q("--top", a.top, "dimensionless");
    setup.stiffness = q("--k", a.stiffness, "stiffness");
    // The library names the values; these are the flags (with the text) that gave them.
    const std::vector<std::pair<std::string, std::string>> flags{
        {"k standard error", fmt::format("--k-stderr '{}'", a.stiffness_se)},
        {"k", fmt::format("--k '{}'", a.stiffness)},
        {"sensor gain", fmt::format("--sensor-gain '{}'", a.sensor_gain)}};
    under_flags(flags, [&] { setup.validate(); });  // before anything is read
    scope::ReadOptions ro;
    ro.format = scope::parse_format(a.format);
    const auto caps = scope::read_captures(a.files, ro);
    if (caps.size() != 1)
      throw std::invalid_argument(fmt::format("{}: expected one capture (one multi-channel file or the per-channel files "
                                              "of one capture), got {}", a.files.front(), caps.size()));
    if (!a.hysteresis.empty()) {
      const identify::LoadingCurveData d = identify::loading_curve_data(caps.front(), setup);
      return run_hysteresis(a, d.v, d.x, setup.stiffness, d.file);
    }
    if (!a.out.empty()) throw std::invalid_argument("--out: written with --hysteresis only (the slope fit prints its result)");
    const fit::LoadingCurveResult r = identify::loading_curve(caps.front(), setup);
    std::fputs(a.json ? (io::loading_curve_json(r).dump() + "\n").c_str() : io::loading_curve_text(r, setup.stiffness).c_str(),
               stdout);
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "piezo-fit loading-curve: %s\n", e.what());
    return 1;
  }
}

}  // namespace

void add_loading_curve_command(CLI::App& app, int& exit_code) {
  auto a = std::make_shared<CurveArgs>();
  auto* cmd = app.add_subcommand("loading-curve", "T_em = (dx/dV) k from a slow-ramp capture (ch. 3.4.2, Table 3.1)");
  cmd->add_option("files", a->files, "capture file(s) of one slow ramp")->required();
  cmd->add_option("--format", a->format, "scope layout (see piezo-fit --help)")->capture_default_str();
  cmd->add_option("--input", a->input, "channel of the drive voltage")->capture_default_str();
  cmd->add_option("--displacement", a->displacement, "channel of the displacement sensor")->capture_default_str();
  cmd->add_option("--sensor-gain", a->sensor_gain, "displacement sensor gain")->capture_default_str();
  cmd->add_flag("--invert", a->invert, "the sensor reads -gain * x");
  cmd->add_option("--offset", a->offset, "sensor output at x = 0")->capture_default_str();
  cmd->add_option("--k", a->stiffness, "actuator stiffness k")->capture_default_str();
  cmd->add_option("--k-stderr", a->stiffness_se, "standard error of k, propagated into T_em")->capture_default_str();
  cmd->add_option("--top", a->top, "fit window: the top part of the voltage span")->capture_default_str();
  cmd->add_flag("--json", a->json, "print the result as JSON");
  cmd->add_option("--hysteresis", a->hysteresis,
                  "maxwell:N: fit T_em and N Maxwell-slip (MRC) elements together to the 0 -> V_max -> 0 loop");
  cmd->add_option("--config", a->config, "base scenario for --hysteresis (C, stroke; fitted.json)")->capture_default_str();
  cmd->add_option("--out", a->out, "with --hysteresis: write fitted.json and fit.json here");
  cmd->footer(
      "Examples:\n  piezo-fit loading-curve ramp.csv --input CH2 --displacement CH3 --sensor-gain 8mV/um --k 90N/um\n"
      "  piezo-fit loading-curve loop.csv --input CH1 --displacement CH2 --hysteresis maxwell:4 --out fit/");
  cmd->callback([a, &exit_code] { exit_code = run_curve(*a); });
}

}  // namespace piezo::app
