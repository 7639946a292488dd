// Config loading: presets, unit suffixes, overrides, and one clear line for every kind of bad input.
#include <filesystem>
#include <fstream>
#include <string>

#include <gtest/gtest.h>

#include "io/config_loader.hpp"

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
