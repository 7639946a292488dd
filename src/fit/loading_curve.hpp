#pragma once
/// @file loading_curve.hpp
/// T_em from a slow-ramp loading curve (dissertation ch. 3.4.2, Table 3.1, after Juhász et al.):
///   T_em = (dx/dV) * k
/// with dx/dV the slope of displacement over drive voltage at the end of the expansion, where the
/// hysteresis voltage H(q) no longer changes (its slope is zero near the maximum drive voltage).
/// The slope is a linear least-squares fit over the top part of the voltage span on the rising
/// branch (samples up to the first maximum of V).

#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "model/actuator.hpp"
#include "solvers/termination.hpp"

namespace piezo::fit {

struct LoadingCurveOptions {
  double top_fraction = 0.10;   ///< fit window: V >= V_max - top_fraction (V_max - V_min), on the rising branch
  std::size_t min_points = 5;   ///< fewer points in the window is an error (at least 3: two for the line, one for its error)
  double stiffness_std_error = 0.0;  ///< [N/m] uncertainty of k, propagated into T_em's standard error
  /// Throws std::invalid_argument naming the offending option.
  void validate() const;
};

struct LoadingCurveResult {
  double slope = 0;            ///< dx/dV [m/V]
  double slope_std_error = 0;  ///< [m/V], from the residual scatter of the line (n - 2 degrees of freedom)
  double intercept = 0;        ///< [m], x of the fitted line at V = 0
  double T_em = 0;             ///< [N/V]
  double T_em_std_error = 0;   ///< [N/V]: sqrt((k se_slope)^2 + (slope se_k)^2)
  double v_from = 0, v_to = 0; ///< [V] voltage window used
  std::size_t points = 0;      ///< samples in the window
  double residual_rms = 0;     ///< [m] RMS of the line's residuals
};

/// Fits the top of the loading curve. `voltage` [V] and `displacement` [m] are samples of one
/// capture in time order; `stiffness` k [N/m]. Throws std::invalid_argument (one line) for
/// different lengths, non-finite data (naming the sample), a voltage that does not rise, too few
/// points in the window, a displacement that does not rise with voltage, or k <= 0.
LoadingCurveResult loading_curve(std::span<const double> voltage, std::span<const double> displacement, double stiffness,
                                 const LoadingCurveOptions& options = {});

/// The joint fit of T_em and an MRC hysteresis model (eq. 5.1, §2.4.2) to a slow loading curve
/// 0 -> V_max -> 0 from the virgin state (ch. 3.4.2: the remnant erased first): the curve is
/// quasi-static (I = 0), so x = T/k Vc with V = Vc + H(q), q = (C + T^2/k) Vc, the slips
/// following q (model::maxwell). Free: T and the N elements' k_i, v_break_i; k and C given.
struct HysteresisFitOptions {
  int elements = 4;              ///< N, 1..16
  double capacitance = 9.6e-6;   ///< [F] C of the actuator (the scenario's)
  double stroke = 44e-6;         ///< [m] the actuator's stroke, for the loop width in %
  std::uint64_t seed = 0;        ///< Sobol shift of the global stage (fit::Options::seed)
  /// Throws std::invalid_argument naming the offending option.
  void validate() const;
};

struct HysteresisFitResult {
  double T_em = 0, T_em_std_error = 0;             ///< [N/V]
  std::vector<model::MaxwellElement> elements;     ///< sorted by break charge v_break / k
  std::vector<double> k_std_error, v_break_std_error;  ///< [V/C], [V]
  double loop_width_m = 0;        ///< of the fitted model: largest x difference between the branches at equal V
  double loop_width_pct = 0;      ///< the same in % of HysteresisFitOptions::stroke
  double measured_loop_width_m = 0;  ///< the same read from the data (falling branch interpolated)
  double residual_rms = 0;        ///< [m]
  std::size_t points = 0;
  solvers::Termination termination = solvers::Termination::failure;  ///< fit::Summary's
  std::string message;
  long evaluations = 0;
  double seconds = 0;
  std::vector<std::string> warnings;
};

/// Fits T_em and the elements (fit::solve: global stage, refinement, Levenberg-Marquardt,
/// standard errors robust to correlated residuals). The start: T from the slope at the top
/// (loading_curve), sum v_break from its intercept, break charges spread geometrically over the
/// charge range. Throws std::invalid_argument (one line) on bad data (as loading_curve) or options.
HysteresisFitResult loading_curve_hysteresis(std::span<const double> voltage, std::span<const double> displacement,
                                             double stiffness, const HysteresisFitOptions& options = {});

/// The loop width read from a loading curve: the largest |x_fall(V) - x_rise(V)| with the
/// falling branch (after the first maximum of V) interpolated at the rising branch's voltages [m].
double measured_loop_width(std::span<const double> voltage, std::span<const double> displacement);

}  // namespace piezo::fit
