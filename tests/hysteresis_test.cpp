// H(q) of eq. 5.1 as a Maxwell resistive-capacitor model (MRC, dissertation §2.4.2, Fig. 2.18(c)):
// the quasi-static elements, the driven run against an independent implementation
// (scripts/make_hysteresis_data.py, data/hysteresis/), the config round trip, the integrators'
// refusals and the closed loop with H on.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "analysis/loop_analysis.hpp"
#include "fit/loading_curve.hpp"
#include "io/config_loader.hpp"
#include "io/config_writer.hpp"
#include "lti/system.hpp"
#include "model/actuator.hpp"
#include "plant/state_space.hpp"
#include "sim/simulator.hpp"
#include "test_support.hpp"

namespace hysteresis_cases {  // one namespace per file: the unity build of the test program joins files

using namespace piezo;

namespace {

std::string src(const std::string& rel) { return std::string(PIEZO_SOURCE_DIR) + "/" + rel; }

/// Columns of a CSV with one header line.
std::vector<std::vector<double>> read_csv(const std::string& path) {
  std::ifstream f(path);
  EXPECT_TRUE(f.good()) << path;
  std::string line;
  std::getline(f, line);
  std::vector<std::vector<double>> cols;
  while (std::getline(f, line)) {
    std::stringstream ss(line);
    std::string cell;
    for (std::size_t c = 0; std::getline(ss, cell, ','); ++c) {
      if (cols.size() <= c) cols.resize(c + 1);
      cols[c].push_back(std::stod(cell));
    }
  }
  return cols;
}

/// The generator's actuator (PPA40L, m_total 0.2 kg) with its four known elements.
Scenario generator_scenario() {
  std::ifstream f(src("data/hysteresis/elements.json"));
  const auto j = nlohmann::json::parse(f);
  Scenario sc;
  auto& p = sc.actuator;
  const auto& a = j["actuator"];
  p.R = a["R"];
  p.C = a["C"];
  p.T = a["T"];
  p.m = a["m"];
  p.k = a["k"];
  p.b = a["b"];
  p.stroke = a["stroke"];
  p.hysteresis = model::Hysteresis::maxwell;
  for (const auto& e : a["hysteresis"]["elements"]) p.elements.push_back({e["k"], e["v_break"]});
  return sc;
}

}  // namespace

TEST(Maxwell, StaticLoopOfOneElementIsItsParallelogram) {
  // One element (k_h, v): on the virgin branch it sticks up to q = v/k_h, then slips at +v. At
  // V = 150 V after slipping, (q/c) + v = V, so x = T/k (V - v); back at 0 V the element sticks
  // from +v down to -v over 2 v/k_h of charge and then slips at -v: q/c = v, x_rem = T/k v.
  model::ActuatorParams p;
  p.hysteresis = model::Hysteresis::maxwell;
  p.elements = {{1.0e4, 2.0}};
  const double c = p.static_capacitance();
  std::vector<double> s(1, 0.0);
  const double q_top = model::maxwell::static_charge(p.elements, s, c, 0.0, 150.0);
  EXPECT_NEAR(q_top / c, 148.0, 1e-9);
  const double q_rem = model::maxwell::static_charge(p.elements, s, c, 0.0, 0.0);
  EXPECT_NEAR(q_rem / c, 2.0, 1e-9);
  // The width at equal voltage is largest where the falling branch still sticks: 2 v in Vc at
  // most, T/k 2 v = 1.2 um.
  EXPECT_NEAR(model::maxwell::loop_width(p, std::vector<double>{0.0}, 150.0), p.T / p.k * 2.0 * 2.0, 1e-3 * p.T / p.k * 4.0);
  // loaded_to_v_max leaves that remnant.
  p.history = model::HysteresisHistory::loaded_to_v_max;
  const auto s0 = model::maxwell::initial_slips(p);
  EXPECT_NEAR(model::maxwell::voltage(p.elements, s0, q_rem), -2.0, 1e-9);
}

TEST(Maxwell, DrivenReleaseFollowsTheIndependentImplementation) {
  // Issue 19 criterion 1: a slow loading 0 -> 150 V, a 150 us release, rest; the library's CVODE
  // run (explicit stick/slip modes at root functions) against the generator's RK4 with the play
  // operator, within 1 % of the stroke over the whole run.
  const Scenario sc = generator_scenario();
  const auto drive_cols = read_csv(src("data/hysteresis/release-drive.csv"));
  reference::Drive d;
  d.t = drive_cols[0];
  d.v = drive_cols[1];
  d.at = reference::DriveAt::amplifier_output;
  const auto ref = read_csv(src("data/hysteresis/release.csv"));
  SimOptions opt;
  opt.integrator = IntegratorKind::cvode;
  opt.rtol = 1e-8;
  const sim::DrivenRun r = sim::run_driven(sc, d, ref[0], opt);
  ASSERT_EQ(r.status, sim::Status::ok) << r.message;
  double err = 0.0;
  for (std::size_t i = 0; i < ref[0].size(); ++i) err = std::max(err, std::fabs(r.x[i] - ref[2][i]));
  EXPECT_LT(err, 0.01 * sc.actuator.stroke) << "largest |x - x_ref| " << err;
  // Both discretisations converge: the generator's step error is 3e-13 m and CVODE runs at rtol
  // 1e-8 (measured: 1.6e-11 m); 1e-5 of the stroke (0.44 nm) guards the root-located mode changes.
  EXPECT_LT(err, 1e-5 * sc.actuator.stroke);
  std::printf("release: largest |x - x_ref| %.3g m (%.3g %% of the stroke), end %.6g um vs %.6g um, %ld slip changes\n",
              err, 100.0 * err / sc.actuator.stroke, r.x.back() * 1e6, ref[2].back() * 1e6, r.stats.slip_changes);
  EXPECT_GT(r.stats.slip_changes, 4);  // every element broke away on the loading, at least
  // It comes to rest at the remnant position the hysteresis leaves (0.81 um here), not at the
  // linear model's T/k * 0 V = 0: the end positions agree to 0.05 um (both at rest; the
  // generator's step error is 3e-13 m), 16x less than the remnant.
  const double x_end = r.x.back(), x_ref_end = ref[2].back();
  EXPECT_NEAR(x_end, x_ref_end, 0.05e-6);
  EXPECT_GT(std::fabs(x_end), 0.5e-6);
  // With hysteresis off the same drive ends at 0 (the linear model returns to T/k V).
  Scenario lin = sc;
  lin.actuator.hysteresis = model::Hysteresis::none;
  lin.actuator.elements.clear();
  const sim::DrivenRun rl = sim::run_driven(lin, d, ref[0], opt);
  EXPECT_NEAR(rl.x.back(), 0.0, 1e-9);
}

TEST(Maxwell, ExactRefusesAndAutoHandsOver) {
  Scenario sc = generator_scenario();
  reference::Drive d;
  // A 5 ms raised-cosine rise (17 periods of the 3.4 kHz resonance: no ringing that would turn
  // the charge back) and 10 ms of rest.
  for (int i = 0; i <= 200; ++i) {
    d.t.push_back(5e-3 * i / 200.0);
    d.v.push_back(75.0 * (1.0 - std::cos(M_PI * i / 200.0)));
  }
  d.t.push_back(15e-3);
  d.v.push_back(150.0);
  std::vector<double> t = {0.0, 5e-3, 15e-3};
  SimOptions opt;
  opt.integrator = IntegratorKind::exact;
  EXPECT_THROW(sim::run_driven(sc, d, t, opt), std::invalid_argument);
  opt.integrator = IntegratorKind::auto_;
  const sim::DrivenRun r = sim::run_driven(sc, d, t, opt);
  ASSERT_EQ(r.status, sim::Status::ok);
  // At rest at 150 V after the loading, every element slips at +v: x = T/k (150 V - sum v) =
  // 0.3 um/V * 140 V = 42 um (the generator's x_at_v_max).
  EXPECT_NEAR(r.x.back(), sc.actuator.T / sc.actuator.k * (150.0 - 10.0), 0.02e-6);
  // A terminal drive imposes Vc: refused with the reason.
  d.at = reference::DriveAt::terminals;
  EXPECT_THROW(sim::run_driven(sc, d, t, opt), std::invalid_argument);
}

TEST(Maxwell, ClosedLoopRunsWithHysteresisAndExactRefuses) {
  Config cfg = io::load_config(src("configs/default.json"));
  cfg.scenario.actuator.hysteresis = model::Hysteresis::maxwell;
  cfg.scenario.actuator.elements = {{3.0e4, 2.0}, {1.2e4, 2.5}, {6.0e3, 2.5}, {3.0e3, 3.0}};
  SimOptions opt = cfg.sim;
  opt.t_end = 10e-3;
  opt.integrator = IntegratorKind::exact;
  const sim::SimResult ex = sim::simulate(cfg.scenario, opt);
  EXPECT_EQ(ex.status, sim::Status::refused);
  EXPECT_NE(ex.message.find("hysteresis"), std::string::npos) << ex.message;
  opt.integrator = IntegratorKind::auto_;
  const sim::SimResult a = sim::simulate(cfg.scenario, opt);
  ASSERT_EQ(a.status, sim::Status::ok) << a.message;
  EXPECT_GT(a.stats.handovers, 0);
  EXPECT_GT(a.stats.integrator.slip_changes, 0);
  opt.integrator = IntegratorKind::cvode;
  const sim::SimResult c = sim::simulate(cfg.scenario, opt);
  ASSERT_EQ(c.status, sim::Status::ok) << c.message;
  // auto and cvode integrate the same intervals with CVODE once H is active: the same travel to
  // the integration tolerance (1e-3 of the stroke).
  ASSERT_EQ(a.trace.size(), c.trace.size());
  double d = 0.0;
  for (std::size_t i = 0; i < a.trace.size(); ++i) d = std::max(d, std::fabs(a.trace.x_travel[i] - c.trace.x_travel[i]));
  EXPECT_LT(d, 1e-3 * cfg.scenario.actuator.stroke);
  ASSERT_FALSE(c.metrics.empty());
  cfg.scenario.actuator.hysteresis = model::Hysteresis::none;
  const sim::SimResult l = sim::simulate(cfg.scenario, opt);
  // H drops up to sum v_i = 10 V in front of the capacitance: open loop T/k 10 V = 3 um less
  // travel. The loop (integral action) has removed part of it at 10 ms (H on: 42.08 um, off:
  // 43.21 um, x_ref 44 um): lower than without H, by less than the open-loop drop.
  const double drop = l.trace.x_travel.back() - c.trace.x_travel.back();
  EXPECT_GT(drop, 0.1e-6);
  EXPECT_LT(drop, cfg.scenario.actuator.T / cfg.scenario.actuator.k * 10.0);
}

TEST(Maxwell, ConfigRoundTripAndHistory) {
  const std::string dir = ::testing::TempDir();
  const std::string path = dir + "/hyst.json";
  std::ifstream def(src("configs/default.json"));
  nlohmann::json doc = nlohmann::json::parse(def);
  doc["actuator"]["hysteresis"] = nlohmann::json::parse(R"({"model": "maxwell",
      "elements": [{"k": "20kV/C", "v_break": "1V"}, {"k": 5000, "v_break": "2.5V"}], "history": "loaded_to_v_max"})");
  std::ofstream(path) << doc.dump();
  const Config c = io::load_config(path);
  const auto& a = c.scenario.actuator;
  ASSERT_EQ(a.hysteresis, model::Hysteresis::maxwell);
  ASSERT_EQ(a.elements.size(), 2u);
  EXPECT_DOUBLE_EQ(a.elements[0].k, 2.0e4);
  EXPECT_DOUBLE_EQ(a.elements[1].v_break, 2.5);
  EXPECT_EQ(a.history, model::HysteresisHistory::loaded_to_v_max);
  const std::string out = dir + "/hyst-out.json";
  io::write_config(out, c);
  const Config back = io::load_config(out);
  EXPECT_EQ(back.scenario.actuator, a);
  // The history's remnant is the run's initial state: x > 0 at 0 V. Both elements slipped at
  // +v on the way up (2.5 V/5 kV/C = 0.5 mC < q(150 V)) and back at 0 V slip at -v:
  // Vc = -H = 3.5 V, x = T/k 3.5 V.
  const sim::Plant plant(c.scenario);
  EXPECT_NEAR(plant.initial_state()[sim::kPos], a.T / a.k * 3.5, 1e-12);
  // A bad model name is one clear error naming the field.
  doc["actuator"]["hysteresis"] = "bouc";
  std::ofstream(path) << doc.dump();
  const std::string e = error_of([&] { io::load_config(path); });
  EXPECT_NE(e.find("actuator.hysteresis"), std::string::npos) << (e.empty() ? "accepted" : e);
}

TEST(Maxwell, AnalysisLinearisesTheStickingElements) {
  Config cfg = io::load_config(src("configs/default.json"));
  Scenario& sc = cfg.scenario;
  sc.actuator.hysteresis = model::Hysteresis::maxwell;
  sc.actuator.elements = {{3.0e4, 2.0}, {1.2e4, 2.5}, {6.0e3, 2.5}, {3.0e3, 3.0}};
  // The default trapezoid's last move is the release from x_high = 44 um: reached by a monotone
  // rise from the virgin state, every element slipped at +v_break (break charges v/k <= 1 mC,
  // q(44 um) = c k/T x = 2.6 mC); a falling move sticks them all: K = 51 kV/C.
  const plant::HysteresisLinearisation h = plant::hysteresis_linearisation(sc);
  ASSERT_TRUE(h.active);
  EXPECT_EQ(h.sticking, 4);
  EXPECT_DOUBLE_EQ(h.k_stick, 5.1e4);
  EXPECT_NEAR(h.h_op, 10.0, 1e-9);
  // The sticking elements are a series elastance K: the static gain x/V drops to
  // (T/k) / (1 + K c), c = C + T^2/k (eq. 5.1 with H = K q at rest).
  const double c = sc.actuator.static_capacitance();
  const auto on = lti::to_rational(plant::plant_state_space(sc, true));
  const auto off = lti::to_rational(plant::plant_state_space(sc, true, false));
  EXPECT_NEAR(std::abs(on.at(0.0)) / std::abs(off.at(0.0)), 1.0 / (1.0 + h.k_stick * c), 1e-9);
  // analyze() says so and reports the change of the margins against hysteresis off.
  const analysis::AnalysisResult r = analysis::analyze(sc, cfg.analysis);
  ASSERT_TRUE(r.hysteresis.lin.active);
  bool noted = false;
  for (const auto& n : r.notes) noted = noted || n.find("small-signal stiffness of the sticking") != std::string::npos;
  EXPECT_TRUE(noted);
  Scenario lin = sc;
  lin.actuator.hysteresis = model::Hysteresis::none;
  lin.actuator.elements.clear();
  const analysis::AnalysisResult rl = analysis::analyze(lin, cfg.analysis);
  EXPECT_DOUBLE_EQ(r.hysteresis.pm_off.value, rl.margins.pm.value);
  EXPECT_DOUBLE_EQ(r.hysteresis.dpm_deg, r.margins.pm.value - rl.margins.pm.value);
  EXPECT_DOUBLE_EQ(r.hysteresis.dgm_db, r.margins.gm.value - rl.margins.gm.value);
  // The static gain drops by 1/(1 + K c) = 0.53, but near the phase crossover (the resonance)
  // the mechanical branch dominates and the margins move little: they are not the DC figure.
  EXPECT_LT(std::fabs(r.hysteresis.dgm_db), 20.0 * std::log10(1.0 + h.k_stick * c));
  std::printf("analysis: GM %+.4f dB, PM %+.4f deg, DM %+.4g us vs hysteresis off (GM %.4f dB, PM %.4f deg)\n",
              r.hysteresis.dgm_db, r.hysteresis.dpm_deg, r.hysteresis.ddm_s * 1e6, rl.margins.gm.value, rl.margins.pm.value);
}

TEST(Maxwell, LoadingCurveFitRecoversLoopWidthAndT) {
  // Issue 19 criterion 2 on the generator's loop (0.2 mV rms sensor noise = 25 nm): the loop
  // width within 10 % and T within 3 % with four elements.
  const auto cols = read_csv(src("data/hysteresis/loading-curve.csv"));
  std::ifstream f(src("data/hysteresis/loading-curve-truth.json"));
  const auto truth = nlohmann::json::parse(f);
  std::vector<double> x = cols[2];
  for (double& v : x) v /= truth["sensor_gain_v_per_m"].get<double>();
  fit::HysteresisFitOptions opt;
  opt.elements = 4;
  opt.capacitance = truth["C"];
  const fit::HysteresisFitResult r = fit::loading_curve_hysteresis(cols[1], x, truth["k"], opt);
  const double w_true = truth["loop_width_m"];
  EXPECT_NEAR(r.loop_width_m / w_true, 1.0, 0.10) << r.loop_width_m;
  EXPECT_NEAR(r.T_em / truth["T"].get<double>(), 1.0, 0.03) << r.T_em;
  EXPECT_GT(r.T_em_std_error, 0.0);
  EXPECT_LT(r.T_em_std_error, 0.03 * r.T_em);
  // The data's own loop width agrees with the truth to the noise: the largest of ~1000
  // differences of two 25 nm rms readings (35 nm rms) is ~3.3 sigma = 0.12 um; 0.2 um is 5.7 sigma.
  EXPECT_NEAR(r.measured_loop_width_m, w_true, 0.2e-6);
  // The residual is the sensor noise: 0.2 mV / 8 mV/um = 25 nm rms (within 20 %).
  EXPECT_NEAR(r.residual_rms, 25e-9, 5e-9);
  ASSERT_EQ(r.elements.size(), 4u);
  std::printf("fit: T %.5g +- %.3g N/V, width %.5g um (true %.5g), rms %.3g nm, %ld evaluations, %.2f s\n", r.T_em,
              r.T_em_std_error, r.loop_width_m * 1e6, w_true * 1e6, r.residual_rms * 1e9, r.evaluations, r.seconds);
}
}  // namespace hysteresis_cases
