#include "io/sweep_output.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <sstream>
#include <stdexcept>

#include <fmt/format.h>
#include <fmt/ranges.h>

#include "io/atomic_file.hpp"
#include "io/csv_rows.hpp"
#include "io/gnuplot.hpp"
#include "io/input_file.hpp"
#include "io/output_set.hpp"
#include "config/range.hpp"
#include "text/csv_reader.hpp"
#include "text/text.hpp"

namespace piezo::io {

using nlohmann::json;
using sweep::Mode;
using sweep::Row;
using sweep::RunInfo;

namespace {

std::string column_name(const std::string& path) {
  return path.rfind("actuator.", 0) == 0 ? path.substr(9) : path;  // m, k, T, b, C, R, stroke, ...
}

std::vector<std::string> columns(const RunInfo& info) {
  std::vector<std::string> c = {"controller", "index"};
  if (info.mode == Mode::sensitivity) c.insert(c.end(), {"param", "factor"});
  for (const auto& p : info.params) {
    c.push_back(column_name(p));
    c.push_back(column_name(p) + "_factor");
  }
  c.insert(c.end(), {"max_pole_radius", "stable", "gm_db", "pm_deg", "rise_s", "overshoot_pct", "undershoot_pct",
                     "settling_s", "ms", "dominant_wn_hz", "dominant_zeta", "max_pole_freq_hz", "disk_alpha"});
  if (info.cosim)
    c.insert(c.end(), {"cosim_status", "cosim_t_sw_s", "cosim_overshoot_pct", "cosim_undershoot_pct",
                       "cosim_settling_s", "cosim_i_peak_a"});
  c.push_back("error");
  // Appended, so that the columns before keep their places: the ch. 7.3 move fields.
  if (info.cosim && info.branches)
    c.insert(c.end(), {"cosim_i_amp_peak_a", "cosim_i_branch_peak_a", "cosim_energy_branch_j", "cosim_t_discharge_s"});
  return c;
}

std::string num(double v) { return format_number(v); }  // the CSV module's shortest round-trip form

/// Text cells may not hold the separator or quotes: they are replaced so that a row is one line.
std::string cell(std::string s) {
  for (char& ch : s)
    if (ch == ',' || ch == '"' || ch == '\n' || ch == '\r') ch = ch == ',' ? ';' : ' ';
  return s;
}

std::string row_line(const RunInfo& info, const Row& r) {
  {
    std::vector<std::string> f = {cell(info.controllers.at(r.controller)), std::to_string(r.index)};
    if (info.mode == Mode::sensitivity) {
      f.push_back(column_name(info.params.at(static_cast<std::size_t>(r.variant.param))));
      f.push_back(num(r.variant.factor));
    }
    for (std::size_t j = 0; j < info.params.size(); ++j) {
      f.push_back(num(r.variant.values[j]));
      f.push_back(num(r.variant.values[j] / info.nominal[j]));
    }
    for (double v : {r.max_pole_radius}) f.push_back(num(v));
    f.push_back(r.error.empty() && r.stable ? "1" : "0");
    for (double v : {r.gm_db, r.pm_deg, r.rise_s, r.overshoot_pct, r.undershoot_pct, r.settling_s, r.ms,
                     r.dominant_wn_hz, r.dominant_zeta, r.max_pole_freq_hz, r.disk_alpha})
      f.push_back(num(v));
    if (info.cosim) {
      f.push_back(cell(r.cosim_status));
      for (double v : {r.cosim_t_sw_s, r.cosim_overshoot_pct, r.cosim_undershoot_pct, r.cosim_settling_s, r.cosim_i_peak_a})
        f.push_back(num(v));
    }
    f.push_back(cell(r.error));
    if (info.cosim && info.branches)
      for (double v : {r.cosim_i_amp_peak_a, r.cosim_i_branch_peak_a, r.cosim_energy_branch_j, r.cosim_t_discharge_s})
        f.push_back(num(v));
    std::string line;
    for (std::size_t k = 0; k < f.size(); ++k) line += (k ? "," : "") + f[k];
    return line + "\n";
  }
}

std::string rows_csv(const RunInfo& info, const std::vector<Row>& rows) {
  std::string out;
  for (const Row& r : rows) out += row_line(info, r);
  return out;
}

/// FNV-1a 64 of the rows' CSV text, as run.json records it ("rows_hash").
struct RowsHash {
  std::uint64_t h = 1469598103934665603ull;
  void add(std::string_view text) {
    for (unsigned char ch : text) h = (h ^ ch) * 1099511628211ull;
  }
  std::string hex() const { return fmt::format("{:016x}", h); }
};

json info_json(const RunInfo& i) {
  json params = json::array();
  for (std::size_t j = 0; j < i.params.size(); ++j)
    params.push_back({{"path", i.params[j]}, {"column", column_name(i.params[j])}, {"unit", i.units[j]}, {"nominal", i.nominal[j]}});
  json j = {{"mode", sweep::to_string(i.mode)}, {"config", i.config}, {"fingerprint", i.fingerprint},
            {"total", i.total}, {"cosim", i.cosim}, {"params", params}, {"controllers", i.controllers}};
  if (i.branches) j["branches"] = true;  // only then: runs without branches write what they wrote before
  return j;
}

RunInfo info_from_json(const json& j) {
  RunInfo i;
  const std::string mode = j.at("mode").get<std::string>();
  i.mode = mode == "grid" ? Mode::grid : mode == "montecarlo" ? Mode::montecarlo : Mode::sensitivity;
  i.config = j.at("config").get<std::string>();
  i.fingerprint = j.at("fingerprint").get<std::string>();
  i.total = j.at("total").get<std::size_t>();
  i.cosim = j.at("cosim").get<bool>();
  i.branches = j.value("branches", false);
  for (const auto& p : j.at("params")) {
    i.params.push_back(p.at("path").get<std::string>());
    i.units.push_back(p.at("unit").get<std::string>());
    i.nominal.push_back(p.at("nominal").get<double>());
  }
  i.controllers = j.at("controllers").get<std::vector<std::string>>();
  return i;
}

json row_json(const RunInfo& info, const Row& r) {
  auto n = [](double v) { return std::isfinite(v) ? json(v) : json(nullptr); };
  json values = json::object();
  for (std::size_t j = 0; j < info.params.size(); ++j) values[column_name(info.params[j])] = n(r.variant.values[j]);
  json j = {{"index", r.index}, {"controller", info.controllers.at(r.controller)}, {"values", values},
            {"stable", r.error.empty() && r.stable}, {"max_pole_radius", n(r.max_pole_radius)},
            {"max_pole_freq_hz", n(r.max_pole_freq_hz)}, {"gm_db", n(r.gm_db)}, {"pm_deg", n(r.pm_deg)},
            {"ms", n(r.ms)}, {"dominant_wn_hz", n(r.dominant_wn_hz)}, {"dominant_zeta", n(r.dominant_zeta)},
            {"rise_s", n(r.rise_s)}, {"overshoot_pct", n(r.overshoot_pct)}, {"undershoot_pct", n(r.undershoot_pct)},
            {"settling_s", n(r.settling_s)}, {"disk_alpha", n(r.disk_alpha)}};
  if (info.mode == Mode::sensitivity) {
    j["param"] = column_name(info.params.at(static_cast<std::size_t>(r.variant.param)));
    j["factor"] = r.variant.factor;
  }
  if (info.cosim)
    j["cosim"] = {{"status", r.cosim_status}, {"t_sw_s", n(r.cosim_t_sw_s)}, {"overshoot_pct", n(r.cosim_overshoot_pct)},
                  {"undershoot_pct", n(r.cosim_undershoot_pct)}, {"settling_s", n(r.cosim_settling_s)},
                  {"i_peak_a", n(r.cosim_i_peak_a)}};
  if (info.cosim && info.branches) {
    j["cosim"]["i_amp_peak_a"] = n(r.cosim_i_amp_peak_a);
    j["cosim"]["i_branch_peak_a"] = n(r.cosim_i_branch_peak_a);
    j["cosim"]["energy_branch_j"] = n(r.cosim_energy_branch_j);
    j["cosim"]["t_discharge_s"] = n(r.cosim_t_discharge_s);
  }
  if (!r.error.empty()) j["error"] = cell(r.error);  // as in the CSV, so merged shards give the same bytes
  return j;
}

double parse_num(const std::string& t) {
  if (t == "nan") return NAN;
  if (t == "inf") return HUGE_VAL;
  if (t == "-inf") return -HUGE_VAL;
  double v = 0;
  const auto res = std::from_chars(t.data(), t.data() + t.size(), v);
  if (res.ec != std::errc() || res.ptr != t.data() + t.size()) throw std::runtime_error("'" + t + "' is not a number");
  return v;
}

/// How a shard's results.csv is read: as piezo-sweep wrote it (',' cells, nothing trimmed, LF
/// line ends: a CR is refused, since the rows' content hash is over the bytes written).
text::CsvOptions shard_csv() {
  text::CsvOptions o;
  o.delimiters = ",";
  o.trim = {};
  o.skip_bom = false;
  o.cr = text::CrPolicy::refuse;
  return o;
}

/// A row back from a results.csv line written by row_line (numbers round-trip at 17 digits).
Row parse_row(const RunInfo& info, const std::vector<std::string>& cols, const std::string& file, std::size_t lineno,
              std::string_view line) {
  std::vector<std::string> f;
  for (const auto& c : text::split_cells(line, shard_csv())) f.emplace_back(c.text);
  if (f.size() != cols.size())
    throw std::runtime_error(fmt::format("{}: row {}: expected {} columns, got {}", file, lineno, cols.size(), f.size()));
  try {
    Row r;
    std::size_t k = 0;
    const auto c = std::find(info.controllers.begin(), info.controllers.end(), f[k++]);
    if (c == info.controllers.end()) throw std::runtime_error("unknown controller '" + config::printable(f[0]) + "'");
    r.controller = static_cast<std::size_t>(c - info.controllers.begin());
    const double index = parse_num(f[k++]);
    if (!(index >= 0 && index < 1e18) || index != std::floor(index))
      throw std::runtime_error("index '" + config::printable(f[1]) + "' is not a row index");
    r.index = static_cast<std::size_t>(index);
    if (info.mode == Mode::sensitivity) {
      const std::string p = f[k++];
      for (std::size_t j = 0; j < info.params.size(); ++j)
        if (column_name(info.params[j]) == p) r.variant.param = static_cast<int>(j);
      if (r.variant.param < 0) throw std::runtime_error("unknown parameter '" + config::printable(p) + "'");
      r.variant.factor = parse_num(f[k++]);
    }
    for (std::size_t j = 0; j < info.params.size(); ++j) {
      r.variant.values.push_back(parse_num(f[k++]));
      ++k;  // factor column
    }
    r.max_pole_radius = parse_num(f[k++]);
    r.stable = f[k++] == "1";
    for (double* v : {&r.gm_db, &r.pm_deg, &r.rise_s, &r.overshoot_pct, &r.undershoot_pct, &r.settling_s, &r.ms,
                      &r.dominant_wn_hz, &r.dominant_zeta, &r.max_pole_freq_hz, &r.disk_alpha})
      *v = parse_num(f[k++]);
    if (info.cosim) {
      r.cosim_status = f[k++];
      for (double* v : {&r.cosim_t_sw_s, &r.cosim_overshoot_pct, &r.cosim_undershoot_pct, &r.cosim_settling_s,
                        &r.cosim_i_peak_a})
        *v = parse_num(f[k++]);
    }
    r.error = f[k++];
    if (info.cosim && info.branches)
      for (double* v : {&r.cosim_i_amp_peak_a, &r.cosim_i_branch_peak_a, &r.cosim_energy_branch_j, &r.cosim_t_discharge_s})
        *v = parse_num(f[k++]);
    return r;
  } catch (const std::exception& e) {
    throw std::runtime_error(fmt::format("{}: row {}: {}", file, lineno, e.what()));
  }
}

/// A file of a shard folder, which must be a regular file.
void require_file(const std::string& path) {
  std::error_code ec;
  const auto st = std::filesystem::status(path, ec);
  if (!std::filesystem::exists(st)) throw std::runtime_error(fmt::format("{}: no such file", path));
  if (!std::filesystem::is_regular_file(st)) throw std::runtime_error(fmt::format("{}: not a regular file", path));
}

/// Largest shard file (run.json, poles.csv) read whole by a merge.
constexpr std::uintmax_t kMaxShardFileBytes = std::uintmax_t{1} << 30;

std::string read_text(const std::string& path) {
  require_file(path);
  return read_input_file(path, kMaxShardFileBytes);
}

std::string header(const RunInfo& info) {
  std::string h;
  for (const auto& c : columns(info)) h += (h.empty() ? "" : ",") + c;
  return h + "\n";
}

std::string pole_lines(const RunInfo& info, const Row& r) {
  std::string out;
  for (const auto& p : r.poles)
      out += fmt::format("{},{},{},{},{},{}\n", cell(info.controllers.at(r.controller)), r.index,
                         info.mode == Mode::sensitivity ? column_name(info.params.at(static_cast<std::size_t>(r.variant.param))) : "",
                         num(r.variant.factor), num(p.real()), num(p.imag()));
  return out;
}

// results.json is written around its rows: the document is dumped with this string in place of
// the rows array and split there. nlohmann::json orders keys alphabetically, so "rows" comes after
// every key known at the start (config, controllers, cosim, fingerprint, mode, params) and before
// the ones known at the end (shard, summary, total). No name dumps to it (control bytes are
// escaped by the dump).
const char* const kRowsSentinel = "\x01rows\x01";
const std::string& quoted_sentinel() {
  static const std::string q = json(kRowsSentinel).dump();
  return q;
}

}  // namespace

/// The files of a run (or a shard), written as its rows arrive: results.csv and results.json row
/// by row into their temporaries, poles.csv likewise, summary.txt and run.json at commit().
struct SweepWriter::Impl {
  RunInfo info;
  std::size_t first = 0, last = 0, rows = 0;
  std::string shard;
  OutputSet set;
  std::string csv_path, json_path, poles_path;
  std::ofstream csv, js, poles;
  bool any_pole = false;
  RowsHash hash;
  sweep::SummaryBuilder summary;
  std::string json_suffix_key;
  Impl(const std::string& dir, RunInfo i, bool want_poles, std::size_t f, std::size_t l, std::string s)
      : info(std::move(i)), first(f), last(l), shard(std::move(s)), set(dir), summary(info) {
    namespace fs = std::filesystem;
    const auto path = [&](const char* name) { return (fs::path(dir) / name).string(); };
    // The files of a run are one set: checked first, renamed into place together, manifest last.
    csv_path = path("results.csv");
    json_path = path("results.json");
    for (const auto& p : {csv_path, json_path, path("summary.txt"), path("run.json")}) set.add(p);
    if (want_poles) {
      poles_path = path("poles.csv");
      set.add(poles_path);
    }
    open(csv, csv_path);
    csv << header(info);
    open(js, json_path);
    const std::string text = document(nullptr);
    js << text.substr(0, text.find(quoted_sentinel()));
    js << '[';
    if (want_poles) {
      open(poles, poles_path);
      poles << "controller,index,param,factor,z_re,z_im\n";
    }
  }
  void open(std::ofstream& o, const std::string& registered) {
    o.open(set.staging(registered), std::ios::binary | std::ios::trunc);
    if (!o) throw std::runtime_error(fmt::format("{}: cannot write", registered));
  }
  // results.json with the rows left out (a sentinel where they go) and, when given, the summary.
  std::string document(const std::vector<std::string>* words) const {
    json j = info_json(info);
    if (words) j["summary"] = *words;
    else j["summary"] = json::array();
    j["rows"] = kRowsSentinel;
    if (!shard.empty()) j["shard"] = {{"shard", shard}, {"first", first}, {"last", last}};
    return j.dump(2) + '\n';
  }
  void add(const Row& r) {
    const std::string line = row_line(info, r);
    hash.add(line);
    csv << line;
    std::string e = row_json(info, r).dump(2);
    std::string indented = rows ? ",\n    " : "\n    ";
    for (char ch : e) {
      indented += ch;
      if (ch == '\n') indented += "    ";
    }
    js << indented;
    if (poles.is_open() && !r.poles.empty()) {
      poles << pole_lines(info, r);
      any_pole = true;
    }
    summary.add(r);
    ++rows;
    if (!csv || !js) throw std::runtime_error(fmt::format("{}: cannot write (disk full?)", !csv ? csv_path : json_path));
  }
  void add_pole_lines(std::string_view text) {
    if (!poles.is_open() || text.empty()) return;
    poles << text;
    any_pole = true;
  }
  std::vector<std::string> commit() {
    if (rows != last - first)
      throw std::logic_error(fmt::format("sweep writer: {} rows for the range {}..{}", rows, first, last));
    namespace fs = std::filesystem;
    const auto words = summary.lines();
    const std::string text = document(&words);
    js << (rows ? "\n  ]" : "]") << text.substr(text.find(quoted_sentinel()) + quoted_sentinel().size());
    for (auto [o, name] : {std::pair{&csv, &csv_path}, std::pair{&js, &json_path}, std::pair{&poles, &poles_path}})
      if (o->is_open()) {
        o->close();
        if (o->fail()) throw std::runtime_error(fmt::format("{}: cannot write (disk full?)", *name));
      }
    if (!poles_path.empty() && !any_pole) set.drop(poles_path);  // no row kept a pole: no poles.csv
    const std::string dir = fs::path(csv_path).parent_path().string();
    write_atomically(set.staging((fs::path(dir) / "summary.txt").string()), [&](std::ostream& o) {
      for (const auto& w : words) o << w << '\n';
    });
    json run = info_json(info);
    run["first"] = first;
    run["last"] = last;
    run["poles"] = any_pole;
    run["rows_hash"] = hash.hex();
    if (!shard.empty()) run["shard"] = shard;
    write_atomically(set.staging((fs::path(dir) / "run.json").string()), [&](std::ostream& o) { o << run.dump(2) << '\n'; });
    set.commit();
    return words;
  }
};

SweepWriter::SweepWriter(const std::string& dir, const sweep::RunInfo& info, bool poles, std::size_t first,
                         std::size_t last, const std::string& shard)
    : impl_(std::make_unique<Impl>(dir, info, poles, first, last, shard)) {}
SweepWriter::~SweepWriter() = default;
void SweepWriter::add(const sweep::Row& r) { impl_->add(r); }
std::vector<std::string> SweepWriter::commit() { return impl_->commit(); }
void SweepWriter::add_pole_lines(std::string_view text) { impl_->add_pole_lines(text); }

namespace {
// What the writers need of a plan (run_info without the base config's name and fingerprint).
RunInfo plan_info(const sweep::Plan& plan, bool cosim) {
  RunInfo i;
  i.mode = plan.mode;
  for (const auto& p : plan.params) i.params.push_back(p.path());
  i.nominal = plan.nominal;
  for (const auto& c : plan.controllers) i.controllers.push_back(c.name);
  i.cosim = cosim;
  i.branches = plan.branches;
  return i;
}
}  // namespace

std::vector<std::string> sweep_columns(const sweep::Plan& plan, bool cosim) { return columns(plan_info(plan, cosim)); }

std::string sweep_rows_csv(const sweep::Plan& plan, const std::vector<Row>& rows, bool cosim) {
  return rows_csv(plan_info(plan, cosim), rows);
}

void write_sweep(const std::string& dir, const sweep::Plan& plan, const Config& base, const sweep::Result& res,
                 bool cosim, const std::string& shard_label) {
  const bool have_poles = std::any_of(res.rows.begin(), res.rows.end(), [](const Row& r) { return !r.poles.empty(); });
  SweepWriter w(dir, sweep::run_info(plan, base, cosim), have_poles, res.first, res.last, shard_label);
  for (const Row& r : res.rows) w.add(r);
  w.commit();
}

namespace {
struct Piece {
  std::string dir;
  std::size_t first = 0, last = 0;
  bool poles = false;
  std::string rows_hash, shard;
};

// The fields of two run descriptions that differ, in words.
std::string difference(const RunInfo& a, const RunInfo& b) {
  std::vector<std::string> d;
  if (a.mode != b.mode) d.push_back("mode");
  if (a.params != b.params || a.units != b.units || a.nominal != b.nominal) d.push_back("params");
  if (a.controllers != b.controllers) d.push_back("controllers");
  if (a.config != b.config) d.push_back("config");
  if (a.total != b.total) d.push_back(fmt::format("total ({} vs {})", a.total, b.total));
  if (a.cosim != b.cosim) d.push_back("cosim");
  if (a.branches != b.branches) d.push_back("branches");
  return fmt::format("{}", fmt::join(d, ", "));
}

Piece read_piece(const std::string& dir, RunInfo& info) {
  namespace fs = std::filesystem;
  const std::string run_path = (fs::path(dir) / "run.json").string();
  json j;
  try {
    j = json::parse(read_text(run_path));
  } catch (const json::exception& e) {
    throw std::runtime_error(fmt::format("{}: not a sweep run description ({})", run_path, e.what()));
  }
  Piece p;
  p.dir = dir;
  try {
    info = info_from_json(j);
    p.first = j.at("first").get<std::size_t>();
    p.last = j.at("last").get<std::size_t>();
    p.poles = j.at("poles").get<bool>();
    p.rows_hash = j.at("rows_hash").get<std::string>();
    p.shard = j.value("shard", std::string());
  } catch (const json::exception& e) {
    throw std::runtime_error(fmt::format("{}: missing field ({}); a shard written before rows_hash was recorded must be "
                                         "run again", run_path, e.what()));
  }
  if (!(p.first <= p.last && p.last <= info.total))
    throw std::runtime_error(fmt::format("{}: rows {}..{} are not within the run's {}", run_path, p.first, p.last, info.total));
  if (!p.shard.empty()) {
    std::pair<std::size_t, std::size_t> slice;
    try {
      slice = sweep::shard_rows(p.shard, info.total);
    } catch (const std::invalid_argument&) {
      throw std::runtime_error(fmt::format("{}: shard '{}' is not I/N", run_path, config::printable(p.shard)));
    }
    if (slice != std::pair{p.first, p.last})
      throw std::runtime_error(fmt::format("{}: rows {}..{} are not shard {}'s slice {}..{}", run_path, p.first, p.last,
                                           p.shard, slice.first, slice.second));
  }
  return p;
}

// Streams one shard's rows into the writer, checking the header, the line endings, each row's
// index (exactly the shard's slice, in order) and the rows' content hash.
void merge_piece(const Piece& p, const RunInfo& info, SweepWriter& w) {
  namespace fs = std::filesystem;
  const std::string csv = (fs::path(p.dir) / "results.csv").string();
  require_file(csv);
  std::ifstream in(csv, std::ios::binary);
  if (!in) throw std::runtime_error(fmt::format("{}: cannot open file", csv));
  const auto cols = columns(info);
  std::string want = header(info);
  want.pop_back();
  std::size_t lineno = 0, index = p.first;
  RowsHash hash;
  text::CsvReader reader(in, shard_csv());
  text::CsvLine l;
  for (;;) {
    try {
      if (!reader.next(l)) break;
    } catch (const text::CsvError& e) {
      if (e.problem != text::CsvProblem::crlf) throw std::runtime_error(fmt::format("{}: {}", csv, e.what()));
      throw std::runtime_error(fmt::format("{}: row {}: CRLF line ending; expected the file as piezo-sweep wrote it (LF)", csv, e.row));
    }
    lineno = l.row;
    const std::string_view line = l.text;
    if (lineno == 1) {
      if (line != want) throw std::runtime_error(fmt::format("{}: row 1: not the header of this run's results", csv));
      continue;
    }
    if (!l.terminated) throw std::runtime_error(fmt::format("{}: row {}: the last row does not end in a newline (truncated?)", csv, lineno));
    if (index == p.last) throw std::runtime_error(fmt::format("{}: row {}: more rows than the shard's {}", csv, lineno, p.last - p.first));
    Row r = parse_row(info, cols, csv, lineno, line);
    if (r.index != index)
      throw std::runtime_error(fmt::format("{}: row {}: index {}, expected {} (the shard holds rows {}..{} in order)", csv, lineno,
                                           r.index, index, p.first, p.last - 1));
    hash.add(line);
    hash.add("\n");
    w.add(r);
    ++index;
  }
  if (lineno == 0) throw std::runtime_error(fmt::format("{}: empty file, expected the header and {} rows", csv, p.last - p.first));
  if (index != p.last)
    throw std::runtime_error(fmt::format("{}: expected {} rows, got {}", csv, p.last - p.first, index - p.first));
  if (hash.hex() != p.rows_hash)
    throw std::runtime_error(fmt::format("{}: the rows' content hash is {}, run.json records {}: the rows were changed "
                                         "after the run", csv, hash.hex(), p.rows_hash));
  if (p.poles) {
    const std::string text = read_text((fs::path(p.dir) / "poles.csv").string());
    w.add_pole_lines(text.substr(std::min(text.size(), text.find('\n') + 1)));
  }
}
}  // namespace

void merge_sweep_shards(const std::vector<std::string>& dirs, const std::string& out) {
  namespace fs = std::filesystem;
  if (dirs.empty()) throw std::runtime_error("merge: expected at least one shard folder");
  std::vector<Piece> pieces;
  RunInfo info;
  for (std::size_t k = 0; k < dirs.size(); ++k) {
    std::error_code ec;
    if (fs::equivalent(dirs[k], out, ec) && !ec)
      throw std::runtime_error(fmt::format("merge: the output folder {} is one of the shards it reads; give a new folder", out));
    RunInfo i;
    pieces.push_back(read_piece(dirs[k], i));
    if (k == 0) {
      info = i;
    } else if (i.fingerprint != info.fingerprint) {
      throw std::runtime_error(fmt::format("{}: shard of another run (fingerprint {} vs {} of {})", dirs[k], i.fingerprint,
                                           info.fingerprint, dirs[0]));
    } else if (!(i == info)) {
      throw std::runtime_error(fmt::format("{}: run.json has the fingerprint of {} but differs from it in {}", dirs[k],
                                           dirs[0], difference(i, info)));
    }
  }
  std::sort(pieces.begin(), pieces.end(), [](const Piece& a, const Piece& b) { return a.first < b.first; });
  std::size_t at = 0;
  for (const auto& p : pieces) {
    if (p.first != at)
      throw std::runtime_error(p.first > at ? fmt::format("merge: rows {}..{} are missing (no shard holds them)", at, p.first - 1)
                                            : fmt::format("{}: rows from {} overlap another shard", p.dir, p.first));
    at = p.last;
  }
  if (at != info.total) throw std::runtime_error(fmt::format("merge: rows {}..{} are missing", at, info.total - 1));
  const bool poles = std::any_of(pieces.begin(), pieces.end(), [](const Piece& p) { return p.poles; });
  SweepWriter w(out, info, poles, 0, info.total, "");
  for (const auto& p : pieces) merge_piece(p, info, w);
  w.commit();
}

void plot_sweep(const std::string& dir, const sweep::Plan& plan) {
  namespace fs = std::filesystem;
  const std::string csv = (fs::path(dir) / "results.csv").string();
  const auto cols = sweep_columns(plan, false);
  auto col = [&](const std::string& name) {
    const auto it = std::find(cols.begin(), cols.end(), name);
    return static_cast<int>(it - cols.begin()) + 1;
  };
  const int radius = col("max_pole_radius");
  if (plan.mode == Mode::sensitivity) {
    // Pole migration (Fig. 4.8-4.11): per controller, one panel per parameter, zoomed on the
    // region near z = 1 where the loop loses stability, with the unit circle.
    const std::string poles = (fs::path(dir) / "poles.csv").string();
    if (fs::exists(poles)) {
      const std::size_t np = plan.params.size();
      const int ncol = np > 1 ? 2 : 1, nrow = static_cast<int>((np + 1) / 2);
      for (const auto& c : plan.controllers) {
        std::string body = fmt::format(
            "set datafile separator ','\nset multiplot layout {},{} title 'closed-loop poles, {} (colour: value / nominal)'\n"
            "set size ratio -1\nset xtics 0.1\nset xrange [0.8:1.05]\nset yrange [-0.3:0.3]\nset grid\nset xlabel 'Re z'\nset ylabel 'Im z'\n"
            "set palette rgbformulae 33,13,10\nset cbrange [{}:{}]\nset parametric\nset trange [-0.35:0.35]\n",
            nrow, ncol, c.name, plan.ranges[0].lo, plan.ranges[0].hi);
        for (std::size_t j = 0; j < np; ++j) {
          const std::string name = cols[4 + 2 * j];
          body += fmt::format(
              "set title '{0}'\nplot cos(t),sin(t) lc 'black' notitle, '{1}' skip 1 using "
              "((strcol(1) eq '{2}' && strcol(3) eq '{0}') ? $5 : 1/0):6:4 with points pt 7 ps 0.8 palette notitle\n",
              name, poles, c.name);
        }
        body += "unset multiplot\n";
        draw_png((fs::path(dir) / fmt::format("poles_{}.png", c.name)).string(), 1000, 1000, body);
      }
    }
    std::string body = fmt::format(
        "set datafile separator ','\nset multiplot layout 2,1\nset xlabel 'factor (value / nominal)'\nset grid\n"
        "set ylabel 'largest pole radius |z|'\nplot 1 lc 'black' dt 2 notitle");
    for (std::size_t j = 0; j < plan.params.size(); ++j) {
      const std::string name = cols[4 + 2 * j];
      body += fmt::format(", '{}' skip 1 using (strcol(3) eq '{}' ? $4 : 1/0):{} with linespoints title '{}'", csv, name, radius, name);
    }
    body += "\nset ylabel 'rise time [us]'\nplot ";
    for (std::size_t j = 0; j < plan.params.size(); ++j) {
      const std::string name = cols[4 + 2 * j];
      body += fmt::format("{}'{}' skip 1 using (strcol(3) eq '{}' ? $4 : 1/0):(${}*1e6) with linespoints title '{}'", j ? ", " : "",
                          csv, name, col("rise_s"), name);
    }
    body += "\nunset multiplot\n";
    draw_png((fs::path(dir) / "metrics.png").string(), 900, 900, body);
  } else if (plan.mode == Mode::grid && plan.params.size() >= 2) {
    const std::string a = cols[2], b = cols[4];
    draw_png((fs::path(dir) / "stability_map.png").string(), 900, 800,
             fmt::format("set datafile separator ','\nset xlabel '{0}/{0}0'\nset ylabel '{1}/{1}0'\n"
                         "set cblabel 'largest pole radius |z|'\nset palette defined (0.9 'blue', 1 'white', 1.05 'red')\n"
                         "set cbrange [0.9:1.05]\nset title 'stability map (red: unstable)'\n"
                         "plot '{2}' skip 1 using {3}:{4}:{5} with points pt 5 ps 2 palette notitle\n",
                         a, b, csv, col(a + "_factor"), col(b + "_factor"), radius));
  } else {
    draw_png((fs::path(dir) / "radius_histogram.png").string(), 900, 600,
             fmt::format("set datafile separator ','\nset xlabel 'largest pole radius |z|'\nset ylabel 'variants'\n"
                         "binwidth = 0.001\nbin(x) = binwidth*floor(x/binwidth)\nset style fill solid 0.5\n"
                         "plot '{}' skip 1 using (bin(${})):(1.0) smooth freq with boxes notitle\n",
                         csv, radius));
  }
}

}  // namespace piezo::io
