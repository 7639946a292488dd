#pragma once
/// @file stack_output.hpp
/// Writers for multi-stack runs (ch. 7.4): the result as JSON, the trace as CSV, a human table and
/// the Fig. 7.13-style plot of every stack top; the delay search's delays.csv, delay.json and table.

#include <string>

#include <nlohmann/json.hpp>

#include "config/config.hpp"
#include "io/output_set.hpp"
#include "stacks/delay_search.hpp"
#include "stacks/stack_simulation.hpp"

namespace piezo::io {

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

/// The delay search's report: scenario, transit_time_s, best and simultaneous (delay_s, ok and
/// the top's move), best_delay_in_transits, evaluations, message.
nlohmann::json delay_json(const stacks::DelaySearchResult& r, const Scenario& sc);
/// delays.csv and delay.json in `dir`, registered in `outs`; returns their paths.
std::pair<std::string, std::string> add_delay_outputs(OutputSet& outs, const std::string& dir);
/// Writes delays.csv (delay_s, ok, then the top's move metrics per grid delay, "{:.9g}") and
/// delay.json (delay_json) where add_delay_outputs() registered them, and commits the set.
void write_delay_outputs(OutputSet& outs, const std::string& dir, const stacks::DelaySearchResult& r, const Scenario& sc);
/// The human summary: simultaneous and best delay (overshoot, undershoot, rise, t_sw) and how the
/// search ended.
std::string delay_table(const stacks::DelaySearchResult& r, const Scenario& sc);

}  // namespace piezo::io
