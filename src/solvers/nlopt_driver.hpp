#pragma once
/// @file nlopt_driver.hpp
/// The one NLopt driver: a bounded minimisation that keeps the best point it saw, treats a
/// forced stop or a round-off limit as an ordinary end, carries an exception of the objective
/// through NLopt's C code unchanged, and seeds NLopt's own random numbers (the stochastic
/// algorithms, e.g. GN_ISRES) from the caller's seed. Used by `fit`, `tune` and the stacks'
/// delay search; no other file calls NLopt.

#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include <nlopt.hpp>

namespace piezo::solvers {

/// f(x) for x of the problem's dimension.
using Objective = std::function<double(const double* x)>;
/// c_i(x) <= 0 for i < m, written to c.
using Constraints = std::function<void(const double* x, double* c)>;

/// What to minimise over and how long.
struct MinimizeOptions {
  nlopt::algorithm algorithm = nlopt::LN_SBPLX;
  std::vector<double> lower, upper;  ///< the box (the dimension is lower.size())
  int max_evaluations = 0;           ///< 0: no limit
  double xtol_rel = 0.0;             ///< 0: not used
  double xtol_abs = 0.0;             ///< 0: not used
  std::optional<double> ftol_rel;    ///< set only when given
  std::vector<double> initial_step;  ///< empty: NLopt's default; one value for every coordinate, or n
  /// Seed of NLopt's own generator, set right before the run (NLopt keeps one per thread, so the
  /// same seed gives the same candidates); unset leaves it as it is.
  std::optional<std::uint64_t> seed;
  std::size_t constraints = 0;       ///< m inequality constraints (needs `constraint`)
  double constraint_tol = 1e-9;      ///< tolerance of each
};

/// How a minimisation ended.
struct MinimizeResult {
  std::vector<double> x;     ///< the point NLopt returned (for a constrained problem, its choice)
  double f = 0.0;            ///< NLopt's value at x
  std::vector<double> best;  ///< the lowest objective value's point seen (x0 when none was finite)
  double best_f = 0.0;       ///< that value (+inf when none was evaluated)
  nlopt::result code = nlopt::FAILURE;
  std::string stop;          ///< what() of the exception NLopt ended with, empty after a normal end
  long evaluations = 0;      ///< objective evaluations
  /// A normal end, a round-off limit or a forced stop (NLopt's point is still its best).
  bool ended_normally() const;
};

/// Minimises f from x0 (clipped to nothing: x0 must lie in the box). An exception thrown by f or
/// the constraints is rethrown after NLopt has stopped.
MinimizeResult minimize(const Objective& f, const std::vector<double>& x0, const MinimizeOptions& opt,
                        const Constraints& constraint = {});

/// A short text of an NLopt result code ("parameter tolerance reached").
std::string nlopt_result_text(nlopt::result r);

}  // namespace piezo::solvers
