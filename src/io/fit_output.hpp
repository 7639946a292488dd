#pragma once
/// @file fit_output.hpp
/// What piezo-fit writes: the report as JSON (fit.json, --json), the residuals as CSV, the fitted
/// scenarios (through io::write_config), a text summary and the overlay plot.

#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "identify/identify.hpp"

namespace piezo::io {

/// The report: `params` ({R, C, T, m, k, b: {value, stderr, unit, fixed, ...}} in SI),
/// `correlation` ({names, matrix} of the free coordinates), `nrmse_pct` (by channel; for a joint
/// fit by channel role over all captures), `captures` ([{files, params, nrmse_pct, vibration,
/// derived, ...}] in the order given), `derived`, `evaluations`, `warnings`, `converged`,
/// `message`, `residual_variance`, `condition_number`. Deterministic: no wall-clock time.
nlohmann::json fit_json(const identify::Result& r);

/// Rows: capture, t_s, then per channel measured / fitted / residual (and the nuisance part of the
/// displacement), SI; one block of rows per capture in the order given.
std::string residuals_csv(const identify::Result& r);

/// Human-readable summary: parameters with standard errors and units, derived quantities, fit %
/// per channel, warnings.
std::string fit_table(const identify::Result& r);

/// Draws `png`: measured and fitted displacement (um) and current (A) against time (ms), one
/// column per capture, from the residuals CSV at `csv`. Throws std::runtime_error (gnuplot).
void plot_fit(const std::string& png, const std::string& csv, const identify::Result& r);

}  // namespace piezo::io
