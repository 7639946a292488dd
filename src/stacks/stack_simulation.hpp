#pragma once
/// @file stack_simulation.hpp
/// CVODE (BDF, analytic Jacobian) integration of the multi-stack stress-wave model with a sparse
/// (KLU), banded or dense direct linear solver. The state of stack i is [V_i, x_1, v_1, ..., x_E, v_E] (its
/// voltage, then its element tops bottom up), so the Jacobian is banded with half-bandwidth 2E.
/// Each switch closing is a discrete event: the integrator stops there and restarts.

#include <string>
#include <vector>

#include "solvers/termination.hpp"
#include "metrics/move_metrics.hpp"
#include "model/stack_actuator.hpp"

namespace piezo::stacks {

// The engine's names for the actuator's description (model/stack_actuator.hpp, which the
// scenario holds without this engine).
using model::StackActuator;
using Triggering = model::StackTriggering;
using LinearSolver = model::StackSolver;
using model::kMaxDenseStates;
using model::kMaxElements;
using model::kMaxStacks;
using model::kMaxStates;
inline const char* solver_name(LinearSolver s) { return model::stack_solver_name(s); }

struct StackSimOptions {
  double t_end = 1e-3;      ///< [s]
  double output_dt = 0.25e-6;  ///< [s] output grid
  double rtol = 1e-6;
  double atol = 1e-8;       ///< fraction of each state's full scale (V_supply, stroke, stroke * omega_1)
  long max_steps = 100000;  ///< CVODE mxstep between two outputs
  LinearSolver solver = LinearSolver::sparse;
  metrics::Options metrics;
};

/// Trace on the output grid: per stack its voltage, current and top displacement.
struct StackTrace {
  std::vector<double> t;
  std::vector<std::vector<double>> v;  ///< [stack][row] stack voltage [V]
  std::vector<std::vector<double>> i;  ///< [stack][row] supply current into the stack [A]
  std::vector<std::vector<double>> d;  ///< [stack][row] displacement of the stack's top [m] (d_N: actuator top)
  std::size_t size() const { return t.size(); }
};

struct StackStats {
  int states = 0, mu = 0, ml = 0;  ///< state count, upper and lower half-bandwidth of the Jacobian
  long nonzeros = 0;               ///< structural nonzeros of the Jacobian (sparse solver)
  LinearSolver solver = LinearSolver::sparse;
  long steps = 0, rhs_evals = 0, jac_evals = 0, lin_setups = 0, error_test_fails = 0, restarts = 0;
};

struct StackResult {
  /// converged when the run reached t_end, else failure (the one status vocabulary).
  solvers::Termination termination = solvers::Termination::failure;
  std::string message;  ///< why the run stopped early (empty when it reached t_end)
  bool usable() const { return solvers::usable(termination); }
  StackTrace trace;
  /// Metrics of the top displacement d_N from 0 to the full stroke, from the first switch closing
  /// (overshoot_pct is x_top_overshoot_pct); current is the supply's total, voltage its V_supply.
  metrics::MoveMetrics top;
  std::vector<double> triggers;  ///< [s] closing time per stack, bottom first
  double full_stroke = 0.0;      ///< [m] static top displacement
  double transit_time = 0.0;     ///< [s] stress wave through one stack
  double first_mode_hz = 0.0;
  double t_end_reached = 0.0;
  StackStats stats;
};

/// Largest trace a run may hold in memory (rows x (3 N + 5) doubles), as for the lumped model.
inline constexpr double kMaxTraceBytes = 256.0 * 1024 * 1024;

/// Simulates the actuator; never throws for a failing integration (ok = false, message says
/// where). Throws std::invalid_argument when the actuator or the options have a problem.
StackResult simulate(const StackActuator& a, const StackSimOptions& opt);
/// The same without the trace (metrics and stats only), for searches.
StackResult simulate_metrics(const StackActuator& a, const StackSimOptions& opt);
/// The work of one run, estimated before it starts, in state-steps: the states times the
/// integrator's steps, taken as the output rows (the integrator stops at each) but at least 3000
/// (what the ch. 7.4 runs take on any output grid). One state-step took about 0.24 us on the
/// 2-core development machine (64 stacks x 128 elements, 16 448 states, 2 950 steps: 11.5 s).
double work_estimate(const StackActuator& a, const StackSimOptions& opt);
/// Most work one run may take (state-steps): about 8 minutes at the rate above.
inline constexpr double kMaxWork = 2e9;

/// Throws std::invalid_argument naming the field when the actuator or the options cannot run
/// (work_estimate() above kMaxWork included, with the estimate in the message).
void validate(const StackActuator& a, const StackSimOptions& opt);

}  // namespace piezo::stacks
