#pragma once
/// @file actuator.hpp
/// Lumped electromechanical model of a prestressed piezo stack (dissertation Fig. 3.10, eq. 3.4,
/// 5.1-5.2). States: Vc (voltage on the piezo capacitance), v = x', x (load-top displacement).
///
///   Vc' = (V_in - H(q) - Vc)/(R C) - (T/C) v        (eq. 5.1 with q = C Vc + T x)
///   m v' = T Vc - b v - k x + F_ext                  (eq. 5.2, F_ext > 0 pushes towards +x)
///   (with k_compression set: k x becomes k_compression x for x < 0, the prestressed stack's
///   compression side, §3.4.3-3.4.4)
///   I_in = (V_in - H(q) - Vc)/R
/// Eq. 3.4 prints B = [1/C 0 0]; that is 1/(R C) with R = 1 Ohm, so 1/(R C) is used.

#include <optional>
#include <span>
#include <string>
#include <vector>

namespace piezo::model {

/// Hysteresis voltage H(q) of eq. 5.1. The dissertation's simulations set H = 0 ("none");
/// "maxwell" is the Maxwell resistive-capacitor (MRC) model of Goldfarb & Celanovic that the
/// dissertation builds on (§2.4.2, Fig. 2.18(c)): elasto-slip elements whose voltages add.
enum class Hysteresis { none, maxwell };

/// Where the MRC elements start (actuator.hysteresis.history).
enum class HysteresisHistory {
  virgin,           ///< every slip s_i = 0: H = 0 at q = 0 (the remnant erased, ch. 3.4.2)
  loaded_to_v_max,  ///< a quasi-static loading 0 -> v_max -> 0 before the run: the remnant charge
                    ///< and position it leaves are the initial state
};

/// One elasto-slip element of the MRC model: voltage k (q - s) while it sticks, clipped to
/// +-v_break while it slips (the slip s then follows q).
struct MaxwellElement {
  double k = 0.0;        ///< [V/C] stiffness (elastance)
  double v_break = 0.0;  ///< [V] break-away voltage
  bool operator==(const MaxwellElement&) const = default;
};

/// Model parameters in SI units.
struct ActuatorParams {
  double R = 1.0;        ///< damping resistor R_damp [Ohm]
  double C = 9.6e-6;     ///< piezo capacitance [F]
  double T = 27.0;       ///< electromechanical transformation ratio [N/V]
  double m = 0.8;        ///< total moving mass m_total [kg] (not the load mass)
  double k = 90e6;       ///< stiffness [N/m] (in elongation, x >= 0, when k_compression is set)
  /// Stiffness on the compression side x < 0 of the prestress equilibrium x = 0 [N/m]
  /// (actuator.k_compression; §3.4.3-3.4.4: the prestress spring constrains the compression
  /// region): the spring force is k x for x >= 0 and k_compression x for x < 0. 0 (the default)
  /// or equal to k: one k on both sides, the linear model.
  double k_compression = 0.0;
  double b = 550.0;      ///< damping coefficient [N s/m]
  double stroke = 44e-6; ///< nominal stroke [m] at v_max
  double v_min = -20.0;  ///< allowed actuator voltage range [V]
  double v_max = 150.0;
  Hysteresis hysteresis = Hysteresis::none;
  std::vector<MaxwellElement> elements;  ///< MRC elements (Hysteresis::maxwell)
  HysteresisHistory history = HysteresisHistory::virgin;

  /// True when the spring has a second slope (k_compression set and different from k).
  bool asymmetric() const { return k_compression > 0.0 && k_compression != k; }
  /// The stiffness on the compression side [N/m]: k_compression, or k when it is not set.
  double k_comp() const { return k_compression > 0.0 ? k_compression : k; }
  /// Static gain x/V_in = T/k [m/V] (G(0) of eq. 4.2).
  double dc_gain() const { return T / k; }
  /// Charge per volt on the capacitance at rest, C + T^2/k [F] (q = C Vc + T x, k x = T Vc).
  double static_capacitance() const { return C + T * T / k; }
  /// Throws std::invalid_argument naming the first non-physical parameter.
  void validate() const;
  bool operator==(const ActuatorParams&) const = default;
};

/// Table 3.2 (PPA40L) and Table 2.4 (PPA120XL) presets. `load_kg` selects m_total for the
/// PPA40L loads the dissertation identified (3 / 230 / 415 g -> 0.2 / 0.5 / 0.8 kg); other
/// loads need an explicit m. Throws std::invalid_argument for unknown names or loads.
ActuatorParams preset(const std::string& name, std::optional<double> load_kg);

/// "none", "maxwell".
const char* hysteresis_name(Hysteresis h);
/// "virgin", "loaded_to_v_max".
const char* history_name(HysteresisHistory h);

/// The quasi-static (rate-independent) MRC model, eq. 5.1's H(q) as the dissertation's
/// piecewise-linear mrc() of §2.4.2: with slips s_i, element i's voltage is
/// clamp(k_i (q - s_i), -v_i, v_i), and moving the charge to q drags each slip along,
/// s_i <- clamp(s_i, q - v_i/k_i, q + v_i/k_i) (the play operator: a monotone move between two
/// charges gives the same slips as one step).
namespace maxwell {
/// H(q) [V] for the slips s (not changed).
double voltage(std::span<const MaxwellElement> el, std::span<const double> s, double q);
/// Moves the charge to q: the slips follow (play operator).
void follow(std::span<const MaxwellElement> el, std::span<double> s, double q);
/// Small-signal stiffness of the sticking elements at q [V/C]: the sum of k_i over the elements
/// strictly inside their break-away voltage (an element at +-v_i slips on).
double sticking_stiffness(std::span<const MaxwellElement> el, std::span<const double> s, double q);
/// The static charge at drive voltage V, reached by a monotone move from the slips s (updated):
/// solves (q - q0)/c_static + H(q) = V, q0 = T F/k the charge of a static force F.
double static_charge(std::span<const MaxwellElement> el, std::span<double> s, double c_static, double q0, double V);
/// The slips the actuator's history leaves at 0 V (ActuatorParams::history), F = 0.
std::vector<double> initial_slips(const ActuatorParams& p);
/// Largest x difference between the falling and the rising branch at equal voltage of a
/// quasi-static loop 0 -> v_top -> 0 from the slips s [m] (the loop width of ch. 3.4.2); n
/// voltages per branch.
double loop_width(const ActuatorParams& p, std::span<const double> s, double v_top, int n = 400);
}  // namespace maxwell

}  // namespace piezo::model
