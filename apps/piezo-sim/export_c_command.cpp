// `piezo-sim export-c`: the scenario's controller as the MCU's whole sample in C99
// (piezo_isr_step), compiled and compared with the library controller in the co-simulation.
#include <cstdio>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include <fmt/format.h>

#include "commands.hpp"
#include "common/tool.hpp"
#include "io/c_output.hpp"
#include "io/config_loader.hpp"

namespace piezo::app {

namespace {
struct ExportArgs {
  std::string config;
  std::string out;
  std::vector<std::string> sets;
  std::string format = "float";
  bool no_compare = false;
  bool json = false;
};

int run(const ExportArgs& a) {
  try {
    const codegen::CFormat f = under_flag("--c-format", "C format", [&] { return codegen::parse_format(a.format); });
    if (a.out.empty()) throw std::invalid_argument("--out: expected a folder name");
    const Config cfg = io::load_config(a.config, a.sets);
    io::require_lumped(cfg, "piezo-sim export-c");
    if (cfg.scenario.drive) throw std::invalid_argument(a.config + ": the scenario is a drive (reference.type drive): no controller to export");
    io::CodeOutput out(a.out, f, &cfg.scenario);
    io::EmitReport rep;
    if (a.no_compare) {
      out.write(cfg.scenario);
      rep.text = fmt::format("wrote {}/{} ({})\n", a.out, out.names(), codegen::format_name(f));
      rep.json = {{"dir", a.out}, {"files", codegen::isr_file_names(f)}, {"format", codegen::format_name(f)}};
    } else {
      rep = io::emit_c_and_compare(out, cfg);
    }
    std::fputs(a.json ? (rep.json.dump() + "\n").c_str() : rep.text.c_str(), stdout);
    if (rep.differ) {
      std::fprintf(stderr, "piezo-sim: %s: the exported C and the library controller differ\n", a.config.c_str());
      return 4;
    }
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "piezo-sim: %s\n", e.what());
    return 1;
  }
}
}  // namespace

void add_export_c_command(CLI::App& app, int& exit_code) {
  auto args = std::make_shared<ExportArgs>();
  auto* cmd = app.add_subcommand("export-c", "write the scenario's controller as the MCU's whole sample in C99 (piezo_isr_step)");
  cmd->footer(
      "Examples:\n  piezo-sim export-c configs/dissertation/ch5-case2-notch.json --out out/mcu\n"
      "  piezo-sim export-c configs/dissertation/ch5-case2-notch.json --out out/mcu-q31 --c-format q31\n"
      "Writes piezo_ctrl.h/.c (float) and piezo_isr.h/.c and manifest.json into --out, then compiles them with\n"
      "$CC or cc and compares them with the library controller on the scenario (docs/isr.md).");
  cmd->add_option("config", args->config, "scenario JSON (see configs/schema.json)")->required();
  cmd->add_option("--out", args->out, "output folder for the C files")->required();
  cmd->add_option("--set", args->sets, "override a config value, e.g. --set chain.dac.bits=16");
  cmd->add_option("--c-format", args->format, "float (float32) or q31 (fixed point, saturating)")->capture_default_str();
  cmd->add_flag("--no-compare", args->no_compare, "only write the files (no compiler run, no co-simulation)");
  cmd->add_flag("--json", args->json, "print the result as one JSON object");
  cmd->callback([args, &exit_code] { exit_code = run(*args); });
}

}  // namespace piezo::app
