#pragma once
/// @file plant.hpp
/// The one linear description of the continuous plant: amplifier stage, R_damp + actuator
/// (eq. 3.4, 5.1-5.2), sensor and divider, in SI units,
///
///   y' = A y + B u,   outputs = C y + D u,
///
/// with states y = [V_amp, Vc, v, x, V_sensor, V_divider, I_out] and inputs u = [V, F_ext, 1, x_base]
/// (V: the driving voltage, see InputAt; 1: carries the sensor offset; x_base: base vibration
/// added to the measured position). I_out is the drive-loop current through the amplifier's
/// output inductance (active only with chain.amplifier.l_out > 0; otherwise the current is
/// algebraic, eq. 5.1). A stage that is ideal (bandwidth 0) or switched off has an
/// inactive state (zero row and column, `active[i] == false`); its value is an output computed
/// algebraically. The simulator's right-hand side and Jacobian, the exact propagation and the
/// scaled state space of the linear analysis are all derived from this description; the
/// non-linear parts (amplifier current clamp, hysteresis slot H(q) of eq. 5.1) are corrections
/// on top of it (sim/plant.hpp).

#include <array>

#include <Eigen/Core>

#include "chain/signal_chain.hpp"
#include "model/actuator.hpp"

namespace piezo::plant {

constexpr int kStates = 7;
enum StateIndex : int { kVamp = 0, kVc = 1, kVel = 2, kPos = 3, kVsen = 4, kVdiv = 5, kIout = 6 };
constexpr int kInputs = 4;
enum InputIndex : int { kInV = 0, kInForce = 1, kInOne = 2, kInBase = 3 };
constexpr int kOutputs = 9;
enum OutputIndex : int {
  kOutX = 0,        ///< x, load-top displacement [m]
  kOutTravel = 1,   ///< x + x_base, the measured travel [m]
  kOutVel = 2,      ///< v [m/s]
  kOutVamp = 3,     ///< voltage in front of R_damp (amplifier output) [V]
  kOutVc = 4,       ///< voltage on the piezo capacitance [V]
  kOutCurrent = 5,  ///< actuator current I = (V_amp - Vc)/(R + r_out), or the state I_out with an
                    ///< output inductance (terminals: T v) [A], linear part
  kOutVsensor = 6,  ///< sensor output [V]
  kOutVadc = 7,     ///< divider output = ADC input [V] (before quantisation)
  kOutXsensed = 8,  ///< ADC input through the nominal chain inverse (position_from_adc) [m]
};

using StateVector = Eigen::Matrix<double, kStates, 1>;
using StateMatrix = Eigen::Matrix<double, kStates, kStates>;
using InputVector = Eigen::Matrix<double, kInputs, 1>;
using InputMatrix = Eigen::Matrix<double, kStates, kInputs>;
using OutputVector = Eigen::Matrix<double, kOutputs, 1>;
// Row-major: single outputs are read row by row in the hot loops.
using OutputMatrix = Eigen::Matrix<double, kOutputs, kStates, Eigen::RowMajor>;
using FeedthroughMatrix = Eigen::Matrix<double, kOutputs, kInputs, Eigen::RowMajor>;

/// Where the driving voltage V (input 0) enters.
enum class InputAt {
  /// V is the amplifier's target voltage (gain already applied): the amplifier's first-order
  /// stage (if its bandwidth is finite) lies between V and R_damp. The digital loop drives this.
  amplifier_target,
  /// V is the amplifier's output voltage in front of R_damp (a measured V_amp): the amplifier
  /// stage is bypassed; Vc' = (V - Vc)/(RC) - (T/C) v.
  amplifier_output,
  /// V is imposed across the actuator's electrical port (probe on the actuator, after R_damp):
  /// Vc = V, R_damp and the amplifier are bypassed; m v' = T V - b v - k x + F. The current is
  /// I = T v + C dV/dt; the C dV/dt part depends on the input's slope and is added by the driver.
  terminals,
};

struct Description {
  StateMatrix A = StateMatrix::Zero();
  InputMatrix B = InputMatrix::Zero();
  OutputMatrix C = OutputMatrix::Zero();
  FeedthroughMatrix D = FeedthroughMatrix::Zero();
  std::array<bool, kStates> active{};  ///< states with dynamics (others stay constant)
  InputAt at = InputAt::amplifier_target;
  double w_amp = 0.0, w_sensor = 0.0, w_divider = 0.0;  ///< stage bandwidths [rad/s] in the model, 0 = ideal
  /// Series resistance of the drive loop, R_damp + r_out [Ohm] (R_damp alone where the input
  /// bypasses the amplifier), and the amplifier's output inductance [H] (0: I is algebraic).
  double r_loop = 0.0, l_out = 0.0;

  /// All outputs at state y and input u.
  OutputVector outputs(const StateVector& y, const InputVector& u) const { return C * y + D * u; }
  /// One output.
  double output(int which, const StateVector& y, const InputVector& u) const {
    return C.row(which).dot(y) + D.row(which).dot(u);
  }
  /// Steady state for a constant input (A y + B u = 0 on the active states; inactive states 0).
  StateVector equilibrium(const InputVector& u) const;
  /// Number of active states.
  int order() const;
};

/// Builds the description. `chain` supplies the amplifier, sensor and divider stages; a stage
/// with bandwidth 0 is ideal (algebraic), a switched-off sensor or divider passes its input
/// through (gain 1, no offset). The amplifier's output impedance (r_out, l_out) is part of the
/// amplifier: it is in the loop for amplifier_target and bypassed with the amplifier otherwise.
Description describe(const model::ActuatorParams& p, const chain::SignalChain& chain,
                     InputAt at = InputAt::amplifier_target);

/// Input vector [V, F, 1, x_base].
inline InputVector input(double v, double force, double x_base = 0.0) {
  InputVector u;
  u << v, force, 1.0, x_base;
  return u;
}

}  // namespace piezo::plant
