// Actuator identification (ch. 3): a synthetic capture made with the library's own driven run,
// and the bad inputs a user can give. The shared captures are fitted in identify_shared_test.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>

#include <nlohmann/json.hpp>

#include "batch/random.hpp"
#include "config/parameters.hpp"
#include "identify/identify.hpp"
#include "io/config_loader.hpp"
#include "scope/readers.hpp"
#include "sim/simulator.hpp"
#include "identify_support.hpp"
#include "test_support.hpp"

namespace fs = std::filesystem;
using namespace piezo;

// A capture made with the library's own driven run (sensor bandwidth, noise, 8-bit-like
// quantisation of the displacement) from known values, without base vibration: recovered within
// 3 standard errors, and the displacement-only fit warns that C is poorly determined.
TEST(Identify, SyntheticCaptureRoundTrip) {
  Config truth_cfg = base_with_r1();
  const std::map<std::string, double> tv{{"C", 9.1e-6}, {"T", 25.5}, {"m", 0.62}, {"k", 84e6}, {"b", 700}};
  for (const auto& [n, v] : tv) config::set(truth_cfg, n, v);
  scope::Capture cap;
  cap.files = {"synthetic"};
  const double dt = 0.4e-6, tail = 200e-6;
  const std::size_t n = 12500;  // -0.5 ms .. 4.5 ms
  for (std::size_t k = 0; k < n; ++k) cap.time.push_back(-0.5e-3 + static_cast<double>(k) * dt);
  reference::Drive d;
  d.t = cap.time;
  for (double t : cap.time) d.v.push_back(t < 0 ? 150.0 : t < tail ? 150.0 * (1 - t / tail) : 0.0);
  sim::SimOptions so;
  so.integrator = sim::IntegratorKind::exact;
  const auto run = sim::run_driven(truth_cfg.scenario, d, cap.time, so);
  batch::Rng rng(7);
  scope::Channel v{"CH2", "CH2", "V", "synthetic", d.v}, x{"CH3", "CH3", "V", "synthetic", {}}, i{"CH4", "CH4", "A", "synthetic", {}};
  for (std::size_t k = 0; k < n; ++k) {
    x.values.push_back(std::round((8e3 * run.x_sensed[k] + 0.5e-3 * rng.normal()) / 2e-3) * 2e-3);
    i.values.push_back(run.current[k] + 0.05 * rng.normal());
  }
  cap.channels = {v, x, i};
  const auto m = identify::prepare(cap, {});
  auto opt = fit_options();
  opt.nuisance = identify::Nuisance::none;
  const auto r = identify::identify(base_with_r1(), {m}, opt);
  ASSERT_TRUE(r.summary.converged) << r.summary.message;
  for (const auto& [name, value] : tv) {
    const auto& p = param(r, name);
    EXPECT_LT(std::fabs(p.value - value), 3 * p.std_error) << name << " = " << p.value << " +- " << p.std_error;
    EXPECT_NEAR(p.value, value, 0.01 * value) << name;
  }
  // Derived quantities follow from the estimates: f_r = sqrt(k/m)/2pi, t_p,min = 1/(3 f_r).
  const auto& dq = r.captures[0].derived;
  EXPECT_NEAR(dq.resonance_hz.value, std::sqrt(param(r, "k").value / param(r, "m").value) / (2 * M_PI), 1e-9);
  EXPECT_NEAR(dq.t_p_min.value, 1.0 / (3.0 * dq.resonance_hz.value), 1e-15);
  EXPECT_NEAR(dq.static_gain.value, param(r, "T").value / param(r, "k").value, 1e-18);

  // Without the current, C is seen only through R C: the report says so.
  identify::ChannelMap xonly;
  xonly.current.clear();
  const auto rx = identify::identify(base_with_r1(), {identify::prepare(cap, xonly)}, opt);
  bool warned = false;
  for (const auto& w : rx.warnings) warned |= w.find("no current channel") != std::string::npos;
  EXPECT_TRUE(warned);
  EXPECT_GT(param(rx, "C").std_error / param(rx, "C").value, 10 * param(r, "C").std_error / param(r, "C").value)
      << rx.summary.full_report();
}

TEST(Identify, BadInputIsOneLineNamingTheProblem) {
  const auto cap = scope::read_file(kShared + "ppa40l-415g-tail150us.keysight.csv");
  auto one_line = [](const std::string& e, const std::string& what) {
    EXPECT_NE(e.find(what), std::string::npos) << "expected '" << what << "', got '" << e << "'";
    EXPECT_EQ(e.find('\n'), std::string::npos) << e;
  };
  identify::ChannelMap map;
  map.displacement = "CH7";
  one_line(error_of([&] { identify::prepare(cap, map); }), "no channel 'CH7' for the displacement");
  map = {};
  scope::Capture flat = cap;  // the amplifier stays at 150 V
  for (auto& ch : flat.channels)
    if (ch.alias == "CH2") std::fill(ch.values.begin(), ch.values.end(), 150.0);
  one_line(error_of([&] { identify::prepare(flat, map); }), "no falling edge on CH2");
  map = {};
  map.current = "CH3";
  one_line(error_of([&] { identify::prepare(cap, map); }), "displacement and current name the same channel");
  map = {};
  scope::Capture late = cap;  // the record starts 50 us into the edge
  const auto first = static_cast<std::ptrdiff_t>(std::lower_bound(late.time.begin(), late.time.end(), 50e-6) - late.time.begin());
  late.time.erase(late.time.begin(), late.time.begin() + first);
  for (auto& ch : late.channels) ch.values.erase(ch.values.begin(), ch.values.begin() + first);
  one_line(error_of([&] { identify::prepare(late, map); }), "starts during the falling edge of CH2");
  scope::Capture spike = cap;
  for (auto& ch : spike.channels)
    if (ch.alias == "CH4") ch.values[7000] = 1e308;
  one_line(error_of([&] { identify::prepare(spike, map); }), "beyond any plausible current");
  map.window_start = 20e-3;
  map.window_end = 30e-3;
  one_line(error_of([&] { identify::prepare(cap, map); }), "lies outside the capture");
  const auto m = identify::prepare(cap, {});
  auto opt = fit_options();
  opt.bounds["m"] = {1.0, 2.0};  // the start (0.8 kg) is outside
  one_line(error_of([&] { identify::identify(base_with_r1(), {m}, opt); }), "bounds m: the start value");
  opt = fit_options();
  opt.free = {"C", "q"};
  one_line(error_of([&] { identify::identify(base_with_r1(), {m}, opt); }), "'q' is not an actuator parameter");
  opt = fit_options();
  opt.per_capture = {"R"};
  one_line(error_of([&] { identify::identify(base_with_r1(), {m}, opt); }), "per-capture: 'R' is not a free parameter");
  one_line(error_of([&] { identify::parse_bounds(base_with_r1(), "m=2kg"); }), "expected NAME=LOWER:UPPER");
  one_line(error_of([&] { identify::parse_bounds(base_with_r1(), "m=1s:2s"); }), "m=1s:2s");
  EXPECT_NEAR(identify::parse_bounds(base_with_r1(), "k=50%:200%").second.upper, 2 * 90e6, 1.0);
}
