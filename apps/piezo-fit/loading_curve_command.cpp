// `piezo-fit loading-curve FILE`: T_em = (dx/dV) k near the top of a slow-ramp loading curve.
#include <cstdio>
#include <memory>
#include <string>

#include <fmt/format.h>

#include "commands.hpp"
#include "common/tool.hpp"
#include "identify/loading_curve.hpp"
#include "io/fit_output.hpp"
#include "scope/readers.hpp"
#include "units/quantity.hpp"

namespace piezo::app {

namespace {

struct Args {
  std::vector<std::string> files;
  std::string format = "auto", input = "CH2", displacement = "CH3", sensor_gain = "8mV/um", offset = "0V";
  std::string stiffness = "90N/um", stiffness_se = "0N/um", top = "10%";
  bool invert = false, json = false;
};

int run(const Args& a) {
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
  auto a = std::make_shared<Args>();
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
  cmd->footer("Example:\n  piezo-fit loading-curve ramp.csv --input CH2 --displacement CH3 --sensor-gain 8mV/um --k 90N/um");
  cmd->callback([a, &exit_code] { exit_code = run(*a); });
}

}  // namespace piezo::app
