#pragma once
/// @file loop_analysis.hpp
/// Linear analysis of a scenario's loop (ch. 4, appendix A): G(s) with the chain, its
/// discretisation G_d(z), L = C G_d with the scenario's controller object, T = L/(1+L),
/// S = 1/(1+L), every margin, the bandwidth, poles and zeros, and the closed-loop step response
/// with its metrics from the metrics module. Built on LoopEvaluator: analyze() is one
/// evaluate() plus the extras (all margins, all poles and zeros, |T| peak, Bode grid, root locus,
/// the sampled responses and the transfer functions for output).

#include <string>
#include <vector>

#include "analysis/analysis_options.hpp"
#include "analysis/loop_evaluator.hpp"
#include "lti/disk_margin.hpp"
#include "lti/margins.hpp"
#include "metrics/move_metrics.hpp"
#include "plant/state_space.hpp"
#include "scenario/scenario.hpp"

namespace piezo::analysis {

using lti::Complex;
using lti::Margins;
using lti::Peak;
using lti::Poly;
using lti::Rational;

struct BodeRow {
  double f_hz = 0.0;
  Complex Gc, G, C, L, T, S;  ///< Gc: the continuous plant, G: the one in the loop
};

struct RootLocusPoint {
  double gain = 1.0;                 ///< multiplies the loop gain
  std::vector<Complex> poles;        ///< closed-loop poles (z or s)
};

/// H(q) in the analysis: the linearisation and the margins without it (actuator.hysteresis).
struct HysteresisEffect {
  plant::HysteresisLinearisation lin;  ///< lin.active false: no hysteresis model
  lti::MarginPoint gm_off, pm_off, dm_off;  ///< nearest margins of the same loop with H = 0
  double dgm_db = 0.0, dpm_deg = 0.0, ddm_s = 0.0;  ///< with H minus without (NaN where one is missing)
};

struct AnalysisResult {
  AnalysisOptions options;
  double settling_band = 0.02;  ///< the band the step and move metrics used (the scenario's)
  HysteresisEffect hysteresis;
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
  lti::DiskMargin disk_margin;    ///< with skew ReportOptions::disk_skew (LoopSummary::disk_margin)
  Peak closed_loop_peak;          ///< max |T| (Mt, the resonant peak of r -> y)
  Peak plant_peak;                ///< max |G(s)| of the continuous plant (its resonance)
  double bandwidth_hz = NAN;      ///< |T| 3 dB below its DC value
  double plant_bandwidth_hz = NAN;  ///< |G| 3 dB below its DC value (Table 4.1's "bandwidth")
  std::vector<Root> poles, zeros;   ///< closed loop
  std::vector<Root> plant_poles, plant_zeros, controller_poles, controller_zeros;
  int dominant = -1;              ///< index in `poles` of the dominant pole (slowest decay, Im >= 0)
  std::vector<BodeRow> bode;
  StepResult step;
  /// Linear response to the reference's last move (LoopSummary::move): t from the move's first
  /// sample, y in metres; empty when there is no move or the domain is continuous.
  StepResult move;
  bool has_move = false;
  std::vector<RootLocusPoint> root_locus;
  std::vector<std::string> notes;  ///< assumptions the user should know about
};

/// The parts of the chain a linearisation leaves out, one note each (appended to `notes`): the
/// ch. 7 discharge branches (open until after RELEASE), a DC-supply driver's isolation switch
/// (closed until RELEASE) and the amplifier's current chopping. analyze() adds them for a
/// scenario with a physical chain.
void add_linearisation_notes(const chain::SignalChain& c, std::vector<std::string>& notes);

/// Runs the whole analysis. Throws std::invalid_argument with a one-line message on bad input
/// (and for a measured plant, which has no model: analyze_frd).
AnalysisResult analyze(const Scenario& sc, const AnalysisOptions& opt);

/// What a measured frequency response (plant type "frd") gives: the loop on the data's grid.
struct FrdAnalysis {
  AnalysisOptions options;
  std::vector<BodeRow> bode;   ///< at the data's frequencies (below Nyquist in the discrete domain); Gc = G = the data
  Margins margins;             ///< crossings between data points, by cubics in log f (|L| in dB, unwrapped phase)
  Peak sensitivity_peak;       ///< max |S| (between the points by the same cubics)
  Peak closed_loop_peak;       ///< max |T|
  lti::DiskMargin disk_margin; ///< alpha_max = 1 / max |S + (sigma - 1)/2|
  double f_min_hz = NAN, f_max_hz = NAN;  ///< the range the figures come from
  /// The nearest gain and phase margins are >= 0: with a stable open loop, a stable closed loop
  /// (false: unstable, disk margin 0).
  bool margins_positive = true;
  std::vector<std::string> notes;
};

/// The loop L = C G on a measured G(j w): continuous domain, L = C's static gain times G;
/// discrete, L(e^{jwTs}) = C(e^{jwTs}) G(jw) H(jw) e^{-jw tau} z^{-d} with the ZOH's
/// H(jw) = (1 - e^{-jwTs}) / (jwTs), the computation delay tau and analysis.delay_samples d, at
/// the data's frequencies below Nyquist (the data above Nyquist is assumed not to alias back).
/// Margins and peaks come from the data; nothing that needs a model (stability, poles, step).
/// Throws std::invalid_argument unless sc.linear_plant is measured.
FrdAnalysis analyze_frd(const Scenario& sc, const AnalysisOptions& opt);

/// Roots of a polynomial of r, as Root records.
std::vector<Root> describe_roots(const Rational& r, const Poly& p);

}  // namespace piezo::analysis
