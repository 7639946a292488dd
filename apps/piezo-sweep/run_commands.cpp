// `piezo-sweep sensitivity | grid | montecarlo`: plan, run on all cores, write, summarise.
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <new>
#include <string>
#include <vector>

#include <unistd.h>

#include <fmt/format.h>

#include "commands.hpp"
#include "common/tool.hpp"
#include "common/lists.hpp"
#include "batch/random.hpp"
#include "config/range.hpp"
#include "io/config_loader.hpp"
#include "io/gnuplot.hpp"
#include "io/sweep_output.hpp"
#include "sweep/sweep.hpp"

namespace piezo::app {

namespace {

struct Args {
  std::string mode;
  std::string config = io::default_config_path();
  std::vector<std::string> sets, controllers;
  std::string params = "m,k,T,b", range = "50%:150%";
  int steps = 5;
  std::vector<std::string> grid, dists;
  long long samples = 1000;  // signed: a negative count is refused with its value, not wrapped
  std::string seed = "1";
  bool remap = false, cosim = false, plot = false, json = false;
  int threads = 0;
  std::string shard, out = "out/sweep";
};

std::uint64_t seed_flag(const std::string& text) {
  try {
    return batch::parse_seed(text);
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(std::string("--") + e.what());
  }
}

// The controllers of --controllers: each file's controller, named by its stem, each once.
std::vector<sweep::ControllerEntry> controllers(const std::vector<std::string>& files) {
  std::vector<sweep::ControllerEntry> out;
  for (const auto& f : files) {
    const Config c = io::load_config(f);
    io::require_lumped(c, "piezo-sweep --controllers");  // what is refused as a base is refused here
    const std::string name = std::filesystem::path(f).stem().string();
    if (name.find_first_of(",\"") != std::string::npos)
      throw std::invalid_argument(fmt::format("--controllers: '{}': a name may not contain ',' or '\"'", config::printable(f)));
    for (const auto& o : out)
      if (o.name == name)
        throw std::invalid_argument(fmt::format("--controllers: '{}': a controller named {} is already given", config::printable(f), name));
    out.push_back({name, c.scenario.controller.design()});
  }
  return out;
}

/// The plan of the mode's flags, checked against the base.
sweep::Plan plan_of(const Args& a, const Config& base) {
  sweep::Plan plan;
  try {
    // The library names the values it refuses; these are the flags that gave them.
    const std::vector<std::pair<std::string, std::string>> flags = {
        {"parameters", "--params"}, {"range", "--range"}, {"ranges", "--param"}, {"distributions", "--dist"}, {"samples", "--samples"}};
    if (a.mode == "sensitivity")
      plan = under_flags(flags, [&] { return sweep::sensitivity_plan(base, split_list(a.params), a.range, a.steps); });
    else if (a.mode == "grid") plan = under_flags(flags, [&] { return sweep::grid_plan(base, a.grid); });
    else {
      if (a.samples < 1 || a.samples > 50'000'000)
        throw std::invalid_argument(fmt::format("--samples: expected 1..5e7, got {}", a.samples));
      const std::uint64_t seed = seed_flag(a.seed);
      plan = under_flags(flags, [&] { return sweep::montecarlo_plan(base, a.dists, static_cast<std::size_t>(a.samples), seed); });
    }
    plan.remap = a.remap;
    if (!a.controllers.empty()) plan.controllers = controllers(a.controllers);
    sweep::check_plan(plan, base);
  } catch (const std::invalid_argument& e) {
    throw std::runtime_error(fmt::format("{}: {}", a.config, e.what()));
  }
  return plan;
}

/// A progress bar on a terminal, at most ten redraws a second.
void progress_bar(std::size_t done, std::size_t n) {
  static auto last = std::chrono::steady_clock::now();
  const auto now = std::chrono::steady_clock::now();
  if (done != n && now - last < std::chrono::milliseconds(100)) return;
  last = now;
  const int w = 40, filled = n ? static_cast<int>(w * done / n) : w;
  std::fprintf(stderr, "\r[%s%s] %zu/%zu", std::string(static_cast<std::size_t>(filled), '#').c_str(),
               std::string(static_cast<std::size_t>(w - filled), ' ').c_str(), done, n);
  if (done == n) std::fputc('\n', stderr);
}

int run(const Args& a) {
  const char* stage = "reading the config";
  try {
    if (a.plot) app::require_gnuplot();
    const Config base = io::load_config(a.config, a.sets);
    io::require_lumped(base, "piezo-sweep " + a.mode);
    io::require_model(base, "piezo-sweep " + a.mode);
    stage = "planning the sweep";
    const sweep::Plan plan = plan_of(a, base);
    sweep::Options opt;
    opt.cosim = a.cosim;
    opt.threads = a.threads;
    opt.keep_poles = plan.mode == sweep::Mode::sensitivity;
    if (a.threads < 0) throw std::invalid_argument(fmt::format("--threads: expected >= 0 (0 = all cores), got {}", a.threads));
    if (!a.shard.empty()) {
      try {
        std::tie(opt.first, opt.last) = sweep::shard_rows(a.shard, plan.size());
      } catch (const std::invalid_argument& e) {
        throw std::runtime_error(flag_message("--shard", "shard", e.what()));
      }
    }
    try {
      sweep::check_memory(plan, opt, false);  // before the work, with the bound in the message
    } catch (const std::invalid_argument& e) {
      throw std::runtime_error(fmt::format("{}: {}", a.config, e.what()));
    }
    if (::isatty(2)) opt.progress = progress_bar;
    // The outputs are checked (and their temporaries made) before the work starts; the rows go
    // to them in index order as they are evaluated, one window at a time.
    const std::size_t total = plan.size();
    const std::size_t first = std::min(opt.first, total), last = std::max(first, std::min(opt.last, total));
    stage = "running the sweep";
    io::SweepWriter writer(a.out, sweep::run_info(plan, base, a.cosim), opt.keep_poles, first, last, a.shard);
    const auto t0 = std::chrono::steady_clock::now();
    sweep::run_streaming(plan, base, opt, [&](sweep::Row&& r) { writer.add(r); });
    const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    stage = "writing the results";
    const auto words = writer.commit();
    if (a.plot && a.shard.empty()) io::plot_sweep(a.out, plan);
    const std::size_t rows = last - first;
    if (a.json) {
      nlohmann::json j = {{"mode", a.mode}, {"rows", rows}, {"total", total}, {"summary", words}, {"out", a.out}};
      std::fputs((j.dump() + "\n").c_str(), stdout);
    } else {
      std::string s;
      for (const auto& w : words) s += w + "\n";
      s += fmt::format("{} variant(s) x {} controller(s): rows {}..{} of {} in {:.2f} s; wrote {}/results.csv, results.json, summary.txt\n",
                       plan.variants(), plan.controllers.size(), first, last == 0 ? 0 : last - 1, total, secs, a.out);
      std::fputs(s.c_str(), stdout);
    }
    std::fflush(stdout);
    std::fprintf(stderr, "piezo-sweep: %zu rows in %.3f s (%.0f rows/s)\n", rows, secs,
                 secs > 0 ? static_cast<double>(rows) / secs : 0.0);
    return 0;
  } catch (const std::bad_alloc&) {
    std::fprintf(stderr, "piezo-sweep: out of memory while %s (nothing was written)\n", stage);
    return 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "piezo-sweep: %s\n", e.what());
    return 1;
  }
}

CLI::App* common(CLI::App& app, const char* name, const char* what, const std::shared_ptr<Args>& a, int& exit_code) {
  auto* cmd = app.add_subcommand(name, what);
  a->mode = name;
  cmd->add_option("config", a->config, "base scenario JSON")->capture_default_str();
  cmd->add_option("--set", a->sets, "change a base value first, e.g. --set m=0.5kg");
  cmd->add_option("--controllers", a->controllers, "sweep the controllers of these configs instead (comma-separated)")
      ->delimiter(',');
  cmd->add_flag("--remap", a->remap, "recompute the controller's x -> V map for every variant (default: nominal, section 4.3)");
  cmd->add_flag("--cosim", a->cosim, "also co-simulate every variant (full chain, the scenario's reference)");
  cmd->add_option("--threads", a->threads, "threads (default: all cores); results do not depend on it");
  cmd->add_option("--shard", a->shard, "run slice I of N of the rows, e.g. 2/8 (join with piezo-sweep merge)");
  cmd->add_option("--out", a->out, "output folder")->capture_default_str();
  cmd->add_flag("--plot", a->plot, "draw the plots (gnuplot) into --out");
  cmd->add_flag("--json", a->json, "print a JSON summary");
  cmd->callback([a, &exit_code] { exit_code = run(*a); });
  return cmd;
}

}  // namespace

void add_run_commands(CLI::App& app, int& exit_code) {
  auto s = std::make_shared<Args>();
  auto* sens = common(app, "sensitivity", "one parameter at a time over a % range (section 4.3)", s, exit_code);
  sens->add_option("--params", s->params, "parameters, comma-separated (short names m k T b C R or any path)")
      ->capture_default_str();
  sens->add_option("--range", s->range, "range in % of each nominal value")->capture_default_str();
  sens->add_option("--steps", s->steps, "values per parameter")->capture_default_str();
  sens->footer(
      "Example (section 4.3, Fig. 4.8-4.11):\n  piezo-sweep sensitivity configs/dissertation/table4.3-notch.json "
      "--params m,k,T,b --range 50%:150% --steps 5 --controllers configs/dissertation/table4.3-notch.json,"
      "configs/dissertation/table4.3-lag.json,configs/dissertation/table4.3-lead.json --plot");

  auto g = std::make_shared<Args>();
  auto* grid = common(app, "grid", "full-factorial grid of parameter ranges (stability map)", g, exit_code);
  grid->add_option("--param", g->grid, "name=lo:hi:steps, absolute with units or in % of nominal")->required();
  grid->footer("Example:\n  piezo-sweep grid configs/default.json --param m=0.4kg:1.2kg:9 --param k=50%:150%:11 --plot");

  auto m = std::make_shared<Args>();
  auto* mc = common(app, "montecarlo", "Monte Carlo over manufacturing spread and load", m, exit_code);
  mc->add_option("--samples", m->samples, "number of samples")->capture_default_str();
  mc->add_option("--dist", m->dists, "name=normal(mean,sd) | uniform(lo,hi) | lognormal(median,sigma%)")->required();
  mc->add_option("--seed", m->seed, "seed; sample i depends on (seed, i) only")->capture_default_str();
  mc->footer(
      "Example:\n  piezo-sweep montecarlo configs/default.json --samples 10000 --dist m=normal(0.8kg,5%) "
      "--dist k=uniform(80N/um,100N/um) --dist T=lognormal(27N/V,3%) --seed 7");
}

}  // namespace piezo::app
