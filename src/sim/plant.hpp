#pragma once
/// @file plant.hpp
/// The simulated plant: the one linear description (plant/plant.hpp) plus what is not linear or
/// not stationary: the amplifier's current clamp, the hysteresis slot H(q) of eq. 5.1, the
/// external force F_ext(t) and the base vibration x_base(t). The ODE right-hand side and its
/// analytic Jacobian (CVODE) and the exact propagation (exact_zoh.cpp) are derived from it.

#include <array>
#include <cmath>

#include <Eigen/Core>

#include "plant/plant.hpp"
#include "scenario/scenario.hpp"

namespace piezo::sim {

using reference::Drive;
using reference::DriveAt;
using reference::DriveHold;

constexpr int kStates = piezo::plant::kStates;
constexpr int kInputs = piezo::plant::kInputs;
using State = piezo::plant::StateVector;
using StateMatrix = piezo::plant::StateMatrix;
using InputMatrix = piezo::plant::InputMatrix;
using InputVector = piezo::plant::InputVector;
using piezo::plant::kIout;
using piezo::plant::kPos;
using piezo::plant::kVamp;
using piezo::plant::kVc;
using piezo::plant::kVdiv;
using piezo::plant::kVel;
using piezo::plant::kVsen;

/// Most MRC elements of a hysteresis model (actuator.hysteresis.elements).
constexpr int kMaxElements = 16;

/// What an MRC element does (H(q) of eq. 5.1, Fig. 2.18(c)): it sticks (voltage k (q - s), s
/// constant) or slips at +v_break (`up`) or -v_break (`down`), its slip s following q.
enum class Slip : signed char { down = -1, stick = 0, up = 1 };

/// The hysteresis state: one mode and one slip per element. A slipping element's slip is
/// q -+ v_break/k (it follows the charge), so it is not integrated: only the sticking elements'
/// s are kept, and the mode changes are CVODE root functions (docs/model.md, "Hysteresis").
struct HystState {
  int n = 0;                                ///< elements
  std::array<double, kMaxElements> s{};     ///< [C] slips of the sticking elements
  std::array<Slip, kMaxElements> mode{};    ///< explicit mode of each element
  bool operator==(const HystState&) const = default;
};

/// The driving voltage between two events and the disturbance state.
/// V(t) = v + v_slope (t - t0), or drive->value(t) when `drive` is set (CVODE on an interpolated
/// drive, which is continuous and needs no restart at its samples).
struct Held {
  double v = 0.0;          ///< [V] amplifier target (digital loop) or drive voltage at t0
  double v_slope = 0.0;    ///< [V/s]
  double t0 = 0.0;         ///< [s]
  double base_t0 = -1.0;   ///< base-vibration start (negative: not started)
  const Drive* drive = nullptr;
  double g_branch = 0.0;   ///< [S] total conductance of the closed discharge branches (across C)
  bool isolated = false;   ///< the driver's isolation switch is open (dc_supply after RELEASE)
  double sink_cap = HUGE_VAL;  ///< [A] sink-current magnitude the amplifier chopped to (ch. 7.3.1)
  const HystState* hyst = nullptr;  ///< hysteresis state H(q) is evaluated with (nullptr: H = 0)
  /// The spring is on its compression side (x < 0, actuator.k_compression): the mode of the
  /// two-slope spring, explicit in the integrators that locate x = 0 with a root function.
  bool compressed = false;
};

/// Which side of the amplifier's current limits the plant is on (ch. 7.3.1: source limit
/// +i_source_max, sink limit -i_sink_max). In `source` / `sink` the actuator current is the
/// limit; in `free` it is the linear (V_amp - H - Vc)/R, R = R_damp + r_out, or the state I_out
/// with an output inductance (held at the limit, I' = 0, in `source` / `sink`).
enum class AmpMode { free, source, sink };

class Plant {
 public:
  /// `at`: amplifier_target for the digital loop; amplifier_output / terminals for a drive. The
  /// amplifier's current limits apply only to amplifier_target (a driven voltage is imposed: the
  /// current is what it is).
  explicit Plant(const Scenario& sc, piezo::plant::InputAt at = piezo::plant::InputAt::amplifier_target);

  const piezo::plant::Description& description() const { return d_; }
  /// Driving voltage V(t) and its slope.
  double voltage(double t, const Held& h) const { return h.drive ? h.drive->value(t) : h.v + h.v_slope * (t - h.t0); }
  double voltage_slope(double t, const Held& h) const { return h.drive ? h.drive->slope(t) : h.v_slope; }
  /// External force F_ext(t) [N] and base displacement x_base(t) [m].
  double force(double t) const { return d_force_ ? d_force_->at(t) : 0.0; }
  double base(double t, const Held& h) const { return d_base_ ? d_base_->at(t, h.base_t0) : 0.0; }
  /// Input vector [V, F, 1, x_base] at t.
  InputVector input(double t, const Held& h) const { return piezo::plant::input(voltage(t, h), force(t), base(t, h)); }

  /// dy/dt = A y + B u(t) + current-clamp correction (eq. 3.4 / 5.1-5.2); the mode is the one
  /// the state is in (mode_of), the spring's side that of x (x < 0: compressed).
  void derivatives(double t, const State& y, const Held& h, State& dy) const;
  /// The same in a given mode (integrators that locate the limit crossings with root functions
  /// keep the mode fixed between two crossings, so the right-hand side is smooth in each); the
  /// spring's side is h.compressed.
  void derivatives(double t, const State& y, const Held& h, AmpMode mode, State& dy) const;
  /// Analytic Jacobian d(dy/dt)/dy: A, with the Vc row's current terms removed while clamped.
  void jacobian(double t, const State& y, const Held& h, StateMatrix& J) const;
  void jacobian(double t, const State& y, const Held& h, AmpMode mode, StateMatrix& J) const;
  /// The mode the clamp puts the state in.
  AmpMode mode_of(double t, const State& y, const Held& h) const;
  /// Root functions of the limit crossings: g[0] = I_raw - i_source_max, g[1] = I_raw + i_sink_max
  /// (I_raw: the current the amplifier would deliver unlimited); an infinite limit gives a
  /// constant of fixed sign. The mode changes where one of them crosses zero.
  void limit_roots(double t, const State& y, const Held& h, double g[2]) const;
  /// The same for an integrator that holds the mode: with an output inductance the crossings
  /// depend on it (free: the state I reaches a limit; held at a limit: the loop voltage
  /// V_amp - H - R I_lim - Vc changes sign against the limit's direction).
  void limit_roots(double t, const State& y, const Held& h, AmpMode mode, double g[2]) const;
  /// At a mode change from `from` to `to`: with an output inductance, puts the current state on
  /// the limit the change is at (it reached it to the root-finding tolerance, or drifted from it by
  /// the integration error while held). No-op otherwise.
  void project(double t, State& y, const Held& h, AmpMode from, AmpMode to) const;

  /// Amplifier (driver) current: the description's (V_amp - H - Vc)/R clipped to the amplifier's
  /// limits, 0 with the isolation switch open, or T v + C dV/dt at the terminals. The actuator
  /// current is this minus the branch current h.g_branch Vc.
  double current(double t, const State& y, const Held& h) const;
  /// The same with the input vector already evaluated (u = input(t, h)) and dV/dt given;
  /// `limited` (if given) says whether the clamp was active.
  /// `sink_cap`: the chopped sink limit (Held::sink_cap).
  /// `hs`: the hysteresis state (Held::hyst).
  double current(const State& y, const InputVector& u, double v_slope, bool* limited = nullptr,
                 double sink_cap = HUGE_VAL, const HystState* hs = nullptr) const;
  /// True when the unclipped current is beyond a limit.
  bool current_limited(double t, const State& y, const Held& h) const;
  bool current_limited(const State& y, const InputVector& u, double sink_cap = HUGE_VAL,
                       const HystState* hs = nullptr) const;
  /// Any output of the description (plant::kOut...) at t.
  double output(int which, double t, const State& y, const Held& h) const;
  /// Typical magnitude of each state (absolute tolerances, divergence checks).
  State scale() const;
  /// Rest state at 0 V: x = 0 (a virgin or absent hysteresis model; with the history
  /// loaded_to_v_max the remnant position), sensor and divider filters at their equilibrium.
  /// With the two-slope spring a static position x < 0 is that of k_compression.
  State initial_state() const;
  /// Steady state at the constant voltage v and force f (a drive's start "at rest at 150 V").
  /// With hysteresis: reached by a quasi-static monotone move from the initial hysteresis state,
  /// whose slips it writes to `hs` (if given).
  State equilibrium(double v, double f, HystState* hs = nullptr) const;
  /// True when the right-hand side in this mode is the linear description alone, dy = A y + B u:
  /// the amplifier free (or the voltage imposed), no closed branch, not isolated, H = 0.
  bool linear(const Held& h, AmpMode mode) const {
    if (h.compressed && dk_ != 0.0) return false;
    if (d_.at == piezo::plant::InputAt::terminals) return true;
    return mode == AmpMode::free && !h.isolated && h.g_branch == 0.0 && !has_hysteresis();
  }
  /// The same apart from H(q): the right-hand side is the linear description plus the smooth
  /// hysteresis voltage of the elements in their modes.
  bool linear_but_hysteresis(const Held& h, AmpMode mode) const {
    if (h.compressed && dk_ != 0.0) return false;
    if (d_.at == piezo::plant::InputAt::terminals) return true;
    return mode == AmpMode::free && !h.isolated && h.g_branch == 0.0;
  }
  /// True when the current clamp can be active (amplifier_target with finite limits).
  bool has_current_limit() const { return envelope_ || std::isfinite(i_hi_) || std::isfinite(i_lo_); }

  // --- the two-slope spring (actuator.k_compression; symmetric: every function below is trivial)
  /// True when the spring is stiffer or softer in compression (x < 0) than in elongation.
  bool has_asymmetry() const { return dk_ != 0.0; }
  /// k_compression - k [N/m]: the compression side's extra stiffness (0: symmetric).
  double compression_stiffness_step() const { return dk_; }
  /// The side the state is on: x < 0, or x = 0 moving into compression (v < 0).
  bool compressed(const State& y) const { return dk_ != 0.0 && (y[kPos] < 0.0 || (y[kPos] == 0.0 && y[kVel] < 0.0)); }
  /// Root function of the spring's side change: x / stroke (zero where the spring force changes
  /// its slope, the prestress equilibrium x = 0), moved by 1e-14 towards the other side of the
  /// current one (a band of 1e-14 strokes, about 4e-19 m). A run at rest exactly on x = 0 then
  /// starts off zero, where CVODE would not report the first crossing.
  double spring_root(const State& y, bool compressed) const {
    return y[kPos] / p_.stroke + (compressed ? -kSpringBand : kSpringBand);
  }
  static constexpr double kSpringBand = 1e-14;

  // --- hysteresis H(q) of eq. 5.1 (MRC elements; none: every function below is trivial)
  /// True when the actuator has a hysteresis model (actuator.hysteresis).
  bool has_hysteresis() const { return n_el_ > 0; }
  /// Number of MRC elements: the hysteresis states the scenario adds to the plant's.
  int elements() const { return n_el_; }
  /// The hysteresis state the history leaves (every element sticking).
  const HystState& initial_hysteresis() const { return hs0_; }
  /// Charge q = C Vc + T x [C] (eq. 5.1).
  double charge(const State& y) const { return p_.C * y[kVc] + p_.T * y[kPos]; }
  /// H(q) [V] in the elements' modes (a sticking element unclipped; nullptr: 0).
  double hysteresis_voltage(double q, const HystState* hs) const;
  /// Sum of k_i over the sticking elements [V/C] (the Jacobian's dH/dq).
  double sticking_stiffness(const HystState* hs) const;
  /// True when H(q) is not zero or an element slips: the exact path cannot follow it.
  bool hysteresis_active(const State& y, const HystState& hs) const;
  /// dq/dt [A] in the mode (the actuator current charging q).
  double charge_rate(double t, const State& y, const Held& h, AmpMode mode) const;
  /// Root functions of the element mode changes (one per element), for the modes in `hs`:
  /// sticking, 1 - (e/(v (1 + 1e-9)))^2 with e = k (q - s) (break-away at +-v); slipping, dq/dt
  /// scaled (the charge turns back).
  void element_roots(double t, const State& y, const Held& h, AmpMode mode, const HystState& hs, double* g) const;
  /// At a root of element i: a sticking element starts to slip in the direction of its voltage; a
  /// slipping one sticks with s = q -+ v/k (its voltage exactly +-v).
  void switch_element(int i, const State& y, HystState& hs) const;
  /// Makes the modes consistent with the state at an interval's start (after a jump of the
  /// input): a sticking element at or beyond its break-away voltage with q moving outwards slips;
  /// a slipping element with q moving back sticks. Returns true if a mode changed.
  bool settle_elements(double t, const State& y, const Held& h, AmpMode mode, HystState& hs) const;

 private:
  double raw_current(const State& y, const InputVector& u, const HystState* hs) const;
  /// (V_amp - H - Vc)/R: the current the loop settles to with the inductor's voltage 0.
  double static_current(const State& y, const InputVector& u, const HystState* hs) const;
  /// The mode the state is in (has_current_limit() assumed).
  AmpMode mode_at(const State& y, const InputVector& u, double sink_cap, const HystState* hs) const;
  /// {+source, -sink} limits at the state's amplifier output voltage.
  std::pair<double, double> limits(const State& y, const InputVector& u, double sink_cap) const;
  /// equilibrium() on one side of the two-slope spring.
  State equilibrium_on(bool compression, double v, double f, HystState* hs) const;

  piezo::plant::Description d_;
  piezo::plant::Description d_comp_;  ///< d_ with k_compression (has_asymmetry() only)
  model::ActuatorParams p_;
  std::optional<disturbance::Force> d_force_;
  std::optional<disturbance::BaseVibration> d_base_;
  State scale_;
  double i_hi_ = HUGE_VAL, i_lo_ = -HUGE_VAL;  ///< constant limits (no envelope)
  chain::Amplifier amp_;
  bool envelope_ = false;
  bool inductor_ = false;  ///< the output inductance makes the drive-loop current a state
  int n_el_ = 0;           ///< MRC elements (0: H = 0)
  double dk_ = 0.0;        ///< k_compression - k [N/m] (0: one k on both sides)
  HystState hs0_;          ///< the history's hysteresis state
};

}  // namespace piezo::sim
