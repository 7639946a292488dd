// `piezo-fit FILE...`: read the captures, map their channels, fit, report, write the set.
#include <cstdio>
#include <memory>
#include <new>
#include <string>
#include <vector>

#include <unistd.h>

#include <fmt/format.h>

#include "commands.hpp"
#include "common/lists.hpp"
#include "common/tool.hpp"
#include "identify/identify.hpp"
#include "identify/request.hpp"
#include "io/config_loader.hpp"
#include "io/fit_output.hpp"
#include "io/output_set.hpp"
#include "scope/readers.hpp"
#include "units/quantity.hpp"

namespace piezo::app {

namespace {

struct FitArgs {
  std::vector<std::string> files;
  std::string format = "auto";
  std::string config = io::default_config_path();
  std::vector<std::string> sets;
  std::string input = "CH2", input_at = "amplifier", displacement = "CH3", current = "CH4";
  std::string sensor_gain = "8mV/um", offset = "0V", window, smoothing = "auto";
  bool invert = false;
  std::string free = "C,T,m,k,b";
  std::vector<std::string> fixes, bounds, priors;
  bool allow_gaps = false;
  std::string per_capture, nuisance = "vibration";
  std::string seed = "0";
  std::string out;
  bool plot = false, json = false;
};

bool none(const std::string& s) { return s.empty() || s == "none" || s == "-"; }

identify::ChannelMap channel_map(const FitArgs& a) {
  identify::ChannelMap m;
  m.input = a.input;
  if (a.input_at == "amplifier") m.input_at = reference::DriveAt::amplifier_output;
  else if (a.input_at == "terminals") m.input_at = reference::DriveAt::terminals;
  else throw std::invalid_argument(fmt::format("--input-at '{}': expected amplifier or terminals", a.input_at));
  m.displacement = none(a.displacement) ? std::string() : a.displacement;
  m.current = none(a.current) ? std::string() : a.current;
  try {
    m.sensor_gain = units::parse_as(a.sensor_gain, units::kind("voltage_per_length"));
  } catch (const std::exception& e) {
    throw std::invalid_argument(fmt::format("--sensor-gain '{}': {}", a.sensor_gain, e.what()));
  }
  m.invert = a.invert;
  m.allow_gaps = a.allow_gaps;
  if (a.offset == "auto") m.offset.reset();
  else {
    try {
      m.offset = units::parse_as(a.offset, units::kind("voltage"));
    } catch (const std::exception& e) {
      throw std::invalid_argument(fmt::format("--offset '{}': expected auto or a voltage: {}", a.offset, e.what()));
    }
  }
  if (!a.window.empty()) {
    const auto c = a.window.find(':');
    if (c == std::string::npos) throw std::invalid_argument(fmt::format("--window '{}': expected T0:T1, e.g. -0.1ms:8ms", a.window));
    auto side = [&](const std::string& s) -> std::optional<double> {
      if (s.empty()) return std::nullopt;
      try {
        return units::parse_as(s, units::kind("time"));
      } catch (const std::exception& e) {
        throw std::invalid_argument(fmt::format("--window '{}': '{}': {}", a.window, s, e.what()));
      }
    };
    m.window_start = side(a.window.substr(0, c));
    m.window_end = side(a.window.substr(c + 1));
  }
  if (a.smoothing != "auto") {
    try {
      m.input_smoothing = units::parse_as(a.smoothing, units::kind("time"));
    } catch (const std::exception& e) {
      throw std::invalid_argument(fmt::format("--input-smoothing '{}': expected auto or a time: {}", a.smoothing, e.what()));
    }
  }
  m.validate();
  return m;
}

/// The fit's options from the flags; the fixes are set in `base`.
identify::Options options_of(const FitArgs& a, Config& base) {
  identify::Request q;
  q.free = split_list(a.free);
  q.fixes = a.fixes;
  q.bounds = a.bounds;
  q.priors = a.priors;
  q.per_capture = split_list(a.per_capture);
  q.nuisance = a.nuisance;
  q.seed = a.seed;
  // The library names the values; these are the flags that gave them.
  return under_flags({{"fix", "--fix"}, {"bounds", "--bounds"}, {"prior", "--prior"}, {"nuisance", "--nuisance"},
                      {"seed", "--seed"}, {"free", "--free"}, {"per-capture", "--per-capture"}},
                     [&] { return identify::make_options(base, q); });
}

int run_fit(const FitArgs& a) {
  try {
    if (a.files.empty()) throw std::invalid_argument("no capture file given (piezo-fit FILE... ; see --help)");
    if (a.plot && a.out.empty()) throw std::invalid_argument("--plot needs --out DIR");
    if (a.plot) app::require_gnuplot();  // before any work
    Config base = io::load_config(a.config, a.sets);
    io::require_lumped(base, "piezo-fit");
    const identify::Options opt = options_of(a, base);
    const identify::ChannelMap map = channel_map(a);
    scope::ReadOptions ro;
    ro.format = scope::parse_format(a.format);
    identify::check_distinct_files(a.files);
    const std::vector<scope::Capture> caps = scope::read_captures(a.files, ro);
    std::vector<identify::Measurement> data;
    for (const auto& c : caps)
      data.push_back(under_flags({{"allow_gaps", "--allow-gaps"}}, [&] { return identify::prepare(c, map); }));

    // Every output is checked before the fit starts.
    io::OutputSet outputs(a.out);
    const std::vector<std::string> paths = a.out.empty() ? std::vector<std::string>{}
                                                         : io::add_fit_outputs(outputs, a.out, caps.size(), a.plot);
    identify::Progress progress;
    if (::isatty(2))
      progress = [](long evals, double cost) { std::fprintf(stderr, "\rpiezo-fit: %ld evaluations, cost %.6g   ", evals, cost); };
    const identify::Result r = identify::identify(base, data, opt, progress);
    if (progress) std::fputs("\n", stderr);
    if (!a.out.empty()) io::write_fit_outputs(outputs, a.out, r, base, a.files[0], a.plot);
    if (a.json) {
      std::fputs((io::fit_json(r).dump() + "\n").c_str(), stdout);
    } else {
      std::string s = io::fit_table(r);
      if (!paths.empty()) {
        s += "wrote";
        for (const auto& p : paths) s += " " + p;
        s += "\n";
      }
      std::fputs(s.c_str(), stdout);
    }
    std::fflush(stdout);
    std::fprintf(stderr, "piezo-fit: %ld model evaluations in %.2f s%s\n", r.evaluations, r.seconds,
                 r.problems.empty() ? "" : "; the result is not trustworthy (see the report)");
    return r.problems.empty() ? 0 : 2;
  } catch (const std::bad_alloc&) {
    std::fprintf(stderr, "piezo-fit: out of memory while reading or fitting the captures (nothing was written)\n");
    return 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "piezo-fit: %s\n", e.what());
    return 1;
  }
}

}  // namespace

void add_fit_command(CLI::App& app, int& exit_code) {
  auto a = std::make_shared<FitArgs>();
  app.add_option("files", a->files, "capture files; single-channel files with one time base form one capture, "
                                    "each multi-channel file is a capture (several: a joint fit)");
  app.add_option("--format", a->format, "scope layout: auto, plain, tek, tds, keysight, rigol, lecroy, siglent, semicolon")
      ->capture_default_str();
  app.add_option("--config", a->config, "base scenario: start values, fixed values, sensor bandwidth")->capture_default_str();
  app.add_option("--set", a->sets, "change a base value first, e.g. --set actuator.load=3g");
  app.add_option("--input", a->input, "channel of the drive voltage")->capture_default_str();
  app.add_option("--input-at", a->input_at, "where the input probe sits: amplifier (output, in front of R_damp) or terminals")
      ->capture_default_str();
  app.add_option("--input-smoothing", a->smoothing,
                 "moving average over the drive before it is replayed: auto (one quantisation step period), a time, or 0")
      ->capture_default_str();
  app.add_option("--displacement", a->displacement, "channel of the displacement sensor (none: not measured)")
      ->capture_default_str();
  app.add_option("--sensor-gain", a->sensor_gain, "displacement sensor gain")->capture_default_str();
  app.add_flag("--invert", a->invert, "the sensor reads -gain * x");
  app.add_option("--offset", a->offset, "sensor output at x = 0, or auto (fitted)")->capture_default_str();
  app.add_option("--current", a->current, "channel of the current probe (none: not measured)")->capture_default_str();
  app.add_option("--window", a->window, "fit window T0:T1 (either may be empty); default from 100 us before the falling edge to the end");
  app.add_option("--free", a->free, "actuator parameters to estimate (R C T m k b)")->capture_default_str();
  app.add_option("--fix", a->fixes, "fix a value, e.g. --fix R=1ohm (removed from --free)");
  app.add_option("--bounds", a->bounds, "box of a parameter, e.g. --bounds m=0.1kg:2kg or k=50%:200% (default: start /10 .. *10)");
  app.add_option("--prior", a->priors,
                 "an independent measurement as a Gaussian prior, e.g. --prior k=90N/um\u00b110% (datasheet) or "
                 "--prior C=9.6uF+-2% (LCR meter); R C T m k b, free ones only");
  app.add_flag("--allow-gaps", a->allow_gaps,
               "a capture whose time base has gaps: fit only the contiguous stretch that holds the falling edge");
  app.add_option("--per-capture", a->per_capture, "parameters with one value per capture in a joint fit, e.g. m");
  app.add_option("--nuisance", a->nuisance, "base-vibration term on the displacement: vibration or none")->capture_default_str();
  app.add_option("--seed", a->seed, "shift of the global stage's Sobol points (0: plain)")->capture_default_str();
  app.add_option("--out", a->out, "write fit.json, residuals.csv, fitted.json (and fit.png) here");
  app.add_flag("--plot", a->plot, "draw measured and fitted curves into --out (gnuplot)");
  app.add_flag("--json", a->json, "print the report as one JSON object");
  app.callback([a, &exit_code, &app] {
    if (app.get_subcommands().empty()) exit_code = run_fit(*a);
  });
}

}  // namespace piezo::app
