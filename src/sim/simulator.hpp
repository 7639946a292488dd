#pragma once
/// @file simulator.hpp
/// Closed-loop co-simulation: the continuous plant integrated between controller samples, the
/// digital loop (ADC -> controller -> DAC, reference and triggers) executed at each sample
/// t_n = n Ts with zero-order hold over [t_n, t_n+1). Outputs on a uniform grid independent
/// of the integrator's internal steps.

#include <string>
#include <vector>

#include "metrics/move_metrics.hpp"
#include "reference/trajectory.hpp"
#include "scenario/scenario.hpp"
#include "sim/options.hpp"
#include "sim/integrator.hpp"
#include "sim/trace.hpp"

namespace piezo::sim {

enum class Status { ok, diverged };

struct SimStats {
  long samples = 0;
  long dac_clipped = 0;       ///< samples where the DAC command was outside its range
  long dac_nonlinear = 0;     ///< samples outside the DAC's linear range
  long current_limited = 0;   ///< output rows with the amplifier at a current limit
  long amp_voltage_limited = 0;  ///< samples with the amplifier target clipped
  IntegratorStats integrator;
  double wall_s = 0.0;
};

/// Result of one run (plain data; io writes it as JSON/CSV).
struct SimResult {
  Status status = Status::ok;
  std::string message;                ///< why it stopped early, if it did
  std::vector<std::string> warnings;  ///< non-fatal observations (limits hit, ...)
  Trace trace;
  std::vector<reference::Move> moves;
  std::vector<metrics::MoveMetrics> metrics;  ///< one per move
  SimStats stats;
  double t_end_reached = 0.0;
};

/// Runs the scenario. Throws std::invalid_argument for options that cannot run (for example
/// the exact integrator with a non-linear input); divergence is reported in the result.
SimResult simulate(const Scenario& sc, const SimOptions& opt);
/// Same, reusing `out`'s buffers (no allocation once they are large enough): for loops that run
/// thousands of simulations (tune, fit, sweep).
void simulate(const Scenario& sc, const SimOptions& opt, SimResult& out);

/// Metrics of every move on a trace (the same module serves measured curves).
std::vector<metrics::MoveMetrics> evaluate_moves(const Trace& tr, const std::vector<reference::Move>& moves,
                                                 const Scenario& sc);

}  // namespace piezo::sim
