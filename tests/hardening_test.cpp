// Bad input of every class the hardening issue lists: refused with one line naming the file and
// key, in bounded time and memory. Parsers are linear; ranges come from the schema.
#include <chrono>
#include <cmath>
#include <complex>
#include <filesystem>
#include <fstream>
#include <string>

#include <gtest/gtest.h>

#include "test_support.hpp"

#include "control/controller.hpp"
#include "io/config_loader.hpp"
#include "io/input_file.hpp"
#include "sim/simulator.hpp"
#include "units/quantity.hpp"

namespace hardening_cases {  // one namespace per file: the unity build of the test program joins files

namespace {
using namespace piezo;
const std::string kDefault = std::string(PIEZO_SOURCE_DIR) + "/configs/default.json";

std::string error_of(const std::string& path, const std::vector<std::string>& sets = {}) {
  try {
    io::load_config(path, sets);
  } catch (const std::exception& e) {
    return e.what();
  }
  return "";
}

std::string read(const std::string& p) {
  std::ifstream f(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(f), {}};
}

std::string write_temp(const std::string& name, const std::string& text) {
  const auto p = std::filesystem::path(::testing::TempDir()) / name;
  std::ofstream(p, std::ios::binary) << text;
  return p.string();
}

double seconds_of(const std::function<void()>& f) {
  const auto t0 = std::chrono::steady_clock::now();
  f();
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

std::string units_error(const std::string& text) {
  try {
    units::parse(text);
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "";
}

}  // namespace

// --- unit parser: linear, bounded, strict numbers
TEST(HardenUnits, NumberGrammarIsDecimalOnly) {
  double v = 0;
  EXPECT_EQ(units::scan_number("1.5e-3us", v), 6u);
  EXPECT_DOUBLE_EQ(v, 1.5e-3);
  EXPECT_EQ(units::scan_number("-.5", v), 3u);
  EXPECT_DOUBLE_EQ(v, -0.5);
  EXPECT_EQ(units::scan_number("1e", v), 1u);  // "e" without digits is not an exponent
  EXPECT_EQ(units::scan_number("0x10", v), 1u);
  EXPECT_EQ(units::scan_number("inf", v), 0u);
  EXPECT_EQ(units::scan_number("nan", v), 0u);
  EXPECT_EQ(units::scan_number(" 1", v), 0u);
  EXPECT_NE(units_error("0x10").find("unknown unit 'x10'"), std::string::npos);
  EXPECT_NE(units_error("1e999 s").find("not a finite number"), std::string::npos);
}

TEST(HardenUnits, RunsOfSymbolsKeepTheirMeaning) {
  // The split rule is unchanged: the whole token as one prefixed symbol first, else the shortest
  // leading symbol whose remainder parses.
  EXPECT_DOUBLE_EQ(units::parse_as("3ms", units::kind("time")), 3e-3);
  EXPECT_DOUBLE_EQ(units::parse_as("550Ns/m", units::kind("damping")), 550.0);
  EXPECT_DOUBLE_EQ(units::parse_as("2kNs/m", units::kind("damping")), 2e3);  // kN * s
  EXPECT_EQ(units::parse("1mNs").dim, units::parse("1m*N*s").dim);        // m * N * s
  const auto q = units::parse("1mmmm");  // m * m * mm = 1e-3 m^3
  EXPECT_DOUBLE_EQ(q.si, 1e-3);
  EXPECT_EQ(q.dim.exp[1], 3);
  EXPECT_DOUBLE_EQ(units::parse("2um^-2").si, 2e12);
  EXPECT_EQ(units::parse("2um^-2").dim.exp[1], -2);
}

TEST(HardenUnits, LongAndPathologicalTextIsRefusedFast) {
  // 40 x 'm' + 'q' took minutes with the backtracking splitter; a 200 k-character token
  // overflowed the stack.
  const std::string backtrack = "1" + std::string(40, 'm') + "q";
  const std::string long_text = "1" + std::string(200000, 'm');
  std::string e1, e2;
  const double t = seconds_of([&] {
    e1 = units_error(backtrack);
    e2 = units_error(long_text);
  });
  EXPECT_LT(t, 0.5);
  EXPECT_NE(e1.find("unknown unit"), std::string::npos) << e1;
  EXPECT_NE(e2.find("at most 128"), std::string::npos) << e2;
  // Within the length limit the splitter is linear: 127 characters of symbols parse at once.
  EXPECT_NO_THROW(units::parse("1" + std::string(126, 'm')));
}

TEST(HardenUnits, PowersAreBounded) {
  for (const char* t : {"1kg^2147483647", "1kg^99999999999", "1kg^-2147483648", "1kg^10", "1kg^", "1kg^+"})
    EXPECT_NE(units_error(t).find("unknown unit"), std::string::npos) << t;
  EXPECT_DOUBLE_EQ(units::parse("1km^9").si, 1e27);
  // A long value is echoed cut to 40 characters, not whole.
  try {
    units::parse_as(std::string(5000, '9') + "q", units::kind("mass"));
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_LT(std::string(e.what()).size(), 200u);
  }
}

// --- transfer functions
TEST(HardenTf, HugeExponentsAreRefusedNotCast) {
  const std::pair<const char*, const char*> bad[] = {{"(z^1e300)/(z^2-1)", "whole number"},
                                                     {"(z^2147483648)/(z^2-1)", "exponent above 64"},
                                                     {"(z^3)/(z^2-1)", "improper"}};
  for (const auto& [t, want] : bad) {
    try {
      control::parse_tf(t);
      ADD_FAILURE() << t;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(want), std::string::npos) << e.what();
    }
  }
  // A negative power is a delay: z^-1 / (z - 1) = 1 / (z (z - 1)), one second-order section.
  const auto p = control::parse_tf("(z^-1)/(z-1)");
  for (const std::complex<double> z : {std::complex<double>(2.0, 0.0), std::polar(1.0, 0.3)}) {
    const auto want = 1.0 / (z * (z - 1.0));
    EXPECT_LT(std::abs(sections_at(p, z) - want), 1e-14 * std::abs(want));
  }
}

TEST(HardenTf, ProperFunctionWithUnpairedFactorsIsRegrouped) {
  // (z-0.5)(z-0.6) / (z^2-1.5z+0.5): the numerators are grouped over the one quadratic.
  const auto p = control::parse_tf("(z-0.5)*(z-0.6)/(z^2-1.5z+0.5)");
  ASSERT_EQ(p.sections.size(), 1u);
  EXPECT_EQ(p.sections[0].order, 2);
  for (const std::complex<double> z : {std::complex<double>(2.0, 0.0), std::polar(1.0, 0.3), std::polar(0.9, 2.0)}) {
    const auto want = (z - 0.5) * (z - 0.6) / (z * z - 1.5 * z + 0.5);
    EXPECT_LT(std::abs(sections_at(p, z) - want), 1e-12 * std::abs(want));
  }
  // The printed pairing is kept when it is proper: two first-order sections.
  const auto q = control::parse_tf("0.034 (z+1)/(z-1) * (z-0.75)/(z-0.25)");
  ASSERT_EQ(q.sections.size(), 2u);
  EXPECT_DOUBLE_EQ(q.sections[1].a[1], -0.25);
  // Improper overall, or a quadratic numerator over two first-order denominators.
  EXPECT_THROW(control::parse_tf("(z-0.5)*(z-0.6)/(z-1)"), std::invalid_argument);
  EXPECT_THROW(control::parse_tf("(z^2-0.5)/((z-1))"), std::invalid_argument);
  try {
    control::parse_tf("(z^2-0.25)/(z-1)/(z-0.5)");
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("cannot be grouped"), std::string::npos) << e.what();
  }
}

TEST(HardenTf, FactorCountAndLengthAreBounded) {
  std::string many;
  for (int i = 0; i < 500; ++i) many += "(z-0.5)/(z-0.4)";
  std::string e;
  const double t = seconds_of([&] {
    try {
      control::parse_tf(many);
    } catch (const std::invalid_argument& x) {
      e = x.what();
    }
  });
  EXPECT_LT(t, 0.1);
  EXPECT_NE(e.find("at most 1024"), std::string::npos) << e;
  std::string seventeen;
  for (int i = 0; i < 17; ++i) seventeen += "(z-0.5)";
  EXPECT_THROW(control::parse_tf(seventeen + "/(z-1)"), std::invalid_argument);
  EXPECT_THROW(control::parse_tf("0x10 (z-1)/(z-0.5)"), std::invalid_argument);
}

// --- config: strict JSON, exact integer ranges, one line naming file and key
TEST(HardenConfig, NulByteAndDuplicateKeysAreErrors) {
  const std::string text = read(kDefault);
  const auto nul = write_temp("nul.json", text + std::string("\0{{{garbage", 11));
  const auto e = error_of(nul);
  EXPECT_NE(e.find("nul.json: invalid JSON: NUL byte at line"), std::string::npos) << e;
  const auto dup = write_temp("dup.json", R"({"actuator": {"m": 1, "m": 2}})");
  const auto d = error_of(dup);
  EXPECT_NE(d.find("dup.json: invalid JSON: key actuator.m appears twice"), std::string::npos) << d;
}

TEST(HardenConfig, DeepNestingIsRefusedBeforeItCostsMemory) {
  const auto p = write_temp("deep.json", "{\"a\": " + std::string(1 << 20, '['));
  const auto e = error_of(p);
  EXPECT_NE(e.find("deep.json: invalid JSON: nested deeper than 32 levels (at a[0][0]"), std::string::npos) << e;
  EXPECT_LT(e.size(), 200u);
}

TEST(HardenConfig, OverflowingNumberNamesLineAndKeyWithoutEchoingIt) {
  const auto p = write_temp("big.json", "{\"actuator\": {\n  \"load\": 1" + std::string(500, '0') + "\n}}");
  const auto e = error_of(p);
  EXPECT_NE(e.find("big.json: invalid JSON: number out of range"), std::string::npos) << e;
  EXPECT_NE(e.find("at line 2, column 11 (key actuator.load)"), std::string::npos) << e;
  EXPECT_NE(e.find("actuator.load"), std::string::npos) << e;
  EXPECT_LT(e.size(), 200u);
  const auto s = error_of(kDefault, {"actuator.load=1e999"});
  EXPECT_NE(s.find("actuator.load: override value: number out of range"), std::string::npos) << s;
}

TEST(HardenConfig, IntegersAreRangeCheckedExactly) {
  // 1e30, 2e30 and 2^64 gave the same trace (a saturating cast); now each is refused.
  for (const char* v : {"1e30", "2e30", "18446744073709551616"}) {
    const auto e = error_of(kDefault, {std::string("chain.sensor.seed=") + v});
    EXPECT_NE(e.find("chain.sensor.seed: expected an integer in [0, 9223372036854775807]"), std::string::npos)
        << v << ": " << e;
  }
  EXPECT_NE(error_of(kDefault, {"chain.sensor.seed=9223372036854775808"})
                .find("chain.sensor.seed: expected <= 9223372036854775807, got 9223372036854775808"),
            std::string::npos);
  EXPECT_NE(error_of(kDefault, {"chain.sensor.seed=-1"}).find("chain.sensor.seed: expected >= 0, got -1"), std::string::npos);
  EXPECT_NE(error_of(kDefault, {"chain.sensor.seed=1.5"}).find("chain.sensor.seed: expected integer"), std::string::npos);
  EXPECT_EQ(io::load_config(kDefault, {"chain.sensor.seed=9223372036854775807"}).scenario.chain.sensor.seed,
            9223372036854775807ull);
  EXPECT_EQ(io::load_config(kDefault, {"chain.sensor.seed=1e3"}).scenario.chain.sensor.seed, 1000u);
  const auto m = error_of(kDefault, {"simulation.max_steps=1e300"});
  EXPECT_NE(m.find("simulation.max_steps: expected an integer in [10, 10000000], got 1e+300"), std::string::npos) << m;
}

TEST(HardenConfig, SetPathsMustHaveNoEmptyKey) {
  for (const char* s : {"actuator.m.=1", "actuator..m=1", ".actuator=1"}) {
    const auto e = error_of(kDefault, {s});
    EXPECT_NE(e.find("override path has an empty key"), std::string::npos) << s << ": " << e;
  }
}

TEST(HardenConfig, WorkIsEstimatedBeforeTheRun) {
  // A 10-minute run at 1 us output: 6e8 rows are refused with the size they would need.
  std::string e;
  const double t = seconds_of([&] { e = error_of(kDefault, {"simulation.t_end=600s", "simulation.output_dt=1us"}); });
  EXPECT_LT(t, 1.0);
  EXPECT_NE(e.find("simulation.output_dt: 1 us over 600 s is 6e+08 rows x 17 columns x 8 bytes = 76 GiB of trace (limit 256 MiB)"),
            std::string::npos)
      << e;
  const auto f = error_of(kDefault, {"controller.sample_rate=1e8"});
  EXPECT_NE(f.find("controller.sample_rate: expected <= 1 MHz"), std::string::npos) << f;
  const auto g = error_of(kDefault, {"simulation.t_end=100s", "simulation.output_dt=1ms"});  // 5e6 samples at 50 kHz
  EXPECT_NE(g.find("5e+06 controller samples (limit 2e+06)"), std::string::npos) << g;
  const auto r = error_of(kDefault, {"analysis.root_locus.gain_min=1e-300"});
  EXPECT_NE(r.find("analysis.root_locus.gain_min: expected >= 1e-09"), std::string::npos) << r;
}

TEST(HardenConfig, PwlFilesAreCheckedAndNamedWithTheirKey) {
  const auto dev = error_of(kDefault, {"reference.type=pwl", "reference.file=/dev/zero"});
  EXPECT_NE(dev.find("reference.file: /dev/zero: not a regular file"), std::string::npos) << dev;
  const auto csv = write_temp("bad.csv", "t,x\n0,0\n1e-3,0x10\n");
  const auto bad = error_of(kDefault, {"reference.type=pwl", "reference.file=" + csv});
  EXPECT_NE(bad.find("default.json: reference.file: " + csv + ": row 3: expected two finite numbers"), std::string::npos)
      << bad;
  const auto force = error_of(kDefault, {"disturbance.force.type=pwl", "disturbance.force.file=" + csv});
  EXPECT_NE(force.find("disturbance.force.file: " + csv + ": row 3"), std::string::npos) << force;
  const auto nul = error_of(kDefault, {"reference.type=pwl", std::string("reference.file=\"") + csv + "\\u0000x\""});
  EXPECT_NE(nul.find("file name contains a NUL character"), std::string::npos) << nul;
}

TEST(HardenInput, NonRegularAndOversizedFilesAreRefusedBeforeReading) {
  EXPECT_THROW(io::read_input_file("/dev/zero", 1024), std::runtime_error);
  EXPECT_THROW(io::read_input_file(::testing::TempDir(), 1024), std::runtime_error);
  const auto p = write_temp("big.txt", std::string(2048, 'x'));
  try {
    io::read_input_file(p, 1024);
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("big.txt: file is"), std::string::npos) << e.what();
  }
  EXPECT_EQ(io::read_input_file(p, 2048).size(), 2048u);
  const auto e = error_of("/dev/zero");
  EXPECT_EQ(e, "/dev/zero: not a regular file");
}
}  // namespace hardening_cases
