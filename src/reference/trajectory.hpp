#pragma once
/// @file trajectory.hpp
/// Reference x_d for the controller (ch. 5.2.2): a trapezoid driven by the SAFETY / CHARGE /
/// RELEASE trigger state machine of Fig. 5.6 (with GPIO input qualification, Fig. 6.6), a step,
/// or a piecewise-linear curve. The generator runs at the controller rate, like the MCU code.

#include <cstdint>
#include <optional>
#include <string>
#include <variant>
#include <vector>

namespace piezo::reference {

/// One digital input as it reaches the pin.
struct TriggerSignal {
  enum class Kind { high, low, step, square, edges };
  Kind kind = Kind::high;
  double t = 0.0;        ///< step: rise time; square: start
  double period = 1e-3;  ///< square
  double duty = 0.5;     ///< square
  double until = 1e300;  ///< square: stays high after this time
  std::vector<double> times;  ///< edges: toggle times, starting low
  bool value(double t_now) const;
  bool operator==(const TriggerSignal&) const = default;
};

/// GPIO input qualification: the pin value seen by the program changes only after the raw input
/// has held the new value for `samples` consecutive samples.
class Qualifier {
 public:
  explicit Qualifier(int samples = 1) : n_(samples < 1 ? 1 : samples) {}
  bool update(bool raw);
  bool value() const { return q_; }

 private:
  int n_;
  int count_ = 0;
  bool q_ = false;
};

struct Triggers {
  int qualification_samples = 1;
  TriggerSignal safety;   ///< default: always high
  TriggerSignal charge;   ///< default: rises at t_charge
  TriggerSignal release;  ///< default: rises at t_charge + t_lead + t_hold
  bool operator==(const Triggers&) const = default;
};

struct Trapezoid {
  double x_start = 0.0, x_high = 44e-6, x_low = 4e-6;
  double t_charge = 0.0, t_lead = 10e-3, t_hold = 20e-3, t_tail = 150e-6;
  bool operator==(const Trapezoid&) const = default;
};
struct Step {
  double t = 0.0, x0 = 0.0, x1 = 0.0;
  bool operator==(const Step&) const = default;
};
struct Pwl {
  std::vector<double> t, x;  ///< strictly increasing t
  std::string file;          ///< the CSV it was read from (absolute), for writers; empty if built in code
  double at(double tq) const;
  bool operator==(const Pwl&) const = default;
};
using Shape = std::variant<Trapezoid, Step, Pwl>;

/// The trigger schedule as configured: each signal given explicitly, or left to follow the
/// trapezoid's own times (CHARGE at t_charge, RELEASE at t_charge + t_lead + t_hold). Kept apart
/// from the resolved Triggers so that a changed t_hold moves the release it implies.
struct TriggerSettings {
  int qualification_samples = 1;
  std::optional<TriggerSignal> safety, charge, release;
  /// The schedule for `shape`: the given signals, the trapezoid's defaults for the others.
  Triggers resolve(const Shape& shape) const;
  bool operator==(const TriggerSettings&) const = default;
};

/// A move of the reference from one level to another (the unit the metrics report on).
struct Move {
  double t_start = 0.0;  ///< when the reference starts to change
  double x_start = 0.0;
  double x_end = 0.0;
  double t_ramp_end = 0.0;  ///< when the reference reaches x_end
};

enum class Phase { idle, charging, high, releasing, low, running };

/// Reference generator sampled once per controller period.
class Generator {
 public:
  Generator(Shape shape, Triggers triggers, double Ts);
  /// Advances to sample time t (called with t_n = n Ts in order) and returns x_d[n].
  double sample(double t);
  Phase phase() const { return phase_; }
  /// False while the controller must be bypassed (idle, or SAFETY low), as in Fig. 5.6.
  bool controller_active() const { return active_; }
  /// Time of the release (start of the tail ramp) once it happened, else negative.
  double release_time() const { return t_release_; }
  /// Moves started so far (trapezoid) or all moves (step, pwl).
  const std::vector<Move>& moves() const { return moves_; }
  /// Default triggers for a trapezoid without an explicit schedule.
  static Triggers default_triggers(const Trapezoid& tz);

 private:
  Shape shape_;
  Triggers trig_;
  double Ts_;
  Qualifier q_safety_, q_charge_, q_release_;
  Phase phase_ = Phase::idle;
  bool active_ = false;
  double t_phase_ = 0.0;
  double t_release_ = -1.0;
  bool prev_charge_ = false, prev_release_ = false;
  std::vector<Move> moves_;
};

}  // namespace piezo::reference
