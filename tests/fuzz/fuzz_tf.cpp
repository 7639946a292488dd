// libFuzzer target: transfer-function expressions, parsed and built into a controller.
#include <cstddef>
#include <cstdint>
#include <exception>
#include <string>

#include "control/controller.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    auto p = piezo::control::parse_tf(text);
    piezo::control::Controller c(p.gain, std::move(p.sections), 20e-6, piezo::control::Structure::feedback, {}, 0);
    for (int i = 0; i < 4; ++i) (void)c.step(i == 0 ? 1.0 : 0.0);
  } catch (const std::exception&) {
  }
  return 0;
}
