#include "sim/options.hpp"

#include <cmath>
#include <stdexcept>

#include <fmt/format.h>

#include "units/quantity.hpp"

namespace piezo::sim {

void SimOptions::validate() const {
  if (!(t_end > 0.0 && std::isfinite(t_end))) throw std::invalid_argument("simulation.t_end: expected > 0");
  if (!(output_dt > 0.0)) throw std::invalid_argument("simulation.output_dt: expected > 0");
  if (t_end / output_dt > 5e7)
    throw std::invalid_argument(fmt::format("simulation.output_dt: {} over {} is more than 5e7 rows",
                                            units::format(output_dt, "s"), units::format(t_end, "s")));
  if (!(rtol > 0.0) || !(atol > 0.0)) throw std::invalid_argument("simulation.rtol/atol: expected > 0");
  if (max_steps < 1) throw std::invalid_argument("simulation.max_steps: expected >= 1");
  if (!(max_step >= 0.0) || !std::isfinite(max_step)) throw std::invalid_argument("simulation.max_step: expected >= 0 s");
  if (max_order < 0 || max_order > 5) throw std::invalid_argument("simulation.max_order: expected 0 (default) or 1..5");
  if (!(initial_step >= 0.0) || !std::isfinite(initial_step))
    throw std::invalid_argument("simulation.initial_step: expected >= 0 s");
  if (!(divergence_factor > 0.0)) throw std::invalid_argument("simulation.divergence_factor: expected > 0");
}

}  // namespace piezo::sim
