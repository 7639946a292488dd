// What the tools used to do themselves and the library does now (issue 18, "thin apps"): the
// scenario's actuator kind, a fit's options from text, distinct capture files, the loading curve
// from a capture, the linearisation notes of analyze, the fit's and the delay search's outputs.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "analysis/loop_analysis.hpp"
#include "identify/loading_curve.hpp"
#include "identify/request.hpp"
#include "io/config_loader.hpp"
#include "io/config_writer.hpp"
#include "io/fit_output.hpp"
#include "io/output_set.hpp"
#include "io/stack_output.hpp"
#include "units/quantity.hpp"

namespace app_library_cases {  // one namespace per file: the unity build of the test program joins files

using namespace piezo;

namespace {

const std::string kSrc = PIEZO_SOURCE_DIR;

template <class F>
std::string error_of(F&& f) {
  try {
    f();
  } catch (const std::exception& e) {
    return e.what();
  }
  return "";
}

bool starts(const std::string& s, const std::string& p) { return s.rfind(p, 0) == 0; }

}  // namespace

TEST(ActuatorKind, OneKindPerScenarioWithItsEngineData) {
  const Config lumped = io::load_config(kSrc + "/configs/default.json");
  const Config st = io::load_config(kSrc + "/configs/dissertation/ch7-stacks-sequential.json");
  const Config lin = io::load_config(kSrc + "/configs/linear/tf-third-order.json");
  EXPECT_EQ(lumped.scenario.actuator_kind(), ActuatorKind::lumped);
  EXPECT_TRUE(lumped.scenario.is_lumped());
  EXPECT_EQ(st.scenario.actuator_kind(), ActuatorKind::stacks);
  EXPECT_EQ(lin.scenario.actuator_kind(), ActuatorKind::linear_plant);
  EXPECT_STREQ(to_string(ActuatorKind::linear_plant), "linear plant");
  // The sequential ch. 7.4 scenario: five stacks (Fig. 7.11) of the P-888.91's 36 mm.
  EXPECT_EQ(st.scenario.stack_actuator().count, 5);
  EXPECT_DOUBLE_EQ(st.scenario.stack_actuator().length, 36e-3);
  EXPECT_EQ(lin.scenario.plant().type, "tf");
  const std::string e = error_of([&] { (void)lumped.scenario.stack_actuator(); });
  EXPECT_NE(e.find("a lumped scenario has no multi-stack actuator"), std::string::npos) << e;
  EXPECT_THROW((void)st.scenario.plant(), std::logic_error);
  Scenario both = st.scenario;
  both.linear_plant = lin.scenario.linear_plant;
  ASSERT_EQ(both.problems().size(), 1u);
  EXPECT_TRUE(starts(both.problems().front(), "plant: a multi-stack scenario")) << both.problems().front();
}

TEST(FitRequest, FixesPriorsAndTheirMessagesNameValues) {
  Config base = io::load_config(kSrc + "/configs/default.json");
  identify::Request q;
  q.fixes = {"actuator.k=90N/um"};
  q.priors = {"C=9.6uF+-2%"};
  q.nuisance = "none";
  q.seed = "7";
  const identify::Options opt = identify::make_options(base, q);
  EXPECT_DOUBLE_EQ(base.scenario.actuator.k, 90e6);  // the fix is set in the base ...
  EXPECT_EQ(opt.free, (std::vector<std::string>{"C", "T", "m", "b"}));  // ... and not estimated
  ASSERT_EQ(opt.priors.count("C"), 1u);
  EXPECT_NEAR(opt.priors.at("C").sigma, 0.02 * 9.6e-6, 1e-15);
  EXPECT_EQ(opt.nuisance, identify::Nuisance::none);
  EXPECT_EQ(opt.solver.seed, 7u);
  EXPECT_EQ(identify::actuator_parameters(), (std::vector<std::string>{"R", "C", "T", "m", "k", "b"}));

  auto refused = [&](identify::Request r) {
    Config b = io::load_config(kSrc + "/configs/default.json");
    return error_of([&] { identify::make_options(b, r); });
  };
  identify::Request r;
  r.fixes = {"R=1kg"};
  std::string e = refused(r);
  EXPECT_TRUE(starts(e, "fix 'R=1kg': ")) << e;
  r.fixes = {"chain.sensor.gain=1"};
  EXPECT_NE(refused(r).find("is not an actuator parameter (R C T m k b)"), std::string::npos);
  r.fixes = {"k=90N/um"};
  r.priors = {"k=90N/um+-5%"};
  e = refused(r);
  EXPECT_TRUE(starts(e, "prior 'k=90N/um+-5%': k is also fixed")) << e;
  r = {};
  r.free = {"C", "T", "m", "b"};
  r.priors = {"k=90N/um+-5%"};
  EXPECT_NE(refused(r).find("k is not free (free: C,T,m,b)"), std::string::npos);
  r = {};
  r.nuisance = "wind";
  EXPECT_TRUE(starts(refused(r), "nuisance 'wind': expected vibration or none"));
  r = {};
  r.seed = "-1";
  EXPECT_TRUE(starts(refused(r), "seed '-1'"));
  for (const auto& m : {refused(r), e}) EXPECT_EQ(m.find("--"), std::string::npos) << m;  // values, not flags
}

TEST(FitRequest, OneFileUnderTwoNamesIsRefused) {
  const auto dir = std::filesystem::temp_directory_path() / "piezo-app-library-test";
  std::filesystem::create_directories(dir);
  const std::string f = (dir / "cap.csv").string(), g = (dir / "other.csv").string();
  std::ofstream(f) << "t,CH2\n0,0\n";
  std::ofstream(g) << "t,CH2\n0,0\n";
  EXPECT_NO_THROW(identify::check_distinct_files({f, g, (dir / "missing.csv").string()}));
  const std::string e = error_of([&] { identify::check_distinct_files({f, g, (dir / "." / "cap.csv").string()}); });
  EXPECT_NE(e.find("given twice"), std::string::npos) << e;
  std::filesystem::remove_all(dir);
}

// x = (T / k) V on a ramp 0 -> 150 V (T = 27 N/V, k = 90 N/um: 45 um at the top), read through a
// sensor of 8 mV/um with a 0.1 V offset: the line through the top 10 % gives T_em = (dx/dV) k = 27
// N/V to rounding (the data are exactly linear), whichever polarity the sensor has.
TEST(LoadingCurve, FromACaptureThroughTheSensor) {
  const double T = 27.0, k = 90e6, g = 8e3, off = 0.1;
  for (const bool invert : {false, true}) {
    scope::Capture c;
    c.files = {"ramp.csv"};
    scope::Channel v{"CH1", "CH1", "V", "ramp.csv", {}}, x{"CH2", "CH2", "V", "ramp.csv", {}};
    for (int i = 0; i <= 2000; ++i) {
      c.time.push_back(i * 1e-3);
      const double volts = 150.0 * i / 2000.0;
      v.values.push_back(volts);
      x.values.push_back(off + (invert ? -g : g) * T / k * volts);
    }
    c.channels = {v, x};
    identify::LoadingCurveSetup s;
    s.input = "CH1";
    s.displacement = "CH2";
    s.sensor_gain = g;
    s.offset = off;
    s.invert = invert;
    s.stiffness = k;
    const fit::LoadingCurveResult r = identify::loading_curve(c, s);
    EXPECT_NEAR(r.T_em, T, 1e-9 * T) << invert;
    EXPECT_NEAR(r.slope, T / k, 1e-9 * T / k);
    EXPECT_NEAR(r.v_from, 135.0, 1e-9);  // the top 10 % of 0..150 V
    s.displacement = "CH1";
    EXPECT_NE(error_of([&] { identify::loading_curve(c, s); }).find("ramp.csv: the input and the displacement name the same channel"),
              std::string::npos);
  }
  identify::LoadingCurveSetup s;
  s.stiffness = 1e300;
  EXPECT_TRUE(starts(error_of([&] { s.validate(); }), "k: expected 0 < k <= 1e6 N/um (the range of actuator.k)"));
  s.stiffness = 90e6;
  s.sensor_gain = 1e-6;
  EXPECT_TRUE(starts(error_of([&] { s.validate(); }), "sensor gain: expected a gain between 1 nV/um and 1 kV/um"));
  s.sensor_gain = 8e3;
  s.fit.stiffness_std_error = 1e9;
  EXPECT_TRUE(starts(error_of([&] { s.validate(); }), "k standard error: expected below k"));
  const fit::LoadingCurveResult r{1e-6, 1e-9, 0.0, 90.0, 0.1, 100.0, 150.0, 42, 1e-9};
  const auto j = io::loading_curve_json(r);
  EXPECT_DOUBLE_EQ(j["T_em"]["value"].get<double>(), 90.0);
  EXPECT_EQ(j["points"].get<int>(), 42);
  EXPECT_NE(io::loading_curve_text(r, 90e6).find("T_em = 90 N/V"), std::string::npos) << io::loading_curve_text(r, 90e6);
}

// The ch. 7 hardware acts after RELEASE: analyze says what its linearisation leaves out.
TEST(AnalyzeNotes, TheChainPartsTheLinearisationLeavesOut) {
  auto has_note = [](const analysis::AnalysisResult& r, const std::string& s) {
    for (const auto& n : r.notes)
      if (n.find(s) != std::string::npos) return true;
    return false;
  };
  const Config ch7 = io::load_config(kSrc + "/configs/dissertation/ch7-branch-on.json");
  const auto r = analysis::analyze(ch7.scenario, ch7.analysis);
  EXPECT_TRUE(has_note(r, "the 1 discharge branch(es) are open in this linearisation"));
  const Config plain = io::load_config(kSrc + "/configs/default.json");
  EXPECT_FALSE(has_note(analysis::analyze(plain.scenario, plain.analysis), "linearisation"));
  chain::SignalChain c;
  c.driver = chain::DriverKind::dc_supply;
  c.amp.chop_slew = 1e6;
  std::vector<std::string> notes;
  analysis::add_linearisation_notes(c, notes);
  ASSERT_EQ(notes.size(), 2u);
  EXPECT_NE(notes[0].find("isolation switch is closed"), std::string::npos);
  EXPECT_NE(notes[1].find("current chopping"), std::string::npos);
}

TEST(ToolOutputs, FitSetAndDelayReport) {
  const auto dir = std::filesystem::temp_directory_path() / "piezo-app-library-out";
  std::filesystem::remove_all(dir);
  {
    io::OutputSet outs(dir.string());
    const auto paths = io::add_fit_outputs(outs, dir.string(), 2, true);
    std::vector<std::string> names;
    for (const auto& p : paths) names.push_back(std::filesystem::path(p).filename().string());
    EXPECT_EQ(names, (std::vector<std::string>{"fit.json", "residuals.csv", "fitted.json", "fitted-capture2.json", "fit.png"}));
  }  // not committed: nothing is left behind
  EXPECT_TRUE(!std::filesystem::exists(dir) || std::filesystem::is_empty(dir));
  std::filesystem::remove_all(dir);

  metrics::MoveMetrics m;
  m.overshoot_pct = 3.5;
  m.r_loss = 2e-3;
  const auto j = io::stack_move_json(m);
  EXPECT_FALSE(j.contains("r_damp_loss_j"));
  EXPECT_DOUBLE_EQ(j["switch_loss_j"].get<double>(), 2e-3);
  EXPECT_DOUBLE_EQ(j["x_top_overshoot_pct"].get<double>(), 3.5);
  stacks::DelaySearchResult r;
  r.transit_time = 8.05e-6;  // 36 mm at 4472 m/s (eq. 7.6-7.7)
  r.best.delay = 16.1e-6;
  r.best.termination = solvers::Termination::converged;
  Scenario sc;
  sc.name = "s";
  const auto d = io::delay_json(r, sc);
  EXPECT_NEAR(d["best_delay_in_transits"].get<double>(), 2.0, 1e-12);
  EXPECT_EQ(d["best"]["delay_s"].get<double>(), 16.1e-6);
  EXPECT_EQ(d["best"]["termination"], "converged");
  EXPECT_EQ(d["simultaneous"]["termination"], "failure");  // a point that did not run
  EXPECT_NE(io::delay_table(r, sc).find("(2.00 transits)"), std::string::npos) << io::delay_table(r, sc);
}

// `piezo-sim config --params`: every value --set can change, with its unit; a multi-stack
// scenario lists its sections' values instead (it has no typed parameters).
TEST(ToolOutputs, ParameterTable) {
  const Config lumped = io::load_config(kSrc + "/configs/default.json");
  const std::string t = io::parameter_table(lumped);
  const auto line = [](const std::string& table, const std::string& key) {
    const auto at = table.find("\n" + key + " ");
    return at == std::string::npos ? std::string() : table.substr(at + 1, table.find('\n', at + 1) - at - 1);
  };
  const std::string m = line("\n" + t, "actuator.m");
  EXPECT_NE(m.find(units::format(lumped.scenario.actuator.m, "kg")), std::string::npos) << m;
  EXPECT_NE(m.find("(plant)"), std::string::npos) << m;
  const Config st = io::load_config(kSrc + "/configs/dissertation/ch7-stacks-sequential.json");
  const std::string s = io::parameter_table(st);
  const std::string count = line("\n" + s, "stacks.count");
  EXPECT_NE(count.find(" 5"), std::string::npos) << s;  // Fig. 7.11: five stacks
  EXPECT_EQ(line("\n" + s, "actuator.m"), "");
}
}  // namespace app_library_cases
