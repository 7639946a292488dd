#include "model/stack_actuator.hpp"

#include <cmath>

#include <fmt/format.h>

#include "units/quantity.hpp"

namespace piezo::model {

const char* stack_solver_name(StackSolver s) {
  return s == StackSolver::band ? "band" : s == StackSolver::sparse ? "sparse" : "dense";
}


double StackActuator::wave_speed() const { return std::sqrt(youngs / density); }

double StackActuator::transit_time() const { return length / wave_speed(); }

double StackActuator::stack_stiffness() const { return youngs * area / length; }

double StackActuator::force_factor() const { return stack_stiffness() * stroke / v_nominal; }

double StackActuator::capacitance_used() const {
  if (capacitance > 0.0) return capacitance;
  const double T = force_factor(), k2 = coupling * coupling;
  return T * T * (1.0 - k2) / (k2 * stack_stiffness());
}

double StackActuator::full_stroke() const { return count * stroke * v_supply / v_nominal; }

double StackActuator::first_mode() const {
  // Fixed-free rod of length N L with a tip mass: beta tan(beta) = m_rod / load, omega = beta v / (N L).
  const double m_rod = density * area * length * count;
  double beta = M_PI / 2;
  if (load > 0.0) {
    const double r = m_rod / load;
    double lo = 0.0, hi = M_PI / 2;
    for (int it = 0; it < 200; ++it) {  // f(beta) = beta tan(beta) - r rises from 0 to +inf
      const double mid = 0.5 * (lo + hi);
      (mid * std::tan(mid) < r ? lo : hi) = mid;
    }
    beta = 0.5 * (lo + hi);
  }
  return beta * wave_speed() / (count * length);
}

std::vector<double> StackActuator::trigger_times() const {
  if (!trigger.times.empty()) return trigger.times;
  std::vector<double> t(static_cast<std::size_t>(std::max(count, 0)));
  for (int i = 0; i < count; ++i) {
    const int rank = trigger.top_down ? count - 1 - i : i;
    t[static_cast<std::size_t>(i)] = trigger.start + rank * trigger.delay;
  }
  return t;
}

std::vector<std::string> StackActuator::problems(double t_end) const {
  std::vector<std::string> p;
  auto positive = [&](const char* key, double v, const char* unit) {
    if (!(v > 0.0) || !std::isfinite(v))
      p.push_back(fmt::format("stacks.{}: expected > 0 {}, got {}", key, unit, units::format(v, unit)));
  };
  if (count < 1 || count > kMaxStacks) p.push_back(fmt::format("stacks.count: expected 1..{}, got {}", kMaxStacks, count));
  if (elements < 1 || elements > kMaxElements)
    p.push_back(fmt::format("stacks.elements: expected 1..{} per stack, got {}", kMaxElements, elements));
  if (p.empty() && states() > kMaxStates)
    p.push_back(fmt::format("stacks: {} stacks x {} elements need {} states; the model holds at most {}", count,
                            elements, states(), kMaxStates));
  positive("length", length, "m");
  positive("area", area, "m^2");
  positive("youngs_modulus", youngs, "N/m^2");
  positive("density", density, "kg/m^3");
  positive("stroke", stroke, "m");
  positive("v_nominal", v_nominal, "V");
  if (!(capacitance >= 0.0)) p.push_back(fmt::format("stacks.capacitance: expected >= 0 F (0 = from the coupling), got {}", units::format(capacitance, "F")));
  if (!(coupling > 0.0 && coupling < 1.0)) p.push_back(fmt::format("stacks.coupling: expected within (0, 1), got {}", coupling));
  positive("quality_factor", quality_factor, "");
  positive("r_switch", r_switch, "Ohm");
  if (!(load >= 0.0)) p.push_back(fmt::format("stacks.load: expected >= 0 kg, got {}", units::format(load, "kg")));
  if (!std::isfinite(v_supply) || v_supply == 0.0)
    p.push_back(fmt::format("stacks.v_supply: expected a finite, non-zero voltage, got {}", units::format(v_supply, "V")));
  if (p.empty()) {  // the clamped capacitance (given or from k33) and its charging time
    const double c = capacitance_used();
    if (!(c >= 1e-9 && c <= 1.0))
      p.push_back(fmt::format("stacks.{}: the clamped capacitance comes out at {}; expected 1 nF .. 1 F",
                              capacitance > 0.0 ? "capacitance" : "coupling", units::format(c, "F")));
    else if (!(r_switch * c >= 1e-9))
      p.push_back(fmt::format("stacks.r_switch: R C = {}; expected >= 1 ns (a faster charge is an ideal switch: use 1 ns)",
                              units::format(r_switch * c, "s")));
  }
  if (!trigger.times.empty() && static_cast<int>(trigger.times.size()) != count)
    p.push_back(fmt::format("stacks.trigger.times: expected one time per stack ({}), got {}", count,
                            trigger.times.size()));
  if (!(trigger.delay >= 0.0)) p.push_back(fmt::format("stacks.trigger.delay: expected >= 0 s, got {}", units::format(trigger.delay, "s")));
  if (p.empty()) {
    const auto t = trigger_times();
    for (std::size_t i = 0; i < t.size(); ++i)
      if (!(t[i] >= 0.0) || !(t[i] < t_end))
        p.push_back(fmt::format("stacks.trigger: stack {} closes at {}, outside the simulation [0, {})", i + 1,
                                units::format(t[i], "s"), units::format(t_end, "s")));
  }
  return p;
}

}  // namespace piezo::model
