#pragma once
/// @file state_space.hpp
/// The continuous plant seen by the controller, from its output u [m] to the position it reads
/// back [m]: u -> DAC mapping V = u/x_max * v_span (5.2.2) -> level shift -> amplifier (gain,
/// first-order pole) -> R_damp + actuator (eq. 3.4, G(s) of eq. 4.2) -> sensor pole -> divider
/// pole -> ADC -> inverse of the nominal sensor gain. With x_max 'auto' its DC gain is 1: this is
/// the normalised V_max/x_max * G(s) of Table A.1. Converter limits, quantisation, current
/// limits and hysteresis are not part of the linear model.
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
lti::StateSpace plant_state_space(const Scenario& sc, bool chain_dynamics);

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
