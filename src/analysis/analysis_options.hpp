#pragma once
/// @file analysis_options.hpp
/// Options of one linear analysis (config section "analysis", CLI flags of piezo-sim analyze),
/// split into what the loop is (LoopOptions: changes G_d(z) and so every number) and what to
/// report about it (ReportOptions: windows, grids and bands of the outputs).

#include "lti/discretize.hpp"
#include "lti/system.hpp"

namespace piezo::analysis {

/// What the analysed loop is: how the plant is modelled and discretised.
struct LoopOptions {
  /// discrete: C(z) G_d(z) at the controller rate; continuous: C(s) G(s) with C(s) the
  /// inverse-Tustin equivalent of C(z) (no controller delay allowed).
  lti::Domain domain = lti::Domain::discrete;
  lti::Method method = lti::Method::tustin;  ///< how G(s) becomes G_d(z) (Table A.1 uses Tustin)
  double prewarp_hz = 0.0;                   ///< Tustin prewarp frequency, 0 = none
  bool chain_dynamics = true;                ///< include amplifier / sensor / divider poles
  int plant_delay_samples = 0;               ///< extra delay on the plant, beyond the controller's own
  bool operator==(const LoopOptions&) const = default;

  /// Throws std::invalid_argument naming the offending option ("analysis.<key>: ...").
  void validate() const;
};

/// What to report about the loop: time-response windows, the Bode grid and the root locus. The
/// settling band is the scenario's own (Scenario::metrics.settling_band), stored there once.
struct ReportOptions {
  double step_duration = 10e-3;  ///< [s] window of the unit step and of the reference-move response
  /// [s] the reference moves considered end here (the config's simulation.t_end): the
  /// reference-move response follows the last move that starts before it, as the co-simulation does.
  double reference_end = 40e-3;
  double f_min_hz = 1.0;         ///< Bode grid
  double f_max_hz = 0.0;         ///< 0: just below Nyquist (discrete) or 100 kHz (continuous)
  int bode_points = 0;           ///< 0: no Bode data
  bool root_locus = false;       ///< closed-loop poles of k C G over a gain range
  double rl_gain_min = 0.01, rl_gain_max = 100.0;
  int rl_points = 200;
  /// Skew sigma in [-1, 1] of the reported disk margin (lti/disk_margin.hpp): 0 balanced,
  /// -1 T-based, +1 S-based.
  double disk_skew = 0.0;
  bool operator==(const ReportOptions&) const = default;

  /// Throws std::invalid_argument naming the offending option ("analysis.<key>: ...").
  void validate() const;
};

/// Both halves, as the config's "analysis" section holds them.
struct AnalysisOptions {
  LoopOptions loop;
  ReportOptions report;
  bool operator==(const AnalysisOptions&) const = default;
  /// loop.validate() then report.validate().
  void validate() const;
};

}  // namespace piezo::analysis
