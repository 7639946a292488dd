#pragma once
/// @file csv_reader.hpp
/// The one CSV reader: lines of a delimited text (in memory or streamed), their row numbers and
/// their cells with 1-based column numbers, under one set of options (delimiters, trimming,
/// comment and blank lines, the byte order mark, the CR policy, limits on bytes, rows and
/// columns). It reads no numbers: its users (the scope captures, the numeric input tables, the
/// sweep shards' rows) give the cells their meaning and word their messages from the positions
/// and the `CsvError::problem` it reports.

#include <cstddef>
#include <cstdint>
#include <iosfwd>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "text/text.hpp"

namespace piezo::text {

/// What a line ending in "\r\n" means.
enum class CrPolicy {
  strip,   ///< "\r\n" is a line end like "\n" (scope exports, hand-written tables)
  refuse,  ///< a CsvError (problem crlf): the file must be as the writer wrote it (sweep shards)
};

/// Why the reader stopped.
enum class CsvProblem { crlf, nul, too_many_columns, too_many_rows, too_large };

struct CsvOptions {
  std::string_view delimiters = ",";  ///< any of these characters ends a cell (",;\t": either)
  std::string_view trim = kBlanks;    ///< trimmed from both ends of every cell
  char comment = '\0';                ///< a line starting with it is skipped ('\0': none)
  bool skip_blank = false;            ///< lines that are empty once trimmed are skipped
  bool skip_bom = true;               ///< a UTF-8 byte order mark before the first line is skipped
  bool refuse_nul = false;            ///< a NUL byte in a kept line is a CsvError (problem nul)
  CrPolicy cr = CrPolicy::strip;
  std::size_t max_columns = 0;        ///< more cells in a row is a CsvError (0: no limit)
  std::size_t max_rows = 0;           ///< more lines is a CsvError (0: no limit)
  std::uintmax_t max_bytes = 0;       ///< more bytes is a CsvError (0: no limit; a file read whole is
                                      ///< bounded before by text::read_bounded)
};

/// A refusal by the reader, at a row (1-based; 0: the file as a whole) and a column (1-based;
/// 0: the row as a whole). what() is "row R: ..." (or the file's problem) without a file name.
struct CsvError : std::runtime_error {
  CsvError(CsvProblem p, std::size_t r, std::size_t c, const std::string& what)
      : std::runtime_error(what), problem(p), row(r), column(c) {}
  CsvProblem problem;
  std::size_t row;
  std::size_t column;
};

/// One line of the text.
struct CsvLine {
  std::string_view text;    ///< without its line end (valid until the next call of next())
  std::size_t row = 0;      ///< 1-based line number in the file (skipped lines counted)
  bool terminated = false;  ///< the line ended in '\n' (false only for the file's last line)
};

/// One cell of a line.
struct CsvCell {
  std::string_view text;    ///< trimmed per CsvOptions::trim
  std::size_t column = 0;   ///< 1-based
};

/// Calls f(cell) for every cell of `line` in order, without storing them (a row of any width
/// costs no memory); the cells as split_cells() gives them.
template <class F>
void for_each_cell(std::string_view line, const CsvOptions& options, F&& f) {
  std::size_t i = 0, column = 0;
  while (true) {
    const auto j = line.find_first_of(options.delimiters, i);
    const auto field = line.substr(i, j == std::string_view::npos ? std::string_view::npos : j - i);
    f(CsvCell{options.trim.empty() ? field : trim(field, options.trim), ++column});
    if (j == std::string_view::npos) break;
    i = j + 1;
  }
}

/// The cells of `line` split at options.delimiters and trimmed of options.trim (n delimiters
/// give n + 1 cells), numbered from 1; no limit checked.
std::vector<CsvCell> split_cells(std::string_view line, const CsvOptions& options);
/// split_cells() as views, the empty cells at the end of the line dropped (a trailing delimiter).
std::vector<std::string_view> split_fields(std::string_view line, const CsvOptions& options);

/// A forward cursor over the lines of a text held in memory or read from a stream.
class CsvReader {
 public:
  /// Reads `text` (kept by view: it must outlive the reader).
  CsvReader(std::string_view text, CsvOptions options);
  /// Reads `in` line by line (a merge of large shards never holds a whole file).
  CsvReader(std::istream& in, CsvOptions options);

  /// The next line the options keep; false at the end. Throws CsvError per the options.
  bool next(CsvLine& line);
  /// The cells of `line` split at the delimiters, trimmed; n delimiters give n + 1 cells.
  /// Throws CsvError (too_many_columns) past max_columns, naming the row of the last line read.
  std::vector<CsvCell> cells(std::string_view line) const;

  std::size_t row() const noexcept { return row_; }  ///< the row of the last line read (0 before)
  const CsvOptions& options() const noexcept { return opt_; }

 private:
  bool raw_next(std::string_view& line, bool& terminated);

  CsvOptions opt_;
  std::string_view text_;
  std::istream* in_ = nullptr;
  std::string buffer_;
  std::size_t pos_ = 0;
  std::uintmax_t bytes_ = 0;
  std::size_t row_ = 0;
};

}  // namespace piezo::text
