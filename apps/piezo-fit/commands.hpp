#pragma once
// The parts of piezo-fit; each registers its options and sets the callback's exit code.
#include <CLI/CLI.hpp>

namespace piezo::app {
/// `piezo-fit FILE... [options]`: the fit itself, on the main command.
void add_fit_command(CLI::App& app, int& exit_code);
/// `piezo-fit loading-curve FILE`: T_em from a slow-ramp capture (ch. 3.4.2).
void add_loading_curve_command(CLI::App& app, int& exit_code);
}  // namespace piezo::app
