#pragma once
/// @file expression.hpp
/// Transfer functions written as text, of any degree: sums, products, quotients and integer
/// powers of numbers and one variable (s or z), with implicit multiplication, e.g.
///   8.75*(4s^2+0.4s+1)/((100s+1)(s^2+0.22s+1))      0.3 (z-0.7)/(z-1)^2 + 1
/// The result is one rational function num/den in descending powers (no cancellation of common
/// factors), denominator monic, or the factors as written (parse_factored). Numbers follow the
/// one number grammar (units::scan_number: decimal, no hexadecimal, inf or nan).

#include <string>
#include <vector>

#include "lti/polynomial.hpp"

namespace piezo::lti {

/// Largest degree parse_rational accepts (of its numerator and denominator).
constexpr int kMaxExpressionDegree = 64;

struct ParsedRational {
  Poly num{0.0}, den{1.0};
};

/// Parses `text` in the variable `var` ('s' or 'z'). Grammar: expr = term {(+|-) term};
/// term = factor {[*|/] factor} (juxtaposition multiplies); factor = [+|-] primary [^ integer];
/// primary = number | var | ( expr ). Throws std::invalid_argument with a one-line message naming
/// the position ("at character 7: expected ')'"), for a zero denominator, a non-finite
/// coefficient, or a degree above kMaxExpressionDegree.
ParsedRational parse_rational(const std::string& text, char var);

/// The same expression kept as it is written: gain * prod num[i] / prod den[j], each factor a
/// polynomial of degree >= 1 in descending powers, in the order of the text (a power (z-1)^2
/// gives the factor twice, a negative power puts it on the other side; a sum, e.g. "(1 + 1/z)",
/// is one factor over one factor). Numbers fold into the gain. The controller builds its
/// sections from these factors; parse_rational is their product. Throws as parse_rational does.
struct FactoredRational {
  double gain = 1.0;
  std::vector<Poly> num, den;
};
FactoredRational parse_factored(const std::string& text, char var);

}  // namespace piezo::lti
