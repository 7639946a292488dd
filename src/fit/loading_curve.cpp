#include "fit/loading_curve.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include <fmt/format.h>

namespace piezo::fit {

void LoadingCurveOptions::validate() const {
  if (!(top_fraction > 0 && top_fraction <= 1))
    throw std::invalid_argument(fmt::format("loading curve: top_fraction = {} must be in (0, 1]", top_fraction));
  if (min_points < 3) throw std::invalid_argument(fmt::format("loading curve: min_points = {} must be at least 3", min_points));
  if (!(stiffness_std_error >= 0) || !std::isfinite(stiffness_std_error))
    throw std::invalid_argument(fmt::format("loading curve: stiffness_std_error = {} must be >= 0", stiffness_std_error));
}

LoadingCurveResult loading_curve(std::span<const double> voltage, std::span<const double> displacement, double stiffness,
                                 const LoadingCurveOptions& options) {
  options.validate();
  if (!(stiffness > 0) || !std::isfinite(stiffness))
    throw std::invalid_argument(fmt::format("loading curve: stiffness k = {} N/m must be > 0", stiffness));
  if (voltage.size() != displacement.size())
    throw std::invalid_argument(fmt::format("loading curve: {} voltage and {} displacement samples", voltage.size(), displacement.size()));
  for (std::size_t i = 0; i < voltage.size(); ++i)
    if (!std::isfinite(voltage[i]) || !std::isfinite(displacement[i]))
      throw std::invalid_argument(fmt::format("loading curve: sample {} is not finite (V = {}, x = {})", i, voltage[i], displacement[i]));
  if (voltage.size() < options.min_points)
    throw std::invalid_argument(fmt::format("loading curve: {} samples, at least {} needed", voltage.size(), options.min_points));

  // The rising branch ends at the first maximum of the voltage.
  const auto imax = static_cast<std::size_t>(std::max_element(voltage.begin(), voltage.end()) - voltage.begin());
  const double vmax = voltage[imax];
  const double vmin = *std::min_element(voltage.begin(), voltage.begin() + static_cast<std::ptrdiff_t>(imax) + 1);
  if (imax == 0 || !(vmax > vmin))
    throw std::invalid_argument(fmt::format("loading curve: the drive voltage does not rise (maximum {} V at sample {})", vmax, imax));
  const double v_from = vmax - options.top_fraction * (vmax - vmin);

  // Centred sums over the window (two passes: means, then moments).
  std::size_t n = 0;
  double mv = 0, mx = 0;
  for (std::size_t i = 0; i <= imax; ++i)
    if (voltage[i] >= v_from) {
      ++n;
      mv += voltage[i];
      mx += displacement[i];
    }
  if (n < options.min_points)
    throw std::invalid_argument(fmt::format("loading curve: {} samples between {:.4g} V and {:.4g} V on the rising branch, at least {} needed",
                                            n, v_from, vmax, options.min_points));
  mv /= static_cast<double>(n);
  mx /= static_cast<double>(n);
  double svv = 0, svx = 0;
  for (std::size_t i = 0; i <= imax; ++i)
    if (voltage[i] >= v_from) {
      svv += (voltage[i] - mv) * (voltage[i] - mv);
      svx += (voltage[i] - mv) * (displacement[i] - mx);
    }
  if (!(svv > 0))
    throw std::invalid_argument(fmt::format("loading curve: the voltage is constant in the window {:.4g} .. {:.4g} V", v_from, vmax));
  LoadingCurveResult r;
  r.slope = svx / svv;
  r.intercept = mx - r.slope * mv;
  if (!(r.slope > 0))
    throw std::invalid_argument(fmt::format("loading curve: the displacement does not rise with the voltage near the top (slope {:.4g} m/V); check the sensor polarity", r.slope));
  double ssr = 0;
  for (std::size_t i = 0; i <= imax; ++i)
    if (voltage[i] >= v_from) {
      const double e = displacement[i] - (r.intercept + r.slope * voltage[i]);
      ssr += e * e;
    }
  r.points = n;
  r.v_from = v_from;
  r.v_to = vmax;
  r.residual_rms = std::sqrt(ssr / static_cast<double>(n));
  r.slope_std_error = std::sqrt(ssr / static_cast<double>(n - 2) / svv);
  r.T_em = r.slope * stiffness;
  r.T_em_std_error = std::hypot(stiffness * r.slope_std_error, r.slope * options.stiffness_std_error);
  return r;
}

}  // namespace piezo::fit
