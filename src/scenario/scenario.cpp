#include "scenario/scenario.hpp"

#include <limits>

#include <cmath>
#include <stdexcept>

namespace piezo {

std::vector<std::string> Scenario::problems() const {
  if (stacks) return stacks->problems(std::numeric_limits<double>::infinity());
  std::vector<std::string> p;
  try {
    actuator.validate();
  } catch (const std::invalid_argument& e) {
    p.emplace_back(e.what());
  }
  const auto& c = chain;
  if (!(c.amp.v_out_max > c.amp.v_out_min)) p.emplace_back("chain.amplifier.v_out_max: must exceed v_out_min");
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
         metrics == o.metrics && drive == o.drive && stacks == o.stacks && stack_solver == o.stack_solver;
}

}  // namespace piezo
