#pragma once
/// @file quantity.hpp
/// Physical quantities at the edges of the tool: parse "250us", "9.6uF", "90N/um", "10%" into SI
/// numbers with a dimension check, and format SI numbers back with a readable unit.

#include <array>
#include <cstddef>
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

/// Longest quantity text parse() accepts (characters); longer text is refused, not scanned.
inline constexpr std::size_t kMaxQuantityLength = 128;
/// Largest |n| accepted in a unit power "^n".
inline constexpr int kMaxUnitPower = 9;

/// Scans a decimal number at the start of `text`: [+-] digits [. digits] [(e|E) [+-] digits]
/// (at least one digit before the exponent). No hexadecimal, "inf", "nan" or leading spaces.
/// Returns the number of characters consumed (0 when `text` does not start with a number) and
/// stores the value; a value that overflows a double is returned as +-infinity.
/// This is the one number grammar of configs, quantities and transfer functions.
std::size_t scan_number(std::string_view text, double& value);

/// Parses "<number>[ ]<unit>" where unit is a product/quotient of prefixed SI symbols
/// (N, V, A, F, H, Ohm/Ω, W, J, C, Hz, g, m, s, %, ppm), with optional powers "^n" (|n| <= 9) or
/// a trailing 2 / 3. Linear in the length of the text; text longer than kMaxQuantityLength is
/// refused. Throws std::invalid_argument with a short reason on malformed text.
Quantity parse(std::string_view text);

/// Parses text and checks it has the dimension of `kind`; a bare number is taken as SI.
/// Throws std::invalid_argument naming the expected kind and unit.
double parse_as(std::string_view text, const Kind& kind);

/// Formats an SI value with an engineering prefix, e.g. format(2.73e-4, "s") == "273 us".
std::string format(double si, std::string_view unit, int significant = 4);

}  // namespace piezo::units
