#pragma once
/// @file actuator.hpp
/// Lumped electromechanical model of a prestressed piezo stack (dissertation Fig. 3.10, eq. 3.4,
/// 5.1-5.2). States: Vc (voltage on the piezo capacitance), v = x', x (load-top displacement).
///
///   Vc' = (V_in - H(q) - Vc)/(R C) - (T/C) v        (eq. 5.1 with q = C Vc + T x)
///   m v' = T Vc - b v - k x + F_ext                  (eq. 5.2, F_ext > 0 pushes towards +x)
///   I_in = (V_in - H(q) - Vc)/R
/// Eq. 3.4 prints B = [1/C 0 0]; that is 1/(R C) with R = 1 Ohm, so 1/(R C) is used.

#include <optional>
#include <string>

namespace piezo::model {

/// Hysteresis voltage slot H(q) of eq. 5.1. The dissertation sets H = 0 ("none"); other models
/// (Bouc-Wen, Maxwell slip) plug in here.
enum class Hysteresis { none };

/// Model parameters in SI units.
struct ActuatorParams {
  double R = 1.0;        ///< damping resistor R_damp [Ohm]
  double C = 9.6e-6;     ///< piezo capacitance [F]
  double T = 27.0;       ///< electromechanical transformation ratio [N/V]
  double m = 0.8;        ///< total moving mass m_total [kg] (not the load mass)
  double k = 90e6;       ///< stiffness [N/m]
  double b = 550.0;      ///< damping coefficient [N s/m]
  double stroke = 44e-6; ///< nominal stroke [m] at v_max
  double v_min = -20.0;  ///< allowed actuator voltage range [V]
  double v_max = 150.0;
  Hysteresis hysteresis = Hysteresis::none;

  /// Static gain x/V_in = T/k [m/V] (G(0) of eq. 4.2).
  double dc_gain() const { return T / k; }
  /// Undamped mechanical resonance sqrt(k/m) [rad/s].
  double natural_frequency() const;
  /// Throws std::invalid_argument naming the first non-physical parameter.
  void validate() const;
  bool operator==(const ActuatorParams&) const = default;
};

/// Table 3.2 (PPA40L) and Table 2.4 (PPA120XL) presets. `load_kg` selects m_total for the
/// PPA40L loads the dissertation identified (3 / 230 / 415 g -> 0.2 / 0.5 / 0.8 kg); other
/// loads need an explicit m. Throws std::invalid_argument for unknown names or loads.
ActuatorParams preset(const std::string& name, std::optional<double> load_kg);

/// H(q) [V] for the configured hysteresis model (0 for Hysteresis::none).
inline double hysteresis_voltage(const ActuatorParams& p, double /*q*/) {
  switch (p.hysteresis) {
    case Hysteresis::none: return 0.0;
  }
  return 0.0;
}

}  // namespace piezo::model
