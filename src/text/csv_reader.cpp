// The one CSV reader (see csv_reader.hpp).
#include "text/csv_reader.hpp"

#include <cstring>
#include <istream>
#include <string>

namespace piezo::text {

namespace {
std::string at_row(std::size_t row, const std::string& what) { return "row " + std::to_string(row) + ": " + what; }
}  // namespace

CsvReader::CsvReader(std::string_view text, CsvOptions options) : opt_(options), text_(text) {
  if (opt_.max_bytes && text_.size() > opt_.max_bytes)
    throw CsvError(CsvProblem::too_large, 0, 0,
                   std::to_string(text_.size()) + " bytes, expected at most " + std::to_string(opt_.max_bytes));
  if (opt_.skip_bom && text_.substr(0, 3) == "\xEF\xBB\xBF") pos_ = 3;
}

CsvReader::CsvReader(std::istream& in, CsvOptions options) : opt_(options), in_(&in) {}

bool CsvReader::raw_next(std::string_view& line, bool& terminated) {
  if (in_) {
    if (!std::getline(*in_, buffer_)) return false;
    terminated = !in_->eof();
    bytes_ += buffer_.size() + (terminated ? 1 : 0);
    if (opt_.max_bytes && bytes_ > opt_.max_bytes)
      throw CsvError(CsvProblem::too_large, row_ + 1, 0,
                     "more than " + std::to_string(opt_.max_bytes) + " bytes, expected at most that");
    line = buffer_;
    if (row_ == 0 && opt_.skip_bom && line.substr(0, 3) == "\xEF\xBB\xBF") line.remove_prefix(3);
    return true;
  }
  if (pos_ >= text_.size()) return false;
  const char* b = text_.data() + pos_;
  const std::size_t left = text_.size() - pos_;
  const auto* nl = static_cast<const char*>(std::memchr(b, '\n', left));
  const std::size_t len = nl ? static_cast<std::size_t>(nl - b) : left;
  line = std::string_view(b, len);
  terminated = nl != nullptr;
  pos_ += len + (nl ? 1 : 0);
  return true;
}

bool CsvReader::next(CsvLine& out) {
  std::string_view line;
  bool terminated = false;
  while (raw_next(line, terminated)) {
    ++row_;
    if (opt_.max_rows && row_ > opt_.max_rows)
      throw CsvError(CsvProblem::too_many_rows, row_, 0,
                     at_row(row_, "more than " + std::to_string(opt_.max_rows) + " rows"));
    if (!line.empty() && line.back() == '\r') {
      if (opt_.cr == CrPolicy::refuse) throw CsvError(CsvProblem::crlf, row_, 0, at_row(row_, "CRLF line ending"));
      line.remove_suffix(1);
    }
    if (opt_.comment && !line.empty() && line.front() == opt_.comment) continue;
    if (opt_.skip_blank && trim(line, opt_.trim).empty()) continue;
    if (opt_.refuse_nul && line.find('\0') != std::string_view::npos)
      throw CsvError(CsvProblem::nul, row_, 0, at_row(row_, "contains a NUL byte"));
    out.text = line;
    out.row = row_;
    out.terminated = terminated;
    return true;
  }
  return false;
}

std::vector<CsvCell> split_cells(std::string_view line, const CsvOptions& opt) {
  std::vector<CsvCell> out;
  for_each_cell(line, opt, [&](const CsvCell& c) { out.push_back(c); });
  return out;
}

std::vector<std::string_view> split_fields(std::string_view line, const CsvOptions& opt) {
  std::vector<std::string_view> out;
  for (const auto& c : split_cells(line, opt)) out.push_back(c.text);
  while (!out.empty() && out.back().empty()) out.pop_back();
  return out;
}

std::vector<CsvCell> CsvReader::cells(std::string_view line) const {
  auto out = split_cells(line, opt_);
  if (opt_.max_columns && out.size() > opt_.max_columns)
    throw CsvError(CsvProblem::too_many_columns, row_, opt_.max_columns + 1,
                   at_row(row_, std::to_string(out.size()) + " columns, expected at most " + std::to_string(opt_.max_columns)));
  return out;
}

}  // namespace piezo::text
