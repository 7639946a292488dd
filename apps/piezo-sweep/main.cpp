// piezo-sweep: parameter sensitivity, grids, Monte Carlo and stability maps of a PA-FMS loop.
#include <cstdio>
#include <exception>

#include <CLI/CLI.hpp>

#include "commands.hpp"

int main(int argc, char** argv) {
  CLI::App app{"piezo-sweep: where does each controller stay stable, and how do the switching metrics move"};
  app.require_subcommand(1);
  int exit_code = 0;
  piezo::app::add_run_commands(app, exit_code);
  piezo::app::add_merge_command(app, exit_code);
  app.failure_message([](const CLI::App* a, const CLI::Error& e) {
    return std::string("piezo-sweep: ") + e.what() + " (see " + a->get_name() + " --help)\n";
  });
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "piezo-sweep: %s\n", e.what());
    return 1;
  }
  return exit_code;
}
