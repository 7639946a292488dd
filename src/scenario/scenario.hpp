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
#include "lti/system.hpp"
#include "metrics/move_metrics.hpp"
#include "model/actuator.hpp"
#include "model/stack_actuator.hpp"
#include "reference/drive.hpp"
#include "reference/trajectory.hpp"

namespace piezo {

/// A linear plant given directly (config key "plant": tf, zpk, ss or expr), standing in for the
/// physical actuator and chain in the linear tools (analyze, tune). Its input is what the
/// controller outputs, its output what the controller reads.
struct LinearPlant {
  std::string type;  ///< "tf" | "zpk" | "ss" | "expr" | "frd", as configured
  /// G(s) in sigma = s/w0 (continuous; w0 the geometric mean of the pole magnitudes, 1 without
  /// poles) or G(z) at Ts (discrete, "dt").
  lti::Rational G;
  /// The config's "plant" section as given (JSON text, quantities in SI), written back by the
  /// config writer (with the coefficients below as they are now).
  std::string config;
  /// A "tf" plant's coefficients as configured (descending powers of s, or of z with "dt"): the
  /// parameters plant.num[i] and plant.den[i]; empty for the other types.
  std::vector<double> num, den;
  /// Recomputes G (and the config text) from num and den after a change of a coefficient, in
  /// G's domain and sample time. Throws std::invalid_argument (the plant is then unchanged) for
  /// an invalid function (a zero leading denominator coefficient, an improper one).
  void set_coefficients(const std::vector<double>& num, const std::vector<double>& den);
  /// A measured frequency response (type "frd"): frequencies [Hz] and G there (continuous,
  /// G(j 2 pi f)). Such a plant has no model: G above is unused, and only analyze's margins and
  /// sensitivity peaks take it (analysis::analyze_frd).
  std::vector<double> frd_f_hz;
  std::vector<lti::Complex> frd_G;
  bool measured() const { return type == "frd"; }
  /// Throws std::invalid_argument, one line naming `what` (e.g. "piezo-sim run"), when the plant
  /// is measured data: what needs a model (poles, step, run, tune, sweep) cannot use it.
  void require_model(const std::string& what) const;
  bool operator==(const LinearPlant& o) const {
    return type == o.type && G.num == o.G.num && G.den == o.G.den && G.domain == o.G.domain && G.Ts == o.G.Ts &&
           G.w0 == o.G.w0 && frd_f_hz == o.frd_f_hz && frd_G == o.frd_G;
  }
};

/// What stands for the actuator of a scenario. The config decides it: a `stacks` section makes a
/// multi-stack scenario, a `plant` key a linear-plant one, neither the lumped model. Each engine
/// sits behind the kind: sim::simulate and the linear tools for `lumped`, stacks::simulate for
/// `stacks`, analysis and tune for `linear_plant`.
enum class ActuatorKind {
  lumped,        ///< the ch. 3 lumped model (`Scenario::actuator`) in its chain and digital loop
  stacks,        ///< a multi-stack stress-wave actuator (ch. 7.4, `Scenario::stacks`), open loop
  linear_plant,  ///< a given linear plant (`Scenario::linear_plant`) in place of actuator and chain
};
/// "lumped", "stacks" or "linear plant".
const char* to_string(ActuatorKind k);

/// G of a linear plant from its numerator and denominator in descending powers: continuous
/// (dt = 0; scaled as lti::from_s_coefficients) or discrete at dt (denominator monic). Throws
/// std::invalid_argument as lti::Rational::validate.
lti::Rational linear_plant_function(const lti::Poly& num, const lti::Poly& den, double dt);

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

  /// The linear plant of the config's "plant" key; when set, analyze and tune use it instead of
  /// the actuator and chain (which keep their defaults and are not used by them).
  std::optional<LinearPlant> linear_plant;

  /// reference.type "drive": a sampled voltage replayed through the plant instead of the digital
  /// loop (controller, reference and triggers unused).
  std::optional<reference::Drive> drive;

  /// A multi-stack actuator (ch. 7.4) charged open loop by switched DC supplies. When set, the
  /// lumped actuator, chain, controller, reference and disturbances are unused (and not in the
  /// config); `piezo-sim run` integrates the stress-wave model instead.
  std::optional<model::StackActuator> stacks;
  model::StackSolver stack_solver = model::StackSolver::sparse;  ///< stacks.linear_solver

  /// Which of the three actuators this scenario has (`stacks` set: stacks; `linear_plant` set:
  /// linear_plant; else lumped). problems() refuses a scenario with both set.
  ActuatorKind actuator_kind() const {
    return stacks ? ActuatorKind::stacks : linear_plant ? ActuatorKind::linear_plant : ActuatorKind::lumped;
  }
  bool is_lumped() const { return actuator_kind() == ActuatorKind::lumped; }
  bool is_stacks() const { return actuator_kind() == ActuatorKind::stacks; }
  bool is_linear_plant() const { return actuator_kind() == ActuatorKind::linear_plant; }
  /// The multi-stack actuator; throws std::logic_error naming the kind when there is none.
  const model::StackActuator& stack_actuator() const;
  /// The linear plant; throws std::logic_error naming the kind when there is none.
  const LinearPlant& plant() const;

  /// The SAFETY/CHARGE/RELEASE schedule the controller sees (explicit signals, else the trapezoid's).
  reference::Triggers resolved_triggers() const { return triggers.resolve(reference); }
  /// Every problem that would stop a tool, one line each ("actuator.m: expected > 0 kg"); empty
  /// when the scenario can run. Does not throw.
  std::vector<std::string> problems() const;
  /// Equal physics, controller design, reference and settings (name and source are ignored).
  bool same_as(const Scenario& o) const;
};

}  // namespace piezo
