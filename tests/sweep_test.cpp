// piezo-sweep's library: section 4.3 reproduced, determinism across threads and shards, bad input.
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <sstream>
#include <string>

#include <fmt/format.h>
#include <gtest/gtest.h>

#include "test_support.hpp"

#include "io/config_loader.hpp"
#include "io/sweep_output.hpp"
#include "sweep/sweep.hpp"

namespace sweep_cases {  // one namespace per file: the unity build of the test program joins files

using piezo::Config;
using piezo::io::load_config;
namespace sweep = piezo::sweep;

namespace {
const std::string kDiss = std::string(PIEZO_SOURCE_DIR) + "/configs/dissertation/";

std::string slurp(const std::filesystem::path& p) {
  std::ifstream f(p, std::ios::binary);
  std::ostringstream s;
  s << f.rdbuf();
  return s.str();
}


sweep::Plan section43(const Config& base) {
  sweep::Plan p = sweep::sensitivity_plan(base, {"m", "k", "T", "b"}, "50%:150%", 5);
  p.controllers.clear();
  for (const char* c : {"table4.3-notch", "table4.3-lag", "table4.3-lead"})
    p.controllers.push_back({c, load_config(kDiss + c + ".json").scenario.controller.design()});
  return p;
}
}  // namespace

TEST(Sweep, ReproducesSection43PoleRadii) {
  // Section 4.3 / Fig. 4.8-4.11 on the 415 g model, x -> V map kept nominal. The radii are the
  // independent ones of docs/reproduction.md (GUIDE section 6), printed to 4 decimals there.
  const Config base = load_config(kDiss + "table4.3-notch.json");
  const sweep::Plan plan = section43(base);
  ASSERT_EQ(plan.size(), 3u * 4u * 5u);
  const auto res = sweep::run(plan, base, {});
  auto radius = [&](std::size_t ctl, int param, double factor) {
    for (const auto& r : res.rows)
      if (r.controller == ctl && r.variant.param == param && std::abs(r.variant.factor - factor) < 1e-12) return r;
    ADD_FAILURE() << "no row";
    return sweep::Row{};
  };
  struct Case { std::size_t ctl; int param; double factor, radius; };
  const Case unstable[] = {{0, 0, 1.5, 1.0103}, {0, 0, 1.25, 1.0007}, {0, 1, 0.5, 1.0304}, {0, 1, 0.75, 1.0074},
                           {1, 0, 1.5, 1.0005}, {1, 1, 0.5, 1.0145}, {2, 0, 1.5, 1.0012}, {2, 1, 0.5, 1.0058}};
  for (const auto& c : unstable) {
    const auto r = radius(c.ctl, c.param, c.factor);
    EXPECT_NEAR(r.max_pole_radius, c.radius, 0.00006) << plan.controllers[c.ctl].name << " " << c.param << " " << c.factor;
    EXPECT_FALSE(r.stable);
  }
  // Everything else is stable: T and b over the whole range, m and k elsewhere.
  int stable = 0;
  for (const auto& r : res.rows) stable += r.stable;
  EXPECT_EQ(stable, 60 - 8);
  const auto words = sweep::summary(sweep::run_info(plan, base, false), res.rows);
  ASSERT_EQ(words.size(), 12u);
  EXPECT_EQ(words[0].rfind("table4.3-notch, m: stable for 0.5 <= m/m0 <= 1; unstable from 1.25 (pole |z| = 1.0007", 0), 0u)
      << words[0];
  EXPECT_EQ(words[2], "table4.3-notch, T: stable for 0.5 <= T/T0 <= 1.5 (the whole range)");
}

TEST(Sweep, MonteCarloIsTheSameWithOneOrTwoThreadsAndShardedPlusMerged) {
  const Config base = load_config(std::string(PIEZO_SOURCE_DIR) + "/configs/default.json");
  const sweep::Plan plan = sweep::montecarlo_plan(
      base, {"m=normal(0.8kg,5%)", "k=uniform(80N/um,100N/um)", "T=lognormal(27N/V,3%)"}, 400, 7);
  sweep::Options one, two;
  one.threads = 1;
  two.threads = 2;
  const auto a = sweep::run(plan, base, one), b = sweep::run(plan, base, two);
  const std::string ca = piezo::io::sweep_rows_csv(plan, a.rows, false), cb = piezo::io::sweep_rows_csv(plan, b.rows, false);
  EXPECT_EQ(ca, cb);
  // The draws follow the distributions: the mean of 400 normal masses is within 4 standard errors.
  double sum = 0;
  for (const auto& r : a.rows) sum += r.variant.values[0];
  EXPECT_NEAR(sum / 400, 0.8, 4 * 0.04 / std::sqrt(400.0));
  for (const auto& r : a.rows) {
    EXPECT_GE(r.variant.values[1], 80e6);
    EXPECT_LT(r.variant.values[1], 100e6);
  }
  // Three shards written and merged give the bytes of the unsharded run.
  namespace fs = std::filesystem;
  const fs::path tmp = fs::path(::testing::TempDir()) / "sweep_shards";
  fs::remove_all(tmp);
  piezo::io::write_sweep((tmp / "whole").string(), plan, base, a, false, "");
  std::vector<std::string> dirs;
  for (int i = 1; i <= 3; ++i) {
    sweep::Options o;
    std::tie(o.first, o.last) = sweep::shard_rows(fmt::format("{}/3", i), plan.size());
    const auto part = sweep::run(plan, base, o);
    dirs.push_back((tmp / fmt::format("s{}", i)).string());
    piezo::io::write_sweep(dirs.back(), plan, base, part, false, fmt::format("{}/3", i));
  }
  piezo::io::merge_sweep_shards({dirs[2], dirs[0], dirs[1]}, (tmp / "merged").string());
  for (const char* f : {"results.csv", "results.json", "summary.txt", "run.json"})
    EXPECT_EQ(slurp(tmp / "whole" / f), slurp(tmp / "merged" / f)) << f;
  // A missing shard and a shard of another run are refused.
  EXPECT_NE(error_of([&] { piezo::io::merge_sweep_shards({dirs[0], dirs[2]}, (tmp / "m2").string()); }).find("missing"),
            std::string::npos);
  const sweep::Plan other = sweep::montecarlo_plan(base, {"m=normal(0.8kg,5%)"}, 400, 8);
  piezo::io::write_sweep((tmp / "other").string(), other, base, sweep::run(other, base, {}), false, "");
  EXPECT_NE(error_of([&] { piezo::io::merge_sweep_shards({dirs[0], (tmp / "other").string()}, (tmp / "m3").string()); })
                .find("shard of another run"),
            std::string::npos);
}

TEST(Sweep, ShardsCoverTheRowsExactlyOnce) {
  for (std::size_t total : {0u, 1u, 7u, 60u, 1001u})
    for (int n : {1, 2, 3, 8}) {
      std::size_t at = 0;
      for (int i = 1; i <= n; ++i) {
        const auto [lo, hi] = sweep::shard_rows(fmt::format("{}/{}", i, n), total);
        EXPECT_EQ(lo, at);
        at = hi;
      }
      EXPECT_EQ(at, total);
    }
  for (const char* bad : {"0/3", "4/3", "3", "a/b", "1/0", "-1/2"})
    EXPECT_EQ(error_of([&] { sweep::shard_rows(bad, 10); }).rfind("shard '", 0), 0u) << bad;  // the value, not the flag
}

TEST(Sweep, BadSpecsAreRefusedBeforeAnyWork) {
  const Config base = load_config(std::string(PIEZO_SOURCE_DIR) + "/configs/default.json");
  EXPECT_NE(error_of([&] { sweep::grid_plan(base, {"mass=0.4kg:1.2kg:9"}); }).find("did you mean 'actuator.m'"),
            std::string::npos);
  EXPECT_NE(error_of([&] { sweep::grid_plan(base, {"m=40%:1.2kg:9"}); }).find("both bounds"), std::string::npos);
  EXPECT_NE(error_of([&] { sweep::grid_plan(base, {"m=0.4N:1.2kg:9"}); }).find("expected a mass"), std::string::npos);
  EXPECT_NE(error_of([&] { sweep::grid_plan(base, {"m=0.4kg:1.2kg:0"}); }).find("steps"), std::string::npos);
  EXPECT_NE(error_of([&] { sweep::montecarlo_plan(base, {"m=gauss(0.8kg,5%)"}, 10, 1); }).find("unknown distribution"),
            std::string::npos);
  EXPECT_NE(error_of([&] { sweep::montecarlo_plan(base, {"m=normal(0.8kg)"}, 10, 1); }).find("two arguments"),
            std::string::npos);
  // A range that makes m non-positive is refused by the schema's bound, before running.
  const auto p = sweep::sensitivity_plan(base, {"m", "k"}, "0%:150%", 4);
  EXPECT_NE(error_of([&] { sweep::check_plan(p, base); }).find("actuator.m: expected > 0 g"), std::string::npos);
  const auto q = sweep::montecarlo_plan(base, {"m=normal(0.8kg,30%)"}, 10, 1);
  EXPECT_NE(error_of([&] { sweep::check_plan(q, base); }).find("within 6 sigma"), std::string::npos);
}

TEST(Sweep, LaterBranchLengthensTheDischarge) {
  // Ch. 7.3.2, Fig. 7.9 (ch7-branch-on.json: 50 uF at 150 V, a 100 us tail, one 1 Ohm branch).
  // Until the branch closes only the amplifier discharges (at most 25 A, 0.5 V/us, while the tail
  // asks for 150 V / 100 us); closing it later leaves more charge for the slow path, so
  //  - t_discharge grows with the delay, but by no more than the delay itself (a later switch
  //    finds Vc no higher than an earlier one did, and the tail target lower);
  //  - the branch current peak (~ Vc(delay) / 1 Ohm) and the branch energy fall;
  //  - the amplifier's sink current reaches its limit for the longer delays.
  // The smallest step in t_discharge is ~0.44 us per 5 us of delay; 0.1 us is far above what the
  // crossing is known to: linear interpolation between 0.5 us samples of a curve with time
  // constant ~50 us errs by ~h^2/(8 tau) ~ 1 ns, CVODE's rtol by less.
  const Config base = load_config(kDiss + "ch7-branch-on.json");
  const sweep::Plan plan = sweep::grid_plan(base, {"chain.branches[0].delay=5us:40us:8"});
  EXPECT_NO_THROW(sweep::check_plan(plan, base));
  EXPECT_TRUE(plan.branches);
  sweep::Options opt;
  opt.cosim = true;
  const auto res = sweep::run(plan, base, opt);
  ASSERT_EQ(res.rows.size(), 8u);
  for (std::size_t i = 0; i < res.rows.size(); ++i) {
    const auto& r = res.rows[i];
    ASSERT_TRUE(r.error.empty()) << r.error;
    ASSERT_EQ(r.cosim_status, "ok");
    EXPECT_NEAR(r.variant.values[0], 5e-6 * static_cast<double>(i + 1), 1e-15);
    EXPECT_TRUE(std::isfinite(r.cosim_t_discharge_s) && std::isfinite(r.cosim_energy_branch_j));
    EXPECT_GT(r.cosim_i_branch_peak_a, 0.0);
    EXPECT_LE(r.cosim_i_branch_peak_a, 150.0 / 1.0 + 1e-6);  // never more than V0 / R_1
    EXPECT_GE(r.cosim_i_amp_peak_a, -25.0 - 1e-6);             // within the sink limit
    if (i == 0) continue;
    const auto& p = res.rows[i - 1];
    const double step = r.variant.values[0] - p.variant.values[0];
    EXPECT_GT(r.cosim_t_discharge_s - p.cosim_t_discharge_s, 0.1e-6) << i;
    EXPECT_LT(r.cosim_t_discharge_s - p.cosim_t_discharge_s, step) << i;
    EXPECT_LT(r.cosim_i_branch_peak_a, p.cosim_i_branch_peak_a) << i;
    EXPECT_LT(r.cosim_energy_branch_j, p.cosim_energy_branch_j) << i;
    EXPECT_LE(r.cosim_i_amp_peak_a, p.cosim_i_amp_peak_a + 1e-9) << i;  // the amplifier sinks more
  }
  EXPECT_NEAR(res.rows.back().cosim_i_amp_peak_a, -25.0, 1e-6);

  // The fields are appended after the existing columns, in the CSV and the JSON, and survive a
  // shard + merge (the merge reads them back from results.csv).
  const auto cols = piezo::io::sweep_columns(plan, true);
  const std::vector<std::string> tail(cols.end() - 5, cols.end());
  EXPECT_EQ(tail, (std::vector<std::string>{"error", "cosim_i_amp_peak_a", "cosim_i_branch_peak_a",
                                            "cosim_energy_branch_j", "cosim_t_discharge_s"}));
  namespace fs = std::filesystem;
  const fs::path tmp = fs::path(::testing::TempDir()) / "sweep_branch";
  fs::remove_all(tmp);
  piezo::io::write_sweep((tmp / "whole").string(), plan, base, res, true, "");
  std::vector<std::string> dirs;
  for (int i = 1; i <= 2; ++i) {
    sweep::Options o = opt;
    std::tie(o.first, o.last) = sweep::shard_rows(fmt::format("{}/2", i), plan.size());
    dirs.push_back((tmp / fmt::format("s{}", i)).string());
    piezo::io::write_sweep(dirs.back(), plan, base, sweep::run(plan, base, o), true, fmt::format("{}/2", i));
  }
  piezo::io::merge_sweep_shards(dirs, (tmp / "merged").string());
  for (const char* f : {"results.csv", "results.json", "run.json"})
    EXPECT_EQ(slurp(tmp / "whole" / f), slurp(tmp / "merged" / f)) << f;
  const auto j = nlohmann::json::parse(slurp(tmp / "whole" / "results.json"));
  EXPECT_DOUBLE_EQ(j["rows"][2]["cosim"]["t_discharge_s"].get<double>(), res.rows[2].cosim_t_discharge_s);
  EXPECT_DOUBLE_EQ(j["rows"][2]["cosim"]["i_branch_peak_a"].get<double>(), res.rows[2].cosim_i_branch_peak_a);
  std::string header;
  for (const auto& c : cols) header += (header.empty() ? "" : ",") + c;
  const std::string csv = slurp(tmp / "whole" / "results.csv");
  EXPECT_EQ(csv.substr(0, csv.find('\n')), header);

  // Without branches the columns are what they were (error last).
  const Config plain = load_config(std::string(PIEZO_SOURCE_DIR) + "/configs/default.json");
  const auto pc = piezo::io::sweep_columns(sweep::grid_plan(plain, {"m=0.4kg:1.2kg:3"}), true);
  EXPECT_EQ(pc.back(), "error");
  EXPECT_EQ(std::find(pc.begin(), pc.end(), "cosim_t_discharge_s"), pc.end());
}

TEST(Sweep, ChapterSevenValuesOutOfRangeAreRefusedBeforeAnyWork) {
  const Config base = load_config(kDiss + "ch7-branch-on.json");
  auto plan_error = [&](const std::vector<std::string>& ranges) {
    return error_of([&] { sweep::check_plan(sweep::grid_plan(base, ranges), base); });
  };
  // A delay beyond t_end (2.5 ms): only the whole config can tell.
  EXPECT_EQ(plan_error({"chain.branches[0].delay=5us:5ms:3"}),
            "the grid of chain.branches[0].delay reaches 5 ms: chain.branches[0].delay: 5 ms is not within the "
            "simulation (t_end 2.5 ms)");
  EXPECT_NE(plan_error({"simulation.t_end=10us:2.5ms:2"}).find("chain.branches[0].delay: 15 us is not within"),
            std::string::npos);
  EXPECT_NE(plan_error({"chain.branches[0].delay=5us:600us:3"}).find("600 us after RELEASE (at 2 ms at the earliest)"),
            std::string::npos);
  EXPECT_NE(plan_error({"chain.branches[0].resistance=0Ohm:2Ohm:3"}).find("expected > 0 Ohm, got 0 Ohm"),
            std::string::npos);
  EXPECT_NE(plan_error({"chain.amplifier.chop_fraction=0.5:1.5:3"}).find("chop_fraction: expected <= 1"),
            std::string::npos);
  EXPECT_NE(plan_error({"chain.amplifier.i_sink_max=-5A:25A:3"}).find("i_sink_max: expected >= 0 A"), std::string::npos);
  EXPECT_NE(plan_error({"chain.branches[1].delay=5us:40us:3"}).find("the chain has 1 discharge branch(es)"),
            std::string::npos);
  // Each value alone is fine, together they are not: the row says why, the others run.
  sweep::Plan both = sweep::grid_plan(base, {"chain.branches[0].delay=15us:400us:2", "simulation.t_end=0.3ms:2.5ms:2"});
  EXPECT_NO_THROW(sweep::check_plan(both, base));
  const auto res = sweep::run(both, base, {});
  ASSERT_EQ(res.rows.size(), 4u);
  int refused = 0;
  for (const auto& r : res.rows)
    if (!r.error.empty()) {
      ++refused;
      EXPECT_EQ(r.error, "chain.branches[0].delay: 400 us is not within the simulation (t_end 300 us)");
    }
  EXPECT_EQ(refused, 1);
}
}  // namespace sweep_cases
