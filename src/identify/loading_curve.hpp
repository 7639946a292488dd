#pragma once
/// @file loading_curve.hpp
/// T_em from a slow-ramp capture (ch. 3.4.2, Table 3.1): the displacement channel converted to
/// metres through the sensor's gain and offset, then fit::loading_curve on the drive voltage.

#include "fit/loading_curve.hpp"
#include "scope/capture.hpp"

namespace piezo::identify {

/// Which channels hold what, the sensor's conversion and k, SI.
struct LoadingCurveSetup {
  std::string input = "CH2";         ///< channel of the drive voltage
  std::string displacement = "CH3";  ///< channel of the displacement sensor
  double sensor_gain = 8e3;          ///< [V/m] (8 mV/um)
  double offset = 0.0;               ///< [V] sensor output at x = 0
  bool invert = false;               ///< the sensor reads -gain * x
  double stiffness = 90e6;           ///< [N/m] the actuator's k
  fit::LoadingCurveOptions fit;      ///< window, points, the standard error of k
  /// Throws std::invalid_argument naming the value ("k: expected 0 < k <= 1e6 N/um ...",
  /// "sensor gain: ...", "k standard error: ...") or the fit option.
  void validate() const;
};

/// A loading curve in SI: the drive voltage [V] and x = (y - offset) / (+-gain) [m] of the
/// displacement channel, and the capture's file name (for messages).
struct LoadingCurveData {
  std::vector<double> v, x;
  std::string file;
};
/// The capture's two channels in SI. Throws std::invalid_argument as validate() does, or naming
/// the file when input and displacement are the same channel.
LoadingCurveData loading_curve_data(const scope::Capture& c, const LoadingCurveSetup& s);

/// loading_curve_data, then fit::loading_curve. Throws
/// std::invalid_argument as validate() does, or naming the capture's file (the same channel twice, a displacement
/// that does not rise with the voltage at the top of the ramp).
fit::LoadingCurveResult loading_curve(const scope::Capture& c, const LoadingCurveSetup& s);

}  // namespace piezo::identify
