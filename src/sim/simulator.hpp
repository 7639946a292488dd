#pragma once
/// @file simulator.hpp
/// The event loop. Closed loop: the continuous plant integrated between controller samples, the
/// digital loop (ADC -> controller -> DAC, reference and triggers) executed at each sample
/// t_n = n Ts; the DAC updates at t_n + computation_delay (an event inside the interval, where
/// the integrator stops and restarts) and holds until the next update. Driven runs: a sampled
/// voltage (sim::Drive) replaces the digital loop. Outputs on a uniform grid (simulate) or at
/// requested times (run_driven), independent of the integrator's internal steps.

#include <memory>
#include <span>
#include <string>
#include <vector>

#include "solvers/resolved.hpp"
#include "solvers/termination.hpp"
#include "metrics/move_metrics.hpp"
#include "reference/trajectory.hpp"
#include "scenario/scenario.hpp"
#include "sim/options.hpp"
#include "sim/sample_controller.hpp"
#include "sim/integrator.hpp"
#include "sim/trace.hpp"

namespace piezo::sim {

enum class Status {
  ok,
  diverged,  ///< the state or the controller grew without bound, or the integrator failed
  refused,   ///< the integrator cannot follow the scenario from some time on (exact path at a current limit)
  stopped,   ///< a metrics-only run stopped early: its watch reported a missed limit (MetricsRun)
};

struct SimStats {
  long samples = 0;
  long dac_clipped = 0;       ///< samples where the DAC command was outside its range
  long dac_nonlinear = 0;     ///< samples outside the DAC's linear range
  long current_limited = 0;   ///< output rows with the amplifier at a current limit
  long amp_voltage_limited = 0;  ///< samples with the amplifier target clipped
  IntegratorStats integrator;  ///< summed over the integrators used
  long segments_exact = 0;    ///< integration segments (between events) whose rows the exact path gave
  long segments_cvode = 0;    ///< ... and CVODE (integrator auto: where a limit, branch, H(q) or the compression side was active)
  long handovers = 0;         ///< integrator auto: exact -> CVODE switches
  long chops = 0;             ///< times the amplifier chopped its sink current (chain.amplifier.chop_slew)
  double wall_s = 0.0;
};

/// Result of one run (plain data; io writes it as JSON/CSV).
struct SimResult {
  Status status = Status::ok;
  std::string message;                ///< why it stopped early, if it did
  /// The status in the one vocabulary: ok -> converged, stopped -> stopped, diverged and
  /// refused -> failure.
  solvers::Termination termination() const {
    return status == Status::ok ? solvers::Termination::converged
           : status == Status::stopped ? solvers::Termination::stopped
                                       : solvers::Termination::failure;
  }
  bool usable() const { return solvers::usable(termination()); }
  std::vector<std::string> warnings;  ///< non-fatal observations (limits hit, ...)
  Trace trace;
  std::vector<reference::Move> moves;
  std::vector<metrics::MoveMetrics> metrics;  ///< one per move
  SimStats stats;
  double t_end_reached = 0.0;
  /// simulation.integrator as given and the path the run took: "exact", "cvode", "rk4", or for
  /// auto "exact", "cvode" or "exact+cvode" (CVODE where a limit, branch, H(q) or the spring's
  /// compression side was active).
  solvers::Resolved integrator;
};

/// Runs the scenario with the given options: the digital loop, or the scenario's drive when it
/// has one (reference.type "drive"; then x_ref is the static displacement T/k V of the drive
/// voltage, u and v_dac are 0, x_sensed and v_adc are the unquantised chain outputs, and the
/// moves are those of drive_moves()). Throws std::invalid_argument for
/// options that cannot run (for example the exact integrator with a base vibration through the
/// sensor filter); divergence is reported in the result. Reuses `out`'s buffers (no trace
/// allocation once they are large enough): for loops that run thousands of simulations.
void simulate(const Scenario& sc, const SimOptions& opt, SimResult& out);
/// The same into a fresh result.
SimResult simulate(const Scenario& sc, const SimOptions& opt);
/// The same with `ctrl` in place of the scenario's library controller at every sample (the
/// scenario's computation_delay still places the DAC update; delay_samples belongs to `ctrl`).
/// A drive scenario does not use it. `ctrl` is reset first.
void simulate(const Scenario& sc, const SimOptions& opt, SampleController& ctrl, SimResult& out);
/// nullptr: the library controller (the first overload).
void simulate(const Scenario& sc, const SimOptions& opt, SampleController* ctrl, SimResult& out);

/// A metrics-only run (the tune's co-simulation stage): the same event loop, integrators and
/// output grid as simulate(), so the moves' metrics are the same numbers, but the trace keeps
/// only the rows from `from` on and only the columns metrics::evaluate reads (t, x_travel, i,
/// v_amp; vc, i_amp and i_branch where the row is not computed by projection; the others stay
/// empty), and only the moves that start at or after `from` are evaluated. With a watch, the run stops (Status::stopped, the watch says which limit)
/// once the watch, fed every kept row's travel, reports a missed limit.
class RunCache;
/// Propagators kept across metrics-only runs (the exponentials per step length of one plant,
/// recomputed when the plant changes): the tune co-simulates thousands of controllers on one.
std::shared_ptr<RunCache> make_run_cache();
struct MetricsRun {
  double from = 0.0;                    ///< [s] rows before this time are not kept
  metrics::MissWatch* watch = nullptr;  ///< optional; fed (t, x_travel) of every kept row
  std::shared_ptr<RunCache> cache;      ///< optional (make_run_cache); not shared between threads
};
void simulate(const Scenario& sc, const SimOptions& opt, SimResult& out, const MetricsRun& lean);

/// The moves of a drive, for the metrics: between consecutive plateaus (runs within 0.5 % of the
/// drive's range lasting >= 2 % of its duration; the first and last runs always count), from the
/// end of one plateau to the next, levels mapped to static displacements x_per_volt V + x_offset.
std::vector<reference::Move> drive_moves(const Drive& d, double x_per_volt, double x_offset);

/// Result of a driven run: the outputs at the requested times.
struct DrivenRun {
  Status status = Status::ok;
  std::string message;            ///< why it stopped early, if it did
  std::vector<double> t;          ///< [s] the requested times
  std::vector<double> x;          ///< [m] load-top displacement
  std::vector<double> x_sensed;   ///< [m] sensor + divider (gain, offset, bandwidths) through the nominal inverse
  std::vector<double> current;    ///< [A] actuator current (terminals: T v + C dV/dt)
  std::vector<double> vc;         ///< [V] piezo capacitance voltage
  long current_over_limit = 0;    ///< outputs with the current beyond the amplifier's limits (not clipped)
  IntegratorStats stats;
  solvers::Resolved integrator;   ///< as given and used ("exact", or "cvode" where H(q) is active)
};

/// Replays a sampled voltage through the plant: from the equilibrium at the drive's first value
/// (and F_ext at the start), at min(drive.t.front(), t_out.front()), to t_out.back(). Exact
/// propagation (integrator exact: first-order-hold discretisation per drive segment, Phi/Gamma
/// cached per step length, so outputs on the drive's own grid cost one exponential) or CVODE
/// (integrator cvode). The amplifier's current limits do not apply (the voltage is imposed); the
/// controller, reference and triggers are not used. `t_out` must be non-decreasing. Reuses
/// `out`'s buffers. Throws std::invalid_argument on a bad drive, t_out or options.
void run_driven(const Scenario& sc, const Drive& drive, std::span<const double> t_out, const SimOptions& opt,
                DrivenRun& out);
DrivenRun run_driven(const Scenario& sc, const Drive& drive, std::span<const double> t_out, const SimOptions& opt);

/// Metrics of every move on a trace (the same module serves measured curves).
std::vector<metrics::MoveMetrics> evaluate_moves(const Trace& tr, const std::vector<reference::Move>& moves,
                                                 const Scenario& sc);

}  // namespace piezo::sim
