#pragma once
/// @file discretize.hpp
/// Continuous-to-discrete conversion (Fig. A.3, Table A.1), done on the scaled state-space model:
///  - zoh:     exact for a held input, Ad/Bd from the matrix exponential of [[A, B], [0, 0]] h;
///  - tustin:  s = (2/Ts)(z-1)/(z+1), optionally prewarped so that one frequency maps exactly;
///  - matched: poles and finite zeros mapped by z = exp(s Ts), all but one zero at infinity put
///             at z = -1, low-frequency gain matched.

#include <string>

#include <Eigen/Core>

#include "lti/system.hpp"

namespace piezo::lti {

enum class Method { tustin, zoh, matched };

/// "tustin" | "zoh" | "matched"; throws std::invalid_argument naming the accepted values.
Method parse_method(const std::string& name);
std::string to_string(Method m);

struct C2dOptions {
  Method method = Method::tustin;
  double prewarp_hz = 0.0;   ///< Tustin only; 0 = no prewarping
  /// [s] input delay tau in [0, Ts]: the held input changes tau after the sample instant (the
  /// computation delay between ADC sample and DAC update). ZOH only; tustin and matched refuse
  /// a non-zero delay (they have no exact fractional-delay equivalent).
  double input_delay = 0.0;
};

/// Blocks of the Van Loan augmented exponential (Van Loan 1978) for x' = A x + B u over a step h
/// with u(s) = u0 + (u1 - u0) s/h (first-order hold; u1 = u0 is the zero-order hold):
///   x(h) = phi x(0) + gamma u0 + ramp (u1 - u0),
///   phi = e^{Ah}, gamma = int_0^h e^{As} ds B, ramp = (1/h) int_0^h e^{A(h-s)} B s ds,
/// all from one exponential of [[A h, B h, 0], [0, 0, I], [0, 0, 0]] (the ramp block is only
/// formed when `with_ramp`). This is the one matrix-exponential helper of the library.
struct HoldIntegrals {
  Eigen::MatrixXd phi, gamma, ramp;
};
HoldIntegrals hold_integrals(const Eigen::MatrixXd& A, const Eigen::MatrixXd& B, double h, bool with_ramp);

/// Discrete state space for a continuous one (scaled time) at sample time Ts [s]. Tustin and ZOH.
/// With opt.input_delay = tau > 0 (ZOH only) this is the modified z-transform of the held plant:
///   x[k+1] = Phi x[k] + Gamma1 u[k-1] + Gamma0 u[k],
///   Gamma0 = int_0^{Ts-tau} e^{As} ds B,  Gamma1 = e^{A(Ts-tau)} int_0^{tau} e^{As} ds B,
/// realised with the state augmented by u[k-1] (one more state, C extended by 0). tau = Ts is
/// one sample of delay.
StateSpace c2d(const StateSpace& continuous, double Ts, const C2dOptions& opt);
/// Discrete transfer function; every method. Throws std::invalid_argument for Ts <= 0, a
/// discrete input, or a prewarp frequency at or above Nyquist.
Rational c2d(const Rational& continuous, double Ts, const C2dOptions& opt);
/// Same, from a state-space model (keeps the better-conditioned state-space path for ZOH/Tustin).
Rational c2d_tf(const StateSpace& continuous, double Ts, const C2dOptions& opt);

/// Continuous equivalent of a discrete transfer function by the inverse Tustin map
/// z = (1 + s Ts/2)/(1 - s Ts/2), as a rational function in sigma = s/w0. Throws
/// std::invalid_argument for a continuous input or a pole at z = -1 (no equivalent).
Rational d2c_tustin(const Rational& discrete, double w0);

}  // namespace piezo::lti
