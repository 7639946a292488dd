// Actuator identification (ch. 3) on the four shared captures, made by an independent program with
// known parameters (their *.truth.json): each capture, a joint fit, a poor start, the fitted
// scenario. These fits take seconds each, so they run in the Release job only (label "slow"); the
// sanitizer job runs the same code on the synthetic capture of identify_test.
//
// Tolerances are those the captures were made for: k, m, T within 2 %, C within 3 %, b within
// 10 % on the finely quantised captures; on the coarsely quantised Rigol capture the truth must
// lie within 3 reported standard errors (its quantisation step of 3.9 um on a 45 um stroke limits
// what any estimator can recover, so the honest answer is a wide standard error).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>

#include <nlohmann/json.hpp>

#include "batch/random.hpp"
#include "config/parameters.hpp"
#include "identify/identify.hpp"
#include "io/fit_output.hpp"

#include <fmt/format.h>
#include "io/config_loader.hpp"
#include "scope/readers.hpp"
#include "sim/simulator.hpp"
#include "identify_support.hpp"
#include "test_support.hpp"

namespace fs = std::filesystem;
using namespace piezo;

namespace {


std::map<std::string, double> truth(const std::string& stem) {
  std::ifstream f(kShared + stem + ".truth.json");
  EXPECT_TRUE(f.good()) << "missing " << kShared << stem << ".truth.json";
  const auto j = nlohmann::json::parse(f);
  std::map<std::string, double> t;
  for (const auto& [k, v] : j["params"].items()) t[k] = v.get<double>();
  return t;
}

identify::Measurement measure(const std::string& file, identify::ChannelMap map = {}) {
  return identify::prepare(scope::read_file(kShared + file), map);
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
    EXPECT_EQ(r.summary.termination, solvers::Termination::converged) << file << ": " << r.summary.message;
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
  ASSERT_EQ(r.summary.termination, solvers::Termination::converged) << r.summary.message;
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
  ASSERT_EQ(r.summary.termination, solvers::Termination::converged) << r.summary.message;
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
  ASSERT_EQ(r.summary.termination, solvers::Termination::converged) << r.summary.message;
  for (const char* name : {"C", "T", "m", "k", "b"})
    EXPECT_NEAR(param(r, name).value, param(good, name).value, 1e-6 * param(good, name).value) << name;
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


namespace {

double corr(const fit::Summary& s, const Eigen::MatrixXd& c, const std::string& a, const std::string& b) {
  Eigen::Index ia = -1, ib = -1;
  for (std::size_t j = 0; j < s.parameters.size(); ++j) {
    if (s.parameters[j].name == a) ia = static_cast<Eigen::Index>(j);
    if (s.parameters[j].name == b) ib = static_cast<Eigen::Index>(j);
  }
  EXPECT_TRUE(ia >= 0 && ib >= 0) << a << " " << b;
  return c(ia, ib);
}

}  // namespace

// Issue 21, 4: a datasheet stiffness of 90 N/um +- 5 % as a prior on the Keysight capture
// reduces |r(m, k)|, and the report shows prior and posterior and both correlation matrices. A
// prior 10 times looser than the data's own standard error leaves the fit as it was, to 1e-3.
TEST(Identify, PriorOnTheStiffness) {
  const Config base = base_with_r1();
  const auto m = measure("ppa40l-415g-tail150us.keysight.csv");
  const auto r0 = identify::identify(base, {m}, fit_options());
  auto opt = fit_options();
  opt.priors["k"] = {90e6, 0.05 * 90e6};
  const auto r1 = identify::identify(base, {m}, opt);
  ASSERT_EQ(r1.summary.termination, solvers::Termination::converged);
  const double r_mk0 = corr(r0.summary, r0.summary.correlation, "m", "k");
  const double r_mk1 = corr(r1.summary, r1.summary.correlation, "m", "k");
  const double r_mk1_data = corr(r1.summary, r1.summary.correlation_data, "m", "k");
  std::printf("|r(m,k)| without prior %.6f, with k = 90 N/um +- 5 %%: %.6f (data alone at that optimum %.6f)\n", std::fabs(r_mk0),
              std::fabs(r_mk1), std::fabs(r_mk1_data));
  EXPECT_GT(std::fabs(r_mk0), 0.99);
  EXPECT_LT(std::fabs(r_mk1), std::fabs(r_mk1_data));
  EXPECT_NEAR(r_mk1_data, r_mk0, 1e-3);
  ASSERT_TRUE(param(r1, "k").prior.has_value());
  EXPECT_DOUBLE_EQ(param(r1, "k").prior->sigma, 4.5e6);
  EXPECT_LT(param(r1, "k").std_error, param(r1, "k").std_error_data);
  const std::string table = io::fit_table(r1);
  EXPECT_NE(table.find("k   prior 90 MN/m +- 4.5 MN/m (5 %)   posterior 8"), std::string::npos) << table;
  EXPECT_NE(table.find("correlation: with the priors below the diagonal, without them above"), std::string::npos) << table;
  EXPECT_NE(table.find(fmt::format("k   strongest correlation r(k, m) = {:+.6f} without the priors, {:+.6f} with", r_mk1_data, r_mk1)),
            std::string::npos)
      << table;
  const auto j = io::fit_json(r1);
  EXPECT_TRUE(j.contains("correlation_without_prior"));
  EXPECT_DOUBLE_EQ(j["params"]["k"]["prior"]["mean"].get<double>(), 90e6);
  // A tight prior (an LCR-grade 0.1 %) breaks the correlation.
  opt.priors["k"] = {88e6, 0.001 * 88e6};
  const auto r2 = identify::identify(base, {m}, opt);
  const double r_mk2 = corr(r2.summary, r2.summary.correlation, "m", "k");
  std::printf("|r(m,k)| with k = 88 N/um +- 0.1 %%: %.6f\n", std::fabs(r_mk2));
  EXPECT_LT(std::fabs(r_mk2), std::fabs(r_mk0) - 5e-4);

  // 10x looser than the data: the same result to 1e-3.
  opt.priors["k"] = {90e6, 10 * param(r0, "k").std_error};
  const auto r3 = identify::identify(base, {m}, opt);
  for (const char* name : {"C", "T", "m", "k", "b"})
    EXPECT_NEAR(param(r3, name).value, param(r0, name).value, 1e-3 * param(r0, name).value) << name;
  std::printf("prior 10x looser (k = 90 N/um +- %.4g N/m): k %.6g vs %.6g without\n", 10 * param(r0, "k").std_error,
              param(r3, "k").value, param(r0, "k").value);
}
