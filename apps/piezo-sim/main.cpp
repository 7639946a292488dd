// piezo-sim: closed-loop simulation (run) and linear analysis (analyze) of a PA-FMS scenario.
#include <cstdio>
#include <exception>

#include <CLI/CLI.hpp>

#include "commands.hpp"
#include "io/atomic_file.hpp"
#include "version/version.hpp"

int main(int argc, char** argv) {
  CLI::App app{"piezo-sim: simulate piezo fast-mechanical-switch controllers"};
  app.require_subcommand(1);
  app.set_version_flag("--version", [] { return piezo::version_text("piezo-sim"); },
                       "print the versions of piezo-sim and of the libraries it uses, then exit");
  app.footer(
      "Examples:\n  piezo-sim run configs/default.json --out out/default\n"
      "  piezo-sim analyze configs/dissertation/table4.3-notch.json --out out/notch\n"
      "Exit codes: 0 ok, 1 bad input or usage, 2 simulation diverged, 3 unstable loop (analyze).");
  piezo::io::install_cleanup_handlers();  // SIGINT/SIGTERM remove temporaries
  int exit_code = 0;
  piezo::app::add_run_command(app, exit_code);
  piezo::app::add_analyze_command(app, exit_code);
  piezo::app::add_config_command(app, exit_code);
  // Usage errors as one line, like every other error of the tool.
  app.failure_message([](const CLI::App* a, const CLI::Error& e) {
    return std::string("piezo-sim: ") + e.what() + " (see " + a->get_name() + " --help)\n";
  });
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    // --help and --version exit 0; every usage error exits 1, like any other bad input.
    const int rc = app.exit(e);
    return rc == 0 ? 0 : 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "piezo-sim: %s\n", e.what());
    return 1;
  }
  return exit_code;
}
