#pragma once
// Small helpers shared by the test programs.
#include <exception>
#include <functional>
#include <string>

#include "config/config.hpp"
#include "sim/simulator.hpp"

/// Simulates a loaded config with its own simulation options.
inline piezo::sim::SimResult run_config(const piezo::Config& c) { return piezo::sim::simulate(c.scenario, c.sim); }

/// The message of what f throws, or "" when it does not throw.
inline std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const std::exception& e) {
    return e.what();
  }
  return "";
}
