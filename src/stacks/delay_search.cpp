#include "stacks/delay_search.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include <fmt/format.h>
#include <omp.h>

#include "solvers/nlopt_driver.hpp"
#include "units/quantity.hpp"

namespace piezo::stacks {

void DelaySearchOptions::validate() const {
  if (!(d_min >= 0.0) || !(d_max > d_min) || !std::isfinite(d_max))
    throw std::invalid_argument(fmt::format("delay range: expected 0 <= min < max, got {}:{}", units::format(d_min, "s"),
                                            units::format(d_max, "s")));
  if (steps < 2 || steps > 2001) throw std::invalid_argument(fmt::format("steps: expected 2..2001, got {}", steps));
  if (!(x_tol > 0.0)) throw std::invalid_argument("x_tol: expected > 0 s");
  if (threads < 0 || threads > 256) throw std::invalid_argument(fmt::format("threads: expected 0 (all cores) .. 256, got {}", threads));
}

namespace {
DelayPoint evaluate(StackActuator a, const StackSimOptions& sim, double delay) {
  a.trigger.times.clear();
  a.trigger.delay = delay;
  DelayPoint p;
  p.delay = delay;
  try {  // nothing may escape the parallel loop: a failure is a point that did not run
    const auto r = simulate_metrics(a, sim);
    p.termination = r.termination;
    p.top = r.top;
  } catch (const std::exception&) {
    p.termination = solvers::Termination::failure;
  }
  return p;
}
double score(const DelayPoint& p) { return p.usable() ? p.top.overshoot_pct : HUGE_VAL; }
}  // namespace

DelaySearchResult search_delay(const StackActuator& a, const StackSimOptions& sim, const DelaySearchOptions& opt) {
  opt.validate();
  if (a.count < 2) throw std::invalid_argument("stacks.count: a delay between stacks needs at least 2 stacks");
  if (!a.trigger.times.empty())
    throw std::invalid_argument("stacks.trigger.times: stack-delay searches one delay between adjacent stacks; remove the explicit times");
  StackActuator last = a;
  last.trigger.times.clear();
  last.trigger.delay = opt.d_max;
  if (const auto p = last.problems(sim.t_end); !p.empty())
    throw std::invalid_argument(fmt::format("delay range: the longest delay {} does not fit: {}", units::format(opt.d_max, "s"), p.front()));
  validate(last, sim);  // the options too, once, before the parallel loop
  DelaySearchResult res;
  res.transit_time = a.transit_time();
  res.grid.resize(static_cast<std::size_t>(opt.steps));
#pragma omp parallel for schedule(dynamic, 1) num_threads(opt.threads > 0 ? opt.threads : omp_get_max_threads())
  for (int i = 0; i < opt.steps; ++i) {
    const double d = opt.d_min + (opt.d_max - opt.d_min) * i / (opt.steps - 1);
    res.grid[static_cast<std::size_t>(i)] = evaluate(a, sim, d);
  }
  res.evaluations = opt.steps;
  const auto failed = std::count_if(res.grid.begin(), res.grid.end(), [](const DelayPoint& p) { return !p.usable(); });
  res.simultaneous = opt.d_min == 0.0 ? res.grid.front() : evaluate(a, sim, 0.0);
  const auto it = std::min_element(res.grid.begin(), res.grid.end(),
                                   [](const DelayPoint& x, const DelayPoint& y) { return score(x) < score(y); });
  res.best = *it;
  if (!it->usable()) {
    res.message = "no delay of the grid ran to the end";
    return res;
  }
  if (opt.refine) {
    const std::size_t k = static_cast<std::size_t>(it - res.grid.begin());
    const double lo = res.grid[k == 0 ? 0 : k - 1].delay, hi = res.grid[std::min(k + 1, res.grid.size() - 1)].delay;
    solvers::MinimizeOptions o;
    o.algorithm = nlopt::LN_SBPLX;
    o.lower = {lo * 1e6};
    o.upper = {hi * 1e6};
    o.xtol_abs = opt.x_tol * 1e6;
    o.max_evaluations = 60;
    struct Ctx { const StackActuator* a; const StackSimOptions* sim; DelayPoint best; long n; } ctx{&a, &sim, res.best, 0};
    const auto m = solvers::minimize(
        [&ctx](const double* x) {
          const DelayPoint p = evaluate(*ctx.a, *ctx.sim, x[0] * 1e-6);
          ++ctx.n;
          if (score(p) < score(ctx.best)) ctx.best = p;
          return std::min(score(p), 1e6);
        },
        {res.best.delay * 1e6}, o);
    if (m.stop.empty())
      res.message = fmt::format("grid of {} delays, then Sbplx in [{}, {}]: {} evaluations", opt.steps,
                                units::format(lo, "s"), units::format(hi, "s"), ctx.n);
    else
      res.message = fmt::format("refinement stopped ({}); best of the grid and {} refinement evaluations", m.stop, ctx.n);
    res.best = ctx.best;
    res.evaluations += ctx.n;
  } else {
    res.message = fmt::format("grid of {} delays", opt.steps);
  }
  if (failed > 0) res.message += fmt::format("; {} of the {} grid delays did not run to the end", failed, opt.steps);
  return res;
}

}  // namespace piezo::stacks
