#pragma once
/// @file loop_evaluator.hpp
/// The loop evaluator for tight loops (tune, sweep): the plant of one scenario is modelled and
/// discretised once (G(s) with the chain, G_d(z) by c2d, its bandwidth and resonance peak), then
/// every call to evaluate(C) forms L = C G_d, T = L/(1+L), S = 1/(1+L) in fixed-size buffers and
/// returns the small summary a tuner needs: stability, largest pole radius, dominant pole, the
/// nearest gain / phase / delay margins, Ms = max |S|, the bandwidth of T, the unit-step metrics,
/// and the linear response to the scenario's own reference move (the quantity the co-simulation
/// measures), both through metrics::evaluate.
///
/// In the discrete domain evaluate() does not allocate after the first call for loops up to
/// kMaxOrder (plant degree + controller degree, delays included). The continuous domain (C(s) the
/// inverse-Tustin equivalent of C(z)) allocates in the step response and has no reference move.

#include <array>
#include <optional>
#include <cmath>
#include <span>
#include <vector>

#include "analysis/analysis_options.hpp"
#include "control/controller.hpp"
#include "lti/disk_margin.hpp"
#include "lti/margins.hpp"
#include "lti/polynomial.hpp"
#include "lti/system.hpp"
#include "metrics/move_metrics.hpp"
#include "reference/trajectory.hpp"
#include "scenario/scenario.hpp"

namespace piezo::analysis {

/// A pole or zero, in its own plane and in the s-plane.
struct Root {
  lti::Complex v;       ///< sigma*w0 = s (continuous) or z (discrete)
  lti::Complex s;       ///< equivalent s [rad/s] (s = ln(z)/Ts)
  double radius = NAN;  ///< |z| (discrete) ; NaN for continuous
  double wn_hz = NAN;   ///< |s| / 2 pi
  double zeta = NAN;    ///< -Re(s)/|s|
};

/// Root record of a root x of the variable (sigma or z) of r.
Root describe_root(const lti::RationalView& r, lti::Complex x);
/// The order analyze() lists roots in: by wn, then the upper half-plane first.
bool root_order(const Root& a, const Root& b);

/// A sampled unit-step response (analyze()'s output form).
struct StepResult {
  std::vector<double> t, y;
  double final_value = NAN;  ///< DC gain of T
  bool bounded = false;      ///< false when the loop is unstable or the response blew up (metrics NaN)
  metrics::MoveMetrics m;
};

/// Step response of T (discrete: one sample per Ts; continuous: exact ZOH samples on a
/// 2000-point grid) over `duration`, and its metrics (metrics::evaluate from 0 to T's DC gain).
/// Stops early when |y| exceeds 1e6 times the final value.
StepResult step_response(const lti::Rational& T, double duration, double settling_band);

/// What evaluate(C) returns.
struct LoopSummary {
  bool feedback = true;          ///< false for a feed-forward controller: r -> y = C G, no loop
  bool stable = false;           ///< every closed-loop pole inside the unit circle (Re s < 0)
  double max_pole_radius = NAN;  ///< discrete: largest |z| of the closed-loop poles
  double max_pole_real = NAN;    ///< continuous: largest Re(s) [rad/s]
  bool has_dominant = false;
  Root dominant;                 ///< slowest-decaying closed-loop pole with Im >= 0
  /// Nearest gain [dB] / phase [deg] margins, smallest delay margin [s]. Discrete:
  /// lti::nearest_margins_grid on one lti::FeatureGrid of the closed-loop poles and the poles and
  /// zeros of L (those of T and S are among them), shared with Ms and the bandwidth; continuous:
  /// lti::nearest_margins.
  lti::MarginPoint gm, pm, dm;
  /// Ms = max |S| (NaN when unstable or feed-forward). Discrete: lti::peak_gain_grid on that
  /// grid; continuous: lti::peak_gain.
  lti::Peak sensitivity_peak;
  /// |T| 3 dB below its DC value (NaN when unstable). Discrete: lti::bandwidth_grid on that grid;
  /// continuous: lti::bandwidth.
  double bandwidth_hz = NAN;
  /// Disk margin of L with skew ReportOptions::disk_skew (alpha 0 when the loop under unity
  /// feedback is unstable). Discrete feedback loops: lti::disk_margin_grid on the grid above;
  /// otherwise lti::disk_margin.
  lti::DiskMargin disk_margin;
  double final_value = NAN;      ///< DC gain of T
  bool step_bounded = false;     ///< false when unstable or the response blew up (metrics NaN)
  metrics::MoveMetrics step;     ///< unit step of T, from 0 to T's DC gain, over ReportOptions::step_duration
  bool has_move = false;         ///< the scenario's reference has a move (discrete domain only)
  bool move_bounded = false;
  /// Linear response to the reference's last move (trapezoid tail ramp, step, or pwl move) as the
  /// controller samples it, from rest at the move's start level, over step_duration: metrics from
  /// move.x_start to move.x_end as the co-simulation reports them. y is the loop's output, the
  /// sensed position: the travel itself when the sensor and divider have no dynamics.
  metrics::MoveMetrics move;
};

class LoopEvaluator {
 public:
  /// Largest loop degree evaluated without allocation.
  static constexpr std::size_t kMaxOrder = 16;

  /// Models and discretises the scenario's plant (and samples its reference) once. Uses
  /// report.step_duration and report.settling_band; the Bode grid and root locus are analyze()'s.
  /// Throws std::invalid_argument for invalid options or a plant that cannot be modelled.
  LoopEvaluator(const Scenario& sc, const LoopOptions& loop, const ReportOptions& report = {});

  /// Summary of the loop closed by C (its structure, gain, sections and delay). C's sample time
  /// must be the scenario controller's. Throws std::invalid_argument for a bad C(z) or a loop of
  /// degree above kMaxOrder. The reference is valid until the next call.
  const LoopSummary& evaluate(const control::Controller& C);
  /// The same for C(z) given by its coefficients (descending powers of z, sample time that of the
  /// scenario's controller).
  const LoopSummary& evaluate(lti::PolyView c_num, lti::PolyView c_den,
                              control::Structure structure = control::Structure::feedback);

  // The cached plant.
  const lti::Rational& plant() const { return plant_; }  ///< G in the loop's domain (G_d(z) with delay, or G(s))
  const lti::Rational& plant_continuous() const { return plant_c_; }  ///< normalised G(s) with the chain
  double plant_bandwidth_hz() const { return plant_bw_hz_; }  ///< |G(s)| 3 dB below DC (Table 4.1)
  const lti::Peak& plant_peak() const { return plant_peak_; }  ///< max |G(s)| (the resonance)
  const LoopOptions& loop_options() const { return loop_; }
  const ReportOptions& report_options() const { return report_; }
  /// The settling band of the step and move metrics: the scenario's metrics.settling_band.
  double settling_band() const { return band_; }
  /// The scenario reference's last move (meaningful when the summary's has_move is true).
  const reference::Move& reference_move() const { return move_; }

  // What the last evaluate() built (views into the evaluator; valid until the next call).
  const LoopSummary& summary() const { return sum_; }
  lti::RationalView controller() const;   ///< C(z) (delay included), or C(s)
  lti::RationalView loop() const;         ///< L = C G
  lti::RationalView closed() const;       ///< r -> y: T = L/(1+L), or C G for a feed-forward C
  lti::RationalView sensitivity() const;  ///< S = 1/(1+L)
  /// Closed-loop poles sorted by root_order. Discrete: only those within 1e-6 of the largest
  /// radius are polished in double-double (analyze() lists all poles polished).
  std::span<const Root> poles() const { return {poles_.data(), n_poles_}; }
  /// Unit-step response samples (t from 0) and the reference-move response (t from the move's first sample).
  std::span<const double> step_t() const;
  std::span<const double> step_y() const;
  std::span<const double> move_t() const { return {move_t_.data(), n_move_}; }
  std::span<const double> move_y() const { return {move_y_.data(), n_move_}; }
  /// The reference's last move itself, normalised ((x_ref - x_start)/(x_end - x_start)), at the
  /// samples of move_t() (all step_duration of them).
  std::span<const double> move_reference() const { return move_r_; }
  /// The controller's output u [m] along the reference-move response of the last evaluate()
  /// (same samples as move_t()): C(z) applied to the error r - y, from the steady state at the
  /// move's start (u = x_start / G(1)). Empty without a bounded move response. The control
  /// effort the chain must deliver (DAC command, amplifier voltage and current) follows from it.
  std::span<const double> move_u();

 private:
  static constexpr std::size_t kCap = kMaxOrder + 1;  // coefficients
  void check_ts(double Ts) const;
  // The stages of evaluate().
  void form_loop(lti::PolyView c_num, lti::PolyView c_den);
  void closed_loop_poles(LoopSummary& s);
  void margins_continuous(LoopSummary& s);
  void margins_discrete(LoopSummary& s);
  void step_and_move(LoopSummary& s);

  LoopOptions loop_;
  ReportOptions report_;
  double band_ = 0.02;  // Scenario::metrics.settling_band
  lti::Rational plant_c_, plant_;
  std::vector<lti::Complex> plant_poles_z_;  // roots of G_d(z)'s denominator (discrete domain)
  std::vector<lti::Complex> plant_zeros_z_;  // and of its numerator
  double plant_bw_hz_ = NAN;
  lti::Peak plant_peak_;
  double Ts_ = 0.0;
  std::optional<metrics::Hcb> hcb_;

  // Reference move, sampled once at construction.
  reference::Move move_;
  bool has_move_ = false, move_is_step_ = false;
  std::vector<double> move_r_;  // (x_ref - x_start)/(x_end - x_start) at the move's samples
  std::vector<double> move_t_, move_y_, step_t_, step_y_, ones_, move_e_, move_u_;
  std::size_t n_move_ = 0, n_step_ = 0, step_count_ = 0;

  // The loop of the last evaluate().
  std::array<double, kCap> c_num_{}, c_den_{}, l_num_{}, l_den_{}, ch_{};
  std::size_t nc_num_ = 0, nc_den_ = 0, nl_num_ = 0, nl_den_ = 0, n_ch_ = 0;
  lti::Rational c_cont_;            // continuous domain: C(s)
  std::vector<double> cont_t_, cont_y_;  // continuous domain: step samples
  std::array<lti::Complex, kCap> roots_{};
  std::array<Root, kCap> poles_{};
  std::size_t n_poles_ = 0;
  bool feedback_ = true;
  LoopSummary sum_;
};

}  // namespace piezo::analysis
