// libFuzzer target: --set override strings (one per input line) applied to the default config.
#include <cstddef>
#include <cstdint>
#include <exception>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "io/config_loader.hpp"

namespace {
nlohmann::json g_default;
}

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  std::ifstream f(PIEZO_SOURCE_DIR "/configs/default.json");
  std::stringstream ss;
  ss << f.rdbuf();
  g_default = piezo::io::parse_config_text(ss.str(), "default.json");
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  std::vector<std::string> sets;
  for (size_t b = 0; b <= text.size() && sets.size() < 8;) {
    size_t e = text.find('\n', b);
    if (e == std::string::npos) e = text.size();
    sets.push_back(text.substr(b, e - b));
    b = e + 1;
  }
  nlohmann::json doc = g_default;
  try {
    piezo::io::apply_overrides(doc, sets);
    (void)piezo::io::config_from_json(doc, "/nonexistent-piezo-fuzz", "default.json");
  } catch (const std::exception&) {
  }
  return 0;
}
