// `piezo-sweep stack-delay CONFIG`: the sequential-triggering delay of a multi-stack actuator
// (ch. 7.4) that minimises the top overshoot: a grid of delays, then a refinement.
#include <cstdio>
#include <memory>
#include <new>
#include <string>
#include <vector>

#include <fmt/format.h>

#include "commands.hpp"
#include "common/tool.hpp"
#include "config/range.hpp"
#include "config/stack_options.hpp"
#include "io/config_loader.hpp"
#include "io/output_set.hpp"
#include "io/stack_output.hpp"
#include "stacks/delay_search.hpp"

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

/// The values the delay search names and the flags that give them.
const std::vector<std::pair<std::string, std::string>> kFlags{
    {"delay range", "--range"}, {"steps", "--steps"}, {"threads", "--threads"}};

/// The search's options from the flags; the library names the values, the flags are put in.
stacks::DelaySearchOptions options_of(const DelayArgs& a) {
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
  under_flags(kFlags, [&] { opt.validate(); });
  return opt;
}

int run_delay(const DelayArgs& a) {
  try {
    const Config cfg = io::load_config(a.config, a.sets);
    if (!cfg.scenario.is_stacks())
      throw std::runtime_error(fmt::format("{}: stack-delay needs a multi-stack scenario (a 'stacks' section, ch. 7.4)", a.config));
    const stacks::DelaySearchOptions opt = options_of(a);
    const Scenario& sc = cfg.scenario;
    io::OutputSet outputs(a.out);
    const auto [csv, js] = io::add_delay_outputs(outputs, a.out);
    if (a.out.empty()) throw std::invalid_argument("--out: expected a folder name");
    stacks::DelaySearchResult r;
    try {
      r = under_flags(kFlags, [&] { return stacks::search_delay(sc.stack_actuator(), config::stack_options(cfg), opt); });
    } catch (const std::bad_alloc&) {
      throw;
    } catch (const std::exception& e) {
      throw std::runtime_error(fmt::format("{}: {}", a.config, e.what()));
    }
    io::write_delay_outputs(outputs, a.out, r, sc);
    if (a.json) std::fputs((io::delay_json(r, sc).dump() + "\n").c_str(), stdout);
    else std::fputs((io::delay_table(r, sc) + fmt::format("wrote {}, {}\n", csv, js)).c_str(), stdout);
    if (!r.best.usable()) {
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
