// `piezo-sim run`: load a scenario, simulate, write trace.csv + metrics.json, print metrics.
#include <algorithm>
#include <stdexcept>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <memory>
#include <new>
#include <optional>
#include <string>
#include <vector>

#include <fmt/format.h>

#include "commands.hpp"
#include "common/tool.hpp"
#include "codegen/compare.hpp"
#include "io/gnuplot.hpp"
#include "io/atomic_file.hpp"
#include "io/c_output.hpp"
#include "io/config_loader.hpp"
#include "io/output_set.hpp"
#include "io/sim_output.hpp"
#include "config/stack_options.hpp"
#include "io/stack_output.hpp"
#include "io/scope_export.hpp"
#include "sim/compiled_controller.hpp"
#include "sim/simulator.hpp"
#include "units/quantity.hpp"

namespace piezo::app {

namespace {
struct RunArgs {
  std::string config;
  std::string out = "out";
  std::vector<std::string> sets;
  bool json = false;
  bool plot = false;
  std::string scope_export;  ///< layout name; empty: no scope export
  std::string scope_window;  ///< T0:T1 relative to the trigger (start of the last move); empty: the whole run
  double scope_noise = 0.5;  ///< [LSB rms]
  std::uint64_t scope_seed = 1;
  std::vector<std::string> scope_vdiv;  ///< CHn=VALUE (V/div or A/div)
  std::string controller_c;  ///< folder of C code to run in place of the library controller
  bool compare = false;      ///< run the library controller beside it and compare
  double compare_tol = 1e-4; ///< allowed x difference as a fraction of the stroke
};

/// Exit code of --compare when the C and the library controller differ.
constexpr int kDiffer = 4;

/// The one shape of a run for both models: the outputs are checked (temporaries created) before
/// the simulation, trace.csv and metrics.json are committed together, then the table or JSON,
/// the plots, and exit 2 when the run stopped early.
template <class Simulate, class WriteTrace, class Table, class Plot, class Ok, class Extra>
int run_and_write(const RunArgs& a, const Config& cfg, Simulate simulate, WriteTrace write_trace, Table table, Plot plot,
                  Ok ok, const std::vector<std::string>& extra_names, Extra extra,
                  const std::function<void(nlohmann::json&)>& annotate = {}) {
  if (a.plot) app::require_gnuplot();  // before any work: a run that cannot draw writes nothing
  const std::string trace = (std::filesystem::path(a.out) / "trace.csv").string();
  const std::string metrics = (std::filesystem::path(a.out) / "metrics.json").string();
  io::OutputSet outputs(a.out);
  outputs.add(trace);
  outputs.add(metrics);
  for (const auto& n : extra_names) outputs.add((std::filesystem::path(a.out) / n).string());
  decltype(simulate()) r;
  try {
    r = simulate();
  } catch (const std::bad_alloc&) {
    throw;  // "out of memory while ..." in run()
  } catch (const std::exception& e) {
    throw std::runtime_error(fmt::format("{}: {}", a.config, e.what()));
  }
  auto j = io::to_json(r, cfg);
  if (annotate) annotate(j);
  std::string note;
  const std::vector<scope::ExportFile> files = extra(r, note);
  write_trace(outputs.staging(trace), r);
  io::write_atomically(outputs.staging(metrics), [&](std::ostream& o) { o << j.dump(2) << '\n'; });
  for (const auto& f : files)
    io::write_atomically(outputs.staging((std::filesystem::path(a.out) / f.name).string()), [&](std::ostream& o) { o << f.content; });
  outputs.commit();
  if (a.json) {
    std::fputs((j.dump() + "\n").c_str(), stdout);
  } else {
    std::string wrote = fmt::format("wrote {}/trace.csv, {}/metrics.json", a.out, a.out);
    for (const auto& f : files) wrote += fmt::format(", {}/{}", a.out, f.name);
    std::fputs((table(r) + (note.empty() ? "" : note + "\n") + wrote + "\n").c_str(), stdout);
  }
  if (a.plot) {
    const std::string drawn = plot(trace, r);
    if (!a.json) std::printf("wrote %s\n", drawn.c_str());
  }
  if (!ok(r)) {
    std::fprintf(stderr, "piezo-sim: %s: %s\n", a.config.c_str(), r.message.c_str());
    return 2;
  }
  return 0;
}

std::string in_out(const RunArgs& a, const char* file) { return (std::filesystem::path(a.out) / file).string(); }

/// The scope export's options from the --scope-* flags (a lumped run only).
io::ScopeExportOptions scope_options(const RunArgs& a, const Scenario& sc) {
  io::ScopeExportOptions exp;
  try {
    exp.format = scope::parse_format(a.scope_export);
  } catch (const std::exception& e) {
    throw std::invalid_argument(fmt::format("--scope-export: {}", e.what()));
  }
  if (exp.format == scope::Format::automatic)
    throw std::invalid_argument("--scope-export: expected a layout (plain, semicolon, tek, tds, keysight, rigol, lecroy, siglent), not auto");
  if (sc.is_stacks()) throw std::invalid_argument(fmt::format("--scope-export: {} is a multi-stack scenario; the export records a lumped run", a.config));
  if (!a.scope_window.empty()) {
    const auto c = a.scope_window.find(':');
    if (c == std::string::npos)
      throw std::invalid_argument(fmt::format("--scope-window '{}': expected T0:T1 relative to the trigger, e.g. -0.2ms:4ms", a.scope_window));
    auto side = [&](const std::string& x) -> std::optional<double> {
      if (x.empty()) return std::nullopt;
      try {
        return units::parse_as(x, units::kind("time"));
      } catch (const std::exception& e) {
        throw std::invalid_argument(fmt::format("--scope-window '{}': '{}': {}", a.scope_window, x, e.what()));
      }
    };
    exp.t0 = side(a.scope_window.substr(0, c));
    exp.t1 = side(a.scope_window.substr(c + 1));
    if (exp.t0 && exp.t1 && !(*exp.t0 < *exp.t1))
      throw std::invalid_argument(fmt::format("--scope-window '{}': the start is not before the end", a.scope_window));
  }
  exp.settings.noise_lsb = a.scope_noise;
  exp.settings.seed = a.scope_seed;
  for (const auto& v : a.scope_vdiv) {
    const auto eq = v.find('=');
    const int n = eq == std::string::npos ? 0 : scope::channel_number(v.substr(0, eq));
    if (n < 1 || n > 4)
      throw std::invalid_argument(fmt::format("--scope-per-div '{}': expected CHn=VALUE with n in 1..4, e.g. CH2=20V", v));
    try {
      exp.settings.per_division[n] = units::parse_as(v.substr(eq + 1), units::kind(n == 4 ? "current" : "voltage"));
    } catch (const std::exception& e) {
      throw std::invalid_argument(fmt::format("--scope-per-div '{}': {}", v, e.what()));
    }
  }
  exp.settings.validate();
  if (!sc.name.empty()) exp.name = sc.name;
  exp.with_ch1 = !sc.drive.has_value();
  return exp;
}

/// A multi-stack scenario (ch. 7.4): the stress-wave model instead of the digital loop.
int run_stacks(const RunArgs& a, const Config& cfg) {
  const Scenario& sc = cfg.scenario;
  if (!a.controller_c.empty())
    throw std::invalid_argument("--controller-c: a multi-stack scenario (stacks) has no digital loop to run it in");
  if (a.compare) throw std::invalid_argument("--compare: needs --controller-c DIR and a lumped scenario");
  // The work is estimated before the run (and refused past stacks::kMaxWork); a long one says so.
  const auto so = config::stack_options(cfg);
  const model::StackActuator& st = sc.stack_actuator();
  try {
    stacks::validate(st, so);
  } catch (const std::invalid_argument& e) {
    throw std::runtime_error(fmt::format("{}: {}", a.config, e.what()));
  }
  if (const double w = stacks::work_estimate(st, so); w > 1e8)
    std::fprintf(stderr, "piezo-sim: %s: about %.2g state-steps of work (%d states): a long run\n", a.config.c_str(), w,
                 st.states());
  return run_and_write(
      a, cfg, [&] { return stacks::simulate(st, so); },
      [](const std::string& f, const stacks::StackResult& r) { io::write_stack_trace_csv(f, r.trace); },
      [&](const stacks::StackResult& r) { return io::stack_table(r, sc); },
      [&](const std::string& trace, const stacks::StackResult&) {
        const std::string png = in_out(a, "stacks.png");
        io::plot_stacks(trace, png, sc.name, st.count);
        return png;
      },
      [](const stacks::StackResult& r) { return r.usable(); }, {},
      [](const stacks::StackResult&, std::string&) { return std::vector<scope::ExportFile>{}; });
}

/// The lumped model in its digital loop, with the library or a compiled C controller (and the
/// comparison of the two), and the scope export when `exp` is given.
int run_lumped(const RunArgs& a, const Config& cfg, const std::optional<io::ScopeExportOptions>& exp) {
  const Scenario& sc = cfg.scenario;
  if (a.compare && a.controller_c.empty()) throw std::invalid_argument("--compare: needs --controller-c DIR");
  if (!(a.compare_tol > 0.0) || !(a.compare_tol < 1.0))
    throw std::invalid_argument(fmt::format("--compare-tol: expected a fraction of the stroke in (0, 1), got {:g}", a.compare_tol));
  // The compiled controller is built (compiled, loaded, checked) before any output exists.
  std::unique_ptr<sim::CompiledController> cc;
  if (!a.controller_c.empty()) {
    if (sc.drive) throw std::invalid_argument("--controller-c: the scenario is a drive (reference.type drive): no controller runs");
    try {
      cc = std::make_unique<sim::CompiledController>(a.controller_c, sc.chain);
    } catch (const std::runtime_error& e) {  // the library names the C controller, the tool its flag
      throw std::runtime_error(flag_message("--controller-c", "C controller", e.what()));
    }
  }
  std::optional<codegen::Comparison> cmp;
  const int rc = run_and_write(
      a, cfg,
      [&] {
        if (!cc) return sim::simulate(sc, cfg.sim);
        if (a.compare) {
          cmp = codegen::compare(sc, cfg.sim, *cc, a.compare_tol);
          return cmp->c;
        }
        sim::SimResult r;
        sim::simulate(sc, cfg.sim, *cc, r);
        return r;
      },
      [](const std::string& f, const sim::SimResult& r) { io::write_trace_csv(f, r.trace); },
      [&](const sim::SimResult& r) {
        std::string t = io::metrics_table(r, sc);
        if (cc) t += fmt::format("controller: compiled C from {} (source hash {}, {})\n", a.controller_c,
                                 cc->info().source_hash, cc->info().compiler_version);
        if (cmp) t += codegen::comparison_text(*cmp);
        return t;
      },
      [&](const std::string& trace, const sim::SimResult& r) {
        const std::string png = in_out(a, "travel.png"), vi = in_out(a, "vi.png");
        const double z0 = r.moves.empty() ? 0.0 : r.moves.back().t_start - 0.2e-3;
        const double z1 = std::min(r.t_end_reached, z0 + 2.2e-3);
        io::plot_travel(trace, png, sc.name, std::max(0.0, z0), z1 > z0 ? z1 : r.t_end_reached, sc.chain.amp.gain);
        io::plot_vi(trace, vi, sc.name, sc.chain.amp, std::max(0.0, z0));
        return png + ", " + vi;
      },
      [](const sim::SimResult& r) { return r.status == sim::Status::ok; },
      exp ? exp->file_names() : std::vector<std::string>{},
      [&](const sim::SimResult& r, std::string& note) {
        if (!exp) return std::vector<scope::ExportFile>{};
        return under_flag("--scope-window", "scope window", [&] { return io::scope_export(r, *exp, note); });
      },
      [&](nlohmann::json& j) {
        j["controller"] = cc ? io::to_json(cc->info()) : nlohmann::json{{"implementation", "library"}};
        if (cmp) j["compare"] = io::to_json(*cmp);
      });
  if (rc == 0 && cmp && cmp->differ) {
    std::fprintf(stderr, "piezo-sim: %s: --compare: the C and the library controller differ: %s\n", a.config.c_str(),
                 cmp->reason.c_str());
    return kDiffer;
  }
  return rc;
}

// A linear plant runs without a chain (and a measured one not at all): the flags that need the
// physical chain are refused before any work.
void require_chain_for_flags(const RunArgs& a, const Config& cfg) {
  io::require_model(cfg, "piezo-sim run");
  const auto& lp = cfg.scenario.linear_plant;
  if (lp && (!a.controller_c.empty() || !a.scope_export.empty()))
    throw std::invalid_argument(fmt::format("{}: a linear plant (plant.type {}) runs the library controller without a "
                                            "chain: --controller-c, --compare and --scope-export need the physical one",
                                            a.config, lp->type));
}

int run(const RunArgs& a) {
  try {
    if (a.out.empty()) throw std::invalid_argument("--out: expected a folder name");
    const Config cfg = io::load_config(a.config, a.sets);
    require_chain_for_flags(a, cfg);
    std::optional<io::ScopeExportOptions> exp;
    if (!a.scope_export.empty()) exp = scope_options(a, cfg.scenario);
    return cfg.scenario.is_stacks() ? run_stacks(a, cfg) : run_lumped(a, cfg, exp);
  } catch (const std::bad_alloc&) {
    std::fprintf(stderr, "piezo-sim: out of memory while running %s (nothing was written)\n", a.config.c_str());
    return 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "piezo-sim: %s\n", e.what());
    return 1;
  }
}
}  // namespace

void add_run_command(CLI::App& app, int& exit_code) {
  auto args = std::make_shared<RunArgs>();
  auto* cmd = app.add_subcommand("run", "simulate a scenario: CVODE plant + 50 kHz ZOH controller");
  cmd->footer(
      "Example:\n  piezo-sim run configs/default.json --out out/default --set reference.t_tail=140us\n"
      "  piezo-sim run data/scope/ppa40l-example.json --out out/example --scope-export keysight --scope-window -0.3ms:4ms\n"
      "  piezo-sim export-c configs/dissertation/ch5-case2-notch.json --out out/mcu\n"
      "  piezo-sim run configs/dissertation/ch5-case2-notch.json --controller-c out/mcu --compare --out out/cil\n"
      "Writes trace.csv, metrics.json and manifest.json (written last) into --out.\n"
      "Exit codes: 0 ok, 1 bad input, 2 the run stopped early, 4 --compare: the C and the library differ.");
  cmd->add_option("config", args->config, "scenario JSON (see configs/schema.json)")->required();
  cmd->add_option("--out", args->out, "output folder for trace.csv and metrics.json")->capture_default_str();
  cmd->add_option("--set", args->sets, "override a config value, e.g. --set reference.t_tail=140us");
  cmd->add_flag("--json", args->json, "print the result as one JSON object");
  cmd->add_flag("--plot", args->plot, "draw the travel curve to travel.png and the V-I operating point to vi.png (gnuplot)");
  cmd->add_option("--scope-export", args->scope_export,
                  "also write the run as a scope records it (CH1 amplifier input (not for a driven run), CH2 amplifier "
                  "output, CH3 sensor, CH4 current; 8-bit): plain, semicolon, tek, tds, keysight, rigol, lecroy or siglent");
  cmd->add_option("--scope-window", args->scope_window,
                  "scope record T0:T1 relative to the trigger (the start of the last move), e.g. -0.2ms:4ms; default the whole run");
  cmd->add_option("--scope-noise", args->scope_noise, "scope front-end noise before the 8-bit rounding [LSB rms]")->capture_default_str();
  cmd->add_option("--scope-seed", args->scope_seed, "seed of the scope noise")->capture_default_str();
  cmd->add_option("--scope-per-div", args->scope_vdiv,
                  "vertical scale of a channel, e.g. --scope-per-div CH2=20V (default: the smallest 1-2-5 value that shows "
                  "the channel within 8 divisions)");
  cmd->add_option("--controller-c", args->controller_c,
                  "compile DIR/*.c ($CC or cc) and run its piezo_isr_step() in place of the library controller "
                  "(executes that code, by design; see docs/isr.md)");
  cmd->add_flag("--compare", args->compare,
                "with --controller-c: run the library controller beside it; exit 4 when x differs by more than "
                "--compare-tol");
  cmd->add_option("--compare-tol", args->compare_tol, "allowed x difference as a fraction of the stroke")
      ->capture_default_str();
  cmd->callback([args, &exit_code] { exit_code = run(*args); });
}

}  // namespace piezo::app
