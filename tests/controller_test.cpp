#include <cmath>
#include <complex>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "test_support.hpp"

#include "control/controller.hpp"

namespace controller_cases {  // one namespace per file: the unity build of the test program joins files

using namespace piezo::control;

namespace {
const double Ts = 20e-6;
const char* kNotch = "0.296 (z-0.7)/(z-1) * (z^2-1.922z+0.966)/(z^2-1.719z+0.757)";
}  // namespace

TEST(TfExpression, ParsesFigure47NotchAsPrinted) {
  const auto p = parse_tf(kNotch);
  EXPECT_DOUBLE_EQ(p.gain, 0.296);
  ASSERT_EQ(p.sections.size(), 2u);
  EXPECT_EQ(p.sections[0].order, 1);
  EXPECT_DOUBLE_EQ(p.sections[0].b[1], -0.7);
  EXPECT_DOUBLE_EQ(p.sections[0].a[1], -1.0);
  EXPECT_TRUE(p.sections[0].integrating());
  EXPECT_EQ(p.sections[1].order, 2);
  EXPECT_DOUBLE_EQ(p.sections[1].b[1], -1.922);
  EXPECT_DOUBLE_EQ(p.sections[1].b[2], 0.966);
  EXPECT_DOUBLE_EQ(p.sections[1].a[1], -1.719);
  EXPECT_DOUBLE_EQ(p.sections[1].a[2], 0.757);
  EXPECT_FALSE(p.sections[1].integrating());
}

TEST(TfExpression, OtherFormsAndErrors) {
  auto lag = parse_tf("0.010 (z+1)/(z-1) * (z-0.85)/(z-0.97)");
  EXPECT_DOUBLE_EQ(lag.gain, 0.010);
  EXPECT_DOUBLE_EQ(lag.sections[1].a[1], -0.97);
  auto strict = parse_tf("2/(z-0.5)");  // strictly proper: b = [0, 1]
  EXPECT_DOUBLE_EQ(strict.gain, 2.0);
  EXPECT_DOUBLE_EQ(strict.sections[0].b[0], 0.0);
  EXPECT_DOUBLE_EQ(strict.sections[0].b[1], 1.0);
  EXPECT_THROW(parse_tf("(z^2-1)/(z-1)"), std::invalid_argument);  // improper
  EXPECT_THROW(parse_tf("0.3 (z-0.7"), std::invalid_argument);
  EXPECT_THROW(parse_tf("0.3 z-0.7"), std::invalid_argument);
  EXPECT_THROW(parse_tf(""), std::invalid_argument);
  EXPECT_THROW(parse_tf("0x10 (z-1)/(z-0.5)"), std::invalid_argument);  // the one number grammar
}

// The controller's tf is read by the one transfer-function parser (lti), of any degree: a factor
// of degree > 2 is split into sections of degree <= 2 at its roots; powers and sums are accepted.
TEST(TfExpression, AnyDegreeIsSplitIntoSections) {
  using C = std::complex<double>;
  const C points[] = {C(2.0, 0.0), std::polar(1.0, 0.3), std::polar(0.9, 2.0), std::polar(1.0, 3.0)};
  // z^3 - 1 = (z - 1)(z^2 + z + 1), z^3 - 0.5: a real root 0.5^(1/3) and a complex pair.
  const auto cubic = parse_tf("(z^3-1)/(z^3-0.5)");
  ASSERT_EQ(cubic.sections.size(), 2u);
  EXPECT_EQ(cubic.sections[0].order + cubic.sections[1].order, 3);
  for (const C z : points) {
    const C want = (z * z * z - 1.0) / (z * z * z - 0.5);
    EXPECT_LT(std::abs(sections_at(cubic, z) - want), 1e-12 * std::abs(want)) << z;
  }
  // A sixth-order denominator with roots clustered near z = 1 (fast sampling), and a power.
  const auto lag = parse_tf("0.02 (z-0.9)^2 (z+1) / ((z-1)(z-0.99)(z-0.98)(z^3-2.4z^2+1.91z-0.5))");
  for (const C z : points) {
    const C want = 0.02 * (z - 0.9) * (z - 0.9) * (z + 1.0) /
                   ((z - 1.0) * (z - 0.99) * (z - 0.98) * (z * z * z - 2.4 * z * z + 1.91 * z - 0.5));
    EXPECT_LT(std::abs(sections_at(lag, z) - want), 1e-10 * std::abs(want)) << z;
  }
  int order = 0;
  for (const auto& s : lag.sections) order += s.order;
  EXPECT_EQ(order, 6);
  // A sum: 0.3 (z - 0.7)/(z - 1)^2 + 1 = (z^2 - 1.7 z + 0.79)/(z - 1)^2, one second-order section.
  const auto sum = parse_tf("0.3 (z-0.7)/(z-1)^2 + 1");
  for (const C z : points) {
    const C want = 0.3 * (z - 0.7) / ((z - 1.0) * (z - 1.0)) + 1.0;
    EXPECT_LT(std::abs(sections_at(sum, z) - want), 1e-13 * std::abs(want)) << z;
  }
  // A written first-order factor stays one section with its coefficients exactly.
  const auto pow3 = parse_tf("(z-0.5)^3/(z-0.25)^3");
  ASSERT_EQ(pow3.sections.size(), 3u);
  for (const auto& s : pow3.sections) {
    EXPECT_EQ(s.b[1], -0.5);
    EXPECT_EQ(s.a[1], -0.25);
  }
}

TEST(Controller, TransferFunctionIsTheProductOfSections) {
  const auto p = parse_tf(kNotch);
  Controller c(p.gain, p.sections, Ts);
  const auto tf = c.transfer_function();
  // 0.296 (z - 0.7)(z^2 - 1.922 z + 0.966) / ((z - 1)(z^2 - 1.719 z + 0.757))
  const std::vector<double> num{0.296, 0.296 * (-1.922 - 0.7), 0.296 * (0.966 + 0.7 * 1.922), 0.296 * (-0.7 * 0.966)};
  const std::vector<double> den{1.0, -1.719 - 1.0, 0.757 + 1.719, -0.757};
  ASSERT_EQ(tf.num.size(), 4u);
  for (int i = 0; i < 4; ++i) {
    EXPECT_NEAR(tf.num[i], num[i], 1e-15);
    EXPECT_NEAR(tf.den[i], den[i], 1e-15);
  }
  Controller d(p.gain, p.sections, Ts, Structure::feedback, {}, 2);
  EXPECT_EQ(d.transfer_function().den.size(), 6u);  // z^-2 delay
}

TEST(Controller, DifferenceEquationMatchesEq55And56) {
  // Direct-form-I difference equations 5.5 (PI) and 5.6 (notch), written out independently.
  const auto p = parse_tf(kNotch);
  Controller c(p.gain, p.sections, Ts);
  double e1 = 0, pi1 = 0, pi2 = 0, n1 = 0, n2 = 0;
  for (int n = 0; n < 500; ++n) {
    const double e = std::sin(0.05 * n) + (n > 100 ? 1.0 : 0.0);
    const double pi = pi1 + 0.296 * (e - 0.7 * e1);
    const double notch = pi - 1.922 * pi1 + 0.966 * pi2 + 1.719 * n1 - 0.757 * n2;
    e1 = e;
    pi2 = pi1;
    pi1 = pi;
    n2 = n1;
    n1 = notch;
    ASSERT_NEAR(c.step(e), notch, 1e-12 * (1 + std::fabs(notch))) << "sample " << n;
  }
}

TEST(Controller, DelayAndAntiWindup) {
  Controller d(1.0, {pi(0.5)}, Ts, Structure::feedback, {}, 1);
  EXPECT_DOUBLE_EQ(d.step(1.0), 0.0);  // one sample late
  EXPECT_DOUBLE_EQ(d.step(1.0), 1.0);  // y0 = e0
  // A PI clipped at 1: with anti-windup the integrator holds, so the output leaves the limit as
  // soon as the error turns negative; without, it stays clipped until the wound-up state unwinds.
  Saturation s{std::nullopt, 1.0, true};
  Controller aw(0.1, {pi(0.0)}, Ts, Structure::feedback, s), wind(0.1, {pi(0.0)}, Ts, Structure::feedback,
                                                                   Saturation{std::nullopt, 1.0, false});
  for (int n = 0; n < 100; ++n) aw.step(1.0), wind.step(1.0);
  EXPECT_TRUE(aw.saturated());
  EXPECT_LT(aw.step(-1.0), 1.0);
  EXPECT_DOUBLE_EQ(wind.step(-1.0), 1.0);
}

TEST(Controller, NotchDesignReproducesThePrintedCoefficients) {
  // Fig. 4.4: zeros at the 1680 Hz resonance (zeta_r ~ 0.082), poles with zeta_p ~ 0.65.
  // The printed notch zeros z^2 - 1.922 z + 0.966 map (z = e^{sTs}) to f = 1686 Hz, zeta = 0.0816;
  // the poles z^2 - 1.719 z + 0.757 to f = 1664 Hz, zeta = 0.666.
  const auto n = notch(1686.3, 0.0816, 1663.6, 0.666, Ts);
  EXPECT_NEAR(n.b[1] / n.b[0], -1.922, 1e-3);
  EXPECT_NEAR(n.b[2] / n.b[0], 0.966, 1e-3);
  EXPECT_NEAR(n.a[1], -1.719, 1e-3);
  EXPECT_NEAR(n.a[2], 0.757, 1e-3);
  EXPECT_NEAR((n.b[0] + n.b[1] + n.b[2]) / (1 + n.a[1] + n.a[2]), 1.0, 1e-12);  // unity DC gain
  EXPECT_THROW(lead_lag(0.85, 0.97, true), std::invalid_argument);   // that is a lag
  EXPECT_NO_THROW(lead_lag(0.75, 0.25, true));
}

TEST(Controller, ExportedCCodeComputesTheSameOutputs) {
  const auto p = parse_tf(kNotch);
  Controller c(p.gain, p.sections, Ts, Structure::feedback, Saturation{0.0, 45e-6, true}, 1);
  const std::string dir = ::testing::TempDir();
  const std::string src = dir + "/piezo_ctrl_test.c", exe = dir + "/piezo_ctrl_test";
  {
    std::ofstream f(src);
    f << c.c_code("ctl") << "\n#include <stdio.h>\n#include <math.h>\n"
      << "int main(void) { int n; ctl_reset(); for (n = 0; n < 400; ++n) {"
         " double e = 1e-5 * sin(0.07 * n) + (n > 50 ? 2e-5 : 0.0);"
         " printf(\"%.17g\\n\", ctl_step(e)); } return 0; }\n";
  }
  const std::string cmd = std::string(PIEZO_C_COMPILER) + " -std=c99 -O2 -o " + exe + " " + src + " -lm";
  ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;
  FILE* out = popen(exe.c_str(), "r");
  ASSERT_NE(out, nullptr);
  for (int n = 0; n < 400; ++n) {
    double expect = c.step(1e-5 * std::sin(0.07 * n) + (n > 50 ? 2e-5 : 0.0)), got = 0;
    ASSERT_EQ(std::fscanf(out, "%lf", &got), 1);
    ASSERT_EQ(got, expect) << "sample " << n;  // same operations in the same order: bit-identical
  }
  pclose(out);
}
}  // namespace controller_cases
