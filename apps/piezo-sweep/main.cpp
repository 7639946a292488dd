// piezo-sweep: parameter sensitivity, grids, Monte Carlo and stability maps of a PA-FMS loop.
#include <CLI/CLI.hpp>

#include "commands.hpp"
#include "common/tool.hpp"

int main(int argc, char** argv) {
  CLI::App app{"piezo-sweep: where does each controller stay stable, and how do the switching metrics move"};
  piezo::app::setup_tool(app, "piezo-sweep");
  app.footer(
      "Examples:\n  piezo-sweep sensitivity configs/dissertation/table4.3-notch.json --params m,k,T,b --range 50%:150% --steps 5\n"
      "  piezo-sweep grid configs/default.json --param m=0.4kg:1.2kg:9 --param k=50%:150%:11 --plot\n"
      "  piezo-sweep montecarlo configs/default.json --samples 10000 --dist m=normal(0.8kg,5%) --seed 7\n"
      "  piezo-sweep stack-delay configs/dissertation/ch7-stacks-sequential.json --range 0us:48us --steps 49\n"
      "  piezo-sweep merge out/s1 out/s2 --out out/sweep\n"
      "Exit codes: 0 ok (unstable variants are results), 1 bad input or usage, 2 no delay of a stack-delay grid ran to the end.");
  int exit_code = 0;
  piezo::app::add_run_commands(app, exit_code);
  piezo::app::add_stack_delay_command(app, exit_code);
  piezo::app::add_merge_command(app, exit_code);
  return piezo::app::run_tool(app, "piezo-sweep", argc, argv, exit_code);
}
