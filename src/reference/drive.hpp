#pragma once
/// @file drive.hpp
/// A sampled voltage waveform that drives the plant instead of the digital loop (a measured
/// amplifier output or actuator-terminal voltage replayed through the model).

#include <cstddef>
#include <string>
#include <vector>

namespace piezo::reference {

/// How the waveform is read between its samples.
enum class DriveHold {
  linear,  ///< linear interpolation (first-order hold), continuous in time
  zoh,     ///< each value held until the next sample (zero-order hold)
};

/// Where the voltage is applied (see plant::InputAt).
enum class DriveAt {
  amplifier_output,  ///< in front of R_damp; the amplifier stage is bypassed
  terminals,         ///< across the actuator's electrical port (R_damp bypassed, Vc = V)
};

struct Drive {
  std::vector<double> t;  ///< [s], strictly increasing, at least two samples
  std::vector<double> v;  ///< [V]
  DriveHold hold = DriveHold::linear;
  DriveAt at = DriveAt::amplifier_output;
  std::string file;       ///< the CSV it was read from (absolute), for writers; empty if built in code

  /// V(t): before t.front() the first value, after t.back() the last one.
  double value(double tq) const;
  /// dV/dt on the segment that starts at or before tq (right derivative); 0 when held or outside.
  double slope(double tq) const;
  /// Index i of the segment [t[i], t[i+1]) that contains tq (clamped to 0 .. size-2).
  std::size_t segment(double tq) const;
  /// Throws std::invalid_argument naming what is wrong ("drive: ...").
  void validate() const;
  bool operator==(const Drive&) const = default;
};

}  // namespace piezo::reference
