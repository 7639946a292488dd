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
};

class Integrator {
 public:
  virtual ~Integrator() = default;
  /// Continue from (t, y) with the held input h, never stepping beyond t_stop. `restart` says the
  /// input or the state jumped at t (a real discontinuity): multistep history must be dropped.
  /// Without it the integrator may keep its history, since the right-hand side is continuous.
  virtual void reset(double t, const State& y, const Held& h, double t_stop, bool restart) = 0;
  /// Integrate to t_out (<= t_stop) and write the state there. Throws std::runtime_error on failure.
  virtual void advance(double t_out, State& y) = 0;
  virtual IntegratorStats stats() const = 0;
};

/// CVODE BDF, dense direct linear solver, analytic Jacobian (SUNDIALS 6.4).
std::unique_ptr<Integrator> make_cvode(const Plant& plant, const SimOptions& opt);
/// Exact propagation of the linear description: y(t+h) = Phi y + Gamma u(t) + Ramp (u(t+h) - u(t))
/// for inputs that are held or ramp linearly over the step (lti::hold_integrals). The current
/// clamp is not applied (the simulator warns when it would have been active). Throws
/// std::invalid_argument when the base vibration drives the sensor filter.
std::unique_ptr<Integrator> make_exact(const Plant& plant, const Scenario& sc);

}  // namespace piezo::sim
