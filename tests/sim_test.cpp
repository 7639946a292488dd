// Closed-loop simulation: CVODE against the exact ZOH propagation, convergence in the tolerances,
// the dissertation's ch. 5 case-2 figures, triggers, disturbances, limits and divergence.
#include <algorithm>
#include <fstream>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "test_support.hpp"

#include "io/config_loader.hpp"
#include "io/metrics_json.hpp"
#include "sim/simulator.hpp"

namespace sim_cases {  // one namespace per file: the unity build of the test program joins files

using piezo::io::load_config;
using piezo::sim::simulate;

namespace {
std::string cfg(const std::string& name) { return std::string(PIEZO_SOURCE_DIR) + "/configs/" + name; }

// The default chain with ideal converters: a linear loop for which the exact ZOH path is exact.
const std::vector<std::string> kLinear = {"chain.adc.bits=0", "chain.dac.bits=0", "simulation.t_end=24ms"};

std::vector<std::string> with(std::vector<std::string> a, const std::vector<std::string>& b) {
  a.insert(a.end(), b.begin(), b.end());
  return a;
}

double max_sample_diff(const piezo::sim::Trace& a, const piezo::sim::Trace& b, int every) {
  double d = 0;
  for (size_t i = 0; i < std::min(a.size(), b.size()); i += every) d = std::max(d, std::fabs(a.x[i] - b.x[i]));
  return d;
}
}  // namespace

TEST(Sim, CvodeMatchesExactZohAtEverySample) {
  const auto tight = with(kLinear, {"simulation.rtol=1e-10", "simulation.atol=1e-12"});
  const auto sc_cv = load_config(cfg("default.json"), tight);
  const auto sc_ex = load_config(cfg("default.json"), with(tight, {"simulation.integrator=exact"}));
  const auto cv = run_config(sc_cv), ex = run_config(sc_ex);
  ASSERT_EQ(cv.status, piezo::sim::Status::ok) << cv.message;
  ASSERT_EQ(cv.trace.size(), ex.trace.size());
  ASSERT_EQ(cv.stats.current_limited, 0);  // the chain stays linear
  // Rows every 20 us are the sample instants (1 us grid, 50 kHz controller).
  const double stroke = sc_cv.scenario.actuator.stroke;
  EXPECT_LT(max_sample_diff(cv.trace, ex.trace, 20), 1e-6 * stroke);
  EXPECT_LT(max_sample_diff(cv.trace, ex.trace, 1), 1e-6 * stroke);  // and between samples
  EXPECT_NEAR(cv.metrics[1].t_sw, ex.metrics[1].t_sw, 1e-8);
}

TEST(Sim, HalvingTolerancesChangesTheTraceByLessThan1e5OfTheStroke) {
  const auto a = load_config(cfg("default.json"), kLinear);
  const auto b = load_config(cfg("default.json"), with(kLinear, {"simulation.rtol=5e-7", "simulation.atol=5e-9"}));
  const auto ra = run_config(a), rb = run_config(b);
  EXPECT_LT(max_sample_diff(ra.trace, rb.trace, 1), 1e-5 * a.scenario.actuator.stroke);
}

// Dissertation ch. 5.3 case 2 (Fig. 5.9), tolerances from the issue: open loop ~75 % / ~62 %
// (+-15 points); PI + notch t_sw 273 us +-25 %, 23 % +-8, 11 % +-6; PI + lag 367 us +-30 %,
// ~10 % +-8 each. The independent exact-discretisation model of GUIDE §6 gives notch 305 us,
// 23 % / 8.5 %, which we reproduce closely (docs/reproduction.md).
TEST(Sim, Chapter5Case2OpenLoop) {
  const auto r = run_config(load_config(cfg("dissertation/ch5-case2-open.json")));
  ASSERT_EQ(r.metrics.size(), 2u);
  const auto& m = r.metrics[1];
  EXPECT_NEAR(m.overshoot_pct, 75, 15);
  EXPECT_NEAR(m.undershoot_pct, 62, 15);
}

TEST(Sim, Chapter5Case2Notch) {
  const auto r = run_config(load_config(cfg("dissertation/ch5-case2-notch.json")));
  const auto& m = r.metrics.at(1);
  EXPECT_NEAR(m.t_sw, 273e-6, 0.25 * 273e-6);
  EXPECT_NEAR(m.overshoot_pct, 23, 8);
  EXPECT_NEAR(m.undershoot_pct, 11, 6);
  EXPECT_NEAR(m.t_sw, 305e-6, 10e-6);  // independent model
  EXPECT_EQ(r.stats.dac_clipped, 0);   // Fig. 5.9: V_DAC stays above 0 V with the notch
}

TEST(Sim, Chapter5Case2Lag) {
  const auto r = run_config(load_config(cfg("dissertation/ch5-case2-lag.json")));
  const auto& m = r.metrics.at(1);
  EXPECT_NEAR(m.t_sw, 367e-6, 0.30 * 367e-6);
  EXPECT_NEAR(m.overshoot_pct, 10, 8);
  EXPECT_NEAR(m.undershoot_pct, 10, 8);
  EXPECT_GT(r.stats.dac_clipped, 0);  // Fig. 5.9: the lag's V_DAC is trimmed at 0 V
}

TEST(Sim, BouncingChargeStartsOneChargeUpAfterQualification) {
  // Fig. 5.8: SAFETY at 0.5 ms, CHARGE a 2 ms square wave from 1 ms, RELEASE at 21 ms,
  // 3-sample input qualification: the charge-up starts once, at 1 ms + 2 samples.
  const auto r = run_config(load_config(cfg("dissertation/ch5-case1-notch.json")));
  ASSERT_EQ(r.moves.size(), 2u);
  EXPECT_NEAR(r.moves[0].t_start, 1.04e-3, 1e-9);
  EXPECT_NEAR(r.moves[1].t_start, 21.04e-3, 1e-9);
  // Held at x_high during the bouncing CHARGE input (15..20 ms), within 0.5 % of 44 um.
  for (size_t i = 0; i < r.trace.size(); ++i)
    if (r.trace.t[i] > 15e-3 && r.trace.t[i] < 20e-3) {
      ASSERT_NEAR(r.trace.x[i], 44e-6, 0.22e-6) << r.trace.t[i];
    }
}

TEST(Sim, BaseVibrationIsRejectedByThePiLoop) {
  // Fig. 5.10: 200 Hz, 5 um p-p from release; the open-loop travel moves with the base, the
  // closed loop attenuates it by |S(j 2pi 200 Hz)|. By hand: below resonance G ~ 1 and the notch
  // ~ 1, so L ~ 0.296 |z-0.7|/|z-1| at wT = 0.0251 rad = 3.55 at -85 deg, |S| = 1/|1+L| = 0.27.
  // (The dissertation calls the residual "negligible"; see docs/reproduction.md.)
  auto pp = [](const piezo::sim::SimResult& r, double t0, double t1) {
    double lo = 1, hi = -1;
    for (size_t i = 0; i < r.trace.size(); ++i)
      if (r.trace.t[i] >= t0 && r.trace.t[i] <= t1) lo = std::min(lo, r.trace.x_travel[i]), hi = std::max(hi, r.trace.x_travel[i]);
    return hi - lo;
  };
  const auto open = run_config(load_config(cfg("dissertation/ch5-case3-open.json")));
  const auto notch = run_config(load_config(cfg("dissertation/ch5-case3-notch.json")));
  const double t_rel = notch.moves.at(1).t_start;
  EXPECT_NEAR(pp(open, t_rel + 15e-3, t_rel + 20e-3), 5e-6, 0.5e-6);
  EXPECT_NEAR(pp(notch, t_rel + 5e-3, t_rel + 20e-3) / 5e-6, 0.27, 0.06);
}

TEST(Sim, AmplifierSinkCurrentLimitHolds) {
  // A 20 us open-loop release would need > 60 A; the amplifier sinks at most 25 A (ch. 7).
  const auto r = run_config(load_config(cfg("dissertation/ch5-case2-open.json"), {"reference.t_tail=20us"}));
  const double i_min = *std::min_element(r.trace.i.begin(), r.trace.i.end());
  EXPECT_NEAR(i_min, -25.0, 1e-9);
  EXPECT_GT(r.stats.current_limited, 0);
}

TEST(Sim, UnstableLoopStopsEarlyAsDiverged) {
  const auto sc = load_config(cfg("default.json"),
                                {"controller.tf=\"5 (z-0.7)/(z-1)\"", "chain.dac.bits=0", "chain.adc.bits=0",
                                 "chain.amplifier.v_out_min=-1e4", "chain.amplifier.v_out_max=1e4",
                                 "chain.amplifier.i_source_max=0", "chain.amplifier.i_sink_max=0"});
  const auto r = run_config(sc);
  EXPECT_EQ(r.status, piezo::sim::Status::diverged);
  EXPECT_LT(r.t_end_reached, 5e-3) << r.message;
  EXPECT_NE(r.message.find("diverged at t ="), std::string::npos);
}

TEST(Sim, OutputGridIsUniformAndIndependentOfSteps) {
  const auto r = run_config(load_config(cfg("default.json"), {"simulation.output_dt=7us", "simulation.t_end=1ms"}));
  ASSERT_EQ(r.trace.size(), 143u);  // 0, 7, ..., 994 us
  for (size_t i = 0; i < r.trace.size(); ++i) ASSERT_NEAR(r.trace.t[i], 7e-6 * static_cast<double>(i), 1e-15);
}

TEST(Sim, ExternalForceDeflectsByFOverK) {
  // At 0 V and rest, m x'' = -k x + F: a 90 N load on k = 90 N/um gives exactly 1 um (eq. 5.2).
  // Ramped in over 1 ms (pwl force, integrator restarted at each breakpoint) and also as a step.
  const std::string dir = ::testing::TempDir();
  { std::ofstream(dir + "/force.csv") << "t,F\n0,0\n1e-3,90\n"; }
  for (const std::string& force : {"{\"type\":\"pwl\",\"file\":\"" + dir + "/force.csv\"}",
                                  std::string("{\"type\":\"step\",\"t\":\"0.5ms\",\"value\":\"90N\"}")}) {
    const auto sc = load_config(cfg("default.json"), {"reference={\"type\":\"step\",\"x1\":0}",
                                                        "controller={\"type\":\"open_loop\"}",
                                                        "disturbance.force=" + force, "simulation.t_end=30ms"});
    const auto r = run_config(sc);
    EXPECT_NEAR(r.trace.x.back(), 1e-6, 1e-9) << force;  // b = 550 N s/m: decayed by e^-10 at 30 ms
  }
}

TEST(Sim, ComputationDelayEventCvodeMatchesExact) {
  // The MCU's 7.74 us from ADC sample to DAC update (ch. 6): an event inside every sample
  // interval where both integrators stop and the held input changes. CVODE = exact to 1e-6 of the
  // stroke, and the delay shifts the trace (by more than 1e-3 of the stroke) against tau = 0.
  const auto tight = with(kLinear, {"simulation.rtol=1e-10", "simulation.atol=1e-12", "controller.computation_delay=7.74us"});
  const auto sc_cv_cf = load_config(cfg("default.json"), tight);
  const auto& sc_cv = sc_cv_cf.scenario;
  const auto sc_ex_cf = load_config(cfg("default.json"), with(tight, {"simulation.integrator=exact"}));
  const auto sc_0_cf = load_config(cfg("default.json"), with(kLinear, {"simulation.integrator=exact"}));
  EXPECT_DOUBLE_EQ(sc_cv.controller.computation_delay(), 7.74e-6);
  const auto cv = run_config(sc_cv_cf), ex = run_config(sc_ex_cf), ex0 = run_config(sc_0_cf);
  ASSERT_EQ(cv.status, piezo::sim::Status::ok) << cv.message;
  ASSERT_EQ(cv.trace.size(), ex.trace.size());
  const double stroke = sc_cv.actuator.stroke;
  EXPECT_LT(max_sample_diff(cv.trace, ex.trace, 1), 1e-6 * stroke);
  EXPECT_GT(max_sample_diff(ex.trace, ex0.trace, 1), 1e-3 * stroke);
  // More than one sample is refused by the loader with the field named.
  EXPECT_THROW(load_config(cfg("default.json"), {"controller.computation_delay=25us"}), std::runtime_error);
}

TEST(Sim, ExplicitOptionsOverrideTheScenarios) {
  // simulate(sc, opt, out) runs with opt, not sc_cf.sim: a 2 ms run on a 10 us grid has 201 rows.
  const auto sc_cf = load_config(cfg("default.json"));
  const auto& sc = sc_cf.scenario;
  piezo::sim::SimOptions opt = sc_cf.sim;
  opt.t_end = 2e-3;
  opt.output_dt = 10e-6;
  opt.max_step = 5e-6;
  opt.max_order = 3;
  opt.initial_step = 1e-8;
  piezo::sim::SimResult r;
  simulate(sc, opt, r);
  ASSERT_EQ(r.status, piezo::sim::Status::ok) << r.message;
  EXPECT_EQ(r.trace.size(), 201u);
  // max_step 5 us: at least 4 steps per 20 us sample interval over 2 ms.
  EXPECT_GE(r.stats.integrator.steps, 400);
  opt.max_order = 7;
  EXPECT_THROW(simulate(sc, opt, r), std::invalid_argument);
}

namespace {
// The ch. 5 open-loop release with a 20 us tail, shortened to 3 ms: the sink limit (25 A) is
// active for a while after the release at 2 ms (ch. 7.3.1, Fig. 7.4).
const std::vector<std::string> kLimited = {"reference.t_tail=20us", "reference.t_lead=1ms", "reference.t_hold=1ms",
                                           "simulation.t_end=3ms", "chain.adc.bits=0", "chain.dac.bits=0"};

// Times of the output rows where the trace enters or leaves the limit (|I| at the limit).
std::vector<double> limit_edges(const piezo::sim::Trace& tr, double limit) {
  std::vector<double> e;
  bool at = false;
  for (size_t i = 0; i < tr.size(); ++i) {
    const bool now = std::fabs(tr.i[i] + limit) < 1e-9;
    if (now != at) e.push_back(tr.t[i]);
    at = now;
  }
  return e;
}
}  // namespace

TEST(Sim, CvodeLimitCornersMatchAFineFixedStepReference) {
  // Issue 12, item 5: CVODE locates the sink-limit crossings as roots (a restart at each corner);
  // the reference is RK4 with a 5 ns fixed step and the clamp inside the right-hand side. The
  // corners land within one 1 us output step and the travel agrees to 1e-4 of the stroke.
  const auto cv_cf = load_config(cfg("dissertation/ch5-case2-open.json"), kLimited);
  const auto rk_cf = load_config(cfg("dissertation/ch5-case2-open.json"),
                                 with(kLimited, {"simulation.integrator=rk4", "simulation.max_step=5ns"}));
  const auto cv = run_config(cv_cf), rk = run_config(rk_cf);
  ASSERT_EQ(cv.status, piezo::sim::Status::ok) << cv.message;
  ASSERT_EQ(rk.status, piezo::sim::Status::ok) << rk.message;
  ASSERT_EQ(cv.trace.size(), rk.trace.size());
  EXPECT_GE(cv.stats.integrator.limit_corners, 2);  // into the limit and out of it
  const auto ec = limit_edges(cv.trace, 25.0), er = limit_edges(rk.trace, 25.0);
  ASSERT_GE(er.size(), 2u);
  ASSERT_EQ(ec.size(), er.size());
  for (size_t i = 0; i < ec.size(); ++i) EXPECT_LE(std::fabs(ec[i] - er[i]), 1e-6 + 1e-12) << "edge " << i;
  EXPECT_LT(max_sample_diff(cv.trace, rk.trace, 1), 1e-4 * cv_cf.scenario.actuator.stroke);
  const double i_min = *std::min_element(cv.trace.i.begin(), cv.trace.i.end());
  EXPECT_NEAR(i_min, -25.0, 1e-9);
}

TEST(Sim, CvodeRemainderMatchesExactOnTheLinearCase2LoopAndRk4AtTheLimit) {
  // The remainder formulation (docs/model.md, "CVODE formulation"): on the linear ch. 5 case-2
  // loop CVODE integrates w = y - phi = 0, keeps its history across the DAC changes and agrees
  // with the exact path to 1e-6 of the stroke at the default tolerances.
  const std::vector<std::string> lin = {"chain.adc.bits=0", "chain.dac.bits=0"};
  const auto cv_cf = load_config(cfg("dissertation/ch5-case2-notch.json"), lin);
  const auto ex_cf = load_config(cfg("dissertation/ch5-case2-notch.json"), with(lin, {"simulation.integrator=exact"}));
  const auto cv = run_config(cv_cf), ex = run_config(ex_cf);
  ASSERT_EQ(cv.status, piezo::sim::Status::ok) << cv.message;
  ASSERT_EQ(cv.trace.size(), ex.trace.size());
  EXPECT_EQ(cv.stats.current_limited, 0);
  EXPECT_LT(max_sample_diff(cv.trace, ex.trace, 1), 1e-6 * cv_cf.scenario.actuator.stroke);
  EXPECT_LE(cv.stats.integrator.restarts, 2);
  EXPECT_LT(cv.stats.integrator.steps, 2 * cv.stats.samples);  // about one step per sample
  // Where the limit is active (ch. 7.3.1, the 7224's 25 A sink limit after the release) w carries
  // the limited part; against the 5 ns RK4 reference to 1e-4 of the stroke.
  const auto lim_cf = load_config(cfg("dissertation/ch7-branch-off.json"));
  const auto rk_cf = load_config(cfg("dissertation/ch7-branch-off.json"),
                                 {"simulation.integrator=rk4", "simulation.max_step=5ns"});
  const auto lim = run_config(lim_cf), rk = run_config(rk_cf);
  ASSERT_EQ(lim.status, piezo::sim::Status::ok) << lim.message;
  ASSERT_EQ(rk.status, piezo::sim::Status::ok) << rk.message;
  ASSERT_EQ(lim.trace.size(), rk.trace.size());
  EXPECT_GE(lim.stats.integrator.limit_corners, 2);
  EXPECT_GT(lim.stats.current_limited, 0);
  EXPECT_LT(max_sample_diff(lim.trace, rk.trace, 1), 1e-4 * lim_cf.scenario.actuator.stroke);
}

TEST(Sim, CvodeCarriesABaseVibrationThroughTheDacChanges) {
  // Case 3: the base vibration drives the sensor filter from the release on. CVODE keeps its
  // history across DAC changes there too (the base input stays at its anchor value in u0, so
  // w' is continuous); tight tolerances run through and agree with the defaults.
  const auto a = load_config(cfg("dissertation/ch5-case3-lag.json"), {"simulation.t_end=24ms"});
  const auto b = load_config(cfg("dissertation/ch5-case3-lag.json"),
                             {"simulation.t_end=24ms", "simulation.rtol=1e-9", "simulation.atol=1e-11"});
  const auto ra = run_config(a), rb = run_config(b);
  ASSERT_EQ(ra.status, piezo::sim::Status::ok) << ra.message;
  ASSERT_EQ(rb.status, piezo::sim::Status::ok) << rb.message;
  EXPECT_LE(rb.stats.integrator.restarts, 3);
  EXPECT_LT(max_sample_diff(ra.trace, rb.trace, 1), 1e-6 * a.scenario.actuator.stroke);
}

TEST(Sim, ExactPathRefusesWhereALimitBecomesActiveAndAutoHandsOver) {
  const auto ex = run_config(load_config(cfg("dissertation/ch5-case2-open.json"), with(kLimited, {"simulation.integrator=exact"})));
  EXPECT_EQ(ex.status, piezo::sim::Status::refused);
  EXPECT_NE(ex.message.find("current limit becomes active at t = 2"), std::string::npos) << ex.message;
  // auto: exact before the release, CVODE through the limited stretch, exact again afterwards;
  // the travel equals CVODE's (same tolerances) to 1e-5 of the stroke.
  const auto au_cf = load_config(cfg("dissertation/ch5-case2-open.json"), with(kLimited, {"simulation.integrator=auto"}));
  const auto au = run_config(au_cf);
  const auto cv = run_config(load_config(cfg("dissertation/ch5-case2-open.json"), kLimited));
  ASSERT_EQ(au.status, piezo::sim::Status::ok) << au.message;
  EXPECT_GE(au.stats.handovers, 1);
  EXPECT_GT(au.stats.segments_exact, 10 * au.stats.segments_cvode);
  EXPECT_GT(au.stats.segments_cvode, 0);
  // Given and used (Ceres' *_given / *_used): auto took both paths, cvode only CVODE, exact
  // only the exact path (until its refusal).
  EXPECT_EQ(au.integrator, (piezo::solvers::Resolved{"auto", "exact+cvode"}));
  EXPECT_EQ(cv.integrator, (piezo::solvers::Resolved{"cvode", "cvode"}));
  EXPECT_EQ(ex.integrator, (piezo::solvers::Resolved{"exact", "exact"}));
  // Without the current limit nothing hands over: auto is the exact path throughout.
  const auto free_run = run_config(load_config(cfg("dissertation/ch5-case2-open.json"), {"simulation.integrator=auto"}));
  ASSERT_EQ(free_run.status, piezo::sim::Status::ok) << free_run.message;
  EXPECT_EQ(free_run.stats.segments_cvode, 0);
  EXPECT_EQ(free_run.integrator.used, "exact");
  EXPECT_LT(max_sample_diff(au.trace, cv.trace, 1), 1e-5 * au_cf.scenario.actuator.stroke);
  EXPECT_EQ(au.stats.current_limited, cv.stats.current_limited);
  // Without a limit, auto is the exact path, bit for bit.
  const auto lin_au = run_config(load_config(cfg("default.json"), with(kLinear, {"simulation.integrator=auto"})));
  const auto lin_ex = run_config(load_config(cfg("default.json"), with(kLinear, {"simulation.integrator=exact"})));
  EXPECT_EQ(lin_au.stats.segments_cvode, 0);
  EXPECT_EQ(max_sample_diff(lin_au.trace, lin_ex.trace, 1), 0.0);
}

namespace {
double trapz(const std::vector<double>& t, const std::vector<double>& a, const std::vector<double>& b, double t0) {
  double s = 0.0;
  for (size_t i = 1; i < t.size(); ++i)
    if (t[i - 1] >= t0) s += 0.5 * (t[i] - t[i - 1]) * (a[i - 1] * b[i - 1] + a[i] * b[i]);
  return s;
}
}  // namespace

TEST(Sim, DischargeBranchFigure79) {
  // Ch. 7.3.2, Fig. 7.9: 50 uF, 150 V, 100 us amplifier tail, one 1 Ohm branch after 15 us.
  // Dissertation: ~160 us instead of ~280 us, ~150 A branch peak, amplifier within its sink
  // limit (text: < 20 A), < 1 J dissipated. Tolerances: +-20 % on the time (issue 12), the peak is
  // Vc(15 us)/1 Ohm (> 140 A: the amplifier removed < 5 % of the charge in 15 us).
  const auto cf = load_config(cfg("dissertation/ch7-branch-on.json"));
  const auto r = run_config(cf);
  ASSERT_EQ(r.status, piezo::sim::Status::ok) << r.message;
  const auto& m = r.metrics.at(1);
  ASSERT_TRUE(m.t_discharge && m.i_branch_peak && m.i_amp_peak && m.energy_branch);
  EXPECT_NEAR(*m.t_discharge, 160e-6, 0.2 * 160e-6);
  EXPECT_GT(*m.i_branch_peak, 140.0);
  EXPECT_LT(*m.i_branch_peak, 150.0);
  EXPECT_GE(*m.i_amp_peak, -25.0 - 1e-9);
  EXPECT_LT(*m.energy_branch, 1.0);
  // Capacitor energy balance after RELEASE (T is 0.01 N/V: the motion's share is < 1e-6 J):
  // 1/2 C (V0^2 - V_end^2) = int Vc i_branch dt - int Vc i_amp dt, to 0.5 % (trapezoid rule on
  // the 0.5 us grid, 147 A decaying with R_1 C = 50 us).
  const auto& tr = r.trace;
  const double C = cf.scenario.actuator.C, t0 = m.t_start;
  size_t k0 = 0;
  while (tr.t[k0] < t0) ++k0;
  const double e_cap = 0.5 * C * (tr.vc[k0] * tr.vc[k0] - tr.vc.back() * tr.vc.back());
  const double e_out = *m.energy_branch - trapz(tr.t, tr.vc, tr.i_amp, t0);
  EXPECT_NEAR(e_out, e_cap, 5e-3 * e_cap);
}

TEST(Sim, WithoutTheBranchTheSinkLimitSetsTheDischarge) {
  // The same without the branch: the amplifier sinks 25 A for C (150 V - 25 V) / 25 A = 250 us
  // (dVc/dt = -25 A / C exactly while limited), then Vc decays through R_damp towards the 0 V
  // target: 25 V -> 3 V takes R C ln(25/3) = 106 us. The dissertation's ~280 us (Fig. 7.9(b),
  // read "150 V to 0 V" from a sketch that states no damping resistor) is shorter: see
  // docs/model.md, chapter 7.
  const auto cf = load_config(cfg("dissertation/ch7-branch-off.json"));
  const auto r = run_config(cf);
  ASSERT_EQ(r.status, piezo::sim::Status::ok) << r.message;
  const auto& tr = r.trace;
  const double C = cf.scenario.actuator.C, RC = cf.scenario.actuator.R * C;
  double t_in = -1, t_out = -1, t_3v = -1;
  for (size_t i = 0; i < tr.size(); ++i) {
    const bool lim = std::fabs(tr.i_amp[i] + 25.0) < 1e-9;
    if (lim && t_in < 0) t_in = tr.t[i];
    if (!lim && t_in >= 0 && t_out < 0) t_out = tr.t[i];
    if (t_out >= 0 && t_3v < 0 && tr.vc[i] <= 3.0) t_3v = tr.t[i];
  }
  ASSERT_GT(t_out, t_in);
  double v_in = 0;
  for (size_t i = 0; i < tr.size(); ++i)
    if (tr.t[i] == t_in) v_in = tr.vc[i];
  EXPECT_NEAR(t_out - t_in, C * (v_in - 25.0) / 25.0, 1.5e-6);  // one 0.5 us row + the 300 kHz stage
  EXPECT_NEAR(t_3v - t_out, RC * std::log(25.0 / 3.0), 2e-6);
}

TEST(Sim, DischargeTimeIsReportedForEveryRelease) {
  // t_discharge_s is one field for the branch-on/off comparison of Fig. 7.9: without a branch the
  // release reports it too (25 A for C (150 V - 25 V) / 25 A = 250 us, then R C ln(25/3) = 106 us
  // through R_damp, plus the ramp's first microseconds), the charge does not, and a release that
  // never gets below 2 % of its start voltage reports NaN (null in the JSON).
  const auto off = run_config(load_config(cfg("dissertation/ch7-branch-off.json")));
  ASSERT_EQ(off.status, piezo::sim::Status::ok) << off.message;
  ASSERT_EQ(off.metrics.size(), 2u);
  EXPECT_FALSE(off.metrics.at(0).t_discharge);
  EXPECT_FALSE(off.metrics.at(1).i_branch_peak);
  ASSERT_TRUE(off.metrics.at(1).t_discharge);
  EXPECT_NEAR(*off.metrics.at(1).t_discharge, 366e-6, 2e-6);
  const auto on = run_config(load_config(cfg("dissertation/ch7-branch-on.json")));
  ASSERT_TRUE(on.metrics.at(1).t_discharge);
  EXPECT_NEAR(*on.metrics.at(1).t_discharge, 149.5e-6, 1e-6);
  const auto j = piezo::io::to_json(off.metrics.at(1));
  EXPECT_NEAR(j.at("t_discharge_s").get<double>(), *off.metrics.at(1).t_discharge, 0.0);
  // 44 -> 4 um: Vc ends near 13.6 V, never at 2 % of 150 V.
  const auto ch5 = run_config(load_config(cfg("dissertation/ch5-case2-open.json")));
  ASSERT_TRUE(ch5.metrics.back().t_discharge);
  EXPECT_TRUE(std::isnan(*ch5.metrics.back().t_discharge));
  EXPECT_TRUE(piezo::io::to_json(ch5.metrics.back()).at("t_discharge_s").is_null());
}

TEST(Sim, TheDischargeWithoutTheBranchNeedsMoreThanAHard25ALimit) {
  // Fig. 7.9(b)'s ~280 us (150 V -> 0 V without the branch): 50 uF x 150 V = 7.5 mC cannot leave
  // in 280 us through a hard 25 A limit (>= 300 us to 0 V, 294 us to 3 V), with or without
  // R_damp. Either reading fits as well: no R_damp at the hard limit (295.1 us to 3 V) or
  // R_damp kept with a dissipation-power clamp (3.75 kW up to 40 A): 284.7 us.
  const auto hard = run_config(load_config(cfg("dissertation/ch7-branch-off.json"), {"actuator.R=0.01Ohm"}));
  const auto clamp = run_config(load_config(cfg("dissertation/ch7-branch-off-power-clamp.json")));
  ASSERT_EQ(clamp.status, piezo::sim::Status::ok) << clamp.message;
  const double q = 50e-6 * 150.0 * 0.98;  // charge to 3 V
  EXPECT_GT(*hard.metrics.at(1).t_discharge, q / 25.0);
  EXPECT_NEAR(*hard.metrics.at(1).t_discharge, 295.1e-6, 1e-6);
  EXPECT_NEAR(*clamp.metrics.at(1).t_discharge, 284.7e-6, 1e-6);
  EXPECT_NEAR(clamp.metrics.at(1).i_peak, -40.0, 1e-6);  // the envelope's low-voltage end
}

TEST(Sim, DcSupplyBehindAnIsolationSwitchDischargesThroughTheBranchAlone) {
  // Fig. 7.10: the isolation switch opens at RELEASE (I_driver = 0), the branch closes 15 us
  // later: Vc = V0 exp(-(t - t_close) / (R_1 C)) exactly (T ~ 0), so 2 % is reached at
  // 15 us + R_1 C ln 50 = 210.6 us.
  const auto cf = load_config(cfg("dissertation/ch7-branch-on.json"), {"chain.driver=dc_supply"});
  const auto r = run_config(cf);
  ASSERT_EQ(r.status, piezo::sim::Status::ok) << r.message;
  const auto& m = r.metrics.at(1);
  ASSERT_TRUE(m.t_discharge);
  const double RC = 1.0 * cf.scenario.actuator.C;
  EXPECT_NEAR(*m.t_discharge, 15e-6 + RC * std::log(50.0), 0.2e-6);
  EXPECT_NEAR(*m.i_amp_peak, 0.0, 1e-12);
  // All of 1/2 C V0^2 ends in the branch (less the 2e-10 J left at the end).
  EXPECT_NEAR(*m.energy_branch, 0.5 * cf.scenario.actuator.C * 150.0 * 150.0, 2e-3);
}

TEST(Sim, BranchesAreRefusedByTheExactPathAndCheckedByTheLoader) {
  const auto ex = run_config(load_config(cfg("dissertation/ch7-branch-on.json"), {"simulation.integrator=exact"}));
  EXPECT_EQ(ex.status, piezo::sim::Status::refused);
  EXPECT_NE(ex.message.find("a discharge branch closes"), std::string::npos) << ex.message;
  const auto au = run_config(load_config(cfg("dissertation/ch7-branch-on.json"), {"simulation.integrator=auto"}));
  const auto cv = run_config(load_config(cfg("dissertation/ch7-branch-on.json")));
  ASSERT_EQ(au.status, piezo::sim::Status::ok) << au.message;
  EXPECT_NEAR(*au.metrics.at(1).t_discharge, *cv.metrics.at(1).t_discharge, 0.1e-6);
  EXPECT_NE(error_of([] { load_config(cfg("dissertation/ch7-branch-on.json"), {"chain.branches[0].delay=3ms"}); })
                .find("chain.branches[0].delay"),
            std::string::npos);
}

TEST(Sim, Ppa120xlPeakCurrentsOfChapter731) {
  // Ch. 7.3.1: -51 A for an actuation completed in 270 us, -81 A for 200 us (the dissertation's
  // validated PPA120XL model); the issue's aim is +-15 % with a plausible parameter set. With
  // T = 53.43 N/V (the blocked-force rule scaled by the PPA40L's identified-to-datasheet ratio)
  // and the recalibrated m_total 0.8 kg: -49.1 A (-3.7 %) and -81.8 A (+0.9 %); docs/model.md.
  // (T = 62 N/V, m_total 0.7 kg gave -56.9 A and -83.0 A.)
  const auto a = run_config(load_config(cfg("dissertation/ch7-ppa120xl-270us.json")));
  const auto b = run_config(load_config(cfg("dissertation/ch7-ppa120xl-200us.json")));
  EXPECT_NEAR(a.metrics.at(1).t_sw, 270e-6, 1e-6);
  EXPECT_NEAR(b.metrics.at(1).t_sw, 200e-6, 1e-6);
  EXPECT_NEAR(a.metrics.at(1).i_peak, -51.0, 0.15 * 51.0);
  EXPECT_NEAR(b.metrics.at(1).i_peak, -81.0, 0.15 * 81.0);
  EXPECT_NEAR(a.metrics.at(1).i_peak, -49.09, 0.1);
  // Eq. 7.2: E_piezo = 1/2 C V^2 = 1/2 * 51 uF * (150 V)^2 = 0.574 J (the docs once said 0.56).
  const auto pa = load_config(cfg("dissertation/ch7-ppa120xl-270us.json"));
  EXPECT_NEAR(0.5 * pa.scenario.actuator.C * 150.0 * 150.0, 0.574, 5e-4);
  EXPECT_NEAR(b.metrics.at(1).i_peak, -81.77, 0.1);
  // With the -20 A sinking limit the text gives for its "fastest actuation ... 1 ms" (ch. 7.3.1)
  // a 1 ms tail stays off the limit; the fastest tail that does is ~801 us (t_sw ~779 us):
  // 810 us stays off, 790 us runs into it, and so does 600 us.
  const auto c = run_config(load_config(cfg("dissertation/ch7-ppa120xl-1ms-limited.json")));
  const auto c9 = run_config(load_config(cfg("dissertation/ch7-ppa120xl-1ms-limited.json"), {"reference.t_tail=810us"}));
  const auto c8 = run_config(load_config(cfg("dissertation/ch7-ppa120xl-1ms-limited.json"), {"reference.t_tail=790us"}));
  const auto d = run_config(load_config(cfg("dissertation/ch7-ppa120xl-1ms-limited.json"), {"reference.t_tail=600us"}));
  EXPECT_EQ(c.stats.current_limited, 0);
  EXPECT_EQ(c9.stats.current_limited, 0);
  EXPECT_GT(c8.stats.current_limited, 0);
  EXPECT_NEAR(c9.metrics.at(1).t_sw, 0.79e-3, 0.02e-3);
  EXPECT_GT(d.stats.current_limited, 0);
  EXPECT_NEAR(*std::min_element(d.trace.i.begin(), d.trace.i.end()), -20.0, 1e-9);
}

TEST(Sim, VoltageDependentSinkLimitFollowsTheEnvelope) {
  // Ch. 7.1 (Fig. 7.1(a)): limits that depend on the output voltage. Envelope: sink 10 A at 0 V
  // rising linearly to 25 A at 150 V. On every row where the amplifier is at its sink limit the
  // current equals the envelope at that row's V_amp; CVODE and the RK4 reference agree to 1e-4
  // of the stroke, as for the constant limit.
  const auto env = with(kLimited, {R"(chain.amplifier.envelope=[{"v":"0V","i_source":"40A","i_sink":"10A"},{"v":"150V","i_source":"40A","i_sink":"25A"}])"});
  const auto cf = load_config(cfg("dissertation/ch5-case2-open.json"), env);
  const auto rk_cf = load_config(cfg("dissertation/ch5-case2-open.json"),
                                 with(env, {"simulation.integrator=rk4", "simulation.max_step=5ns"}));
  const auto r = run_config(cf), rk = run_config(rk_cf);
  ASSERT_EQ(r.status, piezo::sim::Status::ok) << r.message;
  ASSERT_GT(r.stats.current_limited, 0);
  const auto& tr = r.trace;
  int on = 0;
  for (size_t i = 0; i < tr.size(); ++i) {
    const double lim = -(10.0 + 15.0 * std::clamp(tr.v_amp[i], 0.0, 150.0) / 150.0);
    EXPECT_GE(tr.i_amp[i], lim - 1e-9) << "t = " << tr.t[i];
    if (std::fabs(tr.i_amp[i] - lim) < 1e-9) ++on;
  }
  EXPECT_GT(on, 5);
  EXPECT_LT(max_sample_diff(r.trace, rk.trace, 1), 1e-4 * cf.scenario.actuator.stroke);
  // Bad envelope: one line naming the point.
  EXPECT_NE(error_of([] {
              load_config(cfg("dissertation/ch5-case2-open.json"),
                          {R"(chain.amplifier.envelope=[{"v":"100V","i_source":"40A","i_sink":"10A"},{"v":"50V","i_source":"40A","i_sink":"25A"}])"});
            }).find("chain.amplifier.envelope[1].v"),
            std::string::npos);
}

TEST(Sim, CurrentChoppingAtAHighSinkSlew) {
  // Ch. 7.3.1, Fig. 7.4(b): with the chopping model on (0.09 A/us linearised slew), a 300 us tail
  // on the PPA120XL trips once when the sink current reaches 23 A; from then on the amplifier
  // sinks at most 19/23 of it (-19 A). A 600 us tail slews below the threshold and runs into the
  // plain 25 A limit instead (Fig. 7.4's -25 A, not the -20 A of the 1 ms scenario).
  const auto fast = run_config(load_config(cfg("dissertation/ch7-ppa120xl-1ms-limited.json"),
                                           {"reference.t_tail=300us", "chain.amplifier.chop_slew=0.09A/us", "chain.amplifier.i_sink_max=25A"}));
  const auto slow = run_config(load_config(cfg("dissertation/ch7-ppa120xl-1ms-limited.json"),
                                           {"reference.t_tail=600us", "chain.amplifier.chop_slew=0.09A/us", "chain.amplifier.i_sink_max=25A"}));
  ASSERT_EQ(fast.status, piezo::sim::Status::ok) << fast.message;
  EXPECT_EQ(fast.stats.chops, 1);
  EXPECT_EQ(slow.stats.chops, 0);
  const auto& tr = fast.trace;
  const double i_min = *std::min_element(tr.i_amp.begin(), tr.i_amp.end());
  EXPECT_GT(i_min, -23.0 - 0.5);  // 23 A plus at most one 1 us sample of slew
  EXPECT_LT(i_min, -22.0);
  // The trip: the row where the current jumps back by more than 1 A; from there on the current
  // stays at or above the chopped limit (-19/23 x 23..23.5 A) and sits on it for a while.
  size_t k = 1;
  while (k < tr.size() && tr.i_amp[k] < tr.i_amp[k - 1] + 1.0) ++k;
  ASSERT_LT(k, tr.size());
  const double cap = tr.i_amp[k];
  EXPECT_NEAR(cap, -19.0, 0.5);
  int on = 0;
  for (size_t i = k; i < tr.size(); ++i) {
    EXPECT_GE(tr.i_amp[i], cap - 1e-9) << tr.t[i];
    on += std::fabs(tr.i_amp[i] - cap) < 1e-9;
  }
  EXPECT_GT(on, 10);
  EXPECT_NEAR(*std::min_element(slow.trace.i_amp.begin(), slow.trace.i_amp.end()), -25.0, 1e-9);
}

TEST(Sim, ZeroOutputImpedanceLeavesTheCase2NotchRunUnchanged) {
  // r_out = l_out = 0 (explicit) is the run without the keys, row for row.
  const auto a = run_config(load_config(cfg("dissertation/ch5-case2-notch.json")));
  const auto b = run_config(load_config(cfg("dissertation/ch5-case2-notch.json"),
                                        {"chain.amplifier.r_out=0", "chain.amplifier.l_out=0"}));
  ASSERT_EQ(a.status, piezo::sim::Status::ok) << a.message;
  ASSERT_EQ(a.trace.size(), b.trace.size());
  EXPECT_EQ(a.stats.current_limited, 0);
  for (size_t i = 0; i < a.trace.size(); ++i) {
    ASSERT_EQ(a.trace.x[i], b.trace.x[i]) << i;
    ASSERT_EQ(a.trace.i[i], b.trace.i[i]) << i;
  }
  EXPECT_EQ(a.metrics.at(1).t_sw, b.metrics.at(1).t_sw);
}

TEST(Sim, AmplifierOutputImpedanceBarelyMovesTheCase2Switching) {
  // Ch. 7.1: 5.3 mOhm + 0.95 uH. L/R ~ 0.95 us is far below the 20 us sample and the 300 kHz
  // stage's 0.53 us sits next to it; r_out adds 0.5 % to R_damp = 1 Ohm. The switching time moves
  // by well under 1 % (measured below); CVODE agrees with the exact path to 1e-6 of the stroke.
  const std::vector<std::string> zout = {"chain.amplifier.r_out=5.3mOhm", "chain.amplifier.l_out=0.95uH"};
  const auto base = run_config(load_config(cfg("dissertation/ch5-case2-notch.json")));
  const auto z = run_config(load_config(cfg("dissertation/ch5-case2-notch.json"), zout));
  ASSERT_EQ(z.status, piezo::sim::Status::ok) << z.message;
  const double t0 = base.metrics.at(1).t_sw, t1 = z.metrics.at(1).t_sw;
  RecordProperty("t_sw_base_us", std::to_string(t0 * 1e6));
  RecordProperty("t_sw_zout_us", std::to_string(t1 * 1e6));
  EXPECT_LT(std::fabs(t1 - t0), 0.01 * t0);
  // Measured: 305.38 us -> 305.05 us (-0.33 us, -0.11 %). The run is deterministic (CVODE = exact
  // path to ~1e-12 of the stroke, below); +-0.1 us, a third of the shift, leaves room for rounding
  // in other builds and still fails if the impedance dropped out of the loop.
  EXPECT_NEAR(t1 - t0, -0.33e-6, 0.1e-6);
  // Exact path vs CVODE with the inductor state, linear loop (ideal converters).
  const std::vector<std::string> lin = with(zout, {"chain.adc.bits=0", "chain.dac.bits=0"});
  const auto cv_cf = load_config(cfg("dissertation/ch5-case2-notch.json"), lin);
  const auto ex_cf = load_config(cfg("dissertation/ch5-case2-notch.json"), with(lin, {"simulation.integrator=exact"}));
  const auto cv = run_config(cv_cf), ex = run_config(ex_cf);
  ASSERT_EQ(cv.status, piezo::sim::Status::ok) << cv.message;
  ASSERT_EQ(ex.status, piezo::sim::Status::ok) << ex.message;
  ASSERT_EQ(cv.trace.size(), ex.trace.size());
  EXPECT_LT(max_sample_diff(cv.trace, ex.trace, 1), 1e-6 * cv_cf.scenario.actuator.stroke);
  // And on the quantised loop (the run above) against the exact path.
  const auto zx = run_config(load_config(cfg("dissertation/ch5-case2-notch.json"),
                                         with(zout, {"simulation.integrator=exact"})));
  ASSERT_EQ(zx.status, piezo::sim::Status::ok) << zx.message;
  ASSERT_EQ(z.trace.size(), zx.trace.size());
  EXPECT_LT(max_sample_diff(z.trace, zx.trace, 1), 1e-6 * cv_cf.scenario.actuator.stroke);
  std::printf("t_sw %.6g us -> %.6g us with the output impedance (%.3g %%); cvode-exact %.3g / %.3g of the stroke\n",
              t0 * 1e6, t1 * 1e6, 100 * (t1 - t0) / t0,
              max_sample_diff(cv.trace, ex.trace, 1) / cv_cf.scenario.actuator.stroke,
              max_sample_diff(z.trace, zx.trace, 1) / cv_cf.scenario.actuator.stroke);
}

TEST(Sim, OutputInductanceHeldAtTheSinkLimitMatchesTheFixedStepReference) {
  // Ch. 7.3.1 with the 7224's output impedance: after the release the 25 A sink limit holds the
  // inductor current (I' = 0, I = -25 A) and the amplifier leaves the limit where the loop
  // voltage V_amp - R I_lim - Vc turns back (root functions, CVODE restarts at the corners). Against
  // the 5 ns RK4 reference (the mode from the state inside its right-hand side) to 1e-4 of the
  // stroke, as without the impedance; the same 478 limited rows; the exact path refuses at the
  // limit and auto hands over and agrees with CVODE.
  const std::vector<std::string> zout = {"chain.amplifier.r_out=5.3mOhm", "chain.amplifier.l_out=0.95uH"};
  const auto cv_cf = load_config(cfg("dissertation/ch7-branch-off.json"), zout);
  const auto rk_cf = load_config(cfg("dissertation/ch7-branch-off.json"),
                                 with(zout, {"simulation.integrator=rk4", "simulation.max_step=5ns"}));
  const auto cv = run_config(cv_cf), rk = run_config(rk_cf);
  const auto base = run_config(load_config(cfg("dissertation/ch7-branch-off.json")));
  ASSERT_EQ(cv.status, piezo::sim::Status::ok) << cv.message;
  ASSERT_EQ(rk.status, piezo::sim::Status::ok) << rk.message;
  ASSERT_EQ(cv.trace.size(), rk.trace.size());
  const double stroke = cv_cf.scenario.actuator.stroke;
  EXPECT_GE(cv.stats.integrator.limit_corners, 2);
  EXPECT_EQ(cv.stats.current_limited, base.stats.current_limited);
  EXPECT_EQ(cv.stats.current_limited, 478);
  EXPECT_LT(max_sample_diff(cv.trace, rk.trace, 1), 1e-4 * stroke);
  double dvc = 0.0;
  for (size_t i = 0; i < cv.trace.size(); ++i) {
    dvc = std::max(dvc, std::fabs(cv.trace.vc[i] - rk.trace.vc[i]));
    if (cv.trace.i_amp[i] < -24.999) {
      EXPECT_EQ(cv.trace.i_amp[i], -25.0) << i;  // held on the limit
    }
  }
  EXPECT_LT(dvc, 1e-5 * 150.0);  // measured 2.4e-4 V (4.5e-4 V without the impedance)
  EXPECT_LT(std::fabs(cv.metrics.at(1).t_sw - base.metrics.at(1).t_sw), 0.01 * base.metrics.at(1).t_sw);
  const auto ex = run_config(load_config(cfg("dissertation/ch7-branch-off.json"), with(zout, {"simulation.integrator=exact"})));
  EXPECT_EQ(ex.status, piezo::sim::Status::refused);
  const auto au = run_config(load_config(cfg("dissertation/ch7-branch-off.json"), with(zout, {"simulation.integrator=auto"})));
  ASSERT_EQ(au.status, piezo::sim::Status::ok) << au.message;
  ASSERT_EQ(au.trace.size(), cv.trace.size());
  EXPECT_GE(au.stats.handovers, 1);
  EXPECT_LT(max_sample_diff(au.trace, cv.trace, 1), 1e-6 * stroke);
  // The source limit: the ch. 5 case-2 open loop charged in 20 us draws the 40 A for 26 rows.
  const std::vector<std::string> fast = with(zout, {"reference.t_tail=20us", "reference.t_lead=20us", "simulation.t_end=3ms",
                                                    "chain.adc.bits=0", "chain.dac.bits=0"});
  const auto src_cf = load_config(cfg("dissertation/ch5-case2-open.json"), fast);
  const auto src = run_config(src_cf);
  const auto src_rk = run_config(load_config(cfg("dissertation/ch5-case2-open.json"),
                                             with(fast, {"simulation.integrator=rk4", "simulation.max_step=5ns"})));
  ASSERT_EQ(src.status, piezo::sim::Status::ok) << src.message;
  ASSERT_EQ(src.trace.size(), src_rk.trace.size());
  long at_source = 0;
  for (double i : src.trace.i_amp) at_source += i == 40.0 ? 1 : 0;
  EXPECT_EQ(at_source, 26);
  EXPECT_EQ(src.stats.current_limited, 26);
  EXPECT_LT(max_sample_diff(src.trace, src_rk.trace, 1), 1e-4 * src_cf.scenario.actuator.stroke);  // measured 2.0e-11 m
}

// A metrics-only run from the last move of a full run, with its own cache of propagators.
piezo::sim::MetricsRun from_last_move(const piezo::sim::SimResult& full) {
  piezo::sim::MetricsRun lean;
  lean.from = full.moves.back().t_start;
  lean.cache = piezo::sim::make_run_cache();
  return lean;
}

// The metrics-only run's other paths: with the MCU's 7.74 us computation delay the DAC update
// splits every sample interval off the 1 us output grid (the rows after it are projected one by
// one, not as a block), and with 8 A / 5.6 A current limits the amplifier saturates on both moves,
// so auto hands intervals over to CVODE (before the kept rows, where only the limit check runs,
// and after). The metrics, the hand-overs and the rows at a limit are the full run's.
TEST(MetricsOnlyRun, OffGridSegmentsAndHandOversGiveTheFullRunsFigures) {
  const std::vector<std::vector<std::string>> cases = {
      {"simulation.integrator=auto", "controller.computation_delay=7.74us"},
      {"simulation.integrator=auto", "chain.amplifier.i_source_max=8A", "chain.amplifier.i_sink_max=5.6A"}};
  for (const auto& sets : cases) {
    const auto c = load_config(cfg("dissertation/ch5-case2-notch.json"), sets);
    const piezo::sim::SimResult full = piezo::sim::simulate(c.scenario, c.sim);
    ASSERT_EQ(full.metrics.size(), 2u);
    const piezo::sim::MetricsRun lean = from_last_move(full);
    piezo::sim::SimResult r;
    piezo::sim::simulate(c.scenario, c.sim, r, lean);
    ASSERT_EQ(r.status, piezo::sim::Status::ok) << sets.back();
    ASSERT_EQ(r.metrics.size(), 1u);
    const auto& a = full.metrics.back();
    const auto& b = r.metrics.back();
    EXPECT_NEAR(b.t_sw, a.t_sw, 1e-12) << sets.back();
    EXPECT_NEAR(b.rise, a.rise, 1e-12) << sets.back();
    EXPECT_NEAR(b.overshoot_pct, a.overshoot_pct, 1e-9) << sets.back();
    EXPECT_NEAR(b.settling, a.settling, 1e-12) << sets.back();
    EXPECT_NEAR(b.i_peak, a.i_peak, 1e-9 * std::fabs(a.i_peak)) << sets.back();
    EXPECT_EQ(r.stats.handovers, full.stats.handovers) << sets.back();
    EXPECT_EQ(r.stats.current_limited, full.stats.current_limited) << sets.back();
  }
  // The limited case does hand over and saturate (the second case is not the first again).
  const auto lim = load_config(cfg("dissertation/ch5-case2-notch.json"), cases[1]);
  const auto f = piezo::sim::simulate(lim.scenario, lim.sim);
  EXPECT_GT(f.stats.handovers, 0);
  EXPECT_GT(f.stats.current_limited, 100);
}

// A metrics-only run (the tune's co-simulation stage) gives the moves' metrics of the full run:
// the same integrator, events and output grid; rows only from the last move on, seven columns.
TEST(MetricsOnlyRun, SameMetricsAsTheFullRunAndStopsAtAMissedLimit) {
  for (const char* integrator : {"simulation.integrator=auto", "simulation.integrator=exact", "simulation.integrator=cvode"}) {
    const auto c = load_config(cfg("dissertation/ch5-case2-notch.json"), {integrator});
    const piezo::sim::SimResult full = piezo::sim::simulate(c.scenario, c.sim);
    ASSERT_EQ(full.metrics.size(), 2u);
    piezo::sim::MetricsRun lean = from_last_move(full);
    piezo::sim::SimResult r;
    for (int rep = 0; rep < 2; ++rep) {  // the second run reuses the cached propagators
      piezo::sim::simulate(c.scenario, c.sim, r, lean);
      ASSERT_EQ(r.status, piezo::sim::Status::ok) << integrator;
      ASSERT_EQ(r.metrics.size(), 1u);
      const auto& a = full.metrics.back();
      const auto& b = r.metrics.back();
      EXPECT_NEAR(b.t_sw, a.t_sw, 1e-12) << integrator;
      EXPECT_NEAR(b.rise, a.rise, 1e-12) << integrator;
      EXPECT_NEAR(b.overshoot_pct, a.overshoot_pct, 1e-9) << integrator;
      EXPECT_NEAR(b.undershoot_pct, a.undershoot_pct, 1e-9) << integrator;
      EXPECT_NEAR(b.settling, a.settling, 1e-12) << integrator;
      EXPECT_NEAR(b.i_peak, a.i_peak, 1e-9 * std::fabs(a.i_peak)) << integrator;
      EXPECT_TRUE(r.trace.x.empty());
      EXPECT_EQ(r.trace.size(), 20001u);
    }
    // A watch with a rise limit the move misses (305 us t_sw, ~217 us rise): stopped early.
    piezo::metrics::Limits lim;
    lim.rise = 100e-6;
    const auto& mv = full.moves.back();
    piezo::metrics::MissWatch w(mv.t_start, mv.x_start, mv.x_end, lim, c.scenario.metrics);
    lean.watch = &w;
    piezo::sim::simulate(c.scenario, c.sim, r, lean);
    EXPECT_EQ(r.status, piezo::sim::Status::stopped) << integrator;
    EXPECT_STREQ(w.which(), "rise");
    EXPECT_LT(r.t_end_reached, mv.t_start + 400e-6);
    EXPECT_NE(r.message.find("rise limit missed"), std::string::npos) << r.message;
  }
}
}  // namespace sim_cases
