#include "config/config.hpp"

#include <stdexcept>

namespace piezo {

std::vector<std::string> Config::problems() const {
  if (scenario.stacks) return scenario.stacks->problems(sim.t_end);
  std::vector<std::string> p = scenario.problems();
  try {
    sim.validate(scenario.controller.sample_time());
  } catch (const std::invalid_argument& e) {
    p.emplace_back(e.what());
  }
  try {
    analysis.validate();
  } catch (const std::invalid_argument& e) {
    p.emplace_back(e.what());
  }
  return p;
}

}  // namespace piezo
