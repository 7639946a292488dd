#include "config/config.hpp"

#include <stdexcept>

#include <fmt/format.h>

#include "units/quantity.hpp"

namespace piezo {

std::vector<std::string> Config::problems() const {
  std::vector<std::string> p = scenario.problems();
  try {
    sim.validate(scenario.controller.sample_time());
  } catch (const std::invalid_argument& e) {
    p.emplace_back(e.what());
  }
  // A branch closes within the simulated time (a later switch would never act).
  for (std::size_t i = 0; i < scenario.chain.branches.size(); ++i)
    if (scenario.chain.branches[i].delay >= sim.t_end)
      p.push_back(fmt::format("chain.branches[{}].delay: {} is not within the simulation (t_end {})", i,
                              units::format(scenario.chain.branches[i].delay, "s"), units::format(sim.t_end, "s")));
  try {
    analysis.validate();
  } catch (const std::invalid_argument& e) {
    p.emplace_back(e.what());
  }
  return p;
}

}  // namespace piezo
