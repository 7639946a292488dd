#pragma once
/// @file integrator.hpp
/// Continuous-time integrators for the plant between two discrete events. As in Drake's
/// simulator, an integrator never steps past the next event: the caller resets it at every
/// controller sample (and every disturbance breakpoint) and asks for states up to that time.

#include <memory>
#include <string>

#include "sim/options.hpp"
#include "sim/plant.hpp"

namespace piezo::sim {

struct IntegratorStats {
  long steps = 0, rhs_evals = 0, jac_evals = 0, error_test_fails = 0, restarts = 0;
  long lin_setups = 0;  ///< linear-solver setups (LU factorisations of I - gamma J)
  long limit_corners = 0;  ///< amplifier current-limit crossings located by root finding
  long slip_changes = 0;   ///< MRC element stick/slip changes (hysteresis) located by root finding
  long spring_changes = 0; ///< two-slope spring side changes (x = 0, actuator.k_compression) located by root finding
};

/// What happened at t when the integrator is reset.
enum class Jump {
  none,    ///< nothing: the right-hand side continues unchanged (a new stop time only)
  target,  ///< only the held amplifier target V changed; the amplifier output V_amp is continuous
  other,   ///< any other discontinuity (the start, a force breakpoint, the base vibration's start,
           ///< a held drive sample): multistep history must be dropped
};

class Integrator {
 public:
  virtual ~Integrator() = default;
  /// Continue from (t, y) with the held input h, never stepping beyond t_stop. `jump` says what
  /// changed at t; with Jump::none the integrator keeps its history (the right-hand side is
  /// continuous), with Jump::other it drops it. CVODE keeps it at Jump::target while the plant is
  /// linear and restarts there otherwise (see make_cvode); the exact path needs no history.
  virtual void reset(double t, const State& y, const Held& h, double t_stop, Jump jump) = 0;
  /// Integrate to t_out (<= t_stop) and write the state there. Throws std::runtime_error on failure.
  virtual void advance(double t_out, State& y) = 0;
  virtual IntegratorStats stats() const = 0;
  /// The hysteresis state (MRC element modes and slips) at the last state advance() wrote, or
  /// nullptr when the integrator does not follow H(q) (the plant has none, or the exact path).
  virtual const HystState* hysteresis() const { return nullptr; }
  /// Sets the hysteresis state before the first reset (a start from a stated history).
  virtual void set_hysteresis(const HystState&) {}
};

/// CVODE BDF, dense direct linear solver, analytic Jacobian (SUNDIALS 6.4), the amplifier's
/// current limits as root functions (the mode switches at each crossing, CVODE restarts at the
/// corner). Over each held interval the whole linear description is integrated in closed form:
/// phi(t) is the exact ZOH solution of phi' = A phi + B u0 from the anchor state (the exact
/// path's propagators at output times, their modal form in between), and CVODE integrates the
/// remainder w = y - phi with w' = f(t, w + phi) - phi'. The change of variables is exact; while
/// no limit, branch or isolation switch is active, w' = A w + B (u - u0) and w stays 0 for held
/// inputs. Ramped and interpolated drives (or a defective A) fall back to CVODE on y. See
/// docs/model.md, "CVODE formulation".
std::unique_ptr<Integrator> make_cvode(const Plant& plant, const SimOptions& opt);
/// Exact propagation of the linear description: y(t+h) = Phi y + Gamma u(t) + Ramp (u(t+h) - u(t))
/// for inputs that are held or ramp linearly over the step (lti::hold_integrals). The current
/// clamp is not applied (the simulator warns when it would have been active). Throws
/// std::invalid_argument when the base vibration drives the sensor filter.
std::unique_ptr<Integrator> make_exact(const Plant& plant, const Scenario& sc);
class HoldCache;
/// The same with the propagators kept in `cache` (built with_ramp for the plant's A and B),
/// which outlives the integrator: repeated runs of one plant compute each exponential once.
std::unique_ptr<Integrator> make_exact(const Plant& plant, const Scenario& sc, HoldCache& cache);

/// Classical RK4 with the fixed step h (shortened to land on every output and stop time), the
/// current clamp inside the right-hand side: the slow independent reference for CVODE's limit
/// corners (simulation.integrator "rk4", step simulation.max_step).
std::unique_ptr<Integrator> make_fixed_rk4(const Plant& plant, double h);

}  // namespace piezo::sim
