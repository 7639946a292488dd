#pragma once
/// @file loop_analysis.hpp
/// Linear analysis of a scenario's loop (ch. 4, appendix A): G(s) with the chain, its
/// discretisation G_d(z), L = C G_d with the scenario's controller object, T = L/(1+L),
/// S = 1/(1+L), every margin, the bandwidth, poles and zeros, and the closed-loop step response
/// with its metrics from the metrics module.

#include <string>
#include <vector>

#include "analysis/analysis_options.hpp"
#include "lti/margins.hpp"
#include "metrics/move_metrics.hpp"
#include "scenario/scenario.hpp"

namespace piezo::analysis {

using lti::Complex;
using lti::Margins;
using lti::Peak;
using lti::Poly;
using lti::Rational;

/// A pole or zero, in its own plane and in the s-plane.
struct Root {
  Complex v;            ///< sigma*w0 = s (continuous) or z (discrete)
  Complex s;            ///< equivalent s [rad/s] (s = ln(z)/Ts)
  double radius = NAN;  ///< |z| (discrete) ; NaN for continuous
  double wn_hz = NAN;   ///< |s| / 2 pi
  double zeta = NAN;    ///< -Re(s)/|s|
};

struct BodeRow {
  double f_hz = 0.0;
  Complex Gc, G, C, L, T, S;  ///< Gc: the continuous plant, G: the one in the loop
};

struct StepResult {
  std::vector<double> t, y;
  double final_value = NAN;  ///< DC gain of T
  bool bounded = false;      ///< false when the loop is unstable or the response blew up (metrics NaN)
  metrics::MoveMetrics m;
};

struct RootLocusPoint {
  double gain = 1.0;                 ///< multiplies the loop gain
  std::vector<Complex> poles;        ///< closed-loop poles (z or s)
};

struct AnalysisResult {
  AnalysisOptions options;
  Rational plant_continuous;  ///< normalised G(s) with the chain poles that were included
  Rational plant;             ///< G in the loop's domain (G_d(z) with plant delay, or G(s))
  Rational controller;        ///< C(z) (controller delay included) or the static gain
  Rational loop;    ///< L = C G
  Rational closed;  ///< r -> y: L/(1+L), or C G itself when the controller is feed-forward
  Rational sens;    ///< S = 1/(1+L)
  bool feedback = true;       ///< false for a feed-forward (open-loop) controller
  Margins margins;
  bool stable = false;
  double max_pole_radius = NAN;   ///< discrete: largest |z| of the closed-loop poles
  double max_pole_real = NAN;     ///< continuous: largest Re(s)
  Peak sensitivity_peak;          ///< max |S| (Ms); 1/Ms is the modulus margin
  Peak closed_loop_peak;          ///< max |T| (Mt, the resonant peak of r -> y)
  Peak plant_peak;                ///< max |G(s)| of the continuous plant (its resonance)
  double bandwidth_hz = NAN;      ///< |T| 3 dB below its DC value
  double plant_bandwidth_hz = NAN;  ///< |G| 3 dB below its DC value (Table 4.1's "bandwidth")
  std::vector<Root> poles, zeros;   ///< closed loop
  std::vector<Root> plant_poles, plant_zeros, controller_poles, controller_zeros;
  int dominant = -1;              ///< index in `poles` of the dominant pole (slowest decay, Im >= 0)
  std::vector<BodeRow> bode;
  StepResult step;
  std::vector<RootLocusPoint> root_locus;
  std::vector<std::string> notes;  ///< assumptions the user should know about
};

/// Runs the whole analysis. Throws std::invalid_argument with a one-line message on bad input.
AnalysisResult analyze(const Scenario& sc, const AnalysisOptions& opt);

/// Step response of T (discrete: one sample per Ts; continuous: exact ZOH samples on a
/// 2000-point grid) over `duration`, and its metrics (metrics::evaluate from 0 to T's DC gain).
/// Stops early when |y| exceeds 1e6 times the final value.
StepResult step_response(const Rational& T, double duration, double settling_band);

/// Roots of a polynomial of r, as Root records.
std::vector<Root> describe_roots(const Rational& r, const Poly& p);

}  // namespace piezo::analysis
