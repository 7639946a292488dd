#pragma once
/// @file metrics_json.hpp
/// The one serialiser of metrics::MoveMetrics: as a JSON object (the "moves" of piezo-sim run,
/// the "step" of piezo-sim analyze) and as a flat row of numbers for CSV tables. Keys carry
/// their SI unit: t_start_s, x_start_m, x_end_m, t_sw_s, t_sw_from_ref_s, rise_s,
/// overshoot_pct, undershoot_pct, t_peak_s, settling_s, steady_state_error_m, i_peak_a,
/// p_peak_w, energy_j, r_damp_loss_j; undefined values (NaN) are JSON null.

#include <initializer_list>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json.hpp>

#include "metrics/move_metrics.hpp"
#include "solvers/resolved.hpp"

namespace piezo::io {

/// Every scalar field under its key, plus "hcb": {i_peak_a, energy_j} when the HCB figures
/// (eq. 2.1-2.2) were computed.
/// A number as JSON, or null when it is not finite (JSON has no inf / nan).
nlohmann::json finite_or_null(double v);

nlohmann::json to_json(const metrics::MoveMetrics& m);
/// Only the scalar fields named in `keys` (e.g. {"rise_s", "t_sw_s"}), as to_json() writes them.
nlohmann::json to_json(const metrics::MoveMetrics& m, std::initializer_list<std::string_view> keys);

/// An option resolved from "auto" as {"given": ..., "used": ...} (the one convention of every
/// tool's JSON: metrics.json's "integrator", tune.json's "filter", fit.json's "format").
nlohmann::json to_json(const solvers::Resolved& r);

/// Column names of the flat form, each prefixed by `prefix`: the scalar keys above, then
/// hcb_i_peak_a and hcb_energy_j.
std::vector<std::string> move_metrics_columns(std::string_view prefix = {});
/// Values in the order of move_metrics_columns(); NaN where undefined (HCB figures absent too).
std::vector<double> move_metrics_values(const metrics::MoveMetrics& m);

}  // namespace piezo::io
