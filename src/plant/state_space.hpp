#pragma once
/// @file state_space.hpp
/// The continuous plant seen by the controller, from its output u [m] to the position it reads
/// back [m]: u -> DAC mapping V = u/x_max * v_span (5.2.2) -> level shift -> amplifier (gain,
/// first-order pole) -> R_damp + actuator (eq. 3.4, G(s) of eq. 4.2) -> sensor pole -> divider
/// pole -> ADC -> inverse of the nominal sensor gain. With x_max 'auto' its DC gain is 1: this is
/// the normalised V_max/x_max * G(s) of Table A.1. Converter limits, quantisation and current
/// limits are not part of the linear model; a hysteresis model H(q) enters linearised about the
/// operating point (hysteresis_linearisation).
///
/// The model is the one plant description (plant/plant.hpp) with a diagonal state and time
/// scaling, because the polynomial coefficients of eq. 4.2 span ~14 decades in SI units.

#include "lti/system.hpp"
#include "plant/plant.hpp"
#include "scenario/scenario.hpp"

namespace piezo::plant {

/// State-space model in scaled units: the active states of describe() (amplifier, Vc, v, x,
/// sensor, divider; the chain stages only when `chain_dynamics` and their bandwidths are finite)
/// scaled by V_ref, V_ref, w0 x_ref, x_ref, sg x_ref, dr sg x_ref (and the output-inductance
/// current, when chain.amplifier.l_out > 0, by V_ref / (R_damp + r_out); the output impedance is
/// in the model with or without `chain_dynamics`), time scaled by w0 = sqrt(k/m),
/// with V_ref the amplifier span, x_ref = T V_ref / k, sg the sensor gain and dr the divider
/// ratio. Input: the controller output u [m]; output: the sensed position [m].
/// With actuator.hysteresis, H(q) is linearised about the operating point as the small-signal
/// stiffness K of the sticking elements: H = K q + const, a series elastance added to 1/C.
lti::StateSpace plant_state_space(const Scenario& sc, bool chain_dynamics);
/// The same with the hysteresis left out (K = 0): the linear model without H.
lti::StateSpace plant_state_space(const Scenario& sc, bool chain_dynamics, bool with_hysteresis);

/// H(q) linearised for the analysis. The operating point is the start of the reference's last
/// move (trapezoid: x_high before the release; step: x0; pwl: its second-last point), reached
/// from the history's state by quasi-static monotone moves along the reference's levels from 0;
/// the elements that stick for a small move in that move's direction are those strictly inside
/// their break-away voltage and those at it on the other side (an element at +v_break sticks
/// for a falling move, slips on for a rising one).
struct HysteresisLinearisation {
  bool active = false;  ///< the scenario has a hysteresis model
  double x_op = 0.0;    ///< [m] operating position (static)
  double v_op = 0.0;    ///< [V] static drive voltage there, Vc + H
  double h_op = 0.0;    ///< [V] H(q) there
  double direction = 0.0;  ///< sign of the move the small signal continues (0: none)
  double k_stick = 0.0;    ///< [V/C] sum of k_i over the sticking elements
  int sticking = 0, elements = 0;
};
HysteresisLinearisation hysteresis_linearisation(const Scenario& sc);
/// The two-slope spring (actuator.k_compression) linearised for the analysis: the slope of the
/// side the operating point (the start of the reference's last move, as for H(q)) is on, k for
/// x > 0, k_compression for x < 0 (at x = 0 the side the move goes to). The other slope is
/// outside a small-signal model.
struct StiffnessLinearisation {
  bool active = false;       ///< the actuator's spring has two slopes
  double x_op = 0.0;         ///< [m] operating position
  double direction = 0.0;    ///< sign of the last move (0: none)
  bool compression = false;  ///< the operating point is on the compression side
  double k = 0.0;            ///< [N/m] the stiffness in the linear model
};
StiffnessLinearisation stiffness_linearisation(const Scenario& sc);
/// Adds H = K q (q = C Vc + T x) to a description's loop: the free current (V_amp - H - Vc)/R
/// loses K (C, T)/R, or the inductor's voltage K (C, T).
void add_hysteresis_stiffness(Description& d, const model::ActuatorParams& p, double K);

/// The mechanical resonance f_r = sqrt(k/m) / (2 pi) [Hz] of the actuator (eq. 3.4's spring-mass part).
double resonance_hz(const model::ActuatorParams& p);
/// The mechanical damping ratio zeta = b / (2 sqrt(k m)).
double damping_ratio(const model::ActuatorParams& p);

/// G(s) of eq. 4.2 alone, X/V_in [m/V], as a rational function in sigma = s/w0, w0 = sqrt(k/m).
lti::Rational actuator_tf(const model::ActuatorParams& p);
/// The same with the coefficients in powers of s, as eq. 4.2 prints them (num {T}, den {RCm,
/// m + RCb, T^2 R + b + RCk, k}): for display; they span ~14 decades, compute with actuator_tf.
void actuator_tf_s(const model::ActuatorParams& p, lti::Poly& num, lti::Poly& den);

}  // namespace piezo::plant
