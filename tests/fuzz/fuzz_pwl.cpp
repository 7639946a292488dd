// libFuzzer target: the two-column CSV reader of pwl references and forces.
#include <cstddef>
#include <cstdint>
#include <exception>
#include <string>
#include <vector>

#include "io/config_loader.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  std::vector<double> t, x;
  try {
    piezo::io::parse_two_columns(text, "fuzz.csv", t, x);
  } catch (const std::exception&) {
  }
  return 0;
}
