#pragma once
/// @file sim_output.hpp
/// Writers for simulation results: trace.csv, metrics JSON, a human table, and gnuplot plots.

#include <string>

#include <nlohmann/json.hpp>

#include "config/config.hpp"
#include "sim/simulator.hpp"

namespace piezo::io {

/// The result as one JSON object: status, message, moves (metrics per move), stats.
nlohmann::json to_json(const sim::SimResult& r, const Config& cfg);
/// Trace as CSV with a header of names with units.
void write_trace_csv(const std::string& path, const sim::Trace& tr);
/// Human-readable metrics table with units.
std::string metrics_table(const sim::SimResult& r, const Scenario& sc);
/// Travel curve (x_ref, x) over the whole run, then travel and DAC / amplifier voltage zoomed on
/// [zoom_t0, zoom_t1] (the last move), as PNG through gnuplot. Throws std::runtime_error with an
/// install hint when gnuplot is missing.
/// The operating point on the V-I plane from t0 on (Fig. 7.6, 7.7): amplifier (i_amp_A, v_amp_V)
/// and actuator (i_A, vc_V), with the amplifier's limit rectangle.
void plot_vi(const std::string& trace_csv, const std::string& png, const std::string& title, const chain::Amplifier& amp,
             double t0);
void plot_travel(const std::string& trace_csv, const std::string& png, const std::string& title, double zoom_t0,
                 double zoom_t1, double amp_gain);

}  // namespace piezo::io
