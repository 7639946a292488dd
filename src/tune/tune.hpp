#pragma once
/// @file tune.hpp
/// Tuning of PI + notch / lead / lag controllers to a switching-motion spec (ch. 4.2). The
/// verdict is the co-simulated switching motion of the full chain (DAC range and resolution,
/// amplifier voltage and current limits, sensor, delay); the discretised loop is the fast guide.
///
/// Stages, per filter family (docs/tune.md):
///  1. an initial design from the dissertation's tuning principles (initial_design);
///  2. the linear stage on the discretised loop the scenario defines (analysis::LoopEvaluator):
///     NLopt ISRES (global, seeded) then COBYLA, under the targets, the robustness floors
///     (GM >= 6 dB, PM >= 40 deg unless given) and the control effort along the reference move;
///     optionally robust over a box of plant parameters (section 4.3);
///  3. the co-simulation stage: the best few distinct candidates of stage 2 are co-simulated
///     (sim::simulate, metrics only, integrator auto, every robust sample in parallel) and the
///     best is refined by COBYLA on the co-simulated move of the scenario's reference;
///  4. the verdict: a family meets the spec when its co-simulated move meets every time-domain
///     target (worst robust sample) and its loop meets the floors and loop targets; the ranking
///     says why each family won or lost, and names the binding physical limit.

#include <cmath>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "solvers/resolved.hpp"
#include "solvers/termination.hpp"
#include "config/config.hpp"
#include "control/design.hpp"
#include "metrics/move_metrics.hpp"
#include "tune/options.hpp"
#include "tune/spec.hpp"

namespace piezo::tune {

/// What a candidate achieves on the discretised loop, in the units of Quantity.
struct LoopNumbers {
  bool stable = false;
  double max_pole_radius = 0.0;
  double gm_db = 0, pm_deg = 0, bandwidth_hz = 0, peak_s_db = 0;
  double disk_alpha = 0;      ///< disk margin alpha_max (0 when unstable)
  metrics::MoveMetrics step;  ///< unit step of T (Table 4.3)
  bool has_move = false;
  metrics::MoveMetrics move;  ///< linear response to the scenario's reference move
};
/// The value of q in `n` read on response r (NaN when it is not defined there).
double value_of(const LoopNumbers& n, Quantity q, Response r);

/// One target's outcome.
struct TargetResult {
  Target target;
  double value = 0.0;  ///< what decides it: co-simulated (time domain, verdict cosim) or loop value,
                       ///< the worst case over the robust box
  double model = NAN;  ///< the linear loop's value (worst case), for comparison
  bool met = false;
};

/// Time at a physical limit during the reference's last move, from a co-simulation.
struct LimitHit {
  std::string what;     ///< "DAC ceiling", "DAC floor", "amplifier voltage ceiling", ..., "source limit", "sink limit"
  double level = 0.0;   ///< the limit [V] or [A]
  std::string unit;     ///< "V" or "A"
  double seconds = 0.0; ///< time spent there within the move's window
  std::string words;    ///< "the DAC sits at its 7.5 V ceiling for 120 us of the release"
};

/// The co-simulated move of a candidate (worst case over the robust samples).
struct CosimNumbers {
  bool done = false;
  std::string status;              ///< "ok" | "diverged" | "refused" | the error
  metrics::MoveMetrics move;       ///< the nominal plant's last move
  metrics::MoveMetrics worst;      ///< worst over the robust samples (= move without a box)
  std::size_t samples = 0;         ///< co-simulated plants (1 + robust samples)
  std::vector<LimitHit> limits;    ///< binding limits during the nominal move, longest first
  std::vector<std::string> why;    ///< where model and co-simulation disagree: why, in words
};

/// The tuned controller of one family.
struct FamilyResult {
  Family family = Family::notch;
  bool stable = false;    ///< stable at the nominal plant and every robust sample
  bool feasible = false;  ///< every target met by the verdict's measure (worst case over the samples)
  bool model_feasible = false;  ///< every target met on the linear loop
  control::ControllerDesign design;  ///< the scenario's controller with gain and sections tuned
  control::ControllerDesign initial;  ///< where the optimisation started (tuning principles)
  LoopNumbers nominal;      ///< at the nominal plant
  LoopNumbers worst;        ///< worst case over the robust samples (= nominal without a box)
  CosimNumbers cosim;       ///< the co-simulated move (verdict cosim)
  std::vector<TargetResult> targets;
  double objective = 0.0;   ///< the objective's value (worst case; co-simulated for a time-domain objective)
  std::size_t evaluations = 0;  ///< loop evaluations (candidates x samples)
  std::size_t cosim_runs = 0;   ///< co-simulations (candidates x samples)
  std::string reason;       ///< in words: why it won or lost
};

/// Stability of the tuned controller along one robust parameter.
struct RobustReport {
  std::string name, path, unit;
  double nominal = 0.0;
  double asked_lo = 0, asked_hi = 0;    ///< SI
  double stable_lo = 0, stable_hi = 0;  ///< SI: the stable interval containing the nominal value,
                                        ///< the other parameters nominal (scanned from 5 % to 400 %)
  bool lo_capped = false, hi_capped = false;  ///< the scan reached its end still stable
};

/// The winner's full co-simulation (sim::simulate with the config's own options, trace kept).
struct Verification {
  bool done = false;
  std::string status;      ///< "ok" | "diverged" | "refused" | the error
  metrics::MoveMetrics cosim;  ///< the scenario reference's last move in the co-simulation
  std::vector<std::string> warnings;  ///< limits hit, disagreements between model and co-simulation
};

/// Curves of the winner for plots: the model's response (the spec's response) and the
/// co-simulated last move as normalised travel p(t) = (x - x_start)/(x_end - x_start) from the
/// move's start, and the Bode data of L with its nearest margins.
struct Curves {
  std::vector<double> model_t, model_p, cosim_t, cosim_p;
  std::vector<double> f_hz, l_db, l_deg;
  double gm_db = NAN, gm_hz = NAN, pm_deg = NAN, pm_hz = NAN;
};

struct Result {
  Spec spec;                           ///< the spec in force: the given targets and the default floors
  Verdict verdict = Verdict::cosim;
  /// The scenario's plant is a generic linear one (tf / zpk / ss / expr): no chain to
  /// co-simulate, so the co-simulation stage is skipped and the verdict is the linear loop.
  bool linear_plant = false;
  std::vector<FamilyResult> families;  ///< ranked: the winner first
  /// The filter family as given ("auto": all four; one family: itself) and the winner's.
  solvers::Resolved filter;
  control::ControllerDesign winner;    ///< families.front().design
  Verification verification;
  std::vector<RobustReport> robust;
  std::size_t box_points = 0, box_unstable = 0;  ///< the final check of the box
  std::size_t evaluations = 0, cosim_runs = 0;
  Curves curves;
  /// The reference's own last move (its samples as the controller sees them): a rise target
  /// below its rise cannot be met by tracking it.
  metrics::MoveMetrics reference;
  std::string statement;  ///< one paragraph: what was met, or which targets cannot be, the binding limit and the compromise
  /// converged: the winner meets every target; no_convergence: the best compromise, some target
  /// missed; failure: no family tuned, or the winner's own co-simulation did not run to its end.
  solvers::Termination termination() const {
    if (families.empty() || (verification.done && verification.status != "ok")) return solvers::Termination::failure;
    return families.front().feasible ? solvers::Termination::converged : solvers::Termination::no_convergence;
  }
  bool usable() const { return solvers::usable(termination()); }
  const std::string& message() const { return statement; }
};

/// The dissertation's starting point for a family on this loop (GUIDE §4): notch at the plant
/// resonance w_r with zeta_z = zeta_r (eq. 4.7), zeta_p >= w_BW/(2 w_r) (eq. 4.8) for the
/// bandwidth the rise target asks (rise ~ 0.35/f_BW); lead/lag from phi_max at the crossover
/// (eq. 4.12-4.14); the PI zero at the crossover and the gain for |L| = 1 there.
control::ControllerDesign initial_design(const Config& cfg, Family f, const Spec& spec);

/// A controller as a design of family f (PI zero; notch frequencies and dampings by z = exp(s Ts);
/// lead / lag zero and pole), when its sections are a PI and that filter; the tune starts from it
/// too. Empty for any other structure.
std::optional<control::ControllerDesign> design_of(const control::Controller& c, Family f);

/// Tunes every family of opt.families and ranks them. Throws std::invalid_argument for an
/// invalid spec, options or scenario (before any work).
Result tune(const Config& cfg, const Spec& spec, const Options& opt);

/// The config with the tuned controller in place (piezo-sim and piezo-sweep read it as it is).
Config tuned_config(const Config& cfg, const control::ControllerDesign& d);

}  // namespace piezo::tune
