#pragma once
/// @file scenario.hpp
/// A validated scenario: everything a tool needs, in SI units. Built once from a config by
/// io::load_scenario(); every tool takes a Scenario and returns a plain result struct.

#include <optional>
#include <string>

#include "chain/signal_chain.hpp"
#include "control/controller.hpp"
#include "disturbance/disturbance.hpp"
#include "lti/analysis_options.hpp"
#include "metrics/move_metrics.hpp"
#include "model/actuator.hpp"
#include "reference/trajectory.hpp"

namespace piezo {

enum class IntegratorKind { cvode, exact };

/// Options of one simulation run (Ceres-style: plain struct, validated by validate()).
struct SimOptions {
  double t_end = 40e-3;
  double output_dt = 1e-6;
  IntegratorKind integrator = IntegratorKind::cvode;
  double rtol = 1e-6;
  double atol = 1e-8;        ///< fraction of each state's full scale
  long max_steps = 100000;   ///< per sample interval
  double divergence_factor = 100.0;
  /// Largest trace a run may hold: rows x columns x 8 bytes (256 MiB).
  static constexpr double kMaxTraceBytes = 256.0 * 1024 * 1024;
  /// Most controller samples (t_end / Ts) a run may take; bounds the work of one run.
  static constexpr double kMaxSamples = 2e6;
  /// Throws std::invalid_argument naming the offending option. With `sample_time` > 0 (the
  /// controller's Ts) the work is estimated too and a run past kMaxTraceBytes or kMaxSamples is
  /// refused before it starts, with the size it would need.
  void validate(double sample_time = 0.0) const;
};

struct Scenario {
  std::string name;
  std::string source;  ///< config file it came from (for messages)
  model::ActuatorParams actuator;
  chain::SignalChain chain;
  control::Controller controller;
  reference::Shape reference;
  reference::Triggers triggers;
  disturbance::Disturbances disturbance;
  std::optional<metrics::Hcb> hcb;
  metrics::Options metrics;
  SimOptions sim;
  lti::AnalysisOptions analysis;  ///< defaults for piezo-sim analyze
};

}  // namespace piezo
