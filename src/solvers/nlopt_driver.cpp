// The one NLopt driver (see nlopt_driver.hpp).
#include "solvers/nlopt_driver.hpp"

#include <exception>
#include <limits>

namespace piezo::solvers {
namespace {

struct Context {
  const Objective* f = nullptr;
  const Constraints* c = nullptr;
  nlopt::opt* opt = nullptr;
  double best = std::numeric_limits<double>::infinity();
  std::vector<double> best_x;
  long evaluations = 0;
  std::exception_ptr error;
};

double objective(unsigned n, const double* x, double*, void* data) {
  auto* c = static_cast<Context*>(data);
  try {
    const double v = (*c->f)(x);
    ++c->evaluations;
    if (v < c->best) {
      c->best = v;
      c->best_x.assign(x, x + n);
    }
    return v;
  } catch (...) {
    c->error = std::current_exception();
    c->opt->force_stop();
    return std::numeric_limits<double>::infinity();
  }
}

void constraints(unsigned, double* result, unsigned, const double* x, double*, void* data) {
  auto* c = static_cast<Context*>(data);
  try {
    (*c->c)(x, result);
  } catch (...) {
    if (!c->error) c->error = std::current_exception();
    c->opt->force_stop();
  }
}

}  // namespace

bool MinimizeResult::ended_normally() const {
  return code > 0 || code == nlopt::ROUNDOFF_LIMITED || code == nlopt::FORCED_STOP;
}

MinimizeResult minimize(const Objective& f, const std::vector<double>& x0, const MinimizeOptions& opt,
                        const Constraints& constraint) {
  const auto n = static_cast<unsigned>(opt.lower.size());
  if (opt.seed) nlopt::srand(*opt.seed);
  nlopt::opt o(opt.algorithm, n);
  o.set_lower_bounds(opt.lower);
  o.set_upper_bounds(opt.upper);
  Context ctx;
  ctx.f = &f;
  ctx.c = &constraint;
  ctx.opt = &o;
  o.set_min_objective(objective, &ctx);
  if (opt.constraints > 0)
    o.add_inequality_mconstraint(constraints, &ctx, std::vector<double>(opt.constraints, opt.constraint_tol));
  if (opt.max_evaluations > 0) o.set_maxeval(opt.max_evaluations);
  if (opt.xtol_rel > 0.0) o.set_xtol_rel(opt.xtol_rel);
  if (opt.xtol_abs > 0.0) o.set_xtol_abs(opt.xtol_abs);
  if (opt.ftol_rel) o.set_ftol_rel(*opt.ftol_rel);
  if (opt.initial_step.size() == 1)
    o.set_initial_step(opt.initial_step.front());
  else if (!opt.initial_step.empty())
    o.set_initial_step(opt.initial_step);

  MinimizeResult r;
  r.x = x0;
  r.f = std::numeric_limits<double>::infinity();
  try {
    r.code = o.optimize(r.x, r.f);
  } catch (const nlopt::forced_stop& e) {
    r.code = nlopt::FORCED_STOP, r.stop = e.what();
  } catch (const nlopt::roundoff_limited& e) {
    r.code = nlopt::ROUNDOFF_LIMITED, r.stop = e.what();
  } catch (const std::exception& e) {
    if (!ctx.error) r.code = nlopt::FAILURE, r.stop = e.what();
  }
  if (ctx.error) std::rethrow_exception(ctx.error);
  r.evaluations = ctx.evaluations;
  r.best_f = ctx.best;
  r.best = ctx.best_x.empty() ? x0 : ctx.best_x;
  return r;
}

std::string nlopt_result_text(nlopt::result r) {
  switch (r) {
    case nlopt::SUCCESS: return "success";
    case nlopt::STOPVAL_REACHED: return "stop value reached";
    case nlopt::FTOL_REACHED: return "cost tolerance reached";
    case nlopt::XTOL_REACHED: return "parameter tolerance reached";
    case nlopt::MAXEVAL_REACHED: return "evaluation limit reached";
    case nlopt::MAXTIME_REACHED: return "time limit reached";
    case nlopt::ROUNDOFF_LIMITED: return "limited by round-off";
    case nlopt::FORCED_STOP: return "forced stop";
    default: return "failure";
  }
}

}  // namespace piezo::solvers
