#pragma once
/// @file discretize.hpp
/// Continuous-to-discrete conversion (Fig. A.3, Table A.1), done on the scaled state-space model:
///  - zoh:     exact for a held input, Ad/Bd from the matrix exponential of [[A, B], [0, 0]] h;
///  - tustin:  s = (2/Ts)(z-1)/(z+1), optionally prewarped so that one frequency maps exactly;
///  - matched: poles and finite zeros mapped by z = exp(s Ts), all but one zero at infinity put
///             at z = -1, low-frequency gain matched.

#include <string>

#include "lti/system.hpp"

namespace piezo::lti {

enum class Method { tustin, zoh, matched };

/// "tustin" | "zoh" | "matched"; throws std::invalid_argument naming the accepted values.
Method parse_method(const std::string& name);
std::string to_string(Method m);

struct C2dOptions {
  Method method = Method::tustin;
  double prewarp_hz = 0.0;  ///< Tustin only; 0 = no prewarping
};

/// Discrete state space for a continuous one (scaled time) at sample time Ts [s]. Tustin and ZOH.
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
