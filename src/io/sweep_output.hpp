#pragma once
/// @file sweep_output.hpp
/// Writers for sweep results: results.csv (one row per variant and controller), results.json
/// (plan, summary in words, rows), poles.csv (pole migration), shard.json (what a shard holds),
/// the merge of shards into exactly what one unsharded run writes, and gnuplot plots.

#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "sweep/sweep.hpp"

namespace piezo::io {

/// Column names of results.csv for a plan (see README: piezo-sweep).
std::vector<std::string> sweep_columns(const sweep::Plan& plan, bool cosim);
/// The CSV text of rows (no header).
std::string sweep_rows_csv(const sweep::Plan& plan, const std::vector<sweep::Row>& rows, bool cosim);

/// Writes results.csv, results.json, summary.txt (and poles.csv when rows kept their poles) into
/// `dir`, each atomically. `sharded` adds shard.json ({fingerprint, total, first, last}) so that
/// merge_sweep_shards can check the pieces.
void write_sweep(const std::string& dir, const sweep::Plan& plan, const Config& base, const sweep::Result& res,
                 bool cosim, const std::string& shard_label);

/// Joins shard folders written by write_sweep into `out`: checks they come from one run (same
/// fingerprint and total) and cover it exactly once, then writes what an unsharded run writes.
/// Throws std::runtime_error naming the folder and the problem.
void merge_sweep_shards(const std::vector<std::string>& dirs, const std::string& out);

/// Plots from a written sweep folder (gnuplot): sensitivity: pole migration on the z-plane with
/// the unit circle (Fig. 4.8-4.11) and metrics versus factor; grid: a stability map of the first
/// two parameters coloured by the largest pole radius.
void plot_sweep(const std::string& dir, const sweep::Plan& plan);

}  // namespace piezo::io
