#pragma once
/// @file quantity.hpp
/// Physical quantities at the edges of the tool: parse "250us", "9.6uF", "90N/um", "10%" into SI
/// numbers with a dimension check, and format SI numbers back with a readable unit.

#include <array>
#include <string>
#include <string_view>

namespace piezo::units {

/// Exponents of the SI base units kg, m, s, A.
struct Dimension {
  std::array<int, 4> exp{0, 0, 0, 0};
  bool operator==(const Dimension&) const = default;
};

/// The dimensions used by configs and the CLI; `name` is what error messages print.
struct Kind {
  std::string_view name;     ///< e.g. "time"
  std::string_view si_unit;  ///< e.g. "s"
  Dimension dim;
};

/// Looks up a kind by its schema name ("time", "mass", "stiffness", ...); throws on unknown names.
const Kind& kind(std::string_view name);

/// A parsed value: SI magnitude and its dimension.
struct Quantity {
  double si = 0.0;
  Dimension dim;
  bool bare = false;  ///< no unit was given
};

/// Parses "<number>[ ]<unit>" where unit is a product/quotient of prefixed SI symbols
/// (N, V, A, F, H, Ohm/Ω, W, J, C, Hz, g, m, s, %, ppm). Throws std::invalid_argument with a
/// short reason on malformed text.
Quantity parse(std::string_view text);

/// Parses text and checks it has the dimension of `kind`; a bare number is taken as SI.
/// Throws std::invalid_argument naming the expected kind and unit.
double parse_as(std::string_view text, const Kind& kind);

/// Formats an SI value with an engineering prefix, e.g. format(2.73e-4, "s") == "273 us".
std::string format(double si, std::string_view unit, int significant = 4);

}  // namespace piezo::units
