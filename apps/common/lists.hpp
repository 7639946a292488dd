#pragma once
// Comma-separated option values ("C,T,m,k,b").
#include <string>
#include <vector>

namespace piezo::app {

/// The non-empty items of a comma-separated list, in order.
inline std::vector<std::string> split_list(const std::string& s) {
  std::vector<std::string> out;
  std::size_t i = 0;
  while (i <= s.size()) {
    const auto j = s.find(',', i);
    const std::string item = s.substr(i, j == std::string::npos ? std::string::npos : j - i);
    if (!item.empty()) out.push_back(item);
    if (j == std::string::npos) break;
    i = j + 1;
  }
  return out;
}

}  // namespace piezo::app
