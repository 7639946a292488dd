// piezo-tune's library: the spec parser, the tuned loops against independent evaluations,
// robust mode against an 11 x 11 grid, the co-simulation, the single-precision C code.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include <fmt/format.h>

#include "analysis/loop_analysis.hpp"
#include "analysis/loop_evaluator.hpp"
#include "batch/random.hpp"
#include "config/parameters.hpp"
#include "io/config_loader.hpp"
#include "io/config_writer.hpp"
#include "test_support.hpp"
#include "io/tune_output.hpp"
#include "tune/tune.hpp"

namespace tune_cases {  // one namespace per file: the unity build of the test program joins files

using namespace piezo;

namespace {
const std::string kDir = std::string(PIEZO_SOURCE_DIR) + "/configs/";

tune::Spec spec_of(std::initializer_list<const char*> targets) {
  tune::Spec s;
  for (const char* t : targets) s.targets.push_back(tune::parse_target(t));
  return s;
}

tune::Options options(tune::Family f) {
  tune::Options o;
  o.families = {f};
  return o;
}

/// The criterion-1 tune, shared by the tests that look at it (each tune is ~0.5 s).
const tune::Result& notch_table43() {
  static const tune::Result r = [] {
    const Config cfg = io::load_config(kDir + "dissertation/table4.3-notch.json");
    return tune::tune(cfg, spec_of({"rise=250us", "undershoot=10%"}), options(tune::Family::notch));
  }();
  return r;
}
}  // namespace

// --- the spec -------------------------------------------------------------------------------

TEST(TuneSpec, ParsesTargetsWithUnits) {
  // Values are decimal conversions of the text: exact to the last bit of a double.
  EXPECT_DOUBLE_EQ(tune::parse_target("rise=250us").limit, 250e-6);
  EXPECT_DOUBLE_EQ(tune::parse_target("settling = 1ms").limit, 1e-3);
  EXPECT_DOUBLE_EQ(tune::parse_target("undershoot=10%").limit, 10.0);
  EXPECT_DOUBLE_EQ(tune::parse_target("gm=6dB").limit, 6.0);
  EXPECT_DOUBLE_EQ(tune::parse_target("pm=40deg").limit, 40.0);
  EXPECT_DOUBLE_EQ(tune::parse_target("bandwidth=1.5kHz").limit, 1500.0);
  EXPECT_DOUBLE_EQ(tune::limit_target(tune::Quantity::peak_s, "6dB").limit, 6.0);
  EXPECT_DOUBLE_EQ(tune::parse_target("disk_alpha=0.5").limit, 0.5);
  EXPECT_EQ(tune::limit_target(tune::Quantity::disk_alpha, "0.5").text, "disk_alpha>=0.5");
  // The library names the value (the tools put their flag in front, see apps/common/tool.hpp).
  EXPECT_EQ(error_of([] { tune::limit_target(tune::Quantity::gm, "6deg"); }).rfind("gm limit '6deg': expected a level in dB", 0), 0u);
  EXPECT_FALSE(tune::parse_target("disk_alpha=0.5").upper());
  EXPECT_TRUE(tune::parse_target("rise=250us").upper());
  EXPECT_FALSE(tune::parse_target("gm=6dB").upper());
  EXPECT_TRUE(tune::parse_target("rise=250us").met(250e-6));
  EXPECT_FALSE(tune::parse_target("rise=250us").met(NAN));
}

TEST(TuneSpec, RefusesMalformedTargetsInOneLine) {
  const std::pair<const char*, const char*> bad[] = {
      {"rise=fast", "target 'rise=fast': expected a time"},
      {"rise=-5us", "target 'rise=-5us': expected a positive time"},
      {"speed=3us", "target 'speed=3us': unknown quantity 'speed'"},
      {"rise=250", "expected a time with its unit"},
      {"rise", "expected name=value"},
      {"overshoot=5us", "expected a percentage"},
      {"pm=200deg", "expected a phase margin in [0, 180) deg"},
      {"gm=6", "expected a level in dB"},
      {"disk_alpha=3", "expected a disk margin alpha in (0, 2]"},
      {"disk_alpha=half", "expected a number"}};
  for (const auto& [text_binding, want] : bad) {
    const std::string& text = text_binding;  // clang 14 does not capture structured bindings
    const std::string e = error_of([&] { tune::parse_target(text); });
    EXPECT_NE(e.find(want), std::string::npos) << text << ": " << e;
    EXPECT_EQ(e.find('\n'), std::string::npos) << e;
  }
  tune::Spec twice = spec_of({"rise=250us", "rise=300us"});
  EXPECT_NE(error_of([&] { twice.validate(); }).find("already limited"), std::string::npos);
  tune::Spec obj;
  obj.objective = tune::Quantity::gm;
  EXPECT_NE(error_of([&] { obj.validate(); }).find("objective gm: expected a quantity to minimise"), std::string::npos);
}

TEST(TuneSpec, RobustRangesResolveThroughTheParameterLayer) {
  const Config cfg = io::load_config(kDir + "default.json");
  const tune::RobustRange r = tune::parse_robust("m=50%:150%", cfg);
  EXPECT_TRUE(r.relative);
  EXPECT_DOUBLE_EQ(r.lo, 0.5);
  EXPECT_DOUBLE_EQ(r.hi, 1.5);
  const tune::RobustRange a = tune::parse_robust("m=0.4kg:1.2kg", cfg);
  EXPECT_FALSE(a.relative);
  EXPECT_DOUBLE_EQ(a.hi, 1.2);
  EXPECT_NE(error_of([&] { tune::parse_robust("m=150%:50%", cfg); }).find("expected lo < hi"), std::string::npos);
  EXPECT_NE(error_of([&] { tune::parse_robust("controller.gain=50%:150%", cfg); }).find("not a parameter of the plant"),
            std::string::npos);
  EXPECT_NE(error_of([&] { tune::parse_robust("mass=50%:150%", cfg); }).find("robust range 'mass=50%:150%'"),
            std::string::npos);
  EXPECT_NE(error_of([&] { tune::parse_robust("m=-50%:150%", cfg); }).find("m=-50%:150%"), std::string::npos);
}

TEST(TuneStart, InitialNotchFollowsTheTuningPrinciples) {
  const Config cfg = io::load_config(kDir + "dissertation/table4.3-notch.json");
  const auto d = tune::initial_design(cfg, tune::Family::notch, spec_of({"rise=250us"}));
  ASSERT_EQ(d.sections.size(), 2u);
  const auto& n = d.sections[1];
  // Notch at the resonance: 1690 Hz for 415 g (GUIDE §2, m_total = 0.8 kg); the peak of |G| lies
  // a little below the undamped frequency, hence 2 %.
  EXPECT_NEAR(*n.frequency, 1690.0, 0.02 * 1690.0);
  // zeta_z = zeta_r (eq. 4.7): the damping of the plant's resonant pole pair, lightly damped.
  EXPECT_GT(*n.zeta_z, 0.005);
  EXPECT_LT(*n.zeta_z, 0.2);
  // zeta_p = w_BW / (2 w_r) (eq. 4.8) with f_BW = 0.35 / 250 us = 1400 Hz.
  EXPECT_NEAR(*n.zeta_p, 1400.0 / (2.0 * *n.frequency), 1e-12);
  // The PI zero at the crossover f_c = 0.6 f_BW, and |L| = 1 there.
  EXPECT_NEAR(*d.sections[0].zero, std::exp(-2 * M_PI * 840.0 * 20e-6), 1e-12);
  analysis::LoopEvaluator ev(cfg.scenario, cfg.analysis.loop, cfg.analysis.report);
  const double w = 2 * M_PI * 840.0;
  EXPECT_NEAR(std::abs(control::Controller(d).transfer_function().at(w) * ev.plant().at(w)), 1.0, 1e-9);
}

TEST(TuneStart, TheScenariosOwnControllerIsReadBackAsADesign) {
  // The printed forms of Fig. 4.7 become design parameters that rebuild the same C(z).
  for (const auto& [file, fam] : {std::pair{"table4.3-notch.json", tune::Family::notch},
                                  std::pair{"table4.3-lag.json", tune::Family::lag},
                                  std::pair{"table4.3-lead.json", tune::Family::lead}}) {
    const Config cfg = io::load_config(kDir + "dissertation/" + file);
    const auto d = tune::design_of(cfg.scenario.controller, fam);
    ASSERT_TRUE(d.has_value()) << file;
    const lti::Rational a = cfg.scenario.controller.transfer_function(), b = control::Controller(*d).transfer_function();
    ASSERT_EQ(a.num.size(), b.num.size());
    ASSERT_EQ(a.den.size(), b.den.size());
    // Coefficients of order 1 (the printed ones have 3-4 digits); a round trip through exp/log.
    for (std::size_t i = 0; i < a.num.size(); ++i) EXPECT_NEAR(b.num[i], a.num[i], 1e-12) << file;
    for (std::size_t i = 0; i < a.den.size(); ++i) EXPECT_NEAR(b.den[i], a.den[i], 1e-12) << file;
    EXPECT_FALSE(tune::design_of(cfg.scenario.controller, tune::Family::none).has_value());
  }
  if (const auto notch = tune::design_of(io::load_config(kDir + "dissertation/table4.3-notch.json").scenario.controller,
                                         tune::Family::notch)) {
    EXPECT_NEAR(*notch->sections[0].zero, 0.7, 1e-15);
    EXPECT_NEAR(*notch->sections[1].frequency, 1686.0, 2.0);  // from z^2 - 1.922 z + 0.966
  }
}

// --- criterion 1: Table 4.3 scenario, PI + notch ------------------------------------------------

TEST(Tune, NotchMeetsRiseAndUndershootAndSettlesFasterThanTheDissertation) {
  const Config cfg = io::load_config(kDir + "dissertation/table4.3-notch.json");
  // The dissertation's PI + notch on this model: 0.88 ms settling (GUIDE §6: 0.9 ms), measured here.
  analysis::LoopEvaluator ev(cfg.scenario, cfg.analysis.loop, cfg.analysis.report);
  const double dissertation_settling = ev.evaluate(cfg.scenario.controller).step.settling;
  EXPECT_NEAR(dissertation_settling, 0.88e-3, 0.02e-3);  // one sample of 20 us

  const tune::Result& r = notch_table43();
  ASSERT_EQ(r.termination(), piezo::solvers::Termination::converged) << r.statement;
  const tune::FamilyResult& w = r.families.front();
  EXPECT_EQ(w.family, tune::Family::notch);
  EXPECT_TRUE(w.nominal.stable);
  EXPECT_LE(w.nominal.step.rise, 250e-6);
  EXPECT_LE(w.nominal.step.undershoot_pct, 10.0);
  EXPECT_LT(w.nominal.step.settling, dissertation_settling);
  // The sections are the design parameters of a PI and a notch, not raw coefficients.
  ASSERT_EQ(w.design.sections.size(), 2u);
  EXPECT_EQ(w.design.sections[0].type, control::SectionType::pi);
  EXPECT_EQ(w.design.sections[1].type, control::SectionType::notch);
  // The co-simulated metrics are there, beside the model's: the 0 -> 10 um step of the scenario.
  ASSERT_TRUE(r.verification.done);
  EXPECT_EQ(r.verification.status, "ok");
  EXPECT_DOUBLE_EQ(r.verification.cosim.x_end, 10e-6);
  EXPECT_TRUE(std::isfinite(r.verification.cosim.rise));
}

TEST(Tune, DiskMarginTargetIsMetAndIsTheEvaluatorsValue) {
  const Config cfg = io::load_config(kDir + "dissertation/table4.3-notch.json");
  tune::Options o = options(tune::Family::notch);
  o.verdict = tune::Verdict::model;
  o.verify = false;
  const tune::Result r = tune::tune(cfg, spec_of({"rise=300us", "disk_alpha=0.95"}), o);
  ASSERT_EQ(r.termination(), piezo::solvers::Termination::converged) << r.statement;
  const tune::FamilyResult& w = r.families.front();
  EXPECT_GE(w.nominal.disk_alpha, 0.95);
  analysis::LoopEvaluator ev(cfg.scenario, cfg.analysis.loop, cfg.analysis.report);
  const control::Controller c(w.design);
  EXPECT_DOUBLE_EQ(ev.evaluate(c).disk_margin.alpha, w.nominal.disk_alpha);
  // The dissertation's own notch has alpha 0.872: the target asked for more.
  EXPECT_NEAR(ev.evaluate(cfg.scenario.controller).disk_margin.alpha, 0.8722, 1e-4);
  const nlohmann::json j = io::tune_report_json(cfg, o, r);
  EXPECT_DOUBLE_EQ(j["model"]["disk_alpha"].get<double>(), w.nominal.disk_alpha);
}

TEST(Tune, LinearPlantSkipsTheCoSimulationAndJudgesTheLoop) {
  // A tf plant has no chain: sim::simulate refuses it, the verdict falls back to the linear loop.
  const Config cfg = io::load_config(kDir + "linear/tf-resonant-tune.json");
  ASSERT_TRUE(cfg.scenario.linear_plant);
  const tune::Result r = tune::tune(cfg, spec_of({"rise=1ms"}), options(tune::Family::notch));
  EXPECT_EQ(r.verdict, tune::Verdict::model);
  EXPECT_TRUE(r.linear_plant);
  EXPECT_EQ(r.cosim_runs, 0u);
  EXPECT_FALSE(r.verification.done);
  EXPECT_FALSE(r.families.front().cosim.done);
  EXPECT_NE(r.statement.find("no chain to co-simulate"), std::string::npos) << r.statement;
  ASSERT_TRUE(r.families.front().stable) << r.statement;
}

TEST(Tune, TunedConfigReproducesTheReportedModelMetrics) {
  // What piezo-sim analyze does with tuned.json: load it, analyse it.
  const Config cfg = io::load_config(kDir + "dissertation/table4.3-notch.json");
  const tune::Result& r = notch_table43();
  const auto dir = std::filesystem::temp_directory_path() / "tune_test_roundtrip";
  std::filesystem::create_directories(dir);
  const std::string path = (dir / "tuned.json").string();
  io::write_config(path, tune::tuned_config(cfg, r.winner));
  const Config back = io::load_config(path);
  EXPECT_TRUE(back.scenario.controller.design() == r.winner);
  const analysis::AnalysisResult a = analysis::analyze(back.scenario, back.analysis);
  const tune::LoopNumbers& n = r.families.front().nominal;
  // Same loop, same code: equal to rounding (the design is written with 17 digits).
  EXPECT_NEAR(a.step.m.rise, n.step.rise, 1e-12);
  EXPECT_NEAR(a.step.m.settling, n.step.settling, 1e-12);
  EXPECT_NEAR(a.step.m.undershoot_pct, n.step.undershoot_pct, 1e-9);
  EXPECT_NEAR(a.step.m.overshoot_pct, n.step.overshoot_pct, 1e-9);
  std::filesystem::remove_all(dir);
}

TEST(Tune, SameSeedSameReport) {
  const Config cfg = io::load_config(kDir + "dissertation/table4.3-notch.json");
  tune::Options o = options(tune::Family::lag);
  o.global_evaluations = 1500;
  o.verify = false;
  const tune::Spec s = spec_of({"rise=300us"});
  const std::string a = io::tune_report_json(cfg, o, tune::tune(cfg, s, o)).dump();
  const std::string b = io::tune_report_json(cfg, o, tune::tune(cfg, s, o)).dump();
  EXPECT_EQ(a, b);
}

// --- criterion 2: default scenario, every family ranked -------------------------------------

TEST(Tune, AutoRanksTheFamiliesAndExplainsEachRejection) {
  const Config cfg = io::load_config(kDir + "default.json");
  tune::Options o;
  o.families = tune::parse_families("auto");
  o.verify = false;
  const tune::Result r = tune::tune(cfg, spec_of({"rise=250us"}), o);
  ASSERT_EQ(r.families.size(), 4u);
  ASSERT_EQ(r.termination(), piezo::solvers::Termination::converged) << r.statement;
  const tune::FamilyResult& w = r.families.front();
  EXPECT_LE(w.nominal.step.rise, 250e-6);
  for (std::size_t i = 1; i < r.families.size(); ++i) {
    const tune::FamilyResult& f = r.families[i];
    const std::string name = tune::to_string(f.family);
    EXPECT_EQ(f.reason.rfind(name + ": ", 0), 0u) << f.reason;
    // A loser either misses a target (named with its value) or settles slower than the winner.
    if (f.feasible) {
      EXPECT_GE(f.objective, w.objective);
      EXPECT_NE(f.reason.find("worse than " + tune::to_string(w.family)), std::string::npos) << f.reason;
    } else {
      // Each missed target is named with the value that decides it (co-simulated for a time-domain
      // target, the loop's for the margin floors).
      EXPECT_NE(f.reason.find("cannot meet "), std::string::npos) << f.reason;
      for (const auto& t : f.targets) {
        if (t.met) continue;
        const std::string head = tune::to_string(t.target.quantity) + (t.target.upper() ? " <= " : " >= ");
        EXPECT_NE(f.reason.find(head), std::string::npos) << f.reason;
        if (tune::time_domain(t.target.quantity)) {
          EXPECT_NE(f.reason.find(head + tune::format_value(t.target.quantity, t.target.limit) + " (co-simulated "),
                    std::string::npos)
              << f.reason;
        }
      }
    }
  }
  // PI alone cannot reach 250 us on this plant (Table 4.3: 1.92 ms with the dissertation's PI).
  const auto none = std::find_if(r.families.begin(), r.families.end(),
                                 [](const tune::FamilyResult& f) { return f.family == tune::Family::none; });
  ASSERT_NE(none, r.families.end());
  EXPECT_FALSE(none->feasible);
  // --filter auto as given and used (Ceres' *_given / *_used), in the result and in tune.json.
  EXPECT_EQ(r.filter.given, "auto");
  EXPECT_EQ(r.filter.used, tune::to_string(w.family));
  // The notch wins on the default plant (the 415 g PPA40L, whose resonance the notch cancels,
  // ch. 4.2.1; PI alone is refused above): the family the default scenario itself carries.
  EXPECT_EQ(r.filter.used, "notch");
  const auto j = io::tune_report_json(cfg, o, r);
  EXPECT_EQ(j.at("filter").at("given"), "auto");
  EXPECT_EQ(j.at("filter").at("used"), r.filter.used);
}

// --- criterion 3: robust over m, k = 50..150 % -----------------------------------------------

TEST(Tune, RobustNotchIsStableOnTheWholeElevenByElevenGrid) {
  const Config cfg = io::load_config(kDir + "dissertation/table4.3-notch.json");
  tune::Options o = options(tune::Family::notch);
  o.robust = {tune::parse_robust("m=50%:150%", cfg), tune::parse_robust("k=50%:150%", cfg)};
  o.verify = false;
  const tune::Result r = tune::tune(cfg, spec_of({"rise=250us", "undershoot=10%"}), o);
  ASSERT_TRUE(r.families.front().stable) << r.statement;
  const control::Controller tuned(r.winner);
  const control::Controller& dissertation = cfg.scenario.controller;
  const config::Param m = config::param(cfg, "m"), k = config::param(cfg, "k");
  const double m0 = m.get(cfg), k0 = k.get(cfg);
  int unstable_tuned = 0, unstable_dissertation = 0;
  double worst = 0;
  for (int i = 0; i <= 10; ++i)
    for (int j = 0; j <= 10; ++j) {
      Config c = cfg;  // the controller's x -> V map stays nominal (section 4.3)
      m.set(c, m0 * (0.5 + 0.1 * i));
      k.set(c, k0 * (0.5 + 0.1 * j));
      analysis::LoopEvaluator ev(c.scenario, c.analysis.loop, c.analysis.report);
      const auto& s = ev.evaluate(tuned);
      worst = std::max(worst, s.max_pole_radius);
      unstable_tuned += s.stable ? 0 : 1;
      unstable_dissertation += ev.evaluate(dissertation).stable ? 0 : 1;
    }
  std::printf("11 x 11 grid of m, k = 50..150 %%: tuned unstable at %d points (largest radius %.6f), "
              "the dissertation's notch at %d\n", unstable_tuned, worst, unstable_dissertation);
  EXPECT_EQ(unstable_tuned, 0) << "largest pole radius " << worst;
  EXPECT_LT(worst, 1.0);
  // Section 4.3: the dissertation's notch is unstable at 150 % m and at 50-75 % k.
  EXPECT_GT(unstable_dissertation, 0);
  EXPECT_EQ(r.box_points, 121u);
  EXPECT_EQ(r.box_unstable, 0u);
  // The nominal rise is reported as it is: the nominal plant's own value, not the worst case.
  analysis::LoopEvaluator nominal(cfg.scenario, cfg.analysis.loop, cfg.analysis.report);
  EXPECT_DOUBLE_EQ(r.families.front().nominal.step.rise, nominal.evaluate(tuned).step.rise);
  EXPECT_GE(r.families.front().worst.step.rise, r.families.front().nominal.step.rise);
  // The stable range achieved covers the box asked for, per parameter.
  ASSERT_EQ(r.robust.size(), 2u);
  for (const auto& rr : r.robust) {
    EXPECT_LE(rr.stable_lo, rr.asked_lo * (1 + 1e-12)) << rr.name;
    EXPECT_GE(rr.stable_hi, rr.asked_hi * (1 - 1e-12)) << rr.name;
  }
}

// --- criterion 5 (first half): the ch. 6 hardware scenario ----------------------------------

TEST(Tune, HardwareScenarioTunesAndCoSimulates) {
  const Config cfg = io::load_config(kDir + "dissertation/ch6-tail140us-notch.json");
  tune::Spec s = spec_of({"t_sw=400us", "undershoot=10%"});
  s.response = tune::Response::reference;
  const tune::Result r = tune::tune(cfg, s, options(tune::Family::notch));
  ASSERT_EQ(r.termination(), piezo::solvers::Termination::converged) << r.statement;
  const tune::FamilyResult& w = r.families.front();
  // Met on the co-simulated move of the full chain (the verdict), and in the winner's full run
  // with the config's own integrator.
  EXPECT_LE(w.cosim.move.t_sw, 400e-6);
  EXPECT_LE(w.cosim.move.undershoot_pct, 10.0);
  EXPECT_LE(r.verification.cosim.t_sw, 400e-6 * 1.005);
  EXPECT_LE(r.verification.cosim.undershoot_pct, 10.0 + 0.05);
  // The co-simulation ran the whole chain on the 15 -> 5 um tail move (inverted probe, divider,
  // 0-3.3 V DAC).
  ASSERT_TRUE(r.verification.done);
  EXPECT_EQ(r.verification.status, "ok");
  EXPECT_DOUBLE_EQ(r.verification.cosim.x_start, 15e-6);
  EXPECT_DOUBLE_EQ(r.verification.cosim.x_end, 5e-6);
  EXPECT_TRUE(std::isfinite(r.verification.cosim.t_sw));
  EXPECT_FALSE(r.curves.cosim_t.empty());
}

// --- criterion 7: an infeasible spec -----------------------------------------------------------

TEST(Tune, InfeasibleSpecSaysWhichTargetsAndKeepsTheCompromise) {
  const Config cfg = io::load_config(kDir + "default.json");
  tune::Options o = options(tune::Family::notch);
  o.verify = false;
  const tune::Result r = tune::tune(cfg, spec_of({"rise=50us", "undershoot=10%"}), o);
  EXPECT_NE(r.termination(), piezo::solvers::Termination::converged);
  EXPECT_NE(r.statement.find("cannot be met"), std::string::npos) << r.statement;
  EXPECT_NE(r.statement.find("nothing was relaxed"), std::string::npos) << r.statement;
  const tune::FamilyResult& w = r.families.front();
  ASSERT_TRUE(w.stable);  // the compromise is a stable loop
  int missed = 0;
  for (const auto& t : w.targets) {
    EXPECT_EQ(t.met, t.target.met(t.value));
    if (!t.met) {
      ++missed;
      EXPECT_NE(r.statement.find(t.target.text), std::string::npos) << r.statement;
    }
  }
  EXPECT_GE(missed, 1);
  // The limits are reported as given, not relaxed.
  EXPECT_DOUBLE_EQ(w.targets[0].target.limit, 50e-6);
  EXPECT_DOUBLE_EQ(w.targets[1].target.limit, 10.0);
}

// --- criterion 4: the single-precision C code --------------------------------------------------

#ifdef PIEZO_C_COMPILER
namespace {
/// Compiles `fc` with the strict flags and runs it on `inputs`; returns max |u_c - u| / max |u|
/// against Controller::step() on the same (float-rounded) inputs.
double c_relative_error(control::Controller c, const std::vector<double>& inputs, const std::string& tag) {
  const auto fc = c.c_code_float("ctl");
  EXPECT_EQ(fc.source.find("double"), std::string::npos);
  EXPECT_EQ(fc.header.find("double"), std::string::npos);
  EXPECT_EQ(fc.source.find("math.h"), std::string::npos);
  EXPECT_EQ(fc.source.find("alloc"), std::string::npos);
  const auto dir = std::filesystem::temp_directory_path() / ("tune_test_c_" + tag);
  std::filesystem::create_directories(dir);
  std::ofstream(dir / "ctl.h") << fc.header;
  std::ofstream(dir / "ctl.c") << fc.source;
  std::ofstream(dir / "main.c") << "#include <stdio.h>\n#include \"ctl.h\"\n"
                                   "int main(void) {\n  ctl_state st;\n  float e;\n  ctl_init(&st);\n"
                                   "  while (scanf(\"%f\", &e) == 1) printf(\"%.9g\\n\", (double)ctl_step(&st, e));\n"
                                   "  return 0;\n}\n";
  {
    std::ofstream in(dir / "in.txt");
    for (double x : inputs) in << fmt::format("{:.9g}\n", static_cast<float>(x));
  }
  const std::string exe = (dir / "ctl").string();
  const std::string flags = " -std=c99 -Wall -Wextra -Werror -pedantic ";
  const std::string cmd = std::string(PIEZO_C_COMPILER) + flags + "-c -o " + (dir / "ctl.o").string() + " " +
                          (dir / "ctl.c").string() + " && " + PIEZO_C_COMPILER + flags + "-o " + exe + " " +
                          (dir / "main.c").string() + " " + (dir / "ctl.o").string();
  EXPECT_EQ(std::system(cmd.c_str()), 0) << cmd;
  FILE* out = popen((exe + " < " + (dir / "in.txt").string()).c_str(), "r");
  EXPECT_NE(out, nullptr);
  double max_diff = 0, max_u = 0;
  c.reset();
  for (double x : inputs) {
    const double u = c.step(static_cast<float>(x));
    double got = NAN;
    if (std::fscanf(out, "%lf", &got) != 1) {
      ADD_FAILURE() << "missing output";
      break;
    }
    max_diff = std::max(max_diff, std::fabs(got - u));
    max_u = std::max(max_u, std::fabs(u));
  }
  pclose(out);
  std::filesystem::remove_all(dir);
  return max_u > 0 ? max_diff / max_u : INFINITY;
}

std::vector<double> random_errors(std::size_t n, double amplitude, std::uint64_t seed) {
  batch::Rng rng(seed);
  std::vector<double> v(n);
  for (auto& x : v) x = rng.uniform(-amplitude, amplitude);
  return v;
}
}  // namespace

TEST(TuneCCode, FloatCodeCompilesStrictlyAndMatchesTheLibrary) {
  // 10 000 random errors of +-10 um (the size of the moves). The error measure is relative to the
  // largest output: per-sample ratios are meaningless where u crosses zero. float32 carries
  // 2^-24 = 6e-8 relative per operation; 1e-5 leaves room for the integrator's accumulation.
  const auto e = random_errors(10000, 10e-6, 42);
  const tune::Result& r = notch_table43();
  const double tuned = c_relative_error(control::Controller(r.winner), e, "tuned");
  EXPECT_LT(tuned, 1e-5);
  const Config d = io::load_config(kDir + "dissertation/table4.3-notch.json");
  const double diss = c_relative_error(d.scenario.controller, e, "dissertation");
  EXPECT_LT(diss, 1e-5);
  // Saturation with anti-windup and a two-sample delay, as a scenario can set them; the limits
  // are hit on about half of the samples.
  control::ControllerDesign s = r.winner;
  s.saturation.min = -20e-6;
  s.saturation.max = 20e-6;
  s.saturation.anti_windup = true;
  s.delay_samples = 2;
  const control::Controller sat(s);
  control::ControllerDesign dl = r.winner;  // the default scenario's one-sample delay, no limits
  dl.delay_samples = 1;
  EXPECT_LT(c_relative_error(control::Controller(dl), e, "delayed"), 1e-5);
  const double saturated = c_relative_error(sat, e, "saturated");
  EXPECT_LT(saturated, 1e-5);
  std::printf("float32 C vs library, max |du| / max |u| over 10000 samples: tuned %.3g, dissertation %.3g, "
              "saturated %.3g\n", tuned, diss, saturated);
  EXPECT_THROW(sat.c_code_float("1bad"), std::invalid_argument);
}
#endif
}  // namespace tune_cases
