#pragma once
/// @file text.hpp
/// Case-insensitive ASCII helpers shared by the scope readers (internal).

#include <cctype>
#include <cstddef>
#include <string_view>

namespace piezo::scope::text {

inline char lower(char c) noexcept { return static_cast<char>(std::tolower(static_cast<unsigned char>(c))); }

inline bool iequal(std::string_view a, std::string_view b) noexcept {
  if (a.size() != b.size()) return false;
  for (std::size_t i = 0; i < a.size(); ++i)
    if (lower(a[i]) != lower(b[i])) return false;
  return true;
}

inline bool istarts(std::string_view s, std::string_view prefix) noexcept {
  return s.size() >= prefix.size() && iequal(s.substr(0, prefix.size()), prefix);
}

}  // namespace piezo::scope::text
