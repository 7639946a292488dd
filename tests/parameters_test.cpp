// The typed parameter layer, the controller design kept through loading, and the config writer.
#include <algorithm>
#include <cmath>
#include <functional>
#include <filesystem>
#include <fstream>
#include <string>

#include <gtest/gtest.h>

#include "test_support.hpp"

#include "config/parameters.hpp"
#include "control/controller.hpp"
#include "io/config_loader.hpp"
#include "io/config_writer.hpp"
#include "io/sim_output.hpp"
#include "analysis/loop_analysis.hpp"

namespace parameters_cases {  // one namespace per file: the unity build of the test program joins files

using piezo::Config;
using piezo::io::load_config;
namespace config = piezo::config;

namespace {
const std::string kSrc = PIEZO_SOURCE_DIR;
const std::string kDefault = kSrc + "/configs/default.json";

std::string write_temp(const std::string& name, const std::string& text) {
  const auto p = std::filesystem::path(::testing::TempDir()) / name;
  std::ofstream(p) << text;
  return p.string();
}

// A PI + notch loop given as design sections (Fig. 4.7's structure: PI zero 0.7, notch at the
// 415 g resonance 1686 Hz with zeta_z = plant damping, zeta_p from eq. 4.8).
const char* kDesigned = R"({"name": "designed", "actuator": {"preset": "PPA40L", "load": "415g"},
  "controller": {"type": "feedback", "sample_rate": "50kHz", "gain": 0.3,
    "sections": [{"type": "pi", "zero": 0.7},
                 {"type": "notch", "frequency": "1686Hz", "zeta_z": 0.03, "zeta_p": 0.45},
                 {"type": "lag", "zero": 0.85, "pole": 0.97}]},
  "reference": {"type": "step", "x1": "10um"}})";

}  // namespace

TEST(Parameters, GetAndSetByPathAndShortName) {
  Config c = load_config(kDefault);
  EXPECT_DOUBLE_EQ(config::get(c, "m"), 0.8);
  EXPECT_DOUBLE_EQ(config::get(c, "actuator.k"), 90e6);
  config::set_text(c, "k", "80N/um");
  EXPECT_DOUBLE_EQ(c.scenario.actuator.k, 80e6);
  config::set_text(c, "reference.t_tail", "140us");
  EXPECT_DOUBLE_EQ(std::get<piezo::reference::Trapezoid>(c.scenario.reference).t_tail, 140e-6);
  config::set_text(c, "chain.sensor.bandwidth", "12kHz");
  EXPECT_DOUBLE_EQ(c.scenario.chain.sensor.bandwidth_hz, 12e3);
  config::set_text(c, "simulation.output_dt", "2us");
  EXPECT_DOUBLE_EQ(c.sim.output_dt, 2e-6);
  const config::Param p = config::param(c, "C");
  EXPECT_EQ(p.path(), "actuator.C");
  EXPECT_EQ(p.info().unit, "F");
  EXPECT_TRUE(p.info().plant);
  p.set(c, 9.4e-6);
  EXPECT_DOUBLE_EQ(p.get(c), 9.4e-6);
}

TEST(Parameters, SchemaBoundsUnitsAndSuggestions) {
  Config c = load_config(kDefault);
  // Bounds are the schema's (actuator.m: exclusiveMinimum 0), messages name the path.
  EXPECT_EQ(config::param(c, "m").check(-1.0), "actuator.m: expected > 0 g, got -1 kg");
  EXPECT_NE(error_of([&] { config::set_text(c, "actuator.C", "9.6uH"); }).find("expected a capacitance"),
            std::string::npos);
  EXPECT_NE(error_of([&] { config::param(c, "actuator.mass"); }).find("did you mean 'actuator.m'"), std::string::npos);
  EXPECT_NE(error_of([&] { config::param(c, "chain.sensor.bandwith"); }).find("did you mean 'chain.sensor.bandwidth'"),
            std::string::npos);
  // Integers must be integers that fit: the sensor seed of 1e30 is refused, not truncated.
  EXPECT_NE(error_of([&] { config::set(c, "chain.sensor.seed", 1e30); }).find("chain.sensor.seed"), std::string::npos);
  EXPECT_NE(error_of([&] { config::set(c, "chain.adc.bits", 12.5); }).find("expected an integer"), std::string::npos);
  // A failed set leaves the value alone, and try_set does not throw.
  EXPECT_FALSE(config::param(c, "m").try_set(c, 0.0).empty());
  EXPECT_DOUBLE_EQ(c.scenario.actuator.m, 0.8);
  // Parameters the scenario does not have say so.
  EXPECT_NE(error_of([&] { config::param(c, "disturbance.base_vibration.frequency"); }).find("no base vibration"),
            std::string::npos);
  EXPECT_NE(error_of([&] { config::param(c, "controller.sections[0].zero"); }).find("has no 'zero'"), std::string::npos);
  EXPECT_NE(error_of([&] { config::param(c, "controller.sections[7].gain"); }).find("has 2 section(s)"), std::string::npos);
  EXPECT_NE(error_of([&] { config::param(c, "actuator..m"); }).find("empty key"), std::string::npos);
}

TEST(Parameters, PlantDriftKeepsTheControllersMapUntilRemapped) {
  // Section 4.3: the controller does not know the drift. x_max = T/k * 150 V = 45 um at load.
  Config c = load_config(kSrc + "/configs/dissertation/table4.3-notch.json");
  EXPECT_NEAR(c.scenario.chain.x_max, 45e-6, 1e-12);
  config::set_text(c, "k", "45N/um");
  EXPECT_NEAR(c.scenario.chain.x_max, 45e-6, 1e-12);
  const auto drifted = piezo::analysis::analyze(c.scenario, c.analysis);
  EXPECT_NEAR(drifted.max_pole_radius, 1.0304, 0.0006);  // docs/reproduction.md, by hand
  // Same as the JSON route with the map pinned by hand (the two ways now agree).
  const Config by_hand = load_config(kSrc + "/configs/dissertation/table4.3-notch.json",
                                     {"actuator.k=45N/um", "chain.mapping.x_max=45um"});
  EXPECT_DOUBLE_EQ(piezo::analysis::analyze(by_hand.scenario, by_hand.analysis).max_pole_radius, drifted.max_pole_radius);
  // Remapping for the new plant: x_max doubles (T/k halves... k halves, so T/k doubles).
  config::set_text(c, "chain.mapping.x_max", "auto");
  EXPECT_NEAR(c.scenario.chain.x_max, 90e-6, 1e-12);
  // Given and used: "auto" at load and after the remap; a value given by hand is not auto.
  EXPECT_TRUE(load_config(kSrc + "/configs/dissertation/table4.3-notch.json").x_max_auto);
  EXPECT_TRUE(c.x_max_auto);
  EXPECT_FALSE(by_hand.x_max_auto);
  config::set_text(c, "chain.mapping.x_max", "60um");
  EXPECT_FALSE(c.x_max_auto);
  const auto j = piezo::io::to_json(piezo::sim::SimResult{}, load_config(kSrc + "/configs/dissertation/table4.3-notch.json"));
  EXPECT_EQ(j["settings"]["x_max"]["given"], "auto");
  EXPECT_EQ(j["settings"]["x_max"]["used"], "45 um");  // T/k x 150 V = 0.3 um/V x 150 V (Table 4.3 plant)
}

TEST(Parameters, SectionDesignParametersRebuildTheController) {
  Config c = load_config(write_temp("designed.json", kDesigned));
  const auto& d = c.scenario.controller.design();
  ASSERT_EQ(d.sections.size(), 3u);
  EXPECT_EQ(d.sections[1].type, piezo::control::SectionType::notch);
  EXPECT_DOUBLE_EQ(*d.sections[1].frequency, 1686.0);
  // The notch section's zeros sit at exp(s Ts) of the 1686 Hz, zeta 0.03 pair: z^2 + a1 z + a2
  // with a2 = exp(-2 zeta w Ts) (eq. 4.3 mapped by z = exp(s Ts)).
  const auto notch_b = c.scenario.controller.sections()[1].b;
  const double w = 2 * M_PI * 1686.0, Ts = 20e-6;
  EXPECT_NEAR(notch_b[2] / notch_b[0], std::exp(-2 * 0.03 * w * Ts), 1e-12);
  config::set_text(c, "controller.sections[1].frequency", "1.9kHz");
  const auto nb = c.scenario.controller.sections()[1].b;
  const double w2 = 2 * M_PI * 1900.0;
  EXPECT_NEAR(nb[1] / nb[0], -2 * std::exp(-0.03 * w2 * Ts) * std::cos(w2 * Ts * std::sqrt(1 - 0.03 * 0.03)), 1e-12);
  EXPECT_DOUBLE_EQ(*c.scenario.controller.design().sections[1].frequency, 1900.0);
  // A design that cannot be built is refused with the section named, and nothing changes.
  const std::string why = config::param(c, "controller.sections[2].zero").try_set(c, 0.99);
  EXPECT_NE(why.find("controller.sections[2]: lag: the zero must be below the pole"), std::string::npos) << why;
  EXPECT_DOUBLE_EQ(*c.scenario.controller.design().sections[2].zero, 0.85);
  config::set(c, "controller.gain", 0.25);
  EXPECT_DOUBLE_EQ(c.scenario.controller.gain(), 0.25);
  EXPECT_EQ(config::parameter_names(c).size(), config::parameter_names(c).size());
  const auto names = config::parameter_names(c);
  EXPECT_NE(std::find(names.begin(), names.end(), "controller.sections[1].zeta_p"), names.end());
  EXPECT_EQ(std::find(names.begin(), names.end(), "controller.sections[1].zero"), names.end());
}

TEST(PrintedForm, Figure47NotchAsTheDissertationPrintsIt) {
  const Config c = load_config(kSrc + "/configs/dissertation/table4.3-notch.json");
  EXPECT_EQ(piezo::control::printed_form(c.scenario.controller),
            "0.296 (z-0.7)/(z-1) * (z^2-1.922z+0.966)/(z^2-1.719z+0.757)");
  const Config lag = load_config(kSrc + "/configs/dissertation/table4.3-lag.json");
  EXPECT_EQ(piezo::control::printed_form(lag.scenario.controller), "0.01 (z+1)/(z-1) * (z-0.85)/(z-0.97)");
  // 17 digits round-trip through the parser to the same coefficients.
  Config d = load_config(write_temp("designed2.json", kDesigned));
  const std::string full = piezo::control::printed_form(d.scenario.controller, 17);
  const auto parsed = piezo::control::parse_tf(full);
  const piezo::control::Controller back(parsed.gain, parsed.sections, 20e-6);
  const auto a = d.scenario.controller.transfer_function(), b = back.transfer_function();
  ASSERT_EQ(a.num.size(), b.num.size());
  for (std::size_t i = 0; i < a.num.size(); ++i) {
    EXPECT_NEAR(a.num[i], b.num[i], 1e-15 * std::abs(a.num[0]));
    EXPECT_NEAR(a.den[i], b.den[i], 1e-15);
  }
}

TEST(ConfigWriter, EveryShippedConfigRoundTrips) {
  // load -> write -> load gives the same scenario and options, on every shipped config.
  namespace fs = std::filesystem;
  const fs::path out = fs::path(::testing::TempDir()) / "roundtrip";
  fs::create_directories(out);
  int n = 0;
  std::vector<fs::path> files = {kDefault, write_temp("designed3.json", kDesigned)};
  for (const auto& e : fs::recursive_directory_iterator(kSrc + "/configs"))
    if (e.path().extension() == ".json" && e.path().filename() != "schema.json" && e.path() != fs::path(kDefault))
      files.push_back(e.path());
  for (const auto& f : files) {
    const Config a = load_config(f.string());
    const std::string written = (out / f.filename()).string();
    piezo::io::write_config(written, a);
    const Config b = load_config(written);
    EXPECT_TRUE(a.same_as(b)) << f;
    // And writing the reloaded config gives the same bytes.
    const auto ja = piezo::io::config_to_json(a, out.string()), jb = piezo::io::config_to_json(b, out.string());
    EXPECT_EQ(ja.dump(), jb.dump()) << f;
    ++n;
  }
  EXPECT_GE(n, 20);
}

TEST(ConfigWriter, DriftedScenarioWritesItsMapAsANumber) {
  // The written config holds the map the controller assumed, so a reload keeps the drift semantics.
  Config c = load_config(kSrc + "/configs/dissertation/table4.3-notch.json");
  config::set_text(c, "k", "45N/um");
  const std::string p = (std::filesystem::path(::testing::TempDir()) / "drifted.json").string();
  piezo::io::write_config(p, c);
  const Config back = load_config(p);
  EXPECT_TRUE(back.same_as(c));
  EXPECT_NEAR(back.scenario.chain.x_max, 45e-6, 1e-12);
}

TEST(ConfigWriter, AmplifierOutputImpedanceRoundTrips) {
  // chain.amplifier.r_out / l_out through the parameter layer, the writer and the loader.
  Config c = load_config(kDefault);
  config::set_text(c, "chain.amplifier.r_out", "5.3mOhm");
  config::set_text(c, "chain.amplifier.l_out", "0.95uH");
  EXPECT_DOUBLE_EQ(c.scenario.chain.amp.r_out, 5.3e-3);
  EXPECT_DOUBLE_EQ(c.scenario.chain.amp.l_out, 0.95e-6);
  const std::string p = (std::filesystem::path(::testing::TempDir()) / "zout.json").string();
  piezo::io::write_config(p, c);
  const Config back = load_config(p);
  EXPECT_TRUE(back.same_as(c));
  EXPECT_EQ(back.scenario.chain.amp.l_out, c.scenario.chain.amp.l_out);
  EXPECT_THROW(config::set_text(c, "chain.amplifier.l_out", "-1uH"), std::invalid_argument);  // schema bounds
}

TEST(Scenario, ProblemsListsEveryProblemWithoutThrowing) {
  Config c = load_config(kDefault);
  EXPECT_TRUE(c.problems().empty());
  c.scenario.actuator.m = -1;       // bypasses the layer on purpose
  c.scenario.chain.x_max = 0;
  c.sim.output_dt = 0;
  const auto p = c.problems();
  ASSERT_EQ(p.size(), 3u);
  EXPECT_NE(p[0].find("actuator.m"), std::string::npos);
  EXPECT_NE(p[1].find("chain.mapping.x_max"), std::string::npos);
  EXPECT_NE(p[2].find("simulation.output_dt"), std::string::npos);
}

TEST(Parameters, ChapterSevenHardwareByPath) {
  Config c = load_config(kSrc + "/configs/dissertation/ch7-branch-on.json");
  const config::Param d = config::param(c, "chain.branches[0].delay");
  EXPECT_EQ(d.path(), "chain.branches[0].delay");
  EXPECT_EQ(d.info().unit, "s");
  EXPECT_TRUE(d.info().plant);
  EXPECT_DOUBLE_EQ(d.get(c), 15e-6);
  config::set_text(c, "chain.branches.0.resistance", "0.5Ohm");  // the legacy index form too
  EXPECT_DOUBLE_EQ(c.scenario.chain.branches[0].resistance, 0.5);
  EXPECT_EQ(config::param(c, "chain.branches[0].resistance").check(0.0),
            "chain.branches[0].resistance: expected > 0 Ohm, got 0 Ohm");
  config::set_text(c, "chain.amplifier.chop_slew", "0.09A/us");
  EXPECT_DOUBLE_EQ(c.scenario.chain.amp.chop_slew, 0.09e6);
  EXPECT_EQ(config::param(c, "chain.amplifier.chop_fraction").check(1.2), "chain.amplifier.chop_fraction: expected <= 1, got 1.2");
  config::set_text(c, "chain.driver", "dc_supply");
  EXPECT_EQ(c.scenario.chain.driver, piezo::chain::DriverKind::dc_supply);
  EXPECT_NE(error_of([&] { config::set_text(c, "chain.driver", "battery"); }).find("chain.driver: expected one of"),
            std::string::npos);
  EXPECT_NE(error_of([&] { config::param(c, "chain.branches[0].delya"); }).find("did you mean 'chain.branches[].delay'"),
            std::string::npos);
  const auto names = config::parameter_names(c);
  for (const char* n : {"chain.branches[0].resistance", "chain.branches[0].delay", "chain.amplifier.chop_slew",
                        "chain.amplifier.chop_onset", "chain.amplifier.chop_fraction"})
    EXPECT_NE(std::find(names.begin(), names.end(), n), names.end()) << n;
  EXPECT_EQ(std::find(names.begin(), names.end(), "chain.amplifier.envelope[0].v"), names.end());  // no envelope
  c.scenario.chain.amp.envelope = {{0.0, 40.0, 25.0}, {150.0, 30.0, 20.0}};
  config::set(c, "chain.amplifier.envelope[1].i_sink", 18.0);
  EXPECT_DOUBLE_EQ(c.scenario.chain.amp.envelope[1].i_sink, 18.0);
  const auto with_env = config::parameter_names(c);
  EXPECT_NE(std::find(with_env.begin(), with_env.end(), "chain.amplifier.envelope[1].i_source"), with_env.end());
}

TEST(Scenario, ChapterSevenProblemsNameTheField) {
  Config c = load_config(kSrc + "/configs/dissertation/ch7-branch-on.json");
  EXPECT_TRUE(c.problems().empty());
  // Bypassing the layer on purpose: what a program could build by hand.
  auto& ch = c.scenario.chain;
  ch.amp.i_sink_max = -1;
  ch.amp.chop_fraction = 1.5;
  ch.amp.chop_onset = 0;
  ch.amp.envelope = {{0.0, 40.0, 25.0}, {0.0, 40.0, 0.0}};
  ch.branches.push_back({0.0, 3e-3});
  const auto p = c.problems();
  const std::vector<std::string> want = {
      "chain.amplifier.i_sink_max: expected >= 0 A (0 = unlimited), got -1 A",
      "chain.amplifier.chop_onset: expected 0 < value <= 1, got 0",
      "chain.amplifier.chop_fraction: expected 0 < value <= 1, got 1.5",
      "chain.amplifier.envelope[1].v: points must be in ascending voltage (0 V after 0 V)",
      "chain.amplifier.envelope[1].i_sink: expected > 0 A, got 0 A",
      "chain.branches[1].resistance: expected > 0 Ohm, got 0 Ohm",
      "chain.branches[1].delay: 3 ms is not within the simulation (t_end 2.5 ms)",
  };
  EXPECT_EQ(p, want);
}
}  // namespace parameters_cases
