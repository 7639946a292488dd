// libFuzzer target: a whole config file's text -> strict JSON parse -> schema -> Scenario.
#include <cstddef>
#include <cstdint>
#include <exception>
#include <string>

#include "io/config_loader.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    const auto doc = piezo::io::parse_config_text(text, "fuzz.json");
    // Relative CSV paths resolve into a folder that does not exist.
    (void)piezo::io::config_from_json(doc, "/nonexistent-piezo-fuzz", "fuzz.json");
  } catch (const std::exception&) {
  }
  return 0;
}
