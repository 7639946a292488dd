// Batch runs: the portable generators against their reference definitions and the statistics
// of their output, seed derivation, shards, the parallel runner (order, errors, progress), and
// 1000 noisy variants of the default scenario that give the same CSV bytes with 1 and 2 threads
// and in 3 shards concatenated.
#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <limits>
#include <set>
#include <sstream>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>
#include <omp.h>
#include <unistd.h>

#include "batch/batch.hpp"
#include "batch/random.hpp"
#include "io/config_loader.hpp"
#include "io/csv_rows.hpp"
#include "io/metrics_json.hpp"
#include "analysis/loop_analysis.hpp"
#include "sim/simulator.hpp"

namespace batch_cases {  // one namespace per file: the unity build of the test program joins files

using namespace piezo;
using batch::IndexRange;

// ---------------------------------------------------------------------------------------------
// Known answers. The reference definitions are the C codes splitmix64.c and
// xoshiro256starstar.c of Blackman & Vigna (prng.di.unimi.it); the values below were computed
// with an independent implementation of those definitions (Python integers mod 2^64).

TEST(Random, SplitMix64SeedZeroMatchesTheReference) {
  batch::SplitMix64 g(0);
  const std::uint64_t want[] = {0xe220a8397b1dcdafULL, 0x6e789e6aa1b965f4ULL, 0x06c45d188009454fULL,
                                0xf88bb8a8724c81ecULL, 0x1b39896a51a8749bULL};
  for (auto w : want) EXPECT_EQ(g.next(), w);
}

TEST(Random, Xoshiro256StarStarFromState1234MatchesTheReference) {
  batch::Xoshiro256ss g(1, 2, 3, 4);
  const std::uint64_t want[] = {11520ULL, 0ULL, 1509978240ULL, 1215971899390074240ULL, 1216172134540287360ULL,
                                607988272756665600ULL};
  for (auto w : want) EXPECT_EQ(g(), w);
}

TEST(Random, DerivedSeedsFollowTheirDefinition) {
  // derive_seed(0, i) starts SplitMix64 at golden * (i + 1): it is output i + 2 of SplitMix64(0).
  batch::SplitMix64 g(0);
  g.next();
  for (std::uint64_t i = 0; i < 10; ++i) EXPECT_EQ(batch::derive_seed(0, i), g.next()) << "index " << i;
  EXPECT_EQ(batch::derive_seed(42, 0), 0x28efe333b266f103ULL);
  EXPECT_EQ(batch::derive_seed(42, 999), 0x9c5fed4051197a20ULL);
  EXPECT_EQ(batch::derive_seed(0xdeadbeef, 7), 0x6e0d1418aee0ddc1ULL);
  // Distinct for distinct indices (a bijection of the index for one base).
  std::set<std::uint64_t> seen;
  for (std::uint64_t i = 0; i < 100000; ++i) seen.insert(batch::derive_seed(7, i));
  EXPECT_EQ(seen.size(), 100000u);
}

TEST(Random, UniformAndNormalOfSeed42MatchTheReference) {
  batch::Rng bits(42), u(42), n(42);
  EXPECT_EQ(bits.bits(), 0x15780b2e0c2ec716ULL);
  EXPECT_EQ(bits.bits(), 0x6104d9866d113a7eULL);
  // (bits >> 11) * 2^-53 is exact: equality, not a tolerance.
  EXPECT_EQ(u.uniform(), 0.08386297105988216);
  EXPECT_EQ(u.uniform(), 0.3789802506626686);
  EXPECT_EQ(u.uniform(), 0.6800434110281394);
  // The polar method in its fixed order; 1e-15 allows for the platform's log (< 1 ulp).
  const double want[] = {-0.7262191382447857, -0.21119691823195985, 0.2216227015035933,
                         0.5227716877560146,  0.46417731016247366,  0.7409788916865562};
  for (double w : want) EXPECT_NEAR(n.normal(), w, 1e-15);
}

// Bounds are 5 standard deviations of each estimator for N = 1e6 draws.
TEST(Random, MomentsOfOneMillionDrawsWithinFiveSigma) {
  constexpr int N = 1000000;
  batch::Rng g(2026);
  double s1 = 0, s2 = 0, s4 = 0, tail = 0;
  for (int i = 0; i < N; ++i) {
    const double z = g.normal();
    s1 += z;
    s2 += z * z;
    s4 += z * z * z * z;
    tail += std::fabs(z) > 1.959963984540054 ? 1 : 0;
  }
  const double mean = s1 / N, var = s2 / N - mean * mean;
  EXPECT_NEAR(mean, 0.0, 5 / std::sqrt(N));                  // sd 1/sqrt(N)
  EXPECT_NEAR(var, 1.0, 5 * std::sqrt(2.0 / N));             // sd sqrt(2/N)
  EXPECT_NEAR(s4 / N, 3.0, 5 * std::sqrt(96.0 / N));         // E z^4 = 3, Var z^4 = 105 - 9
  EXPECT_NEAR(tail / N, 0.05, 5 * std::sqrt(0.05 * 0.95 / N));  // P(|z| > 1.96) = 5 %

  double u1 = 0, u2 = 0, umin = 1, umax = 0;
  for (int i = 0; i < N; ++i) {
    const double u = g.uniform();
    u1 += u;
    u2 += (u - 0.5) * (u - 0.5);
    umin = std::min(umin, u);
    umax = std::max(umax, u);
  }
  EXPECT_NEAR(u1 / N, 0.5, 5 * std::sqrt(1.0 / 12 / N));
  EXPECT_NEAR(u2 / N, 1.0 / 12, 5 * std::sqrt((1.0 / 80 - 1.0 / 144) / N));  // Var (u - 1/2)^2
  EXPECT_GE(umin, 0.0);
  EXPECT_LT(umax, 1.0);
}

// ---------------------------------------------------------------------------------------------
// Shards

TEST(Shards, ContiguousBalancedAndInOrder) {
  EXPECT_EQ(batch::shard_range(10, 0, 3), (IndexRange{0, 4}));
  EXPECT_EQ(batch::shard_range(10, 1, 3), (IndexRange{4, 7}));
  EXPECT_EQ(batch::shard_range(10, 2, 3), (IndexRange{7, 10}));
  // Fewer variants than shards: the last shards are empty.
  EXPECT_EQ(batch::shard_range(2, 0, 5), (IndexRange{0, 1}));
  EXPECT_EQ(batch::shard_range(2, 1, 5), (IndexRange{1, 2}));
  for (int s = 2; s < 5; ++s) EXPECT_TRUE(batch::shard_range(2, s, 5).empty());
  EXPECT_TRUE(batch::shard_range(0, 0, 1).empty());
  for (std::size_t n = 0; n <= 40; ++n)
    for (int N = 1; N <= 8; ++N) {
      std::size_t next = 0, lo = n, hi = 0;
      for (int s = 0; s < N; ++s) {
        const auto r = batch::shard_range(n, s, N);
        ASSERT_EQ(r.begin, next) << n << " " << s << "/" << N;
        next = r.end;
        lo = std::min(lo, r.size());
        hi = std::max(hi, r.size());
      }
      EXPECT_EQ(next, n);
      EXPECT_LE(hi - lo, 1u);
    }
}

TEST(Shards, OutOfRangeIsOneClearMessage) {
  auto msg = [](std::size_t n, int s, int N) {
    try {
      batch::shard_range(n, s, N);
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("no exception");
  };
  EXPECT_EQ(msg(10, 3, 3), "shard: expected 0 <= shard < 3 (the number of shards), got 3");
  EXPECT_EQ(msg(10, -1, 3), "shard: expected 0 <= shard < 3 (the number of shards), got -1");
  EXPECT_EQ(msg(10, 0, 0), "shards: expected at least 1 shard, got 0");
}

// ---------------------------------------------------------------------------------------------
// Runner

TEST(Run, ResultsByIndexWhateverTheThreads) {
  for (int threads : {1, 2, 0}) {
    batch::RunSummary s;
    const auto out = batch::run<std::uint64_t>(
        {5, 1005}, [](std::size_t i) { return batch::derive_seed(3, i); }, {threads, {}}, &s);
    ASSERT_EQ(out.size(), 1000u);
    for (std::size_t k = 0; k < out.size(); ++k) {
      EXPECT_EQ(out[k].index, 5 + k);
      EXPECT_TRUE(out[k].ok());
      EXPECT_EQ(out[k].row, batch::derive_seed(3, 5 + k));
    }
    EXPECT_EQ(s.evaluated, 1000u);
    EXPECT_EQ(s.failed, 0u);
    EXPECT_EQ(s.threads, threads == 0 ? omp_get_num_procs() : threads);
  }
}

TEST(Run, AFailingVariantIsRecordedNotThrown) {
  batch::RunSummary s;
  const auto out = batch::run<double>(
      {0, 100},
      [](std::size_t i) -> double {
        if (i == 11) throw 42;                     // not a std::exception
        if (i % 7 == 3) throw std::runtime_error("variant " + std::to_string(i) + ": bad");
        return 0.5 * static_cast<double>(i);
      },
      {2, {}}, &s);
  std::size_t failed = 0;
  for (std::size_t i = 0; i < out.size(); ++i) {
    if (i == 11) {
      EXPECT_EQ(out[i].error, "unknown error");
    } else if (i % 7 == 3) {
      EXPECT_EQ(out[i].error, "variant " + std::to_string(i) + ": bad");
      EXPECT_EQ(out[i].row, 0.0);
    } else {
      EXPECT_TRUE(out[i].ok());
      EXPECT_EQ(out[i].row, 0.5 * static_cast<double>(i));
    }
    failed += out[i].ok() ? 0 : 1;
  }
  EXPECT_EQ(failed, 15u);  // 3, 10, 17, ..., 94 (14 of the form 7k + 3) and 11
  EXPECT_EQ(s.failed, failed);
}

TEST(Run, ProgressFromTheCallingThreadOnlyEndingWithAll) {
  for (int threads : {1, 2}) {
    const auto caller = std::this_thread::get_id();
    std::vector<std::pair<std::size_t, std::size_t>> calls;
    bool other_thread = false;
    batch::RunOptions opt{threads, [&](std::size_t done, std::size_t total) {
                            if (std::this_thread::get_id() != caller) other_thread = true;
                            calls.emplace_back(done, total);  // unsynchronised: only safe from one thread
                          }};
    batch::run<int>({0, 500}, [](std::size_t i) { return static_cast<int>(i); }, opt);
    EXPECT_FALSE(other_thread);
    ASSERT_FALSE(calls.empty());
    EXPECT_EQ(calls.back(), (std::pair<std::size_t, std::size_t>{500, 500}));
    EXPECT_EQ(std::count(calls.begin(), calls.end(), calls.back()), 1);
    for (std::size_t k = 1; k < calls.size(); ++k) EXPECT_LT(calls[k - 1].first, calls[k].first);
  }
}

TEST(Run, AThrowingProgressCallbackStopsReportingAndIsRethrownAfterAllVariants) {
  for (int threads : {1, 2}) {
    std::atomic<int> evaluated{0};
    int calls = 0;
    batch::RunOptions opt{threads, [&](std::size_t, std::size_t) {
                            if (++calls == 1) throw std::runtime_error("terminal closed");
                          }};
    try {
      batch::run<int>({0, 300}, [&](std::size_t) { return ++evaluated; }, opt);
      ADD_FAILURE() << "no exception";
    } catch (const std::runtime_error& e) {
      EXPECT_STREQ(e.what(), "terminal closed");
    }
    EXPECT_EQ(evaluated, 300);
    EXPECT_EQ(calls, 1);  // not called again, not even at the end
  }
}

TEST(Run, NegativeThreadsRejected) {
  try {
    batch::run<int>({0, 3}, [](std::size_t) { return 0; }, {-1, {}});
    FAIL() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_STREQ(e.what(), "threads: expected >= 0 (0 = all cores), got -1");
  }
}

// ---------------------------------------------------------------------------------------------
// 1000 variants of configs/default.json: m and k scaled by factors drawn from each variant's
// own seed, sensor noise 2 mV rms with a per-variant noise seed, every 250th variant invalid.
// Each runs the linear analysis and a 3.5 ms exact-path co-simulation of a shortened
// trapezoid (1 ms lead, 1 ms hold, 150 us tail): the tail move's metrics go into the row.

namespace {
constexpr std::uint64_t kBaseSeed = 20261214;
constexpr std::size_t kVariants = 1000;

const piezo::Config& base_config() {
  static const piezo::Config cfg = io::load_config(
      std::string(PIEZO_SOURCE_DIR) + "/configs/default.json",
      {"reference.t_lead=1ms", "reference.t_hold=1ms", "simulation.t_end=3.5ms", "simulation.integrator=exact",
       "chain.sensor.noise_rms=2mV"});
  return cfg;
}
const Scenario& base_scenario() { return base_config().scenario; }

std::vector<std::string> columns() {
  std::vector<std::string> c = {"index",   "seed",          "m_factor", "k_factor",       "m_kg",   "k_n_per_m",
                                "error",   "stable",        "max_pole_radius", "gm_db",   "pm_deg", "step_rise_s",
                                "step_overshoot_pct", "step_settling_s", "sim_status"};
  for (auto& n : io::move_metrics_columns("tail_")) c.push_back(n);
  return c;
}

Scenario variant(std::size_t i, double noise_rms) {
  Scenario sc = base_scenario();
  batch::Rng rng(batch::derive_seed(kBaseSeed, i));
  sc.actuator.m *= rng.uniform(0.8, 1.2);
  sc.actuator.k *= rng.uniform(0.8, 1.2);
  sc.chain.sensor.seed = rng.bits();
  sc.chain.sensor.noise_rms = noise_rms;
  if (i % 250 == 137) sc.actuator.k = -sc.actuator.k;  // a variant that must fail
  return sc;
}

io::CsvRow evaluate(std::size_t i, double noise_rms = 2e-3) {
  const Scenario sc = variant(i, noise_rms);
  const Scenario& nom = base_scenario();
  sc.actuator.validate();
  auto opt = base_config().analysis;
  opt.report.bode_points = 0;
  const auto a = piezo::analysis::analyze(sc, opt);
  const auto r = sim::simulate(sc, base_config().sim);
  if (r.metrics.size() != 2) throw std::runtime_error("expected 2 moves");
  io::CsvRow row{std::uint64_t{i},
                 sc.chain.sensor.seed,
                 sc.actuator.m / nom.actuator.m,
                 sc.actuator.k / nom.actuator.k,
                 sc.actuator.m,
                 sc.actuator.k,
                 std::string(),
                 std::int64_t{a.stable},
                 a.max_pole_radius,
                 a.margins.gm.value,
                 a.margins.pm.value,
                 a.step.m.rise,
                 a.step.bounded ? a.step.m.overshoot_pct : NAN,
                 a.step.m.settling,
                 std::string(r.status == sim::Status::ok ? "ok" : "diverged")};
  const auto tail = io::move_metrics_values(r.metrics[1]);
  row.insert(row.end(), tail.begin(), tail.end());
  return row;
}

// A failed variant: index, its error, NaN elsewhere.
io::CsvRow failed_row(std::size_t index, const std::string& error, std::size_t n_columns) {
  io::CsvRow row(n_columns, std::numeric_limits<double>::quiet_NaN());
  row[0] = std::uint64_t{index};
  row[6] = error;
  return row;
}

io::CsvTable table(IndexRange r, int threads) {
  io::CsvTable t(columns());
  for (auto& o : batch::run<io::CsvRow>(r, [](std::size_t i) { return evaluate(i); }, {threads, {}}))
    t.add_row(o.ok() ? std::move(o.row) : failed_row(o.index, o.error, t.columns().size()));
  return t;
}

std::string slurp(const std::filesystem::path& p) {
  std::ifstream f(p, std::ios::binary);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}
}  // namespace

TEST(Batch, ThousandNoisyVariantsSameBytesForAnyThreadCountAndShards) {
  namespace fs = std::filesystem;
  const fs::path dir = fs::temp_directory_path() / ("piezo-batch-test-" + std::to_string(::getpid()));
  fs::create_directories(dir);

  const auto serial = table({0, kVariants}, 1);
  const auto parallel = table({0, kVariants}, 2);
  serial.write((dir / "t1.csv").string());
  parallel.write((dir / "t2.csv").string());
  const std::string one = slurp(dir / "t1.csv"), two = slurp(dir / "t2.csv");
  ASSERT_EQ(serial.rows(), kVariants);
  EXPECT_EQ(one, serial.str());
  EXPECT_EQ(one, two);

  // Three shards, written separately, concatenated without their repeated headers.
  std::string merged;
  for (int s = 0; s < 3; ++s) {
    const auto t = table(batch::shard_range(kVariants, s, 3), 2);
    const fs::path p = dir / ("shard" + std::to_string(s) + ".csv");
    t.write(p.string());
    const std::string body = slurp(p);
    merged += s == 0 ? body : body.substr(t.header().size());
  }
  EXPECT_EQ(merged, one);

  // Rows are those of each variant evaluated alone.
  for (std::size_t i : {0, 1, 500, 999}) {
    io::CsvTable alone(columns());
    alone.add_row(evaluate(i));
    EXPECT_EQ(alone.line(0), serial.line(i)) << "variant " << i;
  }
  // The invalid variants are reported in their rows, with the validator's message.
  std::size_t failed = 0;
  for (std::size_t i = 0; i < kVariants; ++i) {
    const auto& err = std::get<std::string>(serial.row(i)[6]);
    if (i % 250 == 137) {
      ++failed;
      EXPECT_EQ(err.rfind("actuator.k: expected a positive finite value, got -", 0), 0u) << err;
      EXPECT_TRUE(std::isnan(std::get<double>(serial.row(i)[serial.column("tail_t_sw_s")])));
    } else {
      EXPECT_EQ(err, "") << "variant " << i;
    }
  }
  EXPECT_EQ(failed, 4u);
  // The noise reaches the loop: the same variant without noise gives another tail move.
  io::CsvTable quiet(columns());
  quiet.add_row(evaluate(0, 0.0));
  EXPECT_NE(quiet.line(0), serial.line(0));
  EXPECT_EQ(quiet.row(0)[serial.column("max_pole_radius")], serial.row(0)[serial.column("max_pole_radius")]);

  fs::remove_all(dir);
}
}  // namespace batch_cases
