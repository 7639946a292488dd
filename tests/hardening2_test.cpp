// Issue 23 (hardening, round 2): bounded memory on accepted input, a merge that checks what it
// joins, every option validated. One regression test (at least) per item.
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <new>
#include <sstream>
#include <string>
#include <vector>

#include <sys/resource.h>

#include <gtest/gtest.h>

#include "batch/batch.hpp"
#include "config/range.hpp"
#include "identify/identify.hpp"
#include "io/config_loader.hpp"
#include "io/output_set.hpp"
#include "config/stack_options.hpp"
#include "io/stack_output.hpp"
#include "io/sweep_output.hpp"
#include "scope/readers.hpp"
#include "stacks/stack_simulation.hpp"
#include "sweep/plan.hpp"
#include "sweep/sweep.hpp"
#include "test_support.hpp"

namespace hardening2_cases {  // one namespace per file: the unity build of the test program joins files

namespace {
using namespace piezo;
namespace fs = std::filesystem;
const std::string kSrc = PIEZO_SOURCE_DIR;
const std::string kDefault = kSrc + "/configs/default.json";
const std::string kDiss = kSrc + "/configs/dissertation/";

bool one_line(const std::string& s) { return !s.empty() && s.find('\n') == std::string::npos; }
bool has(const std::string& s, const std::string& part) { return s.find(part) != std::string::npos; }
std::string slurp_file(const std::string& p) {
  std::ifstream f(p, std::ios::binary);
  std::ostringstream s;
  s << f.rdbuf();
  return s.str();
}
}  // namespace

// --- The one range parser (issues 18 and 23: items 8, 9, 12 share it) -------------------------

TEST(Harden23Range, FormsBoundsAndSteps) {
  const Config base = io::load_config(kDefault);
  config::RangeRules grid;
  grid.steps = config::RangeRules::Steps::required;
  const auto r = config::parse_range(base, "m=50%:150%:11", grid);
  EXPECT_EQ(r.path, "actuator.m");
  EXPECT_EQ(r.name, "m");
  EXPECT_TRUE(r.interval.relative);
  EXPECT_DOUBLE_EQ(r.interval.lo, 0.5);
  EXPECT_EQ(r.interval.steps, 11);
  EXPECT_DOUBLE_EQ(r.hi_si(), 1.5 * r.nominal);
  const auto a = config::parse_range(base, " actuator.m = 0.4kg : 1.2kg ");
  EXPECT_FALSE(a.interval.relative);
  EXPECT_DOUBLE_EQ(a.lo_si(), 0.4);
  EXPECT_EQ(a.interval.steps, 0);
  for (const char* bad : {"m=0.4kg", "m=0.4kg:1.2kg:3:4", "=1kg:2kg", "m=:2kg", "m=40%:1.2kg", "m=1.2kg:0.4kg",
                          "m=1kg:1kg", "m=0.4N:1.2kg", "m=nan:1kg", "m=0.4kg:1.2kg:3"}) {
    const std::string e = error_of([&] { config::parse_range(base, bad); });
    EXPECT_TRUE(one_line(e)) << bad;
    EXPECT_TRUE(has(e, std::string("'") + bad + "'")) << e;
  }
  EXPECT_TRUE(has(error_of([&] { config::parse_range(base, "m=0.4kg:1.2kg", grid); }), "expected lo:hi:n"));
  EXPECT_TRUE(has(error_of([&] { config::parse_range(base, "m=0.4kg:1.2kg:0", grid); }), "steps must be a whole number"));
  EXPECT_TRUE(has(error_of([&] { config::parse_range(base, "m=0.4kg:1.2kg:99999999999999999999", grid); }), "steps"));
  // The parameter's own check: a mass is > 0.
  EXPECT_TRUE(has(error_of([&] { config::parse_range(base, "m=-1kg:1kg"); }), "actuator.m: expected > 0"));
  config::RangeRules loose;
  loose.check_values = false;
  EXPECT_NO_THROW(config::parse_range(base, "m=-1kg:1kg", loose));
  // Without a name: the stack-delay grid.
  config::RangeRules time;
  time.relative = false;
  EXPECT_DOUBLE_EQ(config::parse_interval("0us:48us", "time", time).hi, 48e-6);
  EXPECT_TRUE(has(error_of([&] { config::parse_interval("0%:50%", "time", time); }), "expected bounds with units"));
}

TEST(Harden23Range, PercentOfAZeroNominalIsRefused) {
  // Item 8's case for every caller: 50 % of 0 is no range (the notch config has no sensor filter).
  const Config base = io::load_config(kDiss + "table4.3-notch.json");
  const std::string e = error_of([&] { config::parse_range(base, "chain.sensor.bandwidth=50%:150%"); });
  ASSERT_TRUE(one_line(e));
  EXPECT_TRUE(has(e, "needs a nonzero nominal value")) << e;
  EXPECT_TRUE(has(error_of([&] { sweep::grid_plan(base, {"chain.sensor.bandwidth=50%:150%:3"}); }), "nonzero nominal"));
  EXPECT_TRUE(has(error_of([&] { sweep::sensitivity_plan(base, {"m", "chain.sensor.bandwidth"}, "50%:150%", 3); }),
                  "chain.sensor.bandwidth is 0"));
  EXPECT_TRUE(has(error_of([&] { sweep::montecarlo_plan(base, {"chain.sensor.bandwidth=uniform(50%,150%)"}, 10, 1); }),
                  "nonzero nominal"));
  // With units it is a range.
  EXPECT_NO_THROW(config::parse_range(base, "chain.sensor.bandwidth=1kHz:1MHz"));
}

TEST(Harden23Range, OneParameterUnderTwoNamesIsRefused) {
  // Items 9 and 12: "m" and "actuator.m" are one parameter.
  const Config base = io::load_config(kDefault);
  const std::string e = error_of([&] { config::parse_ranges(base, {"m=50%:150%", "actuator.m=0.5kg:1kg"}); });
  EXPECT_TRUE(one_line(e));
  EXPECT_TRUE(has(e, "actuator.m already has a range ('m=50%:150%')")) << e;
  EXPECT_TRUE(has(error_of([&] { sweep::grid_plan(base, {"m=50%:150%:3", "actuator.m=50%:150%:3"}); }), "given twice"));
  // A second --bounds for the same quantity is refused, not ignored (item 9).
  const std::string b = error_of([&] { identify::parse_bounds(base, std::vector<std::string>{"m=0.5kg:1kg", "m=0.85kg:0.9kg"}); });
  EXPECT_TRUE(has(b, "m already has a box ('m=0.5kg:1kg')")) << b;
  EXPECT_TRUE(has(error_of([&] { identify::parse_bounds(base, std::vector<std::string>{"m=0.5kg:1kg", "actuator.m=50%:150%"}); }),
                  "already has a box"));
  const auto ok = identify::parse_bounds(base, std::vector<std::string>{"actuator.k=50%:200%", "vib_f=1kHz:5kHz"});
  EXPECT_EQ(ok.size(), 2u);
  EXPECT_TRUE(ok.count("k") && ok.count("vib_f"));
}

TEST(Harden23Range, ControlBytesAreEscapedWhenEchoed) {
  const Config base = io::load_config(kDefault);
  const std::string e = error_of([&] { config::parse_range(base, "m\x1b[31m=1kg:2kg"); });
  EXPECT_TRUE(one_line(e));
  EXPECT_EQ(e.find('\x1b'), std::string::npos) << e;
  EXPECT_TRUE(has(e, "\\x1b")) << e;
  EXPECT_EQ(config::printable("a\tb\nc\x7f"), "a\\x09b\\x0ac\\x7f");
  EXPECT_EQ(config::printable("µm"), "µm");
  EXPECT_EQ(config::printable(std::string(300, 'x'), 10), "xxxxxxxxxx...");
}

// --- Item 1: memory is part of the work estimate; sweeps stream their rows -------------------

TEST(Harden23Memory, LargeSweepsStreamInBoundedMemoryOrAreRefused) {
  const Config base = io::load_config(kDiss + "table4.3-notch.json");
  const sweep::Plan grid = sweep::grid_plan(base, {"m=50%:150%:5000", "k=50%:150%:1000"});  // 5e6 variants
  const sweep::Plan mc = sweep::montecarlo_plan(base, {"m=normal(0.8kg,5%)"}, 5000000, 1);
  sweep::Options opt;
  opt.threads = 64;
  for (const auto* p : {&grid, &mc}) {
    // Streamed: one window of rows, whatever the number of variants.
    EXPECT_LT(sweep::memory_estimate(*p, opt, false), std::size_t{1} << 30);
    EXPECT_NO_THROW(sweep::check_memory(*p, opt, false));
    // Held in memory (sweep::run): refused before it starts, with the bound in the message.
    const std::string e = error_of([&] { sweep::check_memory(*p, opt, true); });
    EXPECT_TRUE(one_line(e));
    EXPECT_TRUE(has(e, "more than the bound of 1 GiB")) << e;
    EXPECT_TRUE(has(error_of([&] { sweep::run(*p, base, opt); }), "bound of 1 GiB"));
  }
}

TEST(Harden23Memory, StreamedRowsArriveInIndexOrderWhateverTheThreads) {
  const Config base = io::load_config(kDefault);
  const sweep::Plan plan = sweep::montecarlo_plan(base, {"m=normal(0.8kg,5%)", "k=uniform(80N/um,100N/um)"},
                                                  sweep::kStreamWindow + 300, 5);
  sweep::Options opt;
  opt.first = 7;  // a shard that starts inside the first window and ends inside the second
  opt.last = sweep::kStreamWindow + 250;
  std::vector<std::string> csv[2];
  for (int t : {1, 2}) {
    opt.threads = t;
    std::size_t next = opt.first;
    sweep::run_streaming(plan, base, opt, [&](sweep::Row&& r) {
      EXPECT_EQ(r.index, next++);
      csv[t - 1].push_back(io::sweep_rows_csv(plan, {r}, false));
    });
    EXPECT_EQ(next, opt.last);
  }
  EXPECT_EQ(csv[0], csv[1]);
  EXPECT_EQ(csv[0].front(), io::sweep_rows_csv(plan, {sweep::evaluate_row(plan, base, 7, opt)}, false));
}

TEST(Harden23Memory, AllocationFailureInAVariantIsNoRowError) {
  // std::bad_alloc is not a variant's error: the loop finishes and rethrows it, so the tool
  // says "out of memory while ..." and writes nothing.
  std::vector<std::string> errors;
  for (int threads : {1, 2}) {
    batch::RunOptions ro;
    ro.threads = threads;
    EXPECT_THROW(batch::run_indices({0, 8}, ro, [](std::size_t i) { if (i == 5) throw std::bad_alloc(); }, errors),
                 std::bad_alloc);
  }
}

// --- Item 3: merge verifies what it joins ------------------------------------------------------

TEST(Harden23Merge, ShardsAreCheckedAgainstTheirHashSliceAndLineEndings) {
  const Config base = io::load_config(kDiss + "table4.3-notch.json");
  const sweep::Plan plan = sweep::grid_plan(base, {"m=50%:150%:3", "k=50%:150%:2"});
  const fs::path tmp = fs::path(::testing::TempDir()) / "h23_merge";
  fs::remove_all(tmp);
  std::vector<std::string> dirs;
  for (int i = 1; i <= 3; ++i) {
    sweep::Options o;
    std::tie(o.first, o.last) = sweep::shard_rows(std::to_string(i) + "/3", plan.size());
    dirs.push_back((tmp / ("s" + std::to_string(i))).string());
    io::write_sweep(dirs.back(), plan, base, sweep::run(plan, base, o), false, std::to_string(i) + "/3");
  }
  io::write_sweep((tmp / "whole").string(), plan, base, sweep::run(plan, base, {}), false, "");
  const auto merge_error = [&](std::vector<std::string> d, const std::string& out) {
    return error_of([&] { io::merge_sweep_shards(d, (tmp / out).string()); });
  };
  ASSERT_EQ(merge_error(dirs, "merged"), "");
  for (const char* f : {"results.csv", "results.json", "summary.txt", "run.json"})
    EXPECT_EQ(slurp_file((tmp / "whole" / f).string()), slurp_file((tmp / "merged" / f).string())) << f;
  const auto copy = [&](int shard, const std::string& name) {
    fs::copy(dirs[static_cast<std::size_t>(shard)], tmp / name, fs::copy_options::recursive);
    return (tmp / name).string();
  };
  const auto rewrite = [](const std::string& dir, const std::function<void(std::string&)>& f) {
    const std::string p = dir + "/results.csv";
    std::string t = slurp_file(p);
    f(t);
    std::ofstream(p, std::ios::binary | std::ios::trunc) << t;
  };
  // CRLF line endings.
  const std::string crlf = copy(1, "crlf");
  rewrite(crlf, [](std::string& t) {
    std::string o;
    for (char c : t) o += c == '\n' ? std::string("\r\n") : std::string(1, c);
    t = o;
  });
  EXPECT_TRUE(has(merge_error({dirs[0], crlf, dirs[2]}, "m1"), "CRLF")) << merge_error({dirs[0], crlf, dirs[2]}, "m1");
  // Another shard's results.csv in a shard's folder: the indices are not its slice.
  const std::string swapped = copy(2, "swapped");
  fs::copy_file(dirs[1] + "/results.csv", swapped + "/results.csv", fs::copy_options::overwrite_existing);
  EXPECT_TRUE(has(merge_error({dirs[0], dirs[1], swapped}, "m2"), "expected 4 (the shard holds rows 4..5")) << merge_error({dirs[0], dirs[1], swapped}, "m2");
  // An edited value: the content hash.
  const std::string edited = copy(1, "edited");
  rewrite(edited, [](std::string& t) {
    const std::size_t body = t.find("\n");
    const std::size_t p = t.find(",0,", body == std::string::npos ? 0 : body);
    if (p != std::string::npos) t[p + 1] = '1';
  });
  EXPECT_TRUE(has(merge_error({dirs[0], edited, dirs[2]}, "m3"), "content hash")) << merge_error({dirs[0], edited, dirs[2]}, "m3");
  // --out naming one of the inputs.
  EXPECT_TRUE(has(merge_error(dirs, "s2"), "is one of the shards it reads"));
  // results.csv that is a folder.
  const std::string folder = copy(1, "folder");
  fs::remove(folder + "/results.csv");
  fs::create_directory(folder + "/results.csv");
  EXPECT_TRUE(has(merge_error({dirs[0], folder, dirs[2]}, "m4"), "results.csv: not a regular file"));
  // Nothing was written for any refusal.
  for (const char* m : {"m1", "m2", "m3", "m4"}) EXPECT_FALSE(fs::exists(tmp / m)) << m;
}

// --- Item 4: the rk4 step is checked ------------------------------------------------------------

TEST(Harden23Rk4, TinyStepsAreRefusedInOneLineAtOnce) {
  for (const char* step : {"1ps", "1e-300s"}) {
    const auto t0 = std::chrono::steady_clock::now();
    const std::string e = error_of([&] {
      io::load_config(kDefault, {"simulation.integrator=rk4", std::string("simulation.max_step=") + step});
    });
    EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), 2.0);
    EXPECT_TRUE(one_line(e)) << e;
    EXPECT_TRUE(has(e, "simulation.max_step: rk4 with a")) << e;
    EXPECT_TRUE(has(e, "limit 1e+08")) << e;
  }
  EXPECT_EQ(error_of([&] { io::load_config(kDefault, {"simulation.integrator=rk4", "simulation.max_step=1us"}); }), "");
}

// --- Item 2: the CSV reader grows its columns as rows arrive --------------------------------------

TEST(Harden23Csv, WideHeaderOverShortRowsIsRefusedFastInLittleMemory) {
  // 1 000 001 header columns, then 3 750 rows of 5 cells (8 MB): the reader used to reserve every
  // column's capacity from the file size before the first row (4.1 GB, 14 s).
  std::string text = "time";
  for (int c = 1; c <= 1000000; ++c) text += ",c" + std::to_string(c);
  text += '\n';
  for (int r = 0; r < 3750; ++r) text += std::to_string(r) + "e-7,0.1,0.2,0.3,0.4\n";
  const std::string path = (fs::path(::testing::TempDir()) / "h23_wide.csv").string();
  std::ofstream(path, std::ios::binary) << text;
  text.clear();
  text.shrink_to_fit();
  struct rusage before{};
  ::getrusage(RUSAGE_SELF, &before);
  const auto t0 = std::chrono::steady_clock::now();
  const std::string e = error_of([&] { scope::read_file(path); });
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  struct rusage after{};
  ::getrusage(RUSAGE_SELF, &after);
  EXPECT_TRUE(one_line(e));
  EXPECT_TRUE(has(e, "row 2: 5 cells, expected 1000001")) << e;
  EXPECT_LT(secs, 5.0);
#ifndef __SANITIZE_ADDRESS__
  // The product's peak (the Release build: 141 MiB measured). AddressSanitizer's shadow memory
  // and redzones multiply a build's footprint, so the sanitizer build checks time and message only.
  EXPECT_LT(after.ru_maxrss, 600L * 1024) << "peak RSS " << after.ru_maxrss / 1024 << " MiB";  // kB
#endif
  fs::remove(path);
}

TEST(Harden23Csv, RaggedAndWideTablesReadOrRefuseInOneLine) {
  for (const std::string& t : {std::string("time,CH2,CH3\n0,1,2\n1e-6,1\n"), std::string("time,CH2\n0,1,2\n1e-6,1,2\n"),
                               std::string("time,CH2\n0,1\n\n1e-6,1\n")}) {
    const std::string e = error_of([&] { scope::parse(t, "ragged.csv", scope::Format::plain); });
    EXPECT_TRUE(one_line(e)) << t;
    EXPECT_TRUE(has(e, "ragged.csv: row ")) << e;
  }
  std::string wide = "time";
  for (int c = 1; c < 2000; ++c) wide += ",CH" + std::to_string(c);
  wide += '\n';
  for (int r = 0; r < 3; ++r) {
    wide += std::to_string(r) + "e-6";
    for (int c = 1; c < 2000; ++c) wide += ",0.5";
    wide += '\n';
  }
  const auto c = scope::parse(wide, "wide.csv", scope::Format::plain);
  EXPECT_EQ(c.channels.size(), 1999u);
  EXPECT_EQ(c.time.size(), 3u);
}

// --- Item 14: a stacks run's work is estimated before it starts ------------------------------------

TEST(Harden23Stacks, WorkIsEstimatedAndBounded) {
  Config c = io::load_config(kDiss + "ch7-stacks-sequential.json",
                             {"stacks.count=64", "stacks.elements=312", "stacks.trigger.delay=10us"});
  stacks::StackSimOptions opt = config::stack_options(c);
  EXPECT_DOUBLE_EQ(stacks::work_estimate(*c.scenario.stacks, opt), 40000.0 * (opt.t_end / opt.output_dt + 1));
  EXPECT_NO_THROW(stacks::validate(*c.scenario.stacks, opt));  // 1.6e8 state-steps: about 40 s
  opt.output_dt = 10e-9;
  const std::string e = error_of([&] { stacks::validate(*c.scenario.stacks, opt); });
  EXPECT_TRUE(one_line(e));
  EXPECT_TRUE(has(e, "(40000 states) over 1e+05 output rows is about 4e+09 state-steps")) << e;
}

// --- Item 6: a tool removes only files its own earlier run wrote ---------------------------------

TEST(Harden23Outputs, OnlyTheOwnersEarlierOutputsAreRemoved) {
  const fs::path dir = fs::path(::testing::TempDir()) / "h23_owner";
  fs::remove_all(dir);
  fs::create_directories(dir);
  const auto write_set = [&](const std::vector<std::string>& names, const std::string& owner) {
    io::OutputSet::begin_run();  // each set here stands for a run of its own
    io::OutputSet set(dir.string());
    if (!owner.empty()) set.set_owner(owner);
    for (const auto& n : names) set.add((dir / n).string());
    for (const auto& n : names) std::ofstream((set.staging((dir / n).string()))) << n;
    set.commit();
  };
  std::ofstream(dir / "user.png") << "the user's";
  write_set({"a.json", "plot.png"}, "tool-a");
  write_set({"a.json"}, "tool-a");  // plot.png was tool-a's, listed in its manifest: removed
  EXPECT_TRUE(fs::exists(dir / "a.json"));
  EXPECT_FALSE(fs::exists(dir / "plot.png"));
  EXPECT_TRUE(fs::exists(dir / "user.png"));
  EXPECT_TRUE(has(slurp_file((dir / "manifest.json").string()), "\"tool\": \"tool-a\""));
  // Another tool's manifest names nothing this one removes; without an owner nothing is removed.
  write_set({"b.json"}, "tool-b");
  EXPECT_TRUE(fs::exists(dir / "a.json"));
  write_set({"c.json"}, "");
  EXPECT_TRUE(fs::exists(dir / "b.json"));
  // A manifest naming paths outside the folder removes nothing there.
  std::ofstream(dir / "manifest.json", std::ios::trunc)
      << R"({"complete": true, "tool": "tool-a", "files": [{"file": "../outside", "bytes": 1}, {"file": "/etc/passwd", "bytes": 1}]})";
  std::ofstream(dir.parent_path() / "outside") << "x";
  write_set({"a.json"}, "tool-a");
  EXPECT_TRUE(fs::exists(dir.parent_path() / "outside"));
  EXPECT_TRUE(fs::exists(dir / "user.png"));
}

// --- Item 15: the scope file cap is the documented one -----------------------------------------

TEST(Harden23Limits, ScopeFilesAreCappedAtTheDocumented64MiB) {
  EXPECT_EQ(scope::kMaxFileBytes, std::uintmax_t{64} << 20);
  const std::string path = (fs::path(::testing::TempDir()) / "h23_big.csv").string();
  {
    std::ofstream f(path, std::ios::binary);
    f.seekp((std::streamoff{64} << 20) + 1);
    f << '\n';
  }
  const std::string e = error_of([&] { scope::read_file(path); });
  EXPECT_TRUE(one_line(e));
  EXPECT_TRUE(has(e, "h23_big.csv")) << e;
  fs::remove(path);
}
}  // namespace hardening2_cases
