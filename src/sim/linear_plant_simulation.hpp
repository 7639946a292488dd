#pragma once
/// @file linear_plant_simulation.hpp
/// Co-simulation of the scenario's linear plant (config key "plant": tf, zpk, ss or expr,
/// continuous or discrete) with the scenario's digital loop, in place of the physical actuator
/// and chain.
///
/// What runs: the reference and triggers at every sample t_n = n Ts, the controller through a
/// sim::SampleController, the DAC as a zero-order hold that takes the new command at
/// t_n + computation_delay, and the plant G between events by its exact ZOH solution (one
/// exponential per distinct step length, lti::hold_integrals). What does not: no chain physics.
/// The ADC and DAC are ideal (no quantisation, range, offset or sensor noise); the controller
/// reads the plant's output y in its own units and its output u is the plant's input, as in the
/// linear tools (analyze, tune: L = C(z) G_d(z)). The controller's own output limits
/// (controller.saturation) apply. A discrete plant (plant.dt = Ts) steps once per sample:
/// x[n+1] = A x[n] + B u[n], y[n] = C x[n] + D u held; it takes no computation delay.
///
/// The trace has the PA run's columns: x = x_travel = x_sensed = v_sensor = y, v_adc = the y the
/// ADC sampled last, u the controller output, v_dac = v_amp = the held plant input, v the
/// derivative dy/dt of a continuous plant (0 for a discrete one), and vc, i, p, f_ext, i_amp,
/// i_branch 0 (no electrical side). Moves and metrics are computed as for the PA.

#include "scenario/scenario.hpp"
#include "sim/options.hpp"
#include "sim/sample_controller.hpp"
#include "sim/simulator.hpp"

namespace piezo::sim {

/// Runs sc.linear_plant (which must be set) in the digital loop for opt.t_end, rows every
/// opt.output_dt, from rest (state 0). `ctrl` replaces the library controller (nullptr: the
/// scenario's controller); it is called with v_adc = y and must return the plant input u as its
/// command. Divergence (a non-finite state, |y| beyond opt.divergence_factor times the largest
/// |x_ref| so far, or an unbounded controller output) ends the run with Status::diverged.
/// Throws std::invalid_argument for a computation delay on a discrete plant. With `lean` (a
/// metrics-only run) only the rows from lean->from on are kept, the watch is fed each kept row's
/// travel and stops the run (Status::stopped) once it reports a missed limit.
void simulate_linear_plant(const Scenario& sc, const SimOptions& opt, SampleController* ctrl, SimResult& res,
                           const MetricsRun* lean = nullptr);

/// The conversions of the linear loop: identity (ADC volts are y, the DAC command is u), the
/// nominal conversions a SampleController for a linear plant is built with.
chain::SignalChain linear_plant_chain(const chain::SignalChain& chain);

}  // namespace piezo::sim
