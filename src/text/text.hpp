#pragma once
/// @file text.hpp
/// The one text module: trimming, splitting and ASCII case-insensitive comparison of the
/// library's small grammars (ranges, targets, quantities, CSV cells, scope headers).

#include <algorithm>
#include <cctype>
#include <cstddef>
#include <string>
#include <string_view>
#include <vector>

namespace piezo::text {

/// Spaces and tabs: what the option grammars trim.
inline constexpr std::string_view kBlanks = " \t";
/// Every C locale white-space character.
inline constexpr std::string_view kWhiteSpace = " \t\n\r\v\f";

/// The Levenshtein distance between a and b (insertions, deletions, substitutions): how close a
/// misspelt key or parameter name is to a known one.
inline std::size_t edit_distance(std::string_view a, std::string_view b) {
  std::vector<std::size_t> d(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j) d[j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    std::size_t prev = d[0];
    d[0] = i;
    for (std::size_t j = 1; j <= b.size(); ++j) {
      const std::size_t cur = d[j];
      const std::size_t sub = prev + (a[i - 1] == b[j - 1] ? 0 : 1);
      d[j] = std::min(std::min(d[j] + 1, d[j - 1] + 1), sub);
      prev = cur;
    }
  }
  return d[b.size()];
}

/// s without leading and trailing characters of `chars`.
inline std::string_view trim(std::string_view s, std::string_view chars = kBlanks) noexcept {
  const auto b = s.find_first_not_of(chars);
  if (b == std::string_view::npos) return {};
  return s.substr(b, s.find_last_not_of(chars) - b + 1);
}

/// The fields of s between the separators (n separators give n + 1 fields, empty ones kept),
/// each trimmed of `chars` (nothing trimmed when chars is empty). The views point into s.
inline std::vector<std::string_view> split(std::string_view s, char sep, std::string_view chars = {}) {
  std::vector<std::string_view> out;
  std::size_t i = 0;
  while (true) {
    const auto j = s.find(sep, i);
    const auto field = s.substr(i, j == std::string_view::npos ? std::string_view::npos : j - i);
    out.push_back(chars.empty() ? field : trim(field, chars));
    if (j == std::string_view::npos) break;
    i = j + 1;
  }
  return out;
}

/// split() as owned strings.
inline std::vector<std::string> split_copy(std::string_view s, char sep, std::string_view chars = {}) {
  std::vector<std::string> out;
  for (const auto f : split(s, sep, chars)) out.emplace_back(f);
  return out;
}

inline char lower(char c) noexcept { return static_cast<char>(std::tolower(static_cast<unsigned char>(c))); }

/// a == b ignoring ASCII case.
inline bool iequal(std::string_view a, std::string_view b) noexcept {
  if (a.size() != b.size()) return false;
  for (std::size_t i = 0; i < a.size(); ++i)
    if (lower(a[i]) != lower(b[i])) return false;
  return true;
}

/// s starts with prefix, ignoring ASCII case.
inline bool istarts(std::string_view s, std::string_view prefix) noexcept {
  return s.size() >= prefix.size() && iequal(s.substr(0, prefix.size()), prefix);
}

}  // namespace piezo::text
