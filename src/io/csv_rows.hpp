#pragma once
/// @file csv_rows.hpp
/// Flat CSV tables for batch results: a header of column names, rows of numbers, integers and
/// text. Deterministic bytes: numbers are printed as the shortest decimal that reads back to
/// the same double (fmt "{}", independent of the locale), NaN as "nan", infinities as "inf" and
/// "-inf"; text containing a comma, quote or line break is quoted as in RFC 4180 (quotes
/// doubled); lines end with "\n". Nothing time-dependent is written.

#include <cstdint>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

namespace piezo::io {

/// One cell: a double, a signed or unsigned integer (seeds), or text.
using CsvCell = std::variant<double, std::int64_t, std::uint64_t, std::string>;
using CsvRow = std::vector<CsvCell>;

/// Shortest round-trip decimal of v ("0.1", "1e-05", "-2.5e+20"); "nan", "inf", "-inf".
std::string format_number(double v);
/// One cell as written in the file.
std::string format_cell(const CsvCell& c);

/// A table with fixed columns; rows are kept in the order they are added.
class CsvTable {
 public:
  /// Throws std::invalid_argument for no columns, an empty or duplicate name, or a name that
  /// would need quoting (',', '"', line breaks).
  explicit CsvTable(std::vector<std::string> columns);

  const std::vector<std::string>& columns() const { return columns_; }
  /// Index of a column; throws std::invalid_argument naming it when it does not exist.
  std::size_t column(std::string_view name) const;
  std::size_t rows() const { return rows_.size(); }
  const CsvRow& row(std::size_t i) const { return rows_.at(i); }

  /// Appends a row; throws std::invalid_argument("row <n>: expected <k> cells, got <m>").
  void add_row(CsvRow cells);

  /// The header line (with its "\n").
  std::string header() const;
  /// Row i as one line (with its "\n").
  std::string line(std::size_t i) const;
  /// Header and every row.
  std::string str() const;
  /// Writes str() to `path` through io::write_atomically.
  void write(const std::string& path) const;

 private:
  std::vector<std::string> columns_;
  std::vector<CsvRow> rows_;
};

}  // namespace piezo::io
