// Uses the installed headers and library: parses a quantity and a transfer function and prints
// values the test compares with the closed forms (415 g = 0.415 kg; 0.5 (z-1)/(z-0.5) at z = 2).
#include <cstdio>

#include "control/controller.hpp"
#include "units/quantity.hpp"
#include "version/version.hpp"

int main() {
  const double m = piezo::units::parse_as("415g", piezo::units::kind("mass"));
  const auto tf = piezo::control::parse_tf("0.5 (z-1)/(z-0.5)");
  const auto& s = tf.sections.at(0);
  const double z = 2.0;
  const double h = tf.gain * (s.b[0] * z + s.b[1]) / (s.a[0] * z + s.a[1]);
  std::printf("%.6g %.6g %s\n", m, h, std::string(piezo::version()).c_str());
  return 0;
}
