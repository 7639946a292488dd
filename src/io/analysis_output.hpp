#pragma once
/// @file analysis_output.hpp
/// Writers for linear-analysis results (piezo-sim analyze): JSON, a human table, CSV files for
/// the Bode data, poles and zeros, step response and root locus, and gnuplot pictures.

#include <string>

#include <nlohmann/json.hpp>

#include "analysis/loop_analysis.hpp"

namespace piezo::io {

/// One object with margins [{type, value, unit, freq_hz}], gm_db, pm_deg, dm_s, bandwidth_hz,
/// stable, poles, zeros, step {rise_s, overshoot_pct, undershoot_pct, settling_s, final_value},
/// and the transfer functions that were analysed.
nlohmann::json to_json(const analysis::AnalysisResult& r, const Scenario& sc);
/// Human-readable summary with units.
std::string analysis_table(const analysis::AnalysisResult& r, const Scenario& sc);
/// f_hz then |.| dB and phase deg (unwrapped along the grid) for Gc (continuous plant), G, C, L, T, S.
void write_bode_csv(const std::string& path, const analysis::AnalysisResult& r);

/// The same writers for a measured plant (plant type frd): margins, disk margin and peaks from
/// the data, the Bode rows at the data's frequencies; no poles or step.
nlohmann::json to_json(const analysis::FrdAnalysis& r, const Scenario& sc);
std::string analysis_table(const analysis::FrdAnalysis& r, const Scenario& sc);
void write_bode_csv(const std::string& path, const analysis::FrdAnalysis& r);
/// One row per pole/zero of the plant, controller and closed loop: z (or s), s, wn, zeta.
void write_pz_csv(const std::string& path, const analysis::AnalysisResult& r);
/// t_s, y of the closed-loop step response.
void write_step_csv(const std::string& path, const analysis::AnalysisResult& r);
/// gain, re, im per closed-loop pole and gain.
void write_root_locus_csv(const std::string& path, const analysis::AnalysisResult& r);
/// bode.png, pz.png and step.png in `dir`, drawn from the CSVs written by the functions above.
void plot_analysis(const std::string& dir, const std::string& bode_csv, const std::string& pz_csv,
                   const std::string& step_csv, const analysis::AnalysisResult& r, const std::string& title);

}  // namespace piezo::io
