// piezo-sim: closed-loop simulation (run) and linear analysis (analyze) of a PA-FMS scenario.
#include <cstdio>
#include <exception>

#include <CLI/CLI.hpp>

#include "commands.hpp"

int main(int argc, char** argv) {
  CLI::App app{"piezo-sim: simulate piezo fast-mechanical-switch controllers"};
  app.require_subcommand(1);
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
    return app.exit(e);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "piezo-sim: %s\n", e.what());
    return 1;
  }
  return exit_code;
}
