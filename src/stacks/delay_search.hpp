#pragma once
/// @file delay_search.hpp
/// The sequential-triggering delay that minimises the top overshoot (ch. 7.4, Fig. 7.13): the
/// stress-wave model on a uniform grid of delays (in parallel, OpenMP; the result does not depend
/// on the thread count), then NLopt (Sbplx) inside the best grid cell.

#include <string>
#include <vector>

#include "stacks/stack_simulation.hpp"

namespace piezo::stacks {

struct DelaySearchOptions {
  double d_min = 0.0;     ///< [s]
  double d_max = 48e-6;   ///< [s] default: six transits of the P-888.91 stack
  int steps = 49;         ///< grid points over [d_min, d_max]
  bool refine = true;     ///< NLopt inside the best cell
  double x_tol = 0.01e-6; ///< [s] refinement tolerance
  int threads = 0;        ///< 0 = all cores
  /// Throws std::invalid_argument naming the option.
  void validate() const;
};

struct DelayPoint {
  double delay = 0.0;  ///< [s]
  solvers::Termination termination = solvers::Termination::failure;  ///< of its run (failure: it did not run)
  bool usable() const { return solvers::usable(termination); }
  metrics::MoveMetrics top;
};

struct DelaySearchResult {
  std::vector<DelayPoint> grid;
  DelayPoint simultaneous;  ///< delay 0, for comparison
  DelayPoint best;          ///< least top overshoot (refined)
  double transit_time = 0.0;
  long evaluations = 0;
  std::string message;      ///< how the search ended
};

/// Searches the delay of `a` (its trigger.start and order kept; explicit times are dropped).
DelaySearchResult search_delay(const StackActuator& a, const StackSimOptions& sim, const DelaySearchOptions& opt);

}  // namespace piezo::stacks
