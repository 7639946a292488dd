#pragma once
/// @file design.hpp
/// A controller as the user designed it (ch. 4.2): a gain and a cascade of sections, each kept
/// with its design parameters (PI zero, notch frequency and dampings, lead/lag zero and pole) or
/// as raw coefficients. The Controller object (controller.hpp) is built from it, so the design
/// survives loading, can be changed by name (config/parameters.hpp) and written back.

#include <array>
#include <optional>
#include <string>
#include <vector>

namespace piezo::control {

/// One section b(z)/a(z) in descending powers of z, a[0] == 1.
struct Section {
  int order = 1;                      ///< 1 or 2
  std::array<double, 3> b{0, 0, 0};   ///< b0 z^n + b1 z^(n-1) + b2 (b2 = 0 for order 1)
  std::array<double, 3> a{1, 0, 0};   ///< z^n + a1 z^(n-1) + a2
  std::string label;                  ///< "pi", "notch", "lead", "lag", "section"
  /// True when the section has a pole at z = 1 (it integrates); anti-windup freezes these.
  bool integrating() const;
  bool operator==(const Section&) const = default;
};

enum class SectionType { pi, notch, lead, lag, first_order, second_order };

/// "pi" | "notch" | "lead" | "lag" | "first_order" | "second_order"; throws std::invalid_argument.
SectionType parse_section_type(const std::string& name);
std::string to_string(SectionType t);

/// One designed section. Only the fields of its type are set.
struct SectionDesign {
  SectionType type = SectionType::first_order;
  double gain = 1.0;                      ///< multiplies the controller gain
  std::optional<double> zero, pole;       ///< pi: zero; lead/lag: zero and pole (in z)
  std::optional<double> frequency;        ///< notch zero natural frequency [Hz]
  std::optional<double> pole_frequency;   ///< notch pole natural frequency [Hz] (unset: = frequency)
  std::optional<double> zeta_z, zeta_p;   ///< notch zero / pole damping ratios (eq. 4.7, 4.8)
  std::array<double, 3> num{0, 0, 0};     ///< raw sections: b, descending, normalised so a[0] = 1
  std::array<double, 3> den{1, 0, 0};     ///< raw sections: a, descending, den[0] = 1
  bool operator==(const SectionDesign&) const = default;
};

/// Output limits in controller (displacement) units.
struct Saturation {
  std::optional<double> min;
  std::optional<double> max;
  bool anti_windup = true;  ///< freeze integrating sections while the output is clipped
  bool operator==(const Saturation&) const = default;
};

/// Feedback (C acts on x_ref - x_meas) or feed-forward (open loop: u = C * x_ref).
enum class Structure { feedback, feedforward };

struct ControllerDesign {
  Structure structure = Structure::feedback;
  double sample_rate = 50e3;          ///< [Hz] controller / ADC / DAC rate
  double gain = 1.0;
  std::vector<SectionDesign> sections;
  Saturation saturation;
  int delay_samples = 0;              ///< whole samples of computation delay (z^-d)
  double computation_delay = 0.0;     ///< [s] DAC update after the ADC sample, 0 <= d <= Ts

  double sample_time() const { return 1.0 / sample_rate; }
  /// Every problem of the design as "controller.<key>: <problem>" (empty when it can be built).
  /// Does not throw: an optimiser reports a bad candidate instead of catching.
  std::vector<std::string> problems() const;
  bool operator==(const ControllerDesign&) const = default;
};

/// The coefficients of one designed section (throws std::invalid_argument on a bad design).
/// Zeros and poles of notch sections are placed by the exact map z = exp(s Ts).
Section build_section(const SectionDesign& d, double Ts);
/// A raw section design holding the coefficients of `s` (first_order or second_order).
SectionDesign raw_design(const Section& s);

/// Design helpers (ch. 4.2).
/// Notch (eq. 4.3, 4.7): zeros at (f_z, zeta_z), poles at (f_p, zeta_p), unity DC gain.
Section notch(double f_z_hz, double zeta_z, double f_p_hz, double zeta_p, double Ts);
/// PI (eq. 4.10): (z - zero)/(z - 1).
Section pi(double zero);
/// Lead (zero > pole) or lag (zero < pole) filter (eq. 4.9): (z - zero)/(z - pole), unity DC gain
/// is NOT applied (the dissertation prints the raw factor); throws if the ordering is wrong.
Section lead_lag(double zero, double pole, bool lead);

}  // namespace piezo::control
