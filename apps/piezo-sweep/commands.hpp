#pragma once
// Subcommands of piezo-sweep; each registers its options and sets the callback's exit code.
#include <CLI/CLI.hpp>

namespace piezo::app {
/// `piezo-sweep sensitivity|grid|montecarlo CONFIG ...`
void add_run_commands(CLI::App& app, int& exit_code);
/// `piezo-sweep stack-delay CONFIG ...` (ch. 7.4)
void add_stack_delay_command(CLI::App& app, int& exit_code);
/// `piezo-sweep merge DIR... --out DIR`
void add_merge_command(CLI::App& app, int& exit_code);
}  // namespace piezo::app
