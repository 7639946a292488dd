#pragma once
// Small helpers shared by the test programs.
#include <complex>
#include <exception>
#include <functional>
#include <string>

#include "config/config.hpp"
#include "control/controller.hpp"
#include "sim/simulator.hpp"

/// Simulates a loaded config with its own simulation options.
inline piezo::sim::SimResult run_config(const piezo::Config& c) { return piezo::sim::simulate(c.scenario, c.sim); }

/// The message of what f throws, or "" when it does not throw.
inline std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const std::exception& e) {
    return e.what();
  }
  return "";
}

/// H(z) of a parsed transfer function, evaluated section by section from its coefficients (not
/// through the library's own transfer-function code).
inline std::complex<double> sections_at(const piezo::control::ParsedTf& p, std::complex<double> z) {
  std::complex<double> h = p.gain;
  for (const auto& s : p.sections) {
    std::complex<double> b = 0.0, a = 0.0;
    for (int j = 0; j <= s.order; ++j) {
      b = b * z + s.b[j];
      a = a * z + s.a[j];
    }
    h *= b / a;
  }
  return h;
}
