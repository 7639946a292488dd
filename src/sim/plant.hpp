#pragma once
/// @file plant.hpp
/// Continuous part of the loop: amplifier, R_damp + actuator (eq. 3.4 / 5.1-5.2), sensor and
/// divider, as one 6-state ODE with the amplifier target voltage held by the DAC (ZOH).
/// States: [V_amp, Vc, v, x, V_sensor, V_divider]. Disabled or ideal stages keep a zero
/// derivative and are evaluated algebraically.

#include <cmath>

#include <Eigen/Core>

#include "scenario/scenario.hpp"

namespace piezo::sim {

constexpr int kStates = 6;
using State = Eigen::Matrix<double, kStates, 1>;
using StateMatrix = Eigen::Matrix<double, kStates, kStates>;
/// Inputs of the linear form: [V_target, F_ext, 1] (the last column carries the sensor offset).
using InputMatrix = Eigen::Matrix<double, kStates, 3>;
enum : int { kVamp = 0, kVc = 1, kVel = 2, kPos = 3, kVsen = 4, kVdiv = 5 };

/// Values held between two samples (the ZOH input and the disturbance state).
struct Held {
  double v_target = 0.0;   ///< amplifier target voltage [V]
  double base_t0 = -1.0;   ///< base-vibration start (negative: not started)
};

class Plant {
 public:
  explicit Plant(const Scenario& sc);

  /// dy/dt at time t with the held input.
  void derivatives(double t, const State& y, const Held& h, State& dy) const;
  /// Analytic Jacobian d(dy/dt)/dy (depends on y only through the current limit).
  void jacobian(const State& y, StateMatrix& J) const;
  /// Affine form dy/dt = A y + B [V_target, F_ext, 1], exact without current limiting.
  void linear(StateMatrix& A, InputMatrix& B) const;

  /// Actuator current (V_amp - H - Vc)/R, clipped to the amplifier current limits.
  double current(const State& y) const;
  /// True when the unclipped current is beyond a limit.
  bool current_limited(const State& y) const;
  double measured_position(double t, const State& y, const Held& h) const;
  double sensor_output(double t, const State& y, const Held& h) const;
  double adc_input(double t, const State& y, const Held& h) const;
  /// Typical magnitude of each state (absolute tolerances, divergence checks).
  State scale() const;
  /// Rest state: actuator at 0 V and x = 0, sensor and divider filters at their equilibrium.
  State initial_state() const;
  /// Puts an ideal amplifier's output on its target (called at each sample).
  void settle_ideal_states(State& y, const Held& h) const;

 private:
  model::ActuatorParams p_;
  chain::SignalChain c_;
  disturbance::Disturbances d_;
  double wa_ = 0.0, ws_ = 0.0, wd_ = 0.0;  // stage bandwidths [rad/s], 0 = ideal
  double i_hi_ = HUGE_VAL, i_lo_ = -HUGE_VAL;
};

}  // namespace piezo::sim
