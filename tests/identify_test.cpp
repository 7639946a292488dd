// Actuator identification (ch. 3): a synthetic capture made with the library's own driven run,
// and the bad inputs a user can give. The shared captures are fitted in identify_shared_test.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>

#include <nlohmann/json.hpp>

#include "batch/random.hpp"
#include "config/parameters.hpp"
#include "identify/edge.hpp"
#include "identify/identify.hpp"
#include "io/config_loader.hpp"
#include "scope/readers.hpp"
#include "scope/time_base.hpp"
#include "sim/simulator.hpp"
#include "identify_support.hpp"
#include "test_support.hpp"

namespace identify_cases {  // one namespace per file: the unity build of the test program joins files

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
  ASSERT_EQ(r.summary.termination, solvers::Termination::converged) << r.summary.message;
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
  // The options "auto" named, given and used: the layout detected, the smoothing measured.
  EXPECT_EQ(m.format, (solvers::Resolved{"auto", "keysight"}));
  EXPECT_EQ(m.smoothing.given, "auto");
  // The drive's staircase period on the edge as an odd number of the export's 0.4 us samples:
  // 5 x 0.4 us (and the measurement says the same width in seconds).
  EXPECT_EQ(m.smoothing.used, "2 us");
  EXPECT_NEAR(m.input_smoothing, 5 * 0.4e-6, 1e-12);
  auto asked = identify::ChannelMap{};
  asked.input_smoothing = 0.0;
  EXPECT_EQ(identify::prepare(scope::read_file(kShared + "ppa40l-415g-tail150us.keysight.csv", {scope::Format::keysight}), asked).format,
            (solvers::Resolved{"keysight", "keysight"}));
  EXPECT_EQ(identify::prepare(cap, asked).smoothing, (solvers::Resolved{"0 s", "none"}));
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

namespace {

// A synthetic capture from the library's own driven run (truth: the values below), 0.4 us
// samples from t0 on, the drive's falling edge starting at t = 0 and lasting `tail`; the drive
// channel is 8-bit quantised (1.5625 V steps, 150 V = code 96) with Gaussian noise of
// `noise_lsb` before the rounding, the sensor and current lightly noisy.
struct Synthetic {
  scope::Capture cap;
  std::size_t edge = 0;  ///< index of the sample at t = 0
};

const std::map<std::string, double> kTruth{{"C", 9.1e-6}, {"T", 25.5}, {"m", 0.62}, {"k", 84e6}, {"b", 700}};

Synthetic synthetic(double t0, std::size_t n, double tail, double noise_lsb, std::uint64_t seed, double drift = 0.0) {
  Config truth_cfg = base_with_r1();
  for (const auto& [name, v] : kTruth) config::set(truth_cfg, name, v);
  Synthetic s;
  s.cap.files = {"synthetic"};
  const double dt = 0.4e-6, lsb = 1.5625;
  for (std::size_t k = 0; k < n; ++k) s.cap.time.push_back(t0 + static_cast<double>(k) * dt);
  s.edge = static_cast<std::size_t>(std::llround(-t0 / dt));
  reference::Drive d;
  d.t = s.cap.time;
  // A slow drift of `drift` volts over the pre-edge record, reaching 150 V at the edge.
  for (double t : s.cap.time) d.v.push_back(t < 0 ? 150.0 + drift * t / t0 : t < tail ? 150.0 * (1 - t / tail) : 0.0);
  sim::SimOptions so;
  so.integrator = sim::IntegratorKind::exact;
  const auto run = sim::run_driven(truth_cfg.scenario, d, s.cap.time, so);
  batch::Rng rng(seed);
  scope::Channel v{"CH2", "CH2", "V", "synthetic", {}}, x{"CH3", "CH3", "V", "synthetic", {}}, i{"CH4", "CH4", "A", "synthetic", {}};
  for (std::size_t k = 0; k < n; ++k) {
    v.values.push_back(std::round(d.v[k] / lsb + noise_lsb * rng.normal()) * lsb);
    x.values.push_back(std::round((8e3 * run.x_sensed[k] + 0.5e-3 * rng.normal()) / 2e-3) * 2e-3);
    i.values.push_back(run.current[k] + 0.05 * rng.normal());
  }
  s.cap.channels = {v, x, i};
  return s;
}

void one_line_with(const std::string& e, std::initializer_list<std::string> parts) {
  for (const auto& p : parts) EXPECT_NE(e.find(p), std::string::npos) << "expected '" << p << "' in '" << e << "'";
  EXPECT_EQ(e.find('\n'), std::string::npos) << e;
  EXPECT_FALSE(e.empty());
}

}  // namespace

// Issue 21, 1: an 8-bit drive whose pre-edge level flickers by one LSB (148.4 / 150 / 151.6 V)
// fits; 2-LSB flicker with a single spike before the edge and a slow drift leave the edge time
// within one sample.
TEST(IdentifyEdge, OneLsbFlickerFits) {
  const Synthetic s = synthetic(-0.5e-3, 12500, 150e-6, 0.45, 11);
  std::set<double> levels;
  for (std::size_t k = 0; k < s.edge; ++k) levels.insert(s.cap.channels[0].values[k]);
  EXPECT_TRUE(levels.count(148.4375) && levels.count(150.0) && levels.count(151.5625)) << levels.size();
  const auto m = identify::prepare(s.cap, {});
  EXPECT_NEAR(m.v_high, 150.0, 1e-9);  // the median, not thrown by the flicker
  auto opt = fit_options();
  opt.nuisance = identify::Nuisance::none;
  const auto r = identify::identify(base_with_r1(), {m}, opt);
  ASSERT_EQ(r.summary.termination, solvers::Termination::converged) << r.summary.message;
  for (const auto& [name, value] : kTruth) EXPECT_NEAR(param(r, name).value, value, 0.02 * value) << name;
}

TEST(IdentifyEdge, TwoLsbFlickerSpikeAndDriftKeepTheEdgeWithinOneSample) {
  const double dt = 0.4e-6;
  for (double drift : {0.0, 1.5}) {  // 1.5 V = 1 % of the drop over the 0.5 ms before the edge
    // A fast edge (150 V in 6 us: about 6 LSB per sample), so that one sample is resolvable.
    Synthetic s = synthetic(-0.5e-3, 5000, 6e-6, 0.8, 12, drift);
    auto& v = s.cap.channels[0].values;
    double lo = 1e9, hi = -1e9;
    for (std::size_t k = 0; k < s.edge; ++k) lo = std::min(lo, v[k]), hi = std::max(hi, v[k]);
    EXPECT_GE(hi - lo, 4 * 1.5625 - 1e-9) << "the flicker spans +-2 LSB";
    v[s.edge - 300] = 110.0;  // a spike 40 V down, 120 us before the edge
    v[s.edge - 40] = 180.0;   // and one up
    const auto m = identify::prepare(s.cap, {});
    EXPECT_NEAR(m.t_edge, 0.0, 1.0001 * dt) << "drift " << drift << ": edge at " << m.t_edge;
  }
  // The robust statistics themselves.
  std::vector<double> q;
  for (int k = 0; k < 200; ++k) q.push_back(1.5625 * (96 + (k % 7 == 0) - (k % 11 == 0)));
  EXPECT_DOUBLE_EQ(identify::quantisation_step(q, 0, q.size()), 1.5625);
  EXPECT_DOUBLE_EQ(identify::robust_level(q, 0, q.size()).median, 150.0);
  std::vector<double> flat(100, 2.0);
  flat[50] = 1e6;
  const auto e = identify::find_falling_edge(flat);
  EXPECT_FALSE(e.found);  // one spike is no edge
}

// Issue 23, 5: a long capture with only 99 flat samples (40 us) before the edge and 22 600 rows in
// all is not refused (the level came from the first 1 % of the record, which held the edge).
TEST(IdentifyEdge, ShortPreTriggerInALongCapture) {
  const auto whole = scope::read_file(kShared + "ppa40l-415g-tail150us.keysight.csv");
  const auto full = identify::prepare(whole, {});
  scope::Capture cap = whole;
  const auto first = static_cast<std::ptrdiff_t>(std::lower_bound(cap.time.begin(), cap.time.end(), full.t_edge - 99 * 0.4e-6 - 1e-9) - cap.time.begin());
  cap.time.erase(cap.time.begin(), cap.time.begin() + first);
  const std::size_t rows = std::min<std::size_t>(22600, cap.time.size());
  cap.time.resize(rows);
  for (auto& ch : cap.channels) {
    ch.values.erase(ch.values.begin(), ch.values.begin() + first);
    ch.values.resize(rows);
  }
  EXPECT_GE(rows, 22500u);
  const auto m = identify::prepare(cap, {});
  EXPECT_EQ(std::lower_bound(cap.time.begin(), cap.time.end(), m.t_edge) - cap.time.begin(), 99);
  EXPECT_DOUBLE_EQ(m.t_edge, full.t_edge);
  EXPECT_NEAR(m.v_high, full.v_high, 1e-9);
}

// Issue 21, 3 and issue 23, 10: a 50-sample gap is refused in one line naming the time and the
// row; with allow_gaps the stretch that holds the edge is fitted and the warning says so. An
// outlier stamp at t = 1000 s and a 42 us gap across the edge are refused the same way.
TEST(IdentifyTimeBase, GapsAreRefusedOrCutAway) {
  Synthetic s = synthetic(-0.5e-3, 12500, 150e-6, 0.3, 13);
  // Through a file, so that the message can name the row.
  auto to_file = [](const scope::Capture& c, const std::string& name) {
    const fs::path dir = fs::path(testing::TempDir()) / "identify_test";
    fs::create_directories(dir);
    const std::string p = (dir / name).string();
    std::ofstream f(p);
    f << "time_s,CH2,CH3,CH4\n";
    f.precision(10);
    for (std::size_t k = 0; k < c.time.size(); ++k)
      f << c.time[k] << ',' << c.channels[0].values[k] << ',' << c.channels[1].values[k] << ',' << c.channels[2].values[k] << '\n';
    return p;
  };
  auto erase = [](scope::Capture c, std::size_t at, std::size_t count) {
    c.time.erase(c.time.begin() + static_cast<std::ptrdiff_t>(at), c.time.begin() + static_cast<std::ptrdiff_t>(at + count));
    for (auto& ch : c.channels)
      ch.values.erase(ch.values.begin() + static_cast<std::ptrdiff_t>(at), ch.values.begin() + static_cast<std::ptrdiff_t>(at + count));
    return c;
  };
  // 50 samples missing 2 ms after the edge: sample index s.edge + 5000 is the first after the gap.
  const std::string gap = to_file(erase(s.cap, s.edge + 5000, 50), "gap50.csv");
  const auto cap = scope::read_file(gap);
  const std::string e = error_of([&] { identify::prepare(cap, {}); });
  // Row: header on line 1, sample k on line k + 2.
  one_line_with(e, {gap + ": row " + std::to_string(s.edge + 5000 + 2) + ": time jumps from 2 ms to 2.02 ms",
                    "(50 samples of 400 ns missing)", "expected a uniform time base", "allow_gaps fits only"});
  identify::ChannelMap map;
  map.allow_gaps = true;
  const auto m = identify::prepare(cap, map);
  EXPECT_NEAR(m.window_end, 2e-3 - 0.4e-6, 1e-9);  // the stretch before the gap
  bool said = false;
  for (const auto& w : m.warnings) said |= w.find("the fit uses only row 2 to row " + std::to_string(s.edge + 5000 + 1)) != std::string::npos;
  EXPECT_TRUE(said) << (m.warnings.empty() ? std::string("no warning") : m.warnings.front());
  auto opt = fit_options();
  opt.nuisance = identify::Nuisance::none;
  const auto r = identify::identify(base_with_r1(), {m}, opt);
  ASSERT_EQ(r.summary.termination, solvers::Termination::converged);
  for (const auto& [name, value] : kTruth) EXPECT_NEAR(param(r, name).value, value, 0.03 * value) << name;

  // An outlier stamp at t = 1000 s after the last sample.
  scope::Capture out = s.cap;
  out.time.push_back(1000.0);
  for (auto& ch : out.channels) ch.values.push_back(ch.values.back());
  const std::string f2 = to_file(out, "outlier.csv");
  one_line_with(error_of([&] { identify::prepare(scope::read_file(f2), {}); }),
                {f2 + ": row " + std::to_string(12500 + 2) + ": time jumps from 4.5 ms to 1 ks"});
  // A 42 us gap (105 samples) across the edge: refused; with --allow-gaps the stretch after it
  // starts in the edge, which is refused as such.
  const std::string f3 = to_file(erase(s.cap, s.edge - 20, 105), "across.csv");
  one_line_with(error_of([&] { identify::prepare(scope::read_file(f3), {}); }), {f3 + ": row ", "105 samples of 400 ns missing"});
  one_line_with(error_of([&] { identify::prepare(scope::read_file(f3), map); }), {"starts during the falling edge of CH2"});
  // Repeated stamps in a capture built in code (a file is refused by the reader already).
  scope::Capture rep = s.cap;
  rep.time[100] = rep.time[99];
  one_line_with(error_of([&] { identify::prepare(rep, {}); }), {"synthetic: sample 101: time", "repeats", "expected strictly increasing time"});
}

// Issue 21, 4 (the parts without the shared capture): parsing, and a prior with a fix or on a
// parameter that is not free is refused in one line.
TEST(IdentifyPrior, ParseAndRefuse) {
  const Config base = base_with_r1();
  auto [n1, p1] = identify::parse_prior(base, "k=90N/um\u00b110%");
  EXPECT_EQ(n1, "k");
  EXPECT_DOUBLE_EQ(p1.mean, 90e6);
  EXPECT_NEAR(p1.sigma, 9e6, 1e-6);
  auto [n2, p2] = identify::parse_prior(base, "C=9.6uF+-0.2uF");
  EXPECT_EQ(n2, "C");
  EXPECT_NEAR(p2.sigma, 0.2e-6, 1e-18);
  EXPECT_NEAR(identify::parse_prior(base, "T=27+-2%").second.sigma, 0.54, 1e-12);
  one_line_with(error_of([&] { identify::parse_prior(base, "k=90N/um"); }), {"prior 'k=90N/um': expected NAME=VALUE"});  // the value; piezo-fit says --prior
  one_line_with(error_of([&] { identify::parse_prior(base, "q=1+-1"); }), {"'q' is not an actuator parameter"});
  one_line_with(error_of([&] { identify::parse_prior(base, "k=90kg+-1%"); }), {"prior 'k=90kg+-1%': '90kg'"});
  one_line_with(error_of([&] { identify::parse_prior(base, "k=90N/um+-0%"); }), {"expected an uncertainty > 0"});
  auto opt = fit_options();
  opt.free = {"C", "T", "m", "b"};
  opt.priors["k"] = {90e6, 9e6};
  one_line_with(error_of([&] { opt.validate(); }), {"prior k: k is not free"});
}

// Issue 21, 3: short gaps (a few missing samples) and a jittery interval are found and reported,
// not refused.
TEST(IdentifyTimeBase, ShortGapsAndJitterAreWarnings) {
  Synthetic s = synthetic(-0.5e-3, 12500, 150e-6, 0.3, 14);
  scope::Capture few = s.cap;  // 2 samples missing 1 ms after the edge
  const auto at = static_cast<std::ptrdiff_t>(s.edge + 2500);
  few.time.erase(few.time.begin() + at, few.time.begin() + at + 2);
  for (auto& ch : few.channels) ch.values.erase(ch.values.begin() + at, ch.values.begin() + at + 2);
  auto has = [](const identify::Measurement& m, const std::string& what) {
    for (const auto& w : m.warnings)
      if (w.find(what) != std::string::npos) return true;
    return false;
  };
  EXPECT_TRUE(has(identify::prepare(few, {}), "the time base misses samples at 1 place(s)"));
  scope::Capture jit = s.cap;  // +-5 % of the interval, uniformly, on every stamp
  batch::Rng rng(3);
  for (std::size_t k = 0; k < jit.time.size(); ++k) jit.time[k] += 0.4e-6 * 0.05 * (2 * rng.uniform() - 1);
  const auto mj = identify::prepare(jit, {});
  EXPECT_TRUE(has(mj, "the sample interval jitters by")) << (mj.warnings.empty() ? "" : mj.warnings.front());
  EXPECT_FALSE(has(identify::prepare(s.cap, {}), "jitters"));
  const scope::TimeBase tb = scope::analyse_time_base(jit.time);
  EXPECT_GT(tb.jitter, scope::kMaxJitter);
  EXPECT_LT(tb.jitter, 0.1);
}
}  // namespace identify_cases
