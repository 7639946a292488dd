// Actuator identification (ch. 3): the four shared captures, made by an independent program with
// known parameters (their *.truth.json), a joint fit, a poor start, synthetic captures made with
// the library's own driven run, and the bad inputs a user can give.
//
// Tolerances are those the captures were made for: k, m, T within 2 %, C within 3 %, b within
// 10 % on the finely quantised captures; on the coarsely quantised Rigol capture the truth must
// lie within 3 reported standard errors (its quantisation step of 3.9 um on a 45 um stroke limits
// what any estimator can recover, so the honest answer is a wide standard error).
#include <gtest/gtest.h>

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
#include "test_support.hpp"

namespace fs = std::filesystem;
using namespace piezo;

namespace {

const std::string kShared = std::string(PIEZO_SOURCE_DIR) + "/../shared/data/scope/";
const std::string kDefault = std::string(PIEZO_SOURCE_DIR) + "/configs/default.json";

std::map<std::string, double> truth(const std::string& stem) {
  std::ifstream f(kShared + stem + ".truth.json");
  EXPECT_TRUE(f.good()) << "missing " << kShared << stem << ".truth.json";
  const auto j = nlohmann::json::parse(f);
  std::map<std::string, double> t;
  for (const auto& [k, v] : j["params"].items()) t[k] = v.get<double>();
  return t;
}

Config base_with_r1() {
  Config c = io::load_config(kDefault);
  config::set_text(c, "R", "1ohm");
  return c;
}

identify::Options fit_options() {
  identify::Options o;
  o.free = {"C", "T", "m", "k", "b"};
  return o;
}

identify::Measurement measure(const std::string& file, identify::ChannelMap map = {}) {
  return identify::prepare(scope::read_file(kShared + file), map);
}

const identify::ParameterEstimate& param(const identify::Result& r, const std::string& name) {
  for (const auto& p : r.params)
    if (p.name == name) return p;
  throw std::runtime_error("no parameter " + name);
}

void expect_within_tolerances(const identify::Result& r, const std::map<std::string, double>& t, const std::string& what) {
  const std::map<std::string, double> tol{{"k", 0.02}, {"m", 0.02}, {"T", 0.02}, {"C", 0.03}, {"b", 0.10}};
  for (const auto& [name, rel] : tol) {
    const double v = param(r, name).value;
    EXPECT_NEAR(v, t.at(name), rel * t.at(name)) << what << ": " << name;
  }
}

}  // namespace

// Fine captures: Keysight (415 g), Tektronix (230 g), plain CSV (415 g, 1 ms tail), from the
// 415 g PPA40L preset (k 90 N/um, b 550, T 27, C 9.6 uF, m 0.8 kg) with R fixed at 1 Ohm.
TEST(Identify, SharedFineCapturesWithinTheirTolerances) {
  const Config base = base_with_r1();
  const std::vector<std::pair<std::string, std::string>> cases{
      {"ppa40l-415g-tail150us.keysight.csv", "ppa40l-415g-tail150us"},
      {"ppa40l-230g-tail150us.tek.csv", "ppa40l-230g-tail150us"},
      {"ppa40l-415g-tail1ms.csv", "ppa40l-415g-tail1ms"}};
  for (const auto& [file, stem] : cases) {
    const auto r = identify::identify(base, {measure(file)}, fit_options());
    EXPECT_TRUE(r.summary.converged) << file << ": " << r.summary.message;
    const auto t = truth(stem);
    expect_within_tolerances(r, t, file);
    // The fit is honest about its precision too: the truth lies within 3 standard errors.
    for (const char* name : {"C", "T", "m", "k", "b"})
      EXPECT_LT(std::fabs(param(r, name).value - t.at(name)), 3 * param(r, name).std_error) << file << ": " << name;
    EXPECT_TRUE(param(r, "R").fixed);
    EXPECT_EQ(param(r, "R").value, 1.0);
    // Both channels are fitted to their noise floor: NRMSE fit above 85 % (the current of the
    // 1 ms capture is small against its 0.31 A quantisation step), residual variance near 1.
    for (const auto& [ch, pct] : r.captures[0].nrmse_pct) EXPECT_GT(pct, 85.0) << file << " " << ch;
    EXPECT_GT(r.summary.residual_variance, 0.5) << file;
    EXPECT_LT(r.summary.residual_variance, 2.0) << file;
    // The base vibration (170 Hz, 2 um peak to peak, ~20 ms decay, README of the captures) is
    // found as the nuisance term, not left in the residuals.
    ASSERT_TRUE(r.captures[0].vibration.has_value());
    EXPECT_NEAR(r.captures[0].vibration->frequency.value, 170.0, 3.0) << file;
    EXPECT_NEAR(2 * r.captures[0].vibration->amplitude, 2e-6, 0.3e-6) << file;
  }
}

// Rigol: inverted sensor with a 2.5 V offset (fitted: --offset auto), 3 g load (m 0.2 kg),
// coarse 8-bit quantisation. The start (0.8 kg) is four times the true mass.
TEST(Identify, CoarseRigolCaptureHasHonestStandardErrors) {
  identify::ChannelMap map;
  map.invert = true;
  map.offset.reset();
  const auto m = measure("ppa40l-3g-tail500us.rigol.csv", map);
  EXPECT_GT(m.input_smoothing, 0.0);  // the staircase drive is de-quantised
  const auto r = identify::identify(base_with_r1(), {m}, fit_options());
  ASSERT_TRUE(r.summary.converged) << r.summary.message;
  const auto t = truth("ppa40l-3g-tail500us");
  for (const char* name : {"C", "T", "m", "k", "b"}) {
    const auto& p = param(r, name);
    EXPECT_LT(std::fabs(p.value - t.at(name)), 3 * p.std_error) << name << " = " << p.value << " +- " << p.std_error;
  }
  // The offset is the sensor's 2.5 V over -8 mV/um.
  ASSERT_TRUE(r.captures[0].offset.has_value());
  EXPECT_NEAR(*r.captures[0].offset, -2.5 / 8e3, 2e-6);
  // Wider than on the fine captures, as the quantisation demands: at least 1 % on m and k.
  EXPECT_GT(param(r, "m").std_error / param(r, "m").value, 0.01);
}

// One actuator, one mass per capture: 0.8 / 0.5 / 0.8 kg.
TEST(Identify, JointFitSharesTheActuatorAndSeparatesTheMasses) {
  auto opt = fit_options();
  opt.per_capture = {"m"};
  const auto r = identify::identify(base_with_r1(),
                                    {measure("ppa40l-415g-tail150us.keysight.csv"), measure("ppa40l-230g-tail150us.tek.csv"),
                                     measure("ppa40l-415g-tail1ms.csv")},
                                    opt);
  ASSERT_TRUE(r.summary.converged) << r.summary.message;
  const auto t = truth("ppa40l-415g-tail150us");
  for (const char* name : {"C", "T", "k", "b"}) {
    const double rel = std::string(name) == "b" ? 0.10 : std::string(name) == "C" ? 0.03 : 0.02;
    EXPECT_NEAR(param(r, name).value, t.at(name), rel * t.at(name)) << name;
  }
  ASSERT_EQ(r.captures.size(), 3u);
  const double masses[] = {0.8, 0.5, 0.8};
  for (std::size_t c = 0; c < 3; ++c) {
    ASSERT_EQ(r.captures[c].params.size(), 1u);
    EXPECT_EQ(r.captures[c].params[0].name, "m");
    EXPECT_NEAR(r.captures[c].params[0].value, masses[c], 0.02 * masses[c]) << "capture " << c + 1;
    EXPECT_NEAR(r.captures[c].actuator.m, masses[c], 0.02 * masses[c]);
  }
}

// Every free parameter x0.5 or x2 of the truth: the global stage still finds the optimum of the
// start from the preset (to 1e-6 relative: both end in the same Levenberg-Marquardt polish).
TEST(Identify, PoorStartFindsTheSameOptimum) {
  const auto m = measure("ppa40l-230g-tail150us.tek.csv");
  const auto good = identify::identify(base_with_r1(), {m}, fit_options());
  Config poor = base_with_r1();
  const auto t = truth("ppa40l-230g-tail150us");
  const std::map<std::string, double> factor{{"C", 0.5}, {"T", 2.0}, {"m", 2.0}, {"k", 0.5}, {"b", 2.0}};
  for (const auto& [name, f] : factor) config::set(poor, name, f * t.at(name));
  const auto r = identify::identify(poor, {m}, fit_options());
  ASSERT_TRUE(r.summary.converged) << r.summary.message;
  for (const char* name : {"C", "T", "m", "k", "b"})
    EXPECT_NEAR(param(r, name).value, param(good, name).value, 1e-6 * param(good, name).value) << name;
}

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

// The fitted scenario runs as it is, with the fitted values in place and x_max recomputed for the
// fitted plant (the base used x_max auto).
TEST(Identify, FittedConfigRunsAndKeepsTheAutoMap) {
  const Config base = base_with_r1();
  const auto r = identify::identify(base, {measure("ppa40l-415g-tail150us.keysight.csv")}, fit_options());
  const Config f = identify::fitted_config(base, r);
  EXPECT_EQ(f.scenario.actuator.k, r.captures[0].actuator.k);
  EXPECT_EQ(f.scenario.actuator.m, r.captures[0].actuator.m);
  EXPECT_NEAR(f.scenario.chain.x_max, f.scenario.chain.span_displacement(f.scenario.actuator.dc_gain()), 1e-15);
  EXPECT_TRUE(f.problems().empty());
  const auto res = run_config(f);
  EXPECT_EQ(res.status, sim::Status::ok) << res.message;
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
