// `piezo-sim analyze`: linear analysis of a scenario's loop (ch. 4, appendix A).
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <new>
#include <optional>
#include <string>
#include <vector>

#include <fmt/format.h>

#include "commands.hpp"
#include "common/tool.hpp"
#include "io/gnuplot.hpp"
#include "io/analysis_output.hpp"
#include "io/atomic_file.hpp"
#include "io/config_loader.hpp"
#include "analysis/loop_analysis.hpp"
#include "config/schema.hpp"
#include "io/output_set.hpp"
#include "units/quantity.hpp"

namespace piezo::app {

namespace {
namespace fs = std::filesystem;

struct AnalyzeArgs {
  std::string config;
  std::vector<std::string> sets;
  std::string method, prewarp, step_time;
  double disk_skew = NAN;
  bool continuous = false, no_chain = false, json = false, plot = false;
  std::optional<int> delay, points;  // unset: the config's; a given value is range-checked, never ignored
  std::string bode, pz, step, rlocus, out;
};

// Applies the flags on top of the config's "analysis" section.
analysis::AnalysisOptions options_from(const AnalyzeArgs& a, const Config& cfg) {
  analysis::AnalysisOptions o = cfg.analysis;
  if (!a.method.empty()) {
    try {
      o.loop.method = lti::parse_method(a.method);
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument(std::string("--discretize: ") + e.what());
    }
  }
  auto quantity = [](const std::string& flag, const std::string& text, const char* kind) {
    try {
      return units::parse_as(text, units::kind(kind));
    } catch (const std::exception& e) {
      throw std::invalid_argument(fmt::format("{}: {}", flag, e.what()));
    }
  };
  if (!a.prewarp.empty()) o.loop.prewarp_hz = quantity("--prewarp", a.prewarp, "frequency");
  if (!a.step_time.empty()) o.report.step_duration = quantity("--step-time", a.step_time, "time");
  if (!std::isnan(a.disk_skew)) {
    if (!(a.disk_skew >= -1.0 && a.disk_skew <= 1.0)) throw std::invalid_argument("--disk-skew: expected -1 <= skew <= 1");
    o.report.disk_skew = a.disk_skew;
  }
  if (a.continuous) o.loop.domain = lti::Domain::continuous;
  if (a.no_chain) o.loop.chain_dynamics = false;
  // Integer flags are range-checked by the same schema entries as their config keys.
  auto schema_checked = [](const std::string& flag, int v, const char* key) {
    try {
      config::validate_and_normalise(v, config::scenario_schema()["properties"]["analysis"]["properties"][key]);
    } catch (const std::exception& e) {
      throw std::invalid_argument(fmt::format("{}: {}", flag, e.what()));
    }
    return v;
  };
  if (a.delay) o.loop.plant_delay_samples = schema_checked("--delay", *a.delay, "delay_samples");
  if (a.points) schema_checked("--points", *a.points, "bode_points");
  const bool want_bode = !a.bode.empty() || !a.out.empty() || a.plot;
  if (a.points) o.report.bode_points = *a.points;
  else if (want_bode && o.report.bode_points == 0) o.report.bode_points = 1000;
  if (!a.rlocus.empty()) o.report.root_locus = true;
  return o;
}

// A measured plant (plant type frd): margins, disk margin and peaks from the data; what needs a
// model is refused in one line.
/// The JSON on --json, else the table and the files written.
void print_result(bool as_json, const nlohmann::json& j, std::string table, const std::vector<std::string>& wrote) {
  if (as_json) {
    std::fputs((j.dump() + "\n").c_str(), stdout);
    return;
  }
  if (!wrote.empty()) {
    table += "wrote";
    for (const auto& w : wrote) table += " " + w;
    table += "\n";
  }
  std::fputs(table.c_str(), stdout);
}

int analyze_measured(const AnalyzeArgs& a, const Scenario& sc, const analysis::AnalysisOptions& opt) {
  for (const auto& [flag, given] : {std::pair{"--pz", !a.pz.empty()}, std::pair{"--step", !a.step.empty()},
                                    std::pair{"--rlocus", !a.rlocus.empty()}, std::pair{"--plot", a.plot}})
    if (given)
      throw std::runtime_error(fmt::format("{}: {}: a measured frequency response (plant type frd) has no poles, zeros or "
                                           "step response; analyze gives its margins and sensitivity peaks",
                                           a.config, flag));
  analysis::FrdAnalysis r;
  try {
    r = analysis::analyze_frd(sc, opt);
  } catch (const std::exception& e) {
    throw std::runtime_error(fmt::format("{}: {}", a.config, e.what()));
  }
  const std::string bode = !a.bode.empty() ? a.bode : a.out.empty() ? std::string() : (fs::path(a.out) / "bode.csv").string();
  const std::string js = a.out.empty() ? std::string() : (fs::path(a.out) / "analysis.json").string();
  io::OutputSet outputs(a.out);
  for (const auto* p : {&bode, &js})
    if (!p->empty()) outputs.add(*p);
  std::vector<std::string> wrote;
  if (!bode.empty()) {
    io::write_bode_csv(outputs.staging(bode), r);
    wrote.push_back(bode);
  }
  const auto j = io::to_json(r, sc);
  if (!js.empty()) {
    io::write_atomically(outputs.staging(js), [&](std::ostream& o) { o << j.dump(2) << '\n'; });
    wrote.push_back(js);
  }
  outputs.commit();
  print_result(a.json, j, io::analysis_table(r, sc), wrote);
  return r.margins_positive ? 0 : 3;
}

int analyze(const AnalyzeArgs& a) {
  try {
    if (a.plot) app::require_gnuplot();  // before any work
    const Config cfg = io::load_config(a.config, a.sets);
    io::require_lumped(cfg, "piezo-sim analyze (a linearisation of the digital loop)");
    const Scenario& sc = cfg.scenario;
    analysis::AnalysisOptions opt;
    try {
      opt = options_from(a, cfg);
      opt.validate();
    } catch (const std::invalid_argument& e) {
      throw std::runtime_error(fmt::format("{}: {}", a.config, e.what()));
    }
    if (sc.linear_plant && sc.linear_plant->measured()) return analyze_measured(a, sc, opt);
    std::vector<std::string> wrote;
    const std::string out = a.out.empty() && a.plot ? (fs::path("out") / sc.name).string() : a.out;
    auto in_out = [&](const std::string& explicit_path, const char* name) {
      if (!explicit_path.empty()) return explicit_path;
      return out.empty() ? std::string() : (fs::path(out) / name).string();
    };
    const std::string bode = in_out(a.bode, "bode.csv"), pz = in_out(a.pz, "pz.csv"),
                      step = in_out(a.step, "step.csv"), rl = opt.report.root_locus ? in_out(a.rlocus, "root_locus.csv") : std::string(),
                      js = out.empty() ? std::string() : (fs::path(out) / "analysis.json").string();
    // Every output is checked (and its temporary created) before anything is written.
    io::OutputSet outputs(out);
    for (const auto* p : {&bode, &pz, &step, &rl, &js})
      if (!p->empty()) outputs.add(*p);
    analysis::AnalysisResult r;
    try {
      r = analysis::analyze(sc, opt);
    } catch (const std::exception& e) {
      throw std::runtime_error(fmt::format("{}: {}", a.config, e.what()));
    }
    auto write = [&](const std::string& path, void (*writer)(const std::string&, const analysis::AnalysisResult&)) {
      if (path.empty()) return;
      writer(outputs.staging(path), r);
      wrote.push_back(path);
    };
    write(bode, io::write_bode_csv);
    write(pz, io::write_pz_csv);
    write(step, io::write_step_csv);
    write(rl, io::write_root_locus_csv);
    const auto j = io::to_json(r, sc);
    if (!js.empty()) {
      io::write_atomically(outputs.staging(js), [&](std::ostream& o) { o << j.dump(2) << '\n'; });
      wrote.push_back(js);
    }
    outputs.commit();
    if (a.plot) {  // out is set whenever --plot is, so the three CSVs were written above
      io::plot_analysis(out, bode, pz, step, r, sc.name);
      for (const char* png : {"bode.png", "pz.png", "step.png"}) wrote.push_back((fs::path(out) / png).string());
    }
    print_result(a.json, j, io::analysis_table(r, sc), wrote);
    return r.stable ? 0 : 3;
  } catch (const std::bad_alloc&) {
    std::fprintf(stderr, "piezo-sim: out of memory while analysing %s (nothing was written)\n", a.config.c_str());
    return 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "piezo-sim: %s\n", e.what());
    return 1;
  }
}
}  // namespace

void add_analyze_command(CLI::App& app, int& exit_code) {
  auto a = std::make_shared<AnalyzeArgs>();
  auto* cmd = app.add_subcommand("analyze", "linear analysis: G(s), c2d, C(z), all margins, bandwidth, poles, step");
  cmd->footer(
      "Example:\n  piezo-sim analyze configs/dissertation/table4.3-notch.json --out out/notch --rlocus out/notch/rl.csv\n"
      "Exit code 3: the loop is unstable (all outputs are still written).");
  cmd->add_option("config", a->config, "scenario JSON (see configs/schema.json)")->required();
  cmd->add_option("--discretize", a->method, "G(s) -> G_d(z): tustin | zoh | matched (default: config, else tustin)");
  cmd->add_option("--prewarp", a->prewarp, "Tustin prewarp frequency, e.g. 1.68kHz");
  cmd->add_flag("--continuous", a->continuous, "analyse C(s) G(s) in continuous time (C(s): inverse Tustin of C(z))");
  cmd->add_flag("--no-chain", a->no_chain, "leave out the amplifier, sensor and divider poles (eq. 4.2 alone)");
  cmd->add_option("--delay", a->delay, "extra plant delay in samples (beyond the controller's delay_samples)");
  cmd->add_option("--bode", a->bode, "write the frequency responses of G, C, L, T, S to this CSV");
  cmd->add_option("--pz", a->pz, "write poles and zeros to this CSV");
  cmd->add_option("--step", a->step, "write the closed-loop step response to this CSV");
  cmd->add_option("--rlocus", a->rlocus, "write the root locus (closed-loop poles of k C G) to this CSV");
  cmd->add_option("--points", a->points, "Bode grid points (default 1000)");
  cmd->add_option("--disk-skew", a->disk_skew, "skew of the disk margin: 0 balanced, -1 T-based, +1 S-based (default: config, else 0)");
  cmd->add_option("--step-time", a->step_time, "step response window, e.g. 20ms (default: config, else 10ms)");
  cmd->add_option("--out", a->out, "folder for analysis.json, bode.csv, pz.csv, step.csv (and plots)");
  cmd->add_option("--set", a->sets, "override a config value, e.g. --set actuator.m=1.2kg");
  cmd->add_flag("--json", a->json, "print the result as one JSON object");
  cmd->add_flag("--plot", a->plot, "draw bode.png, pz.png and step.png (gnuplot) into --out (default out/<name>)");
  cmd->callback([a, &exit_code] { exit_code = analyze(*a); });
}

}  // namespace piezo::app
