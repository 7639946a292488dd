#include "scenario/scenario.hpp"

#include <limits>

#include <cmath>
#include <stdexcept>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "units/quantity.hpp"

namespace piezo {

lti::Rational linear_plant_function(const lti::Poly& num, const lti::Poly& den, double dt) {
  if (dt <= 0.0) return lti::from_s_coefficients(num, den);
  lti::Rational G;
  G.num = lti::poly_trim(num);
  G.den = lti::poly_trim(den);
  G.domain = lti::Domain::discrete;
  G.Ts = dt;
  G.validate("transfer function");
  const double lead = G.den.front();
  for (double& c : G.num) c /= lead;
  for (double& c : G.den) c /= lead;
  return G;
}

void LinearPlant::require_model(const std::string& what) const {
  if (measured())
    throw std::invalid_argument(fmt::format(
        "plant: a measured frequency response (type frd) has no model for {}: piezo-sim analyze gives its margins and "
        "sensitivity peaks; poles, step responses, runs, tunes and sweeps need a tf / zpk / ss / expr plant",
        what));
}

void LinearPlant::set_coefficients(const std::vector<double>& n, const std::vector<double>& d) {
  const double dt = G.domain == lti::Domain::discrete ? G.Ts : 0.0;
  lti::Rational g = linear_plant_function(n, d, dt);
  nlohmann::json j = config.empty() ? nlohmann::json::object() : nlohmann::json::parse(config);
  j["num"] = n;
  j["den"] = d;
  G = std::move(g);
  num = n;
  den = d;
  config = j.dump();
}

namespace {

std::string amps(double v) { return units::format(v, "A"); }

/// The chapter-7 hardware: current limits, chopping, the V-I envelope and the discharge branches.
std::vector<std::string> chain_problems(const chain::SignalChain& c) {
  std::vector<std::string> p;
  const auto& a = c.amp;
  for (const auto& [name, v] : {std::pair{"i_source_max", a.i_source_max}, std::pair{"i_sink_max", a.i_sink_max}})
    if (!(v >= 0.0 && std::isfinite(v)))
      p.push_back(fmt::format("chain.amplifier.{}: expected >= 0 A (0 = unlimited), got {}", name, amps(v)));
  if (!(a.chop_slew >= 0.0 && std::isfinite(a.chop_slew)))
    p.push_back(fmt::format("chain.amplifier.chop_slew: expected >= 0 A/s (0 = off), got {:g} A/s", a.chop_slew));
  for (const auto& [name, v] : {std::pair{"chop_onset", a.chop_onset}, std::pair{"chop_fraction", a.chop_fraction}})
    if (!(v > 0.0 && v <= 1.0)) p.push_back(fmt::format("chain.amplifier.{}: expected 0 < value <= 1, got {:g}", name, v));
  for (std::size_t i = 0; i < a.envelope.size(); ++i) {
    const auto& e = a.envelope[i];
    if (!std::isfinite(e.v)) p.push_back(fmt::format("chain.amplifier.envelope[{}].v: expected a finite voltage", i));
    else if (i > 0 && !(e.v > a.envelope[i - 1].v))
      p.push_back(fmt::format("chain.amplifier.envelope[{}].v: points must be in ascending voltage ({} after {})", i,
                              units::format(e.v, "V"), units::format(a.envelope[i - 1].v, "V")));
    for (const auto& [name, v] : {std::pair{"i_source", e.i_source}, std::pair{"i_sink", e.i_sink}})
      if (!(v > 0.0 && std::isfinite(v)))
        p.push_back(fmt::format("chain.amplifier.envelope[{}].{}: expected > 0 A, got {}", i, name, amps(v)));
  }
  for (std::size_t i = 0; i < c.branches.size(); ++i) {
    const auto& b = c.branches[i];
    if (!(b.resistance > 0.0 && std::isfinite(b.resistance)))
      p.push_back(fmt::format("chain.branches[{}].resistance: expected > 0 Ohm, got {}", i, units::format(b.resistance, "Ohm")));
    if (!(b.delay >= 0.0 && std::isfinite(b.delay)))
      p.push_back(fmt::format("chain.branches[{}].delay: expected >= 0 s after RELEASE, got {}", i, units::format(b.delay, "s")));
  }
  return p;
}

}  // namespace

const char* to_string(ActuatorKind k) {
  return k == ActuatorKind::lumped ? "lumped" : k == ActuatorKind::stacks ? "stacks" : "linear plant";
}

const model::StackActuator& Scenario::stack_actuator() const {
  if (!stacks) throw std::logic_error(fmt::format("{}: a {} scenario has no multi-stack actuator", name, to_string(actuator_kind())));
  return *stacks;
}

const LinearPlant& Scenario::plant() const {
  if (!linear_plant) throw std::logic_error(fmt::format("{}: a {} scenario has no linear plant", name, to_string(actuator_kind())));
  return *linear_plant;
}

std::vector<std::string> Scenario::problems() const {
  if (stacks && linear_plant) return {"plant: a multi-stack scenario ('stacks') has no linear plant; give one of the two"};
  if (stacks) return stacks->problems(std::numeric_limits<double>::infinity());
  std::vector<std::string> p;
  try {
    actuator.validate();
  } catch (const std::invalid_argument& e) {
    p.emplace_back(e.what());
  }
  const auto& c = chain;
  if (!(c.amp.v_out_max > c.amp.v_out_min)) p.emplace_back("chain.amplifier.v_out_max: must exceed v_out_min");
  for (auto& s : chain_problems(c)) p.push_back(std::move(s));
  if (c.amp.l_out > 0.0) {
    // A limit holds the inductor current: one that moves with V_amp (an envelope) or drops
    // (chopping) would make it jump (sim/plant.hpp).
    if (!c.amp.envelope.empty() || c.amp.chop_slew > 0.0)
      p.emplace_back("chain.amplifier.l_out: an output inductance is not supported together with a V-I envelope or "
                     "current chopping");
    if (c.driver == chain::DriverKind::dc_supply)
      p.emplace_back("chain.amplifier.l_out: an output inductance is not supported with driver dc_supply");
  }
  if (c.sensor.enabled && !(c.sensor.gain != 0.0 && std::isfinite(c.sensor.gain)))
    p.emplace_back("chain.sensor.gain: must be finite and not 0");
  if (!(c.adc.v_max > c.adc.v_min)) p.emplace_back("chain.adc.v_max: must exceed v_min");
  if (!(c.dac.conv.v_max > c.dac.conv.v_min)) p.emplace_back("chain.dac.v_max: must exceed v_min");
  if (!(c.x_max > 0.0 && std::isfinite(c.x_max))) p.emplace_back("chain.mapping.x_max: expected > 0 m");
  if (!(c.v_span > 0.0 && std::isfinite(c.v_span))) p.emplace_back("chain.mapping.v_span: expected > 0 V");
  for (auto& s : controller.design().problems()) p.push_back(std::move(s));
  if (const auto* tz = std::get_if<reference::Trapezoid>(&reference)) {
    if (!(tz->t_lead > 0.0)) p.emplace_back("reference.t_lead: expected > 0 s");
    if (!(tz->t_tail > 0.0)) p.emplace_back("reference.t_tail: expected > 0 s");
    if (!(tz->t_hold >= 0.0 && tz->t_charge >= 0.0)) p.emplace_back("reference.t_hold/t_charge: expected >= 0 s");
  }
  if (!(metrics.settling_band > 0.0 && metrics.settling_band < 1.0))
    p.emplace_back("metrics.settling_band: expected 0 < band < 1");
  return p;
}

bool Scenario::same_as(const Scenario& o) const {
  return actuator == o.actuator && chain == o.chain && controller.design() == o.controller.design() &&
         reference == o.reference && triggers == o.triggers && disturbance == o.disturbance && hcb == o.hcb &&
         metrics == o.metrics && linear_plant == o.linear_plant && drive == o.drive && stacks == o.stacks && stack_solver == o.stack_solver;
}

}  // namespace piezo
