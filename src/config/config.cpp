#include "config/config.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include <fmt/format.h>

#include "units/quantity.hpp"

namespace piezo {
namespace {

/// The earliest time a trigger input is high; NaN when it never is (or it is not known). The
/// generator's RELEASE, qualified and after the charge, can only come later.
double first_high(const reference::TriggerSignal& s) {
  using K = reference::TriggerSignal::Kind;
  switch (s.kind) {
    case K::high: return 0.0;
    case K::low: return NAN;
    case K::step: return s.t;
    case K::square: return s.duty > 0.0 ? std::min(s.t, s.until) : s.until;
    case K::edges: return s.times.empty() ? NAN : s.times.front();
  }
  return NAN;
}

}  // namespace

std::vector<std::string> Config::problems() const {
  if (scenario.stacks) {
    std::vector<std::string> p = scenario.stacks->problems(sim.t_end);
    const sim::SimOptions d;  // what a multi-stack run does not use must stay at its default
    if (sim.integrator != d.integrator) p.emplace_back("simulation.integrator: not used with 'stacks' (CVODE BDF with stacks.linear_solver)");
    if (sim.max_step != d.max_step || sim.max_order != d.max_order || sim.initial_step != d.initial_step ||
        sim.divergence_factor != d.divergence_factor)
      p.emplace_back("simulation: max_step, max_order, initial_step and divergence_factor are not used with 'stacks'");
    return p;
  }
  std::vector<std::string> p = scenario.problems();
  try {
    sim.validate(scenario.controller.sample_time());
  } catch (const std::invalid_argument& e) {
    p.emplace_back(e.what());
  }
  // A branch closes within the simulated time (a later switch would never act): its delay, and,
  // when the earliest RELEASE the trigger input allows lies within the run, the delay after it (a
  // run that ends before RELEASE, to look at the charge, has no discharge to speed up; a drive has
  // no RELEASE).
  const bool released = !scenario.chain.branches.empty() && !scenario.drive;
  const double release = released ? first_high(scenario.resolved_triggers().release) : NAN;
  for (std::size_t i = 0; i < scenario.chain.branches.size(); ++i) {
    const double d = scenario.chain.branches[i].delay;
    if (d >= sim.t_end)
      p.push_back(fmt::format("chain.branches[{}].delay: {} is not within the simulation (t_end {})", i,
                              units::format(d, "s"), units::format(sim.t_end, "s")));
    else if (release < sim.t_end && release + d >= sim.t_end)
      p.push_back(fmt::format("chain.branches[{}].delay: {} after RELEASE (at {} at the earliest) is not within the "
                              "simulation (t_end {}): the branch would never close",
                              i, units::format(d, "s"), units::format(release, "s"), units::format(sim.t_end, "s")));
  }
  try {
    analysis.validate();
  } catch (const std::invalid_argument& e) {
    p.emplace_back(e.what());
  }
  return p;
}

}  // namespace piezo
