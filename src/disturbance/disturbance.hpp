#pragma once
/// @file disturbance.hpp
/// Disturbances outside the model: base vibration added to the measured position (ch. 3.3,
/// Fig. 5.10: 200 Hz, 5 um peak-to-peak, starting at release) and an external force F_ext(t).

#include <optional>
#include <vector>

#include "reference/trajectory.hpp"

namespace piezo::disturbance {

/// x_base(t) = A_pp/2 * sin(2 pi f (t - t0) + phase) * exp(-(t - t0)/decay) for t >= t0.
struct BaseVibration {
  double frequency = 200.0;
  double amplitude_pp = 5e-6;
  bool start_at_release = true;  ///< t0 = release time (set during the run)
  double start = 0.0;            ///< t0 when not started at release
  double decay = 0.0;            ///< 0 = no decay
  double phase_rad = 0.0;
  double at(double t, double t0) const;
  bool operator==(const BaseVibration&) const = default;
};

/// F_ext(t): constant, step, or piecewise-linear.
struct Force {
  enum class Kind { constant, step, pwl };
  Kind kind = Kind::constant;
  double value = 0.0;
  double t = 0.0;
  reference::Pwl curve;  ///< pwl: t [s] -> F [N]
  double at(double t) const;
  /// Times where F_ext or its slope jumps; the integrator stops there.
  std::vector<double> breakpoints() const;
  /// True when F_ext is piecewise constant (the exact-ZOH path then stays exact).
  bool piecewise_constant() const { return kind != Kind::pwl; }
  bool operator==(const Force&) const = default;
};

struct Disturbances {
  std::optional<BaseVibration> base;
  std::optional<Force> force;
  bool operator==(const Disturbances&) const = default;
};

}  // namespace piezo::disturbance
