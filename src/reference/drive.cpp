#include "reference/drive.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include <fmt/format.h>

namespace piezo::reference {

std::size_t Drive::segment(double tq) const {
  const auto it = std::upper_bound(t.begin(), t.end(), tq);
  const std::size_t i = it == t.begin() ? 0 : static_cast<std::size_t>(it - t.begin()) - 1;
  return std::min(i, t.size() - 2);
}

double Drive::value(double tq) const {
  if (tq <= t.front()) return v.front();
  if (tq >= t.back()) return v.back();
  const std::size_t i = segment(tq);
  if (hold == DriveHold::zoh) return v[i];
  const double a = (tq - t[i]) / (t[i + 1] - t[i]);
  return v[i] + a * (v[i + 1] - v[i]);
}

double Drive::slope(double tq) const {
  if (hold == DriveHold::zoh || tq < t.front() || tq >= t.back()) return 0.0;
  const std::size_t i = segment(tq);
  return (v[i + 1] - v[i]) / (t[i + 1] - t[i]);
}

void Drive::validate() const {
  if (t.size() != v.size()) throw std::invalid_argument("drive: t and v must have the same length");
  if (t.size() < 2) throw std::invalid_argument("drive: expected at least two samples");
  for (std::size_t i = 0; i < t.size(); ++i) {
    if (!std::isfinite(t[i]) || !std::isfinite(v[i]))
      throw std::invalid_argument(fmt::format("drive: sample {}: expected finite t and V", i));
    if (i > 0 && !(t[i] > t[i - 1])) throw std::invalid_argument(fmt::format("drive: sample {}: time must increase", i));
  }
}

}  // namespace piezo::reference
