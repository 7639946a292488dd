#pragma once
// Comma-separated option values ("C,T,m,k,b").
#include <string>
#include <vector>

#include "text/text.hpp"

namespace piezo::app {

/// The non-empty items of a comma-separated list, in order.
inline std::vector<std::string> split_list(const std::string& s) {
  std::vector<std::string> out;
  for (const auto item : text::split(s, ','))
    if (!item.empty()) out.emplace_back(item);
  return out;
}

}  // namespace piezo::app
