#pragma once
/// @file analysis_options.hpp
/// Options of one linear analysis (config section "analysis", CLI flags of piezo-sim analyze).

#include "lti/discretize.hpp"
#include "lti/system.hpp"

namespace piezo::lti {

struct AnalysisOptions {
  /// discrete: C(z) G_d(z) at the controller rate; continuous: C(s) G(s) with C(s) the
  /// inverse-Tustin equivalent of C(z) (no controller delay allowed).
  Domain domain = Domain::discrete;
  Method method = Method::tustin;   ///< how G(s) becomes G_d(z) (Table A.1 uses Tustin)
  double prewarp_hz = 0.0;          ///< Tustin prewarp frequency, 0 = none
  bool chain_dynamics = true;       ///< include amplifier / sensor / divider poles
  int plant_delay_samples = 0;      ///< extra delay on the plant, beyond the controller's own
  double f_min_hz = 1.0;            ///< Bode grid
  double f_max_hz = 0.0;            ///< 0: just below Nyquist (discrete) or 100 kHz (continuous)
  int bode_points = 0;              ///< 0: no Bode data
  double step_duration = 10e-3;     ///< [s] closed-loop step response window
  double settling_band = 0.02;
  bool root_locus = false;          ///< closed-loop poles of k C G over a gain range
  double rl_gain_min = 0.01, rl_gain_max = 100.0;
  int rl_points = 200;
  bool operator==(const AnalysisOptions&) const = default;

  /// Throws std::invalid_argument naming the offending option.
  void validate() const;
};

}  // namespace piezo::lti
