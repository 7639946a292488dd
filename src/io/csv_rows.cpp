#include "io/csv_rows.hpp"

#include <cmath>
#include <stdexcept>
#include <unordered_set>

#include <fmt/format.h>

#include "io/atomic_file.hpp"

namespace piezo::io {

namespace {
bool needs_quotes(std::string_view s) { return s.find_first_of(",\"\r\n") != std::string_view::npos; }

std::string quote_field(std::string_view s) {
  if (!needs_quotes(s)) return std::string(s);
  std::string q = "\"";
  for (char c : s) {
    if (c == '"') q += '"';
    q += c;
  }
  q += '"';
  return q;
}
}  // namespace

std::string format_number(double v) {
  if (std::isnan(v)) return "nan";
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  return fmt::format("{}", v);
}

std::string format_cell(const CsvCell& c) {
  if (const auto* d = std::get_if<double>(&c)) return format_number(*d);
  if (const auto* i = std::get_if<std::int64_t>(&c)) return fmt::format("{}", *i);
  if (const auto* u = std::get_if<std::uint64_t>(&c)) return fmt::format("{}", *u);
  return quote_field(std::get<std::string>(c));
}

CsvTable::CsvTable(std::vector<std::string> columns) : columns_(std::move(columns)) {
  if (columns_.empty()) throw std::invalid_argument("csv columns: expected at least one column");
  std::unordered_set<std::string> seen;
  for (std::size_t i = 0; i < columns_.size(); ++i) {
    const auto& c = columns_[i];
    if (c.empty()) throw std::invalid_argument(fmt::format("csv column {}: expected a non-empty name", i + 1));
    if (needs_quotes(c))
      throw std::invalid_argument(fmt::format("csv column '{}': expected a name without ',', '\"' or line breaks", c));
    if (!seen.insert(c).second) throw std::invalid_argument(fmt::format("csv column '{}': duplicate name", c));
  }
}

std::size_t CsvTable::column(std::string_view name) const {
  for (std::size_t i = 0; i < columns_.size(); ++i)
    if (columns_[i] == name) return i;
  throw std::invalid_argument(fmt::format("csv column '{}': no such column", name));
}

void CsvTable::add_row(CsvRow cells) {
  if (cells.size() != columns_.size())
    throw std::invalid_argument(
        fmt::format("row {}: expected {} cells, got {}", rows_.size() + 1, columns_.size(), cells.size()));
  rows_.push_back(std::move(cells));
}

std::string CsvTable::header() const {
  std::string s;
  for (std::size_t i = 0; i < columns_.size(); ++i) {
    if (i) s += ',';
    s += columns_[i];
  }
  s += '\n';
  return s;
}

std::string CsvTable::line(std::size_t i) const {
  const auto& r = rows_.at(i);
  std::string s;
  for (std::size_t k = 0; k < r.size(); ++k) {
    if (k) s += ',';
    s += format_cell(r[k]);
  }
  s += '\n';
  return s;
}

std::string CsvTable::str() const {
  std::string s = header();
  for (std::size_t i = 0; i < rows_.size(); ++i) s += line(i);
  return s;
}

void CsvTable::write(const std::string& path) const {
  const std::string s = str();
  write_atomically(path, [&](std::ostream& o) { o.write(s.data(), static_cast<std::streamsize>(s.size())); });
}

}  // namespace piezo::io
