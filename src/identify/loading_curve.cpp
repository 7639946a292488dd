#include "identify/loading_curve.hpp"

#include <stdexcept>
#include <vector>

#include <fmt/format.h>

#include "units/quantity.hpp"

namespace piezo::identify {

void LoadingCurveSetup::validate() const {
  fit.validate();
  const double k = stiffness;
  // The schema's range of actuator.k: a stiffness beyond it gives T_em in the GN/V.
  if (!(k > 0.0 && k <= 1e12))
    throw std::invalid_argument(fmt::format("k: expected 0 < k <= 1e6 N/um (the range of actuator.k), got {}", units::format(k, "N/m")));
  if (!(fit.stiffness_std_error < k))
    throw std::invalid_argument(fmt::format("k standard error: expected below k ({}), got {}", units::format(k, "N/m"),
                                            units::format(fit.stiffness_std_error, "N/m")));
  if (!(sensor_gain >= 1e-3 && sensor_gain <= 1e9))
    throw std::invalid_argument(fmt::format("sensor gain: expected a gain between 1 nV/um and 1 kV/um, got {}",
                                            units::format(sensor_gain, "V/m")));
}

LoadingCurveData loading_curve_data(const scope::Capture& c, const LoadingCurveSetup& s) {
  s.validate();
  LoadingCurveData d;
  d.file = c.files.empty() ? std::string("capture") : c.files.front();
  const scope::Channel& vch = c.channel(s.input);
  const scope::Channel& xch = c.channel(s.displacement);
  if (&vch == &xch)
    throw std::invalid_argument(fmt::format("{}: the input and the displacement name the same channel '{}'", d.file, vch.name));
  d.v = vch.values;
  d.x = xch.values;
  const double g = s.invert ? -s.sensor_gain : s.sensor_gain;
  for (double& y : d.x) y = (y - s.offset) / g;
  return d;
}

fit::LoadingCurveResult loading_curve(const scope::Capture& c, const LoadingCurveSetup& s) {
  const LoadingCurveData d = loading_curve_data(c, s);
  const std::string& file = d.file;
  fit::LoadingCurveResult r;
  try {
    r = fit::loading_curve(d.v, d.x, s.stiffness, s.fit);
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(fmt::format("{}: {}", file, e.what()));
  }
  if (!(r.slope > 3 * r.slope_std_error))
    throw std::invalid_argument(fmt::format(
        "{}: the displacement does not rise with the voltage at the top of the ramp (slope {} +- {}): check the "
        "channels and the sensor polarity",
        file, units::format(r.slope, "m/V"), units::format(r.slope_std_error, "m/V")));
  return r;
}

}  // namespace piezo::identify
