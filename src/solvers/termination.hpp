#pragma once
/// @file termination.hpp
/// How a computation ended: the one status vocabulary of the engines' and tools' results
/// (fit::Summary, tune::Result, sim::SimResult, stacks::StackResult), in the manner of Ceres'
/// TerminationType. Each result also carries a message in words.

namespace piezo::solvers {

enum class Termination {
  converged,       ///< met its tolerance, ran to its end, met its targets: the result is what was asked
  no_convergence,  ///< stopped at a limit (evaluations, iterations) or short of a target: the best found
  stopped,         ///< stopped early on purpose (a metrics-only run whose watch saw a missed limit)
  failure,         ///< unusable: diverged, refused, or the model could not be evaluated
};

/// The result may be used (with its warnings): anything but a failure.
constexpr bool usable(Termination t) { return t != Termination::failure; }

/// "converged", "no_convergence", "stopped" or "failure".
constexpr const char* termination_name(Termination t) {
  switch (t) {
    case Termination::converged: return "converged";
    case Termination::no_convergence: return "no_convergence";
    case Termination::stopped: return "stopped";
    case Termination::failure: return "failure";
  }
  return "failure";
}

}  // namespace piezo::solvers
