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
#include "sim/drive.hpp"
#include "sim/options.hpp"

namespace piezo {

// The simulation options live in sim/options.hpp; these names keep older call sites compiling.
using sim::IntegratorKind;
using sim::SimOptions;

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
  /// reference.type "drive": a sampled voltage replayed through the plant instead of the digital
  /// loop (controller, reference and triggers unused).
  std::optional<sim::Drive> drive;
  sim::SimOptions sim;  ///< the loader's simulation options (simulate(sc) uses them)
  lti::AnalysisOptions analysis;  ///< defaults for piezo-sim analyze
};

}  // namespace piezo
