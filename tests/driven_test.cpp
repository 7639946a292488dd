// Driven runs: a sampled voltage replayed through the plant. The replay of a closed simulation's
// own amplifier voltage, the closed form of eq. 5.2 under a terminal-voltage step, the start from
// equilibrium, outputs at requested times, the config path (reference.type "drive") and bad input.
#include <algorithm>
#include <cmath>
#include <fstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "test_support.hpp"

#include "io/config_loader.hpp"
#include "sim/simulator.hpp"

namespace driven_cases {  // one namespace per file: the unity build of the test program joins files

using piezo::io::load_config;
using piezo::sim::Drive;
using piezo::sim::DriveAt;
using piezo::sim::DriveHold;
using piezo::sim::IntegratorKind;
using piezo::sim::run_driven;

namespace {
std::string cfg(const std::string& name) { return std::string(PIEZO_SOURCE_DIR) + "/configs/" + name; }

// CVODE with tight tolerances (as the CVODE = exact test of sim_test): its global error is then
// far below the tolerances these tests assert.
piezo::sim::SimOptions options(IntegratorKind k) {
  piezo::sim::SimOptions o;
  o.integrator = k;
  o.rtol = 1e-10;
  o.atol = 1e-12;
  return o;
}
}  // namespace

TEST(Driven, ReplayingCase2OpenAmplifierVoltageReproducesItsRun) {
  // ch5-case2-open.json's own run (CVODE, full chain, open loop, release at 20 ms) up to 20.6 ms on a
  // 50 ns grid; its v_amp column replayed in front of R_damp (linear interpolation) must give the
  // same x and current to 1e-4 of the stroke and of the peak current. The grid is fine enough for
  // the interpolation: the amplifier's 0.53 us pole makes V_amp curved after each DAC step, and
  // the charge error of linear interpolation is ~ h^2/12 dV/tau, 0.3 mA at 50 ns.
  const auto sc_cf = load_config(cfg("dissertation/ch5-case2-open.json"),
                                {"simulation.output_dt=50ns", "simulation.t_end=20.6ms"});
  const auto& sc = sc_cf.scenario;
  const auto ref = run_config(sc_cf);
  ASSERT_EQ(ref.status, piezo::sim::Status::ok) << ref.message;
  ASSERT_EQ(ref.stats.current_limited, 0);  // the recorded current was not clipped
  const auto& tr = ref.trace;
  Drive d;
  d.t = tr.t;
  d.v = tr.v_amp;
  d.at = DriveAt::amplifier_output;
  const double stroke = sc.actuator.stroke;
  double i_peak = 0;
  for (double i : tr.i) i_peak = std::max(i_peak, std::fabs(i));
  ASSERT_GT(i_peak, 5.0);  // the 150 us release draws several amperes
  for (IntegratorKind k : {IntegratorKind::exact, IntegratorKind::cvode}) {
    const auto r = run_driven(sc, d, tr.t, options(k));
    ASSERT_EQ(r.status, piezo::sim::Status::ok) << r.message;
    double dx = 0, di = 0;
    for (std::size_t n = 0; n < tr.size(); ++n) {
      dx = std::max(dx, std::fabs(r.x[n] - tr.x[n]));
      di = std::max(di, std::fabs(r.current[n] - tr.i[n]));
    }
    EXPECT_LT(dx, 1e-4 * stroke) << (k == IntegratorKind::exact ? "exact" : "cvode");
    EXPECT_LT(di, 1e-4 * i_peak) << (k == IntegratorKind::exact ? "exact" : "cvode");
  }
}

TEST(Driven, TerminalVoltageStepIsTheClosedFormOfEq52) {
  // Vc = V imposed: m x'' + b x' + k x = T V. A held 100 V step at 0.1 ms gives
  // x = x_s (1 - e^{-z w t}(cos w_d t + z/sqrt(1-z^2) sin w_d t)), x_s = T V/k = 30 um, and
  // I = T v (C dV/dt = 0 between the samples of a held drive).
  const auto sc_cf = load_config(cfg("dissertation/ch5-case2-open.json"));
  const auto& sc = sc_cf.scenario;
  const auto& p = sc.actuator;
  Drive d;
  d.t = {0.0, 0.1e-3, 5e-3};
  d.v = {0.0, 100.0, 100.0};
  d.hold = DriveHold::zoh;
  d.at = DriveAt::terminals;
  std::vector<double> t;
  for (int n = 0; n <= 500; ++n) t.push_back(n * 10e-6);
  const double w = std::sqrt(p.k / p.m), z = p.b / (2 * std::sqrt(p.k * p.m)), wd = w * std::sqrt(1 - z * z);
  const double xs = p.T * 100.0 / p.k;
  for (IntegratorKind k : {IntegratorKind::exact, IntegratorKind::cvode}) {
    const auto r = run_driven(sc, d, t, options(k));
    ASSERT_EQ(r.status, piezo::sim::Status::ok) << r.message;
    const double tol = k == IntegratorKind::exact ? 1e-9 : 1e-5;
    for (std::size_t n = 0; n < t.size(); ++n) {
      const double s = t[n] - 0.1e-3;
      const double x = s < 0 ? 0.0 : xs * (1 - std::exp(-z * w * s) * (std::cos(wd * s) + z / std::sqrt(1 - z * z) * std::sin(wd * s)));
      const double v = s < 0 ? 0.0 : xs * std::exp(-z * w * s) * w / std::sqrt(1 - z * z) * std::sin(wd * s);
      ASSERT_NEAR(r.x[n], x, tol * xs) << t[n];
      ASSERT_NEAR(r.current[n], p.T * v, tol * p.T * xs * w) << t[n];
      ASSERT_NEAR(r.vc[n], s < 0 ? 0.0 : 100.0, 1e-12) << t[n];
    }
  }
}

TEST(Driven, StartsFromTheEquilibriumOfTheFirstValue) {
  // 150 V held from 1 ms: at rest at x = T V/k = 45 um, no current, the sensed position equal.
  const auto sc_cf = load_config(cfg("dissertation/ch5-case2-open.json"));
  const auto& sc = sc_cf.scenario;
  Drive d;
  d.t = {1e-3, 2e-3};
  d.v = {150.0, 150.0};
  const std::vector<double> t = {1e-3, 1.3e-3, 1.7e-3, 2e-3};
  for (IntegratorKind k : {IntegratorKind::exact, IntegratorKind::cvode}) {
    const auto r = run_driven(sc, d, t, options(k));
    for (std::size_t n = 0; n < t.size(); ++n) {
      EXPECT_NEAR(r.x[n], 45e-6, 1e-13);
      EXPECT_NEAR(r.x_sensed[n], 45e-6, 1e-13);
      EXPECT_NEAR(r.current[n], 0.0, 1e-6);
    }
  }
}

TEST(Driven, OutputsAtRequestedTimesDoNotChangeThePropagation) {
  // The same drive, outputs on its own 1 us grid and at irregular times in between: the exact path
  // gives the same state wherever both have a row (to 1e-9 of the stroke), and CVODE agrees with it.
  const auto sc_cf = load_config(cfg("default.json"));
  const auto& sc = sc_cf.scenario;
  Drive d;
  for (int n = 0; n <= 2000; ++n) {
    d.t.push_back(n * 1e-6);
    d.v.push_back(n < 200 ? 0.0 : 75.0 + 75.0 * std::sin(2 * M_PI * 2e3 * (n - 200) * 1e-6));
  }
  std::vector<double> irregular = {0.0, 3.3e-7, 150.5e-6, 400e-6, 777.77e-6, 1.2e-3, 1.99999e-3};
  std::vector<double> merged = d.t;
  merged.insert(merged.end(), irregular.begin(), irregular.end());
  std::sort(merged.begin(), merged.end());
  const auto a = run_driven(sc, d, d.t, options(IntegratorKind::exact));
  const auto b = run_driven(sc, d, merged, options(IntegratorKind::exact));
  const auto c = run_driven(sc, d, irregular, options(IntegratorKind::cvode));
  for (std::size_t n = 0, m = 0; n < merged.size(); ++n) {
    if (m < d.t.size() && merged[n] == d.t[m]) {
      EXPECT_NEAR(b.x[n], a.x[m], 1e-9 * sc.actuator.stroke) << merged[n];
      ++m;
    }
  }
  const auto e = run_driven(sc, d, irregular, options(IntegratorKind::exact));
  for (std::size_t n = 0; n < irregular.size(); ++n) EXPECT_NEAR(c.x[n], e.x[n], 1e-5 * sc.actuator.stroke) << irregular[n];
}

TEST(Driven, ConfigDriveRunsThroughSimulate) {
  // reference.type "drive": a CSV ramp 0 -> 150 V over 1 ms at the amplifier output, then held;
  // piezo-sim run's path. After 30 ms the load rests at T/k 150 V = 45 um; one move 0 -> 45 um.
  const std::string dir = ::testing::TempDir();
  { std::ofstream(dir + "/drive.csv") << "t,V\n0,0\n1e-3,150\n30e-3,150\n"; }
  const auto sc_cf = load_config(cfg("default.json"), {"reference={\"type\":\"drive\",\"file\":\"" + dir + "/drive.csv\"}",
                                                      "simulation.t_end=30ms", "simulation.output_dt=10us"});
  const auto& sc = sc_cf.scenario;
  ASSERT_TRUE(sc.drive.has_value());
  const auto r = run_config(sc_cf);
  ASSERT_EQ(r.status, piezo::sim::Status::ok) << r.message;
  EXPECT_NEAR(r.trace.x.back(), 45e-6, 1e-3 * 45e-6);  // ringing decays as e^{-344 t}: e^-10 at 29 ms
  EXPECT_NEAR(r.trace.v_amp[50], 75.0, 1e-9);  // 0.5 ms: half-way up the ramp
  ASSERT_EQ(r.metrics.size(), 1u);
  EXPECT_NEAR(r.metrics[0].x_end, 45e-6, 1e-15);
}

TEST(Driven, BadInputIsRefusedWithOneLine) {
  const auto sc_cf = load_config(cfg("default.json"));
  const auto& sc = sc_cf.scenario;
  Drive d;
  d.t = {0.0, 1e-3};
  d.v = {0.0, 1.0};
  const std::vector<double> back = {1e-4, 0.5e-4};
  EXPECT_THROW(run_driven(sc, d, back, options(IntegratorKind::exact)), std::invalid_argument);
  d.t = {0.0, 0.0};
  EXPECT_THROW(run_driven(sc, d, std::vector<double>{0.0}, options(IntegratorKind::exact)), std::invalid_argument);
  const std::string dir = ::testing::TempDir();
  { std::ofstream(dir + "/bad_drive.csv") << "t,V\n0,0\n1e-3,abc\n"; }
  try {
    load_config(cfg("default.json"), {"reference={\"type\":\"drive\",\"file\":\"" + dir + "/bad_drive.csv\"}"});
    FAIL() << "a bad drive row must be refused";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("row 3"), std::string::npos) << e.what();
  }
}

TEST(Driven, MovesAreTheStepsBetweenPlateaus) {
  // 0 -> 150 V over 1 ms, held, 150 -> 30 V over 150 us, held: two moves, levels T/k V = 0, 45, 9 um
  // (T/k = 0.3 um/V), starting where a plateau ends; a 1 % ripple on a plateau is not a move.
  Drive d;
  d.t = {0.0, 1e-3, 4e-3, 6e-3, 10e-3, 10.15e-3, 20e-3};
  d.v = {0.0, 150.0, 150.3, 149.8, 150.0, 30.0, 30.0};
  const auto m = piezo::sim::drive_moves(d, 0.3e-6, 0.0);
  ASSERT_EQ(m.size(), 2u);
  EXPECT_DOUBLE_EQ(m[0].t_start, 0.0);
  EXPECT_DOUBLE_EQ(m[0].t_ramp_end, 1e-3);
  EXPECT_NEAR(m[0].x_start, 0.0, 1e-15);
  EXPECT_NEAR(m[0].x_end, 0.3e-6 * (150.0 + 150.3 + 149.8 + 150.0) / 4, 1e-15);  // plateau mean
  EXPECT_DOUBLE_EQ(m[1].t_start, 10e-3);
  EXPECT_DOUBLE_EQ(m[1].t_ramp_end, 10.15e-3);
  EXPECT_NEAR(m[1].x_end, 9e-6, 1e-15);
}

TEST(Driven, TerminalCurrentIncludesTheChargingCurrent) {
  // At the terminals I = dq/dt = T v + C dV/dt (q = C Vc + T x): on a 0 -> 150 V ramp over 1 ms,
  // I - T v = C 150 V / 1 ms = 1.44 A, and 0 once the voltage is held.
  const std::string dir = ::testing::TempDir();
  { std::ofstream(dir + "/ramp.csv") << "t,V\n0,0\n1e-3,150\n3e-3,150\n"; }
  const auto sc_cf = load_config(cfg("default.json"),
                                {"reference={\"type\":\"drive\",\"file\":\"" + dir + "/ramp.csv\",\"at\":\"terminals\"}",
                                 "simulation.t_end=2ms", "simulation.output_dt=10us", "simulation.integrator=exact"});
  const auto& sc = sc_cf.scenario;
  const auto r = run_config(sc_cf);
  ASSERT_EQ(r.status, piezo::sim::Status::ok) << r.message;
  const double C = sc.actuator.C, T = sc.actuator.T;
  for (std::size_t n = 0; n < r.trace.size(); ++n) {
    const double t = r.trace.t[n];
    const double expect = t < 1e-3 - 1e-9 ? C * 150.0 / 1e-3 : 0.0;
    ASSERT_NEAR(r.trace.i[n] - T * r.trace.v[n], expect, 1e-12) << t;
    ASSERT_NEAR(r.trace.vc[n], t < 1e-3 ? 150.0 * t / 1e-3 : 150.0, 1e-9) << t;
  }
}
}  // namespace driven_cases
