#pragma once
/// @file scenario.hpp
/// A validated scenario: the physical system (actuator, signal chain), the controller as designed,
/// the reference, the disturbances and the metric settings, in SI units. Tool options (simulation,
/// analysis) are not part of it: config/config.hpp bundles them with it.

#include <optional>
#include <string>
#include <vector>

#include "chain/signal_chain.hpp"
#include "control/controller.hpp"
#include "disturbance/disturbance.hpp"
#include "metrics/move_metrics.hpp"
#include "model/actuator.hpp"
#include "reference/drive.hpp"
#include "reference/trajectory.hpp"
#include "stacks/stack_simulation.hpp"

namespace piezo {

struct Scenario {
  std::string name;
  std::string source;  ///< config file it came from (for messages)
  model::ActuatorParams actuator;  ///< the true plant
  /// The signal chain. `chain.x_max` is what the controller assumes (its x -> V map): fixed when
  /// the scenario is built, it does not follow later changes of the plant (section 4.3).
  chain::SignalChain chain;
  control::Controller controller;  ///< built from its design (controller.design())
  reference::Shape reference;
  reference::TriggerSettings triggers;  ///< as configured; resolved_triggers() is what runs
  disturbance::Disturbances disturbance;
  std::optional<metrics::Hcb> hcb;
  metrics::Options metrics;

  /// reference.type "drive": a sampled voltage replayed through the plant instead of the digital
  /// loop (controller, reference and triggers unused).
  std::optional<reference::Drive> drive;

  /// A multi-stack actuator (ch. 7.4) charged open loop by switched DC supplies. When set, the
  /// lumped actuator, chain, controller, reference and disturbances are unused (and not in the
  /// config); `piezo-sim run` integrates the stress-wave model instead.
  std::optional<stacks::StackActuator> stacks;
  stacks::LinearSolver stack_solver = stacks::LinearSolver::sparse;  ///< stacks.linear_solver

  /// The SAFETY/CHARGE/RELEASE schedule the controller sees (explicit signals, else the trapezoid's).
  reference::Triggers resolved_triggers() const { return triggers.resolve(reference); }
  /// Every problem that would stop a tool, one line each ("actuator.m: expected > 0 kg"); empty
  /// when the scenario can run. Does not throw.
  std::vector<std::string> problems() const;
  /// Equal physics, controller design, reference and settings (name and source are ignored).
  bool same_as(const Scenario& o) const;
};

}  // namespace piezo
