// Config loading: presets, unit suffixes, overrides, and one clear line for every kind of bad input.
#include <filesystem>
#include <fstream>
#include <string>

#include <gtest/gtest.h>

#include "io/config_loader.hpp"

namespace config_cases {  // one namespace per file: the unity build of the test program joins files

using piezo::io::load_config;

namespace {
const std::string kDefault = std::string(PIEZO_SOURCE_DIR) + "/configs/default.json";

std::string error_of(const std::string& path, const std::vector<std::string>& sets = {}) {
  try {
    load_config(path, sets);
  } catch (const std::exception& e) {
    return e.what();
  }
  return "";
}

std::string write_temp(const std::string& name, const std::string& text) {
  const auto p = std::filesystem::path(::testing::TempDir()) / name;
  std::ofstream(p) << text;
  return p.string();
}
}  // namespace

TEST(Config, DefaultScenarioHasTable32PresetAndChainDefaults) {
  const auto sc = load_config(kDefault).scenario;
  EXPECT_DOUBLE_EQ(sc.actuator.C, 9.6e-6);
  EXPECT_DOUBLE_EQ(sc.actuator.T, 27.0);
  EXPECT_DOUBLE_EQ(sc.actuator.k, 90e6);
  EXPECT_DOUBLE_EQ(sc.actuator.b, 550.0);
  EXPECT_DOUBLE_EQ(sc.actuator.m, 0.8);  // 415 g load -> m_total 0.8 kg (GUIDE §2)
  EXPECT_DOUBLE_EQ(sc.controller.sample_time(), 20e-6);
  EXPECT_DOUBLE_EQ(sc.chain.amp.gain, 20.0);
  EXPECT_DOUBLE_EQ(sc.chain.sensor.gain, -8000.0);
  // x_max 'auto' = T/k * K_amp * V_span = 0.3 um/V * 20 * 7.5 V = 45 um.
  EXPECT_NEAR(sc.chain.x_max, 45e-6, 1e-15);
  const auto& tz = std::get<piezo::reference::Trapezoid>(sc.reference);
  EXPECT_DOUBLE_EQ(tz.t_tail, 150e-6);
}

TEST(Config, OverridesAcceptUnits) {
  const auto sc = load_config(kDefault, {"reference.t_tail=140us", "actuator.m=0.5kg", "actuator.k=88N/um"}).scenario;
  EXPECT_DOUBLE_EQ(std::get<piezo::reference::Trapezoid>(sc.reference).t_tail, 140e-6);
  EXPECT_DOUBLE_EQ(sc.actuator.m, 0.5);
  EXPECT_DOUBLE_EQ(sc.actuator.k, 88e6);
}

TEST(Config, BadInputNamesTheFileAndKey) {
  EXPECT_NE(error_of("/nonexistent/x.json").find("/nonexistent/x.json: cannot open file"), std::string::npos);
  const auto bad = write_temp("bad.json", "{ \"actuator\": { \"preset\": \"PPA40L\", }");
  EXPECT_NE(error_of(bad).find("invalid JSON"), std::string::npos) << error_of(bad);

  struct Case {
    std::string set, expect;
  };
  const std::vector<Case> cases = {
      {"actuator.mass=0.8kg", "actuator.mass: unknown key (did you mean 'm'?)"},
      {"reference.t_tial=150us", "reference.t_tial: unknown key (did you mean 't_tail'?)"},
      {"actuator.k=90N/V", "actuator.k: expected a stiffness in N/m"},
      {"actuator.m=-0.8kg", "actuator.m: expected > 0"},
      {"actuator.m=\"NaN kg\"", "actuator.m: expected a mass"},
      {"chain.adc.bits=40", "chain.adc.bits: expected <= 32"},
      {"controller.type=pid", "controller.type: expected one of"},
      {"controller.tf=\"0.3 (z^2-1)/(z-1)\"", "controller.tf:"},
      {"actuator.load=100g", "actuator.load: PPA40L m_total is known for 3 g, 230 g and 415 g"},
      {"simulation.t_end=0s", "simulation.t_end: expected > 0"},
      {"reference.type=\"ramp\"", "reference.type: expected one of"},
  };
  for (const auto& c : cases) {
    const auto msg = error_of(kDefault, {c.set});
    EXPECT_NE(msg.find(c.expect), std::string::npos) << c.set << " -> " << msg;
    EXPECT_EQ(msg.find('\n'), std::string::npos) << "one line: " << msg;
    EXPECT_EQ(msg.rfind(kDefault, 0), 0u) << "names the file: " << msg;
  }
}

TEST(Config, PwlReferenceFromCsvWithBadRowReported) {
  const auto csv = write_temp("ref.csv", "t,x\n0,0\n1e-3,44e-6\n2e-3,44e-6\n2.15e-3,4e-6\n");
  const auto cfg = write_temp("pwl.json", R"({"actuator": {"preset": "PPA40L", "load": "415g"},
    "controller": {"type": "open_loop"}, "reference": {"type": "pwl", "file": "ref.csv"},
    "simulation": {"t_end": "3ms"}})");
  const auto sc = load_config(cfg).scenario;
  const auto& pw = std::get<piezo::reference::Pwl>(sc.reference);
  ASSERT_EQ(pw.t.size(), 4u);
  EXPECT_DOUBLE_EQ(pw.at(2.075e-3), 24e-6);
  write_temp("ref.csv", "t,x\n0,0\n1e-3,abc\n");
  EXPECT_NE(error_of(cfg).find("ref.csv: row 3: expected two finite numbers"), std::string::npos) << error_of(cfg);
}

TEST(Config, EveryShippedConfigLoads) {
  for (const auto& e : std::filesystem::directory_iterator(std::string(PIEZO_SOURCE_DIR) + "/configs/dissertation"))
    EXPECT_NO_THROW(load_config(e.path().string())) << e.path();
}

TEST(Config, ChapterSevenBadInputNamesTheFileAndField) {
  // Each case: one line that starts with the file, names the field and what was expected.
  const std::string on = std::string(PIEZO_SOURCE_DIR) + "/configs/dissertation/ch7-branch-on.json";
  struct Case {
    std::string file, set, expect;
  };
  const std::string env2 = R"(chain.amplifier.envelope=[{"v":"0V","i_source":"40A","i_sink":"25A"},)"
                           R"({"v":"150V","i_source":"40A","i_sink":"25A"}])";
  const std::vector<Case> cases = {
      {on, "chain.branches[0].resistance=-1Ohm", "chain.branches[0].resistance: expected > 0 Ohm, got -1 Ohm"},
      {on, "chain.branches[0].resistance=0Ohm", "chain.branches[0].resistance: expected > 0 Ohm, got 0 Ohm"},
      {on, "chain.branches[0].resistance=1A", "chain.branches[0].resistance: expected a resistance"},
      {on, "chain.branches[0].delay=-1us", "chain.branches[0].delay: expected >= 0 s, got -1 us"},
      {on, "chain.branches[0].delay=5ms", "chain.branches[0].delay: 5 ms is not within the simulation (t_end 2.5 ms)"},
      // A shorter simulation set after the branch: the same check, on the built config.
      {on, "simulation.t_end=10us", "chain.branches[0].delay: 15 us is not within the simulation (t_end 10 us)"},
      {on, R"(chain.branches=[{"resistance":"1Ohm","delay":"3ms"}])", "chain.branches[0].delay: 3 ms is not within"},
      // Within t_end, but RELEASE (2 ms, from the trapezoid) + 600 us is not.
      {on, "chain.branches[0].delay=0.6ms",
       "chain.branches[0].delay: 600 us after RELEASE (at 2 ms at the earliest) is not within the simulation "
       "(t_end 2.5 ms): the branch would never close"},
      {on, R"(chain.branches=[{"resistance":"-2Ohm","delay":"15us"}])", "chain.branches[0].resistance: expected > 0 Ohm"},
      {on, "chain.branches[1].delay=10us", "chain.branches[1].delay: the chain has 1 discharge branch(es) (indices 0..0)"},
      {kDefault, "chain.branches[0].delay=10us", "chain.branches[0].delay: the chain has no discharge branches"},
      {on, "chain.amplifier.i_sink_max=-1A", "chain.amplifier.i_sink_max: expected >= 0 A, got -1 A"},
      {on, "chain.amplifier.i_source_max=-5A", "chain.amplifier.i_source_max: expected >= 0 A, got -5 A"},
      {on, "chain.amplifier.i_sink_max=25V", "chain.amplifier.i_sink_max: expected a current in A"},
      {on, "chain.amplifier.chop_fraction=0", "chain.amplifier.chop_fraction: expected > 0, got 0"},
      {on, "chain.amplifier.chop_fraction=1.5", "chain.amplifier.chop_fraction: expected <= 1, got 1.5"},
      {on, "chain.amplifier.chop_onset=0", "chain.amplifier.chop_onset: expected > 0, got 0"},
      {on, "chain.amplifier.chop_slew=-1A/us", "chain.amplifier.chop_slew: expected >= 0 A/s"},
      {on, "chain.driver=battery", R"(chain.driver: expected one of "amplifier", "dc_supply", got "battery")"},
      {on, "chain.amplifier.envelope[0].v=5V", "chain.amplifier.envelope[0].v: the amplifier has no V-I envelope"},
      {on, R"(chain.amplifier.envelope=[{"v":"0V","i_source":"40A"}])",
       "chain.amplifier.envelope[0].i_sink: required key is missing"},
  };
  for (const auto& c : cases) {
    const auto msg = error_of(c.file, {c.set});
    EXPECT_NE(msg.find(c.expect), std::string::npos) << c.set << " -> " << msg;
    EXPECT_EQ(msg.find('\n'), std::string::npos) << "one line: " << msg;
    EXPECT_EQ(msg.rfind(c.file, 0), 0u) << "names the file: " << msg;
  }
  // Envelope points: typed values on a given envelope, checked as the file's would be.
  const std::string desc = R"(chain.amplifier.envelope=[{"v":"150V","i_source":"40A","i_sink":"25A"},)"
                           R"({"v":"0V","i_source":"40A","i_sink":"25A"}])";
  EXPECT_NE(error_of(on, {desc}).find("chain.amplifier.envelope[1].v: points must be in ascending voltage"),
            std::string::npos);
  EXPECT_NE(error_of(on, {env2, "chain.amplifier.envelope[1].v=-5V"})
                .find("chain.amplifier.envelope[1].v: points must be in ascending voltage (-5 V after 0 V)"),
            std::string::npos);
  EXPECT_NE(error_of(on, {env2, "chain.amplifier.envelope[0].i_sink=0A"})
                .find("chain.amplifier.envelope[0].i_sink: expected > 0 A, got 0 A"),
            std::string::npos);
  // A run that ends before RELEASE (the charge only) is not refused for its branch.
  EXPECT_NO_THROW(load_config(on, {"simulation.t_end=1.5ms"}));
  // And the accepted values arrive where they belong.
  const auto sc = load_config(on, {"chain.branches[0].delay=20us", "chain.branches[0].resistance=0.5Ohm",
                                   "chain.amplifier.chop_slew=0.09A/us", "chain.driver=dc_supply", env2,
                                   "chain.amplifier.envelope[1].i_sink=20A"})
                      .scenario;
  EXPECT_DOUBLE_EQ(sc.chain.branches.at(0).delay, 20e-6);
  EXPECT_DOUBLE_EQ(sc.chain.branches.at(0).resistance, 0.5);
  EXPECT_DOUBLE_EQ(sc.chain.amp.chop_slew, 0.09e6);
  EXPECT_EQ(sc.chain.driver, piezo::chain::DriverKind::dc_supply);
  EXPECT_DOUBLE_EQ(sc.chain.amp.envelope.at(1).i_sink, 20.0);
}
}  // namespace config_cases
