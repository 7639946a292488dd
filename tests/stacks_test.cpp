// Multi-stack stress-wave actuator (ch. 7.4): the wave physics against eq. 7.6-7.7, the static
// stroke, the solvers against each other, convergence in the element count, the delay search.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "io/config_loader.hpp"
#include "config/stack_options.hpp"
#include "io/stack_output.hpp"
#include "stacks/delay_search.hpp"
#include "stacks/stack_simulation.hpp"

namespace stacks_cases {  // one namespace per file: the unity build of the test program joins files

using namespace piezo;
using namespace piezo::stacks;

namespace {
const std::string kDir = std::string(PIEZO_SOURCE_DIR) + "/configs/dissertation/";

StackSimOptions quick(double t_end = 1e-3) {
  StackSimOptions o;
  o.t_end = t_end;
  o.output_dt = 0.25e-6;
  return o;
}
}  // namespace

TEST(Stacks, WaveSpeedAndTransitAreEq7_7) {
  const StackActuator a;  // PIC252, 36 mm
  EXPECT_NEAR(a.wave_speed(), 4472.0, 0.5);  // eq. 7.7: 4472 m/s
  EXPECT_NEAR(a.transit_time(), 8.05e-6, 0.01e-6);  // ch. 7.4: 0.036 / 4472 = 8 us
  EXPECT_NEAR(a.full_stroke(), 190e-6, 1e-12);      // 5 x 38 um: the 190 um of Fig. 7.13
  EXPECT_EQ(a.states(), 5 * (1 + 2 * 16));
  // Clamped capacitance from k33 = 0.69: T^2 / (k C) = k33^2 / (1 - k33^2).
  const double T = a.force_factor(), k = a.stack_stiffness(), C = a.capacitance_used();
  EXPECT_NEAR(T * T / (k * C), 0.69 * 0.69 / (1 - 0.69 * 0.69), 1e-12);
}

TEST(Stacks, TheTopMovesWhenTheWaveFromTheBottomStackArrives) {
  // Only the bottom stack is switched, from a stiff supply (1 mOhm: RC = 48 ns), the others held
  // at 0 V. Its upper end launches a displacement wave that needs (N - 1) transits to reach the
  // top (eq. 7.5-7.6); the free end doubles the incident velocity, so one transit later the top
  // has moved by one stroke (d'Alembert). Before the arrival it is at rest: the tolerances are
  // the spread of a lumped front (32 elements per stack) and the Kelvin-Voigt damping.
  StackActuator a;
  a.elements = 32;
  a.idle_shorted = true;
  a.r_switch = 1e-3;
  a.trigger.times = {10e-6, 0.9e-3, 0.9e-3, 0.9e-3, 0.9e-3};
  const auto r = simulate(a, quick());
  ASSERT_EQ(r.termination, piezo::solvers::Termination::converged) << r.message;
  const double tau = a.transit_time(), arrival = 10e-6 + 4 * tau;
  const auto& top = r.trace.d.back();
  auto at = [&](double t) { return top[static_cast<std::size_t>(std::lround(t / 0.25e-6))]; };
  EXPECT_LT(std::fabs(at(arrival - 0.75 * tau)), 0.02 * a.stroke);
  EXPECT_NEAR(at(arrival + tau), a.stroke, 0.1 * a.stroke);
  // The bottom stack's own top moves at c0 until the wave reflected at the base returns (2 transits).
  EXPECT_NEAR(r.trace.d.front()[static_cast<std::size_t>(std::lround((10e-6 + 2.5 * tau) / 0.25e-6))], a.stroke,
              0.05 * a.stroke);
}

TEST(Stacks, AnOpenStackPassesStrainOnThroughItsElectrodes) {
  // A floating stack's voltage follows its own elongation (C V' = -T dx): the wave that enters
  // its bottom raises V at once and with it the force T V at its top, ahead of the wave; held at
  // 0 V it does not. Open-circuit stiffness k + T^2 / C vs k: the open stack is stiffer.
  StackActuator a;
  a.elements = 16;
  a.trigger.times = {10e-6, 95e-6, 95e-6, 95e-6, 95e-6};
  const auto open = simulate(a, quick(0.1e-3));
  a.idle_shorted = true;
  a.r_switch = 1e-3;  // held firmly at 0 V
  const auto shorted = simulate(a, quick(0.1e-3));
  const std::size_t k = static_cast<std::size_t>(std::lround((10e-6 + 3 * a.transit_time()) / 0.25e-6));
  EXPECT_GT(std::fabs(open.trace.v[1][k]), 5.0);      // volts induced on the second stack
  EXPECT_LT(std::fabs(shorted.trace.v[1][k]), 1.0);
  EXPECT_GT(open.trace.d[4][k], 3 * std::fabs(shorted.trace.d[4][k]));  // the top moves earlier
}

TEST(Stacks, SettlesAtTheStaticStroke) {
  StackActuator a;
  a.quality_factor = 2;  // heavily damped: settled well within 1 ms
  a.trigger.delay = 16e-6;
  const auto r = simulate(a, quick());
  ASSERT_EQ(r.termination, piezo::solvers::Termination::converged) << r.message;
  EXPECT_NEAR(r.trace.d.back().back(), a.full_stroke(), 1e-3 * a.full_stroke());
  for (int i = 0; i < a.count; ++i)  // every stack top at (i + 1) strokes, every stack at V_supply
    EXPECT_NEAR(r.trace.d[static_cast<std::size_t>(i)].back(), (i + 1) * a.stroke, 1e-3 * a.full_stroke());
  EXPECT_NEAR(r.trace.v.front().back(), 120.0, 0.01);
}

TEST(Stacks, BandSparseAndDenseSolversGiveTheSameTrajectory) {
  StackActuator a;
  a.elements = 8;
  a.trigger.delay = 16e-6;
  auto o = quick(0.3e-3);
  o.solver = LinearSolver::band;
  const auto band = simulate(a, o);
  o.solver = LinearSolver::sparse;
  const auto sparse = simulate(a, o);
  o.solver = LinearSolver::dense;
  const auto dense = simulate(a, o);
  ASSERT_TRUE(band.usable() && dense.usable() && sparse.usable());
  // The voltage sits mid-stack: it reaches its stack's top node E + 1 rows away.
  EXPECT_EQ(band.stats.mu, a.elements + 1);
  EXPECT_EQ(band.stats.ml, a.elements + 1);
  // Nonzeros per node: x' = v (1), v' on both neighbours (6); plus the voltages' couplings.
  EXPECT_LT(sparse.stats.nonzeros, 4 * a.states());
  double e_dense = 0.0, e_sparse = 0.0;
  for (std::size_t k = 0; k < band.trace.size(); ++k) {
    e_dense = std::max(e_dense, std::fabs(band.trace.d.back()[k] - dense.trace.d.back()[k]));
    e_sparse = std::max(e_sparse, std::fabs(band.trace.d.back()[k] - sparse.trace.d.back()[k]));
  }
  // Band and dense LU solve the same Newton systems to rounding: the same trajectory. KLU's
  // pivoting differs in the last bits, which can change CVODE's step choices: the trajectories
  // then agree to the integration tolerance (rtol 1e-6).
  EXPECT_LT(e_dense, 1e-9 * a.full_stroke());
  EXPECT_LT(e_sparse, 1e-5 * a.full_stroke());
}

TEST(Stacks, TopOvershootConvergesInTheElementCount) {
  // Element length 36 mm / 16 = 2.25 mm against the shortest wavelength the 4.8 us charging
  // carries (v RC = 21 mm): 16 and 32 elements agree within 0.5 percentage points.
  StackActuator a;
  a.trigger.delay = 0.0;
  a.elements = 16;
  const auto e16 = simulate_metrics(a, quick(0.4e-3));
  a.elements = 32;
  const auto e32 = simulate_metrics(a, quick(0.4e-3));
  EXPECT_NEAR(e16.top.overshoot_pct, e32.top.overshoot_pct, 0.5);
  EXPECT_NEAR(e16.top.rise, e32.top.rise, 0.5e-6);
}

TEST(Stacks, SimultaneousTriggeringOvershootsAndTheDelaySearchRemovesMostOfIt) {
  const auto cfg = io::load_config(kDir + "ch7-stacks-sequential.json");
  ASSERT_TRUE(cfg.scenario.stacks);
  auto a = *cfg.scenario.stacks;
  a.elements = 8;  // converged to 0.5 points (test above), 2x faster
  const auto sim = config::stack_options(cfg);
  DelaySearchOptions opt;
  opt.steps = 25;  // 2 us grid over 0..48 us
  const auto r = search_delay(a, sim, opt);
  ASSERT_EQ(r.best.termination, piezo::solvers::Termination::converged) << r.message;
  // Fig. 7.13(a): 48 % overshoot and 27 % undershoot when all five stacks switch at once; this
  // model (stiff 0.1 Ohm drive, Q = 80) gives 61 % / 45 %: "large" in both.
  EXPECT_GT(r.simultaneous.top.overshoot_pct, 40.0);
  EXPECT_GT(r.simultaneous.top.undershoot_pct, 25.0);
  // The search removes most of it (>= 85 %) ...
  EXPECT_LT(r.best.top.overshoot_pct, 0.15 * r.simultaneous.top.overshoot_pct);
  // ... and the refined minimum is no worse than any grid point.
  for (const auto& p : r.grid)
    if (p.usable()) {
      EXPECT_LE(r.best.top.overshoot_pct, p.top.overshoot_pct + 1e-9);
    }
  // Where: 4 to 5 transits in this model, not the 2 transits (16 us) of the dissertation's
  // sketch; docs/model.md explains the difference.
  EXPECT_GT(r.best.delay / r.transit_time, 3.5);
  EXPECT_LT(r.best.delay / r.transit_time, 5.0);
}

TEST(Stacks, DelaySearchDoesNotDependOnTheThreadCount) {
  StackActuator a;
  a.elements = 4;
  DelaySearchOptions opt;
  opt.steps = 9;
  opt.threads = 1;
  const auto one = search_delay(a, quick(0.4e-3), opt);
  opt.threads = 2;
  const auto two = search_delay(a, quick(0.4e-3), opt);
  EXPECT_EQ(one.best.delay, two.best.delay);
  EXPECT_EQ(one.best.top.overshoot_pct, two.best.top.overshoot_pct);
  for (std::size_t i = 0; i < one.grid.size(); ++i) EXPECT_EQ(one.grid[i].top.rise, two.grid[i].top.rise);
}

TEST(Stacks, AClosingAfterTheLastGridRowStillTakesEffect) {
  // t_end 1 ms on a 0.3 ms grid: rows at 0, 0.3, 0.6, 0.9 ms and a last one at 1 ms, so a switch
  // closing at 0.95 ms acts within the run.
  StackActuator a;
  a.elements = 4;
  a.trigger.start = 0.95e-3;
  auto o = quick();
  o.output_dt = 0.3e-3;
  const auto r = simulate(a, o);
  ASSERT_EQ(r.termination, piezo::solvers::Termination::converged) << r.message;
  EXPECT_DOUBLE_EQ(r.t_end_reached, 1e-3);
  EXPECT_EQ(r.trace.size(), 5u);
  EXPECT_GT(r.trace.v.front().back(), 60.0);  // charged by the end (RC = 4.8 us; the motion draws some back)
  EXPECT_EQ(r.stats.restarts, 1);              // five switches closing together: one restart
}

TEST(Stacks, ImpossibleSettingsAreRefusedNamingTheField) {
  StackActuator a;
  auto first = [&](double t_end) { const auto p = a.problems(t_end); return p.empty() ? std::string() : p.front(); };
  EXPECT_EQ(first(1e-3), "");
  a.count = 0;
  EXPECT_NE(first(1e-3).find("stacks.count"), std::string::npos);
  a.count = 5, a.elements = 0;
  EXPECT_NE(first(1e-3).find("stacks.elements"), std::string::npos);
  a.elements = 16, a.r_switch = -1;
  EXPECT_NE(first(1e-3).find("stacks.r_switch"), std::string::npos);
  a.r_switch = 0.1, a.trigger.delay = 300e-6;  // the fifth stack would close at 1.2 ms
  EXPECT_NE(first(1e-3).find("outside the simulation"), std::string::npos);
  a.trigger.delay = 0, a.coupling = 1.0;
  EXPECT_NE(first(1e-3).find("stacks.coupling"), std::string::npos);
  a.coupling = 0.69, a.v_supply = 0.0;
  EXPECT_NE(first(1e-3).find("stacks.v_supply"), std::string::npos);
  a.v_supply = 120.0;
  auto o = quick();
  o.solver = LinearSolver::dense;
  a.count = 8, a.elements = 400;
  EXPECT_THROW(simulate(a, o), std::invalid_argument);
}
}  // namespace stacks_cases
