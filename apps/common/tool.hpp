#pragma once
// What every piezo tool does around its subcommands: --version, SIGINT/SIGTERM cleanup of
// temporaries, usage errors as one line, and the exit codes (0 --help/--version, 1 usage error
// or bad input, otherwise the subcommand's own code).
#include <cstdio>
#include <exception>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include <CLI/CLI.hpp>

#include "io/atomic_file.hpp"
#include "io/gnuplot.hpp"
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

/// The library names the values it refuses ("bounds 'k=1:2': expected ...", "steps: expected
/// 2..2001"), never a flag; a tool says which of its flags gave the value. `flag_message` puts
/// `flag` in place of a leading `name` (followed by ' ' or ':' or the end); other messages pass
/// unchanged.
inline std::string flag_message(const std::string& flag, const std::string& name, const std::string& msg) {
  if (msg.rfind(name, 0) != 0) return msg;
  if (msg.size() > name.size() && msg[name.size()] != ' ' && msg[name.size()] != ':') return msg;
  return flag + msg.substr(name.size());
}

/// `flag_message` for every (name, flag) pair, the first that matches; then each mention of a
/// value whose name holds an underscore ("allow_gaps": unambiguous within a sentence) anywhere
/// in the message becomes its flag.
inline std::string flag_message(const std::vector<std::pair<std::string, std::string>>& flags, std::string msg) {
  for (const auto& [name, flag] : flags) {
    const std::string t = flag_message(flag, name, msg);
    if (t != msg) {
      msg = t;
      break;
    }
  }
  for (const auto& [name, flag] : flags) {
    if (name.find('_') == std::string::npos) continue;
    for (std::size_t at = msg.find(name); at != std::string::npos; at = msg.find(name, at + flag.size())) msg.replace(at, name.size(), flag);
  }
  return msg;
}

/// Runs `f`; a std::invalid_argument about the value `name` is rethrown under `flag`.
template <class F>
auto under_flag(const std::string& flag, const std::string& name, F&& f) -> decltype(f()) {
  try {
    return f();
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(flag_message(flag, name, e.what()));
  }
}

/// Runs `f`; a std::invalid_argument about one of the values of `flags` is rethrown under its flag.
template <class F>
auto under_flags(const std::vector<std::pair<std::string, std::string>>& flags, F&& f) -> decltype(f()) {
  try {
    return f();
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(flag_message(flags, e.what()));
  }
}

/// io::require_gnuplot, refused under the flag that asked for the plots.
inline void require_gnuplot(const std::string& flag = "--plot") {
  try {
    io::require_gnuplot();
  } catch (const std::runtime_error& e) {
    throw std::runtime_error(flag_message(flag, "plotting", e.what()));
  }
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
