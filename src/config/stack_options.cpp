#include "config/stack_options.hpp"

namespace piezo::config {

stacks::StackSimOptions stack_options(const Config& cfg) {
  stacks::StackSimOptions o;
  const auto& s = cfg.sim;
  o.t_end = s.t_end, o.output_dt = s.output_dt, o.rtol = s.rtol, o.atol = s.atol, o.max_steps = s.max_steps;
  o.solver = cfg.scenario.stack_solver;
  o.metrics = cfg.scenario.metrics;
  return o;
}

}  // namespace piezo::config
