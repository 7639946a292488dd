// Code in the loop (docs/isr.md): the emitted ISR compiled, loaded and run inside the
// co-simulation against the library controller; its failure modes; the Q31 variant.
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <sys/stat.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include "test_support.hpp"

#include "codegen/compare.hpp"
#include "codegen/isr_code.hpp"
#include "io/config_loader.hpp"
#include "sim/compiled_controller.hpp"

namespace codegen_cases {  // one namespace per file: the unity build of the test program joins files

namespace fs = std::filesystem;
using piezo::codegen::CFormat;

namespace {
std::string cfg(const std::string& name) { return std::string(PIEZO_SOURCE_DIR) + "/configs/" + name; }

std::string fresh_dir(const std::string& name) {
  const fs::path d = fs::path(::testing::TempDir()) / ("codegen_test_" + std::to_string(::getpid()) + "_" + name);
  fs::remove_all(d);
  fs::create_directories(d);
  ::chmod(d.c_str(), 0700);
  return d.string();
}

// Removes this process's scratch folders at the end.
class Cleanup : public ::testing::Environment {
 public:
  void TearDown() override {
    std::error_code ec;
    const std::string prefix = "codegen_test_" + std::to_string(::getpid()) + "_";
    for (const auto& e : fs::directory_iterator(::testing::TempDir(), ec))
      if (e.path().filename().string().rfind(prefix, 0) == 0) fs::remove_all(e.path(), ec);
  }
};
const auto* const kCleanup = ::testing::AddGlobalTestEnvironment(new Cleanup);

piezo::sim::CompileOptions options() {
  piezo::sim::CompileOptions o;
  o.compiler = PIEZO_C_COMPILER;
  static const std::string cache = fresh_dir("cache");
  o.cache_dir = cache;
  return o;
}

std::string emit(const piezo::Config& c, CFormat f, const std::string& name) {
  const std::string dir = fresh_dir(name);
  for (const auto& file : piezo::codegen::isr_code(c.scenario.controller, c.scenario.chain, f))
    std::ofstream(fs::path(dir) / file.name) << file.text;
  return dir;
}

std::string read(const std::string& p) {
  std::ifstream in(p);
  return std::string((std::istreambuf_iterator<char>(in)), {});
}
void write(const std::string& p, const std::string& s) { std::ofstream(p) << s; }

// The text without its /* */ comments.
std::string code_only(const std::string& s) {
  std::string out;
  for (std::size_t i = 0; i < s.size();) {
    if (s.compare(i, 2, "/*") == 0) {
      const auto end = s.find("*/", i + 2);
      i = end == std::string::npos ? s.size() : end + 2;
    } else {
      out += s[i++];
    }
  }
  return out;
}

piezo::codegen::Comparison compare_dir(const piezo::Config& c, const std::string& dir, double tol = 1e-4) {
  piezo::sim::CompiledController cc(dir, c.scenario.chain, options());
  return piezo::codegen::compare(c.scenario, c.sim, cc, tol);
}

void expect_metrics_within(const piezo::codegen::Comparison& r, double rel) {
  ASSERT_EQ(r.library.metrics.size(), r.c.metrics.size());
  for (std::size_t k = 0; k < r.library.metrics.size(); ++k) {
    const auto& a = r.library.metrics[k];
    const auto& b = r.c.metrics[k];
    EXPECT_LE(piezo::codegen::relative_difference(a.t_sw, b.t_sw), rel) << "move " << k;
    EXPECT_LE(piezo::codegen::relative_difference(a.rise, b.rise), rel) << "move " << k;
    // Overshoot and undershoot: 0.5 % of the value, or 0.01 percentage points when they are near 0
    // (the slow 10 ms charge move: 0.44 % overshoot).
    EXPECT_LE(std::fabs(a.overshoot_pct - b.overshoot_pct), std::max(rel * std::fabs(a.overshoot_pct), 0.01)) << "move " << k;
    EXPECT_LE(std::fabs(a.undershoot_pct - b.undershoot_pct), std::max(rel * std::fabs(a.undershoot_pct), 0.01))
        << "move " << k;
  }
}
}  // namespace

// Item 1: float32 C against the double-precision library over the whole ch. 5 case-2 run.
TEST(CodeInLoop, FloatIsrAgreesWithTheLibraryOnCase2) {
  const auto c = piezo::io::load_config(cfg("dissertation/ch5-case2-notch.json"));
  const auto r = compare_dir(c, emit(c, CFormat::float32, "case2"));
  std::printf("case 2 float: %s", piezo::codegen::comparison_text(r).c_str());
  ASSERT_EQ(r.c.status, piezo::sim::Status::ok) << r.c.message;
  EXPECT_FALSE(r.differ) << r.reason;
  // 1e-4 of the stroke plus two ADC codes (2 x 18.9 nm): the ADC's dead band (see compare.hpp).
  EXPECT_NEAR(r.adc_code_x, 3.3 / 65535 * 3 / 8000, 1e-11);
  EXPECT_LT(r.max_dx, 1e-4 * r.stroke + 2 * r.adc_code_x);
  EXPECT_GT(r.samples, 1900);
  EXPECT_LT(r.dac_differ, r.samples / 4);
  expect_metrics_within(r, 0.005);
}

TEST(CodeInLoop, FloatIsrAgreesWithin1e5WithIdealConverters) {
  const auto c = piezo::io::load_config(cfg("dissertation/ch5-case2-notch.json"), {"chain.adc.bits=0", "chain.dac.bits=0"});
  const auto r = compare_dir(c, emit(c, CFormat::float32, "case2_ideal"));
  std::printf("case 2 ideal float: %s", piezo::codegen::comparison_text(r).c_str());
  ASSERT_EQ(r.c.status, piezo::sim::Status::ok) << r.c.message;
  EXPECT_LT(r.max_dx, 1e-5 * r.stroke);
  expect_metrics_within(r, 0.005);
}

// Item 2: a flipped coefficient sign and an ADC scaling wrong by 2x are caught.
TEST(CodeInLoop, FlippedCoefficientSignDiffers) {
  const auto c = piezo::io::load_config(cfg("dissertation/ch5-case2-notch.json"));
  const std::string dir = emit(c, CFormat::float32, "flip");
  const std::string p = dir + "/piezo_ctrl.c";
  std::string s = read(p);
  const auto at = s.find("  y = ", s.find("/* section 1"));
  ASSERT_NE(at, std::string::npos);
  s.insert(at + 6, "-");  // y = -b0 * w + s0 in the notch section
  write(p, s);
  const auto r = compare_dir(c, dir);
  std::printf("sign flipped: %s", piezo::codegen::comparison_text(r).c_str());
  EXPECT_TRUE(r.differ);
  EXPECT_GT(r.max_dx, 10 * r.allowed_dx);
  EXPECT_NE(piezo::codegen::comparison_text(r).find("differ"), std::string::npos);
}

TEST(CodeInLoop, AdcScalingWrongByTwoDiffers) {
  const auto c = piezo::io::load_config(cfg("dissertation/ch5-case2-notch.json"));
  const std::string dir = emit(c, CFormat::float32, "adc2");
  const std::string p = dir + "/piezo_isr.c";
  std::string s = read(p);
  const std::string key = "#define PIEZO_ISR_ADC_XPC ";
  const auto at = s.find(key);
  ASSERT_NE(at, std::string::npos);
  s.insert(at + key.size(), "2.0f * ");
  write(p, s);
  const auto r = compare_dir(c, dir);
  std::printf("ADC x2: %s", piezo::codegen::comparison_text(r).c_str());
  EXPECT_TRUE(r.differ);
  EXPECT_GT(r.max_dx, 1e-2 * r.stroke);
}

// Item 3: the ch. 6 hardware chain (inverted probe with offset, divider 0.336, 0-3.3 V ADC and DAC).
TEST(CodeInLoop, Chapter6HardwareScenarioComparesClean) {
  const auto c = piezo::io::load_config(cfg("dissertation/ch6-tail140us-notch.json"));
  const auto r = compare_dir(c, emit(c, CFormat::float32, "ch6"));
  std::printf("ch6 float: %s", piezo::codegen::comparison_text(r).c_str());
  EXPECT_FALSE(r.differ) << r.reason;
  EXPECT_LT(r.max_dx, r.allowed_dx);
  // The switching move's times within 1 % (measured: t_sw 0.59 %, rise 0.43 %).
  EXPECT_LT(piezo::codegen::relative_difference(r.library.metrics.at(1).t_sw, r.c.metrics.at(1).t_sw), 0.01);
  EXPECT_LT(piezo::codegen::relative_difference(r.library.metrics.at(1).rise, r.c.metrics.at(1).rise), 0.01);
}

// Item 4: Q31 in the loop; the cost of the quantisation on t_sw and undershoot.
TEST(CodeInLoop, Q31IsrRunsInTheLoop) {
  const auto c = piezo::io::load_config(cfg("dissertation/ch5-case2-notch.json"));
  const auto r = compare_dir(c, emit(c, CFormat::q31, "q31"));
  std::printf("case 2 q31: %s", piezo::codegen::comparison_text(r).c_str());
  ASSERT_EQ(r.c.status, piezo::sim::Status::ok) << r.c.message;
  EXPECT_FALSE(r.differ) << r.reason;
  const auto& a = r.library.metrics.at(1);
  const auto& b = r.c.metrics.at(1);
  EXPECT_LT(piezo::codegen::relative_difference(a.t_sw, b.t_sw), 0.005);
  EXPECT_LT(std::fabs(a.undershoot_pct - b.undershoot_pct), 0.1);
}

TEST(CodeInLoop, Q31RefusesIdealConverters) {
  const auto c = piezo::io::load_config(cfg("dissertation/ch5-case2-notch.json"), {"chain.adc.bits=0"});
  EXPECT_NE(error_of([&] { piezo::codegen::isr_code(c.scenario.controller, c.scenario.chain, CFormat::q31); })
                .find("quantised converters"),
            std::string::npos);
}

// The ISR is strict C99 without double, heap or libm, in both formats and for every shipped
// controller structure (feedback with sections, saturation with anti-windup, feed-forward).
TEST(CodeInLoop, EmittedIsrIsStrictC99) {
  for (const char* name : {"dissertation/ch5-case2-notch.json", "dissertation/ch5-case2-lag.json",
                           "dissertation/ch5-case2-open.json", "dissertation/ch6-tail140us-pi.json"})
    for (CFormat f : {CFormat::float32, CFormat::q31}) {
      const auto c = piezo::io::load_config(cfg(name));
      const std::string dir = emit(c, f, "strict");
      for (const auto& e : fs::directory_iterator(dir)) {
        const std::string text = code_only(read(e.path().string()));
        EXPECT_EQ(text.find("double"), std::string::npos) << name << " " << e.path();
        EXPECT_EQ(text.find("malloc"), std::string::npos) << name;
        EXPECT_EQ(text.find("math.h"), std::string::npos) << name;
        if (e.path().extension() != ".c") continue;
        const std::string cmd = std::string(PIEZO_C_COMPILER) + " -std=c99 -Wall -Wextra -Werror -pedantic -c -o " +
                                dir + "/x.o " + e.path().string() + " 2>&1";
        FILE* p = popen(cmd.c_str(), "r");
        std::string out;
        char buf[512];
        while (std::fgets(buf, sizeof buf, p)) out += buf;
        EXPECT_EQ(pclose(p), 0) << name << " " << piezo::codegen::format_name(f) << ": " << out;
      }
    }
}

// Item 5: each failure is one line (the apps add the exit code).
TEST(CodeInLoop, FailuresAreOneLine) {
  const auto c = piezo::io::load_config(cfg("dissertation/ch5-case2-notch.json"));
  const std::string dir = emit(c, CFormat::float32, "fail");
  auto one_line = [](const std::string& m) { return !m.empty() && m.find('\n') == std::string::npos; };
  auto o = options();
  o.compiler = "/nonexistent";
  std::string m = error_of([&] { piezo::sim::CompiledController cc(dir, c.scenario.chain, o); });
  EXPECT_TRUE(one_line(m)) << m;
  EXPECT_NE(m.find("no C compiler"), std::string::npos) << m;

  const std::string bad = emit(c, CFormat::float32, "syntax");
  write(bad + "/piezo_isr.c", read(bad + "/piezo_isr.c") + "\nthis is not C;\n");
  m = error_of([&] { piezo::sim::CompiledController cc(bad, c.scenario.chain, options()); });
  EXPECT_TRUE(one_line(m)) << m;
  EXPECT_NE(m.find("compile error"), std::string::npos) << m;

  const std::string nosym = emit(c, CFormat::float32, "nosym");
  fs::remove(nosym + "/piezo_isr.c");
  m = error_of([&] { piezo::sim::CompiledController cc(nosym, c.scenario.chain, options()); });
  EXPECT_TRUE(one_line(m)) << m;
  EXPECT_NE(m.find("missing symbol piezo_isr_describe"), std::string::npos) << m;

  // A compiler that hangs is killed at the time limit (with the processes it started).
  const std::string slow = fresh_dir("slow_cc") + "/cc";
  write(slow, "#!/bin/sh\ncase \"$1\" in --version) echo slow-cc 1.0;; *) sleep 30;; esac\n");
  ::chmod(slow.c_str(), 0755);
  o = options();
  o.compiler = slow;
  o.time_limit_s = 0.5;
  const auto t0 = std::chrono::steady_clock::now();
  m = error_of([&] { piezo::sim::CompiledController cc(dir, c.scenario.chain, o); });
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), 5.0);
  EXPECT_TRUE(one_line(m)) << m;
  EXPECT_NE(m.find("did not finish within 0.5 s"), std::string::npos) << m;

  // Code generated for another converter is refused before it runs.
  const auto c16 = piezo::io::load_config(cfg("dissertation/ch5-case2-notch.json"), {"chain.dac.bits=16"});
  m = error_of([&] { piezo::sim::CompiledController cc(dir, c16.scenario.chain, options()); });
  EXPECT_NE(m.find("12-bit DAC"), std::string::npos) << m;
}

TEST(CodeInLoop, SharedObjectIsCachedInAPrivateFolder) {
  const auto c = piezo::io::load_config(cfg("dissertation/ch5-case2-notch.json"));
  const std::string dir = emit(c, CFormat::float32, "cache_use");
  auto o = options();
  o.cache_dir = fresh_dir("cache_private");
  std::string hash;
  {
    piezo::sim::CompiledController a(dir, c.scenario.chain, o);
    EXPECT_FALSE(a.info().cache_hit);
    hash = a.info().source_hash;
    EXPECT_EQ(hash.size(), 16u);
    EXPECT_FALSE(a.info().compiler_version.empty());
  }
  piezo::sim::CompiledController b(dir, c.scenario.chain, o);
  EXPECT_TRUE(b.info().cache_hit);
  EXPECT_EQ(b.info().source_hash, hash);
  write(dir + "/piezo_isr.c", read(dir + "/piezo_isr.c") + "\n/* edited */\n");
  piezo::sim::CompiledController d(dir, c.scenario.chain, o);
  EXPECT_FALSE(d.info().cache_hit);
  EXPECT_NE(d.info().source_hash, hash);
  ::chmod(o.cache_dir.c_str(), 0777);
  EXPECT_NE(error_of([&] { piezo::sim::CompiledController e(dir, c.scenario.chain, o); }).find("writable by others"),
            std::string::npos);
  ::chmod(o.cache_dir.c_str(), 0700);
}

// The digital loop runs the interface: the library controller through it is the old loop.
TEST(CodeInLoop, LibraryControllerThroughTheInterfaceIsTheDefaultRun) {
  const auto c = piezo::io::load_config(cfg("dissertation/ch5-case2-notch.json"),
                                        {"simulation.integrator=exact", "controller.delay_samples=1",
                                         "controller.computation_delay=7.74us"});
  const auto a = run_config(c);
  piezo::sim::LibraryController lib(c.scenario.controller, c.scenario.chain);
  piezo::sim::SimResult b;
  piezo::sim::simulate(c.scenario, c.sim, lib, b);
  ASSERT_EQ(a.trace.size(), b.trace.size());
  for (std::size_t i = 0; i < a.trace.size(); ++i) ASSERT_EQ(a.trace.x[i], b.trace.x[i]) << i;
}

// computation_delay and delay_samples apply to the compiled controller as to the library one.
TEST(CodeInLoop, DelaysApplyToTheCompiledController) {
  const auto c = piezo::io::load_config(cfg("dissertation/ch5-case2-notch.json"),
                                        {"controller.delay_samples=1", "controller.computation_delay=7.74us"});
  const auto r = compare_dir(c, emit(c, CFormat::float32, "delays"));
  EXPECT_FALSE(r.differ) << r.reason;
  const auto plain = piezo::io::load_config(cfg("dissertation/ch5-case2-notch.json"));
  const auto base = run_config(plain);
  EXPECT_GT(std::fabs(r.c.metrics.at(1).t_sw - base.metrics.at(1).t_sw), 1e-6);  // the delays took effect
}

// Why the quantised comparison allows two ADC codes: the double-precision library against itself
// with the gain changed by 1 part in 1e6 ends more than 1e-4 of the stroke apart (one DAC code
// flips, and the loop settles elsewhere inside the ADC's dead band, 18.9 nm of x per code on
// this chain), while 1 part in 1e7 flips no code at all.
TEST(CodeInLoop, QuantisedLoopSettlesAnywhereInTheAdcDeadBand) {
  const auto c = piezo::io::load_config(cfg("dissertation/ch5-case2-notch.json"));
  const auto& k = c.scenario.controller;
  auto run = [&](double eps) {
    piezo::control::Controller p(k.gain() * (1.0 + eps), k.sections(), k.sample_time(), k.structure(), k.saturation(),
                                 k.delay_samples());
    piezo::sim::LibraryController lib(p, c.scenario.chain);
    const auto r = piezo::codegen::compare(c.scenario, c.sim, lib, 1e-4);
    std::printf("double vs double, gain x (1 + %g): %s", eps, piezo::codegen::comparison_text(r).c_str());
    return r;
  };
  const auto a = run(1e-7);
  EXPECT_EQ(a.dac_differ, 0);
  EXPECT_EQ(a.max_dx, 0.0);
  const auto b = run(1e-6);
  EXPECT_GT(b.dac_differ, 0);
  EXPECT_GT(b.max_dx, 1e-4 * b.stroke);
  EXPECT_FALSE(b.differ) << b.reason;
}
}  // namespace codegen_cases
