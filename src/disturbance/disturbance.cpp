#include "disturbance/disturbance.hpp"

#include <cmath>

namespace piezo::disturbance {

double BaseVibration::at(double t, double t0) const {
  if (t0 < 0.0 || t < t0) return 0.0;
  const double dt = t - t0;
  double a = 0.5 * amplitude_pp * std::sin(2.0 * M_PI * frequency * dt + phase_rad);
  if (decay > 0.0) a *= std::exp(-dt / decay);
  return a;
}

double Force::at(double tq) const {
  switch (kind) {
    case Kind::constant: return value;
    case Kind::step: return tq >= t ? value : 0.0;
    case Kind::pwl: return curve.at(tq);
  }
  return 0.0;
}

std::vector<double> Force::breakpoints() const {
  if (kind == Kind::step) return {t};
  if (kind == Kind::pwl) return curve.t;
  return {};
}

}  // namespace piezo::disturbance
