#pragma once
/// @file options.hpp
/// Options of one simulation run (Ceres style: a plain struct, checked by validate()).

namespace piezo::sim {

enum class IntegratorKind { cvode, exact };

struct SimOptions {
  double t_end = 40e-3;        ///< [s] end of the run
  double output_dt = 1e-6;     ///< [s] uniform output grid
  IntegratorKind integrator = IntegratorKind::cvode;
  double rtol = 1e-6;          ///< CVODE relative tolerance
  double atol = 1e-8;          ///< CVODE absolute tolerance, as a fraction of each state's full scale
  long max_steps = 100000;     ///< CVODE mxstep: internal steps allowed within one CVode() call (one output or sample interval)
  double divergence_factor = 100.0;  ///< stop when |x| exceeds this many strokes
  bool operator==(const SimOptions&) const = default;
  /// Throws std::invalid_argument naming the offending option.
  void validate() const;
};

}  // namespace piezo::sim

namespace piezo {
using sim::IntegratorKind;
using sim::SimOptions;
}  // namespace piezo
