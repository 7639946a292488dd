// piezo-tune's verdict is the co-simulated switching motion (issue: "the verdict is the switching
// motion, not the linear loop"): every family the ranking calls "meets" is checked here against
// a full co-simulation and a full loop analysis of its own (not the tune's numbers), the winner's
// t_sw against an independent exact-ZOH co-simulation written in this file from the model
// equations (GUIDE §2-3), and the impossible specs against their verdict.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include <Eigen/Dense>
#include <unsupported/Eigen/MatrixFunctions>

#include "analysis/loop_analysis.hpp"
#include "config/parameters.hpp"
#include "io/config_loader.hpp"
#include "io/tune_output.hpp"
#include "metrics/move_metrics.hpp"
#include "sim/simulator.hpp"
#include "tune/tune.hpp"

namespace tune_verdict_cases {  // one namespace per file: the unity build of the test program joins files

using namespace piezo;

namespace {
const std::string kDir = std::string(PIEZO_SOURCE_DIR) + "/configs/";

tune::Spec spec_of(std::initializer_list<const char*> targets) {
  tune::Spec s;
  for (const char* t : targets) s.targets.push_back(tune::parse_target(t));
  return s;
}

/// `piezo-tune --target rise=250us` on the default scenario (all four families), shared.
const tune::Result& default_rise250() {
  static const tune::Result r = [] {
    const Config cfg = io::load_config(kDir + "default.json");
    tune::Options o;
    o.families = tune::parse_families("auto");
    return tune::tune(cfg, spec_of({"rise=250us"}), o);
  }();
  return r;
}

/// An independent co-simulation of the default scenario's chain with a given C(z): the states
/// [V_amp, Vc, v, x, V_sensor] of GUIDE §2-3 (first-order amplifier and sensor, eq. 3.4 with
/// R = R_damp, ideal divider), propagated exactly over every 20 us hold by one matrix exponential
/// of the augmented system, ADC and DAC as uniform quantisers with clipping, the controller as the
/// difference equation of C(z)'s coefficients. x on a 1 us grid.
struct Reference {
  std::vector<double> t, x;
};

Reference exact_zoh(const Config& cfg, const std::vector<double>& x_ref_at_samples) {
  const Scenario& sc = cfg.scenario;
  const auto& a = sc.actuator;
  const auto& ch = sc.chain;
  const double wa = 2 * M_PI * ch.amp.bandwidth_hz, ws = 2 * M_PI * ch.sensor.bandwidth_hz;
  using M = Eigen::Matrix<double, 5, 5>;
  M A = M::Zero();
  Eigen::Matrix<double, 5, 2> B = Eigen::Matrix<double, 5, 2>::Zero();  // inputs: V_target, 1
  A(0, 0) = -wa;
  B(0, 0) = wa;
  A(1, 0) = 1 / (a.R * a.C);
  A(1, 1) = -1 / (a.R * a.C);
  A(1, 2) = -a.T / a.C;
  A(2, 1) = a.T / a.m;
  A(2, 2) = -a.b / a.m;
  A(2, 3) = -a.k / a.m;
  A(3, 2) = 1;
  A(4, 3) = ws * ch.sensor.gain;
  A(4, 4) = -ws;
  B(4, 1) = ws * ch.sensor.offset;
  auto hold = [&](double h) {
    Eigen::Matrix<double, 7, 7> Z = Eigen::Matrix<double, 7, 7>::Zero();
    Z.topLeftCorner<5, 5>() = A * h;
    Z.topRightCorner<5, 2>() = B * h;
    const Eigen::Matrix<double, 7, 7> E = Z.exp();
    return std::pair<M, Eigen::Matrix<double, 5, 2>>{E.topLeftCorner<5, 5>(), E.topRightCorner<5, 2>()};
  };
  const double Ts = sc.controller.sample_time(), dt = 1e-6;
  const int rows = static_cast<int>(std::lround(Ts / dt));
  const auto [P1, G1] = hold(dt);
  // The controller's C(z) = num/den in descending powers (its delay included).
  const lti::Rational Cz = sc.controller.transfer_function();
  std::vector<double> num = Cz.num, den = Cz.den;
  while (num.size() < den.size()) num.insert(num.begin(), 0.0);
  const std::size_t nd = den.size();
  std::vector<double> e_hist(nd, 0.0), u_hist(nd, 0.0);
  auto quant = [](double v, double lo, double hi, int bits) {
    const double c = std::clamp(v, lo, hi), lsb = (hi - lo) / (std::ldexp(1.0, bits) - 1.0);
    return lo + std::round((c - lo) / lsb) * lsb;
  };
  Eigen::Matrix<double, 5, 1> y;
  y << 0, 0, 0, 0, ch.sensor.offset;  // at rest at x = 0
  Reference out;
  Eigen::Vector2d u_in(0.0, 1.0);
  for (std::size_t n = 0; n < x_ref_at_samples.size(); ++n) {
    const double v_adc = quant((ch.divider.enabled ? ch.divider.ratio : 1.0) * y[4], ch.adc.v_min, ch.adc.v_max, ch.adc.bits);
    const double x_s = (v_adc / (ch.divider.enabled ? ch.divider.ratio : 1.0) - ch.sensor.offset) / ch.sensor.gain;
    const double e = x_ref_at_samples[n] - x_s;
    // Difference equation: den[0] u_n = sum num[k] e_(n-k) - sum_(k>=1) den[k] u_(n-k).
    for (std::size_t k = nd - 1; k > 0; --k) e_hist[k] = e_hist[k - 1], u_hist[k] = u_hist[k - 1];
    e_hist[0] = e;
    double u = 0;
    for (std::size_t k = 0; k < nd; ++k) u += num[k] * e_hist[k];
    for (std::size_t k = 1; k < nd; ++k) u -= den[k] * u_hist[k];
    u /= den[0];
    u_hist[0] = u;
    const double v_dac = quant(u / ch.x_max * ch.v_span, ch.dac.conv.v_min, ch.dac.conv.v_max, ch.dac.conv.bits);
    u_in[0] = std::clamp(ch.amp.gain * v_dac, ch.amp.v_out_min, ch.amp.v_out_max);
    for (int r = 0; r < rows; ++r) {
      out.t.push_back(static_cast<double>(n) * Ts + r * dt);
      out.x.push_back(y[3]);
      y = P1 * y + G1 * u_in;
    }
  }
  return out;
}
}  // namespace

// Criterion 1 and 5: `piezo-tune --target rise=250us` meets the spec on the co-simulation, with
// GM >= 6 dB and PM >= 40 deg, and every ranking line that says "meets" is true of a full
// co-simulation and a full loop analysis run here.
TEST(TuneVerdict, EveryFamilyThatMeetsDoesSoInTheFullCoSimulation) {
  const Config cfg = io::load_config(kDir + "default.json");
  const tune::Result& r = default_rise250();
  ASSERT_EQ(r.termination(), piezo::solvers::Termination::converged) << r.statement;
  ASSERT_EQ(r.families.size(), 4u);
  // The default floors are in force and listed.
  ASSERT_EQ(r.spec.targets.size(), 3u);
  EXPECT_TRUE(r.spec.targets[1].floor && r.spec.targets[2].floor);
  int meets = 0;
  for (const auto& f : r.families) {
    const bool says_meets = f.reason.find(": meets every target") != std::string::npos;
    EXPECT_EQ(says_meets, f.feasible) << f.reason;
    if (!says_meets) continue;
    ++meets;
    const Config tc = tune::tuned_config(cfg, f.design);
    const sim::SimResult s = sim::simulate(tc.scenario, tc.sim);  // the config's own integrator (CVODE)
    ASSERT_EQ(s.status, sim::Status::ok) << s.message;
    ASSERT_FALSE(s.metrics.empty());
    EXPECT_LE(s.metrics.back().rise, 250e-6) << f.reason;
    const analysis::AnalysisResult a = analysis::analyze(tc.scenario, tc.analysis);
    EXPECT_TRUE(a.stable);
    EXPECT_GE(a.margins.gm.value, 6.0) << f.reason;
    EXPECT_GE(a.margins.pm.value, 40.0) << f.reason;
    // The report's co-simulated figures are those of this run (auto vs CVODE: 1e-6 of the move).
    EXPECT_NEAR(f.cosim.move.rise, s.metrics.back().rise, 1e-7);
    EXPECT_NEAR(f.cosim.move.t_sw, s.metrics.back().t_sw, 1e-7);
  }
  EXPECT_GE(meets, 1);
  // PI alone cannot reach 250 us on this plant (Table 4.3: 1.92 ms with the dissertation's PI).
  for (const auto& f : r.families)
    if (f.family == tune::Family::none) EXPECT_FALSE(f.feasible) << f.reason;
}

// Criterion 1: the winner's co-simulated t_sw agrees with an independent exact-ZOH
// co-simulation of the same C(z) to 2 %.
TEST(TuneVerdict, WinnerSwitchingTimeAgreesWithAnIndependentExactZohModel) {
  const Config cfg = io::load_config(kDir + "default.json");
  const tune::Result& r = default_rise250();
  ASSERT_EQ(r.termination(), piezo::solvers::Termination::converged) << r.statement;
  const Config tc = tune::tuned_config(cfg, r.winner);
  const sim::SimResult s = sim::simulate(tc.scenario, tc.sim);
  ASSERT_EQ(s.status, sim::Status::ok);
  // The reference as the controller samples it (taken from the run: the trigger logic is not
  // what is checked here), then the independent model.
  std::vector<double> x_ref;
  const double Ts = tc.scenario.controller.sample_time();
  for (std::size_t k = 0; k < s.trace.size(); ++k) {
    const double n = s.trace.t[k] / Ts;
    if (std::fabs(n - std::round(n)) < 1e-6) x_ref.push_back(s.trace.x_ref[k]);
  }
  ASSERT_EQ(x_ref.size(), 2001u);
  x_ref.pop_back();
  const Reference ref = exact_zoh(tc, x_ref);
  const auto& mv = s.moves.back();
  metrics::CurveView cv;
  cv.t = ref.t.data();
  cv.y = ref.x.data();
  cv.n = ref.t.size();
  const metrics::MoveMetrics m = metrics::evaluate(cv, mv.t_start, ref.t.back(), mv.x_start, mv.x_end, {});
  std::printf("winner t_sw: co-simulation %.2f us, independent exact ZOH %.2f us (rise %.2f / %.2f us)\n",
              s.metrics.back().t_sw * 1e6, m.t_sw * 1e6, s.metrics.back().rise * 1e6, m.rise * 1e6);
  EXPECT_NEAR(s.metrics.back().t_sw, m.t_sw, 0.02 * m.t_sw);
  EXPECT_NEAR(r.families.front().cosim.move.t_sw, m.t_sw, 0.02 * m.t_sw);
}

// Criterion 2: a 50 us rise is not met; the verdict says so with the co-simulated value and
// names what binds (the reference's own 150 us ramp takes 120 us from 10 % to 90 %).
TEST(TuneVerdict, FiftyMicrosecondRiseIsRefusedWithItsCoSimulatedValue) {
  const Config cfg = io::load_config(kDir + "default.json");
  tune::Options o;
  o.families = {tune::Family::notch};
  o.verify = false;
  const tune::Result r = tune::tune(cfg, spec_of({"rise=50us"}), o);
  EXPECT_NE(r.termination(), piezo::solvers::Termination::converged);
  EXPECT_NE(r.statement.find("rise <= 50 us (co-simulated "), std::string::npos) << r.statement;
  EXPECT_NE(r.statement.find("nothing was relaxed"), std::string::npos) << r.statement;
  EXPECT_NE(r.statement.find("the reference itself takes 120 us"), std::string::npos) << r.statement;
  EXPECT_NEAR(r.reference.rise, 120e-6, 1e-9);  // 10..90 % of a 150 us ramp
  EXPECT_GT(r.families.front().cosim.move.rise, 50e-6);
}

// Criterion 3: Table 4.3's notch scenario meets rise <= 250 us and undershoot <= 10 % on the
// co-simulated move, and analyze on the tuned config reproduces the reported loop figures.
TEST(TuneVerdict, Table43NotchMeetsBothTargetsOnTheCoSimulatedMove) {
  const Config cfg = io::load_config(kDir + "dissertation/table4.3-notch.json");
  tune::Options o;
  o.families = {tune::Family::notch};
  const tune::Result r = tune::tune(cfg, spec_of({"rise=250us", "undershoot=10%"}), o);
  ASSERT_EQ(r.termination(), piezo::solvers::Termination::converged) << r.statement;
  const tune::FamilyResult& w = r.families.front();
  const Config tc = tune::tuned_config(cfg, r.winner);
  const sim::SimResult s = sim::simulate(tc.scenario, tc.sim);
  ASSERT_FALSE(s.metrics.empty());
  EXPECT_LE(s.metrics.back().rise, 250e-6);
  EXPECT_LE(s.metrics.back().undershoot_pct, 10.0);
  const analysis::AnalysisResult a = analysis::analyze(tc.scenario, tc.analysis);
  EXPECT_NEAR(a.margins.gm.value, w.nominal.gm_db, 1e-6);
  EXPECT_NEAR(a.margins.pm.value, w.nominal.pm_deg, 1e-6);
  EXPECT_NEAR(a.step.m.rise, w.nominal.step.rise, 1e-12);
}

// Criterion 4 and determinism: the robust tune over m, k = 50..150 % co-simulates every point
// of the 3 x 3 box; each of them, run again here in full, meets the targets the tune says it
// meets; the same seed gives the same report on 1 and 2 threads.
TEST(TuneVerdict, RobustBoxIsCoSimulatedOnEveryCornerAndIsThreadIndependent) {
  const Config cfg = io::load_config(kDir + "dissertation/table4.3-notch.json");
  tune::Options o;
  o.families = {tune::Family::notch};
  o.robust = {tune::parse_robust("m=50%:150%", cfg), tune::parse_robust("k=50%:150%", cfg)};
  o.global_evaluations = 2000;
  o.local_evaluations = 300;
  o.verify = false;
  o.threads = 1;
  const tune::Spec spec = spec_of({"rise=1ms", "undershoot=10%"});
  const tune::Result r1 = tune::tune(cfg, spec, o);
  o.threads = 2;
  const tune::Result r2 = tune::tune(cfg, spec, o);
  EXPECT_EQ(io::tune_report_json(cfg, o, r1).dump(), io::tune_report_json(cfg, o, r2).dump());
  const tune::FamilyResult& w = r1.families.front();
  EXPECT_EQ(w.cosim.samples, 9u);
  EXPECT_EQ(r1.box_unstable, 0u);
  const control::Controller C(r1.winner);
  const config::Param m = config::param(cfg, "m"), k = config::param(cfg, "k");
  double worst_under = 0, worst_rise = 0;
  for (double fm : {0.5, 1.0, 1.5})
    for (double fk : {0.5, 1.0, 1.5}) {
      Config c = cfg;
      m.set(c, fm * m.get(cfg));
      k.set(c, fk * k.get(cfg));
      c.scenario.controller = C;
      c.sim.integrator = sim::IntegratorKind::cvode;
      const sim::SimResult s = sim::simulate(c.scenario, c.sim);
      ASSERT_FALSE(s.metrics.empty());
      worst_under = std::max(worst_under, s.metrics.back().undershoot_pct);
      worst_rise = std::max(worst_rise, s.metrics.back().rise);
    }
  std::printf("robust notch: worst corner rise %.1f us, undershoot %.2f %% (tune: %.1f us, %.2f %%)\n",
              worst_rise * 1e6, worst_under, w.cosim.worst.rise * 1e6, w.cosim.worst.undershoot_pct);
  EXPECT_NEAR(worst_under, w.cosim.worst.undershoot_pct, 0.01);
  EXPECT_NEAR(worst_rise, w.cosim.worst.rise, 1e-7);
  if (r1.termination() == piezo::solvers::Termination::converged) {
    EXPECT_LE(worst_under, 10.0);
    EXPECT_LE(worst_rise, 1e-3);
  }
}

// --verdict model keeps the linear-only verdict and says so.
TEST(TuneVerdict, ModelVerdictIsNamedInTheStatement) {
  const Config cfg = io::load_config(kDir + "dissertation/table4.3-notch.json");
  tune::Options o;
  o.families = {tune::Family::notch};
  o.verdict = tune::Verdict::model;
  o.verify = false;
  const tune::Result r = tune::tune(cfg, spec_of({"rise=250us", "undershoot=10%"}), o);
  ASSERT_EQ(r.termination(), piezo::solvers::Termination::converged) << r.statement;
  EXPECT_NE(r.statement.find("verdict model"), std::string::npos) << r.statement;
  for (const auto& t : r.families.front().targets) EXPECT_EQ(t.value, t.model);
}
}  // namespace tune_verdict_cases
