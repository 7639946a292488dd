#include "scope/readers.hpp"
#include "text/csv_reader.hpp"
#include "text/file.hpp"
#include "text/text.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <memory>
#include <system_error>

#include "units/quantity.hpp"

namespace piezo::scope {
namespace {

constexpr std::string_view kTried = "plain, semicolon, tek, tds, keysight, rigol, lecroy, siglent";
constexpr std::size_t kMetaRows = 200;  // longest metadata block searched for the header row

using text::lower;

using text::iequal;
using text::istarts;

bool is_space(char c) noexcept { return c == ' ' || c == '\t'; }

/// What a cell is trimmed of: blanks and the quotes around it.
constexpr std::string_view kCell = " \t\"";
std::string_view cell_text(std::string_view s) noexcept { return text::trim(s, kCell); }

// Short printable excerpt of a cell or line for messages.
std::string excerpt(std::string_view s) {
  std::string out;
  for (char c : s.substr(0, 40)) out += std::isprint(static_cast<unsigned char>(c)) ? c : '?';
  if (s.size() > 40) out += "...";
  return out;
}

// The export's lines, read by the one CSV reader: '\n' or "\r\n" terminated, UTF-8 BOM skipped,
// 1-based rows; its cells are trimmed of blanks and quotes.
text::CsvOptions csv_options(char delim) {
  text::CsvOptions o;
  o.delimiters = delim == ';' ? ";" : delim == '\t' ? "\t" : ",";
  o.trim = kCell;
  return o;
}

class Lines {
 public:
  explicit Lines(std::string_view text) : reader_(text, csv_options(',')) {}
  bool next(std::string_view& line) {
    text::CsvLine l;
    if (!reader_.next(l)) return false;
    line = l.text;
    return true;
  }
  // Next line that is not blank; false at the end.
  bool next_nonblank(std::string_view& line) {
    while (next(line))
      if (!cell_text(line).empty()) return true;
    return false;
  }
  std::size_t row() const noexcept { return reader_.row(); }

 private:
  text::CsvReader reader_;
};

// Cells of a header or metadata line, trimmed, trailing empty cells dropped.
std::vector<std::string_view> cells_of(std::string_view line, char delim) {
  return text::split_fields(line, csv_options(delim));
}

std::string join_from(const std::vector<std::string_view>& cells, std::size_t first) {
  std::string out;
  for (std::size_t i = first; i < cells.size(); ++i) {
    if (i > first) out += ',';
    out += cells[i];
  }
  return out;
}

// One number at p (leading blanks skipped). Returns the end of the number, nullptr if the text
// there is not a number. With decimal_comma, "7,5" is 7.5: the cell is copied to a stack buffer
// only when from_chars stops at a comma.
const char* parse_number(const char* p, const char* end, char delim, bool decimal_comma, double& v) noexcept {
  while (p < end && is_space(*p)) ++p;
  const char* start = p;
  if (p < end && *p == '+') {
    ++p;
    if (p < end && (*p == '-' || *p == '+')) return nullptr;
  }
  auto [q, ec] = std::from_chars(p, end, v);
  if (ec == std::errc::result_out_of_range) {
    v = HUGE_VAL;  // reported as not finite
  } else if (ec != std::errc()) {
    return nullptr;
  }
  if (decimal_comma && q < end && *q == ',') {
    const auto* d = static_cast<const char*>(std::memchr(start, delim, static_cast<std::size_t>(end - start)));
    const char* cell_end = d ? d : end;
    while (cell_end > start && is_space(cell_end[-1])) --cell_end;
    char buf[64];
    const std::size_t n = static_cast<std::size_t>(cell_end - p);
    if (n >= sizeof buf) return nullptr;
    for (std::size_t i = 0; i < n; ++i) buf[i] = p[i] == ',' ? '.' : p[i];
    auto [r, ec2] = std::from_chars(buf, buf + n, v);
    if (ec2 == std::errc::result_out_of_range)
      v = HUGE_VAL;
    else if (ec2 != std::errc() || r != buf + n)
      return nullptr;
    q = cell_end;
  }
  return q;
}

bool is_number(std::string_view cell) noexcept {
  double v = 0.0;
  const char* e = parse_number(cell.data(), cell.data() + cell.size(), ',', false, v);
  return e == cell.data() + cell.size() && !cell.empty();
}

// How the numeric rows of a layout look: `skip` leading cells ignored (Tektronix TDS columns
// A-C), then `ncols` numbers; one trailing delimiter is accepted.
struct RowSpec {
  char delim = ',';
  bool decimal_comma = false;
  std::size_t skip = 0;
  std::size_t ncols = 0;
};

std::size_t count_cells(std::string_view line, char delim) {
  std::size_t n = 1 + static_cast<std::size_t>(std::count(line.begin(), line.end(), delim));
  if (!line.empty() && cell_text(line.substr(line.find_last_of(delim) + 1)).empty() && n > 1) --n;  // trailing delimiter
  return n;
}

[[noreturn]] void ragged(const std::string& file, std::size_t row, std::string_view line, const RowSpec& sp) {
  throw ReadError(file, row,
                  fmt::format("{} cells, expected {} (ragged row)", count_cells(line, sp.delim), sp.skip + sp.ncols));
}

[[noreturn]] void bad_cell(const std::string& file, std::size_t row, const RowSpec& sp, std::size_t col, const char* p,
                           const char* end) {
  while (p < end && is_space(*p)) ++p;
  const auto* d = static_cast<const char*>(std::memchr(p, sp.delim, static_cast<std::size_t>(end - p)));
  const std::string_view cell = cell_text(std::string_view(p, static_cast<std::size_t>((d ? d : end) - p)));
  if (cell.empty()) throw ReadError(file, row, fmt::format("column {} is empty, expected a number", sp.skip + col + 1));
  throw ReadError(file, row,
                  fmt::format("column {} is '{}', expected a number{}", sp.skip + col + 1, excerpt(cell),
                              sp.decimal_comma ? " (decimal comma)" : ""));
}

// Parses one data row into out[0..ncols). Throws ReadError naming the row on any defect.
void parse_row(std::string_view line, const RowSpec& sp, double* out, const std::string& file, std::size_t row) {
  const char* p = line.data();
  const char* end = p + line.size();
  for (std::size_t i = 0; i < sp.skip; ++i) {
    const auto* d = static_cast<const char*>(std::memchr(p, sp.delim, static_cast<std::size_t>(end - p)));
    if (!d) ragged(file, row, line, sp);
    p = d + 1;
  }
  for (std::size_t c = 0; c < sp.ncols; ++c) {
    double v = 0.0;
    const char* q = parse_number(p, end, sp.delim, sp.decimal_comma, v);
    if (!q) {
      const char* s = p;
      while (s < end && is_space(*s)) ++s;
      if (s == end && c > 0) ragged(file, row, line, sp);
      bad_cell(file, row, sp, c, p, end);
    }
    while (q < end && is_space(*q)) ++q;
    if (!std::isfinite(v))
      throw ReadError(file, row,
                      fmt::format("column {} is '{}', expected a finite number", sp.skip + c + 1,
                                  excerpt(cell_text(std::string_view(p, static_cast<std::size_t>(q - p))))));
    out[c] = v;
    if (c + 1 < sp.ncols) {
      if (q == end) ragged(file, row, line, sp);
      if (*q != sp.delim) bad_cell(file, row, sp, c, p, end);
      p = q + 1;
    } else if (q < end) {
      if (*q != sp.delim) bad_cell(file, row, sp, c, p, end);
      ++q;
      while (q < end && is_space(*q)) ++q;
      if (q < end) ragged(file, row, line, sp);
    }
  }
}

// Reads all remaining rows as numbers into cols[0..ncols). Blank lines may only end the file.
// `first_row` receives the row of the first sample. The columns grow as rows arrive (nothing is
// reserved from the header: a wide header over a few short rows costs its width once, not per row).
std::size_t read_table(Lines& lines, const std::string& file, const RowSpec& sp, std::vector<std::vector<double>>& cols,
                       std::size_t header_row) {
  cols.assign(sp.ncols, {});
  std::vector<double> row(sp.ncols);
  std::string_view line;
  std::size_t first_row = 0, blank_row = 0;
  while (lines.next(line)) {
    const std::size_t r = lines.row();
    if (cell_text(line).empty()) {
      if (!blank_row) blank_row = r;
      continue;
    }
    if (blank_row) throw ReadError(file, blank_row, "blank line inside the data, expected a row of numbers");
    if (!first_row) first_row = r;
    parse_row(line, sp, row.data(), file, r);
    for (std::size_t c = 0; c < sp.ncols; ++c) cols[c].push_back(row[c]);
  }
  if (!first_row) throw ReadError(file, header_row, "header row is not followed by any data row, expected samples");
  return first_row;
}

// SI unit and scale of a unit text as exports write it ("Volt", "Ampere", "second", "mV", "us").
struct Unit {
  std::string text;  // SI symbol, or the text as written when it is no known quantity
  double scale = 1.0;
};

Unit si_unit(std::string_view text) {
  text = cell_text(text);
  if (text.empty()) return {};
  if (iequal(text, "volt") || iequal(text, "volts")) return {"V", 1.0};
  if (iequal(text, "ampere") || iequal(text, "amperes") || iequal(text, "amp") || iequal(text, "amps"))
    return {"A", 1.0};
  if (iequal(text, "second") || iequal(text, "seconds") || iequal(text, "sec") || text == "S") return {"s", 1.0};
  // units::parse splits runs of symbols recursively and repeats '^' powers: give it only short
  // unit texts of letters and '/' (a scope writes "mV", "uA", "ms"), never arbitrary cell text.
  const bool plausible = text.size() <= 8 && std::all_of(text.begin(), text.end(), [](char ch) {
                           return std::isalpha(static_cast<unsigned char>(ch)) || ch == '/' || (ch & 0x80);
                         });
  if (plausible) {
    try {
      const auto q = units::parse("1" + std::string(text));
      for (std::string_view k : {"time", "voltage", "current", "length"}) {
        const auto& kind = units::kind(k);
        if (!q.bare && q.dim == kind.dim) return {std::string(kind.si_unit), q.si};
      }
    } catch (const std::exception&) {
    }
  }
  return {std::string(text), 1.0};
}

// Unit written in a column name: "CH2 [V]", "CH2(mV)", and for the time column "time_s", "t_us".
Unit unit_in_name(std::string_view name, bool time_column) {
  for (const auto& [open, close] : {std::pair{'[', ']'}, std::pair{'(', ')'}}) {
    const auto b = name.rfind(open);
    const auto e = name.rfind(close);
    if (b != std::string_view::npos && e != std::string_view::npos && e > b + 1)
      return si_unit(name.substr(b + 1, e - b - 1));
  }
  if (time_column)
    if (const auto u = name.rfind('_'); u != std::string_view::npos) {
      Unit unit = si_unit(name.substr(u + 1));
      if (unit.text == "s") return unit;
    }
  return {};
}

double meta_number(std::string_view text) {
  text = cell_text(text);
  if (const auto colon = text.find(':'); colon != std::string_view::npos) text = cell_text(text.substr(colon + 1));
  double v = 0.0;
  const char* e = parse_number(text.data(), text.data() + text.size(), ',', false, v);
  return (e == text.data() + text.size() && !text.empty() && std::isfinite(v)) ? v : 0.0;
}

// v = offset + s * v (unit conversion, Rigol's Start + index * Increment); a result out of the
// double range is an error at its row. Column `col` is 1-based.
void to_si(std::vector<double>& v, double s, double offset, const std::string& file, std::size_t first_row,
           std::size_t col) {
  if (s == 1.0 && offset == 0.0) return;
  for (std::size_t i = 0; i < v.size(); ++i) {
    v[i] = offset + s * v[i];
    if (!std::isfinite(v[i]))
      throw ReadError(file, first_row + i, fmt::format("column {} is out of range once converted to SI", col));
  }
}

// Checks the time vector, sets record length and sample interval, and gives every channel its
// canonical alias (rules in capture.hpp / docs/scope-formats.md).
void finish(Capture& c, const std::string& file, std::size_t first_row, std::size_t header_row) {
  const auto& t = c.time;
  if (t.size() < 2) throw ReadError(file, first_row, "only one data row, expected at least two samples");
  for (std::size_t i = 1; i < t.size(); ++i) {
    if (t[i] > t[i - 1]) continue;
    const std::size_t r = first_row + i;
    if (t[i] == t[i - 1])
      throw ReadError(file, r, fmt::format("time {} s repeats row {}, expected strictly increasing time", t[i], r - 1));
    throw ReadError(file, r,
                    fmt::format("time {} s is before {} s of row {}, expected increasing time", t[i], t[i - 1], r - 1));
  }
  c.record_length = t.size();
  c.first_row = first_row;
  // The stated interval is kept when the time column agrees with it to 0.1 %, else the measured one.
  const double measured = (t.back() - t.front()) / static_cast<double>(t.size() - 1);
  if (!std::isfinite(measured) || !(measured > 0.0))
    throw ReadError(file, first_row, "time column spans more than the double range, expected seconds");
  if (!(std::abs(c.sample_interval - measured) <= 1e-3 * measured)) c.sample_interval = measured;
  c.files = {file};

  std::vector<int> num(c.channels.size());
  bool any = false;
  for (std::size_t i = 0; i < num.size(); ++i) any |= (num[i] = channel_number(c.channels[i].name)) != 0;
  if (num.size() == 1 && !any) {
    const int n = channel_number_in_file_name(file);
    c.channels[0].alias = "CH" + std::to_string(n ? n : 1);
    return;
  }
  for (std::size_t i = 0; i < num.size(); ++i) {
    if (!any) {
      c.channels[i].alias = "CH" + std::to_string(i + 1);
      continue;
    }
    if (!num[i]) continue;
    for (std::size_t j = 0; j < i; ++j)
      if (num[j] == num[i])
        throw ReadError(file, header_row,
                        fmt::format("channels '{}' and '{}' both name CH{}, expected distinct channels",
                                    excerpt(c.channels[j].name), excerpt(c.channels[i].name), num[i]));
    c.channels[i].alias = "CH" + std::to_string(num[i]);
  }
}

// Builds the capture from parsed columns: cols[0] is time, cols[1..] the channels.
Capture assemble(Format f, const std::string& file, std::vector<std::vector<double>>& cols,
                 const std::vector<std::string>& names, const std::vector<Unit>& units, double time_scale,
                 std::size_t first_row) {
  Capture c;
  c.format = f;
  c.time = std::move(cols[0]);
  to_si(c.time, time_scale, 0.0, file, first_row, 1);
  for (std::size_t i = 0; i < names.size(); ++i) {
    Channel ch;
    ch.name = names[i];
    ch.file = file;
    ch.values = std::move(cols[i + 1]);
    if (i < units.size()) {
      ch.unit = units[i].text;
      to_si(ch.values, units[i].scale, 0.0, file, first_row, i + 2);
    }
    c.channels.push_back(std::move(ch));
  }
  return c;
}

void add_meta(Capture& c, const std::vector<std::string_view>& cells) {
  if (!cells.empty() && !cells[0].empty()) c.metadata.emplace_back(std::string(cells[0]), join_from(cells, 1));
}

Capture read_delimited(std::string_view text, const std::string& file, char delim, bool decimal_comma, Format f) {
  Lines lines(text);
  std::string_view line;
  if (!lines.next_nonblank(line)) throw ReadError(file, 0, "empty file, expected a header row and samples");
  const std::size_t header_row = lines.row();
  const auto cells = cells_of(line, delim);
  if (cells.size() < 2)
    throw ReadError(file, header_row,
                    fmt::format("expected a header row 'time{}channel...' with at least one channel", delim));
  if (is_number(cells[0])) throw ReadError(file, header_row, "expected a header row naming the columns, got numbers");
  std::vector<std::string> names;
  std::vector<Unit> units;
  for (std::size_t i = 1; i < cells.size(); ++i) {
    if (cells[i].empty())
      throw ReadError(file, header_row, fmt::format("column {} has no name, expected a channel name", i + 1));
    names.emplace_back(cells[i]);
    units.push_back(unit_in_name(cells[i], false));
  }
  const Unit tu = unit_in_name(cells[0], true);
  if (!tu.text.empty() && tu.text != "s")
    throw ReadError(
        file, header_row,
        fmt::format("time column '{}' is in {}, expected a time unit", excerpt(cells[0]), excerpt(tu.text)));
  std::vector<std::vector<double>> cols;
  const RowSpec sp{delim, decimal_comma, 0, cells.size()};
  const std::size_t first = read_table(lines, file, sp, cols, header_row);
  Capture c = assemble(f, file, cols, names, units, tu.scale, first);
  finish(c, file, first, header_row);
  return c;
}

// Metadata rows "key,value..." up to the header row whose first cell is `header` (case-insensitive).
// Returns the header cells; the metadata go into c.metadata.
std::vector<std::string_view> metadata_until(Lines& lines, Capture& c, const std::string& file, std::string_view header,
                                             std::string_view layout) {
  std::string_view line;
  while (lines.next(line)) {
    auto cells = cells_of(line, ',');
    if (!cells.empty() && iequal(cells[0], header)) return cells;
    if (lines.row() >= kMetaRows) break;
    add_meta(c, cells);
  }
  if (lines.row() == 0) throw ReadError(file, 0, "empty file, expected a header row and samples");
  throw ReadError(file, lines.row(),
                  fmt::format("no '{},...' header row after the metadata, expected the {} layout", header, layout));
}

const std::string* meta(const Capture& c, std::string_view key) {
  for (const auto& [k, v] : c.metadata)
    if (iequal(k, key)) return &v;
  return nullptr;
}

}  // namespace

Capture read_plain(std::string_view text, const std::string& file) {
  return read_delimited(text, file, ',', false, Format::plain);
}

Capture read_semicolon(std::string_view text, const std::string& file) {
  return read_delimited(text, file, ';', true, Format::semicolon);
}

Capture read_tek(std::string_view text, const std::string& file) {
  Lines lines(text);
  Capture meta_block;
  const auto head = metadata_until(lines, meta_block, file, "TIME", "Tektronix MSO/MDO 'TIME,CH1,...'");
  const std::size_t header_row = lines.row();
  if (head.size() < 2) throw ReadError(file, header_row, "expected 'TIME,CH1,...' with at least one channel");
  std::vector<std::string> names(head.begin() + 1, head.end());
  std::vector<Unit> units;
  if (const auto* vu = meta(meta_block, "Vertical Units")) {
    const auto u = cells_of(*vu, ',');
    if (u.size() == names.size())
      for (const auto& s : u) units.push_back(si_unit(s));
  }
  Unit tu{"s", 1.0};
  if (const auto* hu = meta(meta_block, "Horizontal Units")) tu = si_unit(*hu);
  if (tu.text != "s") throw ReadError(file, header_row, "Horizontal Units is not a time unit, expected s");
  std::vector<std::vector<double>> cols;
  const std::size_t first = read_table(lines, file, {',', false, 0, head.size()}, cols, header_row);
  Capture c = assemble(Format::tek, file, cols, names, units, tu.scale, first);
  c.metadata = std::move(meta_block.metadata);
  if (const auto* m = meta(c, "Model")) c.model = *m;
  if (const auto* si = meta(c, "Sample Interval")) c.sample_interval = meta_number(*si) * tu.scale;
  finish(c, file, first, header_row);
  return c;
}

Capture read_tds(std::string_view text, const std::string& file) {
  Lines lines(text);
  Capture c;
  c.format = Format::tds;
  std::vector<std::vector<double>> cols(2);
  const RowSpec sp{',', false, 3, 2};
  double row[2];
  std::string_view line;
  std::size_t first = 0, blank = 0;
  while (lines.next(line)) {
    if (cell_text(line).empty()) {
      if (!blank) blank = lines.row();
      continue;
    }
    if (blank) throw ReadError(file, blank, "blank line inside the data, expected a row of numbers");
    if (!first) {
      first = lines.row();
      auto cells = cells_of(line, ',');
      if (cells.empty() || !iequal(cells[0], "Record Length"))
        throw ReadError(file, first, "expected 'Record Length,...' in column A (Tektronix TDS layout)");
    }
    if (line.front() != ',' && lines.row() <= kMetaRows) {  // metadata in columns A-B
      const auto a = line.find(',');
      const auto b = a == std::string_view::npos ? a : line.find(',', a + 1);
      add_meta(c, cells_of(line.substr(0, b), ','));
    }
    parse_row(line, sp, row, file, lines.row());
    cols[0].push_back(row[0]);
    cols[1].push_back(row[1]);
  }
  if (!first) throw ReadError(file, 0, "empty file, expected the Tektronix TDS layout");
  std::string name = "value";
  if (const auto* s = meta(c, "Source"); s && !s->empty())
    name = *s;
  else if (const int n = channel_number_in_file_name(file))
    name = "CH" + std::to_string(n);
  std::vector<Unit> units;
  if (const auto* u = meta(c, "Vertical Units")) units.push_back(si_unit(*u));
  Unit tu{"s", 1.0};
  if (const auto* hu = meta(c, "Horizontal Units")) tu = si_unit(*hu);
  if (tu.text != "s") throw ReadError(file, first, "Horizontal Units is not a time unit, expected s");
  auto meta_rows = std::move(c.metadata);
  c = assemble(Format::tds, file, cols, {name}, units, tu.scale, first);
  c.metadata = std::move(meta_rows);
  if (const auto* m = meta(c, "Model Number")) c.model = *m;
  if (const auto* si = meta(c, "Sample Interval")) c.sample_interval = meta_number(*si) * tu.scale;
  finish(c, file, first, first);
  return c;
}

Capture read_keysight(std::string_view text, const std::string& file) {
  Lines lines(text);
  std::string_view line;
  if (!lines.next_nonblank(line)) throw ReadError(file, 0, "empty file, expected the Keysight layout");
  const std::size_t r1 = lines.row();
  const auto head = cells_of(line, ',');
  if (head.size() < 2 || !iequal(head[0], "x-axis"))
    throw ReadError(file, r1, "expected 'x-axis,1,2,...' (Keysight InfiniiVision header)");
  if (!lines.next(line)) throw ReadError(file, r1, "header row is not followed by the 'second,Volt,...' unit row");
  const std::size_t r2 = lines.row();
  const auto unit_row = cells_of(line, ',');
  if (unit_row.size() != head.size() || is_number(unit_row[0]))
    throw ReadError(file, r2, fmt::format("expected a unit row 'second,Volt,...' with {} cells", head.size()));
  const Unit tu = si_unit(unit_row[0]);
  if (tu.text != "s") throw ReadError(file, r2, fmt::format("time unit '{}', expected second", excerpt(unit_row[0])));
  std::vector<std::string> names;
  std::vector<Unit> units;
  for (std::size_t i = 1; i < head.size(); ++i) {
    names.emplace_back(head[i]);
    units.push_back(si_unit(unit_row[i]));
  }
  std::vector<std::vector<double>> cols;
  const std::size_t first = read_table(lines, file, {',', false, 0, head.size()}, cols, r2);
  Capture c = assemble(Format::keysight, file, cols, names, units, tu.scale, first);
  finish(c, file, first, r1);
  return c;
}

Capture read_rigol(std::string_view text, const std::string& file) {
  Lines lines(text);
  std::string_view line;
  if (!lines.next_nonblank(line)) throw ReadError(file, 0, "empty file, expected the Rigol layout");
  const std::size_t r1 = lines.row();
  const auto head = cells_of(line, ',');
  if (head.size() < 2 || !iequal(head[0], "X"))
    throw ReadError(file, r1, "expected 'X,CH1,...,Start,Increment' (Rigol header)");
  std::size_t nch = head.size() - 1;
  bool indexed = false;
  for (std::size_t i = 1; i < head.size(); ++i)
    if (iequal(head[i], "Start")) {
      if (i + 1 >= head.size() || !iequal(head[i + 1], "Increment"))
        throw ReadError(file, r1, "'Start' is not followed by 'Increment', expected 'X,CH1,...,Start,Increment'");
      nch = i - 1;
      indexed = true;
      break;
    }
  if (nch == 0) throw ReadError(file, r1, "no channel column, expected 'X,CH1,...'");
  if (!lines.next(line)) throw ReadError(file, r1, "header row is not followed by the 'Sequence,Volt,...' unit row");
  const std::size_t r2 = lines.row();
  const auto unit_row = cells_of(line, ',');
  if (unit_row.size() < nch + 1 + (indexed ? 2 : 0))
    throw ReadError(file, r2,
                    fmt::format("{} cells, expected {} ('Sequence,Volt,...{}')", unit_row.size(),
                                nch + 1 + (indexed ? 2 : 0), indexed ? ",start,increment" : ""));
  double t0 = 0.0, dt = 0.0, tscale = 1.0;
  if (indexed) {
    if (!iequal(unit_row[0], "Sequence"))
      throw ReadError(file, r2, "expected 'Sequence' for the sample-index column X");
    t0 = meta_number(unit_row[nch + 1]);
    dt = meta_number(unit_row[nch + 2]);
    if (!is_number(unit_row[nch + 1])) throw ReadError(file, r2, "Start is not a number, expected seconds");
    if (!(dt > 0.0)) throw ReadError(file, r2, "Increment is not a positive number, expected seconds per sample");
  } else {
    const Unit tu = si_unit(unit_row[0]);
    if (tu.text != "s") throw ReadError(file, r2, fmt::format("time unit '{}', expected Second", excerpt(unit_row[0])));
    tscale = tu.scale;
  }
  std::vector<std::string> names;
  std::vector<Unit> units;
  for (std::size_t i = 1; i <= nch; ++i) {
    names.emplace_back(head[i]);
    units.push_back(si_unit(unit_row[i]));
  }
  std::vector<std::vector<double>> cols;
  const std::size_t first = read_table(lines, file, {',', false, 0, nch + 1}, cols, r2);
  if (indexed) to_si(cols[0], dt, t0, file, first, 1);  // t = Start + index * Increment
  Capture c = assemble(Format::rigol, file, cols, names, units, tscale, first);
  if (indexed) {
    c.sample_interval = dt;
    c.metadata = {{"Start", std::string(unit_row[nch + 1])}, {"Increment", std::string(unit_row[nch + 2])}};
  }
  finish(c, file, first, r1);
  return c;
}

Capture read_lecroy(std::string_view text, const std::string& file) {
  Lines lines(text);
  std::string_view line;
  if (!lines.next_nonblank(line)) throw ReadError(file, 0, "empty file, expected the LeCroy layout");
  const auto id = cells_of(line, ',');
  if (id.empty() || !istarts(id[0], "LECROY"))
    throw ReadError(file, lines.row(), "expected 'LECROY<model>,...' (Teledyne LeCroy header)");
  Capture c;
  c.model = std::string(id[0].substr(6));
  add_meta(c, id);
  std::vector<std::string_view> head;
  while (lines.next(line)) {
    auto cells = cells_of(line, ',');
    if (!cells.empty() && iequal(cells[0], "Time")) {
      head = std::move(cells);
      break;
    }
    if (cells.size() >= 2 && iequal(cells[0], "Segments")) {
      if (!is_number(cells[1]) || meta_number(cells[1]) != 1.0)
        throw ReadError(
            file, lines.row(),
            fmt::format("Segments is {}, expected 1 (sequence-mode exports are not supported)", excerpt(cells[1])));
    }
    add_meta(c, cells);
    if (lines.row() >= kMetaRows) break;
  }
  const std::size_t header_row = lines.row();
  if (head.empty()) throw ReadError(file, header_row, "no 'Time,Ampl' header row after the LeCroy metadata");
  if (head.size() < 2)
    throw ReadError(file, header_row, "expected 'Time,Ampl' or 'Time,C1,...' with at least one channel");
  std::vector<std::string> names(head.begin() + 1, head.end());
  if (names.size() == 1 && channel_number(names[0]) == 0)
    if (const int n = channel_number_in_file_name(file)) names[0] = "C" + std::to_string(n);  // "C2--Trace--00000.csv"
  std::vector<std::vector<double>> cols;
  const std::size_t first = read_table(lines, file, {',', false, 0, head.size()}, cols, header_row);
  auto meta_rows = std::move(c.metadata);
  auto model = std::move(c.model);
  c = assemble(Format::lecroy, file, cols, names, {}, 1.0, first);
  c.metadata = std::move(meta_rows);
  c.model = std::move(model);
  finish(c, file, first, header_row);
  return c;
}

Capture read_siglent(std::string_view text, const std::string& file) {
  Lines lines(text);
  Capture meta_block;
  const auto head = metadata_until(lines, meta_block, file, "Second", "Siglent 'Second,Volt'");
  const std::size_t header_row = lines.row();
  if (head.size() < 2) throw ReadError(file, header_row, "expected 'Second,Volt' with at least one channel");
  const std::size_t nch = head.size() - 1;
  // "Vertical Units,CH3:V" (or "CH1:V CH2:V"): the channels of the file, in order, with units.
  std::vector<std::string> ids;
  std::vector<Unit> units;
  for (std::string_view key : {"Vertical Units", "Vertical Scale", "Vertical Offset"}) {
    const auto* v = meta(meta_block, key);
    if (!v || !ids.empty()) continue;
    std::string_view s = *v;
    std::size_t pos = 0;
    while (pos < s.size()) {
      const auto e = s.find_first_of(", ", pos);
      const auto tok = s.substr(pos, e == std::string_view::npos ? std::string_view::npos : e - pos);
      pos = e == std::string_view::npos ? s.size() : e + 1;
      const auto colon = tok.find(':');
      if (colon == std::string_view::npos || !channel_number(tok.substr(0, colon))) continue;
      ids.emplace_back(tok.substr(0, colon));
      units.push_back(key == "Vertical Units" ? si_unit(tok.substr(colon + 1)) : Unit{});
    }
  }
  std::vector<std::string> names;
  if (ids.size() == nch) {
    names = ids;
  } else {
    for (std::size_t i = 1; i < head.size(); ++i) names.emplace_back(head[i]);
    if (nch == 1)
      if (const int n = channel_number_in_file_name(file)) names[0] = "CH" + std::to_string(n);
    units.clear();
  }
  for (std::size_t i = 0; i < nch; ++i) {
    if (i >= units.size()) units.push_back(si_unit(head[i + 1]));
    if (units[i].text.empty()) units[i] = si_unit(head[i + 1]);
  }
  std::vector<std::vector<double>> cols;
  const std::size_t first = read_table(lines, file, {',', false, 0, head.size()}, cols, header_row);
  Capture c = assemble(Format::siglent, file, cols, names, units, 1.0, first);
  c.metadata = std::move(meta_block.metadata);
  if (const auto* m = meta(c, "Model Number")) c.model = *m;
  if (const auto* si = meta(c, "Sample Interval")) c.sample_interval = meta_number(*si);
  finish(c, file, first, header_row);
  return c;
}

Format detect(std::string_view text, const std::string& file) {
  Lines lines(text);
  std::string_view line;
  if (!lines.next_nonblank(line)) throw ReadError(file, 0, "empty file, expected a header row and samples");
  const std::size_t r1 = lines.row();
  std::vector<std::string_view> head{line};  // the first non-blank line and the lines after it
  while (head.size() < kMetaRows && lines.next(line)) head.push_back(line);
  if (istarts(cell_text(head[0]), "LECROY")) return Format::lecroy;
  const auto cells = cells_of(head[0], ',');
  const std::string_view c0 = cells.empty() ? std::string_view{} : cells[0];
  if (iequal(c0, "Record Length")) {
    if (cells.size() > 1 && istarts(cells[1], "Analog")) return Format::siglent;
    if (cells.size() >= 5) return Format::tds;
  }
  if (iequal(c0, "x-axis")) return Format::keysight;
  if (iequal(c0, "X") && cells.size() >= 2) {
    const bool has_start = std::any_of(cells.begin(), cells.end(), [](auto c) { return iequal(c, "Start"); });
    const auto second = head.size() > 1 ? cell_text(head[1]) : std::string_view{};
    if (has_start || istarts(second, "Sequence") || istarts(second, "Second")) return Format::rigol;
  }
  const bool semi = head[0].find(';') != std::string_view::npos;
  // A metadata block whose last row is the Tektronix "TIME,CH1,..." header.
  if (!semi && !c0.empty() && !is_number(c0) && !iequal(c0, "TIME"))
    for (std::size_t i = 1; i < head.size(); ++i) {
      const auto c = cells_of(head[i], ',');
      if (c.empty()) continue;
      if (iequal(c[0], "TIME")) return Format::tek;
      if (is_number(c[0])) break;
    }
  // A header row, then (if anything) a row starting with a number.
  auto data_follows = [&](char delim) {
    for (std::size_t i = 1; i < head.size(); ++i) {
      const auto c = cells_of(head[i], delim);
      if (c.empty()) continue;
      double v = 0.0;
      const char* b = c[0].data();
      const char* e = parse_number(b, b + c[0].size(), delim, delim == ';', v);
      return e == b + c[0].size();
    }
    return true;
  };
  if (semi) {
    const auto sc = cells_of(head[0], ';');
    if (sc.size() >= 2 && !sc[0].empty() && !is_number(sc[0]) && data_follows(';')) return Format::semicolon;
  }
  if (cells.size() >= 2 && !c0.empty() && !is_number(c0) && data_follows(',')) return Format::plain;
  const std::string why = is_number(c0) || (semi && is_number(cells_of(head[0], ';')[0]))
                              ? "it holds numbers where a header row or a vendor metadata block is expected"
                              : "'" + excerpt(cell_text(head[0])) + "' starts none of them";
  throw ReadError(file, r1, fmt::format("unknown layout (tried {}): {}", kTried, why));
}

namespace {
Capture parse_as(std::string_view text, const std::string& file, Format format) {
  switch (format) {
    case Format::plain:
      return read_plain(text, file);
    case Format::semicolon:
      return read_semicolon(text, file);
    case Format::tek:
      return read_tek(text, file);
    case Format::tds:
      return read_tds(text, file);
    case Format::keysight:
      return read_keysight(text, file);
    case Format::rigol:
      return read_rigol(text, file);
    case Format::lecroy:
      return read_lecroy(text, file);
    case Format::siglent:
      return read_siglent(text, file);
    case Format::automatic:
      break;
  }
  throw std::invalid_argument("scope::parse: no layout");
}
}  // namespace

Capture parse(std::string_view text, const std::string& file, Format format) {
  const bool detected = format == Format::automatic;
  Capture c = parse_as(text, file, detected ? detect(text, file) : format);
  c.format_detected = detected;
  return c;
}

Capture read_file(const std::string& path, const ReadOptions& options) {
  const text::FileText f = text::read_bounded(path, options.max_bytes);
  using F = text::ReadFailure;
  switch (f.failure) {
    case F::none: break;
    case F::empty_name:
    case F::nul_in_name: throw ReadError(path, 0, "cannot open: no such file");
    case F::cannot_open:
      throw ReadError(path, 0, f.error == ENOENT ? std::string("cannot open: no such file")
                                                 : std::string("cannot open: ") + std::strerror(f.error));
    case F::folder:
    case F::not_regular: throw ReadError(path, 0, "not a regular file, expected a scope export");
    case F::too_large:
      throw ReadError(path, 0,
                      fmt::format("{} bytes, expected at most {} bytes (ReadOptions::max_bytes)", f.size, options.max_bytes));
    case F::read_error: throw ReadError(path, 0, std::string("read failed: ") + std::strerror(f.error));
    case F::grew: throw ReadError(path, 0, "the file grew while it was read");
  }
  return parse(f.data, path, options.format);
}

std::vector<Capture> read_captures(const std::vector<std::string>& paths, const ReadOptions& options) {
  std::vector<Capture> out;
  std::vector<Capture> singles;
  std::size_t singles_at = 0;
  for (const auto& p : paths) {
    Capture c = read_file(p, options);
    if (c.channels.size() == 1) {
      if (singles.empty()) singles_at = out.size();
      singles.push_back(std::move(c));
    } else {
      out.push_back(std::move(c));
    }
  }
  if (singles.empty()) return out;
  if (singles.size() == 1) {
    out.insert(out.begin() + static_cast<std::ptrdiff_t>(singles_at), std::move(singles[0]));
    return out;
  }
  auto known = [](const Capture& c) {
    return channel_number(c.channels[0].name) != 0 || channel_number_in_file_name(c.files[0]) != 0;
  };
  for (const auto& c : singles) {
    if (channel_number(c.channels[0].name) != 0) continue;  // the file's metadata or header wins over its name
    if (const auto fc = channel_in_file_name(c.files[0]); fc.ambiguous)
      throw ReadError(c.files[0], 0,
                      fmt::format("cannot tell which channel the file holds: its name has the channel tokens {}, expected "
                                  "one (or the channel in its metadata, Source,CH2)",
                                  fc.tokens));
  }
  for (const auto& c : singles)
    if (!known(c))
      throw ReadError(c.files[0], 0,
                      "cannot tell which channel the file holds: expected a channel in its metadata or header "
                      "(Source,CH2) or in its name (CH2, C2--Trace, ch2)");
  Capture merged = std::move(singles[0]);
  const double tol = 0.01 * merged.sample_interval;
  for (std::size_t k = 1; k < singles.size(); ++k) {
    Capture& c = singles[k];
    const std::string& a = merged.files[0];
    const std::string& b = c.files[0];
    if (c.time.size() != merged.time.size())
      throw ReadError(b, 0,
                      fmt::format("time base differs from {}: {} samples there, {} here (files that each hold one "
                                  "channel must share one time base)",
                                  a, merged.time.size(), c.time.size()));
    for (std::size_t i = 0; i < c.time.size(); ++i)
      if (std::abs(c.time[i] - merged.time[i]) > tol)
        throw ReadError(b, 0,
                        fmt::format("time base differs from {}: sample {} is at {} s there, {} s here (files that "
                                    "each hold one channel must share one time base)",
                                    a, i + 1, merged.time[i], c.time[i]));
    for (const auto& ch : merged.channels)
      if (ch.alias == c.channels[0].alias)
        throw ReadError(b, 0, fmt::format("holds {} like {}, expected one file per channel", ch.alias, ch.file));
    merged.files.push_back(b);
    merged.channels.push_back(std::move(c.channels[0]));
  }
  std::stable_sort(merged.channels.begin(), merged.channels.end(), [](const Channel& x, const Channel& y) {
    return channel_number(x.alias) < channel_number(y.alias);
  });
  out.insert(out.begin() + static_cast<std::ptrdiff_t>(singles_at), std::move(merged));
  return out;
}

}  // namespace piezo::scope
