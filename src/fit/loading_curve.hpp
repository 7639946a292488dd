#pragma once
/// @file loading_curve.hpp
/// T_em from a slow-ramp loading curve (dissertation ch. 3.4.2, Table 3.1, after Juhász et al.):
///   T_em = (dx/dV) * k
/// with dx/dV the slope of displacement over drive voltage at the end of the expansion, where the
/// hysteresis voltage H(q) no longer changes (its slope is zero near the maximum drive voltage).
/// The slope is a linear least-squares fit over the top part of the voltage span on the rising
/// branch (samples up to the first maximum of V).

#include <cstddef>
#include <span>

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

}  // namespace piezo::fit
