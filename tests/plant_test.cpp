// The one plant description: its equilibria against the closed forms of eq. 3.4 / 5.2, the
// simulator's Jacobian against a finite difference of its right-hand side, the Van Loan blocks
// against the scalar closed form, and the analysis state space against C (sI - A)^-1 B of the
// SI description.
#include <cmath>
#include <complex>
#include <string>
#include <vector>

#include <Eigen/LU>
#include <gtest/gtest.h>

#include "io/config_loader.hpp"
#include "lti/discretize.hpp"
#include "plant/plant.hpp"
#include "plant/state_space.hpp"
#include "sim/integrator.hpp"
#include "sim/plant.hpp"
#include "sim/options.hpp"

namespace plant_cases {  // one namespace per file: the unity build of the test program joins files

namespace pl = piezo::plant;
using piezo::io::load_config;

namespace {
std::string cfg(const std::string& name) { return std::string(PIEZO_SOURCE_DIR) + "/configs/" + name; }

// C (sI - A)^-1 B for one output row and one input column of the SI description.
std::complex<double> si_response(const pl::Description& d, int out, int in, double w) {
  using CM = Eigen::Matrix<std::complex<double>, pl::kStates, pl::kStates>;
  CM M = -d.A.cast<std::complex<double>>();
  for (int i = 0; i < pl::kStates; ++i)
    if (d.active[i]) M(i, i) += std::complex<double>(0.0, w);
    else M(i, i) = 1.0;  // inactive states: no dynamics, zero input
  const Eigen::Matrix<std::complex<double>, pl::kStates, 1> b = d.B.col(in).cast<std::complex<double>>();
  const Eigen::Matrix<std::complex<double>, pl::kStates, 1> x = M.partialPivLu().solve(b);
  return (d.C.row(out).cast<std::complex<double>>() * x)(0) + d.D(out, in);
}
}  // namespace

TEST(Plant, EquilibriumIsTheStaticDeflection) {
  // At 150 V and rest: Vc = 150 V, x = T V / k = 27 * 150 / 90e6 = 45 um, I = 0 (eq. 3.4, 5.2);
  // the ch. 5 probe (-8 mV/um, 1 V offset) reads 1 - 8000 * 45e-6 = 0.64 V, the divider a third.
  const auto sc_cf = load_config(cfg("dissertation/ch5-case2-open.json"));
  const auto& sc = sc_cf.scenario;
  const pl::Description d = pl::describe(sc.actuator, sc.chain);
  const auto u = pl::input(150.0, 0.0);
  const auto y = d.equilibrium(u);
  const auto o = d.outputs(y, u);
  EXPECT_NEAR(o[pl::kOutX], 45e-6, 1e-15);
  EXPECT_NEAR(o[pl::kOutVc], 150.0, 1e-9);
  EXPECT_NEAR(o[pl::kOutVamp], 150.0, 1e-9);
  EXPECT_NEAR(o[pl::kOutCurrent], 0.0, 1e-9);
  EXPECT_NEAR(o[pl::kOutVsensor], 0.64, 1e-12);
  EXPECT_NEAR(o[pl::kOutVadc], 0.64 * 0.333333333333, 1e-12);
  EXPECT_NEAR(o[pl::kOutXsensed], 45e-6, 1e-15);  // the nominal inverse undoes gain, offset and ratio
  EXPECT_EQ(d.order(), 5);                         // divider ideal in this config
  // A 90 N push adds F/k = 1 um; the same deflection with the voltage at the terminals.
  EXPECT_NEAR(d.equilibrium(pl::input(150.0, 90.0))[pl::kPos], 46e-6, 1e-15);
  const pl::Description t = pl::describe(sc.actuator, sc.chain, pl::InputAt::terminals);
  EXPECT_NEAR(t.equilibrium(pl::input(150.0, 90.0))[pl::kPos], 46e-6, 1e-15);
  EXPECT_EQ(t.order(), 3);  // v, x, sensor
}

TEST(Plant, JacobianIsTheFiniteDifferenceOfTheRightHandSide) {
  // Full chain (300 kHz amplifier, 10 kHz sensor, 35 kHz divider), in the linear range and with the
  // sink limit active. Central differences with steps 1e-6 of each state's scale: the RHS is
  // affine in y (piecewise), so the difference is exact up to rounding; 1e-7 of the largest entry
  // of the row (the clamp removes 1/(RC) = 1.04e5 from a row whose largest entry is T/C = 2.8e6).
  const auto sc_cf = load_config(cfg("default.json"));
  const auto& sc = sc_cf.scenario;
  const piezo::sim::Plant plant(sc);
  piezo::sim::Held h;
  h.v = 100.0;
  const piezo::sim::State scale = plant.scale();
  piezo::sim::State lin, sink;
  lin << 80.0, 75.0, 0.01, 20e-6, 0.1, 0.03, 0.0;  // (the loop current state is inactive without l_out)
  sink << 0.0, 60.0, -0.2, 20e-6, 0.1, 0.03, 0.0;  // (0 - 60)/1 Ohm = -60 A, beyond the 25 A sink limit
  ASSERT_FALSE(plant.current_limited(0.0, lin, h));
  ASSERT_TRUE(plant.current_limited(0.0, sink, h));
  for (const auto& y : {lin, sink}) {
    piezo::sim::StateMatrix J;
    plant.jacobian(0.0, y, h, J);
    for (int j = 0; j < piezo::sim::kStates; ++j) {
      const double e = 1e-6 * scale[j];
      piezo::sim::State yp = y, ym = y, fp, fm;
      yp[j] += e;
      ym[j] -= e;
      plant.derivatives(0.0, yp, h, fp);
      plant.derivatives(0.0, ym, h, fm);
      const piezo::sim::State fd = (fp - fm) / (2 * e);
      for (int i = 0; i < piezo::sim::kStates; ++i)
        EXPECT_NEAR(J(i, j), fd[i], 1e-7 * (J.row(i).cwiseAbs().maxCoeff() + 1.0)) << i << "," << j;
    }
  }
  // While clipped, Vc' = I_sink/C - (T/C) v: dVc'/dVc = 0 instead of -1/(RC).
  piezo::sim::StateMatrix J;
  plant.jacobian(0.0, sink, h, J);
  EXPECT_EQ(J(piezo::sim::kVc, piezo::sim::kVc), 0.0);
  piezo::sim::State dy;
  plant.derivatives(0.0, sink, h, dy);
  EXPECT_NEAR(dy[piezo::sim::kVc], (-25.0 - sc.actuator.T * -0.2) / sc.actuator.C, 1e-6);
}

TEST(Plant, HoldIntegralsAreTheScalarClosedForm) {
  // x' = a x + b u: phi = e^{ah}, gamma = b (e^{ah} - 1)/a, ramp = b (e^{ah} - 1 - a h)/(a^2 h).
  const double a = -3.0e4, b = 2.5e4, h = 20e-6;
  Eigen::MatrixXd A(1, 1), B(1, 1);
  A << a;
  B << b;
  const auto z = piezo::lti::hold_integrals(A, B, h, true);
  const double e = std::exp(a * h);
  EXPECT_NEAR(z.phi(0, 0), e, 1e-15);
  EXPECT_NEAR(z.gamma(0, 0), b * (e - 1) / a, 1e-14);
  EXPECT_NEAR(z.ramp(0, 0), b * (e - 1 - a * h) / (a * a * h), 1e-14);
}

TEST(Plant, AnalysisStateSpaceIsTheScaledSiDescription) {
  // The scaled lti model (u [m] -> sensed x [m]) equals g_in C (jw - A)^-1 B of the SI description
  // at DC and over 10 Hz .. 30 kHz, for the full ch. 5 chain (inverted probe with offset) and the
  // default chain with a divider pole. g_in = V/m from u to the amplifier target.
  for (const char* c : {"dissertation/ch5-case2-notch.json", "default.json"}) {
    const auto sc_cf = load_config(cfg(c));
  const auto& sc = sc_cf.scenario;
    const pl::Description d = pl::describe(sc.actuator, sc.chain);
    const piezo::lti::Rational g = piezo::lti::to_rational(pl::plant_state_space(sc, true));
    const double g_in = sc.chain.v_span / sc.chain.x_max * sc.chain.amp.gain;
    EXPECT_NEAR(g.dc_gain(), g_in * si_response(d, pl::kOutXsensed, pl::kInV, 0.0).real(), 1e-12) << c;
    EXPECT_NEAR(g.dc_gain(), 1.0, 1e-9) << c;  // x_max auto: the normalised plant of Table A.1
    for (double f : {10.0, 300.0, 1690.0, 5000.0, 30e3}) {
      const std::complex<double> ref = g_in * si_response(d, pl::kOutXsensed, pl::kInV, 2 * M_PI * f);
      EXPECT_LT(std::abs(g.at(2 * M_PI * f) - ref) / std::abs(ref), 1e-10) << c << " " << f << " Hz";
    }
  }
}

TEST(Plant, FractionalInputDelayIsTheModifiedZTransform) {
  // tau = 0 is plain ZOH; tau = Ts is ZOH times z^-1; tau = Ts/2 on a first-order plant
  // x' = -a x + a u has G(z) = ((1 - p^(1/2)) z + p^(1/2) - p) / (z (z - p)), p = e^{-a Ts}.
  piezo::lti::StateSpace c;
  c.domain = piezo::lti::Domain::continuous;
  c.w0 = 1.0;
  c.A = Eigen::MatrixXd::Constant(1, 1, -2000.0);
  c.B = Eigen::VectorXd::Constant(1, 2000.0);
  c.C = Eigen::RowVectorXd::Constant(1, 1.0);
  const double Ts = 20e-6;
  piezo::lti::C2dOptions o{piezo::lti::Method::zoh, 0.0, 0.0};
  const auto g0 = piezo::lti::to_rational(piezo::lti::c2d(c, Ts, o));
  o.input_delay = Ts;
  const auto g1 = piezo::lti::to_rational(piezo::lti::c2d(c, Ts, o));
  o.input_delay = Ts / 2;
  const auto gh = piezo::lti::to_rational(piezo::lti::c2d(c, Ts, o));
  const double p = std::exp(-2000.0 * Ts), q = std::exp(-1000.0 * Ts);
  for (double f : {10.0, 1e3, 2e4}) {
    const double w = 2 * M_PI * f;
    const std::complex<double> z = std::exp(std::complex<double>(0, w * Ts));
    EXPECT_LT(std::abs(g1.at(w) - g0.at(w) / z), 1e-12) << f;
    EXPECT_LT(std::abs(gh.at(w) - ((1 - q) * z + q - p) / (z * (z - p))), 1e-12) << f;
  }
  o.method = piezo::lti::Method::tustin;
  EXPECT_THROW(piezo::lti::c2d(c, Ts, o), std::invalid_argument);  // no exact fractional delay
  o.method = piezo::lti::Method::zoh;
  o.input_delay = 1.5 * Ts;
  EXPECT_THROW(piezo::lti::c2d(c, Ts, o), std::invalid_argument);
}

TEST(Plant, JacobianWithEnvelopeAndBranchIsTheFiniteDifference) {
  // Ch. 7: on a V-I envelope the limit follows V_amp (dI/dV_amp = the envelope's slope, 0.1 A/V
  // here), and a closed branch adds -G/C to dVc'/dVc. Same central differences as above.
  const auto sc_cf = load_config(cfg("default.json"), {R"(chain.amplifier.envelope=[{"v":"0V","i_source":"40A","i_sink":"10A"},{"v":"150V","i_source":"40A","i_sink":"25A"}])"});
  const piezo::sim::Plant plant(sc_cf.scenario);
  const piezo::sim::State scale = plant.scale();
  piezo::sim::State sink;
  sink << 60.0, 120.0, -0.2, 20e-6, 0.1, 0.03, 0.0;  // raw (60 - 120)/1 Ohm = -60 A; limit at 60 V: -16 A
  for (double g : {0.0, 0.5}) {
    piezo::sim::Held h;
    h.v = 0.0;
    h.g_branch = g;
    ASSERT_TRUE(plant.current_limited(0.0, sink, h));
    piezo::sim::StateMatrix J;
    plant.jacobian(0.0, sink, h, J);
    for (int j = 0; j < piezo::sim::kStates; ++j) {
      const double e = 1e-6 * scale[j];
      piezo::sim::State yp = sink, ym = sink, fp, fm;
      yp[j] += e;
      ym[j] -= e;
      plant.derivatives(0.0, yp, h, fp);
      plant.derivatives(0.0, ym, h, fm);
      const piezo::sim::State fd = (fp - fm) / (2 * e);
      for (int i = 0; i < piezo::sim::kStates; ++i)
        EXPECT_NEAR(J(i, j), fd[i], 1e-7 * (J.row(i).cwiseAbs().maxCoeff() + 1.0)) << g << ": " << i << "," << j;
    }
    const double C = sc_cf.scenario.actuator.C;
    EXPECT_NEAR(J(piezo::sim::kVc, piezo::sim::kVamp), -0.1 / C, 1e-9 / C);
    EXPECT_NEAR(J(piezo::sim::kVc, piezo::sim::kVc), -g / C, 1e-9 / C);
    EXPECT_NEAR(plant.current(0.0, sink, h), -16.0, 1e-12);
  }
}

// The amplifier's output impedance (ch. 7.1: 5.3 mOhm + 0.95 uH).
namespace {
const std::vector<std::string> kImpedance = {"chain.amplifier.r_out=5.3mOhm", "chain.amplifier.l_out=0.95uH"};
std::vector<std::string> with_impedance(std::vector<std::string> a) {
  a.insert(a.begin(), kImpedance.begin(), kImpedance.end());
  return a;
}
}  // namespace

TEST(Plant, OutputInductanceIsASeventhStateOnlyWhenSet) {
  const auto a_cf = load_config(cfg("dissertation/ch5-case2-notch.json"));
  const auto b_cf = load_config(cfg("dissertation/ch5-case2-notch.json"), kImpedance);
  const pl::Description a = pl::describe(a_cf.scenario.actuator, a_cf.scenario.chain);
  const pl::Description b = pl::describe(b_cf.scenario.actuator, b_cf.scenario.chain);
  EXPECT_FALSE(a.active[pl::kIout]);
  EXPECT_TRUE(b.active[pl::kIout]);
  EXPECT_EQ(b.order(), a.order() + 1);
  EXPECT_DOUBLE_EQ(b.r_loop, a_cf.scenario.actuator.R + 5.3e-3);
  // The static deflection and the zero DC current are unchanged; the current output is the state.
  const auto u = pl::input(150.0, 0.0);
  const auto ya = a.equilibrium(u), yb = b.equilibrium(u);
  EXPECT_NEAR(yb[pl::kPos], ya[pl::kPos], 1e-15);
  EXPECT_NEAR(b.output(pl::kOutCurrent, yb, u), 0.0, 1e-9);
  // Bypassed with the amplifier where the input is the amplifier's output or the terminals.
  EXPECT_FALSE(pl::describe(b_cf.scenario.actuator, b_cf.scenario.chain, pl::InputAt::amplifier_output).active[pl::kIout]);
  // The linear analysis carries it: still the scaled SI description (1e-10 over 10 Hz .. 30 kHz).
  const piezo::lti::StateSpace ss = pl::plant_state_space(b_cf.scenario, true);
  EXPECT_EQ(ss.A.rows(), b.order());
  const piezo::lti::Rational g = piezo::lti::to_rational(ss);
  const auto& ch = b_cf.scenario.chain;
  const double g_in = ch.v_span / ch.x_max * ch.amp.gain;
  EXPECT_NEAR(g.dc_gain(), 1.0, 1e-9);
  for (double f : {10.0, 1690.0, 5000.0, 30e3}) {
    const std::complex<double> ref = g_in * si_response(b, pl::kOutXsensed, pl::kInV, 2 * M_PI * f);
    EXPECT_LT(std::abs(g.at(2 * M_PI * f) - ref) / std::abs(ref), 1e-10) << f << " Hz";
  }
}

TEST(Plant, OutputInductanceWithAMovingOrDroppingLimitIsRefused) {
  // A limit holds the inductor current; an envelope (the limit follows V_amp) or chopping (the
  // limit drops) would make the state jump.
  for (const char* set : {"chain.amplifier.chop_slew=0.09A/us",
                          "chain.amplifier.envelope=[{\"v\":0,\"i_source\":40,\"i_sink\":25}]"}) {
    try {
      load_config(cfg("dissertation/ch5-case2-notch.json"), {"chain.amplifier.l_out=0.95uH", set});
      FAIL() << "accepted: " << set;
    } catch (const std::exception& e) {
      EXPECT_NE(std::string(e.what()).find("chain.amplifier.l_out: an output inductance is not supported together"),
                std::string::npos)
          << e.what();
    }
  }
  EXPECT_NO_THROW(load_config(cfg("dissertation/ch5-case2-notch.json"), kImpedance));
}

TEST(Plant, OutputInductanceJacobianIsTheFiniteDifferenceFreeAndAtTheLimit) {
  const auto sc_cf = load_config(cfg("default.json"), kImpedance);
  const piezo::sim::Plant plant(sc_cf.scenario);
  piezo::sim::Held h;
  h.v = 100.0;
  const piezo::sim::State scale = plant.scale();
  piezo::sim::State y = plant.equilibrium(50.0, 0.0);
  y[pl::kIout] = -25.0;
  for (auto mode : {piezo::sim::AmpMode::free, piezo::sim::AmpMode::sink}) {
    piezo::sim::StateMatrix J;
    plant.jacobian(0.0, y, h, mode, J);
    for (int j = 0; j < piezo::sim::kStates; ++j) {
      const double e = 1e-6 * scale[j];
      piezo::sim::State yp = y, ym = y, fp, fm;
      yp[j] += e;
      ym[j] -= e;
      plant.derivatives(0.0, yp, h, mode, fp);
      plant.derivatives(0.0, ym, h, mode, fm);
      const piezo::sim::State fd = (fp - fm) / (2 * e);
      for (int i = 0; i < piezo::sim::kStates; ++i)
        EXPECT_NEAR(J(i, j), fd[i], 1e-7 * J.row(i).cwiseAbs().maxCoeff() + 1e-300) << i << "," << j;
    }
  }
  // At the sink limit the current is held (I' = 0 on the limit) and C Vc' sees the limit.
  piezo::sim::State dy;
  plant.derivatives(0.0, y, h, piezo::sim::AmpMode::sink, dy);
  EXPECT_EQ(dy[pl::kIout], 0.0);
  EXPECT_DOUBLE_EQ(dy[pl::kVc], (-25.0 - sc_cf.scenario.actuator.T * y[pl::kVel]) / sc_cf.scenario.actuator.C);
}

TEST(Plant, OutputInductanceGivesTheSeriesRlcStepResponse) {
  // The actuator as a pure capacitor (T = 1e-6 N/V: the mechanics load Vc by ~T^2/(k C) ~ 1e-15
  // relative), the amplifier ideal (bandwidth 0, unlimited: the step peaks at ~200 A) stepping to
  // V = 100 V at t = 0 through
  // R = R_damp + r_out (0.2 Ohm + 5.3 mOhm) and L = 0.95 uH: underdamped series RLC,
  // Vc(t) = V (1 - e^{-a t} (cos wd t + a/wd sin wd t)), a = R/(2L), wd^2 = 1/(LC) - a^2,
  // I(t) = V/(wd L) e^{-a t} sin wd t. CVODE (the remainder on the held solution) and the exact
  // path against it to 1e-6 of V over 60 us in 0.25 us rows.
  auto sc_cf = load_config(cfg("default.json"), with_impedance({"chain.amplifier.bandwidth=0", "actuator.R=0.2Ohm",
                                                                 "chain.amplifier.i_source_max=0", "chain.amplifier.i_sink_max=0"}));
  auto& sc = sc_cf.scenario;
  sc.actuator.T = 1e-6;
  const piezo::sim::Plant plant(sc);
  const double R = 0.2 + 5.3e-3, L = 0.95e-6, C = sc.actuator.C, V = 100.0;
  const double a = R / (2 * L), wd = std::sqrt(1.0 / (L * C) - a * a);
  ASSERT_GT(1.0 / (L * C), a * a);  // underdamped
  piezo::sim::Held h;
  h.v = V;
  const double t_end = 60e-6;
  piezo::sim::SimOptions opt;
  for (int which = 0; which < 2; ++which) {
    auto in = which == 0 ? piezo::sim::make_cvode(plant, opt) : piezo::sim::make_exact(plant, sc);
    piezo::sim::State y = plant.initial_state();
    in->reset(0.0, y, h, t_end, piezo::sim::Jump::other);
    double err_v = 0.0, err_i = 0.0;
    for (int k = 1; k <= 240; ++k) {
      const double t = k * 0.25e-6;
      in->advance(t, y);
      const double e = std::exp(-a * t);
      const double vc = V * (1.0 - e * (std::cos(wd * t) + a / wd * std::sin(wd * t)));
      const double i = V / (wd * L) * e * std::sin(wd * t);
      err_v = std::max(err_v, std::fabs(y[pl::kVc] - vc));
      err_i = std::max(err_i, std::fabs(plant.current(t, y, h) - i));
    }
    EXPECT_LT(err_v, 1e-6 * V) << (which == 0 ? "cvode" : "exact");
    EXPECT_LT(err_i, 1e-6 * V / R) << (which == 0 ? "cvode" : "exact");
  }
}
}  // namespace plant_cases
