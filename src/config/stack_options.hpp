#pragma once
/// @file stack_options.hpp
/// The run options of a multi-stack config (ch. 7.4) for the stress-wave engine.

#include "config/config.hpp"
#include "stacks/stack_simulation.hpp"

namespace piezo::config {

/// The config's simulation section (t_end, output_dt, rtol, atol, max_steps),
/// stacks.linear_solver and the metrics settings as stacks::simulate takes them.
stacks::StackSimOptions stack_options(const Config& cfg);

}  // namespace piezo::config
