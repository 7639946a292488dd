#pragma once
// Small helpers shared by the test programs.
#include "config/config.hpp"
#include "sim/simulator.hpp"

/// Simulates a loaded config with its own simulation options.
inline piezo::sim::SimResult run_config(const piezo::Config& c) { return piezo::sim::simulate(c.scenario, c.sim); }
