#pragma once
// What every piezo tool does around its subcommands: --version, SIGINT/SIGTERM cleanup of
// temporaries, usage errors as one line, and the exit codes (0 --help/--version, 1 usage error
// or bad input, otherwise the subcommand's own code).
#include <cstdio>
#include <exception>
#include <string>

#include <CLI/CLI.hpp>

#include "io/atomic_file.hpp"
#include "version/version.hpp"

namespace piezo::app {

/// Adds --version (the tool's and the libraries' versions) and the one-line usage-error format.
/// `subcommand_required`: false for a tool whose main command takes its arguments directly
/// (piezo-fit FILES...) and has further subcommands beside it.
inline void setup_tool(CLI::App& app, const std::string& tool, bool subcommand_required = true) {
  if (subcommand_required) app.require_subcommand(1);
  else app.require_subcommand(0, 1);
  app.set_version_flag("--version", [tool] { return piezo::version_text(tool); },
                       "print the versions of " + tool + " and of the libraries it uses, then exit");
  app.failure_message([tool](const CLI::App* a, const CLI::Error& e) {
    return tool + ": " + e.what() + " (see " + a->get_name() + " --help)\n";
  });
  io::install_cleanup_handlers();  // SIGINT/SIGTERM remove temporaries
}

/// Parses and runs; returns the process exit code.
inline int run_tool(CLI::App& app, const std::string& tool, int argc, char** argv, const int& exit_code) {
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    // --help and --version exit 0; every usage error exits 1, like any other bad input.
    const int rc = app.exit(e);
    return rc == 0 ? 0 : 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s: %s\n", tool.c_str(), e.what());
    return 1;
  }
  return exit_code;
}

}  // namespace piezo::app
