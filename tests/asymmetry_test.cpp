// The two-slope spring of the prestressed stack (actuator.k_compression, dissertation §3.4.3-3.4.4:
// k differs in elongation and compression): the symmetric option leaves every figure as it was, a
// driven release against a fixed-step RK4 of eq. 3.4 / 5.1-5.2 written here from the equations,
// the integrators' refusals and hand-over, the config round trip, the analysis' note, and the
// measured-figures rows of docs/reproduction.md that the option and H(q) give (Fig. 3.13).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "analysis/loop_analysis.hpp"
#include "io/config_loader.hpp"
#include "io/config_writer.hpp"
#include "model/actuator.hpp"
#include "sim/simulator.hpp"
#include "test_support.hpp"

namespace asymmetry_cases {  // one namespace per file: the unity build of the test program joins files

using namespace piezo;

namespace {

std::string src(const std::string& rel) { return std::string(PIEZO_SOURCE_DIR) + "/" + rel; }

const metrics::MoveMetrics& last_move(const sim::SimResult& r) {
  EXPECT_FALSE(r.metrics.empty());
  return r.metrics.back();
}

/// The 3-state actuator of eq. 3.4 / 5.1-5.2 behind R_damp, driven at the amplifier output, with
/// the spring force k x (x >= 0) or k_c x (x < 0); classical RK4 with a fixed step. Written from
/// the equations, independent of src/.
struct TwoSlopeRk4 {
  double R, C, T, m, k, kc, b;
  double v_of(const reference::Drive& d, double t) const {  // the linear interpolation of the drive
    if (t <= d.t.front()) return d.v.front();
    if (t >= d.t.back()) return d.v.back();
    std::size_t i = 0;
    while (d.t[i + 1] < t) ++i;
    return d.v[i] + (d.v[i + 1] - d.v[i]) * (t - d.t[i]) / (d.t[i + 1] - d.t[i]);
  }
  void f(const reference::Drive& d, double t, const double y[3], double dy[3]) const {
    const double vc = y[0], v = y[1], x = y[2];
    const double spring = (x < 0.0 ? kc : k) * x;
    dy[0] = (v_of(d, t) - vc) / (R * C) - T / C * v;  // eq. 5.1, H = 0
    dy[1] = (T * vc - b * v - spring) / m;            // eq. 5.2
    dy[2] = v;
  }
  /// x at each time of `t_out` (a multiple of h apart), from rest at the drive's first value.
  std::vector<double> run(const reference::Drive& d, const std::vector<double>& t_out, double h) const {
    double y[3] = {d.v.front(), 0.0, T * d.v.front() / (d.v.front() >= 0.0 ? k : kc)};
    std::vector<double> x;
    double t = t_out.front();
    for (double to : t_out) {
      const long n = std::lround((to - t) / h);
      for (long s = 0; s < n; ++s) {
        double k1[3], k2[3], k3[3], k4[3], tmp[3];
        f(d, t, y, k1);
        for (int i = 0; i < 3; ++i) tmp[i] = y[i] + 0.5 * h * k1[i];
        f(d, t + 0.5 * h, tmp, k2);
        for (int i = 0; i < 3; ++i) tmp[i] = y[i] + 0.5 * h * k2[i];
        f(d, t + 0.5 * h, tmp, k3);
        for (int i = 0; i < 3; ++i) tmp[i] = y[i] + h * k3[i];
        f(d, t + h, tmp, k4);
        for (int i = 0; i < 3; ++i) y[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        t += h;
      }
      t = to;
      x.push_back(y[2]);
    }
    return x;
  }
};

/// The PPA40L with 415 g (Table 3.2, m_total 0.8 kg), ideal chain, no limits.
Scenario ppa40l_415g() {
  Scenario sc;
  sc.actuator = model::preset("PPA40L", 0.415);
  return sc;
}

/// A release 150 V -> 0 V over 150 us (the ch. 3 drive) after 0.2 ms at rest, then 2.65 ms of rest.
reference::Drive release_drive() {
  reference::Drive d;
  d.t = {0.0, 0.2e-3, 0.35e-3, 3e-3};
  d.v = {150.0, 150.0, 0.0, 0.0};
  d.at = reference::DriveAt::amplifier_output;
  return d;
}

/// A driven run of sc on CVODE (rtol 1e-9) at every microsecond up to n_us, beside the RK4 above
/// at h = 2 ns with the same k_compression and with one k (k_c = k).
struct AgainstRk4 {
  sim::DrivenRun run;
  std::vector<double> t, x_ref, x_one_k;
  SimOptions opt;
  double largest_error() const {
    double err = 0.0;
    for (std::size_t i = 0; i < t.size(); ++i) err = std::max(err, std::fabs(run.x[i] - x_ref[i]));
    return err;
  }
};
AgainstRk4 against_rk4(const Scenario& sc, const reference::Drive& d, int n_us) {
  AgainstRk4 a;
  for (int i = 0; i <= n_us; ++i) a.t.push_back(1e-6 * i);
  a.opt.integrator = IntegratorKind::cvode;
  a.opt.rtol = 1e-9;
  a.run = sim::run_driven(sc, d, a.t, a.opt);
  const auto& p = sc.actuator;
  a.x_ref = TwoSlopeRk4{p.R, p.C, p.T, p.m, p.k, p.k_compression, p.b}.run(d, a.t, 2e-9);
  a.x_one_k = TwoSlopeRk4{p.R, p.C, p.T, p.m, p.k, p.k, p.b}.run(d, a.t, 2e-9);
  return a;
}

}  // namespace

TEST(TwoSlopeSpring, SymmetricOptionLeavesTheFiguresBitForBit) {
  // The ch. 3 / ch. 5 case-2 open loop (150 us tail, 415 g), docs/reproduction.md: its figures
  // as the toolkit gave them before the option existed (t_sw 177.89 us, 70.31 % / 55.47 %), to
  // 1e-12 relative, and k_compression = k is the same run bit for bit.
  Config cfg = io::load_config(src("configs/dissertation/ch5-case2-open.json"));
  ASSERT_FALSE(cfg.scenario.actuator.asymmetric());
  const sim::SimResult a = sim::simulate(cfg.scenario, cfg.sim);
  ASSERT_EQ(a.status, sim::Status::ok) << a.message;
  const auto& m = last_move(a);
  EXPECT_NEAR(m.t_sw, 0.00017789113745117838, 1e-12 * 1.8e-4);
  EXPECT_NEAR(m.overshoot_pct, 70.3132557262249, 1e-12 * 70.3);
  EXPECT_NEAR(m.undershoot_pct, 55.47249240752742, 1e-12 * 55.5);
  cfg.scenario.actuator.k_compression = cfg.scenario.actuator.k;
  ASSERT_FALSE(cfg.scenario.actuator.asymmetric());
  const sim::SimResult b = sim::simulate(cfg.scenario, cfg.sim);
  ASSERT_EQ(a.trace.size(), b.trace.size());
  for (std::size_t i = 0; i < a.trace.size(); ++i) ASSERT_EQ(a.trace.x_travel[i], b.trace.x_travel[i]) << i;
  EXPECT_EQ(b.stats.integrator.spring_changes, 0);
}

TEST(TwoSlopeSpring, DrivenReleaseFollowsAnIndependentRk4) {
  // k_compression = 3 k: the release overshoots below x = 0 (to -31.7 um with one k), where the
  // spring is three times stiffer. CVODE (x = 0 a root function) against the RK4 above at
  // h = 2 ns. Error budget: RK4's global error (h w)^4 ~ (2e-9 * 1.1e4)^4 ~ 2e-16 relative; its
  // step across each kink of the spring force (continuous, slope jump dk/m) costs ~dk/m |v| h^2
  // ~ 2e8 * 0.5 * 4e-18 = 4e-10 m/s, i.e. < 1e-12 m over the run; CVODE at rtol 1e-9 stays
  // below ~1e-11 m. The bound 1e-9 m (2.3e-5 of the 44 um stroke) is ~100x that budget and
  // 1e4x below the compression's effect on the overshoot (asserted below).
  Scenario sc = ppa40l_415g();
  const auto& p = sc.actuator;
  sc.actuator.k_compression = 3.0 * p.k;
  const reference::Drive d = release_drive();
  AgainstRk4 a = against_rk4(sc, d, 3000);
  const sim::DrivenRun& r = a.run;
  ASSERT_EQ(r.status, sim::Status::ok) << r.message;
  const std::vector<double>& t = a.t;
  const std::vector<double>& xr = a.x_ref;
  const double err = a.largest_error();
  const double x_min = std::min(0.0, *std::min_element(xr.begin(), xr.end()));
  EXPECT_LT(err, 1e-9) << "largest |x - x_rk4| " << err;
  EXPECT_GE(r.stats.spring_changes, 2);  // into compression and out again, at least
  // One k: the same reference with k_c = k reaches lower; the stiffer side cuts the overshoot by
  // more than 5 um (measured 31.7 -> 19.2 um below 0).
  const double xs_min = std::min(0.0, *std::min_element(a.x_one_k.begin(), a.x_one_k.end()));
  EXPECT_GT(x_min - xs_min, 5e-6) << x_min << " vs " << xs_min;
  std::printf("two-slope release: largest |x - x_rk4| %.3g m, lowest x %.4g um (one k: %.4g um), %ld side changes\n", err,
              x_min * 1e6, xs_min * 1e6, r.stats.spring_changes);
  // The exact path is the linear description alone: refused; auto runs CVODE.
  SimOptions opt = a.opt;
  opt.integrator = IntegratorKind::exact;
  EXPECT_THROW(sim::run_driven(sc, d, t, opt), std::invalid_argument);
  opt.integrator = IntegratorKind::auto_;
  const sim::DrivenRun ra = sim::run_driven(sc, d, t, opt);
  ASSERT_EQ(ra.status, sim::Status::ok) << ra.message;
  EXPECT_NEAR(ra.x[800], xr[800], 1e-3 * p.stroke);
}

TEST(TwoSlopeSpring, ARunFromRestExactlyOnZeroFindsItsFirstCrossing) {
  // From rest at 0 V the state is exactly x = 0, v = 0, so x / stroke is zero where the run
  // starts and CVODE would not report the first crossing: the spring's root is moved 1e-14 strokes
  // off zero. A drive 0 -> -20 V (after 0.1 ms at rest) into compression, k_compression = 3 k:
  // it heads for T V / k_c = -2 um, not T V / k = -6 um. Against the RK4 above with the same
  // budget as the release (bound 1e-9 m).
  Scenario sc = ppa40l_415g();
  const auto& p = sc.actuator;
  sc.actuator.k_compression = 3.0 * p.k;
  reference::Drive d;
  d.t = {0.0, 0.1e-3, 0.2e-3, 2e-3};
  d.v = {0.0, 0.0, -20.0, -20.0};
  d.at = reference::DriveAt::amplifier_output;
  const AgainstRk4 a = against_rk4(sc, d, 2000);
  ASSERT_EQ(a.run.status, sim::Status::ok) << a.run.message;
  const double err = a.largest_error();
  EXPECT_LT(err, 1e-9) << "largest |x - x_rk4| " << err;
  EXPECT_GE(a.run.stats.spring_changes, 1);
  // With one k the same drive goes three times as deep (-6 um static): the bound separates them.
  double apart = 0.0;
  for (std::size_t i = 0; i < a.t.size(); ++i) apart = std::max(apart, std::fabs(a.x_one_k[i] - a.x_ref[i]));
  EXPECT_GT(apart, 1e-6) << apart;
  // The same drive as a scenario (reference.type "drive"): the move's levels are the static
  // positions on their sides, 0 -> T V / k_compression, not T V / k.
  sc.drive = d;
  SimOptions so = a.opt;
  so.t_end = 2e-3;
  const sim::SimResult s = sim::simulate(sc, so);
  ASSERT_EQ(s.status, sim::Status::ok) << s.message;
  ASSERT_EQ(s.moves.size(), 1u);
  EXPECT_DOUBLE_EQ(s.moves[0].x_start, 0.0);
  EXPECT_NEAR(s.moves[0].x_end, p.T * -20.0 / p.k_compression, 1e-12 * p.stroke);
}

TEST(TwoSlopeSpring, ClosedLoopExactRefusesAutoHandsOver) {
  Config cfg = io::load_config(src("configs/dissertation/ch5-case2-open.json"));
  cfg.scenario.actuator.k_compression = 3.0 * cfg.scenario.actuator.k;
  SimOptions opt = cfg.sim;
  opt.t_end = 25e-3;
  opt.integrator = IntegratorKind::exact;
  const sim::SimResult ex = sim::simulate(cfg.scenario, opt);
  EXPECT_EQ(ex.status, sim::Status::refused);
  EXPECT_NE(ex.message.find("compression"), std::string::npos) << ex.message;
  opt.integrator = IntegratorKind::auto_;
  const sim::SimResult a = sim::simulate(cfg.scenario, opt);
  ASSERT_EQ(a.status, sim::Status::ok) << a.message;
  EXPECT_GT(a.stats.handovers, 0);
  EXPECT_GT(a.stats.segments_exact, 0);  // the exact path runs while x > 0
  opt.integrator = IntegratorKind::cvode;
  const sim::SimResult c = sim::simulate(cfg.scenario, opt);
  ASSERT_EQ(c.status, sim::Status::ok) << c.message;
  EXPECT_GE(c.stats.integrator.spring_changes, 2);
  // auto and cvode: the same travel to the integration tolerance (1e-3 of the stroke), the same
  // overshoot to 0.1 point.
  ASSERT_EQ(a.trace.size(), c.trace.size());
  double d = 0.0;
  for (std::size_t i = 0; i < a.trace.size(); ++i) d = std::max(d, std::fabs(a.trace.x_travel[i] - c.trace.x_travel[i]));
  EXPECT_LT(d, 1e-3 * cfg.scenario.actuator.stroke);
  EXPECT_NEAR(last_move(a).overshoot_pct, last_move(c).overshoot_pct, 0.1);
  // t_sw is reached at 4 um, before x = 0: the compression side cannot change it.
  Config lin = io::load_config(src("configs/dissertation/ch5-case2-open.json"));
  const sim::SimResult l = sim::simulate(lin.scenario, opt);
  EXPECT_NEAR(last_move(c).t_sw, last_move(l).t_sw, 1e-9);
  EXPECT_LT(last_move(c).overshoot_pct, last_move(l).overshoot_pct - 10.0);
}

TEST(TwoSlopeSpring, ConfigRoundTripAndBadValue) {
  const std::string dir = ::testing::TempDir();
  const std::string path = dir + "/two-slope.json";
  std::ifstream def(src("configs/default.json"));
  nlohmann::json doc = nlohmann::json::parse(def);
  doc["actuator"]["k_compression"] = "270N/um";
  std::ofstream(path) << doc.dump();
  const Config c = io::load_config(path);
  EXPECT_DOUBLE_EQ(c.scenario.actuator.k_compression, 2.7e8);
  EXPECT_TRUE(c.scenario.actuator.asymmetric());
  const std::string out = dir + "/two-slope-out.json";
  io::write_config(out, c);
  EXPECT_EQ(io::load_config(out).scenario.actuator, c.scenario.actuator);
  // Without the key the writer writes none (every shipped config round-trips unchanged).
  const Config plain = io::load_config(src("configs/default.json"));
  io::write_config(out, plain);
  std::ifstream back(out);
  EXPECT_FALSE(nlohmann::json::parse(back)["actuator"].contains("k_compression"));
  doc["actuator"]["k_compression"] = "-5N/um";
  std::ofstream(path) << doc.dump();
  const std::string e = error_of([&] { io::load_config(path); });
  EXPECT_NE(e.find("actuator.k_compression"), std::string::npos) << (e.empty() ? "accepted" : e);
}

TEST(TwoSlopeSpring, AnalysisLinearisesOnTheOperatingPointsSide) {
  Config cfg = io::load_config(src("configs/dissertation/ch5-case2-open.json"));
  const analysis::AnalysisResult sym = analysis::analyze(cfg.scenario, cfg.analysis);
  cfg.scenario.actuator.k_compression = 3.0 * cfg.scenario.actuator.k;
  const analysis::AnalysisResult a = analysis::analyze(cfg.scenario, cfg.analysis);
  // The operating point (x_high = 44 um) is on the elongation side: the same margins, and a note.
  EXPECT_EQ(a.margins.gm.value, sym.margins.gm.value);
  EXPECT_EQ(a.margins.pm.value, sym.margins.pm.value);
  bool noted = false;
  for (const auto& n : a.notes) noted = noted || n.find("two-slope spring") != std::string::npos;
  EXPECT_TRUE(noted);
  // Below x = 0 the compression slope: the plant's resonance sqrt(k_c/m)/2pi, sqrt(3) higher
  // (1694.7 Hz -> 2935 Hz), to the 1 % that R_damp's coupling moves the pole.
  auto& tr = std::get<reference::Trapezoid>(cfg.scenario.reference);
  tr.x_start = -10e-6;
  tr.x_high = -5e-6;
  tr.x_low = -10e-6;
  const analysis::AnalysisResult c = analysis::analyze(cfg.scenario, cfg.analysis);
  ASSERT_FALSE(c.plant_poles.empty());
  ASSERT_FALSE(sym.plant_poles.empty());
  EXPECT_NEAR(c.plant_poles[0].wn_hz / sym.plant_poles[0].wn_hz, std::sqrt(3.0), 0.01 * std::sqrt(3.0));
}

TEST(MeasuredFigures, Fig313ThreeGramsWithHysteresis) {
  // docs/reproduction.md, "The model against the dissertation's measurements", Fig. 3.13 row:
  // configs/dissertation/ch3-3g-open-hysteresis.json gives steady-state error -0.951 um, t_sw
  // 216 us, overshoot 25.2 %, undershoot 20.9 %. Tolerance: half a unit of the last printed digit
  // (the figures as documented; CVODE at the config's tolerances repeats them to ~1e-6 relative).
  const Config cfg = io::load_config(src("configs/dissertation/ch3-3g-open-hysteresis.json"));
  const sim::SimResult r = sim::simulate(cfg.scenario, cfg.sim);
  ASSERT_EQ(r.status, sim::Status::ok) << r.message;
  const auto& m = last_move(r);
  EXPECT_NEAR(m.ss_error, -0.951e-6, 0.0005e-6);
  EXPECT_NEAR(m.t_sw, 216e-6, 0.5e-6);
  EXPECT_NEAR(m.overshoot_pct, 25.2, 0.05);
  EXPECT_NEAR(m.undershoot_pct, 20.9, 0.05);
}

TEST(MeasuredFigures, Ch3ReleaseWithTheTwoSlopeSpring) {
  // docs/reproduction.md, the ch. 3 415 g row: configs/dissertation/ch3-415g-open-two-slope.json
  // (k_compression = 5 k, b = 2200 N s/m) gives t_sw 190.8 us, overshoot 32.80 %, undershoot
  // 36.72 % (measured: ~250 us, > 30 %, 35 %). Tolerance: half a unit of the last printed digit.
  // t_sw is the one-k model's with b = 2200: the target 4 um is reached before x = 0.
  const Config cfg = io::load_config(src("configs/dissertation/ch3-415g-open-two-slope.json"));
  ASSERT_TRUE(cfg.scenario.actuator.asymmetric());
  const sim::SimResult r = sim::simulate(cfg.scenario, cfg.sim);
  ASSERT_EQ(r.status, sim::Status::ok) << r.message;
  const auto& m = last_move(r);
  EXPECT_NEAR(m.t_sw, 190.8e-6, 0.05e-6);
  EXPECT_NEAR(m.overshoot_pct, 32.80, 0.005);
  EXPECT_NEAR(m.undershoot_pct, 36.72, 0.005);
  EXPECT_GE(r.stats.integrator.spring_changes, 2);
}

TEST(MeasuredFigures, Ch3ReleaseWithHysteresisAndTheTwoSlopeSpring) {
  // docs/reproduction.md, the ch. 3 415 g row, command 12: the MRC set of
  // ch3-3g-open-hysteresis.json at 415 g (m_total 0.8 kg) gives t_sw 284.0 us, 53.4 % / 42.0 %;
  // with k_compression = 3 k and b = 1100 N s/m 288.9 us, 35.8 % / 39.8 %. Both root sets at once
  // (the elements' and the spring's, which follows them). Tolerance: half a unit of the last
  // printed digit. k_compression = k is the hysteresis-only run bit for bit.
  Config cfg = io::load_config(src("configs/dissertation/ch3-3g-open-hysteresis.json"));
  cfg.scenario.actuator.m = 0.8;
  const sim::SimResult h = sim::simulate(cfg.scenario, cfg.sim);
  ASSERT_EQ(h.status, sim::Status::ok) << h.message;
  EXPECT_NEAR(last_move(h).t_sw, 284.0e-6, 0.05e-6);
  EXPECT_NEAR(last_move(h).overshoot_pct, 53.4, 0.05);
  EXPECT_NEAR(last_move(h).undershoot_pct, 42.0, 0.05);
  Config same = cfg;
  same.scenario.actuator.k_compression = same.scenario.actuator.k;
  const sim::SimResult s = sim::simulate(same.scenario, same.sim);
  ASSERT_EQ(h.trace.size(), s.trace.size());
  for (std::size_t i = 0; i < h.trace.size(); ++i) ASSERT_EQ(h.trace.x_travel[i], s.trace.x_travel[i]) << i;
  cfg.scenario.actuator.k_compression = 3.0 * cfg.scenario.actuator.k;
  cfg.scenario.actuator.b = 1100.0;
  const sim::SimResult r = sim::simulate(cfg.scenario, cfg.sim);
  ASSERT_EQ(r.status, sim::Status::ok) << r.message;
  EXPECT_NEAR(last_move(r).t_sw, 288.9e-6, 0.05e-6);
  EXPECT_NEAR(last_move(r).overshoot_pct, 35.8, 0.05);
  EXPECT_NEAR(last_move(r).undershoot_pct, 39.8, 0.05);
  EXPECT_GE(r.stats.integrator.spring_changes, 2);
  EXPECT_GT(r.stats.integrator.slip_changes, 0);
}
}  // namespace asymmetry_cases
