// piezo-sweep: parameter sensitivity, grids, Monte Carlo and stability maps of a PA-FMS loop.
#include <cstdio>
#include <exception>

#include <CLI/CLI.hpp>

#include "commands.hpp"
#include "io/atomic_file.hpp"
#include "version/version.hpp"

int main(int argc, char** argv) {
  CLI::App app{"piezo-sweep: where does each controller stay stable, and how do the switching metrics move"};
  app.require_subcommand(1);
  app.set_version_flag("--version", [] { return piezo::version_text("piezo-sweep"); },
                       "print the versions of piezo-sweep and of the libraries it uses, then exit");
  app.footer(
      "Examples:\n  piezo-sweep sensitivity configs/dissertation/table4.3-notch.json --params m,k,T,b --range 50%:150% --steps 5\n"
      "  piezo-sweep grid configs/default.json --param m=0.4kg:1.2kg:9 --param k=50%:150%:11 --plot\n"
      "  piezo-sweep montecarlo configs/default.json --samples 10000 --dist m=normal(0.8kg,5%) --seed 7\n"
      "  piezo-sweep merge out/s1 out/s2 --out out/sweep\n"
      "Exit codes: 0 ok (unstable variants are results), 1 bad input or usage.");
  piezo::io::install_cleanup_handlers();  // SIGINT/SIGTERM remove temporaries
  int exit_code = 0;
  piezo::app::add_run_commands(app, exit_code);
  piezo::app::add_merge_command(app, exit_code);
  app.failure_message([](const CLI::App* a, const CLI::Error& e) {
    return std::string("piezo-sweep: ") + e.what() + " (see " + a->get_name() + " --help)\n";
  });
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int rc = app.exit(e);
    return rc == 0 ? 0 : 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "piezo-sweep: %s\n", e.what());
    return 1;
  }
  return exit_code;
}
