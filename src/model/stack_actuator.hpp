#pragma once
/// @file stack_actuator.hpp
/// The data of a multi-stack piezo actuator with stress-wave dynamics (dissertation ch. 7.4, Fig. 7.11-7.13):
/// N stacks in series on a fixed base, each a chain of lumped mass-spring-damper elements, each
/// charged from a DC supply through its own switch closed at its own trigger time. Defaults are
/// the PI P-888.91 stack in PIC252 ceramic the chapter uses (E = 15.6e10 N/m^2, rho = 7.8e3
/// kg/m^3, 36 mm: v = sqrt(E/rho) = 4472 m/s, eq. 7.6-7.7, 8.05 us per stack); the values the
/// chapter leaves open are marked "assumption" and discussed in docs/model.md. The engine that
/// integrates it is stacks::simulate (src/stacks/stack_simulation.hpp); the scenario holds only
/// this description.

#include <string>
#include <vector>

namespace piezo::model {

/// When each stack's switch closes (ch. 7.4, Fig. 7.13(b), (d)).
struct StackTriggering {
  double start = 0.0;  ///< [s] first switch closing
  double delay = 0.0;  ///< [s] between adjacent stacks; 0 = simultaneous triggering
  bool top_down = false;  ///< false: bottom (on the base) first, as in Fig. 7.13(d)
  std::vector<double> times;  ///< [s] explicit closing time per stack, bottom first (overrides)
  bool operator==(const StackTriggering&) const = default;
};

struct StackActuator {
  int count = 5;             ///< stacks in series (Fig. 7.11: five)
  int elements = 16;         ///< lumped elements per stack (assumption; see docs/model.md)
  double length = 36e-3;     ///< [m] one stack (P-888.91)
  double area = 100e-6;      ///< [m^2] cross-section, 10 mm x 10 mm (P-888.91 datasheet; assumption)
  double youngs = 15.6e10;   ///< [N/m^2] Young's modulus (PIC252, eq. 7.7)
  double density = 7.8e3;    ///< [kg/m^3] (PIC252, eq. 7.7)
  double stroke = 38e-6;     ///< [m] free stroke of one stack at v_nominal (P-888.91: 38 um at 120 V)
  double v_nominal = 120.0;  ///< [V] voltage of the nominal stroke
  /// [F] one stack's clamped capacitance (eq. 5.1's C); 0 = from `coupling`, see capacitance_used().
  double capacitance = 0.0;
  /// Electromechanical coupling factor k33 of the ceramic (0.69: the PIC255 datasheet value; the
  /// chapter's PIC252 is a modified PIC255), used when
  /// `capacitance` is 0: T^2 / (k C) = k33^2 / (1 - k33^2) for a stack in the d33 mode.
  double coupling = 0.69;
  /// Mechanical quality factor of the first longitudinal mode (assumption: 80, the datasheet Q_m
  /// of soft PZT); realised as stiffness-proportional (Kelvin-Voigt) damping in every element.
  double quality_factor = 80.0;
  double load = 0.0;         ///< [kg] mass on the top stack (the Fig. 7.12 sketch has none)
  double v_supply = 120.0;   ///< [V] DC supply (ch. 7.4: 120 V)
  double r_switch = 0.1;     ///< [Ohm] switch on-resistance + wiring per stack (assumption)
  /// Before its switch closes a stack floats (open: its electrodes are equipotential, so its
  /// voltage follows its own strain and it is stiffer, as an open-circuited piezo is), or is held
  /// at 0 V through r_switch (shorted, e.g. a half bridge). The chapter's switch topology is open.
  bool idle_shorted = false;
  StackTriggering trigger;
  bool operator==(const StackActuator&) const = default;

  /// Stress-wave velocity v = sqrt(E / rho) [m/s] (eq. 7.6).
  double wave_speed() const;
  /// Transit time of the stress wave through one stack, length / v [s].
  double transit_time() const;
  /// Static stiffness of one stack E A / L [N/m].
  double stack_stiffness() const;
  /// Force factor T of one stack, stiffness x stroke / v_nominal [N/V] (as eq. 5.2's T).
  double force_factor() const;
  /// The clamped capacitance used [F]: `capacitance`, or T^2 (1 - k33^2) / (k33^2 k) from the coupling.
  double capacitance_used() const;
  /// Static top displacement with every stack at v_supply [m].
  double full_stroke() const;
  /// First longitudinal mode of the whole column with the top load, continuum rod [rad/s]:
  /// omega_1 = beta_1 v / (N L) with beta tan(beta) = m_column / load (beta = pi/2 unloaded).
  double first_mode() const;
  /// Closing time of each stack's switch, bottom first [s].
  std::vector<double> trigger_times() const;
  /// Number of states: per stack its voltage and, per element, position and velocity.
  int states() const { return count * (1 + 2 * elements); }
  /// Every problem that stops a run, one line each ("stacks.count: expected 1..64, got 0").
  std::vector<std::string> problems(double t_end) const;
};

/// Largest stack count and elements per stack the model holds, and the largest state count.
inline constexpr int kMaxStacks = 64;
inline constexpr int kMaxElements = 400;
inline constexpr int kMaxStates = 40000;
/// The dense linear solver stores n^2 doubles: refused beyond this many states.
inline constexpr int kMaxDenseStates = 1000;

/// CVODE's direct linear solver for the stress-wave model (config key stacks.linear_solver):
/// banded LU, sparse LU (KLU), or dense LU (small systems only).
enum class StackSolver { band, sparse, dense };
/// "band", "sparse" or "dense".
const char* stack_solver_name(StackSolver s);

}  // namespace piezo::model
