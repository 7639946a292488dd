#pragma once
/// @file sweep.hpp
/// Runs a plan: for every variant the discretised closed loop (poles, margins, step metrics, as
/// piezo-sim analyze builds it) and, on request, the co-simulation of the full chain. Rows are
/// stored by index, so the result never depends on the thread count or on sharding.

#include <cstddef>
#include <functional>
#include <string>
#include <vector>

#include "lti/system.hpp"
#include "sweep/plan.hpp"

namespace piezo::sweep {

struct Options {
  bool cosim = false;        ///< also run the co-simulation (sim::simulate) of every variant
  bool keep_poles = false;   ///< keep every closed-loop pole (pole-migration plots)
  int threads = 0;           ///< 0: all cores
  std::size_t first = 0;     ///< index range [first, last) of Plan::size() to run (a shard)
  std::size_t last = static_cast<std::size_t>(-1);
  /// Called from one thread with (rows done, rows in range) now and then; may be empty.
  std::function<void(std::size_t, std::size_t)> progress;
};

/// One row: one variant of one controller.
struct Row {
  std::size_t index = 0;       ///< in the whole run (controller-major)
  std::size_t controller = 0;  ///< index into Plan::controllers
  Variant variant;
  std::string error;           ///< why the variant could not be evaluated (values out of range, ...)
  bool stable = false;
  double max_pole_radius = NAN;
  double max_pole_freq_hz = NAN;  ///< frequency of the pole with the largest radius
  double dominant_wn_hz = NAN, dominant_zeta = NAN;
  double gm_db = NAN, pm_deg = NAN, ms = NAN;
  double rise_s = NAN, overshoot_pct = NAN, undershoot_pct = NAN, settling_s = NAN;
  /// alpha_max of the disk margin (skew analysis.disk_skew; 0 for a loop unstable under unity feedback)
  double disk_alpha = NAN;
  // co-simulation (last move of the reference), when Options::cosim
  std::string cosim_status;
  double cosim_t_sw_s = NAN, cosim_overshoot_pct = NAN, cosim_undershoot_pct = NAN, cosim_settling_s = NAN,
         cosim_i_peak_a = NAN;
  // co-simulation with discharge branches (ch. 7.3; Plan::branches): amplifier and branch current
  // peaks (signed), energy dissipated in the branches, discharge time to 2 % of Vc
  double cosim_i_amp_peak_a = NAN, cosim_i_branch_peak_a = NAN, cosim_energy_branch_j = NAN, cosim_t_discharge_s = NAN;
  std::vector<lti::Complex> poles;  ///< z-plane, when Options::keep_poles
};

struct Result {
  std::vector<Row> rows;       ///< rows [first, last) in index order
  std::size_t total = 0;       ///< Plan::size()
  std::size_t first = 0, last = 0;
};

/// Evaluates one row (what every thread runs). Never throws for a bad variant: sets Row::error.
Row evaluate_row(const Plan& plan, const Config& base, std::size_t index, const Options& opt);

/// Runs rows [opt.first, min(opt.last, plan.size())) on opt.threads threads (OpenMP) and keeps
/// them all: for plans whose rows fit in memory (check_memory(plan, opt, true) is called first).
Result run(const Plan& plan, const Config& base, const Options& opt);

/// Receives the rows of run_streaming, in index order, on the calling thread.
using RowSink = std::function<void(Row&&)>;

/// Rows evaluated at a time by run_streaming: the bound of its reorder buffer. The same for any
/// thread count, so that the rows (and the bytes written from them) never depend on it.
inline constexpr std::size_t kStreamWindow = 4096;

/// Runs rows [opt.first, min(opt.last, plan.size())) like run(), but in windows of
/// kStreamWindow consecutive rows, each evaluated in parallel and then handed to `sink` in index
/// order, so that at most one window of rows is held. Returns the range run, [first, last).
/// An exception from `sink` stops the run and is rethrown.
std::pair<std::size_t, std::size_t> run_streaming(const Plan& plan, const Config& base, const Options& opt,
                                                  const RowSink& sink);

/// The memory a run may use, in bytes: the bound check_memory() enforces (1 GiB).
inline constexpr std::size_t kMemoryBound = std::size_t{1} << 30;

/// Peak memory of a run, estimated before it starts: the rows held (every row of the range when
/// `keep_rows`, else one stream window), the summary's records (sensitivity: one small record per
/// row), and each thread's working set (plant model, evaluator, co-simulation trace).
std::size_t memory_estimate(const Plan& plan, const Options& opt, bool keep_rows);

/// Throws std::invalid_argument ("the plan needs about 2.1 GB of memory, more than the bound of
/// 1 GiB: ...") when memory_estimate() exceeds kMemoryBound.
void check_memory(const Plan& plan, const Options& opt, bool keep_rows);

/// "3/8" -> rows of shard 3 of 8 (1-based): contiguous, in order, covering [0, total) exactly
/// once over all shards. Throws std::invalid_argument for a malformed or out-of-range shard.
std::pair<std::size_t, std::size_t> shard_rows(const std::string& shard, std::size_t total);

/// What a run is, as written beside its rows (run.json): enough to merge shards and to summarise
/// the rows without the config.
struct RunInfo {
  Mode mode = Mode::sensitivity;
  std::vector<std::string> params;   ///< canonical paths
  std::vector<std::string> units;    ///< SI unit per parameter ("" for plain numbers)
  std::vector<double> nominal;
  std::vector<std::string> controllers;
  std::string config;                ///< base config name
  std::string fingerprint;           ///< Plan::fingerprint
  std::size_t total = 0;             ///< rows of the whole run
  bool cosim = false;
  bool branches = false;             ///< Plan::branches: with cosim, the ch. 7.3 columns
  bool operator==(const RunInfo&) const = default;
};
RunInfo run_info(const Plan& plan, const Config& base, bool cosim);

/// Stability in words per controller and parameter ("notch, m: stable for 0.5 <= m/m0 <= 1.2;
/// unstable from 1.5 (pole |z| = 1.0103 at 1.69 kHz)"), from the rows of a sensitivity run; for
/// grids and Monte Carlo the stable share per controller.
std::vector<std::string> summary(const RunInfo& info, const std::vector<Row>& rows);

/// The summary of rows that arrive one at a time (streamed runs and merges): add() keeps only
/// what the summary needs (counts per controller; for sensitivity, one small record per row).
class SummaryBuilder {
 public:
  explicit SummaryBuilder(RunInfo info) : info_(std::move(info)) {}
  void add(const Row& r);
  /// The same lines as summary(info, rows) for the rows added.
  std::vector<std::string> lines() const;

 private:
  struct Slim {  ///< what the sensitivity summary reads of a row
    std::size_t controller = 0;
    int param = -1;
    double factor = 1, radius = NAN, freq_hz = NAN;
    bool ok = false;
    std::string error;
  };
  RunInfo info_;
  std::vector<Slim> slim_;
  std::vector<std::pair<std::size_t, std::size_t>> counts_;  ///< grid, Monte Carlo: (stable, total) per controller
};

}  // namespace piezo::sweep
