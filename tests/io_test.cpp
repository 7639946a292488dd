// io writers shared by the tools: the CSV row writer (round-trip numbers, quoting, bad rows),
// the one MoveMetrics serialiser (JSON keys as the run/analyze outputs have always written
// them, and its flat form), and atomic writes from several threads at once.
#include <atomic>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <locale>
#include <sstream>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>
#include <unistd.h>

#include "batch/random.hpp"
#include "config/config.hpp"
#include "io/atomic_file.hpp"
#include "io/csv_rows.hpp"
#include "io/metrics_json.hpp"
#include "io/output_set.hpp"
#include "io/sim_output.hpp"

namespace io_cases {  // one namespace per file: the unity build of the test program joins files

using namespace piezo;
namespace fs = std::filesystem;

namespace {
std::string slurp(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

struct TempDir {
  fs::path p;
  explicit TempDir(const std::string& tag)
      : p(fs::temp_directory_path() / ("piezo-io-test-" + tag + "-" + std::to_string(::getpid()))) {
    fs::remove_all(p);
    fs::create_directories(p);
  }
  ~TempDir() { fs::remove_all(p); }
};

// A decimal comma, as some locales have.
struct CommaPunct : std::numpunct<char> {
  char do_decimal_point() const override { return ','; }
};
}  // namespace

TEST(Csv, NumbersAreShortestRoundTripAndLocaleIndependent) {
  EXPECT_EQ(io::format_number(0.1), "0.1");
  EXPECT_EQ(io::format_number(1e-5), "1e-05");
  EXPECT_EQ(io::format_number(-2.5e20), "-2.5e+20");
  EXPECT_EQ(io::format_number(250e-6), "0.00025");
  EXPECT_EQ(io::format_number(3.0), "3");
  EXPECT_EQ(io::format_number(std::nan("")), "nan");
  EXPECT_EQ(io::format_number(-std::nan("")), "nan");
  EXPECT_EQ(io::format_number(INFINITY), "inf");
  EXPECT_EQ(io::format_number(-INFINITY), "-inf");
  // Random bit patterns (every finite double, subnormals included) read back exactly.
  batch::Rng g(5);
  for (int i = 0; i < 100000; ++i) {
    const std::uint64_t b = g.bits();
    double v;
    std::memcpy(&v, &b, sizeof v);
    if (!std::isfinite(v)) continue;
    const std::string s = io::format_number(v);
    EXPECT_EQ(std::strtod(s.c_str(), nullptr), v) << s;
  }
  const auto old = std::locale::global(std::locale(std::locale::classic(), new CommaPunct));
  EXPECT_EQ(io::format_number(0.5), "0.5");
  io::CsvTable t({"x"});
  t.add_row({1.25});
  EXPECT_EQ(t.str(), "x\n1.25\n");
  std::locale::global(old);
}

TEST(Csv, HeaderRowsQuotingAndIntegers) {
  io::CsvTable t({"index", "seed", "name", "value"});
  t.add_row({std::int64_t{-3}, std::uint64_t{18446744073709551615ULL}, std::string("PI + notch"), 0.296});
  t.add_row({std::int64_t{4}, std::uint64_t{0}, std::string("a,b \"c\""), std::nan("")});
  EXPECT_EQ(t.str(),
            "index,seed,name,value\n"
            "-3,18446744073709551615,PI + notch,0.296\n"
            "4,0,\"a,b \"\"c\"\"\",nan\n");
  EXPECT_EQ(t.column("name"), 2u);
  TempDir d("csv");
  t.write((d.p / "t.csv").string());
  EXPECT_EQ(slurp(d.p / "t.csv"), t.str());
}

TEST(Csv, BadTablesAndRowsAreOneClearMessage) {
  auto msg = [](auto f) {
    try {
      f();
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("no exception");
  };
  EXPECT_EQ(msg([] { io::CsvTable({}); }), "csv columns: expected at least one column");
  EXPECT_EQ(msg([] { io::CsvTable({"a", "b", "a"}); }), "csv column 'a': duplicate name");
  EXPECT_EQ(msg([] { io::CsvTable({"a", ""}); }), "csv column 2: expected a non-empty name");
  EXPECT_EQ(msg([] { io::CsvTable({"a,b"}); }), "csv column 'a,b': expected a name without ',', '\"' or line breaks");
  io::CsvTable t({"a", "b", "c"});
  t.add_row({1.0, 2.0, 3.0});
  EXPECT_EQ(msg([&] { t.add_row({1.0, 2.0}); }), "row 2: expected 3 cells, got 2");
  EXPECT_EQ(msg([&] { t.column("d"); }), "csv column 'd': no such column");
}

namespace {
metrics::MoveMetrics sample_metrics() {
  metrics::MoveMetrics m;
  m.t_start = 0.02;
  m.x_start = 44e-6;
  m.x_end = 4e-6;
  m.t_sw = 305e-6;
  m.t_sw_from_ref = 330e-6;
  m.rise = 231e-6;
  m.overshoot_pct = 23.5;
  m.undershoot_pct = 8.5;
  m.t_peak = 4e-4;
  m.settling = NAN;  // not settled
  m.ss_error = -1.5e-8;
  m.i_peak = -12.25;
  m.p_peak = 900.0;
  m.energy = 0.0125;
  m.r_loss = 0.003;
  m.hcb_i_peak = 3050.0;
  m.hcb_energy = 4.65;
  return m;
}
}  // namespace

// The keys and values piezo-sim run has written for every move (sorted, as nlohmann::json
// writes objects); NaN as null.
TEST(MetricsJson, KeysAndValuesAsTheRunOutputWritesThem) {
  const auto m = sample_metrics();
  EXPECT_EQ(io::to_json(m).dump(),
            R"({"energy_j":0.0125,"hcb":{"energy_j":4.65,"i_peak_a":3050.0},"i_peak_a":-12.25,"overshoot_pct":23.5,)"
            R"("p_peak_w":900.0,"r_damp_loss_j":0.003,"rise_s":0.000231,"settling_s":null,"steady_state_error_m":-1.5e-08,)"
            R"("t_peak_s":0.0004,"t_start_s":0.02,"t_sw_from_ref_s":0.00033,"t_sw_s":0.000305,"undershoot_pct":8.5,)"
            R"("x_end_m":4e-06,"x_start_m":4.4e-05})");
  auto no_hcb = m;
  no_hcb.hcb_i_peak.reset();
  no_hcb.hcb_energy.reset();
  EXPECT_FALSE(io::to_json(no_hcb).contains("hcb"));
  // The run result's moves are exactly this serialiser's objects.
  sim::SimResult r;
  r.metrics = {m, no_hcb};
  const auto j = io::to_json(r, piezo::Config{});
  EXPECT_EQ(j["moves"][0], io::to_json(m));
  EXPECT_EQ(j["moves"][1], io::to_json(no_hcb));
}

TEST(MetricsJson, FlatRowMatchesTheJsonKeyByKey) {
  const auto m = sample_metrics();
  const auto cols = io::move_metrics_columns("tail_");
  const auto vals = io::move_metrics_values(m);
  ASSERT_EQ(cols.size(), vals.size());
  ASSERT_EQ(cols.size(), 17u);
  const auto j = io::to_json(m);
  std::size_t scalar = 0;
  for (std::size_t i = 0; i < cols.size(); ++i) {
    ASSERT_EQ(cols[i].rfind("tail_", 0), 0u);
    const std::string key = cols[i].substr(5);
    if (key.rfind("hcb_", 0) == 0) {
      EXPECT_EQ(j["hcb"][key.substr(4)].get<double>(), vals[i]) << key;
      continue;
    }
    ++scalar;
    ASSERT_TRUE(j.contains(key)) << key;
    if (std::isnan(vals[i])) EXPECT_TRUE(j[key].is_null()) << key;
    else EXPECT_EQ(j[key].get<double>(), vals[i]) << key;
  }
  EXPECT_EQ(scalar + 1, j.size());  // every scalar key of the JSON, plus "hcb"
  metrics::MoveMetrics none;
  const auto v = io::move_metrics_values(none);
  EXPECT_TRUE(std::isnan(v[15]) && std::isnan(v[16]));
}

// Two threads write the same target, two others their own files, while a reader checks that the
// target is always one complete version. Before every call had its own temporary name, threads
// of one process shared "<path>.tmp<pid>" and tore each other's files.
TEST(AtomicWrite, SafeFromSeveralThreadsOnTheSameAndOnDifferentFiles) {
  TempDir d("atomic");
  const std::string target = (d.p / "same.csv").string();
  const std::string a(200000, 'a'), b(300000, 'b');
  io::write_atomically(target, [&](std::ostream& o) { o << a; });
  std::atomic<int> errors{0};
  std::atomic<bool> stop{false};
  auto writer = [&](const std::string& path, const std::string& content) {
    for (int k = 0; k < 100; ++k) {
      try {
        io::write_atomically(path, [&](std::ostream& o) { o << content; });
      } catch (const std::exception&) {
        ++errors;
      }
    }
  };
  std::atomic<int> torn{0};
  std::thread reader([&] {
    while (!stop) {
      const std::string s = slurp(target);
      if (s != a && s != b) ++torn;
    }
  });
  std::thread w1(writer, target, a), w2(writer, target, b);
  std::thread w3(writer, (d.p / "one.csv").string(), a), w4(writer, (d.p / "two.csv").string(), b);
  w1.join();
  w2.join();
  w3.join();
  w4.join();
  stop = true;
  reader.join();
  EXPECT_EQ(errors, 0);
  EXPECT_EQ(torn, 0);
  const std::string last = slurp(target);
  EXPECT_TRUE(last == a || last == b);
  EXPECT_EQ(slurp(d.p / "one.csv"), a);
  EXPECT_EQ(slurp(d.p / "two.csv"), b);
  std::size_t files = 0;
  for (const auto& e : fs::directory_iterator(d.p)) {
    ++files;
    EXPECT_EQ(e.path().string().find(".tmp"), std::string::npos) << e.path();
  }
  EXPECT_EQ(files, 3u);  // no temporary left behind
}

// Issue 23 item 7: two output sets of one run that share a folder (piezo-tune --out D --emit-c D):
// the manifest written last lists the files of both.
TEST(OutputSet, ManifestListsEveryFileWhenTwoSetsShareAFolder) {
  const fs::path d = fs::path(::testing::TempDir()) / ("io_test_manifest_" + std::to_string(::getpid()));
  fs::remove_all(d);
  {
    io::OutputSet a(d.string());
    for (const char* n : {"tuned.json", "tune.json", "coefficients.txt"}) a.add((d / n).string());
    for (const char* n : {"tuned.json", "tune.json", "coefficients.txt"}) std::ofstream(a.staging((d / n).string())) << n;
    a.commit();
  }
  {
    io::OutputSet b(d.string());
    for (const char* n : {"piezo_isr.h", "piezo_isr.c", "tune.json"}) b.add((d / n).string());
    for (const char* n : {"piezo_isr.h", "piezo_isr.c", "tune.json"}) std::ofstream(b.staging((d / n).string())) << "x";
    b.commit();
  }
  std::ifstream in(d / "manifest.json");
  const auto j = nlohmann::json::parse(in);
  std::vector<std::string> files;
  for (const auto& f : j["files"]) files.push_back(f["file"]);
  EXPECT_EQ(files, (std::vector<std::string>{"tuned.json", "coefficients.txt", "piezo_isr.h", "piezo_isr.c", "tune.json"}));
  EXPECT_EQ(j["files"][4]["bytes"], 1);  // the later set's tune.json replaced the earlier entry
  fs::remove_all(d);
}
}  // namespace io_cases
