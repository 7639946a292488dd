#include "scope/capture.hpp"
#include "text/text.hpp"

#include <fmt/format.h>

#include <array>
#include <cctype>

namespace piezo::scope {
namespace {

constexpr std::array<std::pair<Format, std::string_view>, 9> kNames = {{
    {Format::automatic, "auto"},
    {Format::plain, "plain"},
    {Format::tek, "tek"},
    {Format::tds, "tds"},
    {Format::keysight, "keysight"},
    {Format::rigol, "rigol"},
    {Format::lecroy, "lecroy"},
    {Format::siglent, "siglent"},
    {Format::semicolon, "semicolon"},
}};

using text::lower;
bool is_digit(char c) noexcept { return c >= '0' && c <= '9'; }
bool is_alpha(char c) noexcept { return std::isalpha(static_cast<unsigned char>(c)) != 0; }

using text::iequal;
using text::istarts;

// Digits at the start of s (at most 3, value >= 1); `used` receives how many characters.
int leading_number(std::string_view s, std::size_t& used) noexcept {
  int n = 0;
  used = 0;
  while (used < s.size() && is_digit(s[used]) && used < 4) n = n * 10 + (s[used++] - '0');
  if (used == 0 || used > 3 || n == 0) return 0;
  if (used < s.size() && is_digit(s[used])) return 0;
  return n;
}

}  // namespace

std::string_view format_name(Format f) {
  for (const auto& [k, v] : kNames)
    if (k == f) return v;
  return "?";
}

Format parse_format(std::string_view name) {
  for (const auto& [k, v] : kNames)
    if (iequal(v, name)) return k;
  std::string list;
  for (const auto& [k, v] : kNames) list += (list.empty() ? "" : ", ") + std::string(v);
  throw std::invalid_argument(fmt::format("unknown scope format '{}': expected one of {}", name, list));
}

ReadError::ReadError(std::string file, std::size_t row, const std::string& what)
    : std::runtime_error(row ? fmt::format("{}: row {}: {}", file, row, what) : fmt::format("{}: {}", file, what)),
      file_(std::move(file)),
      row_(row) {}

int channel_number(std::string_view s) noexcept {
  while (!s.empty() && (s.front() == ' ' || s.front() == '"')) s.remove_prefix(1);
  std::size_t skip = 0;
  if (istarts(s, "channel"))
    skip = 7;
  else if (istarts(s, "chan"))
    skip = 4;
  else if (istarts(s, "ch"))
    skip = 2;
  else if (istarts(s, "c"))
    skip = 1;
  s.remove_prefix(skip);
  if (skip > 1)
    while (!s.empty() && (s.front() == ' ' || s.front() == '_')) s.remove_prefix(1);
  std::size_t used = 0;
  const int n = leading_number(s, used);
  if (n == 0) return 0;
  s.remove_prefix(used);
  // What may follow the number: a unit or a decoration, never another word ("C2x" is not C2).
  if (!s.empty() && (is_alpha(s.front()) || is_digit(s.front()))) return 0;
  return n;
}

namespace {

// Channel number of one alphanumeric token of a file name (lower case): "ch2", "chan2",
// "channel2", "c2", "c2trace00000" (LeCroy), "f0000ch2" (Tektronix TDS); 0 for anything else.
int token_channel(std::string_view t) noexcept {
  std::size_t used = 0;
  if (t.size() > 1 && t[0] == 'f' && is_digit(t[1])) {  // "f0000ch2"
    std::size_t k = 1;
    while (k < t.size() && is_digit(t[k])) ++k;
    t.remove_prefix(k);
    if (!istarts(t, "ch")) return 0;
  }
  for (std::string_view p : {"channel", "chan", "ch", "c"}) {
    if (!istarts(t, p)) continue;
    const std::string_view rest = t.substr(p.size());
    const int n = leading_number(rest, used);
    if (n == 0) return 0;
    const std::string_view tail = rest.substr(used);
    if (tail.empty()) return n;
    if (p == "c" && istarts(tail, "trace")) {  // "c2trace00000"
      for (char ch : tail.substr(5))
        if (!is_digit(ch)) return 0;
      return n;
    }
    return 0;
  }
  return 0;
}

bool is_alnum(char c) noexcept { return is_digit(c) || is_alpha(c); }

}  // namespace

FileNameChannel channel_in_file_name(std::string_view path) {
  if (const auto slash = path.find_last_of("/\\"); slash != std::string_view::npos) path.remove_prefix(slash + 1);
  // The extension (".csv", ".CSV", ".txt") is not part of the name.
  std::string_view stem = path;
  if (const auto dot = stem.rfind('.'); dot != std::string_view::npos && dot > 0 && stem.size() - dot <= 5) {
    bool ext = true;
    for (char c : stem.substr(dot + 1)) ext &= is_alnum(c);
    if (ext) stem = stem.substr(0, dot);
  }
  FileNameChannel out;
  std::string seen;
  std::size_t last_begin = 0, last_end = 0;
  for (std::size_t i = 0; i < stem.size();) {
    if (!is_alnum(stem[i])) {
      ++i;
      continue;
    }
    std::size_t j = i;
    while (j < stem.size() && is_alnum(stem[j])) ++j;
    const std::string_view tok = stem.substr(i, j - i);
    std::string low(tok);
    for (char& c : low) c = lower(c);
    if (const int n = token_channel(low)) {
      if (out.number != 0 && out.number != n) out.ambiguous = true;
      if (out.number == 0) out.number = n;
      out.tokens += (out.tokens.empty() ? "'" : ", '") + std::string(tok) + "'";
    }
    last_begin = i;
    last_end = j;
    i = j;
  }
  // "capture_2.csv": a bare channel number 1..8 after '_' ending the name, only when nothing else
  // in the name names a channel.
  if (out.number == 0 && last_end == stem.size() && last_begin > 0 && stem[last_begin - 1] == '_' &&
      last_end - last_begin == 1 && stem[last_begin] >= '1' && stem[last_begin] <= '8') {
    out.number = stem[last_begin] - '0';
    out.tokens = "'_" + std::string(stem.substr(last_begin, 1)) + "'";
  }
  if (out.ambiguous) out.number = 0;
  return out;
}

int channel_number_in_file_name(std::string_view path) noexcept {
  try {
    return channel_in_file_name(path).number;
  } catch (...) {
    return 0;
  }
}

const Channel* Capture::find(std::string_view name) const noexcept {
  for (const auto& c : channels)
    if (c.name == name) return &c;
  for (const auto& c : channels)
    if (iequal(c.name, name)) return &c;
  if (const int n = channel_number(name)) {
    const std::string alias = "CH" + std::to_string(n);
    for (const auto& c : channels)
      if (c.alias == alias) return &c;
  }
  return nullptr;
}

const Channel& Capture::channel(std::string_view name) const {
  if (const Channel* c = find(name)) return *c;
  std::string src;
  for (const auto& f : files) src += (src.empty() ? "" : ", ") + f;
  throw std::invalid_argument(fmt::format("{}: no channel '{}'; available: {}", src.empty() ? "capture" : src, name,
                                          channels.empty() ? std::string("none") : channel_list()));
}

std::string Capture::channel_list() const {
  std::string out;
  for (const auto& c : channels) {
    if (!out.empty()) out += ", ";
    out += c.name;
    if (!c.alias.empty() && c.alias != c.name) out += " = " + c.alias;
  }
  return out;
}

}  // namespace piezo::scope
