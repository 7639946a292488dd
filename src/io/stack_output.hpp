#pragma once
/// @file stack_output.hpp
/// Writers for multi-stack runs (ch. 7.4): the result as JSON, the trace as CSV, a human table and
/// the Fig. 7.13-style plot of every stack top.

#include <string>

#include <nlohmann/json.hpp>

#include "config/config.hpp"
#include "stacks/stack_simulation.hpp"

namespace piezo::io {

/// The run options of a multi-stack config: its simulation section (t_end, output_dt, rtol, atol,
/// max_steps), stacks.linear_solver and the metrics settings.
stacks::StackSimOptions stack_options(const Config& cfg);

/// status, message, one move (the top's metrics plus x_top_overshoot_pct), the model's derived
/// figures (transit time, first mode, full stroke, capacitance) and stats (states, bandwidth,
/// solver, steps).
nlohmann::json to_json(const stacks::StackResult& r, const Config& cfg);
/// The top's move of a stack run (io::to_json of the metrics, the loss as switch_loss_j in place
/// of r_damp_loss_j, and x_top_overshoot_pct): the run's "moves" and each stack-delay point.
nlohmann::json stack_move_json(const metrics::MoveMetrics& top);
/// t_s, then per stack k = 1..N: d<k>_m (its top), v<k>_V, i<k>_A.
void write_stack_trace_csv(const std::string& path, const stacks::StackTrace& tr);
std::string stack_table(const stacks::StackResult& r, const Scenario& sc);
/// Every stack top's displacement over time (Fig. 7.13(a)/(c)), through gnuplot.
void plot_stacks(const std::string& trace_csv, const std::string& png, const std::string& title, int count);

}  // namespace piezo::io
