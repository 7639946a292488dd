// `piezo-sim config`: the config as the tools see it (every value explicit, SI), or its parameters.
#include <cstdio>
#include <string>
#include <vector>

#include <fmt/format.h>

#include "commands.hpp"
#include "io/config_loader.hpp"
#include "io/config_writer.hpp"

namespace piezo::app {

namespace {
struct ConfigArgs {
  std::string config, out;
  std::vector<std::string> sets;
  bool params = false;
};

int show(const ConfigArgs& a) {
  try {
    const Config cfg = io::load_config(a.config, a.sets);
    if (a.params) {
      std::fputs(io::parameter_table(cfg).c_str(), stdout);
      return 0;
    }
    if (!a.out.empty()) {
      io::write_config(a.out, cfg);
      std::printf("wrote %s\n", a.out.c_str());
    } else {
      std::fputs((io::config_to_json(cfg, ".").dump(2) + "\n").c_str(), stdout);
    }
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "piezo-sim: %s\n", e.what());
    return 1;
  }
}
}  // namespace

void add_config_command(CLI::App& app, int& exit_code) {
  auto a = std::make_shared<ConfigArgs>();
  auto* cmd = app.add_subcommand("config", "print the resolved config (every value explicit, SI) or its parameter names");
  cmd->add_option("config", a->config, "scenario JSON (see configs/schema.json)")->required();
  cmd->add_option("--set", a->sets, "change a value by path first, e.g. --set k=80N/um");
  cmd->add_option("--out", a->out, "write the resolved config to this file instead of stdout");
  cmd->add_flag("--params", a->params, "list every parameter path with its value and unit (for --set, sweeps, fits)");
  cmd->callback([a, &exit_code] { exit_code = show(*a); });
}

}  // namespace piezo::app
