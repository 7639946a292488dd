// piezo-tune: tune PI + notch / lead / lag to a switching-motion spec, optionally robust over a
// box of plant parameters, verify it in the co-simulation and hand over coefficients and C code.
#include <chrono>
#include <cstdint>
#include <optional>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include <unistd.h>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include "common/tool.hpp"
#include "codegen/isr_code.hpp"
#include "io/c_output.hpp"
#include "io/config_loader.hpp"
#include "io/config_writer.hpp"
#include "io/atomic_file.hpp"
#include "io/gnuplot.hpp"
#include "io/output_set.hpp"
#include "io/tune_output.hpp"
#include "tune/tune.hpp"

namespace {

/// Exit code when the spec cannot be met (the best compromise is still reported and written).
constexpr int kInfeasible = 4;

struct Args {
  std::string config = piezo::io::default_config_path();
  std::vector<std::string> sets, targets, robust;
  std::string min_gm, min_pm, min_bw, max_peak_s, min_disk_alpha;
  std::string objective = "settling", response = "step", filter = "auto", verdict = "cosim";
  std::string seed = "1";
  std::optional<int> interior, global_evals, local_evals, cosim_evals, threads;
  std::string out = "out/tune", emit_c, c_format = "float";
  bool plot = false, json = false, no_verify = false;
};

/// A seed in [0, 2^64): digits only (no sign, no exponent), checked for overflow.
std::uint64_t parse_seed(const std::string& text) {
  const std::string err = "--seed '" + text + "': expected an integer in [0, 2^64)";
  if (text.empty() || text.size() > 20) throw std::invalid_argument(err);
  std::uint64_t v = 0;
  for (char c : text) {
    if (c < '0' || c > '9') throw std::invalid_argument(err);
    const std::uint64_t d = static_cast<std::uint64_t>(c - '0');
    if (v > (UINT64_MAX - d) / 10) throw std::invalid_argument(err);
    v = v * 10 + d;
  }
  return v;
}

/// A count option: absent, or an integer >= lo (the library checks the upper bounds).
void take_count(const std::optional<int>& v, const char* flag, int lo, int& into) {
  if (!v) return;
  if (*v < lo) throw std::invalid_argument(fmt::format("{} {}: expected an integer >= {}", flag, *v, lo));
  into = *v;
}

/// A --min-* / --max-* flag: the limit of q, named (in its message and its text) by the flag.
void add_limit(piezo::tune::Spec& spec, piezo::tune::Quantity q, const std::string& flag, const std::string& value) {
  using namespace piezo;
  if (value.empty()) return;
  tune::Target t = app::under_flag(flag, tune::to_string(q) + " limit", [&] { return tune::limit_target(q, value); });
  t.text = flag + " " + value;
  spec.targets.push_back(t);
}

piezo::tune::Spec spec_of(const Args& a) {
  using namespace piezo;
  // The spec first: malformed targets are refused before anything is read or computed.
  tune::Spec spec;
  for (const auto& t : a.targets) spec.targets.push_back(tune::parse_target(t));
  add_limit(spec, tune::Quantity::gm, "--min-gm", a.min_gm);
  add_limit(spec, tune::Quantity::pm, "--min-pm", a.min_pm);
  add_limit(spec, tune::Quantity::bandwidth, "--min-bandwidth", a.min_bw);
  add_limit(spec, tune::Quantity::peak_s, "--max-peak-s", a.max_peak_s);
  add_limit(spec, tune::Quantity::disk_alpha, "--min-disk-alpha", a.min_disk_alpha);
  try {
    spec.objective = tune::parse_quantity(a.objective);
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(fmt::format("--objective: {}", e.what()));
  }
  spec.response = app::under_flag("--response", "response", [&] { return tune::parse_response(a.response); });
  app::under_flag("--objective", "objective", [&] { spec.validate(); });
  return spec;
}

piezo::tune::Options options_of(const Args& a, const piezo::Config& cfg) {
  using namespace piezo;
  tune::Options opt;
  try {
    opt.families = tune::parse_families(a.filter);
    opt.verdict = tune::parse_verdict(a.verdict);
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(fmt::format("--{}", e.what()));
  }
  opt.seed = parse_seed(a.seed);
  opt.verify = !a.no_verify;
  take_count(a.interior, "--interior", 0, opt.interior_samples);
  take_count(a.global_evals, "--global-evaluations", 0, opt.global_evaluations);
  take_count(a.local_evals, "--local-evaluations", 0, opt.local_evaluations);
  take_count(a.cosim_evals, "--cosim-evaluations", 0, opt.cosim_evaluations);
  take_count(a.threads, "--threads", 0, opt.threads);
  for (const auto& r : a.robust) {
    try {
      opt.robust.push_back(tune::parse_robust(r, cfg));
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument(fmt::format("--robust: {}", e.what()));
    }
  }
  try {
    opt.validate();
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(fmt::format("options: {}", e.what()));
  }
  return opt;
}

int run(const Args& a) {
  using namespace piezo;
  try {
    const tune::Spec spec = spec_of(a);
    if (a.plot && a.out.empty()) throw std::invalid_argument("--plot: draws into the --out folder; give --out DIR");
    if (a.plot) app::require_gnuplot();  // before any work
    const Config cfg = io::load_config(a.config, a.sets);
    io::require_lumped(cfg, "piezo-tune");
    io::require_model(cfg, "piezo-tune");
    tune::Options opt = options_of(a, cfg);
    tune::fit_to_plant(opt, cfg);  // a tf / zpk / ss / expr plant: the verdict is the linear loop

    // Every output is checked (and its temporary created) before the work starts.
    namespace fs = std::filesystem;
    io::OutputSet outs(a.out);
    if (!a.out.empty()) io::add_tune_outputs(outs, a.out);
    const codegen::CFormat cf = app::under_flag("--c-format", "C format", [&] { return codegen::parse_format(a.c_format); });
    io::CodeOutput code(a.emit_c, cf, &cfg.scenario);
    if (!a.json) std::fputs(io::tune_spec_echo(spec, opt).c_str(), stdout);
    std::fflush(stdout);

    if (::isatty(2)) {
      opt.progress = [&](std::size_t fam, std::size_t done, std::size_t budget) {
        std::fprintf(stderr, "\r%s: %zu/%zu candidates   ", tune::to_string(opt.families[fam]).c_str(), done, budget);
      };
    }
    const auto t0 = std::chrono::steady_clock::now();
    const tune::Result res = tune::tune(cfg, spec, opt);
    const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (::isatty(2)) std::fputs("\r\033[K", stderr);

    if (!a.out.empty()) {
      io::write_tune_outputs(outs, a.out, cfg, opt, res);
      outs.commit();
      if (a.plot) io::write_tune_plots(a.out, res);
    }
    // The ISR of the winner, compiled and compared with the library controller in the loop.
    const Config tc = tune::tuned_config(cfg, res.winner);
    const io::EmitReport emitted = io::emit_c_and_compare(code, tc);

    if (a.json) {
      nlohmann::json j = io::tune_report_json(cfg, opt, res);
      j["seconds"] = secs;
      if (!a.emit_c.empty()) j["emit_c"] = emitted.json;
      std::fputs((j.dump() + "\n").c_str(), stdout);
    } else {
      std::string s = io::tune_summary_text(opt, res);
      if (!a.out.empty()) s += fmt::format("wrote {}/tuned.json, tune.json, coefficients.txt{}\n", a.out, a.plot ? ", step.png, bode.png" : "");
      s += emitted.text;
      std::fputs(s.c_str(), stdout);
    }
    std::fflush(stdout);
    std::fprintf(stderr, "piezo-tune: %zu loop evaluations and %zu co-simulations in %.2f s\n", res.evaluations,
                 res.cosim_runs, secs);
    if (!res.families.front().feasible) {  // the winner misses a target: the compromise
      std::fprintf(stderr, "piezo-tune: %s\n", res.statement.c_str());
      return kInfeasible;
    }
    return 0;
  } catch (const std::bad_alloc&) {
    std::fprintf(stderr, "piezo-tune: out of memory while tuning; nothing was written\n");
    return 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "piezo-tune: %s\n", e.what());
    return 1;
  }
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"piezo-tune: tune PI + notch / lead / lag controllers to a switching-motion spec"};
  piezo::app::setup_tool(app, "piezo-tune");
  app.require_subcommand(0);
  Args a;
  app.add_option("--config", a.config, "scenario JSON to tune")->capture_default_str();
  app.add_option("--set", a.sets, "change a scenario value first, e.g. --set m=0.5kg");
  app.add_option("--target", a.targets,
                 "a limit NAME=VALUE: rise, t_sw, overshoot, undershoot, settling, peak_s (upper limits); gm, pm, "
                 "bandwidth, disk_alpha (lower limits); e.g. rise=250us, undershoot=10%, gm=6dB");
  app.add_option("--min-gm", a.min_gm, "lower limit of the gain margin (default floor 6dB; 0dB drops it)");
  app.add_option("--min-pm", a.min_pm, "lower limit of the phase margin (default floor 40deg; 0deg drops it)");
  app.add_option("--min-bandwidth", a.min_bw, "lower limit of the closed-loop bandwidth, e.g. 1500Hz");
  app.add_option("--max-peak-s", a.max_peak_s, "upper limit of the sensitivity peak Ms, e.g. 6dB");
  app.add_option("--min-disk-alpha", a.min_disk_alpha,
                 "lower limit of the disk margin alpha (skew: the config's analysis.disk_skew, else 0), e.g. 0.5");
  app.add_option("--objective", a.objective, "minimised among the candidates that meet every limit")
      ->capture_default_str();
  app.add_option("--response", a.response,
                 "read the time-domain targets on the unit step (Table 4.3) or on the linear response to the "
                 "scenario's reference move: step | reference")
      ->capture_default_str();
  app.add_option("--filter", a.filter, "notch | lag | lead | none (PI only) | auto (all, ranked)")->capture_default_str();
  app.add_option("--robust", a.robust,
                 "meet the limits over a range of a plant parameter too, e.g. m=50%:150% (repeat for a box)");
  app.add_option("--interior", a.interior, "robust mode: seeded random samples inside the box besides its 3^n grid")
      ->capture_default_str();
  app.add_option("--seed", a.seed, "seed of the global stage, an integer in [0, 2^64); the same seed gives the same result")
      ->capture_default_str();
  app.add_option("--out", a.out, "write tuned.json, tune.json, coefficients.txt and manifest.json into this folder")
      ->capture_default_str();
  app.add_option("--verdict", a.verdict,
                 "what decides a target: cosim (the co-simulated move of the full chain) | model (the linear loop "
                 "only, for normalised design studies)")
      ->capture_default_str();
  app.add_option("--cosim-evaluations", a.cosim_evals, "candidates of the co-simulation stage per family (default 120)");
  app.add_option("--threads", a.threads, "threads for the co-simulations of a robust box (0: all cores)");
  app.add_flag("--plot", a.plot, "also draw step.png (model vs co-simulation) and bode.png into --out");
  app.add_option("--emit-c", a.emit_c,
                 "write the winner as C99 for the MCU (piezo_ctrl.h/.c and the whole sample piezo_isr.h/.c) into this "
                 "folder, then compile it and compare it with the library controller in the co-simulation");
  app.add_option("--c-format", a.c_format, "--emit-c: float (float32) or q31 (fixed point)")->capture_default_str();
  app.add_option("--global-evaluations", a.global_evals, "candidates of the global stage per family (default 8000)");
  app.add_option("--local-evaluations", a.local_evals, "candidates of each local refinement (default 800)");
  app.add_flag("--no-verify", a.no_verify, "skip the co-simulation of the winner");
  app.add_flag("--json", a.json, "print the report as one JSON object");
  app.footer(
      "Examples:\n"
      "  piezo-tune --target rise=250us\n"
      "  piezo-tune --config configs/dissertation/table4.3-notch.json --filter notch --target rise=250us "
      "--target undershoot=10% --out out/tune\n"
      "  piezo-tune --config configs/dissertation/table4.3-notch.json --filter notch --target rise=1ms "
      "--target undershoot=10% --robust m=50%:150% --robust k=50%:150% --out out/robust\n"
      "  piezo-tune --config configs/dissertation/ch6-tail140us-notch.json --filter notch --target t_sw=400us "
      "--target undershoot=10% --response reference --emit-c out/mcu\n"
      "  piezo-tune --target rise=300us --min-gm 6dB --min-pm 40deg --max-peak-s 6dB --objective undershoot\n"
      "Exit codes: 0 every target met on the co-simulated move (and the loop meets the floors), 1 bad input or "
      "usage, 4 the spec cannot be met (the best compromise is reported and written).");
  int exit_code = 0;
  app.callback([&] { exit_code = run(a); });
  return piezo::app::run_tool(app, "piezo-tune", argc, argv, exit_code);
}
