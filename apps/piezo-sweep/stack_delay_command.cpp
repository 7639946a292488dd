// `piezo-sweep stack-delay CONFIG`: the sequential-triggering delay of a multi-stack actuator
// (ch. 7.4) that minimises the top overshoot: a grid of delays, then a refinement.
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <new>
#include <string>
#include <vector>

#include <fmt/format.h>

#include "commands.hpp"
#include "config/range.hpp"
#include "io/atomic_file.hpp"
#include "io/config_loader.hpp"
#include "io/metrics_json.hpp"
#include "io/output_set.hpp"
#include "io/stack_output.hpp"
#include "stacks/delay_search.hpp"
#include "units/quantity.hpp"

namespace piezo::app {

namespace {

struct DelayArgs {
  std::string config;
  std::vector<std::string> sets;
  std::string range = "0us:48us";
  int steps = 49;
  bool no_refine = false, json = false;
  int threads = 0;
  std::string out = "out/stack-delay";
};

nlohmann::json point_json(const stacks::DelayPoint& p) {
  nlohmann::json j = io::stack_move_json(p.top);
  j["delay_s"] = p.delay;
  j["ok"] = p.ok;
  return j;
}

int run_delay(const DelayArgs& a) {
  try {
    const Config cfg = io::load_config(a.config, a.sets);
    if (!cfg.scenario.stacks)
      throw std::runtime_error(fmt::format("{}: stack-delay needs a multi-stack scenario (a 'stacks' section, ch. 7.4)", a.config));
    stacks::DelaySearchOptions opt;
    try {
      config::RangeRules rules;
      rules.relative = false;
      rules.form = "MIN:MAX, e.g. 0us:48us";
      const config::Interval range = config::parse_interval(a.range, "time", rules);
      opt.d_min = range.lo;
      opt.d_max = range.hi;
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument(fmt::format("--range {}", e.what()));
    }
    opt.steps = a.steps;
    opt.refine = !a.no_refine;
    opt.threads = a.threads;
    opt.validate();
    const auto& sc = cfg.scenario;
    const std::string csv = (std::filesystem::path(a.out) / "delays.csv").string();
    const std::string js = (std::filesystem::path(a.out) / "delay.json").string();
    io::OutputSet outputs(a.out);
    outputs.add(csv);
    outputs.add(js);
    if (a.out.empty()) throw std::invalid_argument("--out: expected a folder name");
    stacks::DelaySearchResult r;
    try {
      r = stacks::search_delay(*sc.stacks, io::stack_options(cfg), opt);
    } catch (const std::bad_alloc&) {
      throw;
    } catch (const std::exception& e) {
      throw std::runtime_error(fmt::format("{}: {}", a.config, e.what()));
    }
    nlohmann::json j;
    j["scenario"] = sc.name;
    j["transit_time_s"] = r.transit_time;
    j["best"] = point_json(r.best);
    j["best_delay_in_transits"] = r.best.delay / r.transit_time;
    j["simultaneous"] = point_json(r.simultaneous);
    j["evaluations"] = r.evaluations;
    j["message"] = r.message;
    io::write_atomically(outputs.staging(csv), [&](std::ostream& o) {
      o << "delay_s,ok";
      for (const auto& c : io::move_metrics_columns("top_")) o << ',' << c;
      o << '\n';
      for (const auto& p : r.grid) {
        o << fmt::format("{:.9g},{}", p.delay, p.ok ? 1 : 0);
        for (double v : io::move_metrics_values(p.top)) o << fmt::format(",{:.9g}", v);
        o << '\n';
      }
    });
    io::write_atomically(outputs.staging(js), [&](std::ostream& o) { o << j.dump(2) << '\n'; });
    outputs.commit();
    if (a.json) {
      std::fputs((j.dump() + "\n").c_str(), stdout);
    } else {
      auto f = [](double v, const char* u) { return std::isnan(v) ? std::string("-") : units::format(v, u); };
      std::fputs(fmt::format("scenario {}: stress wave {} per stack\n"
                             "  simultaneous: top overshoot {:.2f} %, undershoot {:.2f} %, rise {}\n"
                             "  best delay {} ({:.2f} transits): top overshoot {:.2f} %, undershoot {:.2f} %, rise {}, t_sw {}\n"
                             "  {}\nwrote {}, {}\n",
                             sc.name, f(r.transit_time, "s"), r.simultaneous.top.overshoot_pct,
                             r.simultaneous.top.undershoot_pct, f(r.simultaneous.top.rise, "s"), f(r.best.delay, "s"),
                             r.best.delay / r.transit_time, r.best.top.overshoot_pct, r.best.top.undershoot_pct,
                             f(r.best.top.rise, "s"), f(r.best.top.t_sw, "s"), r.message, csv, js)
                     .c_str(),
                 stdout);
    }
    if (!r.best.ok) {
      std::fprintf(stderr, "piezo-sweep: %s: %s\n", a.config.c_str(), r.message.c_str());
      return 2;
    }
    return 0;
  } catch (const std::bad_alloc&) {
    std::fprintf(stderr, "piezo-sweep: out of memory while searching the delay of %s (nothing was written)\n", a.config.c_str());
    return 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "piezo-sweep: %s\n", e.what());
    return 1;
  }
}

}  // namespace

void add_stack_delay_command(CLI::App& app, int& exit_code) {
  auto a = std::make_shared<DelayArgs>();
  auto* cmd = app.add_subcommand("stack-delay", "sequential-triggering delay of a multi-stack actuator with the least top overshoot (ch. 7.4)");
  cmd->footer("Example:\n  piezo-sweep stack-delay configs/dissertation/ch7-stacks-sequential.json --range 0us:48us --steps 49\n"
              "Writes delays.csv (one row per grid delay) and delay.json (best, simultaneous) into --out.");
  cmd->add_option("config", a->config, "multi-stack scenario JSON (a 'stacks' section)")->required();
  cmd->add_option("--set", a->sets, "change a value first, e.g. --set stacks.r_switch=0.05Ohm");
  cmd->add_option("--range", a->range, "delays searched, MIN:MAX")->capture_default_str();
  cmd->add_option("--steps", a->steps, "grid points over the range")->capture_default_str();
  cmd->add_flag("--no-refine", a->no_refine, "grid only (no NLopt refinement in the best cell)");
  cmd->add_option("--threads", a->threads, "threads (default: all cores); results do not depend on it");
  cmd->add_option("--out", a->out, "output folder")->capture_default_str();
  cmd->add_flag("--json", a->json, "print the result as one JSON object");
  cmd->callback([a, &exit_code] { exit_code = run_delay(*a); });
}

}  // namespace piezo::app
