// libFuzzer target: the quantity parser ("250us", "90N/um", ...) and its dimension check.
#include <cstddef>
#include <cstdint>
#include <exception>
#include <string_view>

#include "units/quantity.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const char* const kinds[] = {"time", "mass", "stiffness", "damping", "capacitance", "dimensionless"};
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  try {
    const auto q = piezo::units::parse(text);
    (void)piezo::units::format(q.si, "s");
  } catch (const std::exception&) {
  }
  try {
    (void)piezo::units::parse_as(text, piezo::units::kind(kinds[size % 6]));
  } catch (const std::exception&) {
  }
  double v = 0;
  (void)piezo::units::scan_number(text, v);
  return 0;
}
