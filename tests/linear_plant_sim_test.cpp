// piezo-sim run on a linear plant (config key "plant"): the digital loop co-simulated with a tf /
// ss / expr plant (src/sim/linear_plant_simulation.cpp). The reference values are computed here
// without any library code: the plant's exact ZOH solution from Eigen's matrix exponential of
// the augmented matrix [[A, B], [0, 0]] h (not lti::hold_integrals), the controller's difference
// equation written out, the computation delay as the split of each sample interval.
#include <algorithm>
#include <cmath>
#include <complex>
#include <fstream>
#include <string>
#include <vector>

#include <Eigen/Dense>
#include <fmt/format.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <unsupported/Eigen/MatrixFunctions>

#include "analysis/loop_analysis.hpp"
#include "config/parameters.hpp"
#include "io/config_loader.hpp"
#include "io/sweep_output.hpp"
#include "sim/simulator.hpp"
#include "sweep/plan.hpp"
#include "sweep/sweep.hpp"

namespace linear_plant_sim_cases {  // one namespace per file: the unity build of the test program joins files

using nlohmann::json;
using namespace piezo;

namespace {

// G(s) = w^2 p / ((s^2 + 2 zeta w s + w^2)(s + p)): a 500 Hz resonance (zeta 0.3) and a real pole
// at 3 krad/s, DC gain 1, in controllable canonical form in real time.
constexpr double kW = 2.0 * M_PI * 500.0, kZeta = 0.3, kP = 3000.0;
std::vector<double> den3() { return {1.0, 2 * kZeta * kW + kP, kW * kW + 2 * kZeta * kW * kP, kW * kW * kP}; }

struct Canonical {
  Eigen::Matrix3d A;
  Eigen::Vector3d B, C;
};
Canonical canonical() {
  const auto d = den3();
  Canonical c;
  c.A << -d[1], -d[2], -d[3], 1, 0, 0, 0, 1, 0;
  c.B << 1, 0, 0;
  c.C << 0, 0, kW * kW * kP;
  return c;
}

// x(t0 + h) = e^{Ah} x + int_0^h e^{As} ds B u, both blocks from one exponential.
void hold(const Canonical& g, double h, Eigen::Vector3d& x, double u) {
  if (h <= 0) return;
  Eigen::Matrix4d M = Eigen::Matrix4d::Zero();
  M.topLeftCorner<3, 3>() = g.A * h;
  M.topRightCorner<3, 1>() = g.B * h;
  const Eigen::Matrix4d E = M.exp();
  x = E.topLeftCorner<3, 3>() * x + E.topRightCorner<3, 1>() * u;
}

json scenario(json plant, json controller) {
  return {{"plant", std::move(plant)},
          {"controller", std::move(controller)},
          {"analysis", {{"domain", "discrete"}, {"discretize", "zoh"}}},
          {"simulation", {{"t_end", "3ms"}, {"output_dt", "1us"}}}};
}

sim::SimResult run(const json& doc) {
  const Config cfg = io::config_from_json(doc, ".", "linear.json");
  return sim::simulate(cfg.scenario, cfg.sim);
}

// The independent reference of the continuous case: a PI u_n = u_{n-1} + k (e_n - z0 e_{n-1})
// at Ts = 20 us, the DAC update tau after each sample, outputs every 1 us (right-continuous
// at the events).
std::vector<double> reference_rows(double k, double z0, double tau, double t_end) {
  const Canonical g = canonical();
  const double Ts = 20e-6, dt = 1e-6;
  Eigen::Vector3d x = Eigen::Vector3d::Zero();
  std::vector<double> y;
  double u_prev = 0.0, e_prev = 0.0, held = 0.0;
  const long n_samples = std::lround(t_end / Ts);
  long k_out = 0;
  for (long n = 0; n <= n_samples; ++n) {
    const double t_n = n * Ts;
    const double e = 1.0 - g.C.dot(x);  // unit step reference from t = 0
    const double u = u_prev + k * (e - z0 * e_prev);
    u_prev = u;
    e_prev = e;
    const double u_new = u;
    if (tau == 0.0) held = u_new;
    // rows in [t_n, t_n + tau) with the old input, then [t_n + tau, t_n + Ts) with the new one
    auto rows = [&](double t0, double t1, const Eigen::Vector3d& x0, double in) {
      for (; k_out * dt < t1 - 1e-12 && k_out * dt <= t_end + 1e-12; ++k_out) {
        Eigen::Vector3d xr = x0;
        hold(g, k_out * dt - t0, xr, in);
        y.push_back(g.C.dot(xr));
      }
    };
    if (n == n_samples) {
      rows(t_n, t_n + 1e-9, x, held);
      break;
    }
    if (tau > 0.0) {
      rows(t_n, t_n + tau, x, held);
      hold(g, tau, x, held);
      held = u_new;
      rows(t_n + tau, t_n + Ts, x, held);
      hold(g, Ts - tau, x, held);
    } else {
      rows(t_n, t_n + Ts, x, held);
      hold(g, Ts, x, held);
    }
  }
  return y;
}

json pi_controller(double tau) {
  // 0.05 (z - 0.9)/(z - 1): u_n = u_{n-1} + 0.05 (e_n - 0.9 e_{n-1})
  return {{"type", "feedback"}, {"tf", "0.05 (z-0.9)/(z-1)"}, {"computation_delay", tau}};
}

}  // namespace

// Issue 20, criterion 3: where nothing saturates, run gives the linear step response, here to
// 1e-9 of the unit step at every 1 us row (3001 rows), with a 7.74 us computation delay (the ch. 6
// MCU) that splits each sample interval, and without one.
TEST(LinearPlantRun, ContinuousTfEqualsTheExactZohStepResponse) {
  for (const double tau : {7.74e-6, 0.0}) {
    const json plant = {{"type", "tf"}, {"num", {kW * kW * kP}}, {"den", den3()}};
    const sim::SimResult r = run(scenario(plant, pi_controller(tau)));
    ASSERT_EQ(r.status, sim::Status::ok) << r.message;
    const std::vector<double> want = reference_rows(0.05, 0.9, tau, 3e-3);
    ASSERT_EQ(r.trace.size(), want.size());
    double worst = 0.0;
    for (std::size_t i = 0; i < want.size(); ++i) worst = std::max(worst, std::fabs(r.trace.x[i] - want[i]));
    EXPECT_LT(worst, 1e-9) << "tau " << tau;
    // The response is not trivial: it has risen most of the way by 3 ms.
    EXPECT_GT(r.trace.x.back(), 0.5);
    EXPECT_TRUE(r.warnings.empty());
    ASSERT_EQ(r.moves.size(), 1u);  // the step, with its metrics
    EXPECT_EQ(r.metrics.size(), 1u);
  }
}

// The same plant as an expression and as a state space: the same rows (the plant forms are one
// plant; to 1e-9 against the same reference).
TEST(LinearPlantRun, ExprAndSsPlantsRunTheSameLoop) {
  const Canonical g = canonical();
  const std::string expr = fmt::format("{:.17g}/((s^2+{:.17g}s+{:.17g})(s+{:.17g}))", kW * kW * kP, 2 * kZeta * kW,
                                       kW * kW, kP);
  const json ss = {{"type", "ss"},
                   {"A", {{g.A(0, 0), g.A(0, 1), g.A(0, 2)}, {1, 0, 0}, {0, 1, 0}}},
                   {"B", {{1}, {0}, {0}}},
                   {"C", {{0, 0, g.C(2)}}}};
  const std::vector<double> want = reference_rows(0.05, 0.9, 7.74e-6, 3e-3);
  for (const json& plant : {json{{"type", "expr"}, {"tf", expr}}, ss}) {
    const sim::SimResult r = run(scenario(plant, pi_controller(7.74e-6)));
    ASSERT_EQ(r.status, sim::Status::ok) << r.message;
    ASSERT_EQ(r.trace.size(), want.size());
    double worst = 0.0;
    for (std::size_t i = 0; i < want.size(); ++i) worst = std::max(worst, std::fabs(r.trace.x[i] - want[i]));
    EXPECT_LT(worst, 1e-9) << plant.dump();
  }
}

// Where the controller saturates the run is no longer the linear response: the limit shows in
// u, the run says so, and the clipped reference (anti-windup) is followed instead.
TEST(LinearPlantRun, SaturationDepartsFromTheLinearResponse) {
  json c = pi_controller(0.0);
  c["saturation"] = {{"min", -0.3}, {"max", 0.3}};
  const json plant = {{"type", "tf"}, {"num", {kW * kW * kP}}, {"den", den3()}};
  const sim::SimResult r = run(scenario(plant, c));
  ASSERT_EQ(r.status, sim::Status::ok) << r.message;
  const std::vector<double> linear = reference_rows(0.05, 0.9, 0.0, 3e-3);
  double worst = 0.0, u_max = 0.0;
  for (std::size_t i = 0; i < linear.size(); ++i) worst = std::max(worst, std::fabs(r.trace.x[i] - linear[i]));
  for (double u : r.trace.u) u_max = std::max(u_max, std::fabs(u));
  EXPECT_GT(worst, 1e-2);
  EXPECT_LE(u_max, 0.3);  // at the limit, or just below it while anti-windup holds the integrator
  EXPECT_GT(u_max, 0.29);
  ASSERT_FALSE(r.warnings.empty());
  EXPECT_NE(r.warnings.front().find("controller.saturation"), std::string::npos);
}

// A discrete plant (plant.dt = Ts) steps once per sample: y[n+1] = 0.9 y[n] + 0.1 u[n] under
// u[n] = 0.5 (1 - y[n]); rows between samples hold y[n]. An unstable loop is reported diverged.
TEST(LinearPlantRun, DiscretePlantStepsOncePerSampleAndDivergenceIsReported) {
  const json plant = {{"type", "tf"}, {"num", {0.1}}, {"den", {1, -0.9}}, {"dt", "20us"}};
  json doc = scenario(plant, {{"type", "feedback"}, {"tf", "0.5"}});
  doc["simulation"] = {{"t_end", "1ms"}, {"output_dt", "10us"}};
  const sim::SimResult r = run(doc);
  ASSERT_EQ(r.status, sim::Status::ok) << r.message;
  double y = 0.0;
  for (std::size_t n = 0; n <= 50; ++n) {
    ASSERT_LT(2 * n, r.trace.size());
    EXPECT_NEAR(r.trace.x[2 * n], y, 1e-15) << n;
    if (2 * n + 1 < r.trace.size()) {
      EXPECT_NEAR(r.trace.x[2 * n + 1], y, 1e-15) << n;
    }
    y = 0.9 * y + 0.1 * 0.5 * (1.0 - y);
  }
  // 1 + 0.5 * 0.1/(z - 0.9) * ... with gain 40: pole 0.9 - 4 = -3.1, outside the unit circle.
  doc["controller"]["tf"] = "40";
  const sim::SimResult bad = run(doc);
  EXPECT_EQ(bad.status, sim::Status::diverged);
  EXPECT_NE(bad.message.find("exceeds"), std::string::npos) << bad.message;
  // A discrete plant takes no fractional computation delay.
  doc["controller"]["computation_delay"] = "5us";
  doc["controller"]["tf"] = "0.5";
  EXPECT_THROW(run(doc), std::invalid_argument);
}

// --- sweep on a tf plant: coefficients by path, the disk_alpha column
namespace {
// The shipped tf plant (a 1.7 kHz resonance) under a PI it is stable with (GM 14.6 dB).
Config resonant() {
  return io::load_config(std::string(PIEZO_SOURCE_DIR) + "/configs/linear/tf-resonant-tune.json",
                         {"controller.tf=\"0.05 (z-0.9)/(z-1)\""});
}

// The disk margin's definition (skew 0): alpha_max = 1 / max_w |S(e^{jwTs}) - 1/2|, on a dense
// frequency grid refined by golden sections around the grid's worst point; no lti code.
double disk_alpha_by_definition(const lti::Rational& L) {
  const double w_nyq = M_PI / L.Ts;
  auto h = [&](double w) { return std::abs(1.0 / (1.0 + L.at(w)) - 0.5); };
  double best = 0.0, w_best = 0.0;
  const int n = 200000;
  for (int i = 0; i <= n; ++i) {
    const double w = w_nyq * std::pow(10.0, -6.0 * (1.0 - static_cast<double>(i) / n));
    if (h(w) > best) best = h(w), w_best = w;
  }
  double a = w_best * 0.9999, b = std::min(w_best * 1.0001, w_nyq);
  for (int k = 0; k < 200; ++k) {
    const double c = b - 0.618033988749895 * (b - a), d = a + 0.618033988749895 * (b - a);
    (h(c) > h(d) ? b : a) = h(c) > h(d) ? d : c;
  }
  return 1.0 / std::max(best, h(0.5 * (a + b)));
}
}  // namespace

// Scaling a tf plant's numerator by f scales L by f: every row's gain margin is the nominal one
// minus 20 log10 f (the phase crossing does not move); the disk_alpha column is the definition.
TEST(LinearPlantSweep, SweepsPlantCoefficientsByPathWithTheDiskColumn) {
  const Config base = resonant();
  const sweep::Plan plan = sweep::sensitivity_plan(base, {"plant.num[0]"}, "50%:150%", 5);
  sweep::Options o;
  o.threads = 1;
  const sweep::Result res = sweep::run(plan, base, o);
  ASSERT_EQ(res.rows.size(), 5u);
  const double gm0 = res.rows[2].gm_db;
  ASSERT_TRUE(std::isfinite(gm0));
  for (const auto& r : res.rows) {
    ASSERT_TRUE(r.error.empty()) << r.error;
    EXPECT_TRUE(r.stable);
    EXPECT_NEAR(r.gm_db, gm0 - 20.0 * std::log10(r.variant.factor), 1e-9) << r.variant.factor;
  }
  // The nominal row's disk_alpha against the definition on the analysed loop.
  const analysis::AnalysisResult a = analysis::analyze(base.scenario, base.analysis);
  EXPECT_NEAR(res.rows[2].disk_alpha, disk_alpha_by_definition(a.loop), 1e-7);
  EXPECT_LT(res.rows[4].disk_alpha, res.rows[2].disk_alpha);  // more plant gain, less margin
  const auto cols = io::sweep_columns(plan, false);
  EXPECT_NE(std::find(cols.begin(), cols.end(), "disk_alpha"), cols.end());
  // The parameter changes G itself (and the config written back): num[0] = 2 x nominal.
  Config c = base;
  config::set(c, "plant.num[0]", 2.0 * base.scenario.linear_plant->num[0]);
  EXPECT_NEAR(c.scenario.linear_plant->G.dc_gain(), 2.0 * base.scenario.linear_plant->G.dc_gain(), 1e-12);
  EXPECT_NE(c.scenario.linear_plant->config.find("228186000"), std::string::npos) << c.scenario.linear_plant->config;
  EXPECT_THROW(config::param(c, "plant.num[3]"), std::invalid_argument);     // one numerator coefficient only
}

// --- a measured frequency response (plant type frd)
namespace {
// python-control's margin_test.py tsys case: L = 1/(s^3 + 2 s^2 + 3 s + 4) under unity feedback,
// written as a Bode table (f [Hz], |G| [dB], phase [deg]) on n log-spaced points, 1e-3..100 rad/s.
std::string write_frd(const std::string& name, int n, bool linear) {
  const std::string path = ::testing::TempDir() + "/" + name;
  std::ofstream f(path);
  f << "f_hz,mag,phase_deg\n";
  for (int i = 0; i < n; ++i) {
    const double w = std::pow(10.0, -3.0 + 5.0 * i / (n - 1));
    const std::complex<double> s(0.0, w), g = 1.0 / (s * s * s + 2.0 * s * s + 3.0 * s + 4.0);
    f << fmt::format("{:.17g},{:.17g},{:.17g}\n", w / (2 * M_PI), linear ? std::abs(g) : 20 * std::log10(std::abs(g)),
                     std::arg(g) * 180 / M_PI);
  }
  return path;
}
}  // namespace

// Issue 20: analyze on measured data gives the margins and sensitivity peaks of the model it was
// measured from (python-control: GM 2.0 at 1.7321 rad/s, stability margin 0.417 at 1.662 rad/s).
// On 4001 points (1.25e-3 decades apart) linear interpolation in log f is good to ~1e-6 of
// the crossing; the peaks are taken at the points (|S| is flat at its peak: second order).
TEST(LinearPlantFrd, MarginsAndPeaksFromTheData) {
  for (const bool linear : {false, true}) {
    json plant = {{"type", "frd"}, {"file", write_frd(linear ? "lin.csv" : "db.csv", 4001, linear)}};
    if (linear) plant["magnitude"] = "linear";
    const Config cfg = io::config_from_json(
        {{"plant", plant}, {"controller", {{"type", "feedback"}, {"tf", "1"}}}, {"analysis", {{"domain", "continuous"}}}}, ".",
        "frd.json");
    const analysis::FrdAnalysis r = analysis::analyze_frd(cfg.scenario, cfg.analysis);
    EXPECT_NEAR(r.margins.gm.value, 20 * std::log10(2.0), 1e-7);
    EXPECT_NEAR(r.margins.gm.freq_hz * 2 * M_PI, std::sqrt(3.0), 1e-7);
    EXPECT_TRUE(r.margins.phase.empty());  // |L| <= 1/4 ... never 1
    EXPECT_NEAR(1.0 / r.sensitivity_peak.value, 0.417, 5e-4);
    // The model's exact figures, to the cubics' resolution (the peak's place is flat: 1e-4).
    const Config model = io::config_from_json({{"plant", {{"type", "tf"}, {"num", {1}}, {"den", {1, 2, 3, 4}}}},
                                               {"controller", {{"type", "feedback"}, {"tf", "1"}}},
                                               {"analysis", {{"domain", "continuous"}}}},
                                              ".", "model.json");
    const analysis::AnalysisResult m = analysis::analyze(model.scenario, model.analysis);
    EXPECT_NEAR(r.sensitivity_peak.value, m.sensitivity_peak.value, 1e-8 * m.sensitivity_peak.value);
    EXPECT_NEAR(r.sensitivity_peak.freq_hz, m.sensitivity_peak.freq_hz, 1e-4 * m.sensitivity_peak.freq_hz);
    EXPECT_NEAR(r.disk_margin.alpha, m.disk_margin.alpha, 1e-8 * m.disk_margin.alpha);
    EXPECT_TRUE(r.margins_positive);
  }
  // Three times the gain: GM 6.02 - 9.54 = -3.52 dB, unstable (as the model says): disk margin 0.
  const Config hot = io::config_from_json({{"plant", {{"type", "frd"}, {"file", write_frd("hot.csv", 4001, false)}}},
                                           {"controller", {{"type", "feedback"}, {"tf", "3"}}},
                                           {"analysis", {{"domain", "continuous"}}}},
                                          ".", "hot.json");
  const analysis::FrdAnalysis h = analysis::analyze_frd(hot.scenario, hot.analysis);
  EXPECT_NEAR(h.margins.gm.value, 20 * std::log10(2.0 / 3.0), 1e-6);
  EXPECT_FALSE(h.margins_positive);
  EXPECT_EQ(h.disk_margin.alpha, 0.0);
}

// What needs a model is refused in one line naming the plant type; the discrete loop adds the
// ZOH and the computation delay, which the model path's exact ZOH discretisation matches where
// the plant has rolled off long before Nyquist: sampled at 100 Hz, |G| at the sampling frequency
// is 4e-9 of |G| at the crossing (0.28 Hz), the aliasing the data's loop leaves out.
TEST(LinearPlantFrd, DiscreteLoopAndRefusals) {
  const json plant = {{"type", "frd"}, {"file", write_frd("d.csv", 4001, false)}};
  const json ctrl = {{"type", "feedback"}, {"tf", "1"}, {"sample_rate", "100Hz"}, {"computation_delay", "2ms"}};
  const json an = {{"domain", "discrete"}, {"discretize", "zoh"}};
  const Config cfg = io::config_from_json({{"plant", plant}, {"controller", ctrl}, {"analysis", an}}, ".", "frd.json");
  const analysis::FrdAnalysis r = analysis::analyze_frd(cfg.scenario, cfg.analysis);
  const Config model = io::config_from_json(
      {{"plant", {{"type", "tf"}, {"num", {1}}, {"den", {1, 2, 3, 4}}}}, {"controller", ctrl}, {"analysis", an}}, ".", "m.json");
  const analysis::AnalysisResult m = analysis::analyze(model.scenario, model.analysis);
  EXPECT_NEAR(r.margins.gm.value, m.margins.gm.value, 1e-6);
  EXPECT_NEAR(r.margins.gm.freq_hz, m.margins.gm.freq_hz, 1e-7 * m.margins.gm.freq_hz);
  EXPECT_NEAR(r.sensitivity_peak.value, m.sensitivity_peak.value, 1e-7 * m.sensitivity_peak.value);
  EXPECT_LT(r.margins.gm.value, 6.0);  // the 2 ms delay and the hold cost gain margin against the 6.02 dB of the s-domain loop
  for (const auto& what : {"poles", "run"}) {
    try {
      if (std::string(what) == "run") sim::simulate(cfg.scenario, cfg.sim);
      else analysis::analyze(cfg.scenario, cfg.analysis);
      ADD_FAILURE() << what;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("type frd"), std::string::npos) << e.what();
      EXPECT_EQ(std::string(e.what()).find('\n'), std::string::npos);
    }
  }
}
}  // namespace linear_plant_sim_cases
