#pragma once
/// @file fit_output.hpp
/// What piezo-fit writes: the report as JSON (fit.json, --json), the residuals as CSV, the fitted
/// scenarios (through io::write_config), a text summary and the overlay plot.

#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "config/config.hpp"
#include "fit/loading_curve.hpp"
#include "identify/identify.hpp"
#include "io/output_set.hpp"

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

/// The files of a fit in `dir`: fit.json, residuals.csv, one fitted scenario per capture
/// (fitted.json, fitted-capture2.json, ...) and fit.png when `plot`. Registers them in `outs` (its
/// temporaries created, so that a folder that cannot be written is refused before the fit) and
/// names piezo-fit the owner, so that an earlier fit's outputs this one does not write are
/// removed. Returns the paths in that order.
std::vector<std::string> add_fit_outputs(OutputSet& outs, const std::string& dir, std::size_t captures, bool plot);
/// Writes the files add_fit_outputs() registered and commits the set. The fitted scenarios are
/// `base` with each capture's values, named after the first capture file's stem
/// ("<stem>-fitted", "<stem>-fitted-capture2"); the plot is drawn from the staged residuals.
void write_fit_outputs(OutputSet& outs, const std::string& dir, const identify::Result& r, const Config& base,
                       const std::string& first_file, bool plot);

/// The loading-curve estimate (ch. 3.4.2) as JSON: T_em {value, stderr, unit}, slope_m_per_v
/// {value, stderr}, window_v [from, to], points, residual_rms_m.
nlohmann::json loading_curve_json(const fit::LoadingCurveResult& r);
/// One line: T_em with its standard error, the slope, the voltage window, the points and k [N/m].
std::string loading_curve_text(const fit::LoadingCurveResult& r, double k);

}  // namespace piezo::io
